"""The report's figures, as PNG data URIs to inline in the page (nothing fetched at view
time). With runtime/ident/figure.py the only importers of matplotlib, Agg backend: no
display needed. Each figure overlays every recording of the same preset."""

from __future__ import annotations

import base64
import io
import math
from typing import Any

import numpy as np

from runtime.export.units import unit_of
from runtime.report.content import PREDICTED, RunReport

_DPI = 96


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _data_uri(fig: Any) -> str:
    plt = _pyplot()
    buffer = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buffer, format="png", dpi=_DPI)
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


_RUN_STYLES = ("-", "--", ":", "-.")


def _line_style(run: int, channel: int, channels: int) -> dict[str, Any]:
    """One channel: a colour per recording. Several: a colour per channel, a dash per recording."""
    if channels == 1:
        return {"color": f"C{run % 10}", "ls": "-", "lw": 1.0 if run == 0 else 0.8}
    return {"color": f"C{channel % 10}", "ls": _RUN_STYLES[run % len(_RUN_STYLES)], "lw": 0.9}


def _drawn(reports: list[RunReport], channels: list[str]) -> list[str]:
    """The channels some recording has and that are not zero throughout (e.g. the position
    reference of a velocity experiment), which would only crowd the legend."""
    return [c for c in channels
            if any(c in r.run.signals and np.any(np.nan_to_num(r.run.signals[c]) != 0.0) for r in reports)]


def signal_figure(reports: list[RunReport], title: str, channels: list[str],
                  window_s: tuple[float, float] | None = None) -> str:
    """`channels` over time, every recording overlaid; the metric's window shaded."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 3.2))
    shown = _drawn(reports, channels) or channels
    for n, report in enumerate(reports):
        signals = report.run.signals
        for k, channel in enumerate(shown):
            if channel in signals:
                label = channel if len(reports) == 1 else f"{report.label}: {channel}"
                ax.plot(signals["time_s"], signals[channel], label=label, **_line_style(n, k, len(shown)))
    if window_s is not None:
        ax.axvspan(*window_s, color="0.85", zorder=0, label="metric window")
    units = sorted({unit_of(c) for c in shown})
    ax.set(title=title, xlabel="time [s]", ylabel=", ".join(units))
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7, loc="best")
    return _data_uri(fig)


def difference_figure(reports: list[RunReport], title: str, signal: str, minus: str,
                      window_s: tuple[float, float] | None) -> str:
    """signal - minus over time (a lesson metric's `minus`), one line per recording."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 3.2))
    for n, report in enumerate(reports):
        s = report.run.signals
        if signal in s and minus in s:
            ax.plot(s["time_s"], s[signal] - s[minus], lw=0.9, color=f"C{n}", label=report.label)
    if window_s is not None:
        ax.axvspan(*window_s, color="0.85", zorder=0, label="metric window")
    ax.set(title=title, xlabel="time [s]", ylabel=unit_of(signal))
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7)
    return _data_uri(fig)


def _scalar_lessons(reports: list[RunReport]) -> list[str]:
    names: list[str] = []
    for report in reports:
        for name, value in report.lesson.items():
            if isinstance(value, (int, float)) and value is not None and math.isfinite(value) and name not in names:
                names.append(name)
    return names


