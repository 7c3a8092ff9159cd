"""The messages of the command socket, declared once (pydantic, strict, no NaN or infinity).

Each command's arguments are a model here (`ARGS`); the server's handler receives the
validated model, the client validates what it sends with the same model, and the shell
verbs and the console read the replies through the result models below. A field's type
carries what it allows in words (`allowing`), so a refusal names the field, what is
allowed and what came (`refusal`), in the words the protocol has always used.

Imports only pydantic, the standard library and `runtime.errors`: the console imports it.
"""

from __future__ import annotations

import json
import math
from typing import Annotated, Any, Callable, Union

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    PlainValidator,
    ValidationError,
    WrapValidator,
    model_validator,
)
from pydantic_core import PydanticCustomError

MAX_INT = 2**63 - 1
"""Largest magnitude an integer on the wire may have (ids and argument values)."""


# --------------------------------------------------------------------------- field types


def allowing(allowed: str) -> WrapValidator:
    """A field type's refusal in words: any failure inside it says `must be <allowed>`
    (a lone surrogate keeps its own words)."""

    def check(value: Any, handler: Callable[[Any], Any]) -> Any:
        try:
            return handler(value)
        except ValidationError as exc:
            if any(err["type"] == "surrogate" for err in exc.errors()):
                raise PydanticCustomError("surrogate", "holds a lone surrogate") from None
            raise PydanticCustomError("not_allowed", "must be {allowed}", {"allowed": allowed}) from None

    return WrapValidator(check)


def allowing_object(allowed: str) -> WrapValidator:
    """An object's refusal in words when it is no object; its items name their own key."""

    def check(value: Any, handler: Callable[[Any], Any]) -> Any:
        if not isinstance(value, dict):
            raise PydanticCustomError("not_allowed", "must be {allowed}", {"allowed": allowed})
        return handler(value)

    return WrapValidator(check)


def _unicode(value: str) -> str:
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        raise PydanticCustomError("surrogate", "holds a lone surrogate") from None
    return value


def _finite_number(value: Any) -> int | float:
    # a plain check: pydantic's strict float takes an int of any size (10**40 becomes 1e40)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise PydanticCustomError("not_allowed", "must be {allowed}", {"allowed": "a finite number"})
    if isinstance(value, int) and abs(value) > MAX_INT:
        raise PydanticCustomError("not_allowed", "must be {allowed}",
                                  {"allowed": f"a finite number of magnitude at most {MAX_INT}"})
    if isinstance(value, float) and not math.isfinite(value):
        raise PydanticCustomError("not_allowed", "must be {allowed}", {"allowed": "a finite number"})
    return value


def _path_key(value: str) -> str:
    if not value:
        raise PydanticCustomError("empty_key", "has an empty key; keys are field paths like 'plant.x'")
    return value


Text = Annotated[str, AfterValidator(_unicode), allowing("a string")]
Name = Annotated[str, Field(min_length=1), AfterValidator(_unicode), allowing("a non-empty string")]
OptionalName = Annotated[Union[Annotated[str, Field(min_length=1), AfterValidator(_unicode)], None],
                         allowing("a non-empty string or null")]
FiniteNumber = Annotated[Union[int, float], PlainValidator(_finite_number)]
OptionalNumber = Annotated[Union[FiniteNumber, None], allowing("a finite number or null")]
Scalar = Annotated[Union[None, bool, Annotated[str, AfterValidator(_unicode)], FiniteNumber],
                   allowing("a string, finite number, boolean or null")]
PathKey = Annotated[str, AfterValidator(_unicode), AfterValidator(_path_key)]
Overrides = Annotated[dict[PathKey, Scalar],
                      allowing_object("an object mapping field paths to strings, numbers, booleans or null")]


class Message(BaseModel):
    """Base of every message: no unknown keys, no coercion, no NaN or infinity."""

    # defer_build: a model is compiled at its first use, so that a shell's `motionbench estop`
    # compiles the E-stop's models only, not every command's, before its line goes out
    model_config = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False, frozen=True, defer_build=True)


# --------------------------------------------------------------------------- requests


class NoArgs(Message):
    """A command without arguments."""


class HeartbeatArgs(Message):
    client: Name  # the console's name; its silence is watched once it heartbeats


class StartArgs(Message):
    preset: Name  # a preset's name or path
    rig: OptionalName = None  # must be the runtime's own rig when given
    set: Overrides = Field(default_factory=dict)  # field path -> value, as `--set`
    save: OptionalName = None  # the recording's path


class SetArgs(Message):
    path: Name  # a tunable's field path
    value: FiniteNumber


class AnalyzeArgs(Message):
    """The Tune preview: the model's prediction for a value before it is set (runtime/design/preview.py)."""

    path: Name  # a tunable's field path
    value: FiniteNumber


class EstopArgs(Message):
    reason: Text  # shown in the trip and the status' last_estop


class ViewerArgs(Message):
    url: OptionalName = None  # None: the default viewer


class DemoArgs(Message):
    action: Name  # start, stop, ...: runtime/demo/host.py
    name: OptionalName = None
    save_dir: OptionalName = None
    rounds: OptionalNumber = None


class InjectArgs(Message):
    kind: Name  # runtime/backends/faults.py
    axis: Name = "motor"
    value: OptionalNumber = None
    at_s: OptionalNumber = None
    duration_s: OptionalNumber = None


