"""``abs-sim``: one braking scenario in-process (no CAN), with results, time series and plots.

Examples::

    abs-sim --road dry_asphalt --speed 20
    abs-sim --road wet_jennite --speed 30 --sensing realistic --seed 3 --out out/jennite30
    abs-sim --road my_surface.toml --speed 15 --no-controller --format npz
    abs-sim --road 'wet_jennite,dry_asphalt@12' --speed 25        # surface change 12 m into the stop
    abs-sim --road 'dry_asphalt|wet_jennite' --speed 20           # split-mu: left | right wheels
    abs-sim --bus virtual --speed 10 --fault sensor_stuck,wheel=RL,start_s=0.3

By default the scenario runs twice, with and without the controller, so that the reduction and the
distance bar chart (paper Figs. 9/11/13) can be shown; ``--no-compare`` runs only the requested case.
``--fault`` (plant-side fault injection, ``KIND[,key=value]...``) needs ``--bus virtual``: the default
in-process loop has no CAN frames and no plant runtime to inject into.
Every input (options, surface file, fault specs, output paths) is checked before the first run; files
are written only after the runs, each atomically.  A run that does not stop within the simulated
time is reported as such ("did not stop", with the distance, time and speed at the cut-off).
Exit status: 0 on success, 2 on bad input (one line on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import sys
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np

from common import cli
from common.outputs import atomic_path, atomic_write_text, child_path, output_dir, output_file
from plant_sim import inputs
from plant_sim.faults import FAULT_HELP, FaultSpec, parse_fault
from plant_sim.params import PlantParams, ValveParams
from plant_sim.road import as_profile, parse_road
from plant_sim.tyre import SurfaceError
from sim.offline import RunConfig, RunResult, run

PROG = "abs-sim"
WHEELS = ("FL", "FR", "RL", "RR")


def build_parser() -> argparse.ArgumentParser:
    ap = cli.ArgumentParser(
        prog=PROG, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--road",
        default="dry_asphalt",
        help="a built-in surface (dry_asphalt, wet_asphalt, wet_jennite, snow, ice, wet_cobblestone) or a "
             "surface .toml file (keys: docs/inputs.md); segments along the road as "
             "SURFACE,SURFACE@START_M,... (m from the front axle at brake onset); LEFT|RIGHT for different "
             "surfaces under the left and right wheels (default dry_asphalt)",
    )
    ap.add_argument("--speed", type=inputs.option(inputs.ScenarioModel, "initial_speed_mps"), default=20.0,
                    help="initial speed in m/s (default 20)")
    ap.add_argument(
        "--no-controller", action="store_true", help="brake without ABS (master-cylinder pressure)"
    )
    ap.add_argument(
        "--sensing",
        choices=("ideal", "realistic"),
        default="ideal",
        help="ideal: true speed and slip rate (paper); realistic: estimated speed, tone-ring sensors",
    )
    ap.add_argument("--seed", type=inputs.option(inputs.ScenarioModel, "seed"), default=0,
                    help="seed of the sensor noise (default 0)")
    ap.add_argument("--target", choices=("adaptive", "paper"), default="adaptive",
                    help="slip target: adaptive (default) estimates the friction peak per wheel; paper is "
                         "told the road (the calibration of the first surface under the front-left wheel)")
    ap.add_argument(
        "--valve-model",
        choices=("first_order", "second_order", "nonlinear"),
        default="first_order",
        help="pressure dynamics of the plant (default first_order, the paper's eq. 12)",
    )
    ap.add_argument("--out", type=output_dir(), default="out/abs-sim",
                    help="output folder (default out/abs-sim)")
    ap.add_argument("--format", choices=("csv", "npz"), default="csv", help="time-series file format")
    ap.add_argument("--no-plots", action="store_true", help="do not write PNG figures")
    ap.add_argument("--no-compare", action="store_true", help="run only the requested case")
    ap.add_argument("--json", type=output_file((".json",)),
                    help="also write the summary as JSON to this path")
    ap.add_argument("--bus", choices=("none", "virtual"), default="none",
                    help="virtual: ECU and plant in this process over python-can's virtual bus (CAN frames, "
                         "logs in --out); default none: the in-process loop without CAN")
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                    help="timing with --bus virtual (default lockstep)")
    ap.add_argument("--fault", action="append", metavar="SPEC",
                    help=FAULT_HELP + "; needs --bus virtual")
    return ap


def _run_on_virtual_bus(args: argparse.Namespace, plant: PlantParams,
                        faults: tuple[FaultSpec, ...] = ()) -> int:
    """``--bus virtual``: one stop through the CAN codec and python-can (sim.bus_run), with ``faults``."""
    from controller.node import CalibrationRefusedError, EcuConfig
    from plant_sim.runtime import PlantRun, Scenario, write_results
    from sim.bus_run import run_virtual
    from sim.logplot import plot

    sc = Scenario(road=args.road, initial_speed_mps=args.speed, controller=not args.no_controller,
                  sensing=args.sensing, seed=args.seed, faults=faults)
    try:
        sc.validate("command line")
        PlantRun(sc, params=plant)  # everything the plant checks, before the ECU thread starts
    except ValueError as exc:
        raise cli.UsageError(str(exc)) from None
    ecu_log, plant_log = args.out / "ecu.log", args.out / "plant.log"
    # each log appears under its name only once its run has finished (no half-written files)
    try:
        with (_folder_kept_only_if_used(args.out), atomic_path(ecu_log) as ecu_tmp,
              atomic_path(plant_log) as plant_tmp):
            result = run_virtual(sc, args.mode, ecu=EcuConfig(period_s=sc.period_s, target_mode=args.target),
                                 ecu_log=ecu_tmp, plant_log=plant_tmp, plant_params=plant)
    except CalibrationRefusedError as exc:
        raise cli.UsageError(str(exc)) from None
    print(result.line())
    write_results(result, args.out / "result.json")
    files = [args.out / "result.json", ecu_log, plant_log]
    if not args.no_plots:
        files.append(plot(plant_log, args.out / "plant.png"))
    if args.json:
        atomic_write_text(args.json, result.to_json() + "\n")
        files.append(args.json)
    print("wrote: " + ", ".join(str(f) for f in files))
    return 0


@contextlib.contextmanager
def _folder_kept_only_if_used(folder: Path) -> Iterator[None]:
    """Create ``folder``; if the block fails and leaves it empty, remove it again (no empty husks)."""
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    try:
        yield
    except BaseException:
        if created and not any(folder.iterdir()):
            folder.rmdir()
        raise


def write_series(result: RunResult, path: Path, fmt: str) -> Path:
    """Write the run's time series as CSV (one column per wheel quantity) or NPZ, atomically."""
    s = result.series
    if fmt == "npz":
        out = path.with_suffix(".npz")
        with atomic_path(out) as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(fh, **s)
        return out
    out = path.with_suffix(".csv")
    columns: list[tuple[str, np.ndarray]] = []
    for name, arr in s.items():
        if arr.ndim == 2:
            columns.extend((f"{name}_{WHEELS[i]}", arr[:, i]) for i in range(arr.shape[1]))
        else:
            columns.append((name, arr))
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow([c[0] for c in columns])
    for row in zip(*(c[1] for c in columns), strict=True):
        w.writerow([f"{x:.6g}" for x in row])
    atomic_write_text(out, buf.getvalue())
    return out


