"""Sliding-mode wheel-slip law (paper eqs. 23-33), one wheel per call.

Continuous-time design (paper, reconstructed in docs/model.md):

* errors ``e1 = lambda - lambda_d``, ``e2 = d(lambda)/dt`` (eq. 23, lambda_d constant);
* relative degree two from voltage to slip: ``d(e2)/dt = f + g*V`` (eq. 25) with
  ``g = R_w*K_B*K_v/(I_w*V_x*tau)`` and
  ``f = -(2*a_x/V_x)*e2 - (R_w^2*F_N*mu'(lambda)/(I_w*V_x))*e2 + R_w*K_B*(P_off - P_B)/(I_w*V_x*tau)``;
* surface ``s = C*e1 + e2`` (eq. 26), law ``V = (-f - C*e2 - K*sat(s/Phi))/g`` (eq. 32).

Discrete-time realisation at the ECU period T.  With C = 8000 1/s and T = 1 ms, C*T = 8: the
surface dynamics are faster than the sample rate, and applying eq. 32 at 1 kHz puts a closed-loop
eigenvalue near -7.8 (unstable; it limit-cycles on the voltage limits, i.e. chatters).  With
``discrete_reaching=True`` the feedback terms are divided by ``1 + alpha*C*T``:

    ``f + g*V = -(C*e2 + K*sat(s/Phi)) / (1 + alpha*C*T)``,

which tends to eq. 32 as T -> 0.  alpha = 0.5 imposes the reaching law over one sample exactly
(``s[k+1] - s[k] = -T*K*sat(s/Phi)``); the default alpha = 2 keeps the loop stable with 1-2 periods
of transport delay (docs/model.md section 7, tests/test_smc.py).  No allocation, no I/O.  The
products of calibration constants are folded once in ``ControllerParams.derived``.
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
    """Nominal g of eq. 25 in 1/(V*s^2): R_w*K_B*K_v/(I_w*V_x*tau)."""
    return p.derived.gain_num / speed_mps


def drift_term(
    p: ControllerParams,
    speed_mps: float,
    ax_mps2: float,
    slip_rate: float,
    normal_load_n: float,
    pressure_pa: float,
    master_pressure_pa: float,
    valve_error_pa: float,
    dmu_dslip: float,
) -> float:
    """Nominal f of eq. 25 in 1/s^2 (a_x assumed constant over the step, eq. 24).

    ``valve_error_pa`` is the estimated steady-state error of the valve model (see
    :func:`controller.core.estimator.valve_model_error`), added to P_off; ``dmu_dslip`` the nominal curve's
    slope at the wheel's slip (:func:`controller.core.estimator.nominal_dmu_dslip`).
    """
    n = p.plant
    d = p.derived
    p_off = n.eta_b * master_pressure_pa + n.valve_offset_pa + valve_error_pa
    return (
        -(2.0 * ax_mps2 + d.f_load * normal_load_n * dmu_dslip) * slip_rate
        + d.f_pressure * (p_off - pressure_pa)
    ) / speed_mps


def surface(p: ControllerParams, slip: float, slip_rate: float, target_slip: float) -> float:
    """Sliding variable s = C*e1 + e2 (eq. 26), in 1/s, with e1 = slip - target_slip (eq. 23)."""
    return p.c_lambda_per_s * (slip - target_slip) + slip_rate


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
    x = s / phi
    if x > 1.0:  # sat(s/Phi), inline: this runs four times per period
        x = 1.0
    elif x < -1.0:
        x = -1.0
    feedback = (p.c_lambda_per_s * slip_rate + p.k_lambda_per_s2 * x) * p.derived.reach_scale
    if not g > 1.0e-9:  # g = R*K_B*K_v/(I*V*tau) > 0 for any plausible V; NaN-safe
        return 0.0
    return (-f - feedback) / g
