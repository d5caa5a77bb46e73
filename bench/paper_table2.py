"""Reproduce the paper's Table 2: 3 roads x 10/20/30 m/s x with/without the controller.

    python -m bench.paper_table2 [--sensing ideal|realistic] [--json PATH] [--plots DIR]

Prints our distances and times next to the paper's (notes-physics.md section 2) with the
differences, and writes JSON ``{"sensing", "cases": [{"road", "v0_mps", "distance_uncontrolled_m",
"distance_controlled_m", "time_uncontrolled_s", "time_controlled_s", "slip_rms_controlled",
"peak_voltage_v", ...}], "per_road": {...}}``.  ``--plots DIR`` also writes the distance bars
(paper Figs. 9, 11, 13) and the 20 m/s time series (Figs. 8, 10, 12).  ``--write-docs`` runs both sensing
modes and rewrites the ``bench.paper_table2`` blocks of README.md and docs/model.md (:func:`readme_block`,
:func:`model_block`); tests/test_paper_table2.py regenerates them and compares.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import textwrap
from pathlib import Path

from bench.paper import DISTANCES, ROADS, SPEEDS_MPS, TIME_REDUCTION_PERCENT
from common import cli
from common.outputs import atomic_write_text, output_dir, output_file
from plant_sim.tyre import get_surface
from sim.offline import RunConfig, RunResult, run


def run_table(sensing: str = "ideal", seed: int = 0) -> tuple[list[dict[str, object]], dict[str, RunResult]]:
    """Run the 18 cases; returns the JSON case rows and the controlled 20 m/s runs (for plots)."""
    cases: list[dict[str, object]] = []
    keep: dict[str, RunResult] = {}
    for road in ROADS:
        surface = get_surface(road)
        for v0 in SPEEDS_MPS:
            unc = run(RunConfig(surface, v0, controller=False, sensing=sensing, seed=seed, record=True))
            ctl = run(RunConfig(surface, v0, controller=True, sensing=sensing, seed=seed, record=True))
            p_unc, p_ctl, p_red = DISTANCES[(road, v0)]
            red = 100.0 * (1.0 - ctl.stop_distance_m / unc.stop_distance_m)
            cases.append(
                {
                    "road": road,
                    "v0_mps": v0,
                    "distance_uncontrolled_m": unc.stop_distance_m,
                    "distance_controlled_m": ctl.stop_distance_m,
                    "time_uncontrolled_s": unc.stop_time_s,
                    "time_controlled_s": ctl.stop_time_s,
                    "slip_rms_controlled": ctl.slip_rms,
                    "peak_voltage_v": ctl.peak_voltage_v,
                    "peak_pressure_controlled_bar": [p / 1e5 for p in ctl.peak_pressure_pa],
                    "reduction_percent": red,
                    "time_reduction_percent": 100.0 * (1.0 - ctl.stop_time_s / unc.stop_time_s),
                    "paper_distance_uncontrolled_m": p_unc,
                    "paper_distance_controlled_m": p_ctl,
                    "paper_reduction_percent": p_red,
                }
            )
            if v0 == 20.0:
                keep[road] = ctl
                keep[road + "_unc"] = unc
    return cases, keep


def per_road(cases: list[dict[str, object]]) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for road in ROADS:
        rows = [c for c in cases if c["road"] == road]
        tred = sum(float(c["time_reduction_percent"]) for c in rows) / len(rows)  # type: ignore[arg-type]
        out[road] = {
            "time_reduction_percent_mean": tred,
            "paper_time_reduction_percent": TIME_REDUCTION_PERCENT[road],
        }
    return out


ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
MODEL_DOC = ROOT / "docs" / "model.md"
ROAD_NAMES = {"dry_asphalt": "dry asphalt", "wet_asphalt": "wet asphalt", "wet_jennite": "wet Jennite"}


def _ceil_to(x: float, step: float) -> float:
    """``x`` rounded up to a multiple of ``step`` (the figure a document may claim as "within")."""
    return math.ceil(round(x / step, 9)) * step


def summary(ideal: list[dict[str, object]], realistic: list[dict[str, object]]) -> dict[str, float]:
    """The figures the documents quote: worst deviations from the paper and between the sensing modes."""
    def f(c: dict[str, object], key: str) -> float:
        return float(c[key])  # type: ignore[arg-type]

    dist = max(max(abs(f(c, "distance_uncontrolled_m") / f(c, "paper_distance_uncontrolled_m") - 1.0),
                   abs(f(c, "distance_controlled_m") / f(c, "paper_distance_controlled_m") - 1.0))
               for c in ideal)
    return {
        "distance_percent": 100.0 * dist,
        "reduction_points": max(abs(f(c, "reduction_percent") - f(c, "paper_reduction_percent"))
                                for c in ideal),
        "slip_rms_ideal": max(max(c["slip_rms_controlled"]) for c in ideal),  # type: ignore[call-overload]
        "realistic_points": max(abs(f(a, "reduction_percent") - f(b, "reduction_percent"))
                                for a, b in zip(ideal, realistic, strict=True)),
        "slip_rms_realistic": max(max(c["slip_rms_controlled"])  # type: ignore[call-overload]
                                  for c in realistic),
    }


def claims(s: dict[str, float]) -> dict[str, str]:
    """The "within" figures of :func:`summary` as written in the documents."""
    return {
        "distance_percent": f"{_ceil_to(s['distance_percent'], 0.5):g}",
        "reduction_points": f"{_ceil_to(s['reduction_points'], 0.05):.2f}".rstrip("0"),
        "slip_rms_ideal": f"1e{math.ceil(math.log10(s['slip_rms_ideal']))}",
        "realistic_points": f"{_ceil_to(s['realistic_points'], 0.05):.2f}".rstrip("0"),
        "slip_rms_realistic": f"{_ceil_to(s['slip_rms_realistic'], 0.001):.3f}",
    }


def _time_sentence(roads: dict[str, dict[str, float]]) -> str:
    ours = " / ".join(f"{roads[r]['time_reduction_percent_mean']:.1f}" for r in ROADS)
    paper = " / ".join(f"{TIME_REDUCTION_PERCENT[r]:.1f}" for r in ROADS)
    return f"mean braking-time reductions {ours} % (paper {paper} %)"


def readme_block(ideal: list[dict[str, object]], realistic: list[dict[str, object]]) -> str:
    """README.md's Table 2 (ideal sensing) and its summary sentence."""
    lines = ["| road | v0 | without: ours / paper | with: ours / paper | reduction: ours / paper |",
             "|---|---|---|---|---|"]
    for c in ideal:
        road = str(c["road"])
        du, pu, dc, pc, red, pred = (float(c[k]) for k in (  # type: ignore[arg-type]
            "distance_uncontrolled_m", "paper_distance_uncontrolled_m", "distance_controlled_m",
            "paper_distance_controlled_m", "reduction_percent", "paper_reduction_percent"))
        name = ROAD_NAMES[road] if c["v0_mps"] == SPEEDS_MPS[0] else ""
        v0 = float(c["v0_mps"])  # type: ignore[arg-type]
        lines.append(f"| {name} | {v0:.0f} m/s | {du:.2f} / {pu:.1f} m | {dc:.2f} / {pc:.1f} m "
                     f"| {red:.1f} / {pred:.1f} % |")
    cl = claims(summary(ideal, realistic))
    text = _time_sentence(per_road(ideal))
    lines += ["", _wrap(f"{text[0].upper()}{text[1:]}. With realistic sensing the reductions stay within "
                        f"{cl['realistic_points']} points of these.")]
    return "\n".join(lines)


