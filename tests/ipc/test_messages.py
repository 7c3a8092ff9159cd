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
