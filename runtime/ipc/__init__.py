"""Command socket between the runtime and its clients.

- `runtime.ipc.protocol`: the wire format (newline-delimited JSON) and its validation.
- `runtime.ipc.client`: a blocking, thread-safe client (the console uses it).
- `runtime.ipc.server`: the asyncio server the runtime runs.

`protocol` and `client` import only the standard library and `runtime.errors`, so
the console can use them without pulling in the loop, numpy, textual or rerun.
This package imports none of its modules itself, for the same reason.
"""

from __future__ import annotations
