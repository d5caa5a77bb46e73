"""Run every benchmark and regenerate ``bench/README.md``: ``python -m bench.all [--quick]``.

Each benchmark runs in its own process (``python -m bench.<name> --json out/bench/<name>.json``), so
one cannot disturb the next (``bench.realtime`` raises its own scheduling priority where permitted).
``--quick`` uses reduced sizes (a few minutes in all on a 2-core machine); without it the benchmarks run
at their default sizes.  The README is generated from the JSON files: the machine, one table per
benchmark and every goal with its verdict.  Nothing in it is typed by hand.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from bench.common import goal_row, machine
from common import cli
from common.outputs import atomic_write_text, check_output_dir, check_output_file, output_dir, output_file

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "bench" / "README.md"
FIGURE = ROOT / "bench" / "figures" / "monte_carlo.png"

# name -> (quick arguments, full arguments)
BENCHES: dict[str, tuple[list[str], list[str]]] = {
    "step": (["--repeat", "3", "--naive-repeat", "1"], []),
    "ecu_cycle": (["--repeat", "1"], []),
    "realtime": (["--duration", "3", "--naive-duration", "1"], []),
    "sim_speed": (["--ivp-cases", "3"], []),
    # Throughput grows with the batch (numpy's per-call overhead is paid once per chunk), so the full run
    # uses large chunks; bench/README.md has the stops per second it reaches.
    "monte_carlo": (["--no-progress"], ["--stops", "8000", "--chunk", "4000", "--no-progress"]),
    "codec": (["--frames", "3000"], []),
    "busload": ([], []),
    "c_core": (["--quick"], []),
    # the quick subset's figure goes to the output folder (bench/figures/adaptive.png is the full list's)
    "adaptive": (["--quick"], []),
}


def run_all(out_dir: Path, quick: bool, only: list[str] | None = None) -> dict[str, Any]:
    """Run the benchmarks; returns ``{name: result or {"error": ...}}``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    results: dict[str, Any] = {}
    for name, (q, full) in BENCHES.items():
        if only and name not in only:
            continue
        path = out_dir / f"{name}.json"
        args = [sys.executable, "-m", f"bench.{name}", "--json", str(path), *(q if quick else full)]
        if name == "monte_carlo":
            args += ["--plot", str(FIGURE)]
        if name == "adaptive" and quick:
            args += ["--figure", str(out_dir / "adaptive_quick.png")]
        print(f"== bench.{name} {' '.join(args[4:])}", flush=True)
        t0 = time.perf_counter()
        proc = subprocess.run(args, cwd=ROOT, text=True, capture_output=True)
        print(proc.stdout, end="")
        if proc.returncode not in (0, 1) or not path.exists():  # busload exits 1 over its budget
            print(proc.stderr, file=sys.stderr)
            results[name] = {"error": f"exit {proc.returncode}: {proc.stderr.strip().splitlines()[-1:]}"}
            continue
        res = json.loads(path.read_text())
        res["bench_wall_s"] = time.perf_counter() - t0
        results[name] = res
    return results


def _goals(name: str, r: dict[str, Any]) -> list[dict[str, Any]]:
    if "goals" in r:
        return list(r["goals"])
    if name == "codec":
        return [goal_row("pack vs cantools encode", r["pack_ratio"], r["target_ratio"], "x", True),
                goal_row("unpack vs cantools decode", r["unpack_ratio"], r["target_ratio"], "x", True)]
    if name == "busload":
        return [goal_row("bus load, default schedule", r["load_percent_default"], r["budget_percent"], "%",
                         False)]
    return []


def _table(rows: list[tuple[str, str]]) -> list[str]:
    out = ["| figure | value |", "|---|---|"]
    out += [f"| {k} | {v} |" for k, v in rows]
    return out


