"""Adaptive slip target: friction estimate and peak search on recorded stops, and paper mode's refusal.

The stops are recorded with the offline runner (realistic sensing: tone rings, noise, estimated speed)
on the default core backend; tests/test_core_backends.py checks that C and Python agree bit for bit.
Bounds (measured, docs/model.md, section 7 "Adaptive target"): the search dithers around the peak by design
(it must keep moving to see the slope), so it is judged on the median of its peak-slip estimate.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from controller.core.params import ControllerParams, Road
from controller.runtime import CalibrationRefusedError, EcuConfig
from plant_sim.road import parse_road
from sim import cli
from sim.offline import RunConfig, RunResult, run


def _stop(road: str, v0: float, sensing: str = "realistic") -> RunResult:
    return run(RunConfig(parse_road(road), v0, sensing=sensing, target_mode="adaptive"))


@pytest.fixture(scope="module")
def uniform_stops() -> dict[str, RunResult]:
    return {road: _stop(road, 20.0) for road in ("dry_asphalt", "wet_jennite", "snow")}


@pytest.mark.parametrize("road", ["dry_asphalt", "wet_jennite", "snow"])
def test_peak_slip_estimate_converges_on_a_uniform_road(uniform_stops: dict[str, RunResult],
                                                        road: str) -> None:
    """From 0.5 s after onset to 5 m/s the median peak-slip estimate of every wheel is within 15 % of the
    road's peak (0.2 / 0.05 / 0.06), from a start at 0.12."""
    s = uniform_stops[road].series
    win = (s["time_s"] >= 0.5) & (s["speed_mps"] > 5.0)
    est = np.median(s["peak_slip_estimate"][win], axis=0)
    true = s["surface_slip_peak"][win][0]
    assert np.all(np.abs(est / true - 1.0) <= 0.15), (est, true)


def test_friction_estimate_follows_the_true_friction(uniform_stops: dict[str, RunResult]) -> None:
    """mu_estimate (tyre-force observer over the normal load from the accelerometer) against the plant's
    mu = F_t/F_N: median absolute error below 0.02 once braking has built up (t >= 0.3 s, V > 5 m/s)."""
    for road, r in uniform_stops.items():
        s = r.series
        win = (s["time_s"] >= 0.3) & (s["speed_mps"] > 5.0)
        true_mu = s["tyre_force_n"][win] / np.asarray([_normal_loads(r)])[0][win]
        err = np.median(np.abs(s["mu_estimate"][win] - true_mu), axis=0)
        assert np.all(err < 0.02), (road, err)


def _normal_loads(r: RunResult) -> np.ndarray:
    """Normal load per wheel and period from the recorded deceleration (eqs. 16-17, the plant's formula)."""
    vp = r.config.plant.vehicle
    ax = r.series["ax_mps2"]
    k = vp.mass_kg / (2.0 * vp.wheelbase_m)
    front = k * (vp.g_mps2 * vp.l_rear_m - ax * vp.h_cg_m)
    rear = k * (vp.g_mps2 * vp.l_front_m + ax * vp.h_cg_m)
    return np.stack([front, front, rear, rear], axis=1)


def test_target_follows_a_surface_change_within_a_few_hundred_ms() -> None:
    """Wet jennite -> dry asphalt 18 m into a 25 m/s stop: 0.4 s after each wheel meets the change its
    median target over the next 0.6 s lies within 30 % of dry asphalt's 0.2 (it started at jennite's 0.05);
    the stop is shorter than with locked wheels."""
    r = _stop("wet_jennite,dry_asphalt@18", 25.0)
    s = r.series
    t = s["time_s"]
    for i in range(4):
        change = t[np.argmax(s["surface_slip_peak"][:, i] > 0.1)]
        before = (t > change - 0.3) & (t < change)
        assert np.median(s["target_slip"][before, i]) < 0.08
        after = (t >= change + 0.4) & (t < change + 1.0)
        assert abs(np.median(s["target_slip"][after, i]) / 0.2 - 1.0) <= 0.3
    locked = run(RunConfig(parse_road("wet_jennite,dry_asphalt@18"), 25.0, controller=False, record=False))
    assert r.stop_distance_m < locked.stop_distance_m


