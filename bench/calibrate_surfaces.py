"""Fit the shipped road surfaces' friction levels to the paper's Table 2 with the full closed loop.

The paper's mu-slip data (its ref. [19]) are not in its text.  notes-physics.md 4.2 derives
mu_peak and mu_lock from the stopping distances assuming constant deceleration from t = 0; the
real closed loop loses distance while the slip builds up (the paper's own gains limit the slip
rate to K/C = 2.5 1/s during reaching) and while pressure builds, so those values leave the
controlled stops about 2.5 % long.  This script fits, per road, the two levels of the Burckhardt
curve with its peak slip fixed at the paper's value (0.2 / 0.1 / 0.05), by least squares on the
relative errors of the six distances and the three reductions of that road, with ideal sensing
at the 1 ms ECU step:

    python -m bench.calibrate_surfaces [--write]

``--write`` updates ``plant_sim/surfaces/*.toml``; the ECU calibration in
``controller/core/params.py`` (``ROAD_CALIBRATIONS``) must then be updated with the printed
coefficients (tests/test_calibration.py checks they agree).  Needs scipy (test extra).
"""

from __future__ import annotations

import argparse
import re
import sys
from importlib import resources

from bench.paper import DISTANCES, ROADS, SPEEDS_MPS
from common import cli
from plant_sim.tyre import Burckhardt, Surface, get_surface
from sim.offline import RunConfig, run


def distances(surface: Surface) -> list[tuple[float, float]]:
    out = []
    for v0 in SPEEDS_MPS:
        unc = run(RunConfig(surface, v0, controller=False, record=False)).stop_distance_m
        ctl = run(RunConfig(surface, v0, controller=True, sensing="ideal", record=False)).stop_distance_m
        out.append((unc, ctl))
    return out


def fit_road(road: str) -> tuple[float, float, list[tuple[float, float]]]:
    from scipy.optimize import least_squares

    base = get_surface(road)

    def surface_for(x: list[float]) -> Surface:
        curve = Burckhardt.through(base.slip_peak, x[0], x[1])
        return Surface(base.name, curve, base.slip_peak, base.description, base.source)

    def residuals(x: list[float]) -> list[float]:
        res = []
        for v0, (unc, ctl) in zip(SPEEDS_MPS, distances(surface_for(x)), strict=True):
            p_unc, p_ctl, p_red = DISTANCES[(road, v0)]
            res.append(unc / p_unc - 1.0)
            res.append(ctl / p_ctl - 1.0)
            res.append((100.0 * (1.0 - ctl / unc) - p_red) / 100.0)
        return res

    sol = least_squares(residuals, [base.mu_peak, base.mu_lock], diff_step=1e-3, xtol=1e-6)
    return float(sol.x[0]), float(sol.x[1]), distances(surface_for(list(sol.x)))


def build_parser() -> argparse.ArgumentParser:
    ap = cli.ArgumentParser(prog="python -m bench.calibrate_surfaces", description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--write", action="store_true", help="update plant_sim/surfaces/*.toml")
    return ap


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    folder = resources.files("plant_sim") / "surfaces"
    if args.write:
        from common.outputs import check_output_file

        for road in ROADS:
            check_output_file(str(folder / f"{road}.toml"), "surface file")
    for road in ROADS:
        mu_peak, mu_lock, d = fit_road(road)
        curve = Burckhardt.through(get_surface(road).slip_peak, mu_peak, mu_lock)
        print(
            f"{road}: mu_peak = {mu_peak:.4f}, mu_lock = {mu_lock:.4f}; "
            f"RoadCalibration(c1={curve.c1!r}, c2={curve.c2!r}, c3={curve.c3!r})"
        )
        for v0, (unc, ctl) in zip(SPEEDS_MPS, d, strict=True):
            p_unc, p_ctl, p_red = DISTANCES[(road, v0)]
            print(
                f"   {v0:4.0f} m/s  without {unc:7.2f} (paper {p_unc:6.1f})"
                f"  with {ctl:7.2f} (paper {p_ctl:6.1f})"
                f"  reduction {100 * (1 - ctl / unc):5.1f} % (paper {p_red:4.1f} %)"
            )
        if args.write:
            from common.outputs import atomic_write_text

            path = folder / f"{road}.toml"
            text = path.read_text(encoding="utf-8")
            text = re.sub(r"(?m)^mu_peak = .*$", f"mu_peak = {mu_peak:.4f}", text)
            text = re.sub(r"(?m)^mu_lock = .*$", f"mu_lock = {mu_lock:.4f}", text)
            atomic_write_text(str(path), text)
    return 0


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (exit 2 on bad input)."""
    return cli.run(lambda: _main(argv), "python -m bench.calibrate_surfaces")


if __name__ == "__main__":
    sys.exit(main())
