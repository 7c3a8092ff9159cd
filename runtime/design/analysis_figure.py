"""The loop analysis drawn: Bode of L, Nyquist of L, the predicted steps (PNG).

Imports matplotlib (Agg), like runtime/ident/figure.py, and only when a figure is asked for."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from runtime.design.analysis_result import LoopAnalysis


def save_figure(a: LoopAnalysis, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5))
    (mag, nyq), (phase, step) = axes
    w, loop = a.omega_rad_s, a.loop_gain
    mag.semilogx(w, 20 * np.log10(np.abs(loop)), label="|L|")
    mag.semilogx(w, 20 * np.log10(np.abs(1 / (1 + loop))), label="|S|", alpha=0.8)
    mag.axhline(0.0, color="k", lw=0.6)
    mag.set(ylabel="dB", title=f"{a.preset}: loop gain L = -K P and sensitivity S")
    mag.legend()
    phase.semilogx(w, np.degrees(np.unwrap(np.angle(loop))))
    phase.axhline(-180.0, color="k", lw=0.6)
    phase.set(xlabel="frequency [rad/s]", ylabel="phase of L [deg]")
    nyq.plot(loop.real, loop.imag, label="L(e^{jw dt})")
    nyq.plot([-1], [0], "r+", ms=12, label="-1")
    if a.sensitivity_peak:
        circle = np.exp(1j * np.linspace(0, 2 * np.pi, 200)) / a.sensitivity_peak - 1.0
        nyq.plot(circle.real, circle.imag, "r:", lw=0.8, label=f"1/Ms = {1 / a.sensitivity_peak:.2f}")
    nyq.set(xlim=(-3, 1.5), ylim=(-2.5, 2.5), title="Nyquist", xlabel="Re", ylabel="Im")
    nyq.set_aspect("equal")
    nyq.legend(loc="lower right")
    step.plot(a.step_time_s, a.step, label="reference step [per unit]")
    step.plot(a.step_time_s, a.torque_step, label="torque step at the motor [per N*m]")
    step.set(xlabel="time [s]", ylabel=a.output, title="predicted steps")
    step.legend()
    for ax in axes.flat:
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
