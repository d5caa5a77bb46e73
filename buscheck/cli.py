"""``abs-buscheck``: check the traffic of a live CAN bus or of a log against the DBC.

Examples::

    abs-buscheck -i socketcan -c vcan0 --duration 10            # live, table refreshed every second
    abs-buscheck -i pcan -c PCAN_USBBUS1 -b 1000000 --node PIEZO_AMP --json out/amp.json
    abs-buscheck --log out/run1/ecu.log                          # candump .log, .asc or .blf
    abs-buscheck --log out/vcan/candump.log --no-timing          # a lockstep run: no real-time stamps

The bus options are python-can's (``-i/-c/-b``, ``--bus-kwargs``; without them python-can's config file
``can.ini`` / ``~/.canrc`` and the ``CAN_INTERFACE`` / ``CAN_CHANNEL`` / ``CAN_BITRATE`` environment apply).
The checker only listens.  A live run ends after ``--duration`` or on Ctrl-C / SIGTERM, and then prints
the final table.  Exit status: 0 the traffic conforms, 1 violations (or an internal error, with a report
file), 2 bad input.  What counts as a violation: :mod:`buscheck.report`.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from types import FrameType
from typing import Any

import can
import can.cli
import cantools
from cantools.database.can import Database

from buscheck.check import Checker
from buscheck.report import Options, build_report, format_report, status_line
from common.canbus import check_interface, open_bus
from common.cli import ArgumentParser, UsageError, run
from common.outputs import atomic_write_text, check_output_file
from dbc import DBC_PATH, load_database
from dbc.bus import bitrate as dbc_bitrate

PROG = "abs-buscheck"
LOG_SUFFIXES = (".log", ".asc", ".blf")
_BUS_OPTIONS = ("interface", "channel", "bitrate", "fd", "data_bitrate", "timing", "bus_kwargs")
_CLEAR = "\x1b[H\x1b[2J"  # cursor home, clear screen (VT100; every terminal emulator)


def _positive(what: str) -> Any:
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: '{text}'") from None
        if not (math.isfinite(v) and v > 0.0):
            raise argparse.ArgumentTypeError(f"{what} must be a positive number, got '{text}'")
        return v
    return parse


def _percent(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: '{text}'") from None
    if not 0.0 < v < 100.0:
        raise argparse.ArgumentTypeError(f"tolerance must be within 0..100 %, got '{text}'")
    return v


def build_parser() -> ArgumentParser:
    ap = ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0],
                        epilog="Violations, observations and the JSON fields: see the README's "
                               "'Hardware bring-up' section.")
    can.cli.add_bus_arguments(ap, group_title="live bus (python-can)")
    src = ap.add_argument_group("input and scope")
    src.add_argument("--log", type=Path, metavar="FILE",
                     help="check a log instead of a live bus: candump -L .log, .asc or .blf")
    src.add_argument("--dbc", type=Path, metavar="FILE",
                     help=f"the contract (default: the project's {DBC_PATH.name})")
    src.add_argument("--node", metavar="NAME", help="check only the messages this DBC node sends")
    src.add_argument("--duration", type=_positive("--duration"), metavar="S",
                     help="live: stop after S seconds (default: Ctrl-C); log: check its first S seconds")
    judge = ap.add_argument_group("verdicts")
    judge.add_argument("--no-timing", action="store_true",
                       help="do not check periods or compute the bus load (timestamps not real time, "
                            "e.g. a lockstep run)")
    judge.add_argument("--tolerance", type=_percent, default=10.0, metavar="PCT",
                       help="allowed deviation of the median period from GenMsgCycleTime, in %% (default 10)")
    judge.add_argument("--jitter", action="store_true",
                       help="also require p1/p99 of the period within the tolerance and no gap of 1.5 cycles")
    judge.add_argument("--strict-sna", action="store_true",
                       help="count SNA values as violations (default: reported only)")
    out = ap.add_argument_group("output")
    out.add_argument("--json", type=Path, metavar="FILE", help="also write the report as JSON (atomically)")
    out.add_argument("--refresh", type=_positive("--refresh"), default=1.0, metavar="S",
                     help="live: redraw the table every S seconds (one status line when stdout is not a "
                          "terminal; default 1)")
    return ap


def _load_dbc(path: Path | None) -> Database:
    if path is None:
        return load_database()
    if not path.is_file():
        raise UsageError(f"--dbc {path}: no such file")
    try:
        db = cantools.database.load_file(str(path), strict=True)
    except Exception as exc:  # cantools raises parser-specific types for a bad file
        raise UsageError(f"--dbc {path}: cannot load: {exc}") from None
    if not isinstance(db, Database):
        raise UsageError(f"--dbc {path}: not a CAN database")
    return db


def _check_inputs(ns: argparse.Namespace) -> tuple[Database, Path | None]:
    """Everything that can be refused before the run: one UsageError each."""
    bus_given = [o for o in _BUS_OPTIONS if getattr(ns, o, None) is not None]
    if ns.log is not None:
        if bus_given:
            raise UsageError(f"--log reads a file; the live-bus option(s) {', '.join(bus_given)} "
                             "do not apply")
        if ns.log.suffix.lower() not in LOG_SUFFIXES:
            raise UsageError(f"--log {ns.log}: unsupported log type '{ns.log.suffix}' "
                             f"(use {', '.join(LOG_SUFFIXES)})")
        if not ns.log.is_file():
            raise UsageError(f"--log {ns.log}: " + ("not a file" if ns.log.exists() else "no such file"))
    check_interface(ns)  # the project's refused interfaces (udp_multicast), before the DBC is read
    db = _load_dbc(ns.dbc)
    nodes = [n.name for n in db.nodes]
    if ns.node is not None and ns.node not in nodes:
        raise UsageError(f"--node {ns.node}: not a node of the DBC (known: {', '.join(nodes) or 'none'})")
    json_path = check_output_file(ns.json, "--json", suffixes=(".json",)) if ns.json is not None else None
    return db, json_path


def _read_log(path: Path, duration_s: float | None) -> Iterator[can.Message]:
    n = 0
    t0: float | None = None
    try:
        reader = can.LogReader(str(path))
    except Exception as exc:  # e.g. a BLF reader refusing the file header
        raise UsageError(f"--log {path}: unreadable: {type(exc).__name__}: {exc}") from None
    try:
        it = iter(reader)
        while True:
            try:
                msg = next(it)
            except StopIteration:
                return
            except Exception as exc:  # each python-can reader has its own error types for a bad file
                raise UsageError(f"--log {path}: unreadable after {n} frame(s): {type(exc).__name__}: "
                                 f"{exc}") from None
            n += 1
            if t0 is None:
                t0 = msg.timestamp
            if duration_s is not None and msg.timestamp - t0 > duration_s:
                return
            yield msg
    finally:
        stop = getattr(reader, "stop", None)
        if stop is not None:
            stop()


class _Stop:
    """SIGINT/SIGTERM end a live run cleanly (the final table is still printed)."""

    def __init__(self) -> None:
        self.requested = False

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.requested = True


def _live(ns: argparse.Namespace, chk: Checker, opts: Options) -> str:
    bus = open_bus(ns, hint="give -i/-c, a can.ini, or --log FILE")
    stop = _Stop()
    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    tty = sys.stdout.isatty()
    where = str(bus.channel_info)
    print(f"{PROG}: listening on {where}" + (f" for {ns.duration:g} s" if ns.duration else " (Ctrl-C ends)"),
          flush=True)
    t0 = time.monotonic()
    next_draw = t0 + ns.refresh
    try:
        while not stop.requested:
            now = time.monotonic()
            if ns.duration is not None and now - t0 >= ns.duration:
                break
            try:
                msg = bus.recv(min(0.1, max(0.0, next_draw - now)))
            except can.CanError as exc:  # adapter unplugged, interface down: report what was seen
                chk.bus_error = f"{type(exc).__name__}: {exc}"
                break
            if msg is not None:
                chk.feed(msg)
            now = time.monotonic()
            if now >= next_draw:
                next_draw = now + ns.refresh
                rep = build_report(chk, opts, final=False)
                if tty:
                    sys.stdout.write(_CLEAR + format_report(rep) + f"\n[{now - t0:.0f} s, Ctrl-C ends]\n")
                else:
                    sys.stdout.write(f"[{now - t0:.1f} s] {status_line(rep)}\n")
                sys.stdout.flush()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        bus.shutdown()
    return where


def _main(argv: list[str] | None) -> int:
    ns = build_parser().parse_args(argv)
    db, json_path = _check_inputs(ns)
    chk = Checker(db, ns.node)
    # the bus load is measured at the DBC's bitrate (the contract); -b only where the DBC has none
    opts = Options(timing=not ns.no_timing, tolerance=ns.tolerance / 100.0, jitter=ns.jitter,
                   strict_sna=ns.strict_sna, source=str(ns.log) if ns.log else "live bus",
                   bitrate=dbc_bitrate(db) or getattr(ns, "bitrate", None))
    if ns.log is not None:
        for msg in _read_log(ns.log, ns.duration):
            chk.feed(msg)
    else:
        where = _live(ns, chk, opts)
        opts = replace(opts, source=f"live {where}")
    rep = build_report(chk, opts)
    print(format_report(rep), flush=True)
    if json_path is not None:
        atomic_write_text(json_path, json.dumps(rep, indent=2) + "\n")
    return 0 if rep["conforms"] else 1


def main(argv: list[str] | None = None) -> int:
    """Console entry point (``abs-buscheck``); see the module docstring."""
    return run(lambda: _main(argv), PROG)


if __name__ == "__main__":
    sys.exit(main())
