"""The interlock table of the status (issue 13.2): every interlock of docs/safety.md, with
state, live value, limit and margin, and trips in words with units."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest

from runtime.config.load import load_rig
from runtime.interlock_table import INTERLOCKS, TableInputs, interlock_rows, trip_words
from runtime.safety.supervisor import EffectiveLimits
from runtime.loop_host import Runtime

SAFETY_MD = Path(__file__).resolve().parents[2] / "docs" / "safety.md"


def documented_interlocks() -> list[str]:
    """The trip names in the first column of docs/safety.md's interlock table, `_load`
    style suffixes expanded on the name before them."""
    names: list[str] = []
    for line in SAFETY_MD.read_text().splitlines():
        if not line.startswith("| ") or "(`" not in line.split("|")[1]:
            continue
        for token in re.findall(r"`([a-z_]+)`", line.split("|")[1]):
            if token.startswith("_"):
                stem = names[-1].rsplit("_", 1)[0]
                names.append(stem + token)
            else:
                names.append(token)
    return names


def inputs(**changes) -> TableInputs:
    rig, _, _ = load_rig("sim-paper")
    base = dict(limits=EffectiveLimits.of(rig.limits), kind="velocity", signals={}, tripped={},
                heartbeat_age_s=None, wall_clock=True, period_s=rig.period_s)
    return TableInputs(**{**base, **changes})


def test_the_table_lists_every_interlock_of_the_safety_doc_in_its_order() -> None:
    documented = documented_interlocks()
    assert len(documented) >= 20, documented  # the parse found the table
    assert [spec.name for spec in INTERLOCKS] == documented
    assert [row["name"] for row in interlock_rows(inputs())] == documented


def test_rows_carry_value_limit_and_margin_in_units() -> None:
    rows = {r["name"]: r for r in interlock_rows(inputs(signals={"motor.velocity_rad_s": -100.0,
                                                                 "shaft.twist_rad": 0.01}))}
    speed = rows["overspeed_motor"]
    assert (speed["state"], speed["value"], speed["unit"]) == ("armed", 100.0, "rad/s")
    assert speed["margin"] == pytest.approx(speed["limit"] - 100.0)
    assert rows["shaft_twist"]["margin"] == pytest.approx(rows["shaft_twist"]["limit"] - 0.01)
    assert rows["position_soft_limit_motor"]["state"] == "not applicable"  # the rig has none
    assert rows["console_heartbeat"]["state"] == "not applicable"  # no console session required


def test_identification_and_as_fast_as_possible_disarm_what_they_do_not_judge() -> None:
    rows = {r["name"]: r["state"] for r in interlock_rows(inputs(kind="identify", wall_clock=False))}
    for name in ("following_error", "oscillation_twist", "oscillation_chatter", "loop_overrun", "loop_stall"):
        assert rows[name] == "not applicable", name
    assert rows["shaft_twist"] == "armed"


def test_a_tripped_interlock_says_when_and_why_in_words_with_units() -> None:
    trip = {"interlock": "overspeed_motor", "value": 350.25, "threshold": 345.0, "time_s": 3.2, "cycle": 3200}
    row = {r["name"]: r for r in interlock_rows(inputs(tripped={"overspeed_motor": trip}))}["overspeed_motor"]
    assert row["state"] == "tripped" and row["time_s"] == 3.2
    assert row["words"] == "overspeed_motor: motor speed 350.2 rad/s beyond 345 rad/s at 3.20 s"
    assert trip_words({"interlock": "estop", "value": 1.0, "threshold": 0.0, "time_s": 24.9}) == \
        "E-stop pressed at 24.90 s"


@pytest.mark.slow
def test_the_served_status_reports_the_table_and_an_estop_at_rest() -> None:
    rig, _, _ = load_rig("sim-paper")
    runtime = Runtime(rig, realtime=False)
    runtime.start()
    try:
        status = runtime.status()
        assert [r["name"] for r in status["interlocks"]] == documented_interlocks()
        assert all(r["state"] != "tripped" for r in status["interlocks"]) and status["trips"] == []
        runtime.call("estop", "test")
        deadline = time.monotonic() + 30
        while not (status := runtime.status())["trips"]:
            assert time.monotonic() < deadline, status
            runtime.drain_events()  # at rest no run records the loop's events
            time.sleep(0.02)
        assert status["state"] == "tripped"
        assert status["trips"][0]["words"].startswith("E-stop pressed at")
        assert {r["name"]: r["state"] for r in status["interlocks"]}["estop"] == "tripped"
    finally:
        runtime.close()
