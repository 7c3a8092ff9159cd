"""Operator presence (console/presence.py): the console heartbeats only while its
terminal answers and its tmux session has a client.

End to end: a console on a real pty, attached to a real runtime on the default rig
(heartbeat_timeout_s 0.5), whose terminal stops reading, loses the run to a safe
stop within heartbeat_timeout_s + 0.5 s; a console in tmux whose client detaches does
the same. The bound is measured on the runtime's own clock (the run time of the trip
against the run time seen just after the freeze): a loaded test process only sees the
freeze later, which shortens the measured interval, never lengthens it."""

from __future__ import annotations

import os
import shutil
import stat
import threading
import time
from pathlib import Path
from typing import Callable, Iterator

import pytest

from console.presence import OperatorPresence, SessionWatch, TerminalRoundTrip, screen_attached, tmux_attached
from runtime.config.load import presets_dir
from runtime.ipc.priority import raise_heartbeat_thread
from runtime.ipc.client import RuntimeClient
from tests.console.conftest import RuntimeProcess, StatusWatch
from tests.console.pty_terminal import FakeTerminal
from tests.console.terminal import Tmux, client_env, console_command, console_env, stop_servers, wait_for_screen

DEFAULT_RIG = presets_dir() / "rigs" / "sim-paper.yaml"
HEARTBEAT_TIMEOUT_S = 0.5  # the default rig's; asserted below
BOUND_S = HEARTBEAT_TIMEOUT_S + 0.5
HOME, DOWN = "\x1b[H", "\x1b[B"
needs_tmux = pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed (.ci/run installs it)")


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


# -- the parts ---------------------------------------------------------------------


def test_the_terminal_counts_as_reachable_only_while_answers_come_in_time() -> None:
    clock = Clock()
    trip = TerminalRoundTrip(lambda text: None, window_s=0.3, clock=clock)
    assert trip.absence() == "the terminal has not answered yet"  # no heartbeat before the first proof
    trip.sent()
    clock.now += 0.1
    trip.answered()
    assert trip.absence() is None
    clock.now += 1.0  # no query sent meanwhile (the console itself starved): not the terminal's silence
    assert trip.absence() is None
    trip.sent()
    clock.now += 0.05
    trip.sent()  # a second query does not restart the wait
    clock.now += 0.26
    assert "has not answered for 0.31 s (limit 0.30 s)" in trip.absence()
    trip.answered()
    assert trip.absence() is None


class Detached(SessionWatch):
    def __init__(self, detached: str | None) -> None:
        super().__init__({})
        self.detached = detached


@pytest.mark.parametrize(("detached", "policy", "absent"), [
    (None, "safe_stop", False),
    ("the tmux session has no client attached", "safe_stop", True),
    ("the tmux session has no client attached", "continue", False),
])
def test_a_detached_session_is_an_absent_operator_unless_the_policy_continues(
        detached: str | None, policy: str, absent: bool) -> None:
    clock = Clock()
    round_trip = TerminalRoundTrip(lambda text: None, clock=clock)
    round_trip.answered()
    presence = OperatorPresence(round_trip, Detached(detached))
    presence.detach_policy = policy
    assert (presence.absence() is not None) == absent
    round_trip.sent()
    clock.now += 1.0  # a silent terminal is absence whatever the policy
    assert presence.absence() is not None


def test_screen_attached_reads_the_sockets_owner_execute_bit(tmp_path: Path) -> None:
    socket = tmp_path / "1234.pts-0.bench"
    socket.touch()
    environ = {"STY": socket.name, "SCREENDIR": str(tmp_path)}
    socket.chmod(stat.S_IRUSR | stat.S_IWUSR | stat.S_IXUSR)
    assert screen_attached(environ) is True
    socket.chmod(stat.S_IRUSR | stat.S_IWUSR)
    assert screen_attached(environ) is False
    assert screen_attached({"STY": "nothing-there", "SCREENDIR": str(tmp_path)}) is None
    assert screen_attached({}) is None


@needs_tmux
def test_tmux_attached_asks_the_panes_session(tmp_path: Path) -> None:
    term = Tmux(f"mb-presence-{os.getpid()}", {})
    try:
        term.open("first", ["sleep", "600"], tmp_path)
        pane_env = {"TMUX": f"{tmux_socket(term)},0,0", "TMUX_PANE": term.run("display-message", "-p", "-t",
                                                                               "e2e:first", "#{pane_id}").strip()}
        assert tmux_attached(pane_env) is False
        term.attach(tmp_path)
        wait_for_screen(lambda: str(tmux_attached(pane_env)), lambda s: s == "True", "the client attached", 10)
        assert tmux_attached({}) is None
    finally:
        term.kill()


# -- end to end --------------------------------------------------------------------


def tmux_socket(term: Tmux) -> str:
    return term.run("display-message", "-p", "-t", "e2e", "#{socket_path}").strip()


@pytest.fixture
def default_runtime(tmp_path: Path) -> Iterator[RuntimeProcess]:
    """A runtime on the default rig (its 0.5 s heartbeat timeout), killed on every path."""
    assert f"heartbeat_timeout_s: {HEARTBEAT_TIMEOUT_S}" in DEFAULT_RIG.read_text()
    server = RuntimeProcess(tmp_path, rig=DEFAULT_RIG)
    try:
        yield server
    finally:
        server.close()


