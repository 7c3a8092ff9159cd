"""Operator presence: the console heartbeats only while the operator's terminal answers.

A console process can live on while nobody can see it: the SSH client frozen (a
suspended laptop, a dropped Wi-Fi), the terminal window stopped, a tmux or screen
session left without a client. The runtime only hears heartbeats, so the console
sends one only while it has proof that its terminal is reachable:

- a terminal round trip: a device status query for the cursor position (DSR 6,
  `ESC[6n`) every `QUERY_PERIOD_S`, answered by every VT100-style terminal, tmux and
  screen with `ESC[row;colR`. Textual's input parser turns that answer into a
  `CursorPosition` event in its input thread, where `PresenceDriver` takes it; the
  plain status query `ESC[5n` would come back as `ESC[0n`, which the parser does not
  know and re-issues as the keys `[`, `0`, `n` after its escape delay (typed into an
  input, or reaching a binding). A terminal that stops reading stops answering;
- inside tmux or GNU screen the multiplexer itself answers, attached or not, so the
  session's client count is asked as well (`SessionWatch`): a session with no client
  is an absent operator unless the run's `on_console_detach` policy says `continue`.

The query goes out through Textual's writer thread, in order with the frames (never
inside one of their escape sequences), and the answer is taken in Textual's input
thread, so neither waits for the UI's event loop: a busy UI is not an absent operator.
The whole console asks for nice -10 where the machine allows (console.cli); the threads
that carry presence (the query, Textual's input and writer threads, the heartbeat
sender) run SCHED_RR 1 where allowed (runtime.ipc.priority), so that a loaded machine
does not hold them up: they sleep between a few hundred microseconds of work each.
"""

from __future__ import annotations

import os
import pwd
import stat
import subprocess
import threading
import time
from pathlib import Path
from typing import Callable, Mapping

from runtime.ipc.priority import raise_heartbeat_thread

QUERY = "\x1b[6n"
"""DSR 6, the cursor position report: its answer `ESC[r;cR` is parsed by Textual."""

QUERY_PERIOD_S = 0.05
"""Between round-trip queries (20 Hz; the issue asks for at least 5 Hz): 6 bytes each way."""

ANSWER_WINDOW_S = 0.3
"""How long a query may go unanswered before the terminal counts as unreachable. The
silence is counted from the first query sent after the last answer, not from the
answer itself: a console that was starved (no CPU, so neither sending nor reading)
finds the answer waiting when it runs again, and that is not absence. A terminal that
stops reading is noticed within 0.05 + 0.3 s; with the 0.05 s heartbeat period and the
runtime's 0.5 s timeout the run trips within 0.9 s, inside heartbeat_timeout_s + 0.5 s."""

SESSION_CHECK_PERIOD_S = 0.25
"""Between asks of the multiplexer whether the session has a client (a `tmux display`
costs a few ms): a detach stops the heartbeats within 0.25 s, the run within 0.8 s."""

PRESENCE_NICE = -10
"""Nice value of the whole console (console.cli): under a normal-priority load its threads
get about nine tenths of a contended core, so the one holding the interpreter lock is
not preempted for long; it needs CAP_SYS_NICE or RLIMIT_NICE, else they stay at 0."""


def raise_thread_priority(native_id: int | None = None, nice: int = PRESENCE_NICE) -> bool:
    """Give one thread (`native_id`, default the calling one) the nice value `nice`.

    Returns:
        True if set; False where the machine does not allow it (the thread runs on as it was).
    """
    try:
        os.setpriority(os.PRIO_PROCESS, native_id or threading.get_native_id(), nice)
    except (OSError, AttributeError):  # no permission, or no per-thread priorities (not Linux)
        return False
    return True


class TerminalRoundTrip:
    """Sends `QUERY` every `period_s` through `write`; `answered()` is called with each answer.

    Args:
        write: writes text to the operator's terminal (Textual's driver.write).
        period_s: between queries.
        window_s: how long a query may wait for its answer.
        clock: monotonic seconds.
    """

    def __init__(self, write: Callable[[str], None], period_s: float = QUERY_PERIOD_S,
                 window_s: float = ANSWER_WINDOW_S, clock: Callable[[], float] = time.monotonic) -> None:
        self.write = write
        self.period_s = period_s
        self.window_s = window_s
        self.clock = clock
        self.answered_at: float | None = None  # none yet: not proven reachable
        self.waiting_since: float | None = None  # the first query sent after the last answer
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._query, name="console-presence-query", daemon=True)
        self.queries = self.answers = 0  # counted, so that quitting can wait for the last answer

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()

    def quiet(self, timeout_s: float) -> bool:
        """Stop querying and wait, up to `timeout_s`, for the answers still on their way:
        once the console has quit, an answer would reach the shell as typed text
        (`^[[10;9R` on the prompt, in front of the next command). True if none is left."""
        self.stop()
        deadline = self.clock() + timeout_s
        if self._thread.is_alive():
            self._thread.join(timeout_s)
        while self.answers < self.queries and self.clock() < deadline:
            time.sleep(0.01)
        return self.answers >= self.queries

    def sent(self) -> None:
        """A query is on its way (the query thread)."""
        self.queries += 1
        if self.waiting_since is None:
            self.waiting_since = self.clock()

    def answered(self) -> None:
        """An answer arrived (Textual's input thread)."""
        self.answers += 1
        self.answered_at = self.clock()
        self.waiting_since = None

    def absence(self) -> str | None:
        """Why the terminal does not count as reachable now, or None if it does."""
        if self.answered_at is None:
            return "the terminal has not answered yet"
        waiting_since = self.waiting_since
        if waiting_since is None:
            return None
        waited_s = self.clock() - waiting_since
        if waited_s <= self.window_s:
            return None
        return f"the terminal has not answered for {waited_s:.2f} s (limit {self.window_s:.2f} s)"

    def _query(self) -> None:
        raise_heartbeat_thread()
        while not self._stop.is_set():
            self.sent()
            self.write(QUERY)  # blocks while the terminal does not read: no answers, no heartbeat
            self._stop.wait(self.period_s)


