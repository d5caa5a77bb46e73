"""Monte Carlo robustness of the SMC ABS on the sweep tool: ``python -m bench.monte_carlo``.

    python -m bench.monte_carlo [--stops N] [--chunk C] [--workers W] [--json PATH] [--plot PATH]
                                [--rounds R] [--profile] [--no-progress]

One sweep (:mod:`sim.sweep`, the engine of ``abs-sweep``) over the three roads, ``--stops`` stops each, on
the batch backend :data:`sim.batch.BACKEND` (the C period loop where built; ``ABS_BATCH_BACKEND=numpy``
measures the numpy reference), every stop with its own

* piezostack uncertainty: gamma1, gamma2 uniform in [-1, 1] per wheel (eq. 6: gain a_hat +- 20 %,
  offset +- 2 um);
* sensor noise: a scale uniform in [0, --noise-max] on white noise of 0.05 rad/s (wheel speeds), 0.2 bar
  (brake and master-cylinder pressures) and 0.05 m/s^2 (accelerometer), on top of ideal sensing;
* initial speed uniform in [--v-min, --v-max] m/s.

The same sweep runs in this process (one worker: ``stops_per_s``), then on a new Dask ``LocalCluster``
of ``--workers`` single-threaded processes on 127.0.0.1 (``workers_2_stops_per_s`` for the default 2;
timed from the first submitted chunk to the last stored, the cluster already started and its workers
warmed up; ``cluster_start_s`` says what starting cost), ``--rounds`` times in alternation: each rate is
its configuration's best round (as ``timeit`` does: on a shared machine the least disturbed run is the
closest to what the code costs), ``rounds`` lists them all with the load average after each.  On a shared
machine the wall-clock rates depend on what else runs: ``stops_per_cpu_s`` (stops per CPU second of the
chunks) and ``cpu_share`` (CPU over wall time of the chunks, per worker: 1 = a whole core) say how much of
the cores the best runs got, and ``load_average_start`` / ``_end`` the 1-minute load average around them.
``scaling_2`` is the ratio of the two best rates (``scaling_2_whole_cores``: what it would have been with a
whole core per worker, from the busy share and the stops per CPU second of both runs: the software's part of
the scaling, without what other processes took of the cores) and ``identical_across_workers`` is true
when every result table (every round, both configurations) equals the first row for row.  ``--workers 1``
skips the cluster runs.  ``--profile`` adds the share of one chunk's time per layer (cProfile).

Reported per road: stopping distance and mean deceleration ``v0^2/(2 d)`` percentiles, the slip RMS
error (worst wheel of each stop), the worst stop with its parameters, and the share of stops over which
the SMC robustness condition (eq. 33, docs/model.md section 7) held at every modulated instant.
Goals (issue 16): >= 1,000 stops/s on one worker, ``scaling_2`` >= 1.6 on this 2-core machine.
"""

from __future__ import annotations

import cProfile
import math
import os
import pstats
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import format_goals, goal_row, machine, write_json
from bench.paper import ROADS
from common.cli import ArgumentParser, UsageError, run
from common.outputs import atomic_path, check_output_file
from sim import batch
from sim.sweep import ChunkStore, SweepSpec, parse_spec
from sim.sweep.chunk import compute_chunk, tasks
from sim.sweep.execute import RunStats, local_cluster, run_chunks
from sim.sweep.results import Table, assemble, rows_equal
from sim.sweep.summary import PERCENTILES

STOPS_PER_S_GOAL = 1000.0
SCALING_2_GOAL = 1.6
PROG = "python -m bench.monte_carlo"


