"""Piezostack, flapper-nozzle valve and dual-cylinder pressure modulator (paper eqs. 1-12).

Chain per wheel: stack voltage V -> stack stroke z_p = a*V + b (eq. 5, a and b uncertain,
eq. 6) -> lever, flapper displacement x = (l2/l1)*z_p (eq. 4) -> differential nozzle pressure
P_L (eqs. 1-3 nonlinear, or eq. 9 linearised) -> modulator and brake line (eq. 10):
``tau2*dP_B/dt = -P_B + eta_B*P_mc + (A1/A2)*P_L``.

Three fidelity levels share these parameters (``ValveParams.model``):

* ``nonlinear``: chamber pressures P_a, P_b from orifice and curtain-area nozzle flows (eqs. 1-2);
* ``second_order``: linearised valve (eq. 9) in series with the brake line (eq. 11);
* ``first_order``: the reduced model of eq. 12, ``tau*dP_B/dt = -P_B + K_v*V + P_off``, valid
  while tau2 << tau1 (tests/test_dynamics.py shows where).

When the modulator is bypassed (valve mode PASS_THROUGH: de-energised, conventional braking)
the wheel cylinder follows the master cylinder through the brake line with ``pass_through_tau_s``.

The update functions integrate one step ``h`` exactly for inputs held over the step (zero-order
hold), so they are unconditionally stable whatever ``h``.
"""

from __future__ import annotations

import math

from plant_sim.params import ValveParams


def stack_stroke_m(voltage_v: float, gain_m_per_v: float, offset_m: float) -> float:
    """Eq. 5: z_p = a*V + b."""
    return gain_m_per_v * voltage_v + offset_m


def flapper_displacement_m(vp: ValveParams, stroke_m: float) -> float:
    """Eq. 4: x = (l2/l1)*z_p, limited by the nozzles (|x| < x_m: a nozzle closes at x_m)."""
    x = vp.lever_ratio * stroke_m
    limit = 0.999 * vp.flapper_gap_m
    if x > limit:
        return limit
    if x < -limit:
        return -limit
    return x


def chamber_flows(vp: ValveParams, p_a: float, p_b: float, x_m: float) -> tuple[float, float]:
    """Eqs. 1-2: net volume flows into chambers a and b (m^3/s), load flows Q1 = Q2 = 0.

    Inflow through the fixed orifice from the supply, outflow through the nozzle's curtain area
    pi*D_n*(x_m -/+ x); gauge pressures, clamped to [0, P_s] inside the square roots.
    """
    ps, rho = vp.supply_pressure_pa, vp.air_density_kgpm3
    ko = vp.discharge_orifice * vp.orifice_area_m2
    kn = vp.discharge_nozzle * math.pi * vp.nozzle_diameter_m
    pa = min(max(p_a, 0.0), ps)
    pb = min(max(p_b, 0.0), ps)
    q_a = ko * math.sqrt(2.0 * (ps - pa) / rho) - kn * (vp.flapper_gap_m - x_m) * math.sqrt(2.0 * pa / rho)
    q_b = ko * math.sqrt(2.0 * (ps - pb) / rho) - kn * (vp.flapper_gap_m + x_m) * math.sqrt(2.0 * pb / rho)
    return q_a, q_b


def first_order_step(p_b: float, target_pa: float, tau_s: float, h_s: float) -> float:
    """Exact step of ``tau*dP/dt = -P + target`` with the target held over h."""
    return target_pa + (p_b - target_pa) * math.exp(-h_s / tau_s)


def modulator_target_pa(vp: ValveParams, master_pa: float, load_pa: float) -> float:
    """Right-hand side of eq. 10: eta_B*P_mc + (A1/A2)*P_L, floored at 0 (no vacuum in a caliper)."""
    p = vp.eta_b * master_pa + vp.area_ratio * load_pa
    return p if p > 0.0 else 0.0


def reduced_target_pa(
    vp: ValveParams, voltage_v: float, master_pa: float, gain_m_per_v: float, offset_m: float
) -> float:
    """Steady state of eq. 12: K_v*V + P_off with the actual stack coefficients, floored at 0."""
    p = vp.gain_pa_per_v(gain_m_per_v) * voltage_v + vp.offset_pa(master_pa, offset_m)
    return p if p > 0.0 else 0.0


def nonlinear_valve_step(
    vp: ValveParams, p_a: float, p_b: float, x_m: float, h_s: float, substeps: int = 1
) -> tuple[float, float]:
    """Chamber pressures after h (eqs. 1-2), semi-implicit in the local conductance.

    Each chamber obeys dP/dt = (beta/V)*q(P); linearising q about P gives an exponential update
    that is stable for any h and exact at the operating point.
    """
    k = vp.bulk_modulus_pa / vp.chamber_volume_m3
    dh = h_s / substeps
    for _ in range(substeps):
        q_a, q_b = chamber_flows(vp, p_a, p_b, x_m)
        eps = 1.0  # Pa, finite-difference step of the conductance
        qa2, qb2 = chamber_flows(vp, p_a + eps, p_b + eps, x_m)
        ja = k * (qa2 - q_a) / eps  # <= 0: more pressure, less inflow and more outflow
        jb = k * (qb2 - q_b) / eps
        p_a = p_a + (k * q_a) * _phi(ja * dh) * dh
        p_b = p_b + (k * q_b) * _phi(jb * dh) * dh
    return p_a, p_b


def _phi(z: float) -> float:
    """(exp(z) - 1)/z, the exponential-integrator weight (1 at z = 0)."""
    if abs(z) < 1e-8:
        return 1.0
    return math.expm1(z) / z


def linear_valve_step(vp: ValveParams, p_l: float, x_m: float, h_s: float) -> float:
    """Exact step of eq. 9: dP_L/dt = -C1*P_L + C2*x, x held over h."""
    c1 = vp.c1_per_s
    target = vp.c2_pa_per_m_s * x_m / c1
    return target + (p_l - target) * math.exp(-c1 * h_s)
