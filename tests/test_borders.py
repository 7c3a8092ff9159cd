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


CONSOLE_SUBCOMMAND = (ROOT / "runtime" / "cli.py", "_dispatch", "console.cli")
"""The one exception: `motionbench console` imports the console lazily, inside the
dispatch of its subcommand in runtime/cli.py, and nowhere else."""


def lazy_imports(path: Path) -> set[tuple[str, str]]:
    """(enclosing function, module) of every import inside a function body."""
    found: set[tuple[str, str]] = set()
    for func in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(func, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(func):
                if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    found.add((func.name, node.module))
                elif isinstance(node, ast.Import):
                    found |= {(func.name, alias.name) for alias in node.names}
    return found


@pytest.mark.parametrize("path", sources("runtime"), ids=lambda p: str(p.relative_to(ROOT)))
def test_runtime_never_imports_the_console_or_textual(path: Path) -> None:
    imported = {m for m in imported_modules(path) if top(m) in {"console", "textual"}}
    if path == CONSOLE_SUBCOMMAND[0]:
        lazy = {(f, m) for f, m in lazy_imports(path) if top(m) in {"console", "textual"}}
        assert lazy == {CONSOLE_SUBCOMMAND[1:]}, "runtime/cli.py may import console.cli only in _dispatch"
        imported -= {CONSOLE_SUBCOMMAND[2]}
    assert not imported


CONSOLE_MAY_IMPORT = ("runtime.ipc", "runtime.config", "runtime.errors")
"""What of the runtime the console may use: the IPC client and protocol, the preset
schema and loader, and the error classes they raise (all free of the loop)."""


@pytest.mark.parametrize("path", sources("console"), ids=lambda p: str(p.relative_to(ROOT)))
def test_console_imports_only_the_runtime_protocol_and_config(path: Path) -> None:
    for module in imported_modules(path):
        if top(module) == "runtime":
            assert module.startswith(CONSOLE_MAY_IMPORT), f"{path.name} imports {module}"


def test_the_console_pulls_in_nothing_of_the_loop() -> None:
    code = ("import sys, console.app, console.cli; "
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rerun', 'pysoem') "
            "or m.startswith(('runtime.loop', 'runtime.server', 'runtime.backends', 'runtime.telemetry'))); "
            "print(','.join(bad))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == ""


def test_loop_process_imports_neither_rerun_nor_textual() -> None:
    code = ("import sys, runtime.loop.process, runtime.loop.cycle, runtime.backends.sim; "
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rerun', 'textual', 'pysoem')); "
            "print(','.join(bad))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == ""
