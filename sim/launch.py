"""Run the ECU and the plant as two OS processes on CAN; print the result, the logs and the plots.

    python -m sim.launch --road wet_asphalt --speed 25            # real time
    python -m sim.launch --scenario plant_sim/scenarios/dry_10.toml --mode lockstep --out out/run1
    python -m sim.launch --mode lockstep --speed 20 --fault sensor_stuck,wheel=RL,start_s=0.5

Transport (``--bus auto``, the default): ``socketcan`` on ``vcan0`` when the kernel has CAN and the
interface exists (what a user sees with ``candump vcan0``), otherwise a local python-can-remote hub on
127.0.0.1 that this command starts and stops itself (:mod:`sim.hub`).  ``--bus hub`` / ``--bus vcan0``
force one.  Both processes log (``ecu.log``, ``plant.log``, candump format) into ``--out``; the plant
writes ``result.json``; ``plant.png`` is drawn from the plant log.  ``--fault`` specs are checked here
and passed on to the plant.  Every input (options, scenario and surface files, fault specs, the output
folder) is checked in this process, exactly as the plant will check it, before the output folder, the hub
or either process is created.  Exit status: the plant's; 2 on bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from common import cli
from common.outputs import check_output_dir, output_dir
from plant_sim import inputs
from plant_sim.faults import FAULT_HELP, format_fault, parse_fault
from sim.hub import Hub, HubError

PROG = "abs-launch"


def socketcan_available(channel: str = "vcan0") -> bool:
    """True when the kernel has CAN raw sockets and ``channel`` exists."""
    af_can = getattr(socket, "AF_CAN", None)
    if af_can is None:
        return False
    try:
        with socket.socket(af_can, socket.SOCK_RAW, socket.CAN_RAW):
            pass
    except OSError:
        return False
    return Path(f"/sys/class/net/{channel}").exists()


def _stop(proc: subprocess.Popen[bytes], timeout_s: float = 10.0) -> int:
    """SIGTERM, then SIGKILL after ``timeout_s``; returns the exit status."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout_s)
    return int(proc.returncode)


def run_two_processes(bus_args: list[str], plant_args: list[str], out: Path, mode: str,
                      ecu_args: list[str] | None = None, timeout_s: float = 300.0) -> tuple[int, int]:
    """Start ``abs-ecu`` then ``abs-plant`` on ``bus_args``; returns (plant status, ECU status)."""
    py = sys.executable
    with open(out / "ecu.out", "wb") as ecu_out:  # the child keeps its own copy of the descriptor
        ecu = subprocess.Popen(
            [py, "-m", "controller", *bus_args, "--mode", mode, "--log", str(out / "ecu.log"),
             "--stats", str(out / "ecu_stats.json"), *(ecu_args or [])],
            stdout=ecu_out, stderr=subprocess.STDOUT,
        )
    try:
        plant = subprocess.run(
            [py, "-m", "plant_sim", *bus_args, "--mode", mode, "--log", str(out / "plant.log"),
             "--results", str(out / "result.json"), *plant_args],
            timeout=timeout_s, check=False, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        )
        sys.stdout.write(plant.stdout.decode(errors="replace"))
        return plant.returncode, _stop(ecu)
    finally:
        _stop(ecu)


def build_parser() -> argparse.ArgumentParser:
    ap = cli.ArgumentParser(prog=PROG, description="ECU + plant as two processes on CAN")
    ap.add_argument("--bus", choices=("auto", "vcan0", "hub"), default="auto",
                    help="auto: vcan0 if the kernel has it, else a local python-can-remote hub")
    ap.add_argument("--mode", choices=("realtime", "lockstep"), default="realtime",
                    help="realtime: both on the wall clock; lockstep: deterministic, as fast as the bus")
    ap.add_argument("--out", type=output_dir(), help="output directory (default out/launch-<time>)")
    ap.add_argument("--no-plots", action="store_true", help="do not draw plant.png")
    ap.add_argument("--scenario", type=cli.input_file("scenario file"),
                    help="plant scenario TOML (plant_sim/scenarios/*.toml; keys: docs/inputs.md)")
    ap.add_argument("--road", help="a built-in surface, a surface .toml, or segments per side "
                                   "(abs-sim --help)")
    ap.add_argument("--speed", type=inputs.option(inputs.ScenarioModel, "initial_speed_mps"),
                    help="initial speed in m/s")
    ap.add_argument("--sensing", choices=("ideal", "realistic"))
    ap.add_argument("--seed", type=inputs.option(inputs.ScenarioModel, "seed"), help="sensor-noise seed")
    ap.add_argument("--no-controller", action="store_true", help="plant ignores the ECU (no-ABS baseline)")
    ap.add_argument("--target", choices=("adaptive", "paper"), default="adaptive",
                    help="ECU slip target (abs-ecu --target; default adaptive)")
    ap.add_argument("--fault", action="append", metavar="SPEC", help=FAULT_HELP + "; passed on to the plant")
    return ap


