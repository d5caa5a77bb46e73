"""Road profiles: surfaces as segments along the road, per side (plant_sim.road), in the plant and runners.

Hand calculations: with every wheel locked (slip 1) on split-mu, the friction of each wheel is its surface's
``mu(1)``; the load transfer (eqs. 13, 16, 17) is then closed-form and the yaw moment of the braking forces is
``(t/2)*(mu_L - mu_R)*(F_N,f + F_N,r)`` with ``F_N,f + F_N,r = m*g/2`` for any deceleration.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from plant_sim import dynamics
from plant_sim.params import PlantParams
from plant_sim.plant import Plant, PlantCommand, PlantSample
from plant_sim.road import RoadProfile, Segment, map_surface_names, parse_road
from plant_sim.runtime import ScenarioError, load_scenario
from plant_sim.tyre import Burckhardt, SurfaceError, builtin_surfaces, get_surface
from sim import cli
from sim.offline import RunConfig, run

DRY, JEN = get_surface("dry_asphalt"), get_surface("wet_jennite")


def test_parse_road_forms() -> None:
    uni = parse_road("dry_asphalt")
    assert uni.is_uniform and not uni.is_split and uni.initial == DRY
    change = parse_road("wet_jennite, dry_asphalt@12.5")
    assert change.left == change.right == (Segment(0.0, JEN), Segment(12.5, DRY))
    assert change.name == "wet_jennite,dry_asphalt@12.5"
    split = parse_road("dry_asphalt|wet_jennite")
    assert split.is_split and split.left == (Segment(0.0, DRY),) and split.right == (Segment(0.0, JEN),)
    assert split.name == "dry_asphalt|wet_jennite"
    assert split.surface_at(1, 100.0) == JEN and change.surface_at(0, 12.4999) == JEN
    assert change.surface_at(0, 12.5) == DRY and change.next_start_m(0, 3.0) == 12.5
    assert math.isinf(change.next_start_m(0, 12.5))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("dry_asphalt,wet_jennite", "needs @START_M"),
        ("dry_asphalt@3", "starts at 0 m"),
        ("dry_asphalt,wet_jennite@x", "not a distance"),
        ("dry_asphalt,wet_jennite@5,snow@4", "increasing"),
        ("dry_asphalt,wet_jennite@-1", "starts at 0 m|increasing|>= 0"),
        ("a|b|c", "at most two sides"),
        ("gravel", "unknown road 'gravel'"),
        ("dry_asphalt,", "empty surface"),
    ],
)
def test_parse_road_errors(text: str, message: str) -> None:
    with pytest.raises(SurfaceError, match=message):
        parse_road(text)


def test_profile_needs_a_surface_from_zero() -> None:
    with pytest.raises(SurfaceError, match="start at 0 m"):
        RoadProfile((Segment(1.0, DRY),), (Segment(0.0, DRY),))


def test_burckhardt_table_surfaces_shipped() -> None:
    """Snow, ice and wet cobblestone carry Burckhardt's published coefficients (notes-adaptive.md)."""
    table = {"snow": (0.1946, 94.129, 0.0646), "ice": (0.05, 306.39, 0.0),
             "wet_cobblestone": (0.4004, 33.708, 0.1204)}
    shipped = builtin_surfaces()
    for name, coeffs in table.items():
        curve = shipped[name].curve
        assert isinstance(curve, Burckhardt) and (curve.c1, curve.c2, curve.c3) == coeffs
    # the analytic peak ln(c1*c2/c3)/c2 where there is one; ice saturates (c3 = 0): 99.5 % of c1
    assert shipped["snow"].slip_peak == pytest.approx(math.log(0.1946 * 94.129 / 0.0646) / 94.129, rel=1e-6)
    assert shipped["wet_cobblestone"].slip_peak == pytest.approx(math.log(0.4004 * 33.708 / 0.1204) / 33.708,
                                                                 rel=1e-6)
    ice = shipped["ice"]
    assert ice.curve.mu(ice.slip_peak) == pytest.approx(0.995 * 0.05, rel=1e-3)


def _sample_while(plant: Plant, cmd: PlantCommand, until_s: float) -> list[PlantSample]:
    out = []
    while plant.time_s < until_s and not plant.stopped:
        s = PlantSample()
        plant.sample(s)
        out.append(s)
        plant.step(cmd)
    return out


def test_segment_change_at_the_right_distance() -> None:
    """Front wheels meet the change at distance = start, rear wheels a wheelbase later (within a sub-step)."""
    params = PlantParams()
    start = 5.0
    plant = Plant(params, parse_road(f"wet_jennite,dry_asphalt@{start}"), 20.0)
    samples = _sample_while(plant, PlantCommand(), 2.0)  # pass-through: conventional braking
    wb = params.vehicle.wheelbase_m
    for i, at in ((0, start), (1, start), (2, start + wb), (3, start + wb)):
        first = next(s for s in samples if s.surface_slip_peak[i] == DRY.slip_peak)
        before = samples[samples.index(first) - 1]
        assert before.surface_slip_peak[i] == JEN.slip_peak
        # the switch happens in the sub-step after the distance passes the boundary: within one period
        assert before.distance_m < at + 20.0 * 1e-3
        assert first.distance_m >= at


