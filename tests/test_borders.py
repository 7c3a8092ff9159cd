"""The borders of DESIGN section 2 and of the module table in docs/architecture.md.

Every row of that table says what its modules may import of the project; the table is
parsed here and every import of every module (top-level, inside functions, under
TYPE_CHECKING, relative) is checked against its row, both ways: nothing is imported that
the row does not allow, and the row allows nothing that is not imported (the table says
what is true). The rows also form floors: no row imports, directly or through others, a
row that imports it. Beside that: only telemetry imports rerun, only the EtherCAT backend
imports pysoem, the loop never imports textual or rerun, the console imports only the
runtime's protocol and config. Checked on the sources (static) and on a fresh interpreter
(what importing the loop really pulls in)."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from dataclasses import dataclass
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
            "or m.startswith(('runtime.loop', 'runtime.loop_host', 'runtime.backends', 'runtime.telemetry'))); "
            "print(','.join(bad))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == ""


def test_loop_process_imports_neither_rerun_nor_textual() -> None:
    code = ("import sys, runtime.loop.process, runtime.loop.cycle, runtime.backends.sim; "
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rerun', 'textual', 'pysoem')); "
            "print(','.join(bad))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == ""


# ------------------------------------------------------------------ the module table

ARCHITECTURE = ROOT / "docs" / "architecture.md"
PROJECT = ("runtime", "console")


@dataclass(frozen=True)
class Row:
    """One row of the module table: its folders and files, and what they may import."""

    places: tuple[str, ...]  # "runtime/config/" (a folder) or "runtime/presets.py" (a file)
    allowed: frozenset[str]  # modules or packages of the project, e.g. "runtime.config"

    def owns(self, module: str) -> int:
        """How closely this row names `module`: 0 not at all, else the length of the match."""
        best = 0
        for place in self.places:
            name = module_name(Path(place))
            if place.endswith(".py"):
                if module == name:
                    return 1000  # a file's own row beats its folder's
            elif module == name or module.startswith(name + "."):
                best = max(best, len(name))
        return best


def module_name(path: Path) -> str:
    """runtime/design/robust.py -> runtime.design.robust; runtime/blocks/__init__.py -> runtime.blocks."""
    parts = list(path.with_suffix("").parts) if path.suffix == ".py" else list(path.parts)
    if parts and parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def module_table() -> list[Row]:
    """The rows of the table under "## Modules": the first column's backticked paths, the
    last column's backticked names of the project's modules."""
    text = ARCHITECTURE.read_text(encoding="utf-8")
    section = text.split("\n## Modules\n", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        if not line.startswith("|") or line.startswith("|---"):
            continue
        cells = [cell.strip() for cell in line.strip().strip("|").split(" | ")]
        if cells[0] == "folder":
            continue
        places = tuple(re.findall(r"`([^`]+)`", cells[0]))
        allowed = frozenset(name for name in re.findall(r"`([^`]+)`", cells[-1]) if top(name) in PROJECT)
        rows.append(Row(places, allowed))
    return rows


def project_imports(path: Path) -> set[str]:
    """Every module of the project `path` imports, anywhere in it, relative ones resolved;
    `from pkg import name` counts as pkg.name when that is a module."""
    here = module_name(path.relative_to(ROOT)).split(".")
    package = here if path.name == "__init__.py" else here[:-1]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            module = ".".join(base + ([node.module] if node.module else []))
            found.add(module)
            found |= {f"{module}.{alias.name}" for alias in node.names if is_module(f"{module}.{alias.name}")}
    return {m for m in found if top(m) in PROJECT and is_module(m) and m != "runtime"}  # the root holds the version


def is_module(name: str) -> bool:
    path = ROOT.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def row_of(rows: list[Row], module: str) -> Row | None:
    scored = [(row.owns(module), n) for n, row in enumerate(rows)]
    score, n = max(scored)
    return rows[n] if score else None


def covered(module: str, names: frozenset[str]) -> bool:
    return any(module == name or module.startswith(name + ".") for name in names)


PROJECT_SOURCES = sources("runtime") + sources("console")


def test_the_table_has_a_row_for_every_module() -> None:
    rows = module_table()
    assert len(rows) >= 20, "the module table of docs/architecture.md was not found"
    orphans = [str(p.relative_to(ROOT)) for p in PROJECT_SOURCES
               if row_of(rows, module_name(p.relative_to(ROOT))) is None]
    assert not orphans, f"modules in no row of docs/architecture.md's module table: {orphans}"
    for row in rows:
        for name in row.allowed:
            assert is_module(name), f"the module table allows {name}, which does not exist"


@pytest.mark.parametrize("path", PROJECT_SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_import_is_allowed_by_its_row(path: Path) -> None:
    rows = module_table()
    row = row_of(rows, module_name(path.relative_to(ROOT)))
    assert row is not None
    for module in sorted(project_imports(path)):
        if row_of(rows, module) is row:
            continue
        assert covered(module, row.allowed), (
            f"{path.relative_to(ROOT)} imports {module}, which its row of docs/architecture.md's module table "
            f"({', '.join(row.places)}) does not allow: {sorted(row.allowed)}")


def _row_imports(rows: list[Row]) -> dict[int, set[str]]:
    """Per row, the modules of other rows that its modules import."""
    out: dict[int, set[str]] = {n: set() for n in range(len(rows))}
    for path in PROJECT_SOURCES:
        row = row_of(rows, module_name(path.relative_to(ROOT)))
        for module in project_imports(path):
            if row_of(rows, module) is not row:
                out[rows.index(row)].add(module)
    return out


def test_every_allowance_of_the_table_is_used() -> None:
    """The table says what is true: a row allows only what its modules import."""
    rows = module_table()
    imports = _row_imports(rows)
    unused = [(row.places, name) for n, row in enumerate(rows) for name in sorted(row.allowed)
              if not any(covered(module, frozenset({name})) for module in imports[n])]
    assert not unused, f"the module table allows imports that no module makes: {unused}"


def test_the_rows_are_floors() -> None:
    """No row reaches back to a row that reaches it: a walk goes down, never up again."""
    rows = module_table()
    imports = _row_imports(rows)
    below = {n: {rows.index(row_of(rows, m)) for m in imports[n]} for n in imports}
    for start in below:
        seen, todo = set(), list(below[start])
        while todo:
            n = todo.pop()
            assert n != start, f"{rows[start].places} imports itself through {rows[n].places}"
            if n not in seen:
                seen.add(n)
                todo += below[n]
