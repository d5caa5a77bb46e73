"""cppcheck with its MISRA C:2012 addon over the board's C, against the project's list of deviations.

The deviations live in one file, ``tools/board/misra_suppressions.txt`` (cppcheck's
``--suppressions-list`` format, ``rule:path-glob`` per line), and each one is explained in
``docs/porting.md`` (tests/test_board.py checks that the two lists are the same).  cppcheck runs with
``--enable=information``, so a suppression that no longer matches anything is reported
(``unmatchedSuppression``) like a finding: the list cannot silently go stale.  A clean run therefore
means: every finding is a listed deviation and every listed deviation still occurs.

cppcheck 2.10 (Debian bookworm) ships the addon but not the rule texts (they are MISRA's copyright):
findings name the rule number only.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tools.board import toolchain

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SUPPRESSIONS = HERE / "misra_suppressions.txt"
TEMPLATE = "{file}\t{line}\t{id}\t{severity}\t{message}"
# The board's configuration: float real_t, 32-bit ARM type sizes.
PLATFORM = "arm32-wchar_t4"
# What CI checks: the board's C (the controller core, the E2E code, the board codec and its tables, the
# receive ring, the amplifier node's safety logic, the integrated board's side of the node's HAL), in the
# board's configuration.
CORE_DIR = REPO / "controller" / "core" / "c"
SOURCES = (CORE_DIR / "abs_core.c", CORE_DIR / "abs_expf.c", REPO / "dbc" / "c" / "abs_e2e.c",
           REPO / "dbc" / "c" / "abs_codec.c", REPO / "dbc" / "c" / "abs_piezo_tables.c",
           REPO / "common" / "c" / "abs_rx_ring.c", REPO / "piezo_amp" / "c" / "amp_safety.c",
           REPO / "tools" / "board" / "firmware" / "board_hal.c")
INCLUDES = (CORE_DIR, REPO / "dbc" / "c", REPO / "common" / "c", REPO / "piezo_amp" / "c",
            REPO / "controller" / "c", HERE / "firmware")
# real_t, amp_real_t, abs_codec_real_t = float, as on the board
# __GNUC__: the board compiler is GCC (abs_rx_ring.h takes its compiler barrier from it).
DEFINES = ("ABS_CORE_REAL_FLOAT", "AMP_SAFETY_REAL_FLOAT", "ABS_CODEC_REAL_FLOAT", "__GNUC__=12")
# The ECU's safety logic (controller/safety/c: receive checker, DTC memory, monitors, modes, supervisor).
SAFETY_DIR = REPO / "controller" / "safety" / "c"
SOURCES = (*SOURCES, *(SAFETY_DIR / f"{m}.c" for m in ("abs_rx", "abs_dtc", "abs_monitors", "abs_modes",
                                                       "abs_supervisor")))
INCLUDES = (*INCLUDES, SAFETY_DIR)
# The ECU node (controller/c: the shell, the node, its board entry points). abs_node_board.c includes the
# generated calibration headers: the core's from controller/core/c, the monitors' from controller/c/posix
# (abs-ecu-c's, written by `python -m tools.board.node`; every generated instance has the same shape).
NODE_DIR = REPO / "controller" / "c"
SOURCES = (*SOURCES, *(NODE_DIR / f"{m}.c" for m in ("abs_node", "abs_shell", "abs_node_board")))
INCLUDES = (*INCLUDES, NODE_DIR / "posix")


@dataclass(frozen=True, slots=True)
class Finding:
    file: str
    line: int
    rule: str  # cppcheck id, e.g. misra-c2012-15.5, or a cppcheck check id
    severity: str
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.rule} ({self.severity}) {self.message}"


@dataclass(frozen=True, slots=True)
class Deviation:
    """One line of the suppressions file: ``rule`` deviated in the files matching ``path``."""

    rule: str
    path: str  # glob as written in the file ("*" for all files)


def version() -> str:
    """``Cppcheck 2.10``: the list of deviations was made with Debian bookworm's cppcheck 2.10; another
    version may report other findings (its MISRA addon changes from release to release)."""
    res = subprocess.run([toolchain.require("cppcheck"), "--version"], capture_output=True, text=True,
                         check=False)
    return res.stdout.strip()


def read_deviations(path: Path = SUPPRESSIONS) -> list[Deviation]:
    """Parse the suppressions file (``#`` comments and blank lines ignored)."""
    out = []
    for raw in path.read_text().splitlines():
        line = raw.strip()
        if not line or line.startswith(("#", "//")):
            continue
        rule, _, where = line.partition(":")
        out.append(Deviation(rule.strip(), where.strip() or "*"))
    return out


def run(
    sources: Sequence[Path],
    include_dirs: Sequence[Path] = (),
    defines: Sequence[str] = (),
    suppressions: Path | None = SUPPRESSIONS,
) -> list[Finding]:
    """Run cppcheck + MISRA over ``sources``; returns the findings left after the suppressions."""
    cppcheck = toolchain.require("cppcheck")
    addon = toolchain.misra_addon()
    cmd = [
        cppcheck,
        f"--addon={addon}",
        f"--addon-python={sys.executable}",
        "--std=c99",
        f"--platform={PLATFORM}",
        "--enable=warning,style,performance,portability,information",
        "--suppress=missingIncludeSystem",  # newlib headers are not given to cppcheck
        "--error-exitcode=0",
        "-q",
        f"--template={TEMPLATE}",
    ]
    # paths relative to the repository, so findings and the suppressions file read "dbc/c/abs_e2e.c"
    cmd += [f"-I{_relative(str(d))}" for d in include_dirs]
    cmd += [f"-D{d}" for d in defines]
    if suppressions is not None:
        cmd.append(f"--suppressions-list={suppressions}")
    cmd += [_relative(str(s)) for s in sources]
    res = subprocess.run(cmd, capture_output=True, text=True, check=False, cwd=REPO)
    if res.returncode != 0:
        raise RuntimeError(f"cppcheck failed ({res.returncode}): {res.stderr}{res.stdout}")
    findings = []
    for line in (res.stderr + res.stdout).splitlines():
        parts = line.split("\t")
        if len(parts) == 5:
            file, ln, rule, sev, msg = parts
            line_no = int(ln) if ln.lstrip("-").isdigit() else 0
            findings.append(Finding(_relative(file), line_no, rule, sev, msg))
        elif line.strip() and not line.startswith("Checking "):
            # anything else (an addon crash, a bail-out) must not pass as a clean run
            findings.append(Finding("", 0, "cppcheck-output", "error", line.strip()))
    return findings


def _relative(file: str) -> str:
    try:
        return str((REPO / file).resolve().relative_to(REPO))
    except ValueError:
        return file