def test_locked_split_mu_forces_and_yaw_moment_by_hand() -> None:
    params = PlantParams()
    vp = params.vehicle
    plant = Plant(params, parse_road("dry_asphalt|wet_jennite"), 20.0)
    samples = _sample_while(plant, PlantCommand(), 1.0)  # 160 bar: every wheel locks
    s = samples[-1]
    assert all(w == 0.0 for w in s.true_wheel_speed_radps) and all(x == 1.0 for x in s.slip)
    mu_l, mu_r = DRY.curve.mu(1.0), JEN.curve.mu(1.0)
    v = s.speed_mps
    m, g, h, two_l = vp.mass_kg, vp.g_mps2, vp.h_cg_m, 2.0 * vp.wheelbase_m
    # S_f = S_r = mu_l + mu_r: no term in the denominator of eq. 13 with 16-17
    drag_n = 0.5 * vp.air_density_kgpm3 * vp.drag_coeff * vp.frontal_area_m2 * v * v
    ax = -g * (mu_l + mu_r) / 2.0 - drag_n / m
    fn_f = m * (g * vp.l_rear_m - ax * h) / two_l
    fn_r = m * (g * vp.l_front_m + ax * h) / two_l
    # the sample holds the last sub-step's loads (half a millisecond of speed earlier): 1e-4 relative
    assert s.normal_load_n[0] == pytest.approx(fn_f, rel=1e-4)
    assert s.normal_load_n[2] == pytest.approx(fn_r, rel=1e-4)
    for i, mu in enumerate((mu_l, mu_r, mu_l, mu_r)):
        assert s.tyre_force_n[i] == pytest.approx(mu * (fn_f if i < 2 else fn_r), rel=1e-4)
    yaw = 0.5 * vp.track_m * (mu_l - mu_r) * m * g / 2.0
    assert s.yaw_moment_nm == pytest.approx(yaw, rel=1e-9)
    assert yaw > 0.0  # the dry (left) side brakes harder: the car yaws to the left


def test_yaw_moment_sign_and_symmetry() -> None:
    vp = PlantParams().vehicle
    assert dynamics.yaw_moment(vp, 1000.0, 1000.0, 500.0, 500.0) == 0.0
    assert dynamics.yaw_moment(vp, 0.0, 1000.0, 0.0, 0.0) == pytest.approx(-0.5 * vp.track_m * 1000.0)


def test_uniform_profile_is_the_surface_bit_for_bit() -> None:
    a = run(RunConfig(DRY, 10.0, record=False))
    b = run(RunConfig(RoadProfile.uniform(DRY), 10.0, record=False))
    assert a.stop_distance_m == b.stop_distance_m and a.stop_time_s == b.stop_time_s


def test_offline_split_mu_reports_yaw_moment() -> None:
    r = run(RunConfig(parse_road("dry_asphalt|wet_jennite"), 10.0, controller=False))
    yaw = r.series["yaw_moment_nm"]
    assert r.peak_yaw_moment_nm == pytest.approx(float(max(abs(yaw))))
    assert r.peak_yaw_moment_nm > 1000.0
    assert r.summary()["road"] == "dry_asphalt|wet_jennite"
    uni = run(RunConfig(DRY, 10.0, controller=False))
    assert uni.peak_yaw_moment_nm == 0.0


def test_scenario_road_segments_and_relative_files(tmp_path: Path) -> None:
    (tmp_path / "mine.toml").write_text('name = "mine"\nslip_peak = 0.1\nmu_peak = 0.5\nmu_lock = 0.4\n')
    sc_file = tmp_path / "sc.toml"
    sc_file.write_text('[scenario]\nroad = "dry_asphalt,mine.toml@8|wet_jennite"\ninitial_speed_mps = 15.0\n')
    road = load_scenario(sc_file).road_profile()
    assert road.left[1].surface.name == "mine" and road.left[1].start_m == 8.0
    assert road.right == (Segment(0.0, JEN),)
    sc_file.write_text('[scenario]\nroad = "dry_asphalt,nowhere.toml@8"\n')
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(sc_file).road_profile()
    assert map_surface_names("a,b@2|c", str.upper) == "A,B@2|C"


def test_abs_sim_split_mu_and_bad_road(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o.json"
    rc = cli.main(["--road", "dry_asphalt|wet_jennite", "--speed", "6", "--no-plots", "--no-compare",
                   "--no-controller", "--out", str(tmp_path), "--json", str(out)])
    assert rc == 0
    run0 = json.loads(out.read_text())["runs"][0]
    assert run0["road"] == "dry_asphalt|wet_jennite" and run0["peak_yaw_moment_nm"] > 1000.0
    assert "peak yaw moment" in capsys.readouterr().out
    assert cli.main(["--road", "dry_asphalt,snow", "--out", str(tmp_path)]) == 2  # common.cli.run
    err = capsys.readouterr().err
    assert err.startswith("abs-sim: error: road 'dry_asphalt,snow': ") and "needs @START_M" in err
