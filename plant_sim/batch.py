"""Vectorised plant: many vehicles at once with numpy, the same model as :class:`plant_sim.plant.Plant`.

For Monte Carlo sweeps (``abs-sweep``, ``bench.monte_carlo``).  Every vehicle has its own initial speed
and stack uncertainty (gamma1, gamma2 per wheel, eq. 6) and, through :class:`VehicleSpread`, its own mass,
CG height and position, valve supply pressure and tyre-curve scale; all share the surface, the other
parameters and the control period.  Arrays are laid out ``(4, N)`` for wheel quantities (row = FL, FR,
RL, RR; each row contiguous) and ``(N,)`` for vehicle quantities, so per-vehicle values broadcast onto
the wheel rows.

The integration is the scalar plant's, operation for operation (docs/model.md, section 6): amplifier
clamp/lag/slew, eq. 12 pressures with exact exponential updates (or pass-through), Burckhardt friction,
the exact load-transfer loop (:func:`plant_sim.dynamics.longitudinal_accel`,
:func:`plant_sim.dynamics.normal_loads`), linearly implicit Euler on the wheels with the analytic
``mu'``, static lock of a wheel at zero speed, trapezoidal distance and the extrapolated stop at
``STOP_SPEED_MPS``.  ``tests/test_batch.py`` checks it against the scalar plant run by run.

Scope: the first-order valve model (the paper's and our default), Burckhardt curves (the three built-in
roads) and ideal sensors; measurement noise is added by the caller (:mod:`sim.batch`).  The tone-ring
edge model is not vectorised.  No per-vehicle Python loop: one period costs about 150 numpy operations
on ``(4, N)`` arrays whatever N (the setup loops once per distinct supply pressure).

C port: plant_sim/c/abs_batch_plant.c is this module for one vehicle, operation for operation (used by the
C batch loop of :mod:`sim.batch`, where it is built); this module stays the readable reference and the
fallback, and tests/test_batch.py runs the same checks against both.  Every change to the model is made
in both, in the same commit.  :data:`EXP` is the one transcendental function of the step: numpy's
``np.exp`` (its own SIMD routine on AVX-512 machines, which differs from libm's ``exp``, the one the C and
``math.exp`` use, in the last bit for a few per cent of the arguments); the parity tests set it to libm's
to compare the port bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from plant_sim import dynamics
from plant_sim.params import PlantParams
from plant_sim.plant import STOP_SPEED_MPS, BrakeManeuver
from plant_sim.road import RoadProfile
from plant_sim.tyre import Burckhardt, Surface

FloatArray = np.ndarray[Any, np.dtype[np.float64]]

#: ``EXP(x, out=x)``: the exponential of the tyre curve (np.exp; see the module docstring).
EXP: Callable[..., FloatArray] = np.exp


# deliberate duplicate: a frozen dataclass of optional fields, declarations only (the same shape by nature)
@dataclass(frozen=True, slots=True)
class VehicleSpread:
    """Plant parameters that differ from vehicle to vehicle: (N,) arrays in SI (``None``: PlantParams').

    ``l_front_m`` moves the CG along a fixed wheelbase (``l_rear = wheelbase - l_front``);
    ``supply_pressure_pa`` is the valve's P_s, which sets the valve gain and time constant of eq. 12
    (through :class:`~plant_sim.params.ValveParams`); ``mu_scale`` multiplies mu(slip) (Burckhardt c1 and
    c3: the peak slip stays).
    """

    mass_kg: FloatArray | None = None
    h_cg_m: FloatArray | None = None
    l_front_m: FloatArray | None = None
    supply_pressure_pa: FloatArray | None = None
    mu_scale: FloatArray | None = None


@dataclass(slots=True)
class VehicleArrays:
    """The fields of :class:`~plant_sim.params.VehicleParams` that :mod:`plant_sim.dynamics` reads, per car.

    Its formulas are plain arithmetic on these fields, so (N,) arrays here broadcast onto the vehicles: the
    batch calls the same functions as the scalar plant.
    """

    mass_kg: FloatArray
    h_cg_m: FloatArray
    l_front_m: FloatArray
    l_rear_m: FloatArray
    wheelbase_m: FloatArray
    g_mps2: float
    drag_n_per_mps2: float

    def take(self, index: np.ndarray) -> VehicleArrays:
        return VehicleArrays(self.mass_kg[index], self.h_cg_m[index], self.l_front_m[index],
                             self.l_rear_m[index], self.wheelbase_m[index], self.g_mps2, self.drag_n_per_mps2)


@dataclass(slots=True)
class CurveArrays:
    """A Burckhardt curve per vehicle: ``c1``, ``c3`` (N,) (scaled by mu_scale), ``c2`` shared."""

    c1: FloatArray
    c2: float
    c3: FloatArray

    def take(self, index: np.ndarray) -> CurveArrays:
        return CurveArrays(self.c1[index], self.c2, self.c3[index])


def burckhardt_mu_and_slope(curve: Burckhardt | CurveArrays, slip: FloatArray,
                            c1c2: float | FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
    """``mu(slip)`` and ``mu'(slip)`` of :class:`plant_sim.tyre.Burckhardt` for arrays (one ``exp``).

    Same odd extension to negative slip as the scalar curve; the values agree with it to the last bit
    or two (``np.exp`` vs ``math.exp``).
    """
    a = np.abs(slip)
    e = a * -curve.c2
    EXP(e, out=e)
    m = 1.0 - e
    m *= curve.c1
    a *= curve.c3
    m -= a
    # m >= 0 on [0, 1] for a real tyre curve (mu_lock > 0), so the sign of the slip is the sign of mu
    mu = np.copysign(m, slip, out=m)
    slope = e
    slope *= curve.c1 * curve.c2 if c1c2 is None else c1c2
    slope -= curve.c3
    return mu, slope


def _column(values: FloatArray | None, default: float, n: int, name: str, positive: bool = False
            ) -> FloatArray:
    """A per-vehicle parameter as an (N,) float array (``default`` everywhere when ``values`` is None)."""
    if values is None:
        return np.full(n, float(default))
    x = np.asarray(values, dtype=float)
    if x.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {x.shape}")
    if not np.all(np.isfinite(x)) or (positive and not np.all(x > 0.0)):
        raise ValueError(f"{name} must be finite{' and positive' if positive else ''}")
    return x


def _vehicle_arrays(params: PlantParams, sp: VehicleSpread, n: int) -> VehicleArrays:
    vp = params.vehicle
    l_front = _column(sp.l_front_m, vp.l_front_m, n, "l_front_m", positive=True)
    # a moved CG keeps the wheelbase (as the sweep's cg_to_front_axle: l_rear = wheelbase - l_front)
    l_rear = np.full(n, vp.l_rear_m) if sp.l_front_m is None else vp.wheelbase_m - l_front
    if not np.all(l_rear >= 0.0):
        raise ValueError(f"l_front_m must not exceed the wheelbase {vp.wheelbase_m} m")
    return VehicleArrays(_column(sp.mass_kg, vp.mass_kg, n, "mass_kg", positive=True),
                         _column(sp.h_cg_m, vp.h_cg_m, n, "h_cg_m", positive=True), l_front, l_rear,
                         l_front + l_rear, vp.g_mps2, vp.drag_n_per_mps2)


class BatchPlant:
    """N vehicles braking on one surface; :meth:`step` advances all of them by one control period.

    Attributes (SI): ``speed_mps``, ``distance_m``, ``ax_mps2`` (N,); ``wheel_speed_radps``,
    ``brake_pressure_pa``, ``wheel_accel_radps2``, ``stack_voltage_v`` (4, N); ``stopped`` (N,) bool;
    ``stop_time_s``, ``stop_distance_m`` (N,) NaN until stopped.  ``time_s`` is common to all.
    """

    def __init__(
        self,
        params: PlantParams,
        surface: Surface | RoadProfile,
        initial_speed_mps: FloatArray,
        gamma1: FloatArray,
        gamma2: FloatArray,
        maneuver: BrakeManeuver | None = None,
        period_s: float = 1.0e-3,
        spread: VehicleSpread | None = None,
    ) -> None:
        """``initial_speed_mps`` (N,) in m/s; ``gamma1``, ``gamma2`` (4, N) within [-1, 1] (eq. 6);
        ``spread``: per-vehicle plant parameters (default: all as ``params``)."""
        if params.valve.model != "first_order":
            raise ValueError("the batch plant implements the first-order valve model only")
        if isinstance(surface, RoadProfile):
            if not surface.is_uniform:
                raise ValueError("the batch plant simulates one uniform surface; surface changes and "
                                 "split-mu run in sim.offline / the plant process (plant_sim.plant.Plant)")
            surface = surface.initial
        if not isinstance(surface.curve, Burckhardt):
            raise ValueError("the batch plant implements Burckhardt curves only")
        v0 = np.asarray(initial_speed_mps, dtype=float)
        g1 = np.asarray(gamma1, dtype=float)
        g2 = np.asarray(gamma2, dtype=float)
        n = v0.shape[0]
        if g1.shape != (4, n) or g2.shape != (4, n):
            raise ValueError(f"gamma1 and gamma2 must have shape (4, {n})")
        if not (np.all(np.abs(g1) <= 1.0) and np.all(np.abs(g2) <= 1.0)):
            raise ValueError("stack uncertainty ratios must be within [-1, 1]")
        if not np.all(v0 > 0.0):
            raise ValueError("initial speeds must be positive")
        sp = spread or VehicleSpread()
        self.params = params
        self.surface = surface
        self.maneuver = maneuver or BrakeManeuver()
        self.period_s = period_s
        self.h_s = period_s / params.substeps
        self.vehicle = _vehicle_arrays(params, sp, n)
        ms = _column(sp.mu_scale, 1.0, n, "mu_scale", positive=True)
        c = surface.curve
        self.curve = CurveArrays(c.c1 * ms, c.c2, c.c3 * ms)
        valve = params.valve
        # a = a_hat + gamma1*phi1, b = b_hat + gamma2*phi2 (eq. 6), as Plant.__init__
        stack_gain = valve.stack_gain_m_per_v + g1 * valve.stack_gain_bound_m_per_v
        stack_offset = valve.stack_offset_m + g2 * valve.stack_offset_bound_m
        self.valve_gain_pa_per_v = np.empty((4, n))  # K_v per wheel and vehicle (eq. 12)
        # stack part of P_off (eq. 12): valve.offset_pa(p_mc, b) = eta_B*p_mc + this
        self.stack_offset_pa = np.empty((4, n))
        # eq. 12 decay factor of the first-order valve per sub-step (its tau depends on P_s)
        self.decay_modulate = np.empty(n)
        supply = _column(sp.supply_pressure_pa, valve.supply_pressure_pa, n, "supply_pressure_pa", True)
        for ps in np.unique(supply).tolist():  # the scalar ValveParams formulas, once per distinct P_s
            vv = valve if ps == valve.supply_pressure_pa else replace(valve, supply_pressure_pa=ps)
            at = supply == ps
            self.valve_gain_pa_per_v[:, at] = vv.gain_pa_per_v(stack_gain[:, at])
            self.stack_offset_pa[:, at] = vv.offset_pa(0.0, stack_offset[:, at])
            self.decay_modulate[at] = math.exp(-self.h_s / vv.tau_s)
        self.time_s = 0.0
        self.speed_mps = v0.copy()
        self.distance_m = np.zeros(n)
        self.wheel_speed_radps = np.tile(v0 / params.vehicle.wheel_radius_m, (4, 1))
        self.brake_pressure_pa = np.zeros((4, n))
        self.stack_voltage_v = np.zeros((4, n))
        self.wheel_accel_radps2 = np.zeros((4, n))
        self.ax_mps2 = np.zeros(n)
        self.stopped = np.zeros(n, dtype=bool)
        self.stop_time_s = np.full(n, math.nan)
        self.stop_distance_m = np.full(n, math.nan)
        amp = params.amplifier
        self.lag_alpha = 1.0 - math.exp(-self.h_s / amp.lag_tau_s)
        # constants of the sub-step (the C port reads the same attributes): slew per sub-step and the
        # eq. 12 decay factor of the pass-through
        self.max_dv_v = amp.slew_rate_vps * self.h_s
        self.decay_pass_through = math.exp(-self.h_s / valve.pass_through_tau_s)
        self._fn = np.empty((4, n))

    @property
    def size(self) -> int:
        """Number of vehicles currently simulated."""
        return int(self.speed_mps.shape[0])

    def keep(self, index: np.ndarray) -> None:
        """Drop every vehicle not in ``index`` (stopped ones), so later periods cost less."""
        for name in ("speed_mps", "distance_m", "ax_mps2", "stopped", "stop_time_s", "stop_distance_m",
                     "decay_modulate"):
            setattr(self, name, getattr(self, name)[index])
        self.vehicle = self.vehicle.take(index)
        self.curve = self.curve.take(index)
        for name in ("wheel_speed_radps", "brake_pressure_pa", "stack_voltage_v", "wheel_accel_radps2",
                     "valve_gain_pa_per_v", "stack_offset_pa"):
            setattr(self, name, getattr(self, name)[:, index])
        self._fn = np.empty((4, index.shape[0]))

    def master_pressure(self, t_s: float) -> float:
        """Master-cylinder pressure at ``t_s`` (common to all vehicles), Pa."""
        return self.maneuver.master_pressure(t_s)

    def step(self, voltage_v: FloatArray, modulate: np.ndarray) -> np.ndarray:
        """Advance one control period with the commands (4, N) held; returns the vehicles stopped in it."""
        p = self.params
        valve, amp, curve, va = p.valve, p.amplifier, self.curve, self.vehicle
        r, inertia, h = p.vehicle.wheel_radius_m, p.vehicle.wheel_inertia_kgm2, self.h_s
        k_b = p.brake.torque_gain_nm_per_pa
        max_dv = self.max_dv_v
        cmd = np.clip(voltage_v, amp.voltage_min_v, amp.voltage_max_v)
        # held over the period: pick the time constant per wheel once (first_order_step's factor)
        decay = np.where(modulate, self.decay_modulate, self.decay_pass_through)
        newly = np.zeros(self.size, dtype=bool)
        fn = self._fn
        c1c2 = curve.c1 * curve.c2
        jac_k = -r * r
        for _ in range(p.substeps):
            t = self.time_s
            # --- amplifier: lag towards the clamped command, slew-limited (plant_sim.amplifier)
            volts = self.stack_voltage_v
            dv = cmd - volts
            dv *= self.lag_alpha
            dv += volts
            dv -= volts
            np.minimum(dv, max_dv, out=dv)
            np.maximum(dv, -max_dv, out=dv)
            volts = volts + dv
            self.stack_voltage_v = volts
            p_mc = self.maneuver.master_pressure(t + h)
            # --- pressures, eq. 12 (exact update for the held target) or pass-through
            pres0 = self.brake_pressure_pa
            target = self.valve_gain_pa_per_v * volts
            target += valve.eta_b * p_mc + self.stack_offset_pa  # valve.offset_pa(p_mc, b), b precomputed
            np.maximum(target, 0.0, out=target)
            target = np.where(modulate, target, p_mc)
            pres = pres0 - target
            pres *= decay
            pres += target
            self.brake_pressure_pa = pres
            # --- tyre forces and the load-transfer loop (eqs. 13-17)
            v = self.speed_mps
            v_den = np.maximum(v, dynamics.SLIP_SPEED_EPS_MPS)
            omega = self.wheel_speed_radps
            sl = r * omega
            np.subtract(v, sl, out=sl)
            sl /= v_den
            mu, slope = burckhardt_mu_and_slope(curve, sl, c1c2)
            # the dynamics formulas on per-vehicle fields (VehicleArrays: same arithmetic, (N,) broadcast)
            ax = dynamics.longitudinal_accel(va, v, mu[0] + mu[1], mu[2] + mu[3])  # type: ignore[arg-type]
            fn_f, fn_r = dynamics.normal_loads(va, ax)  # type: ignore[arg-type]
            fn[0] = fn_f
            fn[1] = fn_f
            fn[2] = fn_r
            fn[3] = fn_r
            # --- wheels (eq. 19), linearly implicit Euler; a wheel at rest stays locked while the
            # brake torque exceeds the tyre torque (static pad friction)
            tyre = r * mu
            tyre *= fn
            brake = pres0 + pres
            brake *= k_b * 0.5  # mean pressure over the sub-step
            wdot = tyre - brake
            wdot /= inertia  # eq. 19 in Plant.step's operation order
            jac = jac_k * fn
            jac *= slope
            jac /= inertia * v_den
            np.minimum(jac, 0.0, out=jac)  # unstable branch of the mu curve: do not amplify
            jac *= -h
            jac += 1.0
            w_new = h * wdot
            w_new /= jac
            w_new += omega
            np.maximum(w_new, 0.0, out=w_new)
            locked = omega <= 0.0
            if locked.any():
                locked &= brake >= tyre
                w_new[locked] = 0.0
            acc = w_new - omega
            acc /= h
            self.wheel_accel_radps2 = acc
            self.wheel_speed_radps = w_new
            # --- vehicle (eq. 13); the stop is extrapolated at the current deceleration
            self.ax_mps2 = ax
            v_new = v + h * ax
            stop = v_new <= STOP_SPEED_MPS
            if stop.any():
                stop &= ~self.stopped
                decel = np.where(ax < -1e-6, -ax, 1e-6)
                self.stop_time_s = np.where(stop, t + v / decel, self.stop_time_s)
                dist = self.distance_m + v * v / (2.0 * decel)
                self.stop_distance_m = np.where(stop, dist, self.stop_distance_m)
                self.stopped = self.stopped | stop
                newly |= stop
                run = ~self.stopped
                self.distance_m = np.where(run, self.distance_m + 0.5 * h * (v + v_new), self.distance_m)
                self.speed_mps = np.where(run, v_new, v)
            else:
                self.distance_m = self.distance_m + 0.5 * h * (v + v_new)
                self.speed_mps = v_new
            self.time_s = t + h
        return newly