def make_spec(stops: int, chunk: int, seed: int, v_min: float, v_max: float, noise_max: float) -> SweepSpec:
    """The benchmark's sweep (the same checks as an abs-sweep spec file)."""
    vary: dict[str, Any] = {
        "surface": {"values": list(ROADS)},
        "start_speed": {"dist": "uniform", "low": v_min, "high": v_max, "unit": "m/s"},
        "gamma1": {"dist": "uniform", "low": -1.0, "high": 1.0, "unit": "1"},
        "gamma2": {"dist": "uniform", "low": -1.0, "high": 1.0, "unit": "1"},
    }
    if noise_max > 0.0:
        vary["noise_scale"] = {"dist": "uniform", "low": 0.0, "high": noise_max, "unit": "1"}
    return parse_spec({"sweep": {"name": "monte_carlo", "stops": stops, "seed": seed, "chunk": chunk},
                       "vary": vary}, origin="bench.monte_carlo")


def _pct(x: np.ndarray) -> dict[str, float]:
    x = x[np.isfinite(x)]
    return {f"p{q}": float(np.percentile(x, q)) if x.size else math.nan for q in PERCENTILES}


def per_road(table: Table) -> dict[str, Any]:
    """Per-road distribution, worst case and robustness figures."""
    out: dict[str, Any] = {}
    wheels = ("fl", "fr", "rl", "rr")
    for road in ROADS:
        m = table["surface"] == road
        t = {k: v[m] for k, v in table.items()}
        decel, margin = t["decel_mps2"], t["robust_margin_per_s2"]
        checked = np.isfinite(margin)
        slip = t["slip_rms_max"]
        w = int(np.argmin(np.where(np.isfinite(decel), decel, np.inf)))
        out[road] = {
            "stops": int(m.sum()),
            "all_stopped": bool(np.all(t["stopped"])),
            "distance_m": _pct(t["distance_m"]),
            "decel_mps2": _pct(decel),
            "slip_rms_worst_wheel": _pct(slip),
            "slip_rms_max": float(np.nanmax(slip)) if np.isfinite(slip).any() else math.nan,
            "peak_voltage_v": _pct(t["peak_voltage_v"]),
            "longest_lock_s_max": float(np.max(t["longest_lock_s"])),
            "worst": {
                "stop": int(t["stop"][w]),
                "decel_mps2": float(decel[w]),
                "distance_m": float(t["distance_m"][w]),
                "v0_mps": float(t["start_speed_mps"][w]),
                "gamma1": [float(t[f"gamma1_{x}"][w]) for x in wheels],
                "gamma2": [float(t[f"gamma2_{x}"][w]) for x in wheels],
                "noise_scale": float(t["noise_scale"][w]),
                "slip_rms": [float(t[f"slip_rms_{x}"][w]) for x in wheels],
            },
            "robustness_held_percent": 100.0 * float((margin[checked] > 0.0).sum())
            / max(1, int(checked.sum())),
            "robustness_min_margin_per_s2": float(np.min(margin[checked])) if checked.any() else math.nan,
        }
    return out


LAYERS = (("sim/sweep/", "sweep layer (sampling, columns)"),
          ("plant_sim/batch.py", "batch plant (plant_sim.batch)"),
          ("sim/batch.py", "batch closed loop + control law (sim.batch)"),
          ("controller/", "control-law formulas (controller.core)"),
          ("plant_sim/", "plant formulas (plant_sim.dynamics)"))
#: functions by name: compiled ones (cProfile files them under "~") and the numpy reference's noise draw
FUNCTIONS = (("sim._cbatch.run_block", "C batch loop: plant + control law + noise + figures (sim._cbatch)"),
             ("step_batch", "C core over the batch (controller.core._ccore.step_batch)"),
             ("normals", "measurement noise, numpy reference (sim.batch_noise)"))


def _layer(file: str, fn: str) -> str:
    named = next((name for key, name in FUNCTIONS if key in fn), None)
    if named is not None:
        return named
    return next((name for key, name in LAYERS if key in file.replace("\\", "/")), "numpy and other")


