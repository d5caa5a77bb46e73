"""An ABS that is not told the road: the adaptive slip target against the oracle and locked wheels.

    python -m bench.adaptive [--json PATH] [--figure PATH] [--workers N] [--quick] [--only TEXT]
                             [--calibration initial|fixed]

Every case is one stop run three times with the offline loop (sim.offline): the adaptive controller
(``target_mode = "adaptive"``, the peak search of controller.core.estimator.peak_search), the oracle (the
paper-mode controller told each wheel's true peak slip at every instant: one paper-mode core per wheel,
calibrated for the surface under that wheel and recalibrated when it changes, ``RunConfig(oracle=True)``;
split-mu included) and locked wheels (no ABS, 160 bar; one run per road and speed, shared by its sensing
cases). JSON::

    {"cases": [{"name", "surfaces", "v0_mps", "sensing", "seed", "distance_m", "oracle_distance_m",
                "locked_distance_m", "longest_lock_s", "peak_yaw_moment_nm"}],
     "paper_reductions_adaptive": [{"road", "v0_mps", "reduction_percent", "paper_percent",
                                    "difference_points"}],
     "goals": [...], "rear_select_low": [...], "machine": {...}}

Goals per case: adaptive distance <= 1.05 x oracle and <= locked; longest lock <= 0.1 s while the vehicle is
above the hand-back speed (1 m/s); ``goals`` counts the cases meeting each. Paper's Table 2 in adaptive mode:
every reduction within 3 points. ``rear_select_low``: the split-mu roads from 20 m/s with the rear axle's
select-low on and off (distance, peak yaw moment, longest lock). A stop that does not end within
sim.offline's 60 s (ice from 45 m/s, every controller) is compared at that cut-off (distance in 60 s).

Cases (the issue's list): every shipped surface x 5, 10, 20, 30, 45 m/s x ideal sensing (seed 0) and
realistic sensing (seeds 0, 1, 2); surface changes between dry asphalt, wet asphalt, wet jennite and snow,
every pair in both directions, 8 m and 20 m into a 25 m/s stop (realistic, seed 0); split-mu dry | jennite and
wet | snow from 20 m/s (ideal, realistic seed 0); starts from 3, 3.5, 4, 5 and 6 m/s on dry asphalt, wet
asphalt, wet jennite and snow (ideal; realistic seeds 0, 1, 2). ``--quick`` (bench.all): a subset of the
list, about a minute on two cores.

The adaptive controller estimates the target slip; the nominal tyre curve its observer and model start from
is, by default (``--calibration initial``), that of the stop's first surface, as RunConfig gives it (its
shape, and its level until the search's first hold ends, 80 ms): that much of the road is still told.
``--calibration fixed`` gives the ECU one calibration for every road (dry asphalt's), so nothing of the road
is told (docs/model.md section 7 has both results).
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import format_goals, goal_row, machine, write_json
from bench.paper import DISTANCES
from common import cli
from common.outputs import atomic_path, output_file
from controller.core.params import ControllerParams
from plant_sim.road import parse_road
from plant_sim.tyre import builtin_surfaces
from sim.offline import RunConfig, RunResult, run

HAND_BACK_SPEED_MPS = ControllerParams().abs_off_speed_mps
SPEEDS_MPS = (5.0, 10.0, 20.0, 30.0, 45.0)
LOW_SPEEDS_MPS = (3.0, 3.5, 4.0, 5.0, 6.0)
SEEDS = (0, 1, 2)  # realistic sensing; ideal sensing is deterministic (seed 0)
CHANGE_SURFACES = ("dry_asphalt", "wet_asphalt", "wet_jennite", "snow")
CHANGE_AT_M = (8.0, 20.0)
SPLITS = ("dry_asphalt|wet_jennite", "wet_asphalt|snow")
LOW_SPEED_SURFACES = ("dry_asphalt", "wet_asphalt", "wet_jennite", "snow")
CASE_FIELDS = ("name", "surfaces", "v0_mps", "sensing", "seed", "distance_m", "oracle_distance_m",
               "locked_distance_m", "longest_lock_s", "peak_yaw_moment_nm")
ORACLE_RATIO = 1.05
LOCK_S = 0.1


@dataclass(frozen=True, slots=True)
class Case:
    name: str
    road: str
    v0_mps: float
    sensing: str
    seed: int = 0
    group: str = "uniform"  # uniform | change | split | low speed (the figure's grouping)
    calibration: str = "initial"  # the ECU's nominal curve: CALIBRATIONS


#: the ECU's calibration in adaptive mode (the target slip is estimated either way): "initial", the nominal
#: tyre curve of the stop's first surface (RunConfig's default: its shape, and its level until the search's
#: first hold ends); "fixed", one calibration for every road (dry asphalt's, ControllerParams' default, which
#: abs-ecu also takes for a surface it has no calibration for): nothing of the road is told
CALIBRATIONS = ("initial", "fixed")


def _adaptive_config(surface: Any, v0_mps: float, calibration: str, **kw: Any) -> RunConfig:
    if calibration == "fixed":
        return RunConfig(surface, v0_mps, ecu=replace(ControllerParams(), target_mode="adaptive"), **kw)
    return RunConfig(surface, v0_mps, target_mode="adaptive", **kw)


def _sensings(seeds: tuple[int, ...] = SEEDS) -> list[tuple[str, int]]:
    return [("ideal", 0)] + [("realistic", s) for s in seeds]


def _label(sensing: str, seed: int) -> str:
    return sensing if sensing == "ideal" else f"{sensing} s{seed}"


def cases(quick: bool = False) -> list[Case]:
    """The issue's case list, or (``quick``) the subset bench.all runs."""
    out: list[Case] = []
    surfaces = ("dry_asphalt", "wet_jennite", "snow") if quick else tuple(builtin_surfaces())
    speeds = (10.0, 20.0) if quick else SPEEDS_MPS
    sensings = [("ideal", 0), ("realistic", 0)] if quick else _sensings()
    for road in surfaces:
        for v0 in speeds:
            for sensing, seed in sensings:
                out.append(Case(f"{road} {v0:g} m/s {_label(sensing, seed)}", road, v0, sensing, seed))
    pairs = [("dry_asphalt", "wet_jennite"), ("wet_asphalt", "snow")] if quick else [
        (a, b) for k, a in enumerate(CHANGE_SURFACES) for b in CHANGE_SURFACES[k + 1:]]
    for a, b in pairs:
        for first, second in ((a, b), (b, a)):
            for at in CHANGE_AT_M:
                if quick and at != 20.0:
                    continue
                out.append(Case(f"{first} -> {second} at {at:g} m", f"{first},{second}@{at:g}", 25.0,
                                "realistic", 0, "change"))
    for road in SPLITS:
        for sensing, seed in [("ideal", 0), ("realistic", 0)]:
            if quick and sensing == "ideal":
                continue
            out.append(Case(f"split {road} {_label(sensing, seed)}", road, 20.0, sensing, seed, "split"))
    low = ("dry_asphalt", "wet_jennite") if quick else LOW_SPEED_SURFACES
    for road in low:
        for v0 in (3.0, 4.0, 5.0) if quick else LOW_SPEEDS_MPS:
            for sensing, seed in [("realistic", 0)] if quick else _sensings():
                name = f"low speed {road} {v0:g} m/s {_label(sensing, seed)}"
                out.append(Case(name, road, v0, sensing, seed, "low speed"))
    return out