def tmux_attached(environ: Mapping[str, str], timeout_s: float = 2.0) -> bool | None:
    """Whether the tmux session of this pane has a client; None if unknown (not in tmux, no answer)."""
    socket_path, pane = environ.get("TMUX", "").split(",")[0], environ.get("TMUX_PANE")
    if not socket_path or not pane:
        return None
    try:
        done = subprocess.run(["tmux", "-S", socket_path, "display-message", "-p", "-t", pane,
                               "#{session_attached}"], capture_output=True, text=True, timeout=timeout_s)
    except (OSError, subprocess.TimeoutExpired):
        return None
    answer = done.stdout.strip()
    return int(answer) > 0 if done.returncode == 0 and answer.isdigit() else None


def screen_socket(environ: Mapping[str, str]) -> Path | None:
    """The GNU screen session's socket ($SCREENDIR or /run/screen/S-user, then $STY)."""
    session = environ.get("STY")
    if not session:
        return None
    if "SCREENDIR" in environ:
        return Path(environ["SCREENDIR"]) / session
    user = pwd.getpwuid(os.getuid()).pw_name  # screen names the folder by the real user, whatever $USER says
    for folder in (Path("/run/screen"), Path("/var/run/screen"), Path("/tmp/screens")):
        if (folder / f"S-{user}" / session).exists():
            return folder / f"S-{user}" / session
    return None


def screen_attached(environ: Mapping[str, str]) -> bool | None:
    """Whether the GNU screen session has a display; None if unknown (not in screen).

    screen marks its socket owner-executable while a display is attached (what
    `screen -ls` reads as Attached / Detached)."""
    path = screen_socket(environ)
    if path is None:
        return None
    try:
        return bool(path.stat().st_mode & stat.S_IXUSR)
    except OSError:
        return None


class SessionWatch:
    """Asks every `period_s` whether the console's tmux / screen session has a client.

    Args:
        environ: the console's environment (TMUX, TMUX_PANE, STY, SCREENDIR).
        period_s: between asks.
    """

    def __init__(self, environ: Mapping[str, str], period_s: float = SESSION_CHECK_PERIOD_S) -> None:
        self.environ = dict(environ)
        self.period_s = period_s
        self.detached: str | None = None  # which session has no client, in words
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="console-presence-session", daemon=True)

    @property
    def in_multiplexer(self) -> bool:
        return "TMUX" in self.environ or "STY" in self.environ

    def start(self) -> None:
        if self.in_multiplexer:
            self._thread.start()

    def stop(self) -> None:
        self._stop.set()

    def check(self) -> str | None:
        """Which session is known to have no client (unknown answers count as attached)."""
        if tmux_attached(self.environ) is False:
            return "the tmux session has no client attached"
        if screen_attached(self.environ) is False:
            return "the screen session has no display attached"
        return None

    def _watch(self) -> None:
        while not self._stop.is_set():
            self.detached = self.check()
            self._stop.wait(self.period_s)


class OperatorPresence:
    """The terminal round trip and the session watch together: why no heartbeat may go out.

    `detach_policy` is the running experiment's `on_console_detach` (from the status);
    the app keeps it current."""

    def __init__(self, round_trip: TerminalRoundTrip, session: SessionWatch) -> None:
        self.round_trip = round_trip
        self.session = session
        self.detach_policy = "safe_stop"

    def start(self) -> None:
        self.round_trip.start()
        self.session.start()

    def stop(self) -> None:
        self.round_trip.stop()
        self.session.stop()

    def absence(self) -> str | None:
        """Why the operator counts as absent now, or None if present."""
        silent = self.round_trip.absence()
        if silent is not None:
            return silent
        if self.session.detached is not None and self.detach_policy != "continue":
            return f"{self.session.detached} (on_console_detach: {self.detach_policy})"
        return None
