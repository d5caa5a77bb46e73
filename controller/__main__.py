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
import sys
from pathlib import Path
from typing import NoReturn

import can
import can.cli

from controller.core.params import Road
from controller.runtime import (
    CalibrationRefusedError,
    EcuConfig,
    EcuNode,
    EcuRuntime,
    replay,
    set_realtime_priority,
)

ROADS = {r.name.lower(): r for r in Road if r is not Road.CUSTOM}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, no usage dump
        _fail(f"{self.prog}: error: {message}")


def _fail(message: str) -> NoReturn:
    print(message, file=sys.stderr)
    raise SystemExit(2)


def _period(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: '{text}'") from None
    if not 1.0e-4 <= v <= 0.02:
        raise argparse.ArgumentTypeError("period must be within 0.0001 .. 0.02 s")
    return v


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="abs-ecu", description="ABS sliding-mode ECU on CAN (python-can bus).")
    can.cli.add_bus_arguments(ap)
    ap.add_argument("--road", choices=["auto", *ROADS], default="auto",
                    help="road calibration (default auto: from the SIM_Control frame, else dry_asphalt)")
    ap.add_argument("--sensing", choices=("auto", "ideal", "realistic"), default="auto",
                    help="ideal = use SIM_Truth* frames (default auto: from SIM_Control)")
    ap.add_argument("--target", choices=("adaptive", "paper"), default="adaptive",
                    help="slip target: adaptive (default) estimates the friction peak per wheel; paper uses "
                         "the road calibration's target slip and refuses a custom road")
    ap.add_argument("--period", type=_period, default=1.0e-3, help="control period in s (default 0.001)")
    ap.add_argument("--mode", choices=("realtime", "lockstep"), default="realtime",
                    help="realtime: own 1 kHz timer; lockstep: one step per received sensor set")
    ap.add_argument("--log", type=Path,
                    help="log every frame (python-can writer by extension: .log .asc .blf)")
    ap.add_argument("--duration", type=float, help="stop after this many seconds (default: until a signal)")
    ap.add_argument("--spin", type=float, default=2.0e-4,
                    help="spin before each deadline in s (default 2e-4)")
    ap.add_argument("--no-sync", dest="sync", action="store_false",
                    help="real time: do not lock the cycle phase onto the sensor frames")
    ap.add_argument("--rt-priority", type=int, metavar="N",
                    help="run the loop with SCHED_FIFO priority N (1..99; needs CAP_SYS_NICE)")
    ap.add_argument("--stats", type=Path, help="write loop timing statistics as JSON here at exit")
    ap.add_argument("--replay", type=Path, metavar="LOG",
                    help="no bus: feed a lockstep log's non-ECU frames into a fresh ECU, "
                         "compare ABS_PiezoCmd")
    return ap


def _config(ns: argparse.Namespace) -> EcuConfig:
    return EcuConfig(road=None if ns.road == "auto" else ROADS[ns.road],
                     sensing=None if ns.sensing == "auto" else ns.sensing, period_s=ns.period,
                     target_mode=ns.target)


def _replay(ns: argparse.Namespace) -> int:
    if not ns.replay.is_file():
        _fail(f"abs-ecu: error: no such log file: {ns.replay}")
    try:
        produced, logged = replay(str(ns.replay), _config(ns))
    except (ValueError, OSError) as exc:
        _fail(f"abs-ecu: error: cannot replay {ns.replay}: {exc}")
    n = min(len(produced), len(logged))
    first_diff = next((i for i in range(n) if produced[i] != logged[i]), None)
    same = first_diff is None and len(produced) == len(logged)
    at = n if first_diff is None else first_diff
    verdict = "identical" if same else f"first difference at command {at}"
    print(f"abs-ecu replay: {len(produced)} commands computed, {len(logged)} in the log, {verdict}")
    return 0 if same else 1


def main(argv: list[str] | None = None) -> int:
    ns = build_parser().parse_args(argv)
    if ns.replay is not None:
        return _replay(ns)
    if ns.duration is not None and not ns.duration > 0.0:
        _fail("abs-ecu: error: --duration must be positive")
    if ns.log is not None and ns.log.suffix.lower() not in (".log", ".asc", ".blf", ".csv", ".txt", ".trc"):
        _fail(f"abs-ecu: error: unsupported log format '{ns.log.suffix}' (use .log, .asc or .blf)")
    if not 0.0 <= ns.spin <= 1.0e-3:
        _fail("abs-ecu: error: --spin must be within 0 .. 0.001 s")
    if ns.rt_priority is not None and not 1 <= ns.rt_priority <= 99:
        _fail("abs-ecu: error: --rt-priority must be within 1..99")
    try:
        node = EcuNode(_config(ns))
    except ValueError as exc:
        _fail(f"abs-ecu: error: {exc}")
    if ns.interface == "udp_multicast":
        # it joins a multicast group on the default route: frames would leave the machine
        _fail("abs-ecu: error: udp_multicast is not supported (use socketcan, virtual or a remote hub)")
    try:
        bus = can.cli.create_bus_from_namespace(ns)
    except Exception as exc:  # python-can raises many types for a bad interface/channel
        cause = exc.__cause__ or exc  # python-can wraps the backend error in an ArgumentError
        _fail(f"abs-ecu: error: cannot open the CAN bus "
              f"(interface {ns.interface}, channel {ns.channel}): {cause}")
    log = None
    try:
        if ns.log is not None:
            ns.log.parent.mkdir(parents=True, exist_ok=True)
            log = can.Logger(str(ns.log))
        rt = EcuRuntime(node, bus, log=log, spin_s=ns.spin, sync=ns.sync)
        # the handlers only set a flag: the loop ends its cycle, commands the safe state and flushes
        signal.signal(signal.SIGINT, rt.request_stop)
        signal.signal(signal.SIGTERM, rt.request_stop)
        if ns.rt_priority is not None:
            err = set_realtime_priority(ns.rt_priority)
            if err is not None:
                print(f"abs-ecu: warning: SCHED_FIFO not available ({err}); normal priority", file=sys.stderr)
        print(f"abs-ecu: {ns.mode} on {bus.channel_info}, period {ns.period * 1e3:g} ms", flush=True)
        try:
            stats = rt.run_lockstep(ns.duration) if ns.mode == "lockstep" else rt.run_realtime(ns.duration)
        except CalibrationRefusedError as exc:
            _fail(f"abs-ecu: error: {exc}")
    finally:
        bus.shutdown()
    d = stats.as_dict()
    summary = ", ".join(f"{k}={v:g}" for k, v in d.items())
    print(f"abs-ecu: stopped, safe state commanded; {summary}", flush=True)
    if ns.stats is not None:
        ns.stats.write_text(json.dumps(d, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
