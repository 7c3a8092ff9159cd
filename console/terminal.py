"""What the console must settle about its terminal before Textual starts: the colours
a terminal multiplexer between it and the operator passes on.

GNU screen 4.x parses no 24-bit colour: `ESC[38;2;R;G;Bm` reads as a run of separate
SGR codes (2 = dim, then R, G, B as more codes), so the console comes out in wrong
colours, the E-stop badge without its red. Textual asks for 24-bit colour whenever
COLORTERM says the operator's terminal has it, and screen hands COLORTERM on to its
windows. Inside screen the console therefore asks for 256 colours, which screen 4.x
passes on. tmux translates colours to what its outer terminal takes, so under tmux
nothing is forced; an explicit TEXTUAL_COLOR_SYSTEM always wins."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping, MutableMapping

SCREEN_COLOR_SYSTEM = "256"
"""Textual's colour system inside GNU screen: the 256-colour palette (`ESC[38;5;Nm`)."""


def nearest_multiplexer(pid: int, proc: Path = Path("/proc")) -> str | None:
    """"screen" or "tmux" for the nearest ancestor of `pid` that is one, None if none is (or no /proc)."""
    while pid > 1:
        try:
            stat = (proc / str(pid) / "stat").read_text()
        except OSError:
            return None
        name, _, rest = stat[stat.index("(") + 1:].rpartition(")")
        if name.lower().startswith("screen"):
            return "screen"
        if name.startswith("tmux"):
            return "tmux"
        pid = int(rest.split()[1])  # field 4 of /proc/PID/stat: the parent's pid
    return None


def color_system_override(environ: Mapping[str, str], pid: int, proc: Path = Path("/proc")) -> str | None:
    """The Textual colour system to force for process `pid`, or None to let Textual detect it.

    Only inside GNU screen (STY set) is anything forced, and then only when screen, not a
    tmux run inside it or around it, is the multiplexer nearest to the console."""
    if "TEXTUAL_COLOR_SYSTEM" in environ or "STY" not in environ:
        return None
    nearest = nearest_multiplexer(pid, proc)
    if nearest == "tmux" or (nearest is None and "TMUX" in environ):
        return None
    return SCREEN_COLOR_SYSTEM


def prepare_colors(environ: MutableMapping[str, str] = os.environ) -> None:
    """Set TEXTUAL_COLOR_SYSTEM in `environ` when this terminal needs it; call before importing Textual."""
    override = color_system_override(environ, os.getpid())
    if override is not None:
        environ["TEXTUAL_COLOR_SYSTEM"] = override


MONOCHROME_TERMS = ("vt100", "vt102", "vt220", "dumb")
"""Terminals without colour: the console draws what matters in bold and reverse there."""


def monochrome(environ: Mapping[str, str], no_color: bool = False) -> bool:
    """True under NO_COLOR (Textual took it out of the environment: `no_color`) or a
    terminal without colour (TERM vt100 and relatives)."""
    return no_color or "NO_COLOR" in environ or environ.get("TERM", "").split("-")[0] in MONOCHROME_TERMS


LOCALE_HINT = ("no UTF-8 locale: drawing in ASCII. For the full drawing: LANG=C.UTF-8 motionbench "
               "console (in GNU screen, also screen -U)")
"""What the console says at start without a UTF-8 locale (two lines at 80 columns: the Run
view's message line)."""


COERCED_LC_CTYPE = ("C.UTF-8", "C.utf8", "UTF-8")
"""What CPython sets LC_CTYPE to when it starts in the C or POSIX locale (PEP 538)."""


def launch_environ(environ: Mapping[str, str] = os.environ,
                   initial: Path = Path("/proc/self/environ")) -> Mapping[str, str]:
    """`environ` as the process was started with it, as far as the locale goes.

    CPython started in the POSIX locale (no LANG, LC_ALL or LC_CTYPE: a plain SSH login)
    sets LC_CTYPE=C.UTF-8 in its own environment (PEP 538), which then reads as a UTF-8
    terminal though the operator's is not one: the console drew box characters there and
    never its ASCII. The environment the process was started with (/proc/self/environ,
    which setenv does not change) tells a value put there by the interpreter from one
    the operator set; without /proc, `environ` as it is."""
    value = environ.get("LC_CTYPE")
    if value not in COERCED_LC_CTYPE or environ.get("LC_ALL"):
        return environ
    try:
        items = initial.read_bytes().decode(errors="replace").split("\0")
    except OSError:
        return environ
    started = dict(item.split("=", 1) for item in items if "=" in item)
    if started.get("LC_CTYPE") == value:
        return environ  # the operator's own setting
    out = {key: text for key, text in environ.items() if key != "LC_CTYPE"}
    if "LC_CTYPE" in started:
        out["LC_CTYPE"] = started["LC_CTYPE"]
    return out


def utf8_locale(environ: Mapping[str, str]) -> bool:
    """True if the locale the terminal's programs see is UTF-8 (LC_ALL, then LC_CTYPE, then
    LANG, as setlocale reads them; none set is the POSIX locale, ASCII)."""
    for name in ("LC_ALL", "LC_CTYPE", "LANG"):
        value = environ.get(name)
        if value:
            return value.lower().replace("-", "").endswith("utf8") or ".utf8@" in value.lower().replace("-", "")
    return False


def ascii_only(environ: Mapping[str, str]) -> bool:
    """Draw in ASCII: no UTF-8 locale (a POSIX locale over SSH garbles borders and blocks),
    or a vt100-style terminal."""
    return not utf8_locale(environ) or environ.get("TERM", "").split("-")[0] in MONOCHROME_TERMS