@pytest.mark.parametrize("first", ["wet_jennite", "snow"])
def test_search_turns_up_when_the_road_gets_grippier(first: str) -> None:
    """Low mu -> dry asphalt 20 m into a 25 m/s stop, the change met while the search moves down: from 0.3 s
    to 1 s after each wheel meets it, its median target is within 30 % of dry asphalt's 0.2 (without the
    upward restart of estimator.peak_search it stayed at 0.03-0.05 for 0.5 s), and the stop is within the
    issue's 5 % of the oracle (the paper controller told the true peak)."""
    road = parse_road(f"{first},dry_asphalt@20")
    r = _stop(f"{first},dry_asphalt@20", 25.0)
    s = r.series
    t = s["time_s"]
    for i in range(4):
        change = t[np.argmax(s["surface_slip_peak"][:, i] > 0.1)]
        after = (t >= change + 0.3) & (t < change + 1.0)
        assert abs(np.median(s["target_slip"][after, i]) / 0.2 - 1.0) <= 0.3, i
    oracle = run(RunConfig(road, 25.0, sensing="realistic", oracle=True, record=False))
    assert r.stop_distance_m <= 1.05 * oracle.stop_distance_m


def _searching_wheel(p: ControllerParams, target: float, direction: float, hold_ticks: int, mu: float):
    """A State whose wheel 0 is under ABS with the search at ``target``, moving ``direction``, ``hold_ticks``
    into its hold, the filtered friction estimate (and its best value) at ``mu``."""
    from controller.core.types import State

    s = State()
    s.abs_active[0] = 1
    s.target_slip[0] = target
    s.search_dir[0] = direction
    s.search_hold_ticks[0] = hold_ticks
    s.mu_filt[0] = s.mu_max[0] = s.mu_ref[0] = mu
    s.peak_slip[0] = target
    s.nominal_slip_scale[0] = p.road.target_slip / target
    s.nominal_mu_scale[0] = 1.0
    return s


def test_moving_the_nominal_curve_leaves_the_observers_tyre_torque_where_it_is() -> None:
    """estimator.peak_search, the end of the start's hold on dry asphalt: the nominal curve's level goes from
    the calibrated 1.0 to the lagging friction estimate (0.45); the wheel observer's tyre torque at the
    wheel's slip, R*mu_nom(lambda)*F_N + tau_hat, is what it was (the residual takes the difference). Before,
    the residual was held: a 47 % step of the torque estimate, a false slip rate of 20-40 1/s, and the front
    wheels released at slip 0.09 under their target (dry asphalt 10 m/s, realistic sensing: 1.08-1.12 x the
    oracle)."""
    from controller.core import estimator

    p = replace(ControllerParams(), target_mode="adaptive")
    s = _searching_wheel(p, 0.12, 1.0, p.derived.search_hold_ticks - 1, 0.45)
    slip, fn, r = 0.1, 5200.0, p.plant.wheel_radius_m
    s.torque_hat_nm[0] = 37.0
    before = r * estimator.nominal_mu(p, s, 0, slip) * fn + s.torque_hat_nm[0]
    estimator.peak_search(p, s, 0, slip, 0.45, 9.0, fn)
    assert s.nominal_mu_scale[0] == pytest.approx(0.45 / p.road.mu(p.road.target_slip))  # the curve moved
    after = r * estimator.nominal_mu(p, s, 0, slip) * fn + s.torque_hat_nm[0]
    assert after == pytest.approx(before, rel=1e-12)
    assert abs(s.torque_hat_nm[0] - 37.0) > 0.4 * r * fn * 0.45  # by the step the held residual made
    # an implausible slip (a wheel-speed fault) moves nothing into the residual
    s = _searching_wheel(p, 0.12, 1.0, p.derived.search_hold_ticks - 1, 0.45)
    estimator.peak_search(p, s, 0, float("nan"), 0.45, 9.0, fn)
    assert s.torque_hat_nm[0] == 0.0


