"""Textual's Linux driver, with the terminal round trip of `console.presence` taken
out of its input stream: the cursor position answers go to the presence monitor in
the driver's input thread, and never reach the app as events."""

from __future__ import annotations

import termios

from textual import events
from textual.drivers.linux_driver import LinuxDriver
from textual.message import Message

from console.presence import ANSWER_WINDOW_S, TerminalRoundTrip
from runtime.ipc.priority import raise_heartbeat_thread


class PresenceDriver(LinuxDriver):
    """A LinuxDriver that hands each cursor position report to `round_trip`."""

    round_trip: TerminalRoundTrip | None = None

    def run_input_thread(self) -> None:
        raise_heartbeat_thread()  # the answers are parsed here: a busy machine must not hold them
        super().run_input_thread()

    def process_message(self, message: Message) -> None:
        if isinstance(message, events.CursorPosition) and self.round_trip is not None:
            self.round_trip.answered()
            return
        super().process_message(message)

    def stop_application_mode(self) -> None:
        """Before the terminal is handed back: no query left unanswered; where one still
        is, what came in since the input thread stopped is dropped, not left for the shell."""
        settled = self.round_trip is None or self.round_trip.quiet(ANSWER_WINDOW_S)
        super().stop_application_mode()
        if not settled:
            try:
                termios.tcflush(self.fileno, termios.TCIFLUSH)
            except termios.error:
                pass

    def attach_round_trip(self) -> TerminalRoundTrip:
        """The round trip whose answers this driver takes (started by the caller, in
        application mode: its queries go through the writer thread)."""
        self.round_trip = TerminalRoundTrip(self.write)
        writer = getattr(self, "_writer_thread", None)  # carries the queries: raise it with the rest
        if writer is not None and writer.native_id is not None:
            raise_heartbeat_thread(writer.native_id)
        return self.round_trip