def lesson_figure(reports: list[RunReport]) -> str | None:
    """The lesson's numbers, one bar per recording, measured (from the signals, solid) and
    predicted (from the loop's linear model, hatched); lists (per ILC trial) as lines."""
    names = _scalar_lessons(reports)
    lists = sorted({n for r in reports for n, v in r.lesson.items() if isinstance(v, list) and v
                    and all(isinstance(x, (int, float)) for x in v)})
    if not names and not lists:
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(names) + len(lists), figsize=(min(2.6 * (len(names) + len(lists)), 12), 3.2),
                             squeeze=False)
    types = {m.name: m.type for r in reports if r.preset for m in r.preset.lesson}
    for ax, name in zip(axes[0], names, strict=False):
        values = [r.lesson.get(name) for r in reports]
        predicted = types.get(name) in PREDICTED
        bars = ax.bar(range(len(reports)), [np.nan if v is None else v for v in values],
                      color=[f"C{n}" for n in range(len(reports))], hatch="//" if predicted else None,
                      edgecolor="k", lw=0.5)
        ax.bar_label(bars, fmt="%.3g", fontsize=7)
        ax.set_title(f"{name}\n({'predicted' if predicted else 'measured'})", fontsize=8)
        ax.set_xticks(range(len(reports)), [r.label[:18] for r in reports], rotation=20, fontsize=6)
    for ax, name in zip(axes[0][len(names):], lists, strict=False):
        for n, report in enumerate(reports):
            values = report.lesson.get(name) or []
            ax.plot(range(1, len(values) + 1), values, "o-", color=f"C{n}", ms=3, label=report.label)
        ax.set(title=name, xlabel="trial", yscale="log")
        ax.legend(fontsize=6)
    return _data_uri(fig)


def frf_figure(report: RunReport) -> str | None:
    """An identification run's FRF: magnitude with its confidence bounds and the fitted
    models, phase, coherence (the series the run merged into its recording)."""
    table = report.run.frequency
    if not table:
        return None
    entries = sorted({".".join(k.split(".")[2:4]) for k in table if k.startswith("identification.frf.")})
    plt = _pyplot()
    fig, axes = plt.subplots(3, len(entries), figsize=(4.6 * len(entries), 7), sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": [3, 2, 1]})
    f = table["frequency_hz"]
    for col, entry in enumerate(entries):
        _frf_column(axes[:, col], table, f, entry)
    for ax in axes[0]:
        ax.legend(fontsize=7, loc="lower left")
    return _data_uri(fig)


def _phase_near_fit(table: dict[str, np.ndarray], base: str, entry: str) -> np.ndarray:
    """The FRF's phase [deg] within half a turn of a fitted model's, where there is one:
    noisy bins then add no turns (as runtime/ident/figure.py draws it)."""
    measured = table[base + ".phase_deg"]
    fits = [table[k] for k in (f"identification.fit.{s}.{entry}.phase_deg" for s in ("two_mass", "model_7"))
            if k in table]
    if not fits:
        return measured
    return fits[0] + (measured - fits[0] + 180.0) % 360.0 - 180.0


def _frf_column(axes: Any, table: dict[str, np.ndarray], f: np.ndarray, entry: str) -> None:
    mag, phase, coherence = axes
    base = f"identification.frf.{entry}"
    lower, upper = table.get(base + ".lower_db"), table.get(base + ".upper_db")
    if lower is not None and upper is not None:
        floor = np.nanmin(table[base + ".magnitude_db"]) - 20.0
        mag.fill_between(f, np.maximum(lower, floor), upper, color="C0", alpha=0.25, lw=0, label="95 % bounds")
    mag.semilogx(f, table[base + ".magnitude_db"], "C0.", ms=2, label="FRF")
    phase.semilogx(f, _phase_near_fit(table, base, entry), "C0.", ms=2)
    for n, structure in enumerate(("model_7", "two_mass"), start=1):
        fit = f"identification.fit.{structure}.{entry}"
        if fit + ".magnitude_db" in table:
            mag.semilogx(f, table[fit + ".magnitude_db"], f"C{n}-", lw=1, label=f"{structure} fit")
            phase.semilogx(f, table[fit + ".phase_deg"], f"C{n}-", lw=1)
    output = entry.split(".")[0].split("_")[0]
    if f"identification.coherence.{output}" in table:
        coherence.semilogx(f, table[f"identification.coherence.{output}"], "C7-", lw=0.8)
    mag.set(title=entry.replace(".", " <- ").replace("_", " "), ylabel="magnitude [dB]")
    phase.set(ylabel="phase [deg]")
    coherence.set(ylabel="coherence", xlabel="frequency [Hz]", ylim=(0, 1.05))
    for ax in axes:
        ax.grid(True, which="both", lw=0.3)