def start_velocity_pi(keys: Callable[..., None], runtime: StatusWatch) -> None:
    """Type the keys that start velocity-pi (presets folder: position-cascade, velocity-pi)."""
    runtime.wait_status(lambda s: s["live"]["heartbeat_required"] == 1.0, timeout_s=30)  # the console heartbeats
    keys("1", HOME, DOWN, "s")
    runtime.wait_status(lambda s: s["state"] == "running" and s.get("run", {}).get("preset") == "velocity-pi",
                        timeout_s=30)


def assert_runs_on(runtime: StatusWatch, run_time_s: float = 1.0) -> None:
    """The run reaches `run_time_s` of run time untripped."""
    status = runtime.wait_status(lambda s: s["live"]["run_time_s"] >= run_time_s or s["run"]["ended"], timeout_s=30)
    assert status["state"] == "running", status.get("run")


def assert_safe_stop_within_bound(runtime: StatusWatch, freeze: Callable[[], object]) -> None:
    """`freeze()` silences the operator during the run; the trip follows within BOUND_S of run time."""
    freeze()
    frozen_at_s = runtime.status()["live"]["run_time_s"]
    status = runtime.wait_status(lambda s: s["run"]["ended"], timeout_s=30)
    trip = status["run"]["trips"][0]
    assert trip["interlock"] == "console_heartbeat", status["run"]
    status = runtime.wait_status(lambda s: not s["live"]["torque_on"], timeout_s=30)  # braked, then torque off
    assert status["state"] == "tripped"
    assert trip["time_s"] - frozen_at_s <= BOUND_S, (trip, frozen_at_s)
    assert "operator link silent for" in "\n".join(status["log"])


@pytest.mark.slow
@pytest.mark.rt
def test_a_console_whose_terminal_stops_reading_loses_the_run_to_a_safe_stop(
        default_runtime: RuntimeProcess, tmp_path: Path) -> None:
    env, _ = console_env(tmp_path, term="xterm-256color")
    env = {key: value for key, value in os.environ.items() if key not in ("TMUX", "TMUX_PANE", "STY")} | env
    command = [*console_command(), "console", "--attach", str(default_runtime.socket), "--no-save",
               "--set", "duration_s=60"]
    terminal = FakeTerminal(command, env, tmp_path)
    try:
        start_velocity_pi(lambda *keys: [terminal.type(k) for k in keys], default_runtime)
        assert_runs_on(default_runtime)  # while the terminal answers
        assert_safe_stop_within_bound(default_runtime, terminal.stop_reading)
        assert terminal.answers > 0  # it was the round trip that kept the run going
    finally:
        terminal.close()


def realtime_allowed() -> bool:
    """Whether this machine lets a thread take SCHED_RR (tried in a thread that then ends)."""
    got: list[str] = []
    thread = threading.Thread(target=lambda: got.append(raise_heartbeat_thread()))
    thread.start()
    thread.join()
    return got == ["SCHED_RR 1"]


def round_robin_threads(pid: int) -> int:
    """How many threads of process `pid` run SCHED_RR."""
    policies = []
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            policies.append(os.sched_getscheduler(int(tid)) & ~os.SCHED_RESET_ON_FORK)
        except OSError:  # the thread ended meanwhile
            pass
    return policies.count(os.SCHED_RR)


@pytest.mark.slow
@pytest.mark.rt
def test_the_heartbeats_path_runs_above_normal_load(default_runtime: RuntimeProcess, tmp_path: Path) -> None:
    """Starvation is not absence: the runtime's event loop (its main thread) and the
    console's four presence threads (query, input, writer, heartbeat) run SCHED_RR 1, so
    normal-priority load cannot hold the heartbeat up (bench_presence measures it)."""
    if not realtime_allowed():
        pytest.skip("this machine does not allow SCHED_RR (no CAP_SYS_NICE or RLIMIT_RTPRIO)")
    env, _ = console_env(tmp_path, term="xterm-256color")
    env = {key: value for key, value in os.environ.items() if key not in ("TMUX", "TMUX_PANE", "STY")} | env
    terminal = FakeTerminal([*console_command(), "console", "--attach", str(default_runtime.socket), "--no-save"],
                            env, tmp_path)
    try:
        default_runtime.wait_status(lambda s: s["live"]["heartbeat_required"] == 1.0, timeout_s=60)
        assert os.sched_getscheduler(default_runtime.proc.pid) & ~os.SCHED_RESET_ON_FORK == os.SCHED_RR
        assert round_robin_threads(default_runtime.proc.pid) == 1  # the event loop only: its workers are normal
        assert round_robin_threads(terminal.proc.pid) == 4
    finally:
        terminal.close()


@pytest.mark.slow
@pytest.mark.rt
@needs_tmux
def test_a_console_in_tmux_whose_client_detaches_loses_the_run_to_a_safe_stop(tmp_path: Path) -> None:
    env, sock = console_env(tmp_path, term="xterm-256color")
    term = Tmux(f"mb-detach-{os.getpid()}", env)
    try:
        command = [*console_command(), "console", "--rig", str(DEFAULT_RIG), "--no-save", "--set", "duration_s=60"]
        term.open("first", command, tmp_path)
        term.attach(tmp_path)
        term.wait_for("first", lambda s: "IDLE" in s and "tunable live" in s, "the console attached")
        runtime = StatusWatch(RuntimeClient(sock, timeout_s=10.0))
        start_velocity_pi(lambda *keys: term.keys("first", *keys), runtime)
        assert_runs_on(runtime)  # while a client is attached
        assert_safe_stop_within_bound(runtime, lambda: term.run("detach-client", "-s", "e2e"))
    finally:
        term.kill()
        stop_servers(sock)
