"""Wire protocol: round trips, refusals that name the field, and fuzzing."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from runtime.errors import IpcError
from runtime.ipc.protocol import (
    COMMANDS,
    MAX_INT,
    MAX_LINE_BYTES,
    LineSplitter,
    Reply,
    Request,
    decode_reply,
    decode_request,
    default_socket_path,
    encode_reply,
    encode_request,
)

FULL_ARGS: dict[str, dict] = {
    "status": {},
    "heartbeat": {"client": "console-1234"},
    "start": {"preset": "step_response", "rig": "sim", "set": {"plant.k": 1.5, "name": "x", "on": True,
                                                               "off": None, "n": -3},
              "save": "runs/a.rrd"},
    "stop": {},
    "abort": {},
    "set": {"path": "controller.kp", "value": 2.5},
    "analyze": {"path": "controller.velocity.kp", "value": 0.06},
    "estop": {"reason": "operator pressed E-stop"},
    "reset": {},
    "connect_viewer": {"url": "rerun+http://127.0.0.1:9876/proxy"},
    "disconnect_viewer": {},
    "presets": {},
    "shutdown": {},
    "inject": {"kind": "encoder_jump", "axis": "load", "value": 0.5, "at_s": 1.0, "duration_s": None},
    "clear_faults": {},
    "demos": {},
    "demo": {"action": "start", "name": "open-day", "save_dir": "/tmp/rec", "rounds": 2},
}


def line(obj: object) -> bytes:
    return json.dumps(obj).encode() + b"\n"


def req_line(cmd: str, args: object, req_id: object = 1) -> bytes:
    return line({"id": req_id, "cmd": cmd, "args": args})


def raw_req(cmd: str, args_json: str) -> bytes:
    return f'{{"id": 1, "cmd": "{cmd}", "args": {args_json}}}'.encode()


# --------------------------------------------------------------------------- round trips


def test_full_args_cover_every_command() -> None:
    assert set(FULL_ARGS) == COMMANDS


@pytest.mark.parametrize("cmd", sorted(COMMANDS))
def test_every_command_round_trips(cmd: str) -> None:
    req = Request(7, cmd, FULL_ARGS[cmd])
    data = encode_request(req)
    assert data.endswith(b"\n") and data.count(b"\n") == 1
    assert decode_request(data) == req
    assert decode_request(data.rstrip(b"\n")) == req  # newline optional


@pytest.mark.parametrize(("cmd", "args", "filled"), [
    ("start", {"preset": "p"}, {"preset": "p", "rig": None, "set": {}, "save": None}),
    ("start", {"preset": "p", "rig": None, "save": None}, {"preset": "p", "rig": None, "set": {}, "save": None}),
    ("connect_viewer", {}, {"url": None}),
    ("connect_viewer", {"url": None}, {"url": None}),
])
def test_optional_args_get_defaults(cmd: str, args: dict, filled: dict) -> None:
    assert decode_request(req_line(cmd, args)).args == filled
    assert decode_request(encode_request(Request(1, cmd, args))).args == filled


def test_int_value_and_large_ids_are_kept() -> None:
    req = decode_request(req_line("set", {"path": "a", "value": 3}, req_id=MAX_INT))
    assert req.id == MAX_INT and req.args["value"] == 3 and isinstance(req.args["value"], int)


def test_unicode_strings_round_trip() -> None:
    req = Request(1, "estop", {"reason": "Not-Aus gedrückt ⚠ 急停"})
    assert decode_request(encode_request(req)) == req


@pytest.mark.parametrize("rep", [
    Reply(3, True, {"state": "idle", "t_s": 1.25, "axes": [1, 2], "nested": {"x": None}}),
    Reply(3, True, {}),
    Reply(0, False, error="no preset named 'x'; available: a, b"),
    Reply(None, False, error="bad request: not valid JSON"),
])
def test_reply_round_trips(rep: Reply) -> None:
    assert decode_reply(encode_reply(rep)) == rep


# --------------------------------------------------------------------------- refusals


BAD_REQUESTS = [
    # (id, line, fragments the message must contain)
    ("nan", raw_req("set", '{"path": "a", "value": NaN}'), ["'args.value'", "finite", "NaN"]),
    ("infinity", raw_req("set", '{"path": "a", "value": Infinity}'), ["'args.value'", "finite"]),
    ("-infinity", raw_req("set", '{"path": "a", "value": -Infinity}'), ["'args.value'", "-Infinity"]),
    ("overflowing float", raw_req("set", '{"path": "a", "value": 1e400}'), ["'args.value'", "1e400"]),
    ("nan in set map", raw_req("start", '{"preset": "p", "set": {"a.b": NaN}}'), ["'args.set.a.b'", "NaN"]),
    ("nan as id", b'{"id": NaN, "cmd": "status", "args": {}}', ["'id'", "NaN"]),
    ("bool as number", req_line("set", {"path": "a", "value": True}), ["'args.value'", "finite number", "boolean"]),
    ("string as number", req_line("set", {"path": "a", "value": "1.0"}), ["'args.value'", "finite number"]),
    ("null as number", req_line("set", {"path": "a", "value": None}), ["'args.value'", "null"]),
    ("huge int value", req_line("set", {"path": "a", "value": 10**30}), ["'args.value'", str(MAX_INT)]),
    ("huge line", b'{"id": 1, "cmd": "estop", "args": {"reason": "' + b"x" * MAX_LINE_BYTES + b'"}}',
     ["line is", str(MAX_LINE_BYTES)]),
    ("non-object array", line([1, 2]), ["JSON object", "array"]),
    ("non-object string", line("status"), ["JSON object", "string"]),
    ("non-object null", b"null", ["JSON object", "null"]),
    ("unknown cmd", req_line("launch", {}), ["'cmd'", "unknown command", "launch", "status"]),
    ("cmd not a string", req_line(5, {}), ["'cmd'", "number"]),  # type: ignore[arg-type]
    ("unknown arg key", req_line("stop", {"force": True}), ["'args.force'", "allowed keys: none"]),
    ("unknown start key", req_line("start", {"preset": "p", "speed": 1}), ["'args.speed'", "preset, rig, save, set"]),
    ("unknown top key", line({"id": 1, "cmd": "status", "args": {}, "extra": 1}), ["'extra'", "args, cmd, id"]),
    ("missing args", line({"id": 1, "cmd": "status"}), ["'args'"]),
    ("missing id", line({"cmd": "status", "args": {}}), ["'id'"]),
    ("missing cmd", line({"id": 1, "args": {}}), ["'cmd'"]),
    ("missing required arg", req_line("set", {"path": "a"}), ["'args.value'", "needs"]),
    ("args not object", req_line("stop", [1]), ["'args'", "object", "array"]),
    ("negative id", req_line("status", {}, req_id=-1), ["'id'", "-1"]),
    ("float id", req_line("status", {}, req_id=1.5), ["'id'", "integer"]),
    ("bool id", req_line("status", {}, req_id=True), ["'id'", "boolean"]),
    ("string id", req_line("status", {}, req_id="1"), ["'id'", "string"]),
    ("null id", req_line("status", {}, req_id=None), ["'id'", "null"]),
    ("id beyond 2**63", req_line("status", {}, req_id=2**64), ["'id'", str(MAX_INT)]),
    ("5000-digit id", b'{"id": ' + b"9" * 5000 + b', "cmd": "status", "args": {}}', ["'id'", "digits"]),
    ("preset not string", req_line("start", {"preset": 3}), ["'args.preset'", "non-empty string"]),
    ("empty preset", req_line("start", {"preset": ""}), ["'args.preset'", "non-empty string"]),
    ("rig wrong type", req_line("start", {"preset": "p", "rig": 1}), ["'args.rig'", "string or null"]),
    ("save wrong type", req_line("start", {"preset": "p", "save": False}), ["'args.save'", "string or null"]),
    ("set not object", req_line("start", {"preset": "p", "set": [1]}), ["'args.set'", "object"]),
    ("set value list", req_line("start", {"preset": "p", "set": {"a": [1]}}), ["'args.set.a'", "array"]),
    ("set value object", req_line("start", {"preset": "p", "set": {"a": {}}}), ["'args.set.a'", "object"]),
    ("set empty key", req_line("start", {"preset": "p", "set": {"": 1}}), ["'args.set'", "empty key"]),
    ("path not string", req_line("set", {"path": None, "value": 1}), ["'args.path'", "null"]),
    ("client not string", req_line("heartbeat", {"client": 7}), ["'args.client'", "number"]),
    ("reason missing", req_line("estop", {}), ["'args.reason'"]),
    ("reason not string", req_line("estop", {"reason": 1}), ["'args.reason'", "string"]),
    ("url wrong type", req_line("connect_viewer", {"url": 5}), ["'args.url'"]),
    ("lone surrogate", raw_req("estop", '{"reason": "\\ud800"}'), ["'args.reason'", "surrogate"]),
    ("duplicate key", b'{"id": 1, "cmd": "status", "cmd": "shutdown", "args": {}}', ["duplicate key 'cmd'"]),
    ("bad json", b'{"id": 1, "cmd": ', ["not valid JSON"]),
    ("trailing data", req_line("status", {}).rstrip() + b" {}", ["not valid JSON"]),
    ("empty line", b"", ["not valid JSON"]),
    ("not utf-8", b'{"id": 1, "cmd": "\xff", "args": {}}', ["UTF-8"]),
    ("utf-16", '{"id": 1, "cmd": "status", "args": {}}'.encode("utf-16"), ["UTF-8"]),
    ("deep nesting", b"[" * 50_000, ["JSON"]),
]


@pytest.mark.parametrize(("data", "fragments"), [(d, f) for _, d, f in BAD_REQUESTS],
                         ids=[name for name, _, _ in BAD_REQUESTS])
def test_bad_request_refused_naming_field(data: bytes, fragments: list[str]) -> None:
    with pytest.raises(IpcError) as info:
        decode_request(data)
    message = str(info.value)
    assert message.startswith("bad request")
    for fragment in fragments:
        assert fragment in message


def test_really_deep_nesting_is_refused_cleanly() -> None:
    with pytest.raises(IpcError, match="nested too deeply"):
        decode_request(b"[" * (MAX_LINE_BYTES - 1))


def test_line_at_the_limit_is_accepted() -> None:
    head = b'{"id": 1, "cmd": "estop", "args": {"reason": "'
    tail = b'"}}'
    data = head + b"x" * (MAX_LINE_BYTES - len(head) - len(tail)) + tail
    assert len(data) == MAX_LINE_BYTES
    assert decode_request(data + b"\n").cmd == "estop"
    with pytest.raises(IpcError, match="limit"):
        decode_request(data[:-3] + b'x"}}')  # one byte more


@pytest.mark.parametrize(("req", "fragment"), [
    (Request(1, "nope", {}), "unknown command"),
    (Request(1, "set", {"path": "a", "value": float("nan")}), "'args.value'"),
    (Request(1, "set", {"path": "a", "value": float("inf")}), "'args.value'"),
    (Request(1, "set", {"path": "a", "value": 10**40}), "'args.value'"),
    (Request(1, "stop", {"x": 1}), "'args.x'"),
    (Request(-1, "stop", {}), "'id'"),
    (Request(1, "start", {"preset": "p", "set": {"a": (1, 2)}}), "'args.set.a'"),
    (Request(1, "estop", {"reason": "x" * MAX_LINE_BYTES}), "limit"),
])
def test_encode_request_refuses_what_decode_would(req: Request, fragment: str) -> None:
    with pytest.raises(IpcError, match=None) as info:
        encode_request(req)
    assert fragment in str(info.value)


@pytest.mark.parametrize(("rep", "fragment"), [
    (Reply(1, True, {"x": float("nan")}), "result.x is nan"),
    (Reply(1, True, {"a": [0.0, {"b": float("-inf")}]}), "result.a.1.b is -inf"),
    (Reply(1, True, {"x": object()}), "cannot encode reply"),
    (Reply(1, True, {"x": "y" * MAX_LINE_BYTES}), "limit"),
    (Reply(1, True, None), "result"),
    (Reply(1, False, None, None), "error"),
    (Reply(1, False, {"a": 1}, "x"), "error"),
    (Reply(-2, True, {}), "'id'"),
])
def test_encode_reply_refuses_bad_replies(rep: Reply, fragment: str) -> None:
    with pytest.raises(IpcError) as info:
        encode_reply(rep)
    assert fragment in str(info.value)


@pytest.mark.parametrize("data", [
    b'{"id": 1, "ok": true, "result": {"x": NaN}}',
    b'{"id": 1, "ok": true}',
    b'{"id": 1, "ok": true, "result": {}, "error": "x"}',
    b'{"id": 1, "ok": false, "error": 3}',
    b'{"id": 1, "ok": "yes", "result": {}}',
    b'{"id": "1", "ok": true, "result": {}}',
    b'{"id": 1, "ok": true, "result": []}',
    b"[]",
    b"not json",
])
def test_decode_reply_refuses_bad_replies(data: bytes) -> None:
    with pytest.raises(IpcError, match="bad reply"):
        decode_reply(data)


def test_decode_request_wants_bytes() -> None:
    with pytest.raises(TypeError):
        decode_request('{"id": 1, "cmd": "status", "args": {}}')  # type: ignore[arg-type]


# --------------------------------------------------------------------------- fuzzing

json_scalars = st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20)
json_values = st.recursive(
    json_scalars,
    lambda children: st.lists(children, max_size=5) | st.dictionaries(st.text(max_size=8), children, max_size=5),
    max_leaves=12,
)


shallow_values = (json_scalars | st.lists(json_scalars, max_size=3)
                  | st.dictionaries(st.text(max_size=6), json_scalars, max_size=3))


def request_like() -> st.SearchStrategy[object]:
    """Objects shaped like requests, mostly wrong somewhere."""
    keys = st.sampled_from(["client", "preset", "rig", "set", "save", "path", "value", "reason", "url", "x"])
    return st.fixed_dictionaries(
        {"id": st.integers(min_value=-5, max_value=2**70) | json_scalars,
         "cmd": st.sampled_from(sorted(COMMANDS)) | st.text(max_size=10),
         "args": st.dictionaries(keys, shallow_values, max_size=3) | json_scalars},
        optional={"extra": json_scalars},
    )


def check_decodes_or_refuses(data: bytes) -> None:
    try:
        req = decode_request(data)
    except IpcError:
        return
    assert isinstance(req, Request)
    assert isinstance(req.id, int) and not isinstance(req.id, bool) and 0 <= req.id <= MAX_INT
    assert req.cmd in COMMANDS
    assert isinstance(req.args, dict)
    assert decode_request(encode_request(req)) == req  # what was accepted is valid


FUZZ = settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(st.binary(max_size=300))
def test_fuzz_arbitrary_bytes(data: bytes) -> None:
    check_decodes_or_refuses(data)


@FUZZ
@given(json_values)
def test_fuzz_arbitrary_json_values(value: object) -> None:
    check_decodes_or_refuses(json.dumps(value).encode())  # allow_nan: NaN/Infinity literals too


@FUZZ
@given(request_like())
def test_fuzz_request_shaped_objects(value: object) -> None:
    check_decodes_or_refuses(json.dumps(value).encode())


@FUZZ
@given(request_like(), st.integers(min_value=0), st.binary(max_size=4))
def test_fuzz_mangled_request_bytes(value: object, cut: int, junk: bytes) -> None:
    data = json.dumps(value).encode()
    cut %= len(data) + 1
    check_decodes_or_refuses(data[:cut] + junk + data[cut:])


names = st.text(min_size=1, max_size=12).filter(lambda s: not any(0xD800 <= ord(c) <= 0xDFFF for c in s))
finite = st.floats(allow_nan=False, allow_infinity=False) | st.integers(min_value=-MAX_INT, max_value=MAX_INT)
scalars = st.none() | st.booleans() | finite | names
VALID_ARGS = {
    "status": st.just({}),
    "heartbeat": st.fixed_dictionaries({"client": names}),
    "start": st.fixed_dictionaries({"preset": names, "rig": st.none() | names,
                                    "set": st.dictionaries(names, scalars, max_size=4),
                                    "save": st.none() | names}),
    "stop": st.just({}),
    "abort": st.just({}),
    "set": st.fixed_dictionaries({"path": names, "value": finite}),
    "analyze": st.fixed_dictionaries({"path": names, "value": finite}),
    "estop": st.fixed_dictionaries({"reason": names | st.just("")}),
    "reset": st.just({}),
    "connect_viewer": st.fixed_dictionaries({"url": st.none() | names}),
    "disconnect_viewer": st.just({}),
    "presets": st.just({}),
    "shutdown": st.just({}),
    "inject": st.fixed_dictionaries({"kind": names, "axis": names, "value": st.none() | finite,
                                     "at_s": st.none() | finite, "duration_s": st.none() | finite}),
    "clear_faults": st.just({}),
    "demos": st.just({}),
    "demo": st.fixed_dictionaries({"action": names, "name": st.none() | names, "save_dir": st.none() | names,
                                   "rounds": st.none() | finite}),
}
valid_requests = st.sampled_from(sorted(COMMANDS)).flatmap(
    lambda cmd: st.builds(Request, st.integers(min_value=0, max_value=MAX_INT), st.just(cmd), VALID_ARGS[cmd]))


@FUZZ
@given(valid_requests)
def test_fuzz_valid_requests_round_trip(req: Request) -> None:
    assert decode_request(encode_request(req)) == req


@settings(FUZZ, max_examples=300)
@given(valid_requests.filter(lambda r: bool(r.args)), st.data())
def test_fuzz_one_arg_replaced_is_refused_naming_it(req: Request, data: st.DataObject) -> None:
    key = data.draw(st.sampled_from(sorted(req.args)))
    value = data.draw(shallow_values)
    args = dict(req.args, **{key: value})
    raw = json.dumps({"id": req.id, "cmd": req.cmd, "args": args}).encode()
    try:
        decoded = decode_request(raw)
    except IpcError as exc:
        assert f"'args.{key}" in str(exc)
    else:
        assert decoded.args[key] == value


# --------------------------------------------------------------------------- framing


def test_line_splitter_cuts_lines_across_chunks() -> None:
    splitter = LineSplitter(limit=10)
    assert splitter.feed(b"ab") == []
    assert splitter.feed(b"c\nde\n\nf") == [b"abc", b"de", b""]
    assert splitter.feed(b"g\n") == [b"fg"]


def test_line_splitter_reports_an_overlong_line_once_and_recovers() -> None:
    splitter = LineSplitter(limit=4)
    assert splitter.feed(b"123456") == [] and splitter.overflowing
    assert splitter.feed(b"789") == []
    assert splitter.feed(b"0\nok\n") == [None, b"ok"]
    assert not splitter.overflowing
    assert splitter.feed(b"12345\n1234\n") == [None, b"1234"]


# --------------------------------------------------------------------------- location


def test_default_socket_path_prefers_env(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("MOTIONBENCH_SOCKET", str(tmp_path / "x.sock"))
    monkeypatch.setenv("XDG_RUNTIME_DIR", "/run/user/1")
    assert default_socket_path() == tmp_path / "x.sock"


def test_default_socket_path_uses_xdg(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("MOTIONBENCH_SOCKET", raising=False)
    monkeypatch.setenv("XDG_RUNTIME_DIR", "/run/user/1")
    assert default_socket_path() == Path("/run/user/1/motionbench/runtime.sock")


def test_default_socket_path_falls_back_to_tmp(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("MOTIONBENCH_SOCKET", raising=False)
    monkeypatch.delenv("XDG_RUNTIME_DIR", raising=False)
    assert default_socket_path() == Path(f"/tmp/motionbench-{os.getuid()}/runtime.sock")


# --------------------------------------------------------------------------- import hygiene


def test_console_side_modules_import_only_stdlib_and_pydantic() -> None:
    # pydantic declares the messages (runtime/ipc/messages.py); the console has it through runtime.config
    code = ("import sys, runtime.ipc.protocol, runtime.ipc.client\n"
            "heavy = sorted(m for m in sys.modules if m.split('.')[0] in "
            "{'numpy', 'scipy', 'textual', 'rerun', 'control', 'yaml', 'pysoem', 'asyncio'})\n"
            "ours = sorted(m for m in sys.modules if m.startswith('runtime'))\n"
            "print(heavy, ours)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=10, check=True)
    assert out.stdout.strip() == "[] ['runtime', 'runtime.errors', 'runtime.ipc', 'runtime.ipc.client', " \
                                 "'runtime.ipc.messages', 'runtime.ipc.protocol']"