def profile_chunk(spec: SweepSpec) -> dict[str, Any]:
    """Share of one chunk's time per layer (cProfile, self time of the functions in each file)."""
    task = tasks(spec)[0]
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.runcall(compute_chunk, task)
    wall = time.perf_counter() - t0
    st = pstats.Stats(prof)
    shares: dict[str, float] = {}
    total = 0.0
    for (file, _line, fn), (_cc, _nc, tt, _ct, _callers) in st.stats.items():  # type: ignore[attr-defined]
        total += tt
        label = _layer(file, fn)
        shares[label] = shares.get(label, 0.0) + tt
    return {"chunk_stops": task.size, "wall_s": wall,
            "percent": {k: 100.0 * v / total for k, v in sorted(shares.items(), key=lambda kv: -kv[1])}}


def run_bench(stops: int = 4000, chunk: int = 2000, workers: int = 2, seed: int = 1, v_min: float = 10.0,
              v_max: float = 30.0, noise_max: float = 1.0, progress: bool = True, profile: bool = False,
              rounds: int = 2) -> tuple[dict[str, Any], Table]:
    """Both runs, ``rounds`` times in alternation; returns the JSON result and the in-process table (for the
    plot).  The rates are each configuration's best round (as ``timeit``: on a shared machine the least
    disturbed run is the closest to what the code costs; every round is in ``rounds``)."""
    spec = make_spec(stops, chunk, seed, v_min, v_max, noise_max)
    load_start = os.getloadavg()[0]
    one: list[RunStats] = []
    many: list[RunStats] = []
    log: list[dict[str, float]] = []
    identical = True
    table: Table | None = None
    started = math.nan
    with tempfile.TemporaryDirectory(prefix="bench-mc-") as tmp:
        for r in range(rounds):
            store1 = ChunkStore(Path(tmp) / f"one-{r}", spec)
            one.append(run_chunks(spec, store1, progress=progress))
            t1 = assemble(spec, store1)
            table = t1 if table is None else table
            identical = identical and rows_equal(table, t1)
            row = {"stops_per_s": one[-1].stops_per_s, "load_average": os.getloadavg()[0]}
            if workers >= 2:  # a new cluster each round: none is running during the in-process runs
                t0 = time.perf_counter()
                with local_cluster(workers) as client:
                    client.run(tasks, make_spec(1, 1, seed, v_min, v_max, noise_max))  # imports sim.sweep
                    started = time.perf_counter() - t0 if r == 0 else started
                    store2 = ChunkStore(Path(tmp) / f"many-{r}", spec)
                    many.append(run_chunks(spec, store2, client, progress=progress))
                identical = identical and rows_equal(table, assemble(spec, store2))
                row[f"workers_{workers}_stops_per_s"] = many[-1].stops_per_s
                row["load_average_after"] = os.getloadavg()[0]
            log.append(row)
    assert table is not None
    s1 = max(one, key=lambda s: s.stops_per_s)
    result: dict[str, Any] = {
        "stops": spec.total_stops, "stops_total": spec.total_stops, "stops_per_road": stops,
        "chunk": spec.chunk, "chunks": s1.chunks_total, "workers": 1, "wall_s": s1.compute_wall_s,
        "stops_per_s": s1.stops_per_s, "stops_per_s_per_worker": s1.stops_per_s,
        "stops_per_cpu_s": s1.stops_computed / s1.chunk_cpu_s,
        "cpu_share": s1.chunk_cpu_s / s1.chunk_wall_s, "load_average_start": load_start,
        "batch_backend": batch.BACKEND, "batch_backend_reason": batch.BACKEND_REASON,
        "rounds": log,
    }
    if many:
        s2 = max(many, key=lambda s: s.stops_per_s)
        key = f"workers_{workers}"
        result[f"{key}_stops_per_s"] = s2.stops_per_s
        result[f"{key}_wall_s"] = s2.compute_wall_s
        result["cluster_start_s"] = started
        result[f"scaling_{workers}"] = s2.stops_per_s / s1.stops_per_s
        result["identical_across_workers"] = identical
        result[f"{key}_stops_per_cpu_s"] = s2.stops_computed / s2.chunk_cpu_s
        result[f"{key}_cpu_share"] = s2.chunk_cpu_s / s2.chunk_wall_s  # per worker, 1 = a whole core
        # time the workers spent inside chunks over workers x wall: the rest is Dask overhead + idle tail
        result[f"{key}_busy_percent"] = 100.0 * s2.chunk_wall_s / (workers * s2.compute_wall_s)
        # the scaling had each worker had a whole core: workers x busy share x their stops per CPU second over
        # the in-process run's (what the software loses: Dask's time between chunks, the idle tail, slower
        # chunks; not what other processes took of the cores)
        per_cpu = result[f"{key}_stops_per_cpu_s"] / result["stops_per_cpu_s"]
        result[f"scaling_{workers}_whole_cores"] = workers * result[f"{key}_busy_percent"] / 100.0 * per_cpu
    result["load_average_end"] = os.getloadavg()[0]
    result["sweep"] = {"v0_mps": [v_min, v_max], "gamma": [-1.0, 1.0], "noise_scale": [0.0, noise_max],
                       "noise_std": {"wheel_radps": 0.05, "pressure_bar": 0.2, "accel_mps2": 0.05},
                       "sensing": "ideal + white measurement noise", "seed": seed,
                       "spec_digest": spec.digest()}
    if profile:
        result["profile"] = profile_chunk(spec)
    result["per_road"] = per_road(table)
    result["machine"] = machine()
    goals = [goal_row("stops per second, one worker", result["stops_per_s"], STOPS_PER_S_GOAL, "1/s", True)]
    if "scaling_2" in result:
        goals.append(goal_row("scaling on 2 workers", result["scaling_2"], SCALING_2_GOAL, "x", True))
    result["goals"] = goals
    return result, table