def _section(name: str, r: dict[str, Any]) -> list[str]:
    def f(x: float, d: int = 1) -> str:
        return f"{x:.{d}f}"

    if name == "step":
        rows = [(f"core step, 4 wheels, {r['backend']} backend (default), median / p99",
                 f"{f(r['step_median_us'], 2)} / {f(r['step_p99_us'], 2)} us"),
                ("core step, 4 wheels, Python reference, median / p99",
                 f"{f(r['python_step_median_us'], 2)} / {f(r['python_step_p99_us'], 2)} us"),
                (f"full ECU cycle (with supervision), {r['ecu_backend']} node, median / p99",
                 f"{f(r['cycle_median_us'], 2)} / {f(r['cycle_p99_us'], 2)} us"),
                ("full ECU cycle (with supervision), Python node, median",
                 f"{f(r['python_cycle_median_us'], 2)} us"),
                (f"decode + E2E + step + encode (no supervision), {r['ecu_backend']} node, median / p99",
                 f"{f(r['io_cycle_median_us'], 2)} / {f(r['io_cycle_p99_us'], 2)} us"),
                ("decode + E2E + step + encode (no supervision), Python node, median / p99",
                 f"{f(r['python_io_cycle_median_us'], 2)} / {f(r['python_io_cycle_p99_us'], 2)} us"),
                ("cycle, cantools + dicts (naive, no supervision), median",
                 f"{f(r['naive_cycle_median_us'], 2)} us"),
                (f"naive / decode+step+encode, {r['ecu_backend']} node",
                 f"{f(r['io_cycle_ratio'])}x (I/O part only {f(r['io_ratio'])}x; bound with free I/O "
                 f"{f(r['ratio_bound'])}x; naive / full ECU cycle {f(r['cycle_ratio'])}x)"),
                ("naive / decode+step+encode, Python node (information)",
                 f"{f(r['python_io_cycle_ratio'])}x"),
                ("supervision (monitors, DTC debounce, modes), median, "
                 f"{r['ecu_backend']} node / Python node",
                 f"{f(r['supervision_median_us'], 1)} / {f(r['python_supervision_median_us'], 1)} us"),
                ("replayed stop", f"{r['periods']} periods, {f(r['frames_per_period'])} frames/period")]
    elif name == "ecu_cycle":
        rows = [("cycle median / p99 / max", f"{f(r['cycle_median_us'])} / {f(r['cycle_p99_us'])} / "
                                             f"{f(r['cycle_max_us'], 0)} us"),
                ("drain + decode + E2E, median", f"{f(r['drain_decode_median_us'])} us"),
                ("node backend; the Python node's cycle median",
                 f"{r['backend']}; {f(r['python_cycle_median_us'])} us"),
                ("frames per cycle in / out",
                 f"{f(r['rx_frames_per_cycle'])} / {f(r['tx_frames_per_cycle'])}")]
    elif name == "realtime":
        n = r["naive"]
        rows = [("duration, cycles", f"{f(r['duration_s'])} s, {r['cycles']}"),
                ("deadline misses / overruns", f"{r['deadline_misses']} ({f(r['miss_percent'], 2)} %) / "
                                               f"{r['overruns']}"),
                ("start lateness p50 / p99 / max", f"{f(r['lateness_p50_us'])} / {f(r['lateness_p99_us'])} / "
                                                   f"{f(r['lateness_max_us'], 0)} us"),
                ("cycle work p50 / p99", f"{f(r['work_p50_us'])} / {f(r['work_p99_us'])} us"),
                ("naive sleep loop lateness p50 / p99 / max",
                 f"{f(n['lateness_p50_us'])} / {f(n['lateness_p99_us'])} / {f(n['lateness_max_us'], 0)} us"),
                ("naive loop: periods > 1.1 T, drift",
                 f"{f(n['late_percent'])} %, {f(n['drift_ms_per_s'], 0)} ms/s"),
                ("transport, priority", f"{r['ecu']['transport']}, {r['ecu']['rt_priority']}")]
    elif name == "sim_speed":
        rows = [("18 paper runs: wall / simulated", f"{f(r['total_s'], 2)} s / {f(r['simulated_s'])} s"),
                ("real-time factor", f"{f(r['realtime_factor'])}")]
        for m, v in r["solve_ivp"].items():
            rows.append((f"solve_ivp {m} (rtol {v['rtol']:g}), {v['cases']} cases",
                         f"RTF {f(v['realtime_factor'], 2)}, extrapolated to the 18: "
                         f"{f(v['total_s_extrapolated'], 0)} s, fixed step {f(v['ratio'])}x faster, "
                         f"distances within {f(v['max_distance_diff_percent'], 3)} %"))
    elif name == "monte_carlo":
        rows = [("stops, workers, wall", f"{r['stops_total']}, {r['workers']}, {f(r['wall_s'])} s"),
                ("stops per second",
                 f"{f(r['stops_per_s'], 0)} ({f(r['stops_per_s_per_worker'], 0)} per worker)")]
        if "workers_2_stops_per_s" in r:
            rows.append(("2-worker LocalCluster, same sweep",
                         f"{f(r['workers_2_stops_per_s'], 0)} stops/s, scaling {f(r['scaling_2'], 2)}, "
                         f"tables identical: {r['identical_across_workers']}"))
            # scaling_2 needs both cores free; this is what it would be with a whole core per worker (what
            # the software loses, not what other processes took): the two differ on a loaded machine
            rows.append(("2 workers: scaling with a whole core per worker",
                         f"{f(r['scaling_2_whole_cores'], 2)} (busy {f(r['workers_2_busy_percent'], 0)} % "
                         f"of the time, {f(r['workers_2_stops_per_cpu_s'], 0)} stops per CPU second)"))
        # every round (the rates above are each configuration's best), with the load average after it
        rounds = []
        for i, x in enumerate(r["rounds"], 1):
            text = f"{i}: {f(x['stops_per_s'], 0)}"
            if "workers_2_stops_per_s" in x:
                text += f" / {f(x['workers_2_stops_per_s'], 0)}"
            text += f" stops/s (load {f(x.get('load_average_after', x['load_average']))})"
            rounds.append(text)
        rows.append((f"rounds (one worker{' / 2 workers' if 'workers_2_stops_per_s' in r else ''})",
                     "; ".join(rounds)))
        for road, s in r["per_road"].items():
            d, a, e = s["distance_m"], s["decel_mps2"], s["slip_rms_worst_wheel"]
            rows.append((f"{road}: distance p5 / p50 / p95",
                         f"{f(d['p5'])} / {f(d['p50'])} / {f(d['p95'])} m"))
            rows.append((f"{road}: mean decel p1 / p50 / p99",
                         f"{f(a['p1'], 2)} / {f(a['p50'], 2)} / {f(a['p99'], 2)} m/s^2"))
            rows.append((f"{road}: slip RMS (worst wheel) p50 / p99 / max",
                         f"{f(e['p50'], 4)} / {f(e['p99'], 4)} / {f(s['slip_rms_max'], 4)}"))
            w = s["worst"]
            rows.append((f"{road}: worst stop", f"{f(w['decel_mps2'], 2)} m/s^2 from {f(w['v0_mps'])} m/s, "
                                                f"gamma1 {[round(x, 2) for x in w['gamma1']]}, "
                                                f"gamma2 {[round(x, 2) for x in w['gamma2']]}, "
                                                f"noise x{f(w['noise_scale'], 2)}"))
            rows.append((f"{road}: eq. 33 held over the whole stop",
                         f"{f(s['robustness_held_percent'])} % of stops (min margin "
                         f"{f(s['robustness_min_margin_per_s2'], 0)} 1/s^2)"))
    elif name == "codec":
        rows = [("backend", f"{r.get('backend', 'python')} ({r.get('backend_reason', '')})"),
                ("pack / cantools encode", f"{f(r['pack_us'], 2)} / {f(r['cantools_encode_us'], 2)} us, "
                                           f"{f(r['pack_ratio'])}x"),
                ("unpack / cantools decode", f"{f(r['unpack_us'], 2)} / {f(r['cantools_decode_us'], 2)} us, "
                                             f"{f(r['unpack_ratio'])}x"),
                ("unpack / (cantools decode + E2E check)",
                 f"{f(r['unpack_ratio_vs_cantools_with_e2e'])}x")]
        py = r.get("python_backend")
        if py:
            rows.append(("pure-Python fallback (no compiler at install), same run",
                         f"pack {f(py['pack_us'], 2)} us ({f(py['pack_ratio'])}x), unpack "
                         f"{f(py['unpack_us'], 2)} us ({f(py['unpack_ratio'])}x)"))
    elif name == "c_core":
        rows = [("host: double build bit-identical to Python",
                 f"{r['double_bit_identical_runs']} of {r['runs']} runs, every recorded series"),
                ("host: float32 build vs Python, worst",
                 f"distance {f(100 * r['float32_max_distance_rel'], 4)} %, slip RMS "
                 f"{r['float32_max_slip_rms_abs']:.2e}"),
                ("Cortex-M4F: core flash / worst stack",
                 f"{r['m4f_text_bytes']} B / {r['m4f_stack_bytes']} B ({' -> '.join(r['m4f_stack_chain'])})"),
                ("Cortex-M4F: instructions per step median / max (Unicorn)",
                 f"{f(r['m4f_instructions_per_step_median'], 0)} / {r['m4f_instructions_per_step_max']} over "
                 f"{r['m4f_periods']} periods of recorded stops"),
                ("Cortex-M4F: double helpers in the image", ", ".join(r["m4f_double_helpers"]) or "none"),
                ("board == host float32 build",
                 f"{r['m4f_host_f32_identical_periods']} of {r['m4f_periods']} periods, same output bits")]
    elif name == "busload":
        rows = [("default schedule", f"{f(r['load_percent_default'], 2)} % at {r['bitrate'] // 1000} kbit/s"),
                ("with IDEAL-run truth frames", f"{f(r['load_percent_with_sim'], 2)} %")]
    else:
        rows = []
    return _table(rows)