ARGS: dict[str, type[Message]] = {
    "status": NoArgs,
    "heartbeat": HeartbeatArgs,
    "start": StartArgs,
    "stop": NoArgs,
    "abort": NoArgs,
    "set": SetArgs,
    "analyze": AnalyzeArgs,
    "estop": EstopArgs,
    "reset": NoArgs,
    "connect_viewer": ViewerArgs,
    "disconnect_viewer": NoArgs,
    "presets": NoArgs,
    # demos (runtime/demo): the playlists of presets/demos/, played by the runtime
    "demos": NoArgs,
    "demo": DemoArgs,
    "shutdown": NoArgs,
    # fault injection for tests and teaching (runtime/backends/faults.py)
    "inject": InjectArgs,
    "clear_faults": NoArgs,
}
"""The arguments of every command; keys a model does not declare are refused."""


# --------------------------------------------------------------------------- envelopes


RequestId = Annotated[int, Field(ge=0, le=MAX_INT), allowing(f"an integer from 0 to {MAX_INT}")]


class RequestLine(Message):
    """``{"id": int >= 0, "cmd": str, "args": object}``; `args` is checked against `ARGS[cmd]`."""

    id: RequestId  # chosen by the client, echoed in the reply
    cmd: Annotated[str, allowing("a command name (one of " + ", ".join(sorted(ARGS)) + ")")]
    args: Any


class ReplyLine(Message):
    """``{"id", "ok": true, "result": object}`` or ``{"id", "ok": false, "error": str}``."""

    id: Annotated[Union[Annotated[int, Field(ge=0, le=MAX_INT)], None],
                  allowing(f"null or an integer from 0 to {MAX_INT}")]  # null: the request was unreadable
    ok: Annotated[bool, allowing("true or false")]
    result: Annotated[Union[dict[str, Any], None], allowing("an object or null")] = None
    error: Annotated[Union[str, None], allowing("a string or null")] = None

    @model_validator(mode="after")
    def _one_of_result_or_error(self) -> ReplyLine:
        if self.ok and (self.result is None or self.error is not None):
            raise PydanticCustomError("inconsistent", "a successful reply needs a 'result' object and no 'error'")
        if not self.ok and (self.error is None or self.result is not None):
            raise PydanticCustomError("inconsistent", "a failed reply needs an 'error' string and no 'result'")
        return self


# --------------------------------------------------------------------------- refusals in words


def describe(value: Any) -> str:
    """A decoded JSON value, briefly, for a message."""
    if isinstance(value, list):
        return f"an array of {len(value)} item(s)"
    if isinstance(value, dict):
        return f"an object with {len(value)} key(s)"
    if isinstance(value, str):
        text = json.dumps(value if len(value) <= 60 else value[:57] + "...")
        return f"{text} (string)"
    if value is None or isinstance(value, (bool, int, float)):
        text = json.dumps(value) if not isinstance(value, float) or math.isfinite(value) else repr(value)
        text = text if len(text) <= 60 else text[:57] + "..."
        return f"{text} ({json_type(value)})"
    if hasattr(value, "why") and hasattr(value, "text"):  # a refused number literal (protocol._BadNumber)
        return f"{value.text} ({value.why})"
    return f"a {type(value).__name__}"


def json_type(value: Any) -> str:
    """The JSON name of a decoded value's type."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, (int, float)) or hasattr(value, "why"):
        return "number"
    for kind, name in ((str, "string"), (list, "array"), (dict, "object")):
        if isinstance(value, kind):
            return name
    return type(value).__name__


def refusal(exc: ValidationError, prefix: str, what: str, subject: str, fields: list[str]) -> str:
    """The first problem of a validation in the protocol's words.

    Args:
        exc: pydantic's account.
        prefix: the path of the validated object on the wire ("args." for arguments).
        what: the object, for messages ("the args of 'start'").
        subject: who needs a missing field ("command 'start'").
        fields: the object's declared keys, to list what is allowed.
    """
    errors = exc.errors()
    extra = sorted(str(err["loc"][0]) for err in errors if err["type"] == "extra_forbidden")
    listed = ", ".join(sorted(fields)) or "none"
    if extra:
        names = ", ".join(repr(prefix + name) for name in extra)
        return f"{names} not allowed in {what}; allowed keys: {listed}"
    err = errors[0]
    field = prefix + ".".join(str(part) for part in err["loc"] if part != "[key]")
    if err["type"] == "missing":
        return f"{subject} needs {field!r}; its arguments are {listed}"
    if err["type"] == "surrogate":
        return f"{field!r} must be valid Unicode text (it holds a lone surrogate)"
    if err["type"] == "empty_key":
        return f"{field[:field.rfind('.')]!r} {err['msg']}"
    if err["type"] == "inconsistent":
        return str(err["msg"])
    if err["type"] == "model_type":  # the object itself is no JSON object
        return f"{prefix.rstrip('.')!r} must be an object ({what}), got {describe(err['input'])}"
    if err["type"] == "not_allowed":
        return f"{field!r} must be {err['ctx']['allowed']}, got {describe(err['input'])}"
    return f"{field!r}: {err['msg']}, got {describe(err['input'])}"
