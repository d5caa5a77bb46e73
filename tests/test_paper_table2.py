"""Acceptance: the offline closed loop reproduces the paper's Table 2 (issue 2, "Must show").

The tolerances are the figures README.md and docs/model.md claim (section 8), and the documents' Table 2
blocks are regenerated from the same two runs of the 18 cases and compared (as docs/can.md is by test_dbc).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bench import paper_table2
from bench.paper import DISTANCES, ROADS, TIME_REDUCTION_PERCENT
from plant_sim.params import PlantParams, StackUncertainty
from plant_sim.tyre import get_surface
from sim.offline import RunConfig, run

# The figures of docs/model.md section 8 (and README.md): tolerances, not tuned here.
DISTANCE_REL = 0.02  # "all 18 distances within 2 % of the paper"
REDUCTION_POINTS = 0.3  # "reductions within 0.3 points"
SLIP_RMS_IDEAL = 1e-5  # "slip RMS error < 1e-5"
REALISTIC_POINTS = 0.35  # "with realistic sensing ... within 0.35 points of the ideal ones"
SLIP_RMS_REALISTIC = 0.005  # "... and the slip RMS error is at most 0.005"
SEED_POINTS, SLIP_RMS_SEEDS = 0.6, 0.005  # "over the noise seeds 1-3 ... within 0.6 points ... at most 0.005"
DELAY_REL, SLIP_RMS_DELAY = 0.03, 0.006  # "with 1-2 ms of command delay ... within 3 % ... at most 0.006"
JENNITE_TIME_POINTS, ASPHALT_TIME_POINTS = 2.2, 0.65  # findings: Jennite 2.2 points below, asphalt 0.65


@pytest.fixture(scope="module")
def ideal() -> list[dict[str, object]]:
    return paper_table2.run_table("ideal")[0]


@pytest.fixture(scope="module")
def realistic() -> list[dict[str, object]]:
    return paper_table2.run_table("realistic")[0]


def _case(rows: list[dict[str, object]], road: str, v0: float) -> dict[str, object]:
    return next(r for r in rows if r["road"] == road and r["v0_mps"] == v0)


@pytest.mark.slow
def test_every_distance_within_2_percent_of_the_paper(ideal: list[dict[str, object]]) -> None:
    for (road, v0), (p_unc, p_ctl, _) in DISTANCES.items():
        c = _case(ideal, road, v0)
        assert float(c["distance_uncontrolled_m"]) == pytest.approx(p_unc, rel=DISTANCE_REL), (road, v0)  # type: ignore[arg-type]
        assert float(c["distance_controlled_m"]) == pytest.approx(p_ctl, rel=DISTANCE_REL), (road, v0)  # type: ignore[arg-type]


@pytest.mark.slow
def test_every_reduction_within_0_3_points(ideal: list[dict[str, object]]) -> None:
    for (road, v0), (_, _, p_red) in DISTANCES.items():
        red = float(_case(ideal, road, v0)["reduction_percent"])  # type: ignore[arg-type]
        assert abs(red - p_red) <= REDUCTION_POINTS, (road, v0, red, p_red)


@pytest.mark.slow
def test_mean_braking_time_reduction_per_road(ideal: list[dict[str, object]]) -> None:
    """docs/model.md findings: Jennite 2.2 points below the paper's 31.3 %, the asphalt roads within 0.65."""
    roads = paper_table2.per_road(ideal)
    for road in ROADS:
        d = roads[road]["time_reduction_percent_mean"] - TIME_REDUCTION_PERCENT[road]
        if road == "wet_jennite":
            assert round(d, 1) == -JENNITE_TIME_POINTS, d
        else:
            assert abs(d) <= ASPHALT_TIME_POINTS, (road, d)


@pytest.mark.slow
def test_slip_tracking_voltage_limit_and_front_above_rear(ideal: list[dict[str, object]]) -> None:
    for c in ideal:
        rms = c["slip_rms_controlled"]
        assert max(rms) < SLIP_RMS_IDEAL, (c["road"], c["v0_mps"], rms)  # type: ignore[call-overload]
        assert float(c["peak_voltage_v"]) <= 350.0  # type: ignore[arg-type]
        front, _, rear, _ = c["peak_pressure_controlled_bar"]  # type: ignore[misc]
        assert front > rear, (c["road"], c["v0_mps"])


@pytest.mark.slow
def test_realistic_sensing_reductions_within_0_35_points_of_ideal(
    ideal: list[dict[str, object]], realistic: list[dict[str, object]]
) -> None:
    for a, b in zip(ideal, realistic, strict=True):
        ra, rb = float(a["reduction_percent"]), float(b["reduction_percent"])  # type: ignore[arg-type]
        assert abs(ra - rb) <= REALISTIC_POINTS, (a["road"], a["v0_mps"], ra, rb)
        assert max(b["slip_rms_controlled"]) <= SLIP_RMS_REALISTIC, (b["road"], b["v0_mps"])  # type: ignore[call-overload]