def _print_result(label: str, r: RunResult) -> None:
    print(f"{label}: {r.outcome()}")
    if r.config.controller:
        rms = "  ".join(f"{w} {x:.4f}" for w, x in zip(WHEELS, r.slip_rms, strict=True))
        print(f"  slip RMS error (from 0.3 s to 2 m/s): {rms}")
        print(f"  peak |voltage| {r.peak_voltage_v:.1f} V")
    peaks = "  ".join(f"{w} {p / 1e5:.1f}" for w, p in zip(WHEELS, r.peak_pressure_pa, strict=True))
    print(f"  peak brake pressure [bar]: {peaks}")
    if as_profile(r.config.surface).is_split:
        print(f"  peak yaw moment of the brake forces: {r.peak_yaw_moment_nm:.0f} N m")


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    try:
        faults = tuple(parse_fault(text) for text in args.fault or ())
    except ValueError as exc:
        raise cli.UsageError(f"argument --fault: {exc}") from None
    if faults and args.bus != "virtual":
        raise cli.UsageError("--fault needs --bus virtual (the default --bus none loop has no CAN "
                             "frames and no plant runtime to inject faults into)")
    try:
        surface = parse_road(args.road)
    except SurfaceError as exc:
        raise cli.UsageError(str(exc)) from None
    plant = replace(PlantParams(), valve=ValveParams(model=args.valve_model))
    base = RunConfig(
        surface,
        args.speed,
        controller=not args.no_controller,
        sensing=args.sensing,
        seed=args.seed,
        plant=plant,
        target_mode=args.target,
    )
    try:
        base.controller_params().validate()  # the ECU's calibration of this surface
    except ValueError as exc:
        raise cli.UsageError(f"{args.road}: no usable ECU calibration: {exc}") from None
    road_stem = surface.name.replace("|", "_vs_").replace(",", "_then_").replace("@", "_at_")
    stem = f"{road_stem}_{args.speed:g}mps_{'smc' if base.controller else 'noabs'}_{args.sensing}"
    names = [f"{stem}.{args.format}", f"{stem}.png", f"{stem}_distance.png"]
    paths = [child_path(args.out, n, "surface name") for n in names]

    if args.bus == "virtual":
        return _run_on_virtual_bus(args, plant, faults)
    main_run = run(base)
    other = None if args.no_compare else run(replace(base, controller=not base.controller))
    ctl, unc = (main_run, other) if base.controller else (other, main_run)

    _print_result("with controller" if base.controller else "without controller", main_run)
    if other is not None:
        _print_result("without controller" if base.controller else "with controller", other)
    if ctl is not None and unc is not None:
        if ctl.stopped and unc.stopped:
            red = 100.0 * (1.0 - ctl.stop_distance_m / unc.stop_distance_m)
            tred = 100.0 * (1.0 - ctl.stop_time_s / unc.stop_time_s)
            print(f"reduction: distance {red:.1f} %, braking time {tred:.1f} %")
        else:
            print("reduction: none computed (a run did not stop)")

    args.out.mkdir(parents=True, exist_ok=True)
    files = [write_series(main_run, paths[0], args.format)]
    if not args.no_plots:
        from sim.plots import plot_distance_bars, plot_run

        if ctl is not None:
            files.append(plot_run(ctl, paths[1], uncontrolled=unc))
        if ctl is not None and unc is not None:
            files.append(
                plot_distance_bars(
                    surface.name,
                    [args.speed],
                    [unc.stop_distance_m],
                    [ctl.stop_distance_m],
                    paths[2],
                    without_stopped=[unc.stopped],
                    with_stopped=[ctl.stopped],
                )
            )
    summary = {
        "runs": [r.summary() for r in (main_run, other) if r is not None],
        "files": [str(f) for f in files],
    }
    if args.json:
        atomic_write_text(args.json, json.dumps(summary, indent=2) + "\n")
        files.append(args.json)
    print("wrote: " + ", ".join(str(f) for f in files))
    return 0


def main(argv: list[str] | None = None) -> int:
    """``abs-sim``: bad input is one line on stderr and exit status 2 (common.cli)."""
    return cli.run(lambda: _main(argv), PROG)


if __name__ == "__main__":
    sys.exit(main())