def test_a_grippier_road_met_in_the_hold_after_a_reversal_restarts_the_search() -> None:
    """estimator.peak_search going down, 20 ms into the hold after a reversal at mu 0.33 (wet jennite -> dry
    asphalt: the change itself reverses the search, the estimate dips while the wheel spins up): the filtered
    estimate at 0.45, more than search_jump_ratio above the level at the reversal, turns the search up from
    search_initial_slip, as at the start of a stop. Before, the reference followed the estimate through the
    hold, the rise went unseen and the front wheels braked dry asphalt at a target of 0.03-0.05 for 0.25 s
    (wet jennite -> dry asphalt at 20 m: 1.036 x the oracle; 1.066 with the bumpless curve and the old test,
    1.046 before both)."""
    from controller.core import estimator

    p = replace(ControllerParams(), target_mode="adaptive")
    s = _searching_wheel(p, 0.045, -1.0, 20, 0.45)
    s.mu_ref[0] = 0.33
    target = estimator.peak_search(p, s, 0, 0.04, 0.45, 20.0, 5200.0)
    assert s.search_dir[0] == 1.0
    assert s.peak_slip[0] == p.search_initial_slip
    assert target == pytest.approx(p.search_initial_slip * (1.0 + p.derived.search_k))
    # a rise within the curves' own (below 12 % past the peak) keeps the search going down
    s = _searching_wheel(p, 0.045, -1.0, 20, 0.36)
    s.mu_ref[0] = 0.33
    assert estimator.peak_search(p, s, 0, 0.04, 0.36, 20.0, 5200.0) < 0.045
    assert s.search_dir[0] == -1.0


@pytest.mark.parametrize(("road", "v0", "seed"),
                         [("dry_asphalt", 10.0, 0), ("dry_asphalt,wet_jennite@8", 25.0, 0)])
def test_adaptive_stop_is_within_5_percent_of_the_oracle(road: str, v0: float, seed: int) -> None:
    """Issue 14's goal on two stops it missed before the bumpless nominal curve (estimator.peak_search):
    dry asphalt 10 m/s realistic s0 (1.082 x the oracle, now 1.030) and dry asphalt -> wet jennite at 8 m
    (1.070, now 1.024)."""
    road_cfg = parse_road(road)
    r = run(RunConfig(road_cfg, v0, sensing="realistic", seed=seed, target_mode="adaptive", record=False))
    oracle = run(RunConfig(road_cfg, v0, sensing="realistic", seed=seed, oracle=True, record=False))
    assert r.stop_distance_m <= 1.05 * oracle.stop_distance_m


@pytest.mark.parametrize(("road", "v0"), [("snow", 20.0), ("wet_asphalt,wet_jennite@8", 25.0)])
def test_lock_release_keeps_wheels_out_of_lock_at_walking_speed(road: str, v0: float) -> None:
    """Realistic sensing: no wheel stands still for more than the issue's 0.1 s above the hand-back speed
    (before the adaptive lock release: 0.42 s on snow and 0.33 s after the change to jennite, at 1.3-1.9 m/s,
    where the tone-ring slip lags the wheel by a tooth interval)."""
    from bench.adaptive import longest_lock_s

    assert longest_lock_s(_stop(road, v0)) <= 0.1