def longest_lock_s(r: RunResult) -> float:
    """Longest time any wheel stands still (omega = 0) while the vehicle is above the hand-back speed."""
    s = r.series
    t = s["time_s"]
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    fast = s["speed_mps"] > HAND_BACK_SPEED_MPS
    best = 0
    for i in range(4):
        run_len = 0
        for locked in (s["wheel_speed_radps"][:, i] <= 0.0) & fast:
            run_len = run_len + 1 if locked else 0
            best = max(best, run_len)
    return best * dt


def locked_distance_m(key: tuple[str, float]) -> float:
    """Locked wheels (no ABS): the same for every sensing and seed of a road and speed."""
    road, v0 = key
    return run(RunConfig(parse_road(road), v0, controller=False, record=False)).stop_distance_m


def run_case(c: Case, locked_m: float | None = None) -> dict[str, Any]:
    """One case's row (``CASE_FIELDS``) plus ``_trace`` (FL's peak-slip estimate and truth, for the figure)
    and ``_group``; ``locked_m``: the locked-wheel distance when already known."""
    road = parse_road(c.road)
    adaptive = run(_adaptive_config(road, c.v0_mps, c.calibration, sensing=c.sensing, seed=c.seed))
    oracle = run(RunConfig(road, c.v0_mps, sensing=c.sensing, seed=c.seed, oracle=True, record=False))
    s = adaptive.series
    row: dict[str, Any] = {
        "name": c.name, "surfaces": road.name, "v0_mps": c.v0_mps, "sensing": c.sensing, "seed": c.seed,
        "distance_m": adaptive.stop_distance_m,
        "oracle_distance_m": oracle.stop_distance_m,
        "locked_distance_m": locked_m if locked_m is not None else locked_distance_m((c.road, c.v0_mps)),
        "longest_lock_s": longest_lock_s(adaptive),
        "peak_yaw_moment_nm": adaptive.peak_yaw_moment_nm,
    }
    # the peak-slip estimate of FL against the truth, for the figure (every 10th period)
    row["_trace"] = (s["time_s"][::10], s["peak_slip_estimate"][::10, 0], s["surface_slip_peak"][::10, 0])
    row["_group"] = c.group
    return row


