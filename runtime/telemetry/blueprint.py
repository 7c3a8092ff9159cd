"""The viewer layout a recording opens on.

Plots, each only when at least one of its channels exists:

* velocity: motor and load velocity with the velocity reference
* position: motor and load position with the position reference
* torque: command and actual torque of both motors
* shaft twist
* safety state
* loop timing (lateness_us, compute_us, ...)

and the event log below them. Channels are matched by their dotted names
(`group.quantity_unit`), e.g. every `motor.torque*` / `load.torque*` channel goes into
the torque plot, so `torque_cmd_nm`, `torque_nm` and `torque_actual_nm` all land there.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import rerun.blueprint as rrb

from .entities import EVENTS_ENTITY, INDEX_CHANNELS, entity_path

# (title, [(group, leaf prefix), ...])
PLOTS: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = (
    ("Velocity", (("motor", "velocity"), ("load", "velocity"), ("reference", "velocity"))),
    ("Position", (("motor", "position"), ("load", "position"), ("reference", "position"))),
    ("Torque", (("motor", "torque"), ("load", "torque"))),
    ("Shaft twist", (("shaft", "twist"),)),
    ("Safety", (("safety", ""),)),
    ("Loop timing", (("timing", ""),)),
)


def plot_channels(channels: Iterable[str]) -> dict[str, list[str]]:
    """Title -> channels of every default plot that has at least one channel."""
    channels = [c for c in channels if c not in INDEX_CHANNELS]
    out: dict[str, list[str]] = {}
    for title, patterns in PLOTS:
        picked: list[str] = []
        for group, prefix in patterns:  # pattern order first, then channel order
            for ch in channels:
                head, _, leaf = ch.partition(".")
                if head == group and leaf.startswith(prefix) and leaf and ch not in picked:
                    picked.append(ch)
        if picked:
            out[title] = picked
    return out


def warm_up_layout(channels: Sequence[str]) -> None:
    """Build and encode a layout once, so that rerun's lazy imports are done before a run."""
    default_blueprint(channels).to_blueprint()


def default_blueprint(channels: Sequence[str]) -> rrb.Blueprint:
    """The default layout for a recording with these channels."""
    plots = [
        rrb.TimeSeriesView(
            name=title,
            origin="/",
            contents=["/" + entity_path(ch) for ch in chans],
            plot_legend=rrb.PlotLegend(visible=True),
        )
        for title, chans in plot_channels(channels).items()
    ]
    log = rrb.TextLogView(name="Events", origin="/" + EVENTS_ENTITY)
    if plots:
        root: rrb.Container = rrb.Vertical(
            rrb.Grid(*plots, grid_columns=2 if len(plots) > 1 else 1),
            log,
            row_shares=[4, 1],
        )
    else:
        root = rrb.Vertical(log)
    return rrb.Blueprint(
        root,
        rrb.TimePanel(timeline="time"),
        auto_layout=False,
        auto_views=False,
    )