@pytest.mark.slow
def test_readme_and_model_doc_table2_are_current(
    ideal: list[dict[str, object]], realistic: list[dict[str, object]]
) -> None:
    """README.md's Table 2 block and docs/model.md's section-8 figures, regenerated from these runs."""
    assert paper_table2.doc_block(paper_table2.README) == paper_table2.readme_block(ideal, realistic), \
        "README.md's Table 2 is stale: run python -m bench.paper_table2 --write-docs"
    assert paper_table2.doc_block(paper_table2.MODEL_DOC) == paper_table2.model_block(ideal, realistic), \
        "docs/model.md section 8 is stale: run python -m bench.paper_table2 --write-docs"
    claims = paper_table2.claims(paper_table2.summary(ideal, realistic))
    # the tolerances of this module are the figures the documents state
    assert float(claims["distance_percent"]) / 100.0 <= DISTANCE_REL
    assert float(claims["reduction_points"]) <= REDUCTION_POINTS
    assert float(claims["realistic_points"]) <= REALISTIC_POINTS
    assert float(claims["slip_rms_realistic"]) <= SLIP_RMS_REALISTIC
    assert float(claims["slip_rms_ideal"]) <= SLIP_RMS_IDEAL


@pytest.mark.slow
@pytest.mark.parametrize("gammas", [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0)])
def test_tracking_holds_under_the_stack_uncertainty_bounds(gammas: tuple[float, float]) -> None:
    """gamma1, gamma2 at their bounds (eq. 6): a = a_hat +- phi1, b = b_hat +- phi2."""
    g1, g2 = gammas
    plant = PlantParams(uncertainty=StackUncertainty((g1,) * 4, (g2,) * 4))
    for road, v0 in (("dry_asphalt", 20.0), ("wet_jennite", 10.0)):
        res = run(RunConfig(get_surface(road), v0, plant=plant))
        assert max(res.slip_rms) < SLIP_RMS_IDEAL, (gammas, road, res.slip_rms)
        assert res.stop_distance_m == pytest.approx(DISTANCES[(road, v0)][1], rel=DISTANCE_REL)


def test_cli_writes_the_json_contract(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                      ideal: list[dict[str, object]]) -> None:
    # the module's ideal run stands in for the CLI's (same function, same arguments): no second 18-case run
    monkeypatch.setattr(paper_table2, "run_table", lambda sensing="ideal", seed=0: (ideal, {}))
    out = tmp_path / "t2.json"
    assert paper_table2.main(["--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["sensing"] == "ideal" and len(data["cases"]) == 9  # 3 roads x 3 speeds, both brakes
    keys = {
        "road",
        "v0_mps",
        "distance_uncontrolled_m",
        "distance_controlled_m",
        "time_uncontrolled_s",
        "time_controlled_s",
        "slip_rms_controlled",
        "peak_voltage_v",
    }
    assert all(keys <= set(c) for c in data["cases"])
    assert all(len(c["slip_rms_controlled"]) == 4 for c in data["cases"])


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize(("road", "v0"), [("dry_asphalt", 10.0), ("wet_jennite", 30.0)])
def test_realistic_sensing_is_robust_across_noise_seeds(road: str, v0: float, seed: int) -> None:
    """Tone-ring pitch error, edge jitter and sensor noise (seeded): no seed loses the reduction."""
    surface = get_surface(road)
    unc = run(RunConfig(surface, v0, controller=False, record=False)).stop_distance_m
    ideal = run(RunConfig(surface, v0, record=False)).stop_distance_m
    real = run(RunConfig(surface, v0, sensing="realistic", seed=seed))
    assert abs((1 - real.stop_distance_m / unc) - (1 - ideal / unc)) * 100 <= SEED_POINTS
    assert max(real.slip_rms) <= SLIP_RMS_SEEDS, real.slip_rms


@pytest.mark.slow
@pytest.mark.parametrize("delay", [1, 2])
@pytest.mark.parametrize("sensing", ["ideal", "realistic"])
def test_tracking_survives_transport_delay(delay: int, sensing: str) -> None:
    """Real-time CAN and a driver board delay the command by 1-2 ms; the stops must not suffer."""
    for road, v0 in (("dry_asphalt", 10.0), ("wet_jennite", 10.0), ("wet_asphalt", 20.0)):
        res = run(RunConfig(get_surface(road), v0, sensing=sensing, command_delay_periods=delay))
        assert max(res.slip_rms) <= SLIP_RMS_DELAY, (road, v0, res.slip_rms)
        assert res.stop_distance_m == pytest.approx(DISTANCES[(road, v0)][1], rel=DELAY_REL)
