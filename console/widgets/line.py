"""A line of text that redraws without a layout pass and only when it changes.

Static.update re-parses markup and asks for a new layout on every call; the lines
the console updates at every status (state, trip, tab bar) need neither."""

from __future__ import annotations

from rich.text import Text
from textual.widget import Widget


class Line(Widget):
    """Fixed-height text (one line unless styled otherwise); `show` replaces it."""

    DEFAULT_CSS = """
    Line { height: 1; }
    """

    def __init__(self, content: Text | str = "", *, id: str | None = None) -> None:
        super().__init__(id=id)
        self._source: Text | str = ""
        self._text = Text()
        self.show(content)

    def show(self, content: Text | str) -> None:
        """Show `content` (a Text, or a string of Rich markup); a no-op when unchanged."""
        if content == self._source:
            return
        self._source = content
        self._text = content if isinstance(content, Text) else Text.from_markup(content)
        self.refresh()

    def render(self) -> Text:
        return self._text