def test_lock_release_holds_the_pressure_from_the_first_tone_ring_edge() -> None:
    """controller.core.step.lock_release: while the reading of a locked wheel falls (no edge: the sensor's
    pitch/age bound) the release dumps with voltage_min_v; the first period it stops falling (an edge: the
    wheel turns again) the command becomes the voltage whose eq. 12 steady state is the measured pressure;
    the reading falling again resumes the dump, and a slip back under the threshold gives the sliding-mode
    voltage back (above lowspeed_max_speed_mps; below it: test_lowspeed_reapply_*)."""
    from controller.core.step import lock_release
    from controller.core.types import State

    p = replace(ControllerParams(), target_mode="adaptive")
    n = p.plant
    s = State()
    pb, p_mc, delta, smc_v = 60e5, 100e5, 2e5, 123.0
    fast = p.lowspeed_max_speed_mps + 1.0  # above the low-speed pressure mode
    hold = (pb - n.eta_b * p_mc - n.valve_offset_pa - delta) / n.valve_gain_pa_per_v
    # the tone-ring speed is a step, held until the next edge, then falls as pitch / age
    readings = [8.0, 8.0, 6.5, 5.6, 4.9, 4.9, 4.9, 4.4, 4.4]
    want = [p.voltage_min_v, p.voltage_min_v, p.voltage_min_v, p.voltage_min_v, p.voltage_min_v, hold, hold,
            p.voltage_min_v, hold]
    got = []
    for w in readings:
        got.append(lock_release(p, s, 0, 0.9, 0.12, w, pb, p_mc, delta, smc_v, fast))
        s.wss_prev_radps[0] = w  # as step() does after the wheel's command
    assert got == pytest.approx(want, rel=1e-12)
    assert n.valve_gain_pa_per_v * hold + n.eta_b * p_mc + n.valve_offset_pa + delta == pytest.approx(pb)
    below = 0.12 + p.release_slip_margin - 0.01  # slip estimate back under the release threshold
    assert lock_release(p, s, 0, below, 0.12, 4.4, pb, p_mc, delta, smc_v, fast) == smc_v
    assert s.release_hold[0] == 0


@pytest.mark.parametrize("road", ["dry_asphalt|wet_jennite", "wet_jennite,dry_asphalt@18"])
def test_the_oracle_is_told_each_wheels_true_peak_slip_at_every_instant(road: str) -> None:
    """bench.adaptive's oracle: every period, each wheel's target slip is the peak slip of the surface under
    that wheel (the plant's), left and right on split-mu, and each axle as it crosses a change; the stop is
    shorter than with locked wheels."""
    r = run(RunConfig(parse_road(road), 20.0, sensing="realistic", oracle=True))
    s = r.series
    assert np.array_equal(s["target_slip"], s["surface_slip_peak"])
    assert set(np.unique(s["target_slip"])) == {0.05, 0.2}
    locked = run(RunConfig(parse_road(road), 20.0, controller=False, record=False))
    assert r.stop_distance_m < locked.stop_distance_m


def test_rear_select_low_gives_both_rear_wheels_the_lower_command() -> None:
    """ControllerParams.rear_select_low on split-mu dry | jennite: while both rear wheels modulate they get
    the same command (the lower one: the high-mu rear brakes like the low-mu one), except the period or two
    after one of them comes back under ABS, when the slew limit starts them from different voltages (7 of
    3570 periods); off, they differ in nearly every period."""
    road = parse_road("dry_asphalt|wet_jennite")
    series = {}
    for on in (False, True):
        ecu = replace(RunConfig(road, 20.0, target_mode="adaptive").controller_params(), rear_select_low=on)
        series[on] = run(RunConfig(road, 20.0, sensing="realistic", ecu=ecu)).series
    for on, s in series.items():
        both = (s["modulate"][:, 2] > 0) & (s["modulate"][:, 3] > 0)
        assert both.sum() > 1000
        same = np.mean(s["voltage_cmd_v"][both, 2] == s["voltage_cmd_v"][both, 3])
        assert (same > 0.995) if on else (same < 0.01), same


def test_the_oracle_is_paper_mode() -> None:
    with pytest.raises(ValueError, match="oracle is paper mode"):
        run(RunConfig(parse_road("snow"), 10.0, target_mode="adaptive", oracle=True, record=False))


