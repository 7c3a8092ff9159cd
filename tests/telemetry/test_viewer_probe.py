"""The viewer probe: a real viewer passes, a listener that never speaks is refused within
the timeout, and so is one that speaks something else; URLs are read as rerun reads them."""

from __future__ import annotations

import socket
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from runtime.errors import TelemetryError
from runtime.telemetry.viewer_probe import DEFAULT_VIEWER_PORT, check_viewer, viewer_address
from tests.telemetry.viewer import free_port, stand_in_viewer


class Listener:
    """Accepts connections on loopback; answers each with `answer` (None: never a word)."""

    def __init__(self, answer: bytes | None) -> None:
        self._sock = socket.create_server(("127.0.0.1", 0))
        self.url = f"rerun+http://127.0.0.1:{self._sock.getsockname()[1]}/proxy"
        self._answer, self._held = answer, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self._sock.accept()
            except OSError:
                return
            self._held.append(conn)
            if self._answer is not None:
                conn.sendall(self._answer)

    def close(self) -> None:
        self._sock.close()
        for conn in self._held:
            conn.close()


@pytest.fixture
def silent() -> Iterator[Listener]:
    listener = Listener(None)
    yield listener
    listener.close()


def test_a_listener_that_never_answers_is_refused_within_the_timeout(silent: Listener) -> None:
    with pytest.raises(TelemetryError, match=r"no rerun viewer answered at .* within 0.3 s"):
        check_viewer(silent.url, 0.3)


def test_a_listener_that_speaks_something_else_is_refused() -> None:
    listener = Listener(b"HTTP/1.1 400 Bad Request\r\n\r\n")
    try:
        with pytest.raises(TelemetryError, match="not with HTTP/2"):
            check_viewer(listener.url, 2.0)
    finally:
        listener.close()


def test_nothing_listening_is_refused_at_once() -> None:
    with pytest.raises(TelemetryError, match="no rerun viewer at .*refused"):
        check_viewer(f"rerun+http://127.0.0.1:{free_port()}/proxy", 2.0)


@pytest.mark.slow
def test_a_real_viewer_passes(tmp_path: Path) -> None:
    with stand_in_viewer(tmp_path / "received.rrd") as url:
        check_viewer(url, 5.0)


@pytest.mark.parametrize("url, address", [
    ("rerun+http://127.0.0.1:9877/proxy", ("127.0.0.1", 9877, False)),
    ("rerun+https://viewer.lab:443/proxy", ("viewer.lab", 443, True)),
    ("rerun://viewer.lab/proxy", ("viewer.lab", DEFAULT_VIEWER_PORT, True)),
])
def test_viewer_urls(url: str, address: tuple[str, int, bool]) -> None:
    assert viewer_address(url) == address


@pytest.mark.parametrize("url", ["http://127.0.0.1:9876/proxy", "rerun+http:///proxy",
                                 "rerun+http://127.0.0.1:99999/proxy"])
def test_bad_viewer_urls_are_refused_with_what_is_expected(url: str) -> None:
    with pytest.raises(TelemetryError, match="viewer URL"):
        viewer_address(url)
