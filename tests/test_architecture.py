"""Import rules: the ECU never imports the plant simulator, and the plant never imports the ECU.

Only ``sim/`` (the in-process composition root), ``bench/`` and ``tests/`` may import both; the wire
contract ``dbc/`` is shared by both sides and imports neither; ``piezo_amp/`` (the amplifier node's
safety logic, which the plant's amplifier emulation runs) imports neither and no ECU code imports it;
``common/`` (CLI and output conventions) imports nothing of the project.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = {
    "controller": {"plant_sim", "sim", "bench", "piezo_amp"},
    "plant_sim": {"controller", "sim", "bench"},
    "dbc": {"controller", "plant_sim", "sim", "bench", "piezo_amp"},
    # neutral ground every process may use (CLI and output-file conventions)
    "common": {"controller", "plant_sim", "sim", "bench", "dbc", "tools", "piezo_amp"},
    # the amplifier node's own logic: the plant emulates an amplifier with it, so it is neither ECU nor plant
    "piezo_amp": {"controller", "plant_sim", "sim", "bench", "tools"},
    # the bus checker judges any node from the DBC alone: the contract, the CLI conventions, cantools and
    # python-can (allow-list below), never the ECU's or the plant's own code
    "buscheck": {"controller", "plant_sim", "sim", "bench", "tools"},
}
ALLOWED = {
    "buscheck": {"buscheck", "dbc", "common", "cantools", "can"},
}


def _imports(path: Path) -> set[str]:
    roots: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split(".")[0])
    return roots


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_import_boundaries(package: str) -> None:
    files = sorted((ROOT / package).rglob("*.py"))
    assert files
    bad = {str(f.relative_to(ROOT)): sorted(_imports(f) & FORBIDDEN[package]) for f in files}
    assert not {k: v for k, v in bad.items() if v}


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_import_allow_list(package: str) -> None:
    """Packages with an allow-list import nothing else of the project or of PyPI (stdlib is free)."""
    import sys

    files = sorted((ROOT / package).rglob("*.py"))
    assert files
    bad = {str(f.relative_to(ROOT)): sorted(r for r in _imports(f) - ALLOWED[package]
                                            if r not in sys.stdlib_module_names and r != "__future__")
           for f in files}
    assert not {k: v for k, v in bad.items() if v}
