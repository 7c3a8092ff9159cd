"""The report as one self-contained HTML page: inline CSS, figures as data URIs, no
script, no link or font to fetch: it opens offline and prints as it looks."""

from __future__ import annotations

import html
import json
import math
from typing import Any

from runtime.config.schema import SignalMetric
from runtime.report import figures
from runtime.report.content import PREDICTED, RunReport

_CSS = """
body { font-family: sans-serif; margin: 2em auto; max-width: 1000px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; margin-top: 2em; }
h3 { font-size: 1.05em; margin-top: 1.4em; }
table { border-collapse: collapse; margin: 0.5em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: left; vertical-align: top; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.warn td { background: #fde2e2; }
.trip { border: 2px solid #c00; background: #fde2e2; padding: 0.5em 1em; }
.problem { color: #a40; }
img { max-width: 100%; display: block; margin: 0.5em 0; }
pre { background: #f6f6f6; padding: 0.5em; overflow-x: auto; font-size: 0.8em; }
"""


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _num(value: Any) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "&ndash;"
    if isinstance(value, (int, float)):
        return f"{value:.4g}"
    if isinstance(value, list):
        return ", ".join(_num(v) if not isinstance(v, dict) else _e(json.dumps(v)) for v in value)
    return _e(value)


def _table(head: list[str], rows: list[list[str]], warn_rows: set[int] = frozenset()) -> str:
    out = ["<table><tr>", *(f"<th>{_e(h)}</th>" for h in head), "</tr>"]
    for i, row in enumerate(rows):
        opening = '<tr class="warn">' if i in warn_rows else "<tr>"
        out.append(opening + "".join(row) + "</tr>")
    out.append("</table>")
    return "".join(out)


def _figure(uri: str | None, alt: str) -> str:
    return f'<img src="{uri}" alt="{_e(alt)}">' if uri else ""


def _runs_table(reports: list[RunReport]) -> str:
    rows = []
    for r in reports:
        s, p = r.run.signals, r.run.properties
        duration = float(s["time_s"][-1]) if len(s["time_s"]) else 0.0
        rows.append([f"<td>{_e(r.label)}</td>", f"<td>{_e(r.run.path.name)}</td>",
                     f"<td>{_e(p.get('rig', {}).get('name', '?'))}</td>", f"<td class=num>{len(s['cycle'])}</td>",
                     f"<td class=num>{duration:.3f}</td>", f"<td>{'TRIPPED' if r.trips else 'ok'}</td>",
                     f"<td>{_e(p.get('code', {}).get('version', '?'))} ({_e(p.get('code', {}).get('commit', '?'))})</td>"])
    return _table(["run", "file", "rig", "cycles", "duration [s]", "outcome", "code"], rows,
                  {i for i, r in enumerate(reports) if r.trips})


def _changed(reports: list[RunReport]) -> str:
    paths = sorted({k for r in reports for k in r.overrides})
    if not paths:
        return "<p>No parameter changed from the preset (no <code>--set</code>).</p>"
    rows = [[f"<td><code>{_e(p)}</code></td>", *(f"<td>{_e(r.overrides.get(p, '(preset)'))}</td>" for r in reports)]
            for p in paths]
    return _table(["parameter", *(r.label for r in reports)], rows)


def _metrics(reports: list[RunReport]) -> str:
    rows = []
    for r in reports:
        for axis, m in r.metrics.items():
            rows.append([f"<td>{_e(r.label)}</td>", f"<td>{_e(axis)}</td>",
                         *(f"<td class=num>{_num(m.get(k))}</td>" for k in
                           ("rise_time_s", "overshoot_pct", "settling_time_s", "rms_error"))])
    if not rows:
        return "<p>No step metrics for this kind of experiment.</p>"
    return _table(["run", "axis", "rise time [s]", "overshoot [%]", "settling time [s]", "RMS error"], rows)


def _lesson(reports: list[RunReport]) -> str:
    metrics = reports[0].preset.lesson if reports[0].preset else []
    if not metrics:
        return ""
    rows = [[f"<td><code>{_e(m.name)}</code></td>", f"<td>{_e(m.type)}</td>",
             f"<td>{'predicted (model)' if m.type in PREDICTED else 'measured'}</td>",
             *(f"<td class=num>{_num(r.lesson.get(m.name))}</td>" for r in reports)] for m in metrics]
    figure = _figure(figures.lesson_figure(reports), "lesson metrics")
    return "<h3>Lesson</h3>" + _table(["metric", "type", "from", *(r.label for r in reports)], rows) + figure