def _run_case(args: tuple[Case, float]) -> dict[str, Any]:
    return run_case(*args)


def goal_flags(r: dict[str, Any]) -> tuple[bool, bool, bool]:
    """(within 1.05 x oracle, not longer than locked wheels, no lock beyond 0.1 s above the hand-back)."""
    d = r["distance_m"]
    lock_ok = r["longest_lock_s"] <= LOCK_S
    return d <= ORACLE_RATIO * r["oracle_distance_m"], d <= r["locked_distance_m"], lock_ok


def goals(rows: list[dict[str, Any]], table: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per-goal pass counts and the worst values (bench.all renders them)."""
    flags = [goal_flags(r) for r in rows]
    n = len(rows)
    out = [
        goal_row("cases within 1.05 x oracle", sum(f[0] for f in flags), n, "cases", True),
        goal_row("cases not longer than locked", sum(f[1] for f in flags), n, "cases", True),
        goal_row("cases without a lock > 0.1 s", sum(f[2] for f in flags), n, "cases", True),
        goal_row("cases meeting every goal", sum(all(f) for f in flags), n, "cases", True),
        goal_row("worst adaptive / oracle", max(r["distance_m"] / r["oracle_distance_m"] for r in rows),
                 ORACLE_RATIO, "-", False),
        goal_row("worst adaptive / locked", max(r["distance_m"] / r["locked_distance_m"] for r in rows),
                 1.0, "-", False),
        goal_row("longest lock above 1 m/s", max(r["longest_lock_s"] for r in rows), LOCK_S, "s", False),
    ]
    if table:
        out.append(goal_row("worst Table 2 difference (adaptive)",
                            max(abs(t["difference_points"]) for t in table), 3.0, "points", False))
    return out


def select_low_case(key: tuple[str, str]) -> dict[str, Any]:
    """Rear-axle select-low (``ControllerParams.rear_select_low``) against the default on one split-mu road,
    adaptive mode, 20 m/s, seed 0: distance and peak yaw moment of each."""
    from dataclasses import replace

    road, sensing = key
    profile = parse_road(road)
    out: dict[str, Any] = {"surfaces": road, "v0_mps": 20.0, "sensing": sensing}
    for tag, on in (("", False), ("select_low_", True)):
        base = RunConfig(profile, 20.0, target_mode="adaptive").controller_params()
        ecu = replace(base, rear_select_low=on)
        r = run(RunConfig(profile, 20.0, sensing=sensing, ecu=ecu))
        out[f"{tag}distance_m"] = r.stop_distance_m
        out[f"{tag}peak_yaw_moment_nm"] = r.peak_yaw_moment_nm
        out[f"{tag}longest_lock_s"] = longest_lock_s(r)
    return out


def paper_table_adaptive(workers: int, calibration: str = "initial") -> list[dict[str, Any]]:
    keys = [(road, v0, calibration) for road, v0 in sorted(DISTANCES)]
    with ProcessPoolExecutor(workers) as ex:
        rows = list(ex.map(_table_case, keys))
    return rows


def _table_case(key: tuple[str, float, str]) -> dict[str, Any]:
    road, v0, calibration = key
    surface = parse_road(road)
    ctl = run(_adaptive_config(surface, v0, calibration, record=False))
    unc = run(RunConfig(surface, v0, controller=False, record=False))
    red = 100.0 * (1.0 - ctl.stop_distance_m / unc.stop_distance_m)
    paper = DISTANCES[(road, v0)][2]
    return {"road": road, "v0_mps": v0, "reduction_percent": red, "paper_percent": paper,
            "difference_points": red - paper}


def figure(rows: list[dict[str, Any]], path: Path) -> Path:
    """Top: FL's peak-slip estimate against the truth in surface changes 20 m into the stop. Bottom: every
    case's distance against the oracle and against locked wheels, grouped as the case list."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(12, 10))
    shown = [r for r in rows if "->" in r["name"] and r["name"].endswith("20 m")][:6]
    for r in shown:
        t, est, true = r["_trace"]
        line = ax1.plot(t, est, lw=0.9, label=f"{r['name']}: estimate (FL)")[0]
        ax1.plot(t, true, lw=1.5, ls="--", color=line.get_color())
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel("peak slip [-]")
    ax1.set_title("estimated (solid) vs true (dashed) peak slip, surface changes 20 m into a 25 m/s stop")
    if shown:
        ax1.legend(fontsize=7)
    ax1.grid(True, lw=0.3)
    x = np.arange(len(rows))
    ratio = np.array([r["distance_m"] / r["oracle_distance_m"] for r in rows])
    locked = np.array([r["distance_m"] / r["locked_distance_m"] for r in rows])
    ax2.scatter(x, ratio, s=10, label="adaptive / oracle")
    ax2.scatter(x, locked, s=10, marker="x", label="adaptive / locked wheels")
    ax2.axhline(ORACLE_RATIO, color="r", ls=":", lw=0.8, label=f"goal vs oracle {ORACLE_RATIO}")
    ax2.axhline(1.0, color="k", lw=0.6)
    groups = [r["_group"] for r in rows]
    starts = [k for k in range(len(rows)) if k == 0 or groups[k] != groups[k - 1]]
    for k in starts:
        ax2.axvline(k - 0.5, color="0.6", lw=0.5)
        ax2.text(k, 1.27, groups[k], fontsize=8, va="top")
    ax2.set_xlabel("case (in the order of the JSON's cases)")
    ax2.set_ylabel("distance ratio [-]")
    ax2.set_ylim(0.5, 1.3)
    ax2.legend(fontsize=7, loc="lower right")
    ax2.grid(True, axis="y", lw=0.3)
    ax2.set_title(f"each case's distance against the oracle and locked wheels ({len(rows)} cases)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


PROG = "python -m bench.adaptive"


def build_parser() -> argparse.ArgumentParser:
    ap = cli.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=output_file((".json",)), help="write the results as JSON")
    ap.add_argument("--figure", type=output_file((".png",)), default=Path("bench/figures/adaptive.png"),
                    help="figure path (default bench/figures/adaptive.png)")
    ap.add_argument("--workers", type=cli.number(1, 64, integer=True), default=2,
                    help="processes (default 2)")
    ap.add_argument("--quick", action="store_true", help="the subset bench.all runs (about a minute)")
    ap.add_argument("--only", help="run only the cases whose name contains this text (no Table 2)")
    ap.add_argument("--calibration", choices=CALIBRATIONS, default="initial",
                    help="the ECU's nominal tyre curve: the first surface's (default) or one fixed "
                         "calibration (dry asphalt's) for every road")
    return ap


def main(argv: list[str] | None = None) -> int:
    """``python -m bench.adaptive``: bad input is one line on stderr and exit status 2 (common.cli)."""
    return cli.run(lambda: _main(argv), PROG)


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    workers = int(args.workers)
    todo = [replace(c, calibration=args.calibration) for c in cases(args.quick)
            if args.only is None or args.only in c.name]
    if not todo:
        raise cli.UsageError(f"no case name contains {args.only!r}")
    from tqdm import tqdm

    keys = sorted({(c.road, c.v0_mps) for c in todo})
    with ProcessPoolExecutor(workers) as ex:
        done = tqdm(ex.map(locked_distance_m, keys), total=len(keys), desc="bench.adaptive locked",
                    unit="stop", file=sys.stderr)
        locked = dict(zip(keys, done, strict=True))
        rows = list(tqdm(ex.map(_run_case, [(c, locked[(c.road, c.v0_mps)]) for c in todo]), total=len(todo),
                         desc="bench.adaptive", unit="case", file=sys.stderr))
    table = paper_table_adaptive(workers, args.calibration) if args.only is None else []
    low = []
    if args.only is None:
        with ProcessPoolExecutor(workers) as ex:
            low = list(ex.map(select_low_case, [(r, s) for r in SPLITS for s in ("ideal", "realistic")]))
    for r in rows:
        missed = [n for n, f in zip(("oracle", "locked", "lock"), goal_flags(r), strict=True) if not f]
        print(f"{r['name']:48s} {r['distance_m']:8.2f} m  oracle {r['oracle_distance_m']:8.2f}  "
              f"locked {r['locked_distance_m']:8.2f}  lock {r['longest_lock_s']:.3f} s  "
              f"yaw {r['peak_yaw_moment_nm']:6.0f} N m  {'MISSED ' + ','.join(missed) if missed else 'met'}")
    for t in table:
        print(f"Table 2 adaptive {t['road']:12s} {t['v0_mps']:4.0f} m/s: {t['reduction_percent']:5.1f} % "
              f"(paper {t['paper_percent']:.1f} %, {t['difference_points']:+.1f} points)")
    for x in low:
        print(f"select-low {x['surfaces']:24s} {x['sensing']:9s}: {x['distance_m']:6.2f} -> "
              f"{x['select_low_distance_m']:6.2f} m, peak yaw {x['peak_yaw_moment_nm']:5.0f} -> "
              f"{x['select_low_peak_yaw_moment_nm']:5.0f} N m")
    goal_list = goals(rows, table)
    print(format_goals(goal_list))
    fig = figure(rows, args.figure)
    print(f"figure: {fig}")
    cases_out = [{k: r[k] for k in CASE_FIELDS} for r in rows]
    write_json(args.json, {"cases": cases_out, "paper_reductions_adaptive": table, "goals": goal_list,
                           "rear_select_low": low, "calibration": args.calibration, "machine": machine()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
