"""Messages from the link's threads to the app (toolong style: the newest status
replaces an older one still in the queue, so a busy UI never falls behind)."""

from __future__ import annotations

from dataclasses import dataclass

from textual.message import Message

from console.status import StatusView


@dataclass
class StatusUpdate(Message):
    """A status reply (or the loss of the runtime), already parsed."""

    view: StatusView

    def can_replace(self, message: Message) -> bool:
        return isinstance(message, StatusUpdate)


@dataclass
class CommandDone(Message):
    """A command's outcome: ok with a line to show, or refused with the reason."""

    cmd: str
    ok: bool
    text: str


@dataclass
class DemoList(Message):
    """The runtime's demos (its reply to `demos`), for the Demo tab."""

    result: dict


@dataclass
class PredictionDone(Message):
    """The runtime's reply to `analyze` (the Tune preview): the result, or why there is none."""

    path: str
    value: float
    result: dict | None
    error: str | None