def test_lowspeed_reapply_goes_to_a_share_of_the_lock_pressure_and_ramps() -> None:
    """controller.core.step.lock_release below lowspeed_max_speed_mps: the pressure measured when a release
    begins is kept as the lock pressure; once the slip estimate is back under the release threshold the wheel
    is re-applied by pressure (a loop towards lowspeed_reapply_ratio x that pressure, rising by
    lowspeed_ramp_per_s x it per second); the sliding-mode voltage may lower the command only with the slip
    at or above target and never below lowspeed_floor_ratio x the lock pressure; the next release takes a new
    lock pressure; above the low-speed range a release ends in the sliding-mode voltage as before."""
    from controller.core.step import lock_release, pressure_voltage
    from controller.core.types import State

    p = replace(ControllerParams(), target_mode="adaptive")
    s = State()
    p_mc, delta, tgt = 100e5, 1e5, 0.12
    slow = p.lowspeed_max_speed_mps - 1.0
    over = tgt + p.release_slip_margin + 0.1

    def command(slip: float, pb: float, smc_v: float, speed: float = slow, w: float = 5.0) -> float:
        v = lock_release(p, s, 0, slip, tgt, w, pb, p_mc, delta, smc_v, speed)
        s.wss_prev_radps[0] = w
        return v

    def loop_v(cmd_pa: float, pb: float) -> float:  # the pressure loop's voltage towards cmd_pa
        return pressure_voltage(p, pb + p.lowspeed_pressure_gain * (cmd_pa - pb), p_mc, delta)

    assert command(over, 140e5, 200.0) == p.voltage_min_v  # the release begins at 140 bar
    assert command(over, 90e5, 200.0) == p.voltage_min_v
    assert s.lock_pressure_pa[0] == 140e5
    # back under the threshold, below target: the loop towards 0.9 x 140 bar, whatever the sliding mode says
    apply_pa = p.lowspeed_reapply_ratio * 140e5
    assert command(0.05, 50e5, 350.0) == pytest.approx(loop_v(apply_pa, 50e5), rel=1e-12)
    assert command(0.05, 50e5, -350.0) == pytest.approx(loop_v(apply_pa + p.period_s * p.lowspeed_ramp_per_s
                                                               * 140e5, 50e5), rel=1e-12)
    ramped = s.apply_pressure_pa[0]
    # at or above target the sliding-mode voltage may lower the command, down to the floor
    assert command(tgt + 0.05, 50e5, 10.0) == 10.0
    floor_v = loop_v(p.lowspeed_floor_ratio * 140e5, 50e5)
    assert command(tgt + 0.05, 50e5, -350.0) == pytest.approx(floor_v, rel=1e-12)
    assert -350.0 < floor_v < 10.0
    assert s.apply_pressure_pa[0] == pytest.approx(ramped + 2 * p.period_s * p.lowspeed_ramp_per_s * 140e5)
    # a new incipient lock: released again, and its pressure is the new lock pressure
    assert command(over, 130e5, 200.0) == p.voltage_min_v
    assert s.apply_pressure_pa[0] == 0.0 and s.lock_pressure_pa[0] == 130e5
    # above the low-speed range the release ends in the sliding-mode voltage
    assert command(0.05, 60e5, 123.0, speed=p.lowspeed_max_speed_mps + 1.0) == 123.0
    assert s.apply_pressure_pa[0] == 0.0


