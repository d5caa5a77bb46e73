"""``abs-plant`` / ``python -m plant_sim``: the vehicle + brake plant simulator on any python-can bus.

Examples::

    abs-plant -i socketcan -c vcan0 --road wet_asphalt --speed 25
    abs-plant -i remote -c ws://127.0.0.1:54701/ --scenario plant_sim/scenarios/dry_10.toml \\
        --mode lockstep --log plant.log --results result.json
    abs-plant -i socketcan -c vcan0 --fault sensor_stuck,wheel=RL,start_s=0.5

Flags override the scenario file; ``--fault`` specs (``KIND[,key=value]...``, see
:func:`plant_sim.faults.parse_fault`) are added after its ``[[faults]]``.  The run ends by itself when the
vehicle stops; the result is printed on stdout (one line) and written to ``--results``.  SIGINT/SIGTERM:
the run is aborted, the partial result reported (``aborted``), the log flushed, exit status 0.  Bad input:
one line, exit status 2.
"""

from __future__ import annotations

import argparse
import signal
import sys
from dataclasses import replace

import can.cli

from common import cli
from common.canbus import open_bus, open_log
from common.outputs import CAN_LOG_SUFFIXES, output_file
from common.realtime import request_realtime_priority
from plant_sim import inputs
from plant_sim.faults import FAULT_HELP, parse_fault
from plant_sim.metrics import write_results
from plant_sim.runtime import PlantRun, PlantRuntime
from plant_sim.scenario import Scenario, ScenarioError, load_scenario

PROG = "abs-plant"


def _sc(key: str) -> object:
    return inputs.option(inputs.ScenarioModel, key)


def build_parser() -> argparse.ArgumentParser:
    ap = cli.ArgumentParser(prog=PROG, description="ABS plant simulator on CAN (python-can bus).")
    can.cli.add_bus_arguments(ap)
    ap.add_argument("--scenario", type=cli.input_file("scenario file"),
                    help="scenario TOML (see plant_sim/scenarios/ and docs/inputs.md)")
    ap.add_argument("--road", help="a built-in surface, a surface .toml, or segments per side: "
                    "SURFACE,SURFACE@START_M,... and LEFT|RIGHT (see abs-sim --help)")
    ap.add_argument("--speed", type=_sc("initial_speed_mps"), help="initial speed in m/s")
    ap.add_argument("--controller", dest="controller", action="store_true", default=None,
                    help="apply the ECU's commands (default)")
    ap.add_argument("--no-controller", dest="controller", action="store_false",
                    help="ignore the ECU: conventional braking baseline")
    ap.add_argument("--sensing", choices=("ideal", "realistic"), help="ideal also sends SIM_Truth* frames")
    ap.add_argument("--seed", type=_sc("seed"), help="sensor-noise seed")
    ap.add_argument("--period", type=_sc("period_s"), help="control period in s (default 0.001)")
    ap.add_argument("--fault", action="append", metavar="SPEC",
                    help=FAULT_HELP + "; added after the scenario file's [[faults]]")
    ap.add_argument("--mode", choices=("realtime", "lockstep"), default="realtime")
    ap.add_argument("--log", type=output_file(CAN_LOG_SUFFIXES),
                    help="log every frame (python-can writer by extension: .log .asc .blf)")
    ap.add_argument("--results", type=output_file((".json",)), help="write the result as JSON here")
    ap.add_argument("--ecu-timeout", type=cli.number(0.0, 60.0, lo_open=True, unit="s"), default=0.05,
                    help="real time: ECU silence (s) before falling back to pass-through (default 0.05)")
    ap.add_argument("--lockstep-timeout", type=cli.number(0.0, 3600.0, lo_open=True, unit="s"), default=3.0,
                    help="lockstep: wall time (s) to wait for each command (default 3)")
    ap.add_argument("--wait-ecu", type=cli.number(0.0, 3600.0, lo_open=True, unit="s"), default=30.0,
                    help="wall time (s) to wait for the ECU to appear on the bus (default 30)")
    ap.add_argument("--spin", type=cli.number(0.0, 1.0e-3, unit="s"), default=2.0e-4,
                    help="spin before each deadline in s (default 2e-4)")
    ap.add_argument("--grace", type=cli.number(0.0, 0.01, unit="s"), default=5.0e-4,
                    help="real time: wait up to this long past a step for a late command (default 5e-4 s)")
    ap.add_argument("--rt-priority", type=cli.number(1, 99, integer=True), metavar="N",
                    help="run the loop with SCHED_FIFO priority N (1..99; needs CAP_SYS_NICE)")
    return ap


def scenario_from_args(ns: argparse.Namespace) -> Scenario:
    """The scenario of the command line: ``--scenario`` (or the defaults), the flags, then ``--fault``.

    Checked whole, surface file included.  Raises :class:`~plant_sim.scenario.ScenarioError`.
    """
    try:
        cli_faults = tuple(parse_fault(text) for text in getattr(ns, "fault", None) or ())
    except ValueError as exc:
        raise ScenarioError(f"argument --fault: {exc}") from None
    over = {"road": ns.road, "initial_speed_mps": ns.speed, "controller": ns.controller,
            "sensing": ns.sensing, "seed": ns.seed, "period_s": ns.period}
    if ns.scenario is not None:
        sc = load_scenario(ns.scenario, **over)
    else:
        sc = replace(Scenario(), **{k: v for k, v in over.items() if v is not None})
    if cli_faults:
        sc = replace(sc, faults=sc.faults + cli_faults)
    sc.validate("command line" if ns.scenario is None else f"{ns.scenario} with the flags")
    sc.surface()
    return sc


def _main(argv: list[str] | None) -> int:
    ns = build_parser().parse_args(argv)
    try:
        sc = scenario_from_args(ns)
    except inputs.InputError as exc:
        raise cli.UsageError(str(exc)) from None
    run = PlantRun(sc)
    bus = open_bus(ns)
    try:
        log = open_log(ns.log)
        request_realtime_priority(PROG, ns.rt_priority)
        rt = PlantRuntime(run, bus, log=log, spin_s=ns.spin, grace_s=ns.grace, ecu_timeout_s=ns.ecu_timeout,
                          lockstep_timeout_s=ns.lockstep_timeout, wait_ecu_s=ns.wait_ecu)
        signal.signal(signal.SIGINT, rt.request_stop)
        signal.signal(signal.SIGTERM, rt.request_stop)
        print(f"{PROG}: {ns.mode} on {bus.channel_info}: {sc.road} {sc.initial_speed_mps:g} m/s "
              f"{sc.sensing}, controller {'on' if sc.controller else 'off'}", flush=True)
        rt.on_start = lambda: print(f"{PROG}: running", flush=True)
        result = rt.execute(ns.mode)
    finally:
        bus.shutdown()
    print(result.line(), flush=True)
    if ns.results is not None:
        write_results(result, ns.results)
    return 0


def main(argv: list[str] | None = None) -> int:
    """``abs-plant``: bad input is one line on stderr and exit status 2 (common.cli)."""
    return cli.run(lambda: _main(argv), PROG)


if __name__ == "__main__":
    sys.exit(main())