def format_table(r: dict[str, Any]) -> str:
    """Readable per-road table."""
    lines = [f"Monte Carlo: {r['stops']} stops ({r['stops_per_road']} per road, {r['chunks']} chunks of "
             f"<= {r['chunk']}, batch backend {r['batch_backend']}; best of {len(r['rounds'])} rounds); "
             f"in-process {r['wall_s']:.1f} s, "
             f"{r['stops_per_s']:.0f} stops/s "
             f"({r['stops_per_cpu_s']:.0f} per CPU second, {100 * r['cpu_share']:.0f} % of a core; load "
             f"average {r['load_average_start']:.1f})"]
    if "identical_across_workers" in r:
        n = next(k for k in r if k.startswith("workers_") and k.endswith("_stops_per_s"))
        w = n.split("_")[1]
        lines.append(f"LocalCluster of {w} workers (started in {r['cluster_start_s']:.1f} s): "
                     f"{r[n]:.0f} stops/s, scaling {r[f'scaling_{w}']:.2f}, tables identical: "
                     f"{r['identical_across_workers']} "
                     f"({r[f'workers_{w}_stops_per_cpu_s']:.0f} stops per CPU second, "
                     f"{100 * r[f'workers_{w}_cpu_share']:.0f} % of a core per worker, busy "
                     f"{r[f'workers_{w}_busy_percent']:.0f} % of the time: scaling "
                     f"{r[f'scaling_{w}_whole_cores']:.2f} with a whole core per worker; load average "
                     f"{r['load_average_end']:.1f})")
    if "profile" in r:
        p = r["profile"]
        lines.append(f"profile of one {p['chunk_stops']}-stop chunk ({p['wall_s']:.1f} s): "
                     + ", ".join(f"{k} {v:.0f} %" for k, v in p["percent"].items()))
    lines.append(f"{'road':12s} {'dist p5/p50/p95 [m]':>22s} {'decel p1/p50/p99 [m/s2]':>24s} "
                 f"{'slip RMS p50/p99/max':>22s} {'eq.33 held':>10s} {'min margin':>10s}")
    for road, s in r["per_road"].items():
        d, a, e = s["distance_m"], s["decel_mps2"], s["slip_rms_worst_wheel"]
        lines.append(f"{road:12s} {d['p5']:6.1f}/{d['p50']:6.1f}/{d['p95']:6.1f}     "
                     f"{a['p1']:6.2f}/{a['p50']:6.2f}/{a['p99']:6.2f}      "
                     f"{e['p50']:.4f}/{e['p99']:.4f}/{s['slip_rms_max']:.4f} "
                     f"{s['robustness_held_percent']:9.1f}% {s['robustness_min_margin_per_s2']:10.0f}")
    for road, s in r["per_road"].items():
        w = s["worst"]
        lines.append(f"worst {road}: decel {w['decel_mps2']:.2f} m/s2 ({w['distance_m']:.1f} m from "
                     f"{w['v0_mps']:.1f} m/s), gamma1 {np.round(w['gamma1'], 2).tolist()}, "
                     f"gamma2 {np.round(w['gamma2'], 2).tolist()}, noise x{w['noise_scale']:.2f}")
    lines.append(format_goals(r["goals"]))
    return "\n".join(lines)


