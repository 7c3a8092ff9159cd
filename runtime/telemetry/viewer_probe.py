"""Is a rerun viewer answering at a URL? Asked with a deadline, before rerun is told to connect.

rerun's gRPC sink connects in the background and never gives up: to a listener that
accepts TCP but never speaks (a hung viewer, a wrong port held by another program) its
flush and disconnect block for ever, and with them the thread that asked. A viewer is a
gRPC server, so it opens every connection with an HTTP/2 SETTINGS frame (RFC 9113,
section 3.4); this probe sends the client preface and waits for that frame, within a
timeout, and refuses the URL when it does not come.
"""

from __future__ import annotations

import socket
import ssl
import time
from urllib.parse import urlsplit

from runtime.errors import TelemetryError

DEFAULT_VIEWER_PORT = 9876
"""rerun's default gRPC port."""

_CLIENT_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n"
_EMPTY_SETTINGS = b"\x00\x00\x00\x04\x00\x00\x00\x00\x00"  # length 0, type 4 (SETTINGS), stream 0
_FRAME_HEADER_BYTES = 9
_SETTINGS_TYPE = 0x4
_SCHEMES = {"rerun": True, "rerun+https": True, "rerun+http": False}  # scheme -> TLS


def viewer_address(url: str) -> tuple[str, int, bool]:
    """Host, port and whether TLS is used, from a rerun viewer URL.

    Raises:
        TelemetryError: the URL is not `rerun://`, `rerun+http://` or `rerun+https://` with a host.
    """
    parts = urlsplit(url)
    if parts.scheme not in _SCHEMES or not parts.hostname:
        raise TelemetryError(f"viewer URL {url!r}: expected rerun+http://HOST:PORT/proxy "
                             "(or rerun:// / rerun+https:// for TLS)")
    try:
        port = parts.port or DEFAULT_VIEWER_PORT
    except ValueError:
        raise TelemetryError(f"viewer URL {url!r}: the port must be a number 1..65535") from None
    return parts.hostname, port, _SCHEMES[parts.scheme]


def check_viewer(url: str, timeout_s: float) -> None:
    """Return once a gRPC server at `url` has answered the HTTP/2 handshake.

    Raises:
        TelemetryError: nothing listens there, or it did not answer within `timeout_s`
            (the message says which and what to do).
    """
    host, port, tls = viewer_address(url)
    deadline = time.monotonic() + timeout_s
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as raw:
            sock = _wrap_tls(raw, host) if tls else raw
            _await_settings(sock, deadline)
    except TimeoutError:
        raise TelemetryError(f"no rerun viewer answered at {url} within {timeout_s:g} s: something "
                             "accepts connections there but does not speak gRPC; start `rerun` "
                             "or give the URL of a running viewer") from None
    except OSError as exc:  # ssl.SSLError included
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise TelemetryError(f"no rerun viewer at {url}: {why}; "
                             "start `rerun` or give the URL of a running viewer") from None


def _wrap_tls(raw: socket.socket, host: str) -> socket.socket:
    # only the handshake is probed here; rerun itself checks the certificate when it connects
    context = ssl.create_default_context()
    context.check_hostname = False
    context.verify_mode = ssl.CERT_NONE
    context.set_alpn_protocols(["h2"])
    return context.wrap_socket(raw, server_hostname=host)


def _await_settings(sock: socket.socket, deadline: float) -> None:
    sock.sendall(_CLIENT_PREFACE + _EMPTY_SETTINGS)
    header = b""
    while len(header) < _FRAME_HEADER_BYTES:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise TimeoutError
        sock.settimeout(remaining)
        chunk = sock.recv(_FRAME_HEADER_BYTES - len(header))
        if not chunk:
            raise ConnectionResetError(0, "the connection was closed without an HTTP/2 answer")
        header += chunk
    if header[3] != _SETTINGS_TYPE:
        raise ConnectionError(0, f"it answered, but not with HTTP/2 (first bytes {header!r})")
