"""The virtual drives are written apart from the master (issue 12 point 5): no module of
runtime/virtual imports the master's CiA 402, PDO or EtherCAT code, so that an end-to-end
test between the two can catch a misreading of the standard on either side."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MASTER_MODULES = {"runtime.backends.cia402", "runtime.backends.pdo", "runtime.backends.ethercat",
                  "runtime.backends.ethercat_axis", "runtime.backends.ethercat_setup", "pysoem"}


def imported(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
    return names


@pytest.mark.parametrize("path", sorted((ROOT / "runtime" / "virtual").glob("*.py")), ids=lambda p: p.name)
def test_the_virtual_drives_share_no_code_with_the_master(path: Path) -> None:
    assert not imported(path) & MASTER_MODULES