def plot(table: Table, path: Path) -> None:
    """Histograms per road: mean deceleration and worst-wheel slip RMS error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(ROADS), figsize=(4.2 * len(ROADS), 6.5))
    for j, road in enumerate(ROADS):
        m = table["surface"] == road
        decel = table["decel_mps2"][m]
        axes[0, j].hist(decel[np.isfinite(decel)], bins=50, color="tab:blue")
        axes[0, j].set_title(road)
        axes[0, j].set_xlabel("mean deceleration v0^2/(2d) [m/s^2]")
        worst = table["slip_rms_max"][m]
        axes[1, j].hist(worst[np.isfinite(worst)], bins=50, color="tab:orange")
        axes[1, j].set_xlabel("slip RMS error, worst wheel [-]")
    axes[0, 0].set_ylabel("stops")
    axes[1, 0].set_ylabel("stops")
    fig.suptitle("SMC ABS Monte Carlo: stack uncertainty, sensor noise, initial speed")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    ap = ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    ap.add_argument("--stops", type=int, default=4000, help="stops per road (default 4000)")
    ap.add_argument("--workers", type=int, default=2,
                    help="LocalCluster workers for the second run (default 2; 1: in-process run only)")
    ap.add_argument("--chunk", type=int, default=2000,
                    help="stops per batch (default 2000; larger batches amortise numpy's per-call cost)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--v-min", type=float, default=10.0)
    ap.add_argument("--v-max", type=float, default=30.0)
    ap.add_argument("--noise-max", type=float, default=1.0, help="upper bound of the noise scale")
    ap.add_argument("--json", type=Path, help="write the result as JSON")
    ap.add_argument("--plot", type=Path, help="write the histogram PNG")
    ap.add_argument("--profile", action="store_true", help="add the per-layer profile of one chunk")
    ap.add_argument("--rounds", type=int, default=2,
                    help="runs of each configuration, alternating; the rates are each one's best (default 2)")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    if min(args.stops, args.chunk, args.workers, args.rounds) < 1 or not 0.0 < args.v_min < args.v_max:
        raise UsageError("need --stops, --chunk, --workers, --rounds >= 1 and 0 < --v-min < --v-max")
    if args.noise_max < 0.0:
        raise UsageError("need --noise-max >= 0")
    for p in (args.json, args.plot):
        if p is not None:
            check_output_file(p, "--json" if p is args.json else "--plot")
    res, table = run_bench(args.stops, args.chunk, args.workers, args.seed, args.v_min, args.v_max,
                           args.noise_max, progress=not args.no_progress, profile=args.profile,
                           rounds=args.rounds)
    print(format_table(res))
    write_json(args.json, res)
    if args.plot:
        plot(table, args.plot)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(run(main, PROG))
