"""A trip's text (`Trip.describe`), the one the summary, the recording's trip event, the
event log and the console's result after a reset show: in the operator's words."""

from __future__ import annotations

from runtime.interlock_table import trip_words
from runtime.safety.supervisor import Trip, describe_trip


def test_an_estop_reads_as_an_estop_not_as_a_threshold() -> None:
    trip = Trip("estop", 1.0, 0.0, 1.996, 1996)
    assert trip.describe() == "estop: E-stop pressed at t=1.996 s (cycle 1996)"
    assert "beyond" not in describe_trip(trip.record())
    assert trip_words(trip.record()) == "E-stop pressed at 2.00 s"  # the latch's words agree


def test_a_threshold_trip_still_names_value_and_limit() -> None:
    assert Trip("shaft_twist", 0.06, 0.05, 2.5, 2500).describe() == "shaft_twist: 0.06 beyond 0.05 at t=2.500 s (cycle 2500)"