def test_lowspeed_entry_enters_the_pressure_mode_when_the_first_apply_reaches_the_target() -> None:
    """controller.core.step.lock_release, first apply of a stop below lowspeed_max_speed_mps: under target the
    sliding-mode apply goes on; the first period the slip estimate reaches its target the measured pressure
    becomes the lock pressure and the command the pressure loop towards lowspeed_entry_ratio x it (then the
    ramp), whatever the sliding-mode voltage (+350 V here, which drove dry-asphalt wheels on to 145 bar and a
    lock); only once per stop, not after the wheel was active above the low-speed range, and step() forgets
    it when the wheel leaves ABS."""
    from controller.core.step import lock_release, pressure_voltage, step
    from controller.core.types import Inputs, Outputs, State

    p = replace(ControllerParams(), target_mode="adaptive")
    p_mc, delta, tgt = 160e5, 1e5, 0.12
    slow, fast = p.lowspeed_max_speed_mps - 1.0, p.lowspeed_max_speed_mps + 1.0

    def loop_v(cmd_pa: float, pb: float) -> float:
        return pressure_voltage(p, pb + p.lowspeed_pressure_gain * (cmd_pa - pb), p_mc, delta)

    s = State()
    assert lock_release(p, s, 0, 0.05, tgt, 9.0, 100e5, p_mc, delta, 350.0, slow) == 350.0  # under target
    assert s.apply_pressure_pa[0] == 0.0 and s.lowspeed_entered[0] == 0
    entry_v = lock_release(p, s, 0, tgt, tgt, 9.0, 130e5, p_mc, delta, 350.0, slow)
    assert entry_v == pytest.approx(loop_v(p.lowspeed_entry_ratio * 130e5, 130e5), rel=1e-12)
    assert entry_v < pressure_voltage(p, 130e5, p_mc, delta)  # lowered towards the entry pressure, not raised
    assert s.lock_pressure_pa[0] == 130e5 and s.lowspeed_entered[0] == 1
    assert s.apply_pressure_pa[0] == pytest.approx(p.lowspeed_entry_ratio * 130e5)
    lock_release(p, s, 0, 0.05, tgt, 9.0, 125e5, p_mc, delta, 350.0, slow)  # then the ramp, as after release
    ramped = (p.lowspeed_entry_ratio + p.period_s * p.lowspeed_ramp_per_s) * 130e5
    assert s.apply_pressure_pa[0] == pytest.approx(ramped, rel=1e-12)
    # a wheel active above the low-speed range first: no entry in this stop (its level was found at speed)
    s = State()
    assert lock_release(p, s, 0, 0.05, tgt, 9.0, 100e5, p_mc, delta, 350.0, fast) == 350.0
    assert lock_release(p, s, 0, tgt, tgt, 9.0, 130e5, p_mc, delta, 350.0, slow) == 350.0
    assert s.apply_pressure_pa[0] == 0.0
    # step(): a wheel out of ABS (not armed) starts the next stop without the entry taken
    s, inp, out = State(), Inputs(), Outputs()
    s.lowspeed_entered[0] = 1
    step(p, s, inp, out)
    assert s.lowspeed_entered[0] == 0


def test_lowspeed_under_target_holds_at_least_the_measured_pressure() -> None:
    """Below lowspeed_max_speed_mps and before any release, a slip estimate under target never lowers the
    pressure (the sliding-mode voltage is raised to the hold voltage); at or above target, or above the
    low-speed range, the sliding-mode voltage is kept."""
    from controller.core.step import lock_release, pressure_voltage
    from controller.core.types import State

    p = replace(ControllerParams(), target_mode="adaptive")
    s = State()
    hold = pressure_voltage(p, 120e5, 100e5, 0.0)
    slow, fast = p.lowspeed_max_speed_mps - 1.0, p.lowspeed_max_speed_mps + 1.0
    assert lock_release(p, s, 0, 0.05, 0.12, 5.0, 120e5, 100e5, 0.0, -300.0, slow) == hold
    assert hold < 340.0
    assert lock_release(p, s, 0, 0.05, 0.12, 5.0, 120e5, 100e5, 0.0, 340.0, slow) == 340.0
    assert lock_release(p, s, 0, 0.15, 0.12, 5.0, 120e5, 100e5, 0.0, -300.0, slow) == -300.0
    assert lock_release(p, s, 0, 0.05, 0.12, 5.0, 120e5, 100e5, 0.0, -300.0, fast) == -300.0