DESCRIPTIONS = {
    "step": "ECU core step for 4 wheels and the full decode + step + encode cycle, replaying a recorded "
            "stop; baseline: the same cycle with cantools and dicts.",
    "ecu_cycle": "One full ECU cycle of the runtime (drain, decode, E2E, supervision, step, encode, send) "
                 "over python-can's virtual bus, on the default node (the C node where built) and the Python "
                 "node.",
    "realtime": "ECU runtime at 1 kHz against the plant process (local python-can-remote hub), next to a "
                "naive `time.sleep(period)` loop.",
    "sim_speed": "The 18 runs of the paper's Table 2 offline, and the same closed loop with "
                 "`scipy.integrate.solve_ivp` (per 1 ms period, on a subset, extrapolated per simulated "
                 "second).",
    "monte_carlo": "Batch simulator (the period loop in C where built, sim._cbatch, bit-identical to the "
                   "numpy reference, which equals the scalar model run by run): stack uncertainty "
                   "gamma1/gamma2 in [-1, 1] per wheel, sensor noise, initial speed 10-30 m/s, "
                   "ideal sensing.",
    "codec": "Codec vs cantools per frame, E2E included (issue 3): the compiled backend dbc._ccodec, and "
             "the generated pure-Python fallback in the same run.",
    "busload": "Worst-case CAN bus load of the DBC schedule (issue 3).",
    "adaptive": "The adaptive slip target (issue 14) against the oracle (paper mode told each wheel's true "
                "peak slip) and locked wheels: per-goal case counts (distance <= 1.05 x oracle, <= locked, "
                "no lock > 0.1 s above 1 m/s) and Table 2 in adaptive mode; --quick: a subset.",
    "c_core": "The controller core in C (issue 11): the host builds against the Python reference on the 18 "
              "paper runs, and the Cortex-M4F build (arm-none-eabi-gcc -O2, float) run in Unicorn on "
              "recorded stops.",
}


