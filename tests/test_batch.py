"""The vectorised Monte Carlo simulator (plant_sim.batch, sim.batch) against the scalar model, run by run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.core import smc
from controller.core.params import ControllerParams, Road
from plant_sim.batch import BatchPlant, burckhardt_mu_and_slope
from plant_sim.params import PlantParams, StackUncertainty
from plant_sim.plant import Plant, PlantCommand
from plant_sim.tyre import get_surface
from sim import batch
from sim.offline import RunConfig, run


@pytest.mark.parametrize("road", ["dry_asphalt", "wet_asphalt", "wet_jennite"])
def test_batch_equals_scalar_run_by_run(road: str) -> None:
    """Same gammas, noise-free, ideal sensing: distances within 1e-9 relative, times and slip RMS equal."""
    rng = np.random.default_rng(7)
    n = 3
    v0 = rng.uniform(6.0, 14.0, n)
    g1 = rng.uniform(-1.0, 1.0, (4, n))
    g2 = rng.uniform(-1.0, 1.0, (4, n))
    g1[:, 0] = (1.0, -1.0, 1.0, -1.0)  # one vehicle at the corners of the uncertainty box
    g2[:, 0] = (-1.0, -1.0, 1.0, 1.0)
    surface = get_surface(road)
    res = batch.run_batch(surface, v0, g1, g2)
    for j in range(n):
        unc = StackUncertainty(tuple(g1[:, j]), tuple(g2[:, j]))  # type: ignore[arg-type]
        ref = run(RunConfig(surface, float(v0[j]), plant=PlantParams(uncertainty=unc)))
        assert res.stopped[j] and ref.stopped
        assert res.stop_distance_m[j] == pytest.approx(ref.stop_distance_m, rel=1e-9)
        assert res.stop_time_s[j] == pytest.approx(ref.stop_time_s, rel=1e-9)
        np.testing.assert_allclose(res.slip_rms[:, j], ref.slip_rms, rtol=1e-6, atol=1e-9)


def test_plant_step_equals_scalar_plant_with_pass_through_and_lock() -> None:
    """Open loop, mixed commands including pass-through (which locks the wheels): state equal each period."""
    surface = get_surface("wet_asphalt")
    pp = PlantParams(uncertainty=StackUncertainty((0.5, -0.5, 1.0, 0.0), (1.0, 0.0, -1.0, 0.3)))
    scalar = Plant(pp, surface, 12.0)
    g1 = np.array(pp.uncertainty.gamma1)[:, None]
    g2 = np.array(pp.uncertainty.gamma2)[:, None]
    bp = BatchPlant(pp, surface, np.array([12.0]), g1, g2)
    cmd = PlantCommand(voltage_v=[300.0, -200.0, 50.0, 0.0], modulate=[True, True, True, False])
    volts = np.array(cmd.voltage_v)[:, None]
    mod = np.array(cmd.modulate)[:, None]
    for _ in range(400):
        scalar.step(cmd)
        bp.step(volts, mod)
        np.testing.assert_allclose(
            bp.wheel_speed_radps[:, 0], scalar.wheel_speed_radps, rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(bp.brake_pressure_pa[:, 0], scalar.brake_pressure_pa, rtol=1e-12)
        assert bp.speed_mps[0] == pytest.approx(scalar.speed_mps, rel=1e-12)
    assert scalar.wheel_speed_radps[3] == 0.0 and bp.wheel_speed_radps[3, 0] == 0.0  # locked rear wheel


def test_array_formulas_equal_the_core_scalar_ones() -> None:
    """sat, boundary_layer, smc_voltage, drift_term and the tyre curve: arrays == the scalar functions."""
    rng = np.random.default_rng(3)
    p = ControllerParams(ideal_sensing=True).for_road(Road.WET_JENNITE)
    pa = batch._ArrayParams(
        p.plant, batch._ArrayRoad(p.road.target_slip, p.road.c1, p.road.c2, p.road.c3), p.derived
    )
    n = 500
    speed = rng.uniform(0.5, 40.0, n)
    slip = rng.uniform(-0.2, 1.0, n)
    rate = rng.uniform(-50.0, 50.0, n)
    ax = rng.uniform(-10.0, 0.0, n)
    fn = rng.uniform(2000.0, 5000.0, n)
    pb = rng.uniform(0.0, 150e5, n)
    s = smc.surface(p, slip, rate)
    f = smc.drift_term(pa, speed, ax, slip, rate, fn, pb, 160e5)  # type: ignore[arg-type]
    g = smc.control_gain(p, speed)
    phi = batch.boundary_layer(p, speed)
    volt = batch.smc_voltage(p, s, rate, f, g, phi)
    curve = get_surface("wet_jennite").curve
    mu, slope = burckhardt_mu_and_slope(curve, slip)  # type: ignore[arg-type]
    for i in range(n):
        fi = smc.drift_term(p, speed[i], ax[i], slip[i], rate[i], fn[i], pb[i], 160e5)
        assert f[i] == pytest.approx(fi, rel=1e-12, abs=1e-9)
        assert phi[i] == smc.boundary_layer(p, float(speed[i]))
        assert batch.sat(np.array(s[i] / phi[i])) == smc.sat(float(s[i] / phi[i]))
        want = smc.smc_voltage(p, float(s[i]), float(rate[i]), fi, float(g[i]), float(phi[i]))
        assert volt[i] == pytest.approx(want, rel=1e-12, abs=1e-9)
        assert mu[i] == pytest.approx(curve.mu(float(slip[i])), rel=1e-13, abs=1e-15)
        assert slope[i] == pytest.approx(curve.dmu_dslip(float(slip[i])), rel=1e-13, abs=1e-13)


def test_noise_and_robustness_figures_are_reproducible_and_finite() -> None:
    """With noise the result depends only on the seed; eq. 33 holds for the nominal stack."""
    surface = get_surface("dry_asphalt")
    v0 = np.array([8.0, 10.0, 12.0, 9.0])
    noise = np.array([0.0, 0.5, 1.0, 1.0])
    a = batch.run_batch(surface, v0, noise_scale=noise, seed=5)
    b = batch.run_batch(surface, v0, noise_scale=noise, seed=5)
    np.testing.assert_array_equal(a.stop_distance_m, b.stop_distance_m)
    assert np.all(np.isfinite(a.stop_distance_m)) and np.all(a.stopped)
    assert np.all(np.isfinite(a.slip_rms))
    nominal = batch.run_batch(surface, v0[:1])
    assert nominal.robust_held[0] and math.isfinite(nominal.robust_margin_per_s2[0])
