"""The console's colour choice per terminal multiplexer (console/terminal.py), on
process trees written as /proc-style `stat` files."""

from __future__ import annotations

from pathlib import Path

import pytest

from console.terminal import SCREEN_COLOR_SYSTEM, color_system_override, nearest_multiplexer


def write_tree(proc: Path, chain: list[str]) -> int:
    """/proc/PID/stat files for `chain` (the console first, then its ancestors); the console's pid."""
    pids = list(range(100, 100 + len(chain)))
    for index, (pid, name) in enumerate(zip(pids, chain)):
        parent = pids[index + 1] if index + 1 < len(pids) else 1
        (proc / str(pid)).mkdir(parents=True)
        (proc / str(pid) / "stat").write_text(f"{pid} ({name}) S {parent} {pid} {pid} 0 -1 4194560\n")
    return pids[0]


@pytest.mark.parametrize(("chain", "nearest"), [
    (["motionbench", "screen", "bash", "sshd"], "screen"),
    (["motionbench", "tmux: server", "screen", "bash"], "tmux"),      # tmux run inside screen
    (["python3", "bash", "screen", "tmux: server"], "screen"),        # screen run inside tmux
    (["motionbench", "bash", "sshd"], None),
    (["python3", "weird ) name", "SCREEN"], "screen"),                # a ")" in a name, screen's argv[0] spelling
])
def test_nearest_multiplexer_walks_up_the_parents(tmp_path: Path, chain: list[str], nearest: str | None) -> None:
    assert nearest_multiplexer(write_tree(tmp_path, chain), tmp_path) == nearest


def test_nearest_multiplexer_without_proc_is_none(tmp_path: Path) -> None:
    assert nearest_multiplexer(4242, tmp_path) is None


@pytest.mark.parametrize(("environ", "chain", "expected"), [
    ({"STY": "1.s", "COLORTERM": "truecolor"}, ["motionbench", "screen"], SCREEN_COLOR_SYSTEM),
    ({"STY": "1.s", "TMUX": "/tmp/t,1,0"}, ["motionbench", "screen", "tmux: server"], SCREEN_COLOR_SYSTEM),
    ({"STY": "1.s", "TMUX": "/tmp/t,1,0"}, ["motionbench", "tmux: server", "screen"], None),
    ({"STY": "1.s", "TEXTUAL_COLOR_SYSTEM": "truecolor"}, ["motionbench", "screen"], None),  # the operator's word
    ({"TMUX": "/tmp/t,1,0", "COLORTERM": "truecolor"}, ["motionbench", "tmux: server"], None),
    ({"COLORTERM": "truecolor"}, ["motionbench", "bash"], None),
])
def test_color_system_override(tmp_path: Path, environ: dict[str, str], chain: list[str],
                               expected: str | None) -> None:
    assert color_system_override(environ, write_tree(tmp_path, chain), tmp_path) == expected


@pytest.mark.parametrize(("environ", "expected"), [
    ({"STY": "1.s"}, SCREEN_COLOR_SYSTEM),
    ({"STY": "1.s", "TMUX": "/tmp/t,1,0"}, None),  # no /proc to tell which is nearer: leave it to tmux
])
def test_color_system_override_without_proc_goes_by_the_environment(
        tmp_path: Path, environ: dict[str, str], expected: str | None) -> None:
    assert color_system_override(environ, 4242, tmp_path) == expected