def _signal_plots(reports: list[RunReport]) -> str:
    """The lesson's signals, each with its window; else the run's default plots."""
    out = []
    preset = reports[0].preset
    seen = set()
    for m in (preset.lesson if preset else []):
        if not isinstance(m, SignalMetric) or (m.signal, m.minus, m.from_s, m.to_s) in seen:
            continue
        seen.add((m.signal, m.minus, m.from_s, m.to_s))
        window = (m.from_s, m.to_s if m.to_s is not None else preset.duration_s)
        if m.minus:
            uri = figures.difference_figure(reports, f"{m.signal} - {m.minus} ({m.name})", m.signal, m.minus, window)
        else:
            uri = figures.signal_figure(reports, f"{m.signal} ({m.name})", [m.signal], window)
        out.append(_figure(uri, m.name))
    from runtime.telemetry.blueprint import plot_channels  # the viewer's default plots, by name only

    for title, channels in plot_channels(reports[0].run.channels).items():
        if title not in ("Safety", "Loop timing"):
            out.append(_figure(figures.signal_figure(reports, title, channels), title))
    return "<h3>Signals</h3>" + "".join(out)


def _events(report: RunReport) -> str:
    ev = report.run.events
    rows = [[f"<td class=num>{ev['cycle'][i]}</td>", f"<td class=num>{ev['time_s'][i]:.4f}</td>",
             f"<td>{_e(ev['kind'][i])}</td>", f"<td>{_e(ev['text'][i])}</td>"] for i in range(len(ev["cycle"]))]
    warn = {i for i, k in enumerate(ev["kind"]) if k in ("trip", "fault")}
    trip = "".join(f'<p class="trip">{_e(t["kind"]).upper()} at t = {t["time_s"]:.4f} s (cycle {t["cycle"]}): '
                   f'{_e(t["text"])}</p>' for t in report.trips)
    return f"<h3>Events: {_e(report.label)}</h3>{trip}" + _table(["cycle", "time [s]", "kind", "text"], rows, warn)


def _identification(report: RunReport) -> str:
    uri = figures.frf_figure(report)
    if uri is None:
        return ""
    rows = []
    for structure, fit in report.run.ident_model.items():
        for name, value in fit.get("params", {}).items():
            std = fit.get("std", {}).get(name)
            rows.append([f"<td>{_e(structure)}</td>", f"<td><code>{_e(name)}</code></td>",
                         f"<td class=num>{_num(value)}</td>", f"<td class=num>{_num(std)}</td>"])
    return (f"<h3>Identification: {_e(report.label)}</h3>" + _figure(uri, "frequency response")
            + _table(["model", "parameter", "value", "std"], rows))


def _problems(reports: list[RunReport]) -> str:
    lines = [f"<li>{_e(r.label)}: {_e(p)}</li>" for r in reports for p in r.problems]
    return f'<ul class="problem">{"".join(lines)}</ul>' if lines else ""


def preset_section(reports: list[RunReport]) -> str:
    """One preset's section: runs, changed parameters, metrics, lesson, plots, events."""
    first = reports[0]
    name = first.run.preset_name
    description = first.preset.description if first.preset else ""
    parts = [f"<h2>{_e(name)}</h2><p>{_e(description)}</p>", _problems(reports), _runs_table(reports),
             "<h3>Changed parameters</h3>", _changed(reports), "<h3>Step metrics</h3>", _metrics(reports)]
    if first.preset is not None:
        parts += [_lesson(reports), _signal_plots(reports)]
    parts += [_identification(r) for r in reports]
    parts += [_events(r) for r in reports]
    yaml_text = first.run.properties.get("preset", {}).get("yaml", "")
    parts.append(f"<details><summary>Preset file</summary><pre>{_e(yaml_text)}</pre></details>")
    return "".join(parts)


def page(sections: list[str], title: str) -> str:
    body = "".join(f"<section>{s}</section>" for s in sections)
    return (f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{_e(title)}</title>"
            f"<style>{_CSS}</style></head><body><h1>{_e(title)}</h1>{body}"
            "<p><small>motionbench lab report; the model and the bench: Goubej and Bl&aacute;ha, "
            "&ldquo;Raspberry Pi-based Motion Control Testbed for Mechatronics Education&rdquo;.</small></p>"
            "</body></html>\n")