def test_adaptive_mode_arms_below_the_paper_arming_speed() -> None:
    """Adaptive mode arms on a braking edge above adaptive_on_speed_mps (2.5 m/s), paper mode above
    abs_on_speed_mps (3 m/s, the paper's law unchanged): from 2.8 m/s on wet jennite (realistic sensing)
    paper mode brakes with locked wheels, adaptive mode modulates, keeps every wheel turning (no lock beyond
    0.1 s above 1 m/s) and stops shorter than locked wheels."""
    from bench.adaptive import longest_lock_s

    p = ControllerParams()
    assert p.abs_off_speed_mps < p.adaptive_on_speed_mps < 2.8 < p.abs_on_speed_mps
    road = parse_road("wet_jennite")
    locked = run(RunConfig(road, 2.8, controller=False, record=False))
    paper = run(RunConfig(road, 2.8, sensing="realistic", target_mode="paper"))
    adaptive = run(RunConfig(road, 2.8, sensing="realistic", target_mode="adaptive"))
    assert not paper.series["modulate"].any()
    assert paper.stop_distance_m == pytest.approx(locked.stop_distance_m, rel=1e-6)
    assert adaptive.series["modulate"].any()
    assert longest_lock_s(adaptive) <= 0.1
    assert adaptive.stop_distance_m < locked.stop_distance_m
    with pytest.raises(ValueError, match="adaptive_on_speed_mps"):
        ControllerParams(adaptive_on_speed_mps=0.9)


@pytest.mark.parametrize(("road", "v0", "sensing"), [
    ("dry_asphalt", 3.5, "ideal"), ("dry_asphalt", 5.0, "ideal"), ("wet_jennite", 4.0, "ideal"),
    ("dry_asphalt", 6.0, "realistic"), ("wet_jennite", 5.0, "realistic"), ("snow", 4.0, "realistic"),
    ("wet_jennite", 3.0, "ideal"), ("wet_jennite", 3.0, "realistic"), ("snow", 3.0, "realistic"),
    ("wet_jennite", 3.5, "realistic"), ("dry_asphalt", 3.0, "ideal"),
    # high mu with realistic sensing: met since the slip there is that of the wheel speed of now
    # (estimator.tone_ring_now; before, 1.01-1.15 x locked: every lock seen a tooth interval late)
    ("dry_asphalt", 4.0, "realistic"), ("wet_asphalt", 3.5, "realistic"), ("dry_asphalt", 3.0, "realistic"),
    ("dry_asphalt", 3.5, "realistic"),
])
def test_a_low_speed_start_is_not_longer_than_locked_wheels_nor_locks_beyond_0_1_s(road: str, v0: float,
                                                                                   sensing: str) -> None:
    """Issue 14's low-speed goals on representative starts from 3-6 m/s: no longer than locked wheels, no
    wheel standing still longer than 0.1 s above the hand-back speed (1 m/s)."""
    from bench.adaptive import longest_lock_s

    r = _stop(road, v0, sensing)
    locked = run(RunConfig(parse_road(road), v0, controller=False, record=False))
    assert r.stop_distance_m <= locked.stop_distance_m, (r.stop_distance_m, locked.stop_distance_m)
    assert longest_lock_s(r) <= 0.1


def test_paper_mode_refuses_a_custom_road_over_can() -> None:
    cfg = EcuConfig(target_mode="paper")
    with pytest.raises(CalibrationRefusedError, match=r"custom road.*--target adaptive"):
        cfg.params_for(int(Road.CUSTOM), 0)
    # a calibrated road, or a road pinned on the ECU's command line, is what paper mode runs with
    assert cfg.params_for(int(Road.WET_JENNITE), 0).road.target_slip == 0.05
    pinned = EcuConfig(road=Road.WET_ASPHALT, target_mode="paper")
    assert pinned.params_for(int(Road.CUSTOM), 0).road.target_slip == 0.1
    # adaptive mode needs no road
    assert EcuConfig().params_for(int(Road.CUSTOM), 0).target_mode == "adaptive"


def test_abs_sim_paper_mode_on_a_custom_road_is_refused_on_the_bus(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = cli.main(["--bus", "virtual", "--target", "paper", "--road", "snow", "--speed", "5", "--no-plots",
                   "--out", str(tmp_path)])
    assert rc == 2
    assert "paper target mode needs one of the calibrated roads" in capsys.readouterr().err


def test_target_mode_is_validated() -> None:
    with pytest.raises(ValueError, match="target_mode"):
        ControllerParams(target_mode="guess")
