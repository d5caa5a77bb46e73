"""Sliding-mode wheel-slip law (paper eqs. 23-33), one wheel per call.

Continuous-time design (paper, reconstructed in docs/model.md):

* errors ``e1 = lambda - lambda_d``, ``e2 = d(lambda)/dt`` (eq. 23, lambda_d constant);
* relative degree two from voltage to slip: ``d(e2)/dt = f + g*V`` (eq. 25) with
  ``g = R_w*K_B*K_v/(I_w*V_x*tau)`` and
  ``f = -(2*a_x/V_x)*e2 - (R_w^2*F_N*mu'(lambda)/(I_w*V_x))*e2 + R_w*K_B*(P_off - P_B)/(I_w*V_x*tau)``;
* surface ``s = C*e1 + e2`` (eq. 26), law ``V = (-f - C*e2 - K*sat(s/Phi))/g`` (eq. 32).

Discrete-time realisation at the ECU period T.  With C = 8000 1/s and T = 1 ms, C*T = 8: the
surface dynamics are faster than the sample rate, and applying eq. 32 at 1 kHz puts a closed-loop
eigenvalue near -7.8 (unstable; it limit-cycles on the voltage limits, i.e. chatters).
``discrete_reaching=True`` instead imposes the reaching law over one sample,
``s[k+1] - s[k] = -T*K*sat(s[k]/Phi)``, with e1 predicted to second order; this gives

    ``f + g*V = -(C*e2 + K*sat(s/Phi)) / (1 + C*T/2)``,

which is eq. 32 scaled by ``1/(1 + C*T/2)`` on its feedback terms and tends to eq. 32 as T -> 0
(tests/test_smc.py checks both the limit and the eigenvalues).  No allocation, no I/O.
"""

from __future__ import annotations

from controller.core.params import ControllerParams


def sat(x: float) -> float:
    """Saturation function replacing sgn (paper, after eq. 31)."""
    if x > 1.0:
        return 1.0
    if x < -1.0:
        return -1.0
    return x


def control_gain(p: ControllerParams, speed_mps: float) -> float:
    """Nominal g of eq. 25 in 1/(V*s^2)."""
    n = p.plant
    return (
        n.wheel_radius_m
        * n.brake_gain_nm_per_pa
        * n.valve_gain_pa_per_v
        / (n.wheel_inertia_kgm2 * speed_mps * n.valve_tau_s)
    )


def drift_term(
    p: ControllerParams,
    speed_mps: float,
    ax_mps2: float,
    slip: float,
    slip_rate: float,
    normal_load_n: float,
    pressure_pa: float,
    master_pressure_pa: float,
    valve_error_pa: float = 0.0,
) -> float:
    """Nominal f of eq. 25 in 1/s^2 (a_x assumed constant over the step, eq. 24).

    ``valve_error_pa`` is the estimated steady-state error of the valve model (see
    :func:`controller.core.estimator.valve_model_error`), added to P_off.
    """
    n = p.plant
    r = n.wheel_radius_m
    inertia = n.wheel_inertia_kgm2
    p_off = n.eta_b * master_pressure_pa + n.valve_offset_pa + valve_error_pa
    return (
        -(2.0 * ax_mps2 / speed_mps) * slip_rate
        - (r * r * normal_load_n * p.road.dmu_dslip(slip) / (inertia * speed_mps)) * slip_rate
        + r * n.brake_gain_nm_per_pa * (p_off - pressure_pa) / (inertia * speed_mps * n.valve_tau_s)
    )


def surface(p: ControllerParams, slip: float, slip_rate: float) -> float:
    """Sliding variable s = C*e1 + e2 (eq. 26), in 1/s."""
    return p.c_lambda_per_s * (slip - p.road.target_slip) + slip_rate


def boundary_layer(p: ControllerParams, speed_mps: float) -> float:
    """Phi in 1/s: constant, or widened as knee/V (at most ``boundary_layer_max_factor``) below the knee.

    Slip is (V - R*omega)/V, so a fixed wheel-speed measurement error becomes a slip error that
    grows as 1/V; widening Phi by the same factor keeps the noise-driven voltage activity constant
    where tone-ring information gets sparse.
    """
    phi = p.boundary_layer_per_s
    if speed_mps < p.boundary_layer_knee_mps:
        factor = p.boundary_layer_knee_mps / speed_mps
        if factor > p.boundary_layer_max_factor:
            factor = p.boundary_layer_max_factor
        phi = phi * factor
    return phi


def smc_voltage(p: ControllerParams, s: float, slip_rate: float, f: float, g: float, phi: float) -> float:
    """Unlimited voltage command of eq. 32 (or its discrete-time realisation), in V."""
    feedback = p.c_lambda_per_s * slip_rate + p.k_lambda_per_s2 * sat(s / phi)
    if p.discrete_reaching:
        feedback = feedback / (1.0 + p.reaching_delay_factor * p.c_lambda_per_s * p.period_s)
    if not g > 1.0e-9:  # g = R*K_B*K_v/(I*V*tau) > 0 for any plausible V; NaN-safe
        return 0.0
    return (-f - feedback) / g