def _wrap(text: str) -> str:
    return textwrap.fill(text, width=116, break_long_words=False, break_on_hyphens=False)


def model_block(ideal: list[dict[str, object]], realistic: list[dict[str, object]]) -> str:
    """docs/model.md section 8's first paragraph: the figures of both sensing modes."""
    cl = claims(summary(ideal, realistic))
    return _wrap(
        f"`python -m bench.paper_table2` (ideal sensing, 1 ms step): all 18 distances within "
        f"{cl['distance_percent']} % of the paper, reductions within {cl['reduction_points']} points, "
        f"{_time_sentence(per_road(ideal))}, slip RMS error < {cl['slip_rms_ideal']} (nominal plant = "
        f"nominal model). With realistic sensing (noise as in section 5) the reductions are within "
        f"{cl['realistic_points']} points of the ideal ones and the slip RMS error is at most "
        f"{cl['slip_rms_realistic']} (`--sensing realistic`).")


def doc_block(path: Path) -> str:
    """The text between the ``bench.paper_table2`` markers of ``path``."""
    pattern = r"<!-- BEGIN bench.paper_table2 -->\n(.*?)\n<!-- END bench.paper_table2 -->"
    m = re.search(pattern, path.read_text(), flags=re.S)
    if m is None:
        raise ValueError(f"{path} has no bench.paper_table2 markers")
    return m.group(1)


