"""Offline simulation speed: the 18 paper runs, and the same closed loop with ``scipy.integrate.solve_ivp``.

    python -m bench.sim_speed [--json PATH] [--ivp-cases N] [--methods LSODA:1e-5,Radau:1e-4]

1. The 18 runs of the paper's Table 2 (3 roads x 10/20/30 m/s x with/without the controller, ideal
   sensing) through :func:`sim.offline.run` with ``record=False``: total wall time and the real-time
   factor = simulated seconds / wall seconds.
2. The reference: the same model as a continuous right-hand side (:func:`plant_sim.plant.derivatives`,
   first-order valve, ideal amplifier) integrated by ``solve_ivp`` with stiff methods (LSODA, Radau),
   the controller core in the loop at its 1 ms zero-order hold: every period is integrated separately from the
   sampled state with the command held, ending at the stop event V = 0.1 m/s (extrapolated to V = 0
   as the fixed-step plant does).  solve_ivp is slow, so it runs on the first ``--ivp-cases`` cases
   (10 m/s, all roads, with and without the controller by default) and its cost is extrapolated *per
   simulated second* to the 18 runs; both figures are printed.  Accuracy is matched by comparing the
   stopping distances of the cases both ran (the remaining difference also contains the amplifier
   lag that the continuous model leaves out).

Goals (issue 7): <= 10 s for all 18, >= 20x faster than solve_ivp (per simulated second).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from bench.common import format_goals, goal_row, machine, write_json
from bench.paper import ROADS, SPEEDS_MPS
from common import cli
from common.outputs import output_file
from controller.core import backend
from controller.core.params import ControllerParams
from plant_sim import dynamics
from plant_sim.params import PlantParams
from plant_sim.plant import STOP_SPEED_MPS, BrakeManeuver, PlantCommand, derivatives
from plant_sim.tyre import Surface, get_surface
from sim.offline import MAX_SIM_TIME_S, RunConfig, road_calibration, run

TOTAL_GOAL_S = 10.0
RATIO_GOAL = 20.0
# Tolerances that reach the accuracy of the fixed-step plant (0.01 % in the step study): Radau's result
# does not change from 1e-4 to 1e-6 (its cost is the per-period restart), LSODA needs 1e-5 to come within
# 0.1 % of it and at 1e-6 stalls on the locked wheels of wet Jennite (~900k RHS calls for one stop).
DEFAULT_METHODS = (("LSODA", 1e-5), ("Radau", 1e-4))
CASES = [(road, v0, ctl) for road in ROADS for v0 in SPEEDS_MPS for ctl in (False, True)]


Case = tuple[str, float, bool]


def fixed_step_runs(cases: list[Case] = CASES) -> tuple[float, float, list[dict[str, Any]]]:
    """The 18 runs (or ``cases``); returns (wall s, simulated s, per-case rows)."""
    rows = []
    t0 = time.perf_counter()
    for road, v0, ctl in cases:
        t1 = time.perf_counter()
        res = run(RunConfig(get_surface(road), v0, controller=ctl, record=False))
        rows.append({"road": road, "v0_mps": v0, "controller": ctl, "distance_m": res.stop_distance_m,
                     "sim_s": res.stop_time_s, "wall_s": time.perf_counter() - t1})
    wall = time.perf_counter() - t0
    return wall, sum(r["sim_s"] for r in rows), rows


def ivp_run(surface: Surface, v0: float, controller: bool, method: str = "LSODA", rtol: float = 1e-6
            ) -> tuple[float, float, int]:
    """One closed-loop stop with solve_ivp per 1 ms period; returns (distance m, stop time s, RHS calls)."""
    pp = PlantParams()
    man = BrakeManeuver()
    ecu = replace(ControllerParams().for_road(road_calibration(surface)), ideal_sensing=True)
    period = ecu.period_s
    r = pp.vehicle.wheel_radius_m
    x = np.array([v0, 0.0, *([v0 / r] * 4), 0.0, 0.0, 0.0, 0.0])
    cmd = PlantCommand()
    core = backend.core()  # the default core (the compiled one where built), as sim.offline
    core_step, core_params = core.step, core.params(ecu)
    st, inp, out = core.State(), core.Inputs(), core.Outputs()
    # per-component absolute tolerances: speed m/s, distance m, wheel speeds rad/s, pressures Pa
    atol = np.array([1e-6, 1e-6, 1e-5, 1e-5, 1e-5, 1e-5, 1.0, 1.0, 1.0, 1.0])
    nfev = 0

    def stop_event(t: float, y: np.ndarray, *args: Any) -> float:
        return y[0] - STOP_SPEED_MPS

    stop_event.terminal = True  # type: ignore[attr-defined]
    stop_event.direction = -1  # type: ignore[attr-defined]
    t = 0.0
    for _ in range(int(MAX_SIM_TIME_S / period)):
        if controller:
            dx = derivatives(t, x, cmd, pp, surface, man)
            v, ax = float(x[0]), dx[0]
            v_den = max(v, dynamics.SLIP_SPEED_EPS_MPS)
            p_mc = man.master_pressure(t)
            for i in range(4):
                w = float(x[2 + i])
                inp.wheel_speed_radps[i] = w
                inp.wheel_speed_valid[i] = 1
                inp.brake_pressure_pa[i] = float(x[6 + i])
                inp.pressure_valid[i] = 1
                slip = (v - r * w) / v_den
                inp.true_slip_rate_per_s[i] = ((1.0 - slip) * ax - r * dx[2 + i]) / v_den
            inp.accel_mps2, inp.accel_valid = ax, 1
            inp.master_pressure_pa, inp.master_valid = p_mc, 1
            inp.pedal_pressed = 1 if p_mc > 2.0e5 else 0
            inp.true_speed_mps, inp.truth_valid = v, 1
            core_step(core_params, st, inp, out)
            for i in range(4):
                cmd.voltage_v[i] = out.voltage_v[i]
                cmd.modulate[i] = out.modulate[i] != 0
        sol = solve_ivp(derivatives, (t, t + period), x, method=method, rtol=rtol, atol=atol,
                        args=(cmd, pp, surface, man), events=stop_event)
        nfev += sol.nfev
        if sol.status == 1:  # stop event: extrapolate at the current deceleration, as Plant._finish
            te, ye = float(sol.t_events[0][0]), sol.y_events[0][0]
            ax = float(derivatives(te, ye, cmd, pp, surface, man)[0])
            decel = -ax if ax < -1e-6 else 1e-6
            v = float(ye[0])
            return float(ye[1]) + v * v / (2.0 * decel), te + v / decel, int(nfev)
        x = sol.y[:, -1]
        t += period
    return float(x[1]), t, int(nfev)


def _ivp_subset(method: str, rtol: float, subset: list[tuple[str, float, bool]], rows: list[dict[str, Any]]
                ) -> dict[str, Any]:
    ivp_rows = []
    wall = sim = fixed_wall = 0.0
    for road, v0, ctl in subset:
        t0 = time.perf_counter()
        d, ts, nfev = ivp_run(get_surface(road), v0, ctl, method, rtol)
        w = time.perf_counter() - t0
        ref = next(r for r in rows if (r["road"], r["v0_mps"], r["controller"]) == (road, v0, ctl))
        wall += w
        sim += ts
        fixed_wall += ref["wall_s"]
        ivp_rows.append({"road": road, "v0_mps": v0, "controller": ctl, "distance_m": d, "sim_s": ts,
                         "wall_s": w, "nfev": nfev, "fixed_step_distance_m": ref["distance_m"],
                         "distance_diff_percent": 100.0 * (ref["distance_m"] / d - 1.0)})
    rtf = sim / wall if wall > 0 else math.nan
    diffs = [abs(r["distance_diff_percent"]) for r in ivp_rows]
    return {"method": method, "rtol": rtol, "cases": len(ivp_rows), "wall_s": wall, "simulated_s": sim,
            "realtime_factor": rtf, "fixed_step_wall_s_same_cases": fixed_wall,
            "max_distance_diff_percent": max(diffs) if diffs else math.nan, "runs": ivp_rows}


def run_bench(ivp_cases: int = 6, methods: tuple[tuple[str, float], ...] = DEFAULT_METHODS,
              runs: int = 18) -> dict[str, Any]:
    """Both measurements in one run (``runs`` < 18 only for smoke tests); returns the JSON result."""
    # 10 m/s cases first: solve_ivp runs on the first ``ivp_cases`` (the fastest to integrate)
    order = [c for c in CASES if c[1] == SPEEDS_MPS[0]] + [c for c in CASES if c[1] != SPEEDS_MPS[0]]
    cases = CASES if runs >= len(CASES) else order[:runs]
    wall, sim_s, rows = fixed_step_runs(cases)
    subset = [c for c in order if c in cases][:ivp_cases]
    fixed_rtf = sim_s / wall
    ivp = {m: _ivp_subset(m, rt, subset, rows) for m, rt in methods}
    for v in ivp.values():
        v["total_s_extrapolated"] = sim_s / v["realtime_factor"] if v["realtime_factor"] > 0 else math.nan
        v["ratio"] = fixed_rtf / v["realtime_factor"] if v["realtime_factor"] > 0 else math.nan
    # the headline ratio is against the fastest accurate method (the conservative comparison)
    best = min(ivp.values(), key=lambda v: v["ratio"]) if ivp else None
    res: dict[str, Any] = {
        "runs": len(rows),
        "total_s": wall,
        "simulated_s": sim_s,
        "realtime_factor": fixed_rtf,
        "solve_ivp_ratio": best["ratio"] if best else math.nan,
        "solve_ivp_method": best["method"] if best else None,
        "solve_ivp_extrapolated": True,
        "solve_ivp": ivp,
        "cases": rows,
        "machine": machine(),
    }
    res["goals"] = [
        goal_row("18 paper runs, wall time", wall, TOTAL_GOAL_S, "s", False),
        goal_row(f"speed-up vs solve_ivp {res['solve_ivp_method']}", res["solve_ivp_ratio"], RATIO_GOAL, "x",
                 True),
    ]
    return res


def format_table(r: dict[str, Any]) -> str:
    """Readable summary."""
    lines = [
        f"18 paper runs (fixed step, 4 sub-steps/ms, record=False): {r['total_s']:.2f} s wall for "
        f"{r['simulated_s']:.1f} s simulated, real-time factor {r['realtime_factor']:.1f}",
    ]
    for m, v in r["solve_ivp"].items():
        lines.append(f"solve_ivp {m} (rtol {v['rtol']:g}, one call per 1 ms period) on {v['cases']} of "
                     f"the 18 cases: {v['wall_s']:.1f} s wall for {v['simulated_s']:.1f} s simulated, "
                     f"real-time factor {v['realtime_factor']:.2f}")
        lines.append(f"  extrapolated per simulated second to all 18: {v['total_s_extrapolated']:.0f} s; "
                     f"fixed step is {v['ratio']:.1f}x faster; max distance difference "
                     f"{v['max_distance_diff_percent']:.3f} %")
        lines.append(f"  {'case':28s} {'fixed-step [m]':>14s} {'solve_ivp [m]':>14s} {'diff':>8s} "
                     f"{'wall [s]':>9s} {'RHS calls':>9s}")
        for c in v["runs"]:
            name = f"{c['road']} {c['v0_mps']:.0f} m/s {'ABS' if c['controller'] else 'locked'}"
            lines.append(f"  {name:28s} {c['fixed_step_distance_m']:14.4f} {c['distance_m']:14.4f} "
                         f"{c['distance_diff_percent']:+7.3f}% {c['wall_s']:9.2f} {c['nfev']:9d}")
    lines.append(format_goals(r["goals"]))
    return "\n".join(lines)


def _methods(text: str) -> tuple[tuple[str, float], ...]:
    """``METHOD:RTOL,...`` (argparse type): methods LSODA, Radau, BDF; rtol a number in (0, 0.1]."""
    out = []
    for spec in text.split(","):
        name, _, rtol_text = spec.strip().partition(":")
        if name not in ("LSODA", "Radau", "BDF"):
            raise argparse.ArgumentTypeError(f"unknown method '{name}' in '{text}' (LSODA, Radau, BDF)")
        try:
            rtol = float(rtol_text) if rtol_text else 1e-5
        except ValueError:
            rtol = math.nan
        if not 0.0 < rtol <= 0.1:
            raise argparse.ArgumentTypeError(f"rtol '{rtol_text}' of {name}: expected a number within "
                                             "(0, 0.1]")
        out.append((name, rtol))
    return tuple(out)


def build_parser() -> argparse.ArgumentParser:
    ap = cli.ArgumentParser(prog="python -m bench.sim_speed", description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=output_file((".json",)), help="write the result as JSON")
    ap.add_argument("--ivp-cases", type=cli.number(0, 18, integer=True), default=6,
                    help="cases integrated with solve_ivp (0..18)")
    ap.add_argument("--runs", type=cli.number(1, 18, integer=True), default=18,
                    help="fixed-step runs (18 = all; fewer for smoke tests)")
    ap.add_argument("--methods", type=_methods, default="LSODA:1e-5,Radau:1e-4",
                    help="comma-separated METHOD:RTOL, methods LSODA, Radau, BDF")
    return ap


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    res = run_bench(args.ivp_cases, args.methods, args.runs)
    print(format_table(res))
    write_json(args.json, res)
    return 0


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (exit 2 on bad input)."""
    return cli.run(lambda: _main(argv), "python -m bench.sim_speed")


if __name__ == "__main__":
    sys.exit(main())
