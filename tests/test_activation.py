"""ABS activation, hand-back and the under-braking watchdog at their thresholds, from both sides.

Core-level tests run once per built core backend (the ``core`` fixture of tests/conftest.py: the Python
reference and the board's C; the panda pattern: one set of tests, both backends). The speed is
set exactly through the ideal-sensing truth input (``ideal_sensing=True``: the reference speed is the truth).
Thresholds (docs/model.md section 7, ``ControllerParams``): ABS arms on the braking edge above
``abs_on_speed_mps`` (3 m/s), hands back below ``abs_off_speed_mps`` (1 m/s) or on brake release; a wheel held
below a quarter of the target slip with its pressure below the driver's share ``eta_B p_mc`` for more than
``underbrake_timeout_s`` (0.25 s) is handed back to conventional braking, and resumes when it slips again.
The closed-loop tests start from low speeds around the activation threshold.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from controller.core import backend
from controller.core.params import ControllerParams
from plant_sim.tyre import get_surface
from sim.offline import RunConfig, run

P = replace(ControllerParams(), ideal_sensing=True)
R = P.plant.wheel_radius_m
ABS_ON, ABS_OFF = 3.0, 1.0  # m/s, docs/model.md section 7
UNDERBRAKE_S = 0.25
EPS = 0.01  # m/s either side of a speed threshold


class Core:
    """Core state and inputs of a braking car at a set speed (slip ``slip``, pressure ``pressure_pa``)."""

    def __init__(self, core: backend.Core, p: ControllerParams = P) -> None:
        self.step = core.step
        self.p, self.s, self.inp, self.out = core.params(p), core.State(), core.Inputs(), core.Outputs()
        for i in range(4):
            self.inp.wheel_speed_valid[i] = 1
            self.inp.pressure_valid[i] = 1
        self.inp.accel_valid = 1
        self.inp.master_valid = 1
        self.inp.truth_valid = 1

    def tick(self, speed_mps: float, pedal: bool = True, slip: float = 0.1, pressure_pa: float = 80e5,
             master_pa: float = 100e5, n: int = 1) -> None:
        inp = self.inp
        inp.true_speed_mps = speed_mps
        inp.pedal_pressed = 1 if pedal else 0
        inp.master_pressure_pa = master_pa if pedal else 0.0
        inp.accel_mps2 = -8.0 if pedal else 0.0
        for i in range(4):
            inp.wheel_speed_radps[i] = speed_mps * (1.0 - slip) / R
            inp.brake_pressure_pa[i] = pressure_pa
        for _ in range(n):
            self.step(self.p, self.s, inp, self.out)

    def modulating(self) -> list[int]:
        return [int(self.out.modulate[i]) for i in range(4)]


def test_the_thresholds_are_the_documented_ones() -> None:
    assert (P.abs_on_speed_mps, P.abs_off_speed_mps) == (ABS_ON, ABS_OFF)
    assert P.underbrake_timeout_s == UNDERBRAKE_S
    assert P.underbrake_slip_ratio == 0.25


@pytest.mark.parametrize(("v0", "armed"), [(ABS_ON - EPS, False), (ABS_ON + EPS, True)])
def test_abs_arms_only_when_braking_starts_above_abs_on_speed(core: backend.Core, v0: float,
                                                             armed: bool) -> None:
    c = Core(core)
    c.tick(v0, pedal=False, slip=0.0, n=20)  # rolling
    assert c.modulating() == [0, 0, 0, 0]
    c.tick(v0)  # the braking edge
    assert c.modulating() == ([1, 1, 1, 1] if armed else [0, 0, 0, 0])
    c.tick(v0, n=50)
    assert c.modulating() == ([1, 1, 1, 1] if armed else [0, 0, 0, 0])


def test_braking_that_started_below_abs_on_does_not_arm_later(core: backend.Core) -> None:
    """Only the braking edge arms: a car braking at 2.99 m/s that is pushed above 3 m/s stays conventional."""
    c = Core(core)
    c.tick(ABS_ON - EPS, pedal=False, slip=0.0, n=20)
    c.tick(ABS_ON - EPS, n=5)
    c.tick(ABS_ON + 1.0, n=20)
    assert c.modulating() == [0, 0, 0, 0]
    c.tick(ABS_ON + 1.0, pedal=False, slip=0.0)  # release and brake again above the threshold: arms
    c.tick(ABS_ON + 1.0)
    assert c.modulating() == [1, 1, 1, 1]


@pytest.mark.parametrize(("v_end", "armed"), [(ABS_OFF + EPS, True), (ABS_OFF - EPS, False)])
def test_abs_hands_back_below_abs_off_speed(core: backend.Core, v_end: float, armed: bool) -> None:
    c = Core(core)
    c.tick(5.0, pedal=False, slip=0.0, n=20)
    c.tick(5.0, n=10)
    assert c.modulating() == [1, 1, 1, 1]
    for k in range(40):  # decelerate to v_end
        c.tick(5.0 + (v_end - 5.0) * (k + 1) / 40)
    assert c.modulating() == ([1, 1, 1, 1] if armed else [0, 0, 0, 0])
    c.tick(ABS_OFF + 0.5, n=5)  # hysteresis: once handed back, faster again does not re-arm
    assert c.modulating() == ([1, 1, 1, 1] if armed else [0, 0, 0, 0])


def test_releasing_the_brake_hands_back_at_once(core: backend.Core) -> None:
    c = Core(core)
    c.tick(10.0, pedal=False, slip=0.0, n=20)
    c.tick(10.0, n=10)
    assert c.modulating() == [1, 1, 1, 1]
    c.tick(10.0, pedal=False, slip=0.0)
    assert c.modulating() == [0, 0, 0, 0]


def _underbraked(c: Core, n: int, pressure_pa: float = 20e5) -> None:
    """Slip 0 (< 0.25 x target) and pressure 20 bar (< eta_B x 100 bar = 50 bar): under-braked."""
    c.tick(10.0, slip=0.0, pressure_pa=pressure_pa, n=n)


def _armed_core(core: backend.Core) -> Core:
    c = Core(core)
    c.tick(10.0, pedal=False, slip=0.0, n=20)
    c.tick(10.0, slip=0.1, n=10)  # armed, wheels slipping: no under-braking yet
    assert c.modulating() == [1, 1, 1, 1]
    return c


def test_underbrake_watchdog_hands_a_wheel_back_after_0_25_s(core: backend.Core) -> None:
    c = _armed_core(core)
    _underbraked(c, round(UNDERBRAKE_S / P.period_s) - 2)  # 0.248 s
    assert c.modulating() == [1, 1, 1, 1]
    _underbraked(c, 4)  # 0.252 s
    assert c.modulating() == [0, 0, 0, 0]
    assert [c.s.handed_back[i] for i in range(4)] == [1, 1, 1, 1]


def test_underbrake_timer_restarts_when_the_condition_breaks(core: backend.Core) -> None:
    c = _armed_core(core)
    _underbraked(c, 200)
    c.tick(10.0, slip=0.0, pressure_pa=60e5)  # one period above the driver's share (50 bar)
    _underbraked(c, 200)
    assert c.modulating() == [1, 1, 1, 1]


def test_no_hand_back_while_the_pressure_is_above_the_drivers_share(core: backend.Core) -> None:
    c = _armed_core(core)
    _underbraked(c, 600, pressure_pa=55e5)  # 55 bar > 50 bar: the valve is not holding the brake off
    assert c.modulating() == [1, 1, 1, 1]


def test_a_handed_back_wheel_resumes_abs_when_it_slips_beyond_target(core: backend.Core) -> None:
    c = _armed_core(core)
    _underbraked(c, 260)
    assert c.modulating() == [0, 0, 0, 0]
    target = P.road.target_slip
    c.tick(10.0, slip=target - 0.02, n=5)  # below target: stays conventional
    assert c.modulating() == [0, 0, 0, 0]
    c.tick(10.0, slip=target + 0.05)
    assert c.modulating() == [1, 1, 1, 1]


# ---------------------------------------------------------------------------------- closed loop, low speeds
@pytest.mark.parametrize("road", ["dry_asphalt", "wet_jennite"])
def test_a_stop_starting_just_below_abs_on_speed_is_conventional(road: str) -> None:
    s = get_surface(road)
    ctl = run(RunConfig(s, ABS_ON - 0.05))
    unc = run(RunConfig(s, ABS_ON - 0.05, controller=False, record=False))
    assert ctl.stopped and not ctl.series["modulate"].any() and ctl.peak_voltage_v == 0.0
    assert ctl.stop_distance_m == pytest.approx(unc.stop_distance_m, rel=1e-9)


@pytest.mark.parametrize("road", ["dry_asphalt", "wet_jennite"])
@pytest.mark.parametrize("v0", [ABS_ON + 0.05, 4.0, 5.0])
def test_a_stop_starting_just_above_abs_on_speed_uses_abs_and_hands_back(road: str, v0: float) -> None:
    s = get_surface(road)
    ctl = run(RunConfig(s, v0))
    unc = run(RunConfig(s, v0, controller=False, record=False))
    mod = ctl.series["modulate"].any(axis=1)
    assert ctl.stopped and mod.any()
    v = ctl.series["speed_mps"]
    assert v[mod].min() >= ABS_OFF - 0.05  # handed back at abs_off (the estimate, not the truth, decides)
    assert not mod[v < ABS_OFF - 0.05].any()
    assert ctl.stop_distance_m <= unc.stop_distance_m * (1.0 + 1e-6)  # ABS never costs distance
    assert ctl.peak_voltage_v <= 350.0
