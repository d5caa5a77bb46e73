"""``abs-ecu-c`` on the host (no kernel CAN here: the runs on vcan0 are tests/test_vcan_ecu_c.py).

Checked: the install built the executable from the tree's sources (the SHA-256 of
setup.py's ``ECU_C_SOURCES``, which the wrapper reads, is compiled in), the console
script and the binary give ``--help``, refuse bad arguments and an interface that cannot be opened with one
line and exit status 2, refuse a ``--stats`` path that cannot be written before opening the bus, and the
wrapper says how to build a missing or stale binary.  The calibration headers it is built with
(``abs-ecu``'s default calibration) are current.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from controller import ecu_c
from tools.board import node as board_node

ROOT = Path(__file__).resolve().parents[1]
BUILT = ecu_c.BINARY.is_file()
need_binary = pytest.mark.skipif(
    not BUILT and not os.environ.get("CI"),
    reason=f"abs-ecu-c is not built ({ecu_c.BINARY}); {ecu_c.BUILD_HINT}")
SCRIPT = Path(sys.executable).parent / "abs-ecu-c"


def _run(cmd: list[str], **kw: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, check=False, **kw)  # type: ignore[call-overload]


def _one_line_error(r: subprocess.CompletedProcess[str], *words: str) -> None:
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("abs-ecu-c: error: "), r.stderr
    assert "Traceback" not in r.stderr
    for w in words:
        assert w in r.stderr, r.stderr


def test_posix_calibration_headers_are_current() -> None:
    for path, text in board_node.posix_headers().items():
        assert path.read_text() == text, f"{path} is stale: regenerate with python -m tools.board.node"
    p = board_node.posix_calibration()
    assert p.target_mode == "adaptive" and not p.ideal_sensing  # abs-ecu's defaults (EcuConfig())
    # the core's: the board header with the adaptive target (abs_ecu_node.c) is exactly abs-ecu's
    assert board_node.posix_core_matches_board_header()


@need_binary
def test_binary_is_built_from_the_tree() -> None:
    assert ecu_c.binary_problem() == ""
    r = _run([str(ecu_c.BINARY), "--version"])
    assert r.returncode == 0 and r.stdout.split() == ["abs-ecu-c", "source", ecu_c.current_hash()], r.stdout


@need_binary
@pytest.mark.parametrize("prog", ["binary", "script"])
def test_help_and_bad_arguments(prog: str) -> None:
    cmd = [str(ecu_c.BINARY)] if prog == "binary" else [str(SCRIPT)]
    if prog == "script" and not SCRIPT.exists():
        cmd = [sys.executable, "-m", "controller.ecu_c"]
    r = _run([*cmd, "--help"])
    assert r.returncode == 0 and "--mode" in r.stdout and "lockstep" in r.stdout and not r.stderr
    _one_line_error(_run([*cmd, "--mode", "fast"]), "--mode", "fast")
    _one_line_error(_run([*cmd, "--duration", "-1"]), "--duration")
    _one_line_error(_run([*cmd, "--rt-priority", "100"]), "--rt-priority")
    _one_line_error(_run([*cmd, "-i", "virtual"]), "-i/--interface")
    _one_line_error(_run([*cmd, "--no-such-option"]), "--no-such-option")
    _one_line_error(_run([*cmd, "-c", "x" * 20]), "-c/--channel")


@need_binary
def test_missing_interface_and_unwritable_stats(tmp_path: Path) -> None:
    # no such interface (or, as here, no PF_CAN at all): one line naming the interface and the reason
    r = _run([str(ecu_c.BINARY), "-c", "nosuchcan0", "--mode", "lockstep"])
    _one_line_error(r, "cannot open CAN interface 'nosuchcan0'")
    # the statistics file is opened before the bus: a bad path is refused, nothing is started
    r = _run([str(ecu_c.BINARY), "-c", "nosuchcan0", "--stats", str(tmp_path / "no" / "s.json")])
    _one_line_error(r, "--stats")
    r = _run([str(SCRIPT) if SCRIPT.exists() else sys.executable, *([] if SCRIPT.exists() else
              ["-m", "controller.ecu_c"]), "-c", "nosuchcan0"])
    _one_line_error(r, "nosuchcan0")


def test_wrapper_explains_a_missing_or_stale_build(tmp_path: Path) -> None:
    missing = tmp_path / "abs-ecu-c"
    assert "is not built" in ecu_c.binary_problem(missing)
    assert "pip install -e ." in ecu_c.binary_problem(missing)
    missing.write_bytes(b"\x7fELF not the tree's sources")
    missing.chmod(0o755)
    assert "is stale" in ecu_c.binary_problem(missing)


def test_the_source_list_is_read_from_setup_and_complete() -> None:
    """The wrapper hashes setup.py's ECU_C_SOURCES (parsed, not run): every file exists, and every C file
    the executable's translation units include from the tree is listed (an unlisted header edit would
    not make the build stale)."""
    import re

    listed = ecu_c.c_sources()
    assert listed[0] == "controller/c/posix/abs_ecu_main.c" and all((ROOT / s).is_file() for s in listed)
    names = {Path(s).name for s in listed}
    todo, seen = [s for s in listed if s.endswith(".c")], set()
    while todo:
        text = (ROOT / todo.pop()).read_text()
        for inc in re.findall(r'^#include "([^"]+)"', text, re.MULTILINE):
            if inc not in seen:
                seen.add(inc)
                assert inc in names, f"{inc} is included but not in setup.py's ECU_C_SOURCES"
                todo.append(next(s for s in listed if Path(s).name == inc))
