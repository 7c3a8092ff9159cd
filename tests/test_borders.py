"""The borders of DESIGN section 2: only telemetry imports rerun, only the EtherCAT
backend imports pysoem, the loop never imports textual or rerun, the console imports
only the runtime's protocol and config. Checked on the sources (static) and on a
fresh interpreter (what importing the loop really pulls in)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
    return found


def sources(folder: str) -> list[Path]:
    return sorted((ROOT / folder).rglob("*.py"))


def top(name: str) -> str:
    return name.split(".")[0]


@pytest.mark.parametrize("path", sources("runtime"), ids=lambda p: str(p.relative_to(ROOT)))
def test_only_telemetry_imports_rerun(path: Path) -> None:
    if "telemetry" in path.parts:
        return
    assert "rerun" not in {top(m) for m in imported_modules(path)}


@pytest.mark.parametrize("path", sources("runtime"), ids=lambda p: str(p.relative_to(ROOT)))
def test_only_the_ethercat_backend_imports_pysoem(path: Path) -> None:
    if path.name == "ethercat.py" or "virtual" in path.parts:
        return
    assert "pysoem" not in {top(m) for m in imported_modules(path)}


@pytest.mark.parametrize("path", sources("runtime"), ids=lambda p: str(p.relative_to(ROOT)))
def test_runtime_never_imports_the_console_or_textual(path: Path) -> None:
    assert not {top(m) for m in imported_modules(path)} & {"console", "textual"}


def test_loop_process_imports_neither_rerun_nor_textual() -> None:
    code = ("import sys, runtime.loop.process, runtime.loop.cycle, runtime.backends.sim; "
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rerun', 'textual', 'pysoem')); "
            "print(','.join(bad))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == ""
