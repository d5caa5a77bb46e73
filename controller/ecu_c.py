"""``abs-ecu-c``: the ECU node in C as its own Linux process on a SocketCAN interface.

The executable is ``controller/c/posix/abs_ecu_main.c`` (the loops, the CLI, the statistics) over the POSIX
board (``abs_hal_posix.c``: raw CAN socket, absolute-deadline ``clock_nanosleep``, ``SCHED_FIFO`` where
permitted, SIGINT/SIGTERM) and the node's C port (``controller/c``).  ``pip install`` builds it where a C
compiler and the Linux SocketCAN headers exist (setup.py, beside the extensions), into
``controller/_bin/abs-ecu-c``, with the SHA-256 of its sources compiled in.  This console script checks
the arguments with the project's conventions (one line, exit 2), refuses a missing or stale build with
how to build it, and then *execs* the binary with the same arguments: signals, exit status and output
are the C program's own.

Examples::

    abs-ecu-c -c vcan0                                 # real time, 1 kHz, SCHED_FIFO where permitted
    abs-ecu-c -c vcan0 --mode lockstep --stats s.json  # one step per sensor set (against abs-plant)
    abs-ecu-c -c vcan0 --target paper --road wet_asphalt

The calibration options are ``abs-ecu``'s (``--road``, ``--sensing``, ``--target``: the same names, choices
and defaults, tests/test_ecu_c.py compares the two parsers): the node follows ``SIM_Control``'s road and
sensing before the start, and ``--target paper`` refuses a custom road as ``abs-ecu`` does (safe state,
``CalibrationRefusedError``'s message as the one error line, exit status 2).  Not offered: ``abs-ecu``'s
``--no-sync`` (the C loop has no phase lock, docs/porting.md), ``--period`` (the board tick is 1 kHz),
``--log`` / ``--replay`` (record with ``candump -L``; ``abs-ecu --replay`` checks such a log).
"""

from __future__ import annotations

import ast
import os
import sys
from pathlib import Path

from common import cli
from common.extensions import sources_hash
from common.outputs import output_file
from controller.calibration_options import add_calibration_arguments

PROG = "abs-ecu-c"
ROOT = Path(__file__).resolve().parents[1]
#: where setup.py puts the executable (next to this module, in the source tree or the installed package)
BINARY = Path(__file__).resolve().parent / "_bin" / PROG
SETUP = ROOT / "setup.py"


def c_sources(setup: Path = SETUP) -> tuple[str, ...]:
    """The executable's C sources (setup.py's ``ECU_C_SOURCES``, paths from the repository, the order it
    hashes them in), read from setup.py without running it; OSError where there is no source tree."""
    tree = ast.parse(setup.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "ECU_C_SOURCES"
                                                for t in node.targets):
            return tuple(ast.literal_eval(node.value))
    raise OSError(f"{setup}: no ECU_C_SOURCES")
BUILD_HINT = ("pip install -e . with a C compiler and the Linux SocketCAN headers installed (gcc, "
              "linux-libc-dev; add -v to see compiler errors)")


def current_hash() -> str:
    """SHA-256 of :func:`c_sources` as they are in the tree (OSError: not shipped, e.g. a wheel)."""
    return sources_hash(ROOT, c_sources())


def binary_problem(binary: Path = BINARY) -> str:
    """Why ``binary`` cannot run (``""`` if it can): not built, not executable, built from other sources."""
    if not binary.is_file():
        return f"the C executable is not built ({binary} does not exist); build it: {BUILD_HINT}"
    if not os.access(binary, os.X_OK):
        return f"{binary} is not executable; rebuild: {BUILD_HINT}"
    try:
        expected = current_hash()
    except OSError:
        return ""  # an installed package without its C sources: nothing to compare with
    if expected.encode() not in binary.read_bytes():
        return (f"{binary} is stale: it was built from other C sources than those in {ROOT}; rebuild: "
                f"{BUILD_HINT}")
    return ""


def build_parser() -> cli.ArgumentParser:
    """The C program's options, checked here first so that bad input gets the project's one-line error."""
    ap = cli.ArgumentParser(
        prog=PROG, description="The ABS ECU node in C (controller/c) on a Linux SocketCAN interface, 1 kHz. "
        f"Runs {BINARY} (its own --help: the same options).")
    ap.add_argument("-i", "--interface", choices=("socketcan",), default="socketcan",
                    help="the only bus type (accepted for abs-ecu's command line)")
    ap.add_argument("-c", "--channel", default="vcan0", help="SocketCAN interface (default vcan0)")
    ap.add_argument("--mode", choices=("realtime", "lockstep"), default="realtime",
                    help="realtime: own 1 kHz schedule on absolute deadlines; lockstep: one step per "
                         "received sensor set, ECU time k*T")
    ap.add_argument("--duration", type=cli.number(0.0, lo_open=True, unit="s"),
                    help="stop after this many seconds (default: until SIGINT/SIGTERM)")
    ap.add_argument("--idle", type=cli.number(0.0, lo_open=True, unit="s"), default=3.0,
                    help="lockstep: command the safe state after this long without a frame (default 3)")
    ap.add_argument("--rt-priority", type=cli.number(1, 99, integer=True), metavar="N",
                    help="realtime: SCHED_FIFO priority (default 80, where permitted; else the default "
                         "scheduler, said at start-up)")
    ap.add_argument("--no-rt", action="store_true", help="do not ask for SCHED_FIFO")
    add_calibration_arguments(ap)  # abs-ecu's, the same object; the C program's own tables are tested
    ap.add_argument("--stats", "--stats-json", type=output_file((".json",)),
                    help="also write the exit statistics as JSON here")
    ap.add_argument("--quiet", action="store_true", help="no start-up line")
    ap.add_argument("--version", action="store_true", help="print the source hash of the build and exit")
    return ap


def _main(argv: list[str] | None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    ns = build_parser().parse_args(args)
    if len(ns.channel) >= 16 or not ns.channel:  # IFNAMSIZ
        raise cli.UsageError(f"argument -c/--channel: not an interface name: {ns.channel!r}")
    problem = binary_problem()
    if problem:
        raise cli.UsageError(problem)
    sys.stdout.flush()
    os.execv(BINARY, [str(BINARY), *args])  # the C program from here on: its signals, output, exit status
    return 0  # not reached


def main(argv: list[str] | None = None) -> int:
    """``abs-ecu-c``: bad input or a missing build is one line on stderr and exit status 2."""
    return cli.run(lambda: _main(argv), PROG)


if __name__ == "__main__":
    sys.exit(main())
