"""Vehicle, wheel and pressure equations of the plant (paper eqs. 9-22), one place for all users.

These functions are the single source of the physics: the fixed-step :class:`plant_sim.plant.Plant`
(offline runner, plant process, benchmarks), the continuous-time right-hand side
:func:`plant_sim.plant.derivatives` used for ``scipy.integrate.solve_ivp`` cross-checks, and the
batch simulator :mod:`plant_sim.batch` call them.  ``normal_loads``, ``longitudinal_accel``,
``brake_torque`` and ``wheel_accel`` are plain arithmetic and accept Python floats and numpy arrays
alike; ``slip`` and ``slip_rate`` branch on the speed and are scalar (the batch regularises the
speed with ``np.maximum(v, SLIP_SPEED_EPS_MPS)``).  The fixed-step plant writes eq. 19 inline with the
sub-step mean pressure, since it runs eight times per wheel and millisecond.

Conventions: SI units; wheel index 0..3 = FL, FR, RL, RR; ``ax_mps2 < 0`` while braking.
"""

from __future__ import annotations

from typing import Any

from plant_sim.params import BrakeParams, VehicleParams

# Below this speed the slip definition (eq. 18) is regularised: lambda = (V - R*w)/max(V, V_EPS).
SLIP_SPEED_EPS_MPS = 0.05


def slip(speed_mps: Any, wheel_speed_radps: Any, radius_m: float) -> Any:
    """Longitudinal slip, eq. 18: ``(V_x - R_w*omega)/V_x`` (1 = locked, 0 = free rolling)."""
    v = speed_mps if speed_mps > SLIP_SPEED_EPS_MPS else SLIP_SPEED_EPS_MPS
    return (speed_mps - radius_m * wheel_speed_radps) / v


def normal_loads(vp: VehicleParams, ax_mps2: Any) -> tuple[Any, Any]:
    """Quasi-static normal load per wheel, eqs. 16-17: (front wheel, rear wheel) in N.

    ``F_N,f = m*(g*l_r - a_x*h_cg)/(2L)``, ``F_N,r = m*(g*l_f + a_x*h_cg)/(2L)``; their sum over
    the four wheels is m*g for any a_x.
    """
    k = vp.mass_kg / (2.0 * vp.wheelbase_m)
    front = k * (vp.g_mps2 * vp.l_rear_m - ax_mps2 * vp.h_cg_m)
    rear = k * (vp.g_mps2 * vp.l_front_m + ax_mps2 * vp.h_cg_m)
    return front, rear


def longitudinal_accel(vp: VehicleParams, speed_mps: Any, mu_front_sum: Any, mu_rear_sum: Any) -> Any:
    """Solve eq. 13 with the load transfer of eqs. 16-17 for a_x (the algebraic loop, exactly).

    ``m*a = -sum(mu_i*F_N,i(a)) - F_a``; with ``S_f = mu_FL + mu_FR`` and ``S_r = mu_RL + mu_RR``
    this is linear in ``a``:
    ``a*(1 - h*(S_f - S_r)/(2L)) = -g*(S_f*l_r + S_r*l_f)/(2L) - F_a/m``.
    """
    two_l = 2.0 * vp.wheelbase_m
    drag = vp.drag_n_per_mps2 * speed_mps * speed_mps / vp.mass_kg
    num = -vp.g_mps2 * (mu_front_sum * vp.l_rear_m + mu_rear_sum * vp.l_front_m) / two_l - drag
    den = 1.0 - vp.h_cg_m * (mu_front_sum - mu_rear_sum) / two_l
    return num / den


def brake_torque(bp: BrakeParams, pressure_pa: Any) -> Any:
    """Eq. 20: T_B = r_r*A_wc*eta_m*B_F*P_B in N*m."""
    return bp.torque_gain_nm_per_pa * pressure_pa


def wheel_accel(vp: VehicleParams, tyre_force_n: Any, brake_torque_nm: Any) -> Any:
    """Eq. 19 with T_D = 0: I_w*omega_dot = R_w*F_t - T_B (while the wheel turns)."""
    return (vp.wheel_radius_m * tyre_force_n - brake_torque_nm) / vp.wheel_inertia_kgm2


def slip_rate(speed_mps: Any, ax_mps2: Any, slip_value: Any, wheel_accel_radps2: Any, radius_m: float) -> Any:
    """Eq. 18 differentiated: d(lambda)/dt = ((1 - lambda)*a_x - R_w*omega_dot)/V_x."""
    v = speed_mps if speed_mps > SLIP_SPEED_EPS_MPS else SLIP_SPEED_EPS_MPS
    return ((1.0 - slip_value) * ax_mps2 - radius_m * wheel_accel_radps2) / v


def yaw_moment(vp: VehicleParams, force_fl_n: Any, force_fr_n: Any, force_rl_n: Any, force_rr_n: Any) -> Any:
    """Yaw moment of the longitudinal tyre forces about the CG in N*m (ISO 8855: z up, + = toward the left).

    The braking forces ``F_t,i = mu_i*F_N,i`` (eq. 15, positive while braking) act rearward at the tyre
    contacts, half a track ``t`` left and right of the centre line: ``M_z = (t/2)*((F_FL + F_RL) -
    (F_FR + F_RR))``.  On split-mu the harder-braking side pulls the car towards it; this is the moment
    the driver must counter-steer.  Lateral tyre forces are outside this longitudinal model.
    """
    return 0.5 * vp.track_m * ((force_fl_n + force_rl_n) - (force_fr_n + force_rr_n))