def render(results: dict[str, Any], quick: bool) -> str:
    """The README text."""
    m = machine()
    lines = [
        "# Benchmarks",
        "",
        "<!-- generated by `python -m bench.all`; do not edit by hand -->",
        "",
        f"Generated by `python -m bench.all{' --quick' if quick else ''}` on "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
        f"{' (reduced sizes)' if quick else ''}. Each benchmark also runs alone: "
        "`python -m bench.<name> --json PATH` (see its module docstring). Ratios are measured within one "
        "run; the machine is a shared 2-core VM, so absolute times vary from run to run.",
        "",
        "| machine | |",
        "|---|---|",
        f"| CPU | {m['cpu']} |",
        f"| cores | {m['cores']} |",
        f"| OS | {m['os']} |",
        f"| Python | {m['implementation']} {m['python']} |",
        f"| numpy | {m['numpy']} |",
        "",
        "## Goals",
        "",
        "| benchmark | figure | value | goal | verdict |",
        "|---|---|---|---|---|",
    ]
    for name, r in results.items():
        if "error" in r:
            lines.append(f"| bench.{name} | - | - | - | failed: {r['error']} |")
            continue
        for g in _goals(name, r):
            lines.append(f"| bench.{name} | {g['name']} | {g['value']:.3g} {g['unit']} | "
                         f"{g['op']} {g['goal']:g} {g['unit']} | {g['verdict']} |")
    for name, r in results.items():
        lines += ["", f"## bench.{name}", "", DESCRIPTIONS.get(name, ""), ""]
        if "error" in r:
            lines.append(f"Failed: {r['error']}")
            continue
        lines += _section(name, r)
        if name == "monte_carlo" and FIGURE.exists():
            lines += ["", f"![Monte Carlo histograms](figures/{FIGURE.name})"]
    return "\n".join(lines) + "\n"


def build_parser() -> argparse.ArgumentParser:
    ap = cli.ArgumentParser(prog="python -m bench.all", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="reduced sizes")
    ap.add_argument("--out", type=output_dir(), default=ROOT / "out" / "bench",
                    help="folder for the JSON files")
    ap.add_argument("--readme", type=output_file((".md",)), default=README,
                    help="where to write the generated README")
    ap.add_argument("--only", nargs="*", choices=sorted(BENCHES), help="run only these")
    return ap


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    check_output_dir(args.out, "--out")  # the defaults are not parsed, so checked here
    check_output_file(args.readme, "--readme", (".md",))
    results = run_all(args.out, args.quick, args.only)
    atomic_write_text(args.readme, render(results, args.quick))
    print(f"wrote {args.readme}")
    return 0 if all("error" not in r for r in results.values()) else 1


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (exit 2 on bad input)."""
    return cli.run(lambda: _main(argv), "python -m bench.all")


if __name__ == "__main__":
    sys.exit(main())