def _plant_args(ns: argparse.Namespace) -> list[str]:
    """The plant's command line, checked here as the plant will check it (UsageError if bad)."""
    from plant_sim.__main__ import build_parser as plant_parser
    from plant_sim.__main__ import scenario_from_args

    try:
        faults = [parse_fault(text) for text in ns.fault or ()]
    except ValueError as exc:
        raise cli.UsageError(f"argument --fault: {exc}") from None
    plant_args: list[str] = []
    for flag, value in (("--scenario", ns.scenario), ("--road", ns.road), ("--speed", ns.speed),
                        ("--sensing", ns.sensing), ("--seed", ns.seed)):
        if value is not None:
            plant_args += [flag, str(value)]
    if ns.no_controller:
        plant_args.append("--no-controller")
    for spec in faults:
        plant_args += ["--fault", format_fault(spec)]
    try:
        scenario_from_args(plant_parser().parse_args(plant_args))
    except inputs.InputError as exc:
        raise cli.UsageError(str(exc)) from None
    return plant_args


def _main(argv: list[str] | None) -> int:
    ns = build_parser().parse_args(argv)
    plant_args = _plant_args(ns)
    use_vcan = ns.bus == "vcan0" or (ns.bus == "auto" and socketcan_available())
    if ns.bus == "vcan0" and not socketcan_available():
        raise cli.UsageError("vcan0 is not available (no kernel CAN or no vcan0 interface)")
    out = ns.out or check_output_dir(Path("out") / time.strftime("launch-%Y%m%d-%H%M%S"), "output folder")
    # nothing was created up to here: a bad input costs nothing and leaves nothing behind
    out.mkdir(parents=True, exist_ok=True)
    hub: Hub | None = None
    try:
        if use_vcan:
            bus_args = ["-i", "socketcan", "-c", "vcan0"]
            where = "socketcan vcan0"
        else:
            hub = Hub(log_path=out / "hub.log").start()
            bus_args = hub.bus_args()
            where = f"python-can-remote hub {hub.channel}"
        print(f"{PROG}: ECU + plant ({ns.mode}) on {where}", flush=True)
        plant_rc, ecu_rc = run_two_processes(bus_args, plant_args, out, ns.mode, ["--target", ns.target])
    except HubError as exc:
        print(f"{PROG}: error: {cli.one_line(str(exc))}", file=sys.stderr)
        return 1
    finally:
        if hub is not None:
            hub.stop()
    if ecu_rc != 0:  # e.g. paper mode refusing a custom road: its message, not a pass-through result
        lines = (out / "ecu.out").read_text(errors="replace").strip().splitlines()
        print(f"{PROG}: error: the ECU failed (exit status {ecu_rc}): "
              f"{cli.one_line(lines[-1]) if lines else '(no output)'}", file=sys.stderr)
        return ecu_rc
    if plant_rc != 0:
        print(f"{PROG}: error: the plant ended with exit status {plant_rc} (its output is above; "
              f"ECU output: {out / 'ecu.out'})", file=sys.stderr)
        return plant_rc
    stats_file = out / "ecu_stats.json"
    if stats_file.is_file():
        stats = json.loads(stats_file.read_text())
        loop = ", ".join(f"{k}={v:g}" for k, v in stats.items())
        print(f"{PROG}: ECU exit status {ecu_rc}; ECU loop: {loop}")
    else:
        print(f"{PROG}: ECU exit status {ecu_rc}; no loop statistics (see {out / 'ecu.out'})")
    print(f"{PROG}: result {out / 'result.json'}")
    print(f"{PROG}: logs   {out / 'ecu.log'}  {out / 'plant.log'}  (candump -L format)")
    if not ns.no_plots:
        from sim.logplot import plot

        print(f"{PROG}: plot   {plot(out / 'plant.log', out / 'plant.png')}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``abs-launch``: bad input is one line on stderr and exit status 2 (common.cli)."""
    return cli.run(lambda: _main(argv), PROG)


if __name__ == "__main__":
    sys.exit(main())
