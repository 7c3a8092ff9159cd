"""Wire protocol between the runtime and its clients (the console, the CLI).

Newline-delimited JSON, UTF-8, one object per line, at most `MAX_LINE_BYTES` bytes
per line (not counting the newline).

Request: ``{"id": int >= 0, "cmd": str, "args": object}``
Reply:   ``{"id": same, "ok": true, "result": object}`` or
         ``{"id": same, "ok": false, "error": str}``

Every request is validated against the argument schema of its command: unknown
commands, unknown or missing keys, wrong types and non-finite numbers (NaN,
Infinity, or a literal like ``1e400`` that overflows) are refused with an
`IpcError` naming the field and what is allowed. Optional arguments are filled in
with their defaults, so a handler always sees every key of its command.

This module is stdlib-only on purpose: the console imports it.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from runtime.errors import IpcError

MAX_LINE_BYTES = 64 * 1024
"""Longest line (request or reply) either side accepts, newline not included."""

MAX_INT = 2**63 - 1
"""Largest magnitude an integer on the wire may have (ids and argument values)."""

_Check = Callable[[Any, str], Any]


# --------------------------------------------------------------------------- types


@dataclass(frozen=True)
class Request:
    """One command sent to the runtime.

    Attributes:
        id: chosen by the client, echoed in the reply; an integer >= 0.
        cmd: one of `COMMANDS`.
        args: the command's arguments, validated and with defaults filled in.
    """

    id: int
    cmd: str
    args: dict


@dataclass(frozen=True)
class Reply:
    """The runtime's answer to one request.

    Attributes:
        id: the request's id, or None when the request line could not be read.
        ok: True when the command succeeded.
        result: the command's result (ok true only).
        error: why the command failed (ok false only).
    """

    id: int | None
    ok: bool
    result: dict | None = None
    error: str | None = None


@dataclass(frozen=True)
class _Field:
    check: _Check
    required: bool = True
    default: Callable[[], Any] = lambda: None


# --------------------------------------------------------------------------- field checks


def _describe(value: Any) -> str:
    """Show a decoded JSON value briefly, for a message."""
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
        return f"{text} ({_json_type(value)})"
    if isinstance(value, _BadNumber):
        return f"{value.text} ({value.why})"
    return f"a {type(value).__name__}"


def _json_type(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, (int, float, _BadNumber)):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list):
        return "array"
    if isinstance(value, dict):
        return "object"
    return type(value).__name__


def _bad(field: str, allowed: str, value: Any) -> IpcError:
    return IpcError(f"bad request: {field!r} must be {allowed}, got {_describe(value)}")


def _text(value: Any, field: str) -> str:
    if not isinstance(value, str):
        raise _bad(field, "a string", value)
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        raise IpcError(f"bad request: {field!r} must be valid Unicode text (it holds a lone surrogate)") from None
    return value


def _name(value: Any, field: str) -> str:
    if not isinstance(value, str) or not value:
        raise _bad(field, "a non-empty string", value)
    return _text(value, field)


def _optional_name(value: Any, field: str) -> str | None:
    if value is None:
        return None
    if not isinstance(value, str) or not value:
        raise _bad(field, "a non-empty string or null", value)
    return _text(value, field)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _finite_number(value: Any, field: str) -> int | float:
    if not _is_number(value):
        raise _bad(field, "a finite number", value)
    if isinstance(value, int):
        if abs(value) > MAX_INT:
            raise _bad(field, f"a finite number of magnitude at most {MAX_INT}", value)
    elif not math.isfinite(value):
        raise _bad(field, "a finite number", value)
    return value


def _scalar(value: Any, field: str) -> str | int | float | bool | None:
    if value is None or isinstance(value, bool):
        return value
    if isinstance(value, str):
        return _text(value, field)
    if _is_number(value):
        return _finite_number(value, field)
    raise _bad(field, "a string, finite number, boolean or null", value)


def _overrides(value: Any, field: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise _bad(field, "an object mapping field paths to strings, numbers, booleans or null", value)
    out: dict[str, Any] = {}
    for key, item in value.items():
        if not _text(key, f"{field} key"):
            raise IpcError(f"bad request: {field!r} has an empty key; keys are field paths like 'plant.x'")
        out[key] = _scalar(item, f"{field}.{key}")
    return out


def _optional_number(value: Any, field: str) -> int | float | None:
    return None if value is None else _finite_number(value, field)


def _req(check: _Check) -> _Field:
    return _Field(check)


def _opt(check: _Check, default: Callable[[], Any]) -> _Field:
    return _Field(check, required=False, default=default)


ARG_SCHEMAS: dict[str, dict[str, _Field]] = {
    "status": {},
    "heartbeat": {"client": _req(_name)},
    "start": {
        "preset": _req(_name),
        "rig": _opt(_optional_name, lambda: None),
        "set": _opt(_overrides, dict),
        "save": _opt(_optional_name, lambda: None),
    },
    "stop": {},
    "abort": {},
    "set": {"path": _req(_name), "value": _req(_finite_number)},
    # the Tune preview: the model's prediction for a value before it is set (runtime/tune_preview.py)
    "analyze": {"path": _req(_name), "value": _req(_finite_number)},
    "estop": {"reason": _req(_text)},
    "reset": {},
    "connect_viewer": {"url": _opt(_optional_name, lambda: None)},
    "disconnect_viewer": {},
    "presets": {},
    # demos (runtime/demo): the playlists of presets/demos/, played by the runtime
    "demos": {},
    "demo": {
        "action": _req(_name),
        "name": _opt(_optional_name, lambda: None),
        "save_dir": _opt(_optional_name, lambda: None),
        "rounds": _opt(_optional_number, lambda: None),
    },
    "shutdown": {},
    # fault injection for tests and teaching (runtime/backends/faults.py)
    "inject": {
        "kind": _req(_name),
        "axis": _opt(_name, lambda: "motor"),
        "value": _opt(_optional_number, lambda: None),
        "at_s": _opt(_optional_number, lambda: None),
        "duration_s": _opt(_optional_number, lambda: None),
    },
    "clear_faults": {},
}
"""Argument schema of every command; keys not listed are refused."""

COMMANDS: frozenset[str] = frozenset(ARG_SCHEMAS)
"""Every command the runtime understands."""

_ALL_COMMANDS = ", ".join(sorted(COMMANDS))


# --------------------------------------------------------------------------- validation


def _request_id(value: Any) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= MAX_INT:
        raise _bad("id", f"an integer from 0 to {MAX_INT}", value)
    return value


def _command(value: Any) -> str:
    if not isinstance(value, str):
        raise _bad("cmd", f"a command name (one of {_ALL_COMMANDS})", value)
    if value not in COMMANDS:
        shown = value if len(value) <= 40 else value[:37] + "..."
        raise IpcError(f"bad request: 'cmd': unknown command {shown!r}; allowed: {_ALL_COMMANDS}")
    return value


def _check_keys(obj: dict, allowed: dict | tuple, prefix: str, what: str) -> None:
    unknown = sorted(str(k) for k in obj if k not in allowed)
    if unknown:
        names = ", ".join(repr(prefix + k) for k in unknown)
        listed = ", ".join(sorted(allowed)) or "none"
        raise IpcError(f"bad request: {names} not allowed in {what}; allowed keys: {listed}")


def validate_args(cmd: str, args: Any) -> dict:
    """Check a command's arguments against its schema and fill in defaults.

    Args:
        cmd: a command name, one of `COMMANDS`.
        args: the arguments as decoded from JSON.

    Returns:
        A new dict with every key of the command's schema.

    Raises:
        IpcError: the command is unknown or an argument is missing, unknown or of
            the wrong type; the message names the field and what is allowed.
    """
    schema = ARG_SCHEMAS.get(_command(cmd))
    assert schema is not None
    if not isinstance(args, dict):
        raise _bad("args", f"an object (the arguments of {cmd!r})", args)
    _check_keys(args, schema, "args.", f"the args of {cmd!r}")
    out: dict[str, Any] = {}
    for key, spec in schema.items():
        field = f"args.{key}"
        if key in args:
            out[key] = spec.check(args[key], field)
        elif spec.required:
            raise IpcError(f"bad request: command {cmd!r} needs {field!r}; "
                           f"its arguments are {', '.join(sorted(schema))}")
        else:
            out[key] = spec.default()
    return out


def _request_from_obj(obj: Any) -> Request:
    if not isinstance(obj, dict):
        raise IpcError(f"bad request: a request must be a JSON object with keys id, cmd, args; got {_json_type(obj)}")
    _check_keys(obj, ("args", "cmd", "id"), "", "a request")
    for key in ("id", "cmd", "args"):
        if key not in obj:
            raise IpcError(f"bad request: the request has no {key!r}; a request is "
                           '{"id": <int >= 0>, "cmd": <command>, "args": {...}}')
    req_id = _request_id(obj["id"])
    cmd = _command(obj["cmd"])
    return Request(req_id, cmd, validate_args(cmd, obj["args"]))


# --------------------------------------------------------------------------- JSON


class _BadNumber:
    """Stands in for a number literal the protocol refuses (NaN, Infinity, 1e400,
    an integer beyond `MAX_INT`), so the validator can name the field it sits in."""

    __slots__ = ("text", "why")

    def __init__(self, text: str, why: str = "not a finite number") -> None:
        self.text = text if len(text) <= 40 else f"{text[:24]}... ({len(text)} digits)"
        self.why = why

    def __repr__(self) -> str:
        return self.text


def _parse_constant(text: str) -> _BadNumber:
    return _BadNumber(text)


def _parse_float(text: str) -> float | _BadNumber:
    value = float(text)
    return value if math.isfinite(value) else _BadNumber(text)


def _parse_int(text: str) -> int | _BadNumber:
    too_big = _BadNumber(text, f"beyond the limit of {MAX_INT}")
    if len(text) > 20:
        return too_big
    value = int(text)
    return value if abs(value) <= MAX_INT else too_big


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise IpcError(f"duplicate key {key!r} in a JSON object")
        out[key] = value
    return out


def _refuse_bad_numbers(value: Any) -> None:
    """Raise if a _BadNumber sits anywhere in a decoded value (iteratively: no recursion)."""
    stack = [value]
    while stack:
        item = stack.pop()
        if isinstance(item, _BadNumber):
            raise IpcError(f"number {item.text} is not allowed: {item.why}")
        if isinstance(item, dict):
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)


def _loads(line: bytes, what: str) -> Any:
    """Parse one line of the protocol into a JSON value, strictly.

    Refused number literals come back as `_BadNumber` so that the validator can
    name their field.

    Raises:
        IpcError: too long, not UTF-8, not JSON, a duplicate key or nesting too deep.
    """
    if not isinstance(line, (bytes, bytearray, memoryview)):
        raise TypeError(f"a {what} line must be bytes, not {type(line).__name__}")
    line = bytes(line)
    if line.endswith(b"\n"):
        line = line[:-1]
    if len(line) > MAX_LINE_BYTES:
        raise IpcError(f"bad {what}: line is {len(line)} bytes; the limit is {MAX_LINE_BYTES}")
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise IpcError(f"bad {what}: not valid UTF-8 (byte {exc.start})") from None
    try:
        return json.loads(text, parse_constant=_parse_constant, parse_float=_parse_float,
                          parse_int=_parse_int, object_pairs_hook=_no_duplicates)
    except IpcError as exc:
        raise IpcError(f"bad {what}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise IpcError(f"bad {what}: not valid JSON: {exc.msg} at column {exc.colno}") from None
    except RecursionError:
        raise IpcError(f"bad {what}: JSON nested too deeply") from None
    except ValueError as exc:  # a number literal Python refuses to convert, say
        raise IpcError(f"bad {what}: not valid JSON: {exc}") from None


def _find_non_finite(value: Any, path: str = "result") -> str | None:
    if isinstance(value, float) and not math.isfinite(value):
        return f"{path} is {value}"
    if isinstance(value, dict):
        items = value.items()
    elif isinstance(value, (list, tuple)):
        items = ((str(i), v) for i, v in enumerate(value))
    else:
        return None
    for key, item in items:
        found = _find_non_finite(item, f"{path}.{key}")
        if found:
            return found
    return None


def _dumps(obj: dict, what: str) -> bytes:
    try:
        text = json.dumps(obj, ensure_ascii=True, allow_nan=False, separators=(",", ":"))
    except ValueError as exc:
        where = _find_non_finite(obj.get("result"))
        detail = f"{where}; JSON allows only finite numbers" if where else str(exc)
        raise IpcError(f"cannot encode {what}: {detail}") from None
    except (TypeError, RecursionError) as exc:
        raise IpcError(f"cannot encode {what}: {exc}") from None
    data = text.encode("ascii")
    if len(data) > MAX_LINE_BYTES:
        raise IpcError(f"cannot encode {what}: it is {len(data)} bytes; the limit is {MAX_LINE_BYTES}")
    return data + b"\n"


# --------------------------------------------------------------------------- public codec


def encode_request(req: Request) -> bytes:
    """Validate a request and encode it as one line.

    Args:
        req: the request; its args are checked against the command's schema.

    Returns:
        The JSON line, newline included, with defaults filled into args.

    Raises:
        IpcError: the request does not follow the protocol (message names the field).
    """
    valid = _request_from_obj({"id": req.id, "cmd": req.cmd, "args": req.args})
    return _dumps({"id": valid.id, "cmd": valid.cmd, "args": valid.args}, f"request {req.cmd!r}")


def decode_request(line: bytes) -> Request:
    """Parse and validate one request line.

    Args:
        line: the raw bytes of the line, with or without its trailing newline.

    Returns:
        The request, its args validated and with defaults filled in.

    Raises:
        IpcError: the line is too long, not UTF-8, not JSON, not an object, or the
            id, command or arguments are not allowed; the message names the field
            and what is allowed.
    """
    return _request_from_obj(_loads(line, "request"))


def _check_reply(rep: Reply) -> None:
    if rep.id is not None and (not isinstance(rep.id, int) or isinstance(rep.id, bool)
                               or not 0 <= rep.id <= MAX_INT):
        raise IpcError(f"bad reply: 'id' must be null or an integer from 0 to {MAX_INT}, "
                       f"got {_describe(rep.id)}")
    if rep.ok is True:
        if not isinstance(rep.result, dict) or rep.error is not None:
            raise IpcError("bad reply: a successful reply needs a 'result' object and no 'error'")
    elif rep.ok is False:
        if not isinstance(rep.error, str) or rep.result is not None:
            raise IpcError("bad reply: a failed reply needs an 'error' string and no 'result'")
    else:
        raise IpcError(f"bad reply: 'ok' must be true or false, got {_describe(rep.ok)}")


def encode_reply(rep: Reply) -> bytes:
    """Encode a reply as one line.

    Args:
        rep: the reply; ok true needs a result dict, ok false an error string.

    Returns:
        The JSON line, newline included.

    Raises:
        IpcError: the reply is inconsistent, holds a non-finite number or a value
            JSON cannot express, or is longer than `MAX_LINE_BYTES`.
    """
    _check_reply(rep)
    obj: dict[str, Any] = {"id": rep.id, "ok": rep.ok}
    if rep.ok:
        obj["result"] = rep.result
    else:
        obj["error"] = rep.error
    return _dumps(obj, "reply")


def decode_reply(line: bytes) -> Reply:
    """Parse and validate one reply line.

    Args:
        line: the raw bytes of the line, with or without its trailing newline.

    Returns:
        The reply.

    Raises:
        IpcError: the line does not hold a valid reply.
    """
    obj = _loads(line, "reply")
    try:
        _refuse_bad_numbers(obj)
    except IpcError as exc:
        raise IpcError(f"bad reply: {exc}") from None
    if not isinstance(obj, dict) or not isinstance(obj.get("ok"), bool):
        raise IpcError("bad reply: expected a JSON object with 'id', 'ok' and 'result' or 'error'")
    expected = ("id", "ok", "result") if obj["ok"] else ("error", "id", "ok")
    if sorted(obj) != list(expected):
        raise IpcError(f"bad reply: keys are {sorted(obj)}, expected {list(expected)}")
    rep = Reply(obj["id"], obj["ok"], obj.get("result"), obj.get("error"))
    _check_reply(rep)
    return rep


# --------------------------------------------------------------------------- framing


class LineSplitter:
    """Cut a byte stream into protocol lines, bounding memory to one line.

    A line longer than `limit` is discarded as it streams in and reported once, as
    None, when its newline arrives; the lines after it are unaffected.
    """

    def __init__(self, limit: int = MAX_LINE_BYTES) -> None:
        self.limit = limit
        self._buf = bytearray()
        self._discarding = False

    def feed(self, data: bytes) -> list[bytes | None]:
        """Add received bytes.

        Args:
            data: the next chunk of the stream.

        Returns:
            Each line completed by this chunk, without its newline, in order; None
            in place of a line that was longer than the limit.
        """
        self._buf += data
        out: list[bytes | None] = []
        while True:
            end = self._buf.find(b"\n")
            if end < 0:
                if len(self._buf) > self.limit:
                    self._discarding = True
                    self._buf.clear()
                return out
            line = bytes(self._buf[:end])
            del self._buf[: end + 1]
            too_long = self._discarding or len(line) > self.limit
            self._discarding = False
            out.append(None if too_long else line)

    @property
    def overflowing(self) -> bool:
        """True while a line longer than the limit is being discarded."""
        return self._discarding


# --------------------------------------------------------------------------- location


def default_socket_path() -> Path:
    """Where the runtime listens unless told otherwise.

    Returns:
        $MOTIONBENCH_SOCKET if set, else $XDG_RUNTIME_DIR/motionbench/runtime.sock,
        else /tmp/motionbench-<uid>/runtime.sock.
    """
    explicit = os.environ.get("MOTIONBENCH_SOCKET")
    if explicit:
        return Path(explicit).expanduser()
    runtime_dir = os.environ.get("XDG_RUNTIME_DIR")
    if runtime_dir:
        return Path(runtime_dir) / "motionbench" / "runtime.sock"
    return Path("/tmp") / f"motionbench-{os.getuid()}" / "runtime.sock"
