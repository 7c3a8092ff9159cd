"""Scrollbars in ASCII, for a terminal without a UTF-8 locale (console.terminal.ascii_only).

Textual draws the ends of a scrollbar's thumb in eighth blocks (U+2581..U+2589), whatever
the locale; on a POSIX-locale terminal they come out as garbage beside the borders the
console's CSS has already turned to ASCII. Here the thumb is whole reversed cells only."""

from __future__ import annotations

from typing import ClassVar

from textual.scrollbar import ScrollBarRender


class AsciiScrollBarRender(ScrollBarRender):
    """Textual's scrollbar without its partial-cell glyphs (a blank glyph is not drawn)."""

    VERTICAL_BARS: ClassVar[list[str]] = [" "] * 8
    HORIZONTAL_BARS: ClassVar[list[str]] = [" "] * 8
