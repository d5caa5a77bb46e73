"""Sliding-mode law: discrete-time stability, limit to eq. 32, reaching and robustness conditions."""

from __future__ import annotations

import math
from array import array
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controller.core import smc
from controller.core.backend import Core
from controller.core.params import ControllerParams, Road

P = ControllerParams().for_road(Road.DRY_ASPHALT)


def _closed_loop_matrix(p: ControllerParams) -> np.ndarray:
    """One-period map of (e1, e2) under the law, on the nominal model d(e2)/dt = f + g*V (ZOH).

    Built column by column from the real ``smc_voltage`` inside the boundary layer (linear there).
    """
    t, g, f = p.period_s, 2.5, 0.0
    cols = []
    for e1, e2, scale in ((1e-4, 0.0, 1e-4), (0.0, 1e-3, 1e-3)):
        s = smc.surface(p, p.road.target_slip + e1, e2)
        u = f + g * smc.smc_voltage(p, s, e2, f, g, p.boundary_layer_per_s)
        cols.append([(e1 + t * e2 + 0.5 * t * t * u) / scale, (e2 + t * u) / scale])
    return np.array(cols).T


def test_paper_law_applied_at_1khz_is_unstable_and_the_discrete_realisation_is_not() -> None:
    naive = _closed_loop_matrix(replace(P, discrete_reaching=False))
    assert max(abs(np.linalg.eigvals(naive))) > 2.0  # eigenvalue near -7.8: chatter on the limits
    for alpha in (0.5, 1.0, 2.0):
        ours = _closed_loop_matrix(replace(P, reaching_delay_factor=alpha))
        assert max(abs(np.linalg.eigvals(ours))) < 0.95, alpha


def _delayed_loop_radius(p: ControllerParams, delay: int) -> float:
    """Spectral radius of the nominal loop when the command reaches the valve ``delay`` periods late."""
    a = _closed_loop_matrix(p)
    t = p.period_s
    b = np.array([t * t / 2, t])
    # the law is linear inside the boundary layer: u = -k . (e1, e2); recover k from the one-period map
    k = -(a[1] - np.array([0.0, 1.0])) / t
    n = 2 + delay
    m = np.zeros((n, n))
    m[:2, :2] = [[1.0, t], [0.0, 1.0]]
    m[:2, 2] = b  # the oldest command in flight acts now
    m[2 : n - 1, 3:n] = np.eye(delay - 1)
    m[n - 1, :2] = -k  # the command computed now enters the queue
    return float(max(abs(np.linalg.eigvals(m))))


@pytest.mark.parametrize("delay", [1, 2])
def test_default_realisation_tolerates_transport_delay(delay: int) -> None:
    """CAN and the driver board delay the command by 1-2 ms in real time: the Euler-consistent
    variant (alpha = 0.5) goes unstable with one period of delay, the default (alpha = 2) does not
    (3 periods: spectral radius 1.05, a slow limit cycle; see docs/model.md)."""
    assert _delayed_loop_radius(P, delay) < 1.0
    if delay == 1:
        assert _delayed_loop_radius(replace(P, reaching_delay_factor=0.5), delay) > 1.0


def test_discrete_realisation_tends_to_eq_32_as_the_period_shrinks() -> None:
    s, lam_dot, f, g, phi = 37.0, 0.4, -120.0, 2.5, 100.0
    cont = (-f - P.c_lambda_per_s * lam_dot - P.k_lambda_per_s2 * smc.sat(s / phi)) / g
    for period in (1e-5, 1e-7, 1e-9):
        disc = smc.smc_voltage(replace(P, period_s=period), s, lam_dot, f, g, phi)
        # the feedback is divided by 1 + alpha*C*T, so the deviation vanishes linearly with T
        assert disc == pytest.approx(cont, rel=2.0 * P.reaching_delay_factor * P.c_lambda_per_s * period)


def _nominal_step(p: ControllerParams, e1: float, e2: float, speed: float) -> tuple[float, float, float]:
    """One period of the nominal model d(e2)/dt = f + g*V under the law (exact for a held V)."""
    lam = p.road.target_slip + e1
    fn, pres, pmc, ax = 4500.0, 60e5, 160e5, -8.0
    f = smc.drift_term(p, speed, ax, lam, e2, fn, pres, pmc)
    g = smc.control_gain(p, speed)
    s0 = smc.surface(p, lam, e2)
    u = f + g * smc.smc_voltage(p, s0, e2, f, g, p.boundary_layer_per_s)
    t = p.period_s
    return e1 + t * e2 + 0.5 * t * t * u, e2 + t * u, s0


@settings(max_examples=200, deadline=None)
@given(st.floats(-0.3, 0.8), st.floats(-20.0, 20.0), st.floats(3.0, 40.0))
def test_euler_consistent_variant_meets_the_reaching_law_every_period(
    e1: float, e2: float, speed: float
) -> None:
    """alpha = 0.5: s[k+1] - s[k] = -T*K*sat(s/Phi) exactly, i.e. s*ds/dt < 0 (eq. 27) per period."""
    p = replace(P, reaching_delay_factor=0.5)
    e1n, e2n, s0 = _nominal_step(p, e1, e2, speed)
    s1 = p.c_lambda_per_s * e1n + e2n
    expected = s0 - p.period_s * p.k_lambda_per_s2 * smc.sat(s0 / p.boundary_layer_per_s)
    assert s1 == pytest.approx(expected, rel=1e-9, abs=1e-9)
    if abs(s0) > p.boundary_layer_per_s:
        assert s0 * (s1 - s0) < 0.0


