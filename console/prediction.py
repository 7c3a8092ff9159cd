"""The Tune preview's text: what the model predicts for the loop now and with the typed
value (the runtime's `analyze` reply, runtime/design/preview.py), side by side."""

from __future__ import annotations

from typing import Any


def _number(value: Any, unit: str, at: Any = None) -> str:
    if not isinstance(value, (int, float)):
        return "none"
    text = f"{value:.3g} {unit}".rstrip()
    return text + (f" at {at:.3g} rad/s" if isinstance(at, (int, float)) else "")


def _flexible(mode: Any) -> str:
    if not isinstance(mode, dict):
        return "none"
    return f"zeta {mode['damping']:.3f} at {mode['frequency_rad_s']:.3g} rad/s"


def _stable(side: dict[str, Any]) -> str:
    return "yes" if side.get("stable") else "[b red]NO[/]"


def _learning(condition: Any) -> str:
    """The learning filter's convergence condition (RC, ILC): its value and verdict."""
    if not isinstance(condition, dict):
        return "none"
    return f"{condition['value']:.4g} {condition['verdict']}"


ROWS = (
    ("stable", _stable),
    ("gain margin", lambda s: _number(s.get("gain_margin_db"), "dB", s.get("phase_crossover_rad_s"))),
    ("phase margin", lambda s: _number(s.get("phase_margin_deg"), "deg", s.get("gain_crossover_rad_s"))),
    ("sensitivity peak Ms", lambda s: _number(s.get("sensitivity_peak"), "")),
    ("flexible mode", lambda s: _flexible(s.get("flexible_mode"))),
)
LEARNING_ROW = ("learning condition", lambda s: _learning(s.get("learning")))


def prediction_text(result: dict[str, Any]) -> str:
    """Rows of the current and the proposed loop's figures (markup for a Static)."""
    current, proposed = result.get("current") or {}, result.get("proposed") or {}
    if not proposed.get("covered", False):
        return f"model prediction: none ({proposed.get('note') or 'not covered'})"
    head = f"{'model predicts':20s} {'now':30s} {result['path'].rsplit('.', 1)[-1]} = {result['value']:g}"
    rows = ROWS + ((LEARNING_ROW,) if proposed.get("learning") is not None else ())
    lines = [head] + [f"{name:20s} {show(current):30s} {show(proposed)}" for name, show in rows]
    if result.get("unstable"):
        lines.append("[b red]the model predicts this value UNSTABLE: Enter asks once more before applying[/]")
    return "\n".join(lines)
