"""Plant physics against closed-form results (eqs. 9-22) and the integrator's step-size study."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from hypothesis import given
from hypothesis import strategies as st

from plant_sim import dynamics
from plant_sim.params import AmplifierParams, PlantParams, ValveParams, VehicleParams
from plant_sim.plant import BrakeManeuver, Plant, PlantCommand, PlantSample
from plant_sim.tyre import LookupTable, Surface, get_surface
from sim.offline import RunConfig, run

ICE_FREE = Surface("frictionless", LookupTable((0.0, 1.0), (0.0, 0.0)), slip_peak=0.5)
FAST_AMP = AmplifierParams(slew_rate_vps=1e12, bandwidth_hz=1e9)


@given(st.floats(-12.0, 3.0))
def test_normal_loads_sum_to_weight(ax: float) -> None:
    vp = VehicleParams()
    front, rear = dynamics.normal_loads(vp, ax)
    assert 2 * front + 2 * rear == pytest.approx(vp.mass_kg * vp.g_mps2, rel=1e-12)
    if ax < 0:  # braking moves load forward (eqs. 16-17)
        assert front > rear


@given(st.floats(0.0, 1.2), st.floats(0.0, 1.2), st.floats(0.0, 40.0))
def test_longitudinal_accel_solves_the_load_transfer_loop(mu_f: float, mu_r: float, v: float) -> None:
    vp = VehicleParams()
    ax = dynamics.longitudinal_accel(vp, v, 2 * mu_f, 2 * mu_r)
    front, rear = dynamics.normal_loads(vp, ax)
    force = 2 * mu_f * front + 2 * mu_r * rear + vp.drag_n_per_mps2 * v * v
    assert vp.mass_kg * ax == pytest.approx(-force, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("road", ["dry_asphalt", "wet_asphalt", "wet_jennite"])
def test_locked_wheel_stop_matches_v2_over_2_mu_g_without_drag(road: str) -> None:
    """With drag off and all wheels locked, Sum F_N = m*g and the stop is v^2/(2*mu_lock*g)."""
    surface = get_surface(road)
    plant_p = PlantParams(vehicle=VehicleParams(drag_coeff=0.0))
    v0 = 30.0
    res = run(
        RunConfig(
            surface,
            v0,
            controller=False,
            plant=plant_p,
            record=False,
            maneuver=BrakeManeuver(master_pressure_pa=400e5),
        )
    )
    ideal = v0**2 / (2 * surface.mu_lock * plant_p.vehicle.g_mps2)
    # Pressure build-up (ms) and the spin-down through the friction peak before lock-up shift the
    # distance by well under 1 %, in either direction.
    assert res.stop_distance_m == pytest.approx(ideal, rel=5e-3)


def test_coasting_without_friction_follows_the_drag_closed_form() -> None:
    """mu = 0: m*dV/dt = -k*V^2, so V(t) = V0/(1 + k*V0*t/m) (eqs. 13-14)."""
    params = PlantParams()
    plant = Plant(params, ICE_FREE, 30.0, BrakeManeuver(master_pressure_pa=0.0))
    for _ in range(2000):
        plant.step(PlantCommand())
    k = params.vehicle.drag_n_per_mps2 / params.vehicle.mass_kg
    assert plant.speed_mps == pytest.approx(30.0 / (1 + k * 30.0 * 2.0), rel=1e-6)


def test_wheel_spin_down_under_a_pressure_step_matches_closed_form() -> None:
    """Frictionless road, pass-through: P(t) = P*(1 - e^(-t/tau)), I*dw/dt = -K_B*P (eqs. 19-20)."""
    params = PlantParams(vehicle=VehicleParams(drag_coeff=0.0), amplifier=FAST_AMP)
    p_mc = 20e5
    w0 = 100.0
    plant = Plant(
        params, ICE_FREE, w0 * params.vehicle.wheel_radius_m, BrakeManeuver(master_pressure_pa=p_mc)
    )
    tau = params.valve.pass_through_tau_s
    kb, inertia = params.brake.torque_gain_nm_per_pa, params.vehicle.wheel_inertia_kgm2
    for k in range(1, 41):
        plant.step(PlantCommand())
        t = k * 1e-3
        p_exact = p_mc * (1 - math.exp(-t / tau))
        w_exact = w0 - kb * p_mc / inertia * (t - tau * (1 - math.exp(-t / tau)))
        assert plant.brake_pressure_pa[0] == pytest.approx(p_exact, rel=1e-9)
        assert plant.wheel_speed_radps[0] == pytest.approx(w_exact, rel=2e-4)


def _pressure_response(valve: ValveParams, volts: float, n: int) -> list[float]:
    params = PlantParams(valve=valve, amplifier=FAST_AMP, vehicle=VehicleParams(drag_coeff=0.0), substeps=20)
    plant = Plant(params, ICE_FREE, 20.0, BrakeManeuver(master_pressure_pa=0.0))
    cmd = PlantCommand(voltage_v=[volts] * 4, modulate=[True] * 4)
    out = []
    for _ in range(n):
        plant.step(cmd)
        out.append(plant.brake_pressure_pa[0])
    return out


def test_first_order_valve_step_response_is_exact() -> None:
    """Eq. 12: tau*dP/dt = -P + K_v*V + P_off."""
    valve = ValveParams(model="first_order")
    p_inf = valve.gain_pa_per_v() * 200.0
    got = _pressure_response(valve, 200.0, 100)
    for k, p in enumerate(got, start=1):
        assert p == pytest.approx(p_inf * (1 - math.exp(-k * 1e-3 / valve.tau_s)), rel=1e-6)


def test_second_order_valve_step_response_matches_two_lag_closed_form() -> None:
    """Eq. 11: gain K_v with lags tau1 (valve) and tau2 (brake line) in series."""
    valve = ValveParams(model="second_order")
    t1, t2 = valve.valve_tau_s, valve.brake_line_tau_s
    p_inf = valve.gain_pa_per_v() * 200.0
    got = _pressure_response(valve, 200.0, 150)
    for k, p in enumerate(got, start=1):
        t = k * 1e-3
        exact = p_inf * (1 - (t1 * math.exp(-t / t1) - t2 * math.exp(-t / t2)) / (t1 - t2))
        assert p == pytest.approx(exact, abs=2e-3 * p_inf)


@pytest.mark.parametrize(("tau2_s", "holds"), [(0.0005, True), (0.002, True), (0.01, False), (0.02, False)])
def test_first_order_reduction_holds_only_while_tau2_much_smaller_than_tau1(
    tau2_s: float, holds: bool
) -> None:
    """The paper reduces eq. 11 to eq. 12 because tau2 << tau1; show where that is true."""
    second = ValveParams(model="second_order", brake_line_tau_s=tau2_s)
    first = replace(second, model="first_order")
    a = _pressure_response(first, 200.0, 150)
    b = _pressure_response(second, 200.0, 150)
    p_inf = second.gain_pa_per_v() * 200.0
    worst = max(abs(x - y) for x, y in zip(a, b, strict=True)) / p_inf
    # tau2 <= tau1/10: the reduced model stays within 7 % of the final value at every instant
    assert (worst < 0.07) is holds, f"max deviation {worst:.3f} of the final value"


def test_nonlinear_valve_agrees_with_linearisation_for_small_strokes() -> None:
    """Eqs. 1-2 linearised give eq. 3; at 10 % of the flapper gap the two agree within a few %."""
    lin = _pressure_response(ValveParams(model="second_order"), 40.0, 200)[-1]
    nonlin = _pressure_response(ValveParams(model="nonlinear"), 40.0, 200)[-1]
    assert nonlin == pytest.approx(lin, rel=0.03)


def test_nonlinear_valve_saturates_at_supply_pressure() -> None:
    valve = ValveParams(model="nonlinear")
    p = _pressure_response(valve, 350.0, 300)[-1]
    assert p < valve.area_ratio * valve.supply_pressure_pa
    assert p < valve.gain_pa_per_v() * 350.0 * 1.3


@pytest.mark.parametrize(
    ("road", "v0", "controller"),
    [
        ("dry_asphalt", 20.0, True),
        ("wet_jennite", 10.0, True),
        ("wet_asphalt", 30.0, False),
    ],
)
def test_step_size_study_halving_changes_distance_by_less_than_0p1_percent(
    road: str, v0: float, controller: bool
) -> None:
    surface = get_surface(road)
    d = []
    default = PlantParams().substeps
    for substeps in (default, 2 * default):
        cfg = RunConfig(
            surface, v0, controller=controller, record=False, plant=replace(PlantParams(), substeps=substeps)
        )
        d.append(run(cfg).stop_distance_m)
    assert abs(d[1] / d[0] - 1) < 1e-3


def test_plant_sample_reports_truth_and_sensors_consistently() -> None:
    plant = Plant(PlantParams(), get_surface("dry_asphalt"), 20.0)
    s = plant.sample(PlantSample())
    assert s.speed_mps == 20.0 and s.slip == [0.0] * 4
    assert s.wheel_speed_radps[0] == pytest.approx(20.0 / 0.3)
    with pytest.raises(ValueError, match="positive"):
        Plant(PlantParams(), get_surface("dry_asphalt"), -1.0)
