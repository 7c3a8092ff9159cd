"""Command socket between the runtime and its clients.

- `runtime.ipc.messages`: every command's arguments and the reply envelope (pydantic).
- `runtime.ipc.status`: the status reply and its interlock list (pydantic).
- `runtime.ipc.protocol`: the wire format (newline-delimited JSON) and its validation.
- `runtime.ipc.client`: a blocking, thread-safe client (the console uses it).
- `runtime.ipc.socket_server`: the asyncio server the runtime runs.

All but `server` import only the standard library, pydantic and `runtime.errors`, so
the console can use them without pulling in the loop, numpy, textual or rerun.
This package imports none of its modules itself, for the same reason.
"""

from __future__ import annotations
