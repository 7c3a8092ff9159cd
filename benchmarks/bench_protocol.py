"""Cost of one request on the command socket's protocol, per message (issue 12.2).

The E-stop and the heartbeat are decoded on the server's event loop before anything
else happens to them, so their decode is part of the E-stop's latency. Printed beside
two floors: a bare `json.loads` of the same line, and the strict stdlib parse the
protocol starts with (NaN/Infinity/huge integers marked, duplicate keys refused).
Optionally, `--old FILE` times an earlier protocol module (a copy of
runtime/ipc/protocol.py, e.g. `git show <rev>:runtime/ipc/protocol.py > old.py`).

    python benchmarks/bench_protocol.py [--old old_protocol.py]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import timeit
from types import ModuleType
from typing import Callable

from runtime.ipc import protocol

LINES = {
    "estop": b'{"id":17,"cmd":"estop","args":{"reason":"operator pressed ctrl+e"}}\n',
    "heartbeat": b'{"id":18,"cmd":"heartbeat","args":{"client":"console-4242"}}\n',
    "start": b'{"id":19,"cmd":"start","args":{"preset":"velocity-pi","set":{"controller.velocity.kp":0.05}}}\n',
}


def per_call_us(fn: Callable[[], object], windows: int = 60) -> float:
    """Best of many short windows (a few ms each): on a shared machine the shortest is the
    one nobody else's process interrupted."""
    number = 200
    return min(timeit.repeat(fn, number=number, repeat=windows)) / number * 1e6


def load_module(path: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location("old_protocol", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", help="an earlier copy of runtime/ipc/protocol.py to time beside")
    args = parser.parse_args()
    old = load_module(args.old) if args.old else None
    reply = protocol.Reply(17, True, {"reason": "operator", "received_s": 1234.5, "latched_s": 1234.5002})
    print(f"{'message':10s} {'json.loads':>11s} {'strict parse':>13s} {'decode_request':>15s}"
          + (f" {'old decode':>11s}" if old else "") + "   (us per message, best of 60 windows)")
    for name, line in LINES.items():
        bare = per_call_us(lambda: json.loads(line))
        strict = per_call_us(lambda: protocol._loads(line, "request"))
        new = per_call_us(lambda: protocol.decode_request(line))
        row = f"{name:10s} {bare:11.2f} {strict:13.2f} {new:15.2f}"
        if old is not None:
            row += f" {per_call_us(lambda: old.decode_request(line)):11.2f}"
        print(row + f"   {new / bare:4.1f}x the bare json.loads floor")
    enc = per_call_us(lambda: protocol.encode_reply(reply))
    dumps = per_call_us(lambda: json.dumps({"id": 17, "ok": True, "result": reply.result}))
    print(f"{'estop reply':10s} encode_reply {enc:.2f} us beside a bare json.dumps {dumps:.2f} us")


if __name__ == "__main__":
    main()