def write_doc(path: Path, block: str) -> None:
    text = path.read_text()
    new = re.sub(r"(<!-- BEGIN bench.paper_table2 -->\n).*?(\n<!-- END bench.paper_table2 -->)",
                 lambda m: m.group(1) + block + m.group(2), text, flags=re.S)
    atomic_write_text(path, new)


def print_table(sensing: str, cases: list[dict[str, object]], roads: dict[str, dict[str, float]]) -> None:
    print(f"Paper Table 2 reproduction, {sensing} sensing, 1 ms ECU step")
    hdr = (
        f"{'road':12s} {'v0':>4s} | {'without [m]':>19s} | {'with [m]':>19s} | {'reduction [%]':>17s} |"
        f" {'t without/with [s]':>18s} | {'slip RMS max':>12s}"
    )
    print(hdr)
    print("-" * len(hdr))
    for c in cases:
        du, dc = float(c["distance_uncontrolled_m"]), float(c["distance_controlled_m"])  # type: ignore[arg-type]
        pu, pc = float(c["paper_distance_uncontrolled_m"]), float(c["paper_distance_controlled_m"])  # type: ignore[arg-type]
        dred = float(c["reduction_percent"]) - float(c["paper_reduction_percent"])  # type: ignore[arg-type]
        print(
            f"{c['road']:12s} {c['v0_mps']:4.0f} | {du:7.2f} ({pu:5.1f} {100 * (du / pu - 1):+5.1f}%) |"
            f" {dc:7.2f} ({pc:5.1f} {100 * (dc / pc - 1):+5.1f}%) |"
            f" {c['reduction_percent']:5.1f} ({c['paper_reduction_percent']:4.1f}) {dred:+4.1f} |"
            f" {c['time_uncontrolled_s']:8.3f}/{c['time_controlled_s']:<8.3f} |"
            f" {max(c['slip_rms_controlled']):12.5f}"
        )  # type: ignore[type-var]
    for road, r in roads.items():
        print(
            f"mean braking-time reduction {road}: {r['time_reduction_percent_mean']:.1f} % "
            f"(paper {r['paper_time_reduction_percent']:.1f} %)"
        )


def build_parser() -> argparse.ArgumentParser:
    ap = cli.ArgumentParser(prog="python -m bench.paper_table2", description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sensing", choices=("ideal", "realistic"), default="ideal")
    ap.add_argument("--seed", type=cli.number(0, 2**32 - 1, integer=True), default=0)
    ap.add_argument("--json", type=output_file((".json",)), help="write the results as JSON")
    ap.add_argument("--plots", type=output_dir(),
                    help="write distance bars and 20 m/s time series into this folder")
    ap.add_argument("--write-docs", action="store_true",
                    help="also run the other sensing mode; rewrite README.md's and docs/model.md's Table 2")
    return ap


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    cases, keep = run_table(args.sensing, args.seed)
    if args.write_docs:
        other = run_table("realistic" if args.sensing == "ideal" else "ideal", args.seed)[0]
        ideal, realistic = (cases, other) if args.sensing == "ideal" else (other, cases)
        write_doc(README, readme_block(ideal, realistic))
        write_doc(MODEL_DOC, model_block(ideal, realistic))
        print(f"wrote the Table 2 blocks of {README.name} and {MODEL_DOC.relative_to(ROOT)}")
    roads = per_road(cases)
    print_table(args.sensing, cases, roads)
    if args.json:
        atomic_write_text(args.json, json.dumps({"sensing": args.sensing, "cases": cases, "per_road": roads},
                                                indent=2))
        print(f"wrote {args.json}")
    if args.plots:
        from sim.plots import plot_distance_bars, plot_run

        for road in ROADS:
            rows = [c for c in cases if c["road"] == road]
            plot_distance_bars(
                road,
                SPEEDS_MPS,
                [float(c["distance_uncontrolled_m"]) for c in rows],  # type: ignore[arg-type]
                [float(c["distance_controlled_m"]) for c in rows],  # type: ignore[arg-type]
                args.plots / f"distance_{road}_{args.sensing}.png",
                paper=[DISTANCES[(road, v)][:2] for v in SPEEDS_MPS],
            )
            plot_run(
                keep[road],
                args.plots / f"timeseries_{road}_20mps_{args.sensing}.png",
                uncontrolled=keep[road + "_unc"],
            )
        print(f"wrote plots to {args.plots}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (exit 2 on bad input)."""
    return cli.run(lambda: _main(argv), "python -m bench.paper_table2")


if __name__ == "__main__":
    sys.exit(main())
