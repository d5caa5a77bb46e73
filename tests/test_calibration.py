"""The ECU's calibration (its nominal model) equals the simulator's nominal plant.

The ECU never imports plant_sim, so its calibration is data of its own; this test is the link.
"""

from __future__ import annotations

import pytest

from controller.core.params import ROAD_CALIBRATIONS, ControllerParams, NominalPlant, Road
from plant_sim.params import PlantParams
from plant_sim.tyre import get_surface

ROAD_NAMES = {
    Road.DRY_ASPHALT: "dry_asphalt",
    Road.WET_ASPHALT: "wet_asphalt",
    Road.WET_JENNITE: "wet_jennite",
}


def test_nominal_plant_matches_the_simulator() -> None:
    n, p = NominalPlant(), PlantParams()
    v = p.vehicle
    assert (n.mass_kg, n.l_front_m, n.l_rear_m, n.h_cg_m) == (v.mass_kg, v.l_front_m, v.l_rear_m, v.h_cg_m)
    assert (n.wheel_radius_m, n.wheel_inertia_kgm2, n.g_mps2) == (
        v.wheel_radius_m,
        v.wheel_inertia_kgm2,
        v.g_mps2,
    )
    assert n.brake_gain_nm_per_pa == pytest.approx(p.brake.torque_gain_nm_per_pa, rel=1e-4)
    assert n.valve_gain_pa_per_v == pytest.approx(p.valve.gain_pa_per_v(), rel=1e-3)
    assert n.valve_offset_pa == pytest.approx(p.valve.offset_pa(0.0), abs=1.0)
    assert n.eta_b == p.valve.eta_b
    assert n.valve_tau_s == pytest.approx(p.valve.tau_s, rel=0.01)
    assert n.gain_uncertainty == pytest.approx(p.valve.stack_gain_bound_m_per_v / p.valve.stack_gain_m_per_v)
    offset_bound = p.valve.offset_pa(0.0, p.valve.stack_offset_bound_m) - p.valve.offset_pa(0.0)
    assert n.offset_uncertainty_pa == pytest.approx(offset_bound, rel=1e-3)


def test_limits_match_the_amplifier() -> None:
    c, a = ControllerParams(), PlantParams().amplifier
    assert (c.voltage_min_v, c.voltage_max_v) == (a.voltage_min_v, a.voltage_max_v)
    assert c.slew_rate_vps <= a.slew_rate_vps


@pytest.mark.parametrize("road", list(ROAD_NAMES))
def test_road_calibration_is_the_shipped_surface(road: Road) -> None:
    cal, surface = ROAD_CALIBRATIONS[road], get_surface(ROAD_NAMES[road])
    assert cal.target_slip == pytest.approx(surface.slip_peak)
    for s in (0.0, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0):
        assert cal.mu(s) == pytest.approx(surface.curve.mu(s), abs=1e-9)
        assert cal.dmu_dslip(s) == pytest.approx(surface.curve.dmu_dslip(s), abs=1e-9)


def test_validate_rejects_unusable_calibrations() -> None:
    from dataclasses import replace

    ControllerParams().validate()
    for bad in (
        {"period_s": 0.0},
        {"boundary_layer_per_s": 0.0},
        {"abs_off_speed_mps": 5.0},
        {"voltage_min_v": 400.0},
    ):
        with pytest.raises(ValueError):
            replace(ControllerParams(), **bad).validate()
