"""Monte Carlo robustness of the SMC ABS: ``python -m bench.monte_carlo``.

    python -m bench.monte_carlo [--stops N] [--workers W] [--json PATH] [--plot PATH]

Per road, ``--stops`` controlled stops with the batch simulator (:func:`sim.batch.run_batch`, the scalar
model vectorised; tests/test_batch.py checks it run by run), each with its own

* piezostack uncertainty: gamma1, gamma2 uniform in [-1, 1] per wheel (eq. 6: gain a_hat +- 20 %,
  offset +- 2 um);
* sensor noise: a scale uniform in [0, 1] on white noise of 0.05 rad/s (wheel speeds), 0.2 bar (brake
  and master-cylinder pressures) and 0.05 m/s^2 (accelerometer), on top of ideal sensing;
* initial speed uniform in [--v-min, --v-max] m/s.

Reported per road: stopping distance and mean deceleration ``v0^2/(2 d)`` percentiles (distance alone
mostly shows the spread of v0), the slip RMS error (worst wheel of each stop), the worst stop with its
parameters, and the share of stops over which the SMC robustness condition (eq. 33, docs/model.md
section 7) held at every modulated instant, with the smallest margin.  ``stops_per_s`` is all stops
divided by the wall time of the simulation (``--workers`` processes, default 2 = the cores here).
Goal (issue 7): >= 1,000 full stops per second on this machine.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from bench.common import format_goals, goal_row, machine, write_json
from bench.paper import ROADS
from plant_sim.tyre import get_surface
from sim.batch import run_batch

STOPS_PER_S_GOAL = 1000.0
PERCENTILES = (1, 5, 50, 95, 99)


def _chunk(road: str, v0: np.ndarray, g1: np.ndarray, g2: np.ndarray, noise: np.ndarray, seed: int
           ) -> dict[str, np.ndarray]:
    """One batch (runs in a worker process); returns the per-stop arrays."""
    res = run_batch(get_surface(road), v0, g1, g2, noise_scale=noise, seed=seed)
    return {"distance_m": res.stop_distance_m, "time_s": res.stop_time_s, "stopped": res.stopped,
            "slip_rms": res.slip_rms, "margin": res.robust_margin_per_s2}


def sample(n: int, rng: np.random.Generator, v_min: float, v_max: float, noise_max: float
           ) -> dict[str, np.ndarray]:
    """The random parameters of ``n`` stops."""
    return {
        "v0": rng.uniform(v_min, v_max, n),
        "gamma1": rng.uniform(-1.0, 1.0, (4, n)),
        "gamma2": rng.uniform(-1.0, 1.0, (4, n)),
        "noise": rng.uniform(0.0, noise_max, n),
    }


def _pct(x: np.ndarray) -> dict[str, float]:
    x = x[np.isfinite(x)]
    return {f"p{q}": float(np.percentile(x, q)) if x.size else math.nan for q in PERCENTILES}


def worst_wheel(slip_rms: np.ndarray) -> np.ndarray:
    """Largest slip RMS of the four wheels per stop (NaN when the stop never entered the RMS window)."""
    w = np.where(np.isnan(slip_rms), -np.inf, slip_rms).max(axis=0)
    return np.where(np.isinf(w), math.nan, w)


def summarise(road: str, par: dict[str, np.ndarray], out: dict[str, np.ndarray]) -> dict[str, Any]:
    """Per-road distribution, worst case and robustness figures."""
    d = out["distance_m"]
    decel = par["v0"] ** 2 / (2.0 * d)
    slip_worst = worst_wheel(out["slip_rms"])
    finite = np.isfinite(slip_worst)
    margin = out["margin"]
    checked = np.isfinite(margin)
    held = checked & (margin > 0.0)
    worst = int(np.argmin(decel))
    return {
        "stops": int(d.shape[0]),
        "all_stopped": bool(np.all(out["stopped"])),
        "distance_m": _pct(d),
        "decel_mps2": _pct(decel),
        "slip_rms_worst_wheel": _pct(slip_worst),
        "slip_rms_max": float(np.max(slip_worst[finite])) if finite.any() else math.nan,
        "worst": {
            "decel_mps2": float(decel[worst]),
            "distance_m": float(d[worst]),
            "v0_mps": float(par["v0"][worst]),
            "gamma1": [float(x) for x in par["gamma1"][:, worst]],
            "gamma2": [float(x) for x in par["gamma2"][:, worst]],
            "noise_scale": float(par["noise"][worst]),
            "slip_rms": [float(x) for x in out["slip_rms"][:, worst]],
        },
        "robustness_held_percent": 100.0 * float(held.sum()) / max(1, int(checked.sum())),
        "robustness_min_margin_per_s2": float(np.min(margin[checked])) if checked.any() else math.nan,
    }


def run(stops: int = 4000, workers: int = 2, seed: int = 1, v_min: float = 10.0, v_max: float = 30.0,
        noise_max: float = 1.0, chunk: int = 2000, progress: bool = True) -> tuple[dict[str, Any], dict]:
    """Run the sweep; returns the JSON result and the raw per-road arrays (for the plot)."""
    rng = np.random.default_rng(seed)
    params = {road: sample(stops, rng, v_min, v_max, noise_max) for road in ROADS}
    jobs = []
    for road in ROADS:
        par = params[road]
        n_chunks = max(1, math.ceil(stops / chunk), workers if stops >= 2 * workers else 1)
        for k, idx in enumerate(np.array_split(np.arange(stops), n_chunks)):
            jobs.append((road, idx, seed * 1000 + k, par))
    Part = tuple[np.ndarray, dict[str, np.ndarray]]
    raw: dict[str, dict[str, list[Part]]] = {r: {"parts": []} for r in ROADS}
    bar = tqdm(total=stops * len(ROADS), unit="stop", desc="monte carlo", disable=not progress)
    t0 = time.perf_counter()
    if workers <= 1:
        for road, idx, s, par in jobs:
            out = _chunk(road, par["v0"][idx], par["gamma1"][:, idx], par["gamma2"][:, idx],
                         par["noise"][idx], s)
            raw[road]["parts"].append((idx, out))
            bar.update(idx.shape[0])
    else:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            futs = {ex.submit(_chunk, road, par["v0"][idx], par["gamma1"][:, idx], par["gamma2"][:, idx],
                              par["noise"][idx], s): (road, idx) for road, idx, s, par in jobs}
            for f in as_completed(futs):
                road, idx = futs[f]
                raw[road]["parts"].append((idx, f.result()))
                bar.update(idx.shape[0])
    wall = time.perf_counter() - t0
    bar.close()
    merged: dict[str, dict[str, np.ndarray]] = {}
    per_road: dict[str, Any] = {}
    for road in ROADS:
        out: dict[str, np.ndarray] = {}
        for idx, part in raw[road]["parts"]:
            for key, val in part.items():
                if key not in out:
                    shape = (4, stops) if val.ndim == 2 else (stops,)
                    out[key] = np.empty(shape, dtype=val.dtype)
                out[key][..., idx] = val
        merged[road] = out
        per_road[road] = summarise(road, params[road], out)
    total = stops * len(ROADS)
    result: dict[str, Any] = {
        "stops_total": total,
        "stops_per_road": stops,
        "workers": workers,
        "wall_s": wall,
        "stops_per_s": total / wall,
        "stops_per_s_per_worker": total / wall / max(1, workers),
        "sweep": {"v0_mps": [v_min, v_max], "gamma": [-1.0, 1.0], "noise_scale": [0.0, noise_max],
                  "noise_std": {"wheel_radps": 0.05, "pressure_bar": 0.2, "accel_mps2": 0.05},
                  "sensing": "ideal + white measurement noise", "seed": seed},
        "per_road": per_road,
        "machine": machine(),
    }
    result["goals"] = [goal_row("stops per second", result["stops_per_s"], STOPS_PER_S_GOAL, "1/s", True)]
    return result, {"params": params, "out": merged}


def format_table(r: dict[str, Any]) -> str:
    """Readable per-road table."""
    lines = [f"Monte Carlo: {r['stops_total']} stops ({r['stops_per_road']} per road), "
             f"{r['workers']} worker(s), {r['wall_s']:.1f} s wall, {r['stops_per_s']:.0f} stops/s",
             f"{'road':12s} {'dist p5/p50/p95 [m]':>22s} {'decel p1/p50/p99 [m/s2]':>24s} "
             f"{'slip RMS p50/p99/max':>22s} {'eq.33 held':>10s} {'min margin':>10s}"]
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


def plot(raw: dict[str, Any], path: Path) -> None:
    """Histograms per road: mean deceleration and worst-wheel slip RMS error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(ROADS), figsize=(4.2 * len(ROADS), 6.5))
    for j, road in enumerate(ROADS):
        out, par = raw["out"][road], raw["params"][road]
        decel = par["v0"] ** 2 / (2.0 * out["distance_m"])
        axes[0, j].hist(decel, bins=50, color="tab:blue")
        axes[0, j].set_title(road)
        axes[0, j].set_xlabel("mean deceleration v0^2/(2d) [m/s^2]")
        worst = worst_wheel(out["slip_rms"])
        axes[1, j].hist(worst[np.isfinite(worst)], bins=50, color="tab:orange")
        axes[1, j].set_xlabel("slip RMS error, worst wheel [-]")
    axes[0, 0].set_ylabel("stops")
    axes[1, 0].set_ylabel("stops")
    fig.suptitle("SMC ABS Monte Carlo: stack uncertainty, sensor noise, initial speed")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    ap = argparse.ArgumentParser(prog="python -m bench.monte_carlo", description=__doc__.splitlines()[0])
    ap.add_argument("--stops", type=int, default=4000, help="stops per road (default 4000)")
    ap.add_argument("--workers", type=int, default=2, help="processes (1: in this process)")
    ap.add_argument("--chunk", type=int, default=2000,
                    help="vehicles per batch (default 2000; larger batches amortise numpy's per-call cost)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--v-min", type=float, default=10.0)
    ap.add_argument("--v-max", type=float, default=30.0)
    ap.add_argument("--noise-max", type=float, default=1.0, help="upper bound of the noise scale")
    ap.add_argument("--json", type=Path, help="write the result as JSON")
    ap.add_argument("--plot", type=Path, help="write the histogram PNG")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    if args.stops < 1 or not 0.0 < args.v_min <= args.v_max:
        ap.error("need --stops >= 1 and 0 < --v-min <= --v-max")
    res, raw = run(args.stops, args.workers, args.seed, args.v_min, args.v_max, args.noise_max, args.chunk,
                   progress=not args.no_progress)
    print(format_table(res))
    write_json(args.json, res)
    if args.plot:
        plot(raw, args.plot)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
