"""An ABS that is not told the road: the adaptive slip target against the oracle and locked wheels.

    python -m bench.adaptive [--json PATH] [--figure PATH] [--workers N]

Every case is one stop run three times with the offline loop (sim.offline): the adaptive controller
(``target_mode = "adaptive"``, the peak search of controller.core.estimator.peak_search), the oracle (paper
mode told the true peak slip of the surface under the front-left wheel at every instant: its calibration is
switched when the surface changes) and locked wheels (no ABS, 160 bar). JSON::

    {"cases": [{"name", "surfaces", "v0_mps", "sensing", "seed", "distance_m", "oracle_distance_m",
                "locked_distance_m", "longest_lock_s", "peak_yaw_moment_nm", "goals_met"}],
     "paper_reductions_adaptive": [{"road", "v0_mps", "reduction_percent", "paper_percent",
                                    "difference_points"}],
     "goals": [...], "omitted": "..."}

Goals per case: adaptive distance <= 1.05 x oracle and <= locked; longest lock <= 0.1 s while the vehicle is
above the hand-back speed (1 m/s). Paper's Table 2 in adaptive mode: every reduction within 3 points.
The oracle is not defined for split-mu (one target for all wheels): ``oracle_distance_m`` is null there.

Case list (cut to what runs in minutes on two cores; the issue's full list is larger, see ``omitted``):
the six shipped surfaces at 10 and 20 m/s (ice at 10 only), ideal and realistic sensing (seed 0);
surface changes between dry asphalt, wet asphalt, wet jennite and snow, both directions, at 8 m and 20 m
from 25 m/s (realistic); split-mu dry | jennite and wet | snow from 20 m/s (realistic); starts from 3, 3.5,
4, 5 and 6 m/s on dry asphalt and wet jennite (realistic).
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import format_goals, goal_row, machine, write_json
from bench.paper import DISTANCES
from common import cli
from common.outputs import atomic_path, output_file
from controller.core.params import ControllerParams
from plant_sim.road import parse_road
from sim.offline import RunConfig, RunResult, run

HAND_BACK_SPEED_MPS = ControllerParams().abs_off_speed_mps
OMITTED = ("the issue's full grid (every surface x 5/10/20/30/45 m/s x ideal + realistic, 3 seeds) is cut "
           "to 10 and 20 m/s, seed 0; the oracle for split-mu (per-wheel targets) is not built")


@dataclass(frozen=True, slots=True)
class Case:
    name: str
    road: str
    v0_mps: float
    sensing: str
    seed: int = 0


def cases() -> list[Case]:
    out: list[Case] = []
    for road in ("dry_asphalt", "wet_asphalt", "wet_jennite", "snow", "wet_cobblestone", "ice"):
        for v0 in (10.0,) if road == "ice" else (10.0, 20.0):
            for sensing in ("ideal", "realistic"):
                out.append(Case(f"{road} {v0:g} m/s {sensing}", road, v0, sensing))
    pairs = [("dry_asphalt", "wet_jennite"), ("wet_asphalt", "snow"), ("dry_asphalt", "snow"),
             ("wet_asphalt", "wet_jennite")]
    for a, b in pairs:
        for first, second in ((a, b), (b, a)):
            for at in (8.0, 20.0):
                road = f"{first},{second}@{at:g}"
                out.append(Case(f"{first} -> {second} at {at:g} m", road, 25.0, "realistic"))
    for road in ("dry_asphalt|wet_jennite", "wet_asphalt|snow"):
        out.append(Case(f"split {road}", road, 20.0, "realistic"))
    for road in ("dry_asphalt", "wet_jennite"):
        for v0 in (3.0, 3.5, 4.0, 5.0, 6.0):
            out.append(Case(f"low speed {road} {v0:g} m/s", road, v0, "realistic"))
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


def run_case(c: Case) -> dict[str, Any]:
    road = parse_road(c.road)
    adaptive = run(RunConfig(road, c.v0_mps, sensing=c.sensing, seed=c.seed, target_mode="adaptive"))
    oracle = None
    if not road.is_split:
        oracle = run(RunConfig(road, c.v0_mps, sensing=c.sensing, seed=c.seed, oracle=True, record=False))
    locked = run(RunConfig(road, c.v0_mps, controller=False, record=False))
    s = adaptive.series
    row: dict[str, Any] = {
        "name": c.name, "surfaces": road.name, "v0_mps": c.v0_mps, "sensing": c.sensing, "seed": c.seed,
        "distance_m": adaptive.stop_distance_m,
        "oracle_distance_m": oracle.stop_distance_m if oracle is not None else None,
        "locked_distance_m": locked.stop_distance_m,
        "longest_lock_s": longest_lock_s(adaptive),
        "peak_yaw_moment_nm": adaptive.peak_yaw_moment_nm,
    }
    met = row["distance_m"] <= row["locked_distance_m"] and row["longest_lock_s"] <= 0.1
    if oracle is not None:
        met = met and row["distance_m"] <= 1.05 * row["oracle_distance_m"]
    row["goals_met"] = bool(met)
    # the peak-slip estimate of FL against the truth, for the figure (every 10th period)
    row["_trace"] = (s["time_s"][::10], s["peak_slip_estimate"][::10, 0], s["surface_slip_peak"][::10, 0])
    return row


def paper_table_adaptive(workers: int) -> list[dict[str, Any]]:
    keys = sorted(DISTANCES)
    with ProcessPoolExecutor(workers) as ex:
        rows = list(ex.map(_table_case, keys))
    return rows


def _table_case(key: tuple[str, float]) -> dict[str, Any]:
    road, v0 = key
    surface = parse_road(road)
    ctl = run(RunConfig(surface, v0, target_mode="adaptive", record=False))
    unc = run(RunConfig(surface, v0, controller=False, record=False))
    red = 100.0 * (1.0 - ctl.stop_distance_m / unc.stop_distance_m)
    paper = DISTANCES[key][2]
    return {"road": road, "v0_mps": v0, "reduction_percent": red, "paper_percent": paper,
            "difference_points": red - paper}


def figure(rows: list[dict[str, Any]], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 10))
    shown = [r for r in rows if "->" in r["name"] and r["name"].endswith("20 m")][:4]
    for r in shown:
        t, est, true = r["_trace"]
        line = ax1.plot(t, est, lw=0.9, label=f"{r['name']}: estimate (FL)")[0]
        ax1.plot(t, true, lw=1.5, ls="--", color=line.get_color())
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel("peak slip [-]")
    ax1.set_title("estimated (solid) vs true (dashed) peak slip, surface changes 20 m into a 25 m/s stop")
    ax1.legend(fontsize=7)
    ax1.grid(True, lw=0.3)
    names = [r["name"] for r in rows]
    ratio = [r["distance_m"] / r["oracle_distance_m"] if r["oracle_distance_m"] else np.nan for r in rows]
    locked = [r["distance_m"] / r["locked_distance_m"] for r in rows]
    x = np.arange(len(rows))
    ax2.bar(x - 0.2, ratio, 0.4, label="adaptive / oracle")
    ax2.bar(x + 0.2, locked, 0.4, label="adaptive / locked wheels")
    ax2.axhline(1.05, color="r", ls=":", lw=0.8, label="goal vs oracle 1.05")
    ax2.axhline(1.0, color="k", lw=0.6)
    ax2.set_xticks(x, names, rotation=90, fontsize=6)
    ax2.set_ylabel("distance ratio [-]")
    ax2.set_ylim(0.5, 1.3)
    ax2.legend(fontsize=7)
    ax2.grid(True, axis="y", lw=0.3)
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
    ap.add_argument("--only", help="run only the cases whose name contains this text")
    return ap


def main(argv: list[str] | None = None) -> int:
    """``python -m bench.adaptive``: bad input is one line on stderr and exit status 2 (common.cli)."""
    return cli.run(lambda: _main(argv), PROG)


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    args.workers = int(args.workers)
    todo = [c for c in cases() if args.only is None or args.only in c.name]
    from tqdm import tqdm

    with ProcessPoolExecutor(args.workers) as ex:
        rows = list(tqdm(ex.map(run_case, todo), total=len(todo), desc="bench.adaptive", unit="case",
                         file=sys.stderr))
    table = paper_table_adaptive(args.workers) if args.only is None else []
    for r in rows:
        oracle = f"{r['oracle_distance_m']:8.2f}" if r["oracle_distance_m"] is not None else "       -"
        print(f"{r['name']:44s} {r['distance_m']:8.2f} m  oracle {oracle}  "
              f"locked {r['locked_distance_m']:8.2f}  lock {r['longest_lock_s']:.3f} s  "
              f"yaw {r['peak_yaw_moment_nm']:6.0f} N m  "
              f"{'met' if r['goals_met'] else 'MISSED'}")
    for t in table:
        print(f"Table 2 adaptive {t['road']:12s} {t['v0_mps']:4.0f} m/s: {t['reduction_percent']:5.1f} % "
              f"(paper {t['paper_percent']:.1f} %, {t['difference_points']:+.1f} points)")
    with_oracle = [r for r in rows if r["oracle_distance_m"] is not None]
    goals = [
        goal_row("cases meeting every goal", sum(r["goals_met"] for r in rows), len(rows), "cases", True),
        goal_row("worst adaptive / oracle",
                 max((r["distance_m"] / r["oracle_distance_m"] for r in with_oracle), default=float("nan")),
                 1.05, "-", False),
        goal_row("worst adaptive / locked", max(r["distance_m"] / r["locked_distance_m"] for r in rows),
                 1.0, "-", False),
        goal_row("longest lock above 1 m/s", max(r["longest_lock_s"] for r in rows), 0.1, "s", False),
    ]
    if table:
        goals.append(goal_row("worst Table 2 difference (adaptive)",
                              max(abs(t["difference_points"]) for t in table), 3.0, "points", False))
    print(format_goals(goals))
    fig = figure(rows, args.figure)
    print(f"figure: {fig}")
    for r in rows:
        del r["_trace"]
    write_json(args.json, {"cases": rows, "paper_reductions_adaptive": table, "goals": goals,
                           "omitted": OMITTED, "machine": machine()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
