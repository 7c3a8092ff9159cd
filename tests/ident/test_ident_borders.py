"""Identification's borders: the loop process plays the excitation but never imports the
estimation, the fits, matplotlib or rerun; only the figure modules (the identification's,
the lab report's, the loop analysis') import matplotlib."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_loop_process_imports_no_estimation_and_no_matplotlib() -> None:
    code = ("import sys, runtime.loop.process, runtime.loop.cycle, runtime.experiment; "
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('matplotlib', 'rerun') or m in "
            "('runtime.ident.analysis', 'runtime.ident.fit', 'runtime.ident.frf', 'runtime.ident.figure', "
            "'runtime.ident.report')); print(','.join(bad))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert result.stdout.strip() == ""


def test_only_the_figure_module_imports_matplotlib() -> None:
    for path in sorted((ROOT / "runtime").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        names = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
        names |= {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module}
        if any(n.split(".")[0] == "matplotlib" for n in names):
            assert path in (ROOT / "runtime" / "ident" / "figure.py", ROOT / "runtime" / "report" / "figures.py",
                            ROOT / "runtime" / "design" / "analysis_figure.py"), path
