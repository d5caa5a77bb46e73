"""The plant: full-car longitudinal dynamics, four wheels, brakes, piezovalves, amplifier, sensors.

:class:`Plant` advances the continuous plant by one control period per :meth:`Plant.step`, with
``PlantParams.substeps`` fixed integrator sub-steps inside.  The integrator is chosen for the
stiffness of these dynamics (docs/model.md, "Integration"):

* pressures and the amplifier: exact exponential updates for inputs held over a sub-step;
* wheels: linearly implicit Euler on each wheel, using the analytic slope of the tyre force,
  ``d(omega_dot)/d(omega) = -R_w^2*F_N*mu'(lambda)/(I_w*V_x)``; this Jacobian reaches 10^4 1/s
  at low speed on a steep mu curve, where explicit schemes need microsecond steps;
* vehicle: the algebraic load-transfer loop is solved exactly (eq. 13 with 16-17), speed and
  distance by the trapezoidal rule.

A wheel cannot turn backwards under a friction brake: a wheel that reaches zero speed stays
locked while the brake torque exceeds the tyre torque (static friction of the pads).

The run ends when the vehicle speed falls below ``STOP_SPEED_MPS``; the last centimetres are
extrapolated at the current deceleration (wheels are locked there, the deceleration is constant).

:func:`derivatives` is the same model as a continuous right-hand side ``f(t, x, u, params)``
(python-control convention) for reference integrations with ``scipy.integrate.solve_ivp``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Final

from plant_sim import dynamics
from plant_sim.amplifier import Amplifier
from plant_sim.inputs import WHEEL_NAMES
from plant_sim.params import PlantParams
from plant_sim.road import WHEEL_IS_REAR, WHEEL_SIDE, RoadProfile, as_profile
from plant_sim.sensors import Accelerometer, PressureSensors, WheelSpeedSensors
from plant_sim.tyre import Surface
from plant_sim.valve import (
    first_order_step,
    flapper_displacement_m,
    linear_valve_step,
    modulator_target_pa,
    nonlinear_valve_step,
    reduced_target_pa,
    stack_stroke_m,
)

STOP_SPEED_MPS = 0.1
WHEELS: Final = WHEEL_NAMES  # wheel order FL, FR, RL, RR (plant_sim.inputs, where names are parsed)


@dataclass(frozen=True, slots=True)
class BrakeManeuver:
    """The driver's input: master-cylinder pressure from the brake onset on.

    ``P_mc(t) = master_pressure_pa * min(1, (t - onset_s)/rise_time_s)`` (a step when rise_time_s = 0).
    160 bar locks every wheel on dry asphalt with the default brake (lock needs ~133 bar front),
    which is the paper's "without controller" case.
    """

    master_pressure_pa: float = 160.0e5
    onset_s: float = 0.0
    rise_time_s: float = 0.0

    def master_pressure(self, t_s: float) -> float:
        if t_s < self.onset_s:
            return 0.0
        if self.rise_time_s <= 0.0:
            return self.master_pressure_pa
        return self.master_pressure_pa * min(1.0, (t_s - self.onset_s) / self.rise_time_s)


@dataclass(slots=True)
class PlantCommand:
    """What the plant receives each control period (from the ECU or a test): stack voltage commands [V]
    and valve modes per wheel (``ABS_PiezoCmd``), the amplifier's output stage on, and the discharge request
    (``ABS_Status.PzDischReq``: the stacks bleed to 0 V, :mod:`plant_sim.amplifier`)."""

    voltage_v: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0])
    modulate: list[bool] = field(default_factory=lambda: [False, False, False, False])
    amp_enable: bool = True
    discharge: bool = False


@dataclass(slots=True)
class PlantSample:
    """Sensor outputs at a sample instant, plus the ground truth the harness may publish."""

    time_s: float = 0.0
    wheel_speed_radps: list[float] = field(default_factory=lambda: [0.0] * 4)
    brake_pressure_pa: list[float] = field(default_factory=lambda: [0.0] * 4)
    stack_voltage_v: list[float] = field(default_factory=lambda: [0.0] * 4)
    amp_discharging: bool = False  # the amplifier discharges the stacks at the ECU's request
    master_pressure_pa: float = 0.0
    accel_mps2: float = 0.0
    pedal_pressed: bool = False
    # ground truth
    speed_mps: float = 0.0
    true_ax_mps2: float = 0.0
    distance_m: float = 0.0
    slip: list[float] = field(default_factory=lambda: [0.0] * 4)
    slip_rate_per_s: list[float] = field(default_factory=lambda: [0.0] * 4)
    true_wheel_speed_radps: list[float] = field(default_factory=lambda: [0.0] * 4)
    true_pressure_pa: list[float] = field(default_factory=lambda: [0.0] * 4)
    normal_load_n: list[float] = field(default_factory=lambda: [0.0] * 4)
    tyre_force_n: list[float] = field(default_factory=lambda: [0.0] * 4)  # mu*F_N, + while braking
    yaw_moment_nm: float = 0.0  # of the longitudinal tyre forces (dynamics.yaw_moment)
    surface_slip_peak: list[float] = field(default_factory=lambda: [0.0] * 4)  # of the road under each wheel
    surface_mu_peak: list[float] = field(default_factory=lambda: [0.0] * 4)


class Plant:
    """The vehicle and its brake system; one :meth:`step` = one control period ``period_s``.

    ``surface`` is one surface for the whole road or a :class:`plant_sim.road.RoadProfile` (segments
    along the road, per side); each wheel brakes on the surface under its own contact point.
    """

    def __init__(
        self,
        params: PlantParams,
        surface: Surface | RoadProfile,
        initial_speed_mps: float,
        maneuver: BrakeManeuver | None = None,
        period_s: float = 1.0e-3,
        seed: int = 0,
        ideal_sensors: bool = True,
    ) -> None:
        if not initial_speed_mps > 0.0 or not math.isfinite(initial_speed_mps):
            raise ValueError(f"initial speed must be a positive number of m/s, got {initial_speed_mps}")
        if not period_s > 0.0:
            raise ValueError("control period must be positive")
        if params.valve.model not in ("first_order", "second_order", "nonlinear"):
            raise ValueError(f"unknown valve model '{params.valve.model}'")
        self.params = params
        self.road = as_profile(surface)
        self.surface = self.road.initial
        # the surface under each wheel and the plant distance at which the next one begins (any wheel)
        self.wheel_surface: list[Surface] = [self.surface] * 4
        self._curves = [self.surface.curve] * 4
        self._slip_peak = [0.0] * 4  # of wheel_surface (cached: Surface.mu_peak evaluates the curve)
        self._mu_peak = [0.0] * 4
        self._switch_m = -math.inf
        self.maneuver = maneuver or BrakeManeuver()
        self.period_s = period_s
        self.h_s = period_s / params.substeps

        vp, valve, unc = params.vehicle, params.valve, params.uncertainty
        self.stack_gain_m_per_v = [
            valve.stack_gain_m_per_v + unc.gamma1[i] * valve.stack_gain_bound_m_per_v for i in range(4)
        ]
        self.stack_offset_m = [
            valve.stack_offset_m + unc.gamma2[i] * valve.stack_offset_bound_m for i in range(4)
        ]

        self.time_s = 0.0
        self.speed_mps = initial_speed_mps
        self.distance_m = 0.0
        self.wheel_speed_radps = [initial_speed_mps / vp.wheel_radius_m] * 4
        self.brake_pressure_pa = [0.0] * 4
        self.load_pressure_pa = [0.0] * 4  # P_L (second-order / nonlinear models)
        p0 = valve.null_pressure_pa
        self.chamber_pa = [[p0, p0] for _ in range(4)]  # P_a, P_b (nonlinear model)
        self.ax_mps2 = 0.0
        self.wheel_accel_radps2 = [0.0] * 4
        self.stopped = False
        self.stop_time_s = math.nan
        self.stop_distance_m = math.nan

        self.amplifier = Amplifier(params.amplifier, self.h_s)
        sp = params.sensors
        self.wss = WheelSpeedSensors(
            sp.wss, seed * 7919 + 1, ideal_sensors, initial_speed_mps / vp.wheel_radius_m, period_s
        )
        self.pressure_sensors = PressureSensors(sp.pressure, seed * 7919 + 2, ideal_sensors, period_s)
        self.accelerometer = Accelerometer(sp.accel, seed * 7919 + 3, ideal_sensors, period_s)
        self._k_b = params.brake.torque_gain_nm_per_pa
        self._slip = [0.0] * 4
        self._fn = [0.0] * 4
        self._p_start = [0.0] * 4
        # folded constants of the first-order valve model (eq. 12) for this run's stack coefficients
        self._kv_pa_per_v = [valve.gain_pa_per_v(a) for a in self.stack_gain_m_per_v]
        self._koff_pa = [valve.offset_pa(0.0, b) for b in self.stack_offset_m]
        self._decay = math.exp(-self.h_s / valve.tau_s)
        self._decay_pt = math.exp(-self.h_s / valve.pass_through_tau_s)
        self._update_surfaces()

    def _update_surfaces(self) -> None:
        """Look up the surface under each wheel at ``distance_m`` (rear contacts a wheelbase behind)."""
        road, x, wb = self.road, self.distance_m, self.params.vehicle.wheelbase_m
        switch = math.inf
        for i in range(4):
            pos = x - wb if WHEEL_IS_REAR[i] else x
            surf = road.surface_at(WHEEL_SIDE[i], pos)
            self.wheel_surface[i] = surf
            self._curves[i] = surf.curve
            self._slip_peak[i] = surf.slip_peak
            self._mu_peak[i] = surf.mu_peak
            nxt = road.next_start_m(WHEEL_SIDE[i], pos)
            switch = min(switch, nxt + (x - pos))
        self._switch_m = switch

    # ------------------------------------------------------------------ integration
    def step(self, cmd: PlantCommand) -> None:
        """Advance one control period with ``cmd`` held (zero-order hold, as a DAC would)."""
        if self.stopped:
            self.time_s += self.period_s
            return
        p = self.params
        vp, valve, curves = p.vehicle, p.valve, self._curves
        r, inertia, k_b = vp.wheel_radius_m, vp.wheel_inertia_kgm2, self._k_b
        h = self.h_s
        omega, pres = self.wheel_speed_radps, self.brake_pressure_pa
        model = valve.model
        tau_pt = valve.pass_through_tau_s
        decay, decay_pt, eta_b = self._decay, self._decay_pt, valve.eta_b
        p_start = self._p_start
        for _ in range(p.substeps):
            t = self.time_s
            self.amplifier.step(cmd.voltage_v, cmd.amp_enable, h, cmd.discharge)
            volts = self.amplifier.voltage_v
            p_mc = self.maneuver.master_pressure(t + h)
            # --- pressures (eq. 12, or eqs. 9-11 / 1-2 and 10)
            for i in range(4):
                p_start[i] = pres[i]
                gain, offset = self.stack_gain_m_per_v[i], self.stack_offset_m[i]
                if model == "first_order":
                    # eq. 12 with the held command; same operations as reduced_target_pa/first_order_step,
                    # with the per-wheel gains and the exponentials folded once in __init__
                    if cmd.modulate[i]:
                        target = self._kv_pa_per_v[i] * volts[i] + (eta_b * p_mc + self._koff_pa[i])
                        if target < 0.0:
                            target = 0.0
                        pres[i] = target + (pres[i] - target) * decay
                    else:
                        pres[i] = p_mc + (pres[i] - p_mc) * decay_pt
                    continue
                x = flapper_displacement_m(valve, stack_stroke_m(volts[i], gain, offset))
                if model == "second_order":
                    self.load_pressure_pa[i] = linear_valve_step(valve, self.load_pressure_pa[i], x, h)
                else:
                    ch = self.chamber_pa[i]
                    ch[0], ch[1] = nonlinear_valve_step(valve, ch[0], ch[1], x, h, substeps=2)
                    self.load_pressure_pa[i] = ch[0] - ch[1]
                if cmd.modulate[i]:
                    target = modulator_target_pa(valve, p_mc, self.load_pressure_pa[i])
                    pres[i] = first_order_step(pres[i], target, valve.brake_line_tau_s, h)
                else:
                    pres[i] = first_order_step(pres[i], p_mc, tau_pt, h)

            # --- tyre forces and the load-transfer loop (eqs. 13-17), each wheel on the road under it
            if self.distance_m >= self._switch_m:
                self._update_surfaces()
            v = self.speed_mps
            v_den = v if v > dynamics.SLIP_SPEED_EPS_MPS else dynamics.SLIP_SPEED_EPS_MPS
            sl = self._slip
            mu0 = mu1 = mu2 = mu3 = 0.0
            for i in range(4):
                sl[i] = (v - r * omega[i]) / v_den
            mu0, mu1 = curves[0].mu(sl[0]), curves[1].mu(sl[1])
            mu2, mu3 = curves[2].mu(sl[2]), curves[3].mu(sl[3])
            ax = dynamics.longitudinal_accel(vp, v, mu0 + mu1, mu2 + mu3)
            fn_f, fn_r = dynamics.normal_loads(vp, ax)
            fn = self._fn
            fn[0] = fn[1] = fn_f
            fn[2] = fn[3] = fn_r
            mus = (mu0, mu1, mu2, mu3)

            # --- wheels (eq. 19), linearly implicit Euler
            for i in range(4):
                w = omega[i]
                tyre_torque = r * mus[i] * fn[i]
                # mean pressure over the sub-step (trapezoid): second-order accurate brake torque
                brake = k_b * 0.5 * (p_start[i] + pres[i])
                if w <= 0.0 and brake >= tyre_torque:
                    self.wheel_accel_radps2[i] = 0.0
                    self.wss.advance(i, 0.0, 0.0, t, h)
                    omega[i] = 0.0
                    continue
                wdot = (tyre_torque - brake) / inertia
                jac = -r * r * fn[i] * curves[i].dmu_dslip(sl[i]) / (inertia * v_den)
                if jac > 0.0:  # unstable branch of the mu curve: do not amplify
                    jac = 0.0
                w_new = w + h * wdot / (1.0 - h * jac)
                if w_new < 0.0:
                    w_new = 0.0
                self.wheel_accel_radps2[i] = (w_new - w) / h
                self.wss.advance(i, w, w_new, t, h)
                omega[i] = w_new

            # --- vehicle (eq. 13)
            self.ax_mps2 = ax
            v_new = v + h * ax
            if v_new <= STOP_SPEED_MPS:
                self._finish(v, ax, t)
                self.time_s = t + h
                return
            self.distance_m += 0.5 * h * (v + v_new)
            self.speed_mps = v_new
            self.time_s = t + h

    def _finish(self, v: float, ax: float, t: float) -> None:
        decel = -ax if ax < -1e-6 else 1e-6
        self.stop_time_s = t + v / decel
        self.stop_distance_m = self.distance_m + v * v / (2.0 * decel)
        self.distance_m = self.stop_distance_m
        self.speed_mps = 0.0
        self.stopped = True
        for i in range(4):
            self.wheel_speed_radps[i] = 0.0

    # ------------------------------------------------------------------ outputs
    def sample(self, out: PlantSample) -> PlantSample:
        """Fill ``out`` with the sensor readings and ground truth at the current instant."""
        vp = self.params.vehicle
        r = vp.wheel_radius_m
        v = self.speed_mps
        t = self.time_s
        out.time_s = t
        out.speed_mps = v
        out.true_ax_mps2 = self.ax_mps2 if not self.stopped else 0.0
        out.distance_m = self.distance_m
        for i in range(4):
            w = self.wheel_speed_radps[i]
            s = dynamics.slip(v, w, r) if v > 0.0 else 0.0
            out.slip[i] = s
            out.slip_rate_per_s[i] = (
                dynamics.slip_rate(v, self.ax_mps2, s, self.wheel_accel_radps2[i], r) if v > 0.0 else 0.0
            )
            out.true_wheel_speed_radps[i] = w
            out.true_pressure_pa[i] = self.brake_pressure_pa[i]
            out.wheel_speed_radps[i] = self.wss.sample(i, w, t)
            out.brake_pressure_pa[i] = self.pressure_sensors.sample(i, self.brake_pressure_pa[i])
            out.stack_voltage_v[i] = self.amplifier.voltage_v[i]
            out.normal_load_n[i] = self._fn[i]
            # tyre force at the sampled slip with the last sub-step's normal load (0 once stopped: no slip)
            out.tyre_force_n[i] = self._curves[i].mu(s) * self._fn[i] if not self.stopped else 0.0
            out.surface_slip_peak[i] = self._slip_peak[i]
            out.surface_mu_peak[i] = self._mu_peak[i]
        f = out.tyre_force_n
        out.yaw_moment_nm = dynamics.yaw_moment(vp, f[0], f[1], f[2], f[3])
        p_mc = self.maneuver.master_pressure(t)
        out.master_pressure_pa = self.pressure_sensors.sample(4, p_mc)
        out.pedal_pressed = p_mc > 2.0e5
        out.accel_mps2 = self.accelerometer.sample(out.true_ax_mps2)
        out.amp_discharging = self.amplifier.discharging
        return out


def derivatives(
    t: float,
    x: list[float],
    u: PlantCommand,
    params: PlantParams,
    surface: Surface | RoadProfile,
    maneuver: BrakeManeuver,
    stack_gain_m_per_v: list[float] | None = None,
    stack_offset_m: list[float] | None = None,
) -> list[float]:
    """Continuous right-hand side f(t, x, u, params) of the first-order-valve plant.

    Same equations as :meth:`Plant.step` (ideal amplifier: V = command), for reference
    integrations with ``scipy.integrate.solve_ivp``.  State: [V, distance, omega x4, P_B x4].
    """
    vp, valve, road = params.vehicle, params.valve, as_profile(surface)
    r = vp.wheel_radius_m
    v = x[0]
    curves = [
        road.surface_at(WHEEL_SIDE[i], x[1] - (vp.wheelbase_m if WHEEL_IS_REAR[i] else 0.0)).curve
        for i in range(4)
    ]
    omega = x[2:6]
    pres = x[6:10]
    gains = stack_gain_m_per_v or [valve.stack_gain_m_per_v] * 4
    offsets = stack_offset_m or [valve.stack_offset_m] * 4
    v_den = v if v > dynamics.SLIP_SPEED_EPS_MPS else dynamics.SLIP_SPEED_EPS_MPS
    mus = [curves[i].mu((v - r * omega[i]) / v_den) for i in range(4)]
    ax = dynamics.longitudinal_accel(vp, v, mus[0] + mus[1], mus[2] + mus[3])
    fn_f, fn_r = dynamics.normal_loads(vp, ax)
    fns = (fn_f, fn_f, fn_r, fn_r)
    p_mc = maneuver.master_pressure(t)
    dx = [ax, v, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    for i in range(4):
        wdot = dynamics.wheel_accel(vp, mus[i] * fns[i], dynamics.brake_torque(params.brake, pres[i]))
        if omega[i] <= 0.0 and wdot < 0.0:
            wdot = 0.0
        dx[2 + i] = wdot
        if u.modulate[i]:
            volt = min(max(u.voltage_v[i], params.amplifier.voltage_min_v), params.amplifier.voltage_max_v)
            target = reduced_target_pa(valve, volt, p_mc, gains[i], offsets[i])
            dx[6 + i] = (target - pres[i]) / valve.tau_s
        else:
            dx[6 + i] = (p_mc - pres[i]) / valve.pass_through_tau_s
    return dx
