"""The protocol's messages declared once (runtime/ipc/messages.py): every command's
arguments are a strict model that refuses NaN, infinity, unknown fields and wrong types,
and the server's handler receives that model."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from runtime.errors import IpcError
from runtime.ipc.messages import ARGS, EstopArgs, InjectArgs, Message, SetArgs, StartArgs
from runtime.ipc.protocol import COMMANDS, decode_request, encode_request, Request


def test_every_command_is_one_model() -> None:
    assert set(ARGS) == COMMANDS
    assert all(issubclass(model, Message) for model in ARGS.values())


@pytest.mark.parametrize(("model", "args"), [
    (SetArgs, {"path": "controller.kp", "value": float("nan")}),
    (SetArgs, {"path": "controller.kp", "value": float("inf")}),
    (SetArgs, {"path": "controller.kp", "value": float("-inf")}),
    (InjectArgs, {"kind": "encoder_jump", "value": float("nan")}),
    (StartArgs, {"preset": "p", "set": {"plant.k": float("inf")}}),
])
def test_non_finite_numbers_are_refused(model: type[Message], args: dict) -> None:
    with pytest.raises(ValidationError):
        model.model_validate(args)


@pytest.mark.parametrize(("model", "args"), [
    (SetArgs, {"path": "a", "value": 1.0, "force": True}),
    (EstopArgs, {"reason": "x", "why": "y"}),
    (ARGS["stop"], {"now": 1}),
])
def test_unknown_fields_are_refused(model: type[Message], args: dict) -> None:
    with pytest.raises(ValidationError, match="extra"):
        model.model_validate(args)


@pytest.mark.parametrize(("model", "args"), [
    (SetArgs, {"path": "a", "value": "1.0"}),  # no coercion of a string
    (SetArgs, {"path": "a", "value": True}),  # a boolean is no number
    (SetArgs, {"path": 3, "value": 1.0}),
    (EstopArgs, {"reason": None}),
    (StartArgs, {"preset": ""}),
    (StartArgs, {"preset": "p", "set": {"a": [1]}}),
    (InjectArgs, {"kind": "x", "at_s": 10**30}),  # beyond the wire's integer range
])
def test_wrong_types_are_refused(model: type[Message], args: dict) -> None:
    with pytest.raises(ValidationError):
        model.model_validate(args)


def test_the_refusals_name_the_field_on_the_wire() -> None:
    cases = {b'{"id":1,"cmd":"set","args":{"path":"a","value":NaN}}': "'args.value' must be a finite number",
             b'{"id":1,"cmd":"set","args":{"path":"a","value":1,"x":2}}': "'args.x' not allowed",
             b'{"id":1,"cmd":"set","args":{"path":"a","value":"1"}}': "'args.value' must be a finite number, got \"1\"",
             b'{"id":1,"cmd":"start","args":{"preset":"p","set":{"a":Infinity}}}': "'args.set.a'"}
    for line, words in cases.items():
        with pytest.raises(IpcError, match=None) as info:
            decode_request(line)
        assert words in str(info.value), (line, str(info.value))


def test_a_decoded_request_carries_its_model() -> None:
    req = decode_request(encode_request(Request(3, "inject", {"kind": "encoder_jump", "at_s": 1.5})))
    assert isinstance(req.params, InjectArgs)
    assert (req.params.kind, req.params.axis, req.params.at_s, req.params.value) == ("encoder_jump", "motor", 1.5, None)
    assert req.args == req.params.model_dump()


def test_the_models_are_frozen() -> None:
    params = SetArgs.model_validate({"path": "a", "value": 1.0})
    with pytest.raises(ValidationError):
        params.value = 2.0  # type: ignore[misc]


# --------------------------------------------------------------------------- the status and its interlock list


def test_the_runtime_refuses_to_send_a_status_off_its_model() -> None:
    from runtime.ipc.status import checked_status

    good = {"state": "idle", "interlocks": [{"name": "estop", "state": "armed", "value": None, "limit": None,
                                             "unit": "", "margin": None}], "live": {"run_time_s": 0.0}}
    assert checked_status(good) is good
    for bad, where in [({"interlocks": [{"name": "shaft_twist", "value": float("nan")}]}, "'interlocks.0.value'"),
                       ({"live": {"run_time_s": float("inf")}}, "'live.run_time_s'"),
                       ({"state": 3}, "'state'"),
                       ({"trips": [{"interlock": "estop", "cycle": "12"}]}, "'trips.0.cycle'"),
                       ({"tunable": {"kp": {"min": 0.0}}}, "'tunable.kp.max'")]:
        with pytest.raises(IpcError, match="runtime/ipc/status.py") as info:
            checked_status(bad)
        assert where in str(info.value), (bad, str(info.value))


def test_a_non_finite_value_is_sent_as_null_not_as_a_refused_status() -> None:
    """Before: a NaN speed from the plant (the non_finite_sensor trip) or a trip's infinite
    value made every status call an internal error, while the console should show that trip."""
    from runtime.ipc.status import checked_status, finite_for_the_wire, read_status

    nan, inf = float("nan"), float("inf")
    status = {"state": "tripped", "live": {"run_time_s": 1.5, "motor_velocity_rad_s": nan},
              "interlocks": [{"name": "non_finite_sensor", "state": "tripped", "value": nan, "limit": None,
                              "unit": "", "margin": None}],
              "trips": [{"interlock": "non_finite_command", "value": inf, "threshold": 0.0, "time_s": 1.2,
                         "cycle": 1200, "words": "non_finite_command: a value is inf at t=1.200 s"}],
              "run": {"result": {"metrics": {"motor": {"rms_error": nan, "rise_time_s": 0.05}}}}}
    with pytest.raises(IpcError):
        checked_status(status)
    sent = checked_status(finite_for_the_wire(status))
    assert sent["live"] == {"run_time_s": 1.5} and sent["interlocks"][0]["value"] is None
    assert sent["trips"][0]["value"] is None and sent["trips"][0]["threshold"] == 0.0
    assert sent["run"]["result"]["metrics"]["motor"] == {"rms_error": None, "rise_time_s": 0.05}
    reply = read_status(sent)
    assert reply.trips[0].words.startswith("non_finite_command") and reply.state == "tripped"
    finite = {"state": "idle", "live": {"run_time_s": 0.0}, "trips": [{"interlock": "estop", "value": 1.0}]}
    assert finite_for_the_wire(finite) == finite


def test_a_reader_leaves_out_only_what_it_cannot_read() -> None:
    from runtime.ipc.status import read_status

    reply = read_status({"state": "running", "rig": 7, "tunable": {"kp": {"min": 0.0, "max": 1.0}, "x": 3},
                         "interlocks": [{"name": "estop", "state": "armed"}, "junk"], "newer_field": [1, 2]})
    assert (reply.state, reply.rig) == ("running", "")
    assert list(reply.tunable) == ["kp"] and [row.name for row in reply.interlocks] == ["estop"]
    assert reply.model_extra == {"newer_field": [1, 2]}
