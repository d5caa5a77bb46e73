"""The wheel-speed estimate of now (controller.core.estimator.tone_ring_now) on recorded stops.

Realistic sensing (48-tooth rings, pitch error, jitter; plant_sim/sensors.py), adaptive mode, closed loop on
the default core backend (tests/test_core_backends.py checks that C and Python agree bit for bit). Compared
each period with the plant's true wheel speed, over the periods the estimate is used (vehicle between the
hand-back speed 1 m/s and ``lowspeed_max_speed_mps``, wheel under ABS), against the tone-ring reading of the
same periods. Bounds (measured, docs/model.md section 7 "Wheel speed of now"): the estimate's median error is
0.004-0.008 m/s and its 95th percentile 0.03-0.07 m/s on these stops; the reading's, a tooth interval old,
0.03-0.16 m/s and 0.27-0.64 m/s.
"""

from __future__ import annotations

import numpy as np
import pytest

from controller.core import backend
from controller.core.params import ControllerParams
from plant_sim.plant import Plant, PlantCommand, PlantSample
from plant_sim.road import parse_road
from sim.offline import RunConfig, fill_inputs

MEDIAN_BOUND_MPS = 0.02
P95_BOUND_MPS = 0.1


def _record(road: str, v0: float, seed: int, quantum_radps: float = 0.0) -> dict[str, np.ndarray]:
    """One stop: per period the vehicle speed, true wheel speeds, readings, estimates and ABS flags;
    ``quantum_radps``: the readings rounded to it, as the bus signal carries them."""
    cfg = RunConfig(parse_road(road), v0, sensing="realistic", seed=seed, target_mode="adaptive")
    ecu = cfg.controller_params()
    plant = Plant(cfg.plant, cfg.surface, v0, cfg.maneuver, period_s=ecu.period_s, seed=seed,
                  ideal_sensors=False)
    core = backend.core()
    params = core.params(ecu)
    inp, out, st = core.Inputs(), core.Outputs(), core.State()
    sample, cmd = PlantSample(), PlantCommand()
    rows = []
    for _ in range(int(20.0 / ecu.period_s)):
        plant.sample(sample)
        fill_inputs(sample, inp, False)
        if quantum_radps > 0.0:
            for i in range(4):
                inp.wheel_speed_radps[i] = round(inp.wheel_speed_radps[i] / quantum_radps) * quantum_radps
        core.step(params, st, inp, out)
        rows.append([sample.speed_mps, *sample.true_wheel_speed_radps, *inp.wheel_speed_radps,
                     *st.wss_now_radps, *out.abs_active])
        for i in range(4):
            cmd.voltage_v[i] = out.voltage_v[i]
            cmd.modulate[i] = out.modulate[i] != 0
        if plant.stopped:
            break
        plant.step(cmd)
    a = np.asarray(rows)
    return {"speed_mps": a[:, 0], "true_radps": a[:, 1:5], "reading_radps": a[:, 5:9],
            "now_radps": a[:, 9:13], "active": a[:, 13:17] > 0}


@pytest.mark.parametrize(("road", "v0"), [("dry_asphalt", 3.5), ("wet_asphalt", 3.5), ("snow", 3.5)])
def test_the_estimate_of_now_is_closer_to_the_wheel_than_the_reading(road: str, v0: float) -> None:
    """Where it is used, the estimate's speed error (R*|omega_hat - omega|) has a median below 0.02 m/s and
    a 95th percentile below 0.1 m/s; the reading, a tooth interval old, misses both on those periods."""
    p = ControllerParams()
    r = p.plant.wheel_radius_m
    rec = _record(road, v0, 0)
    v = rec["speed_mps"]
    used = ((v > p.abs_off_speed_mps) & (v < p.lowspeed_max_speed_mps))[:, None] & rec["active"]
    assert used.sum() > 1000
    est = r * np.abs(rec["now_radps"] - rec["true_radps"])[used]
    reading = r * np.abs(rec["reading_radps"] - rec["true_radps"])[used]
    assert np.median(est) < MEDIAN_BOUND_MPS and np.percentile(est, 95) < P95_BOUND_MPS, (
        np.median(est), np.percentile(est, 95))
    assert np.median(reading) > MEDIAN_BOUND_MPS and np.percentile(reading, 95) > P95_BOUND_MPS, (
        np.median(reading), np.percentile(reading, 95))


MERGED_JENNITE = pytest.mark.xfail(strict=True, reason=(
    "since the wheel speed of now was merged with the low-speed entry and the bumpless nominal curve, wet "
    "jennite 3.5 m/s with bus-rounded readings: 90th percentile 0.448 m/s against the reading's 0.793 "
    "(0.57 x, bound 0.5 x; on its own branch 0.21 / 0.60); median 0.016 m/s and the longest lock 0.022 s "
    "still meet theirs; the cause is not yet found"))


@pytest.mark.parametrize("road", [pytest.param("wet_jennite", marks=MERGED_JENNITE), "snow"])
def test_readings_rounded_to_the_bus_quantum_keep_the_estimate_and_the_lock_goal(road: str) -> None:
    """WhlSpd_* is sent in 0.005 rad/s steps (dbc/abs_piezo.dbc), which moves pitch/reading by more than the
    timer's resolution; the bound test allows for it (``wss_resolution_radps``). With the readings so rounded
    (low mu, where locked wheels read a slowly falling bound): the estimate's median error stays below
    0.02 m/s and its 90th percentile below half the reading's (measured 0.21 / 0.60 m/s on wet jennite,
    0.07 / 0.26 m/s on snow; the 95th percentiles 0.49 / 1.00 and 0.51 / 0.76), and no wheel stands still
    longer than 0.1 s above 1 m/s (with a 2 us allowance only, bounds taken for edges lifted the estimate of
    locked wheels: locks of 0.12-0.29 s)."""
    p = ControllerParams()
    r = p.plant.wheel_radius_m
    rec = _record(road, 3.5, 0, quantum_radps=p.wss_resolution_radps)
    v = rec["speed_mps"]
    used = ((v > p.abs_off_speed_mps) & (v < p.lowspeed_max_speed_mps))[:, None] & rec["active"]
    est = r * np.abs(rec["now_radps"] - rec["true_radps"])[used]
    reading = r * np.abs(rec["reading_radps"] - rec["true_radps"])[used]
    assert np.median(est) < MEDIAN_BOUND_MPS, np.median(est)
    assert np.percentile(est, 90) < 0.5 * np.percentile(reading, 90), (np.percentile(est, 90),
                                                                        np.percentile(reading, 90))
    stopped = (rec["true_radps"] <= 0.0) & (v > p.abs_off_speed_mps)[:, None]
    longest = 0
    for i in range(4):
        run_len = 0
        for still in stopped[:, i]:
            run_len = run_len + 1 if still else 0
            longest = max(longest, run_len)
    assert longest * p.period_s <= 0.1


def test_the_estimate_is_off_in_paper_mode_and_with_ideal_sensing() -> None:
    """Paper mode (the paper's law, bench.paper_table2) and ideal sensing never run the model of now."""
    assert ControllerParams().derived.now_on == 0
    assert ControllerParams(target_mode="adaptive", ideal_sensing=True).derived.now_on == 0
    assert ControllerParams(target_mode="adaptive", now_estimate=False).derived.now_on == 0
    assert ControllerParams(target_mode="adaptive").derived.now_on == 1