@settings(max_examples=100, deadline=None)
@given(st.floats(-0.3, 0.8), st.floats(-20.0, 20.0), st.floats(3.0, 40.0))
def test_default_law_reaches_the_boundary_layer_and_converges(e1: float, e2: float, speed: float) -> None:
    """alpha = 2 (default, delay-tolerant): from any start the nominal loop ends inside |s| <= Phi for
    good and drives the slip error to zero (ultimate boundedness; unlike alpha = 0.5 the layer is not
    invariant for every start: a large slip rate can carry s out once before it settles)."""
    p = P
    s_init = abs(p.c_lambda_per_s * e1 + e2)
    last_outside = -1
    for k in range(800):
        e1, e2, s0 = _nominal_step(p, e1, e2, speed)
        if abs(s0) > p.boundary_layer_per_s:
            last_outside = k
    # the paper's continuous reaching time is |s0|/K; allow 1.5 times that (+20 periods)
    assert last_outside < 1.5 * s_init / p.k_lambda_per_s2 / p.period_s + 20
    assert abs(e1) < 1e-4 and abs(e2) < 1e-2


def robustness_bound(p: ControllerParams, speed: float, f_prime: float) -> float:
    """Right-hand side of eq. 33: (|Delta f| + |Delta g|*|f'| + eta)/(1 - |Delta g|), eta = 1 % of K."""
    n = p.plant
    dg = n.gain_uncertainty
    df = (
        n.wheel_radius_m
        * n.brake_gain_nm_per_pa
        * n.offset_uncertainty_pa
        / (n.wheel_inertia_kgm2 * speed * n.valve_tau_s)
    )
    eta = 0.01 * p.k_lambda_per_s2
    return (df + dg * abs(f_prime) + eta) / (1.0 - dg)


def test_robustness_condition_holds_over_the_controlled_stops() -> None:
    """Eq. 33 with the stack bounds (|Delta g| = phi1/a = 0.2, Delta f from phi2) along real stops."""
    from plant_sim.tyre import get_surface
    from sim.offline import RunConfig, run

    for road in ("dry_asphalt", "wet_jennite"):
        res = run(RunConfig(get_surface(road), 20.0))
        s = res.series
        mask = (s["time_s"] > 0.3) & (s["speed_mps"] > 2.0)
        p = P.for_road(Road.DRY_ASPHALT if road == "dry_asphalt" else Road.WET_JENNITE)
        # f' = f + C*e2 stays small on the surface; check the bound against the effective gain
        k_eff = p.k_lambda_per_s2 / (1.0 + p.reaching_delay_factor * p.c_lambda_per_s * p.period_s)
        for v, rate in zip(s["speed_mps"][mask][::50], s["slip_rate_per_s"][mask][::50, 0], strict=True):
            f_prime = p.c_lambda_per_s * rate  # f ~ 0 in steady sliding (pressure held)
            assert robustness_bound(p, v, f_prime) < k_eff, (road, v)


# ``core`` (tests/conftest.py): once per built backend, the Python reference and the board's C.
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    st.lists(
        st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e3, 1e3)),
        min_size=13,
        max_size=13,
    ),
    st.integers(0, 1),
)
def test_output_invariant_whatever_the_inputs(core: Core, values: list[float], flag: int) -> None:
    """Commands stay finite, within +-350 V and slew-limited for any input, NaN and inf included."""
    p = P
    cp = core.params(p)
    st_, inp, out = core.State(), core.Inputs(), core.Outputs()
    prev = array("d", [0.0] * 4)
    for k in range(5):
        for i in range(4):
            inp.wheel_speed_radps[i] = values[i]
            inp.brake_pressure_pa[i] = values[4 + i] * 1e5
            inp.wheel_speed_valid[i] = flag
            inp.pressure_valid[i] = 1
            inp.true_slip_rate_per_s[i] = values[8 + (i % 2)]
        inp.accel_mps2 = values[10]
        inp.accel_valid = 1
        inp.master_pressure_pa = values[11] * 1e5
        inp.master_valid = 1
        inp.pedal_pressed = 1
        inp.true_speed_mps = values[12]
        inp.truth_valid = k % 2
        core.step(cp, st_, inp, out)
        for i in range(4):
            v = out.voltage_v[i]
            assert math.isfinite(v)
            assert p.voltage_min_v <= v <= p.voltage_max_v
            assert abs(v - prev[i]) <= p.slew_rate_vps * p.period_s + 1e-9
            prev[i] = v


def test_safe_outputs_without_braking(core: Core) -> None:
    st_, inp, out = core.State(), core.Inputs(), core.Outputs()
    for i in range(4):
        inp.wheel_speed_radps[i] = 60.0
        inp.wheel_speed_valid[i] = 1
        inp.pressure_valid[i] = 1
    for _ in range(10):
        core.step(core.params(P), st_, inp, out)
    assert list(out.modulate) == [0, 0, 0, 0]
    assert list(out.voltage_v) == [0.0] * 4


def test_braking_that_starts_below_the_on_speed_stays_conventional(core: Core) -> None:
    st_, inp, out = core.State(), core.Inputs(), core.Outputs()
    for i in range(4):
        inp.wheel_speed_radps[i] = 2.0 / 0.3
        inp.wheel_speed_valid[i] = 1
        inp.pressure_valid[i] = 1
    inp.pedal_pressed = 1
    inp.master_pressure_pa, inp.master_valid = 100e5, 1
    for _ in range(10):
        core.step(core.params(P), st_, inp, out)
    assert list(out.abs_active) == [0, 0, 0, 0]
