"""``abs-ecu`` / ``python -m controller``: the ABS ECU process on any python-can bus.

Examples::

    abs-ecu -i socketcan -c vcan0                        # real time, road/sensing from SIM_Control
    abs-ecu -i remote -c ws://127.0.0.1:54701/ --mode lockstep --log ecu.log
    abs-ecu --replay plant.log                           # re-run a lockstep log, compare commands

Bus selection follows python-can (``-i/-c/-b``, ``--bus-kwargs``, config file, ``CAN_*`` environment).
SIGINT/SIGTERM: the safe state (0 V, PASS_THROUGH, discharge request) is commanded, the log flushed,
exit status 0.  Bad input: one line on stderr, exit status 2.
"""

from __future__ import annotations

import argparse
import json
import signal
import struct
import sys

import can
import can.cli
from can.io.blf import BLFParseError

from common import cli
from common.canbus import open_bus, open_log
from common.outputs import CAN_LOG_SUFFIXES, atomic_write_text, output_file
from common.realtime import request_realtime_priority
from controller import ecu_backend
from controller.calibration_options import ROADS, add_calibration_arguments
from controller.runtime import (
    CalibrationRefusedError,
    EcuConfig,
    EcuNode,
    EcuRuntime,
    replay,
)

PROG = "abs-ecu"


def build_parser() -> argparse.ArgumentParser:
    ap = cli.ArgumentParser(prog=PROG, description="ABS sliding-mode ECU on CAN (python-can bus).")
    can.cli.add_bus_arguments(ap)
    add_calibration_arguments(ap)
    ap.add_argument("--period", type=cli.number(1.0e-4, 0.02, unit="s"), default=1.0e-3,
                    help="control period in s (default 0.001)")
    ap.add_argument("--mode", choices=("realtime", "lockstep"), default="realtime",
                    help="realtime: own 1 kHz timer; lockstep: one step per received sensor set")
    ap.add_argument("--log", type=output_file(CAN_LOG_SUFFIXES),
                    help="log every frame (python-can writer by extension: .log .asc .blf)")
    ap.add_argument("--duration", type=cli.number(0.0, lo_open=True, unit="s"),
                    help="stop after this many seconds (default: until a signal)")
    ap.add_argument("--spin", type=cli.number(0.0, 1.0e-3, unit="s"), default=2.0e-4,
                    help="spin before each deadline in s (default 2e-4)")
    ap.add_argument("--no-sync", dest="sync", action="store_false",
                    help="real time: do not lock the cycle phase onto the sensor frames")
    ap.add_argument("--rt-priority", type=cli.number(1, 99, integer=True), metavar="N",
                    help="run the loop with SCHED_FIFO priority N (1..99; needs CAP_SYS_NICE)")
    ap.add_argument("--stats", type=output_file((".json",)),
                    help="write loop timing statistics as JSON here at exit")
    ap.add_argument("--replay", type=cli.input_file("log file"), metavar="LOG",
                    help="no bus: feed a lockstep log's non-ECU frames into a fresh ECU, "
                         "compare ABS_PiezoCmd")
    return ap


def _config(ns: argparse.Namespace) -> EcuConfig:
    return EcuConfig(road=None if ns.road == "auto" else ROADS[ns.road],
                     sensing=None if ns.sensing == "auto" else ns.sensing, period_s=ns.period,
                     target_mode=ns.target)


def _replay(ns: argparse.Namespace) -> int:
    try:
        produced, logged = replay(str(ns.replay), _config(ns))
    except (ValueError, OSError, EOFError, struct.error, BLFParseError) as exc:  # not a readable log
        raise cli.UsageError(f"cannot replay {ns.replay}: {exc}") from None
    if not logged:
        raise cli.UsageError(f"cannot replay {ns.replay}: it holds no ABS_PiezoCmd to compare with "
                             "(a lockstep log of a run is needed)")
    n = min(len(produced), len(logged))
    first_diff = next((i for i in range(n) if produced[i] != logged[i]), None)
    same = first_diff is None and len(produced) == len(logged)
    at = n if first_diff is None else first_diff
    verdict = "identical" if same else f"first difference at command {at}"
    print(f"{PROG} replay: {len(produced)} commands computed, {len(logged)} in the log, {verdict}")
    return 0 if same else 1


def _main(argv: list[str] | None) -> int:
    ns = build_parser().parse_args(argv)
    if ns.replay is not None:
        return _replay(ns)
    try:
        node = EcuNode(_config(ns))
    except ValueError as exc:
        raise cli.UsageError(str(exc)) from None
    bus = open_bus(ns)
    try:
        rt = EcuRuntime(node, bus, log=open_log(ns.log), spin_s=ns.spin, sync=ns.sync)
        # the handlers only set a flag: the loop ends its cycle, commands the safe state and flushes
        signal.signal(signal.SIGINT, rt.request_stop)
        signal.signal(signal.SIGTERM, rt.request_stop)
        request_realtime_priority(PROG, ns.rt_priority)
        # the node's form, as ABS_ECU_BACKEND chose it (controller.ecu_backend: the C node where built)
        print(f"{PROG}: {ns.mode} on {bus.channel_info}, period {ns.period * 1e3:g} ms, node {node.backend} "
              f"({ecu_backend.BACKEND_REASON})", flush=True)
        try:
            stats = rt.run_lockstep(ns.duration) if ns.mode == "lockstep" else rt.run_realtime(ns.duration)
        except CalibrationRefusedError as exc:
            # paper mode refuses a custom road: the loop has already commanded the safe state
            raise cli.UsageError(str(exc)) from None
    finally:
        bus.shutdown()
    d = stats.as_dict()
    summary = ", ".join(f"{k}={v:g}" for k, v in d.items())
    print(f"{PROG}: stopped, safe state commanded; {summary}", flush=True)
    if ns.stats is not None:
        atomic_write_text(ns.stats, json.dumps(d, indent=2) + "\n")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``abs-ecu``: bad input is one line on stderr and exit status 2 (common.cli)."""
    return cli.run(lambda: _main(argv), PROG)


if __name__ == "__main__":
    sys.exit(main())
