"""Batch closed loop for Monte Carlo: N vehicles, the vectorised plant and a vectorised copy of the ECU law.

The ECU core (:mod:`controller.core`) stays pure Python and allocation-free; it is not numpy-fied.  For
thousands of stops per second this module runs the same control law on arrays, per period T:

1. sample the batch plant (:class:`plant_sim.batch.BatchPlant`) at t_k: ideal sensors (the paper's
   case: the harness's true speed and slip rate) plus optional white measurement noise on the wheel
   speeds, brake and master-cylinder pressures and the accelerometer;
2. :class:`BatchController` computes the commands, calling the core's own SMC formulas
   (:func:`controller.core.smc.control_gain`, :func:`~controller.core.smc.drift_term`,
   :func:`~controller.core.smc.surface`) with numpy arrays; the few core functions that branch on
   scalars (``sat``, ``boundary_layer``, ``smc_voltage``, the activation and watchdog logic of
   :func:`controller.core.step.step`) are restated here with ``np.where`` and checked against the
   scalar ones in tests/test_batch.py;
3. the plant integrates [t_k, t_k+1) with the commands held; vehicles that stopped are dropped.

Noise-free, the result equals :func:`sim.offline.run` with ideal sensing run by run (stopping distance
within 1e-9 relative in tests/test_batch.py).  Not covered: realistic sensing (tone rings, reference-speed
estimation, observer) and the second-order / nonlinear valve models.

Per vehicle the run also records the slip RMS error (as :mod:`sim.offline`: t >= 0.3 s, V >= 2 m/s)
and the margin of the SMC robustness condition, eq. 33 (docs/model.md section 7):
``K_eff - (|Delta f| + |Delta g| |f'| + eta)/(1 - |Delta g|)`` with this vehicle's own stack errors,
``|Delta g| = |gamma1| phi1/a_hat``, ``|Delta f| = R K_B |gamma2| (A1/A2)(C2/C1)(l2/l1) phi2/(I V tau)``,
``f' = C e2``, ``eta = 1 % of K`` and ``K_eff = K/(1 + C T/2)`` (the discrete-time reaching gain), on
every wheel the ABS modulates.  The condition held for a stop when its minimum margin is positive.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controller.core import smc
from controller.core.params import ControllerParams, Derived, NominalPlant, RoadCalibration
from plant_sim.batch import BatchPlant, FloatArray
from plant_sim.params import PlantParams
from plant_sim.plant import BrakeManeuver
from plant_sim.tyre import Surface
from sim.offline import MAX_SIM_TIME_S, SLIP_RMS_MIN_SPEED_MPS, SLIP_RMS_START_S, road_calibration


@dataclass(frozen=True, slots=True)
class _ArrayRoad:
    """:class:`RoadCalibration` whose ``dmu_dslip`` accepts arrays (same formula, ``np.exp``)."""

    target_slip: float
    c1: float
    c2: float
    c3: float

    def dmu_dslip(self, slip: FloatArray) -> FloatArray:
        return self.c1 * self.c2 * np.exp(-self.c2 * np.abs(slip)) - self.c3


@dataclass(frozen=True, slots=True)
class _ArrayParams:
    """The part of :class:`ControllerParams` that ``smc.drift_term`` reads, with an array-friendly road."""

    plant: NominalPlant
    road: _ArrayRoad
    derived: Derived


def sat(x: FloatArray) -> FloatArray:
    """:func:`controller.core.smc.sat` for arrays."""
    return np.clip(x, -1.0, 1.0)


def boundary_layer(p: ControllerParams, speed_mps: FloatArray) -> FloatArray:
    """:func:`controller.core.smc.boundary_layer` for arrays: Phi widened as knee/V below the knee."""
    factor = np.minimum(p.boundary_layer_knee_mps / speed_mps, p.boundary_layer_max_factor)
    return np.where(
        speed_mps < p.boundary_layer_knee_mps, p.boundary_layer_per_s * factor, p.boundary_layer_per_s
    )


def smc_voltage(
    p: ControllerParams, s: FloatArray, slip_rate: FloatArray, f: FloatArray, g: FloatArray, phi: FloatArray
) -> FloatArray:
    """:func:`controller.core.smc.smc_voltage` for arrays (eq. 32 or its discrete-time realisation), V."""
    feedback = (p.c_lambda_per_s * slip_rate + p.k_lambda_per_s2 * sat(s / phi)) * p.derived.reach_scale
    return np.where(g > 1.0e-9, (-f - feedback) / np.where(g > 1.0e-9, g, 1.0), 0.0)


class BatchController:
    """The ECU law of :func:`controller.core.step.step` (ideal sensing) for N vehicles at once.

    State arrays mirror :class:`controller.core.types.State`: ``armed``, ``braking`` (N,) bool;
    ``handed_back`` (4, N) bool; ``underbrake_s``, ``voltage_v`` (4, N).
    """

    def __init__(self, params: ControllerParams, n: int) -> None:
        if not params.ideal_sensing:
            raise ValueError("the batch controller implements ideal sensing only")
        params.validate()
        self.p = params
        r = params.road
        self._pa = _ArrayParams(params.plant, _ArrayRoad(r.target_slip, r.c1, r.c2, r.c3), params.derived)
        self.armed = np.zeros(n, dtype=bool)
        self.braking = np.zeros(n, dtype=bool)
        self.handed_back = np.zeros((4, n), dtype=bool)
        self.underbrake_s = np.zeros((4, n))
        self.voltage_v = np.zeros((4, n))
        self.modulate = np.zeros((4, n), dtype=bool)
        self.valve_error_pa = np.zeros((4, n))
        self.pressure_prev_pa = np.zeros((4, n))
        self.modulated_prev = np.zeros((4, n), dtype=bool)
        self.master_prev_pa = np.zeros(n)
        self._decay = math.exp(-params.period_s / params.plant.valve_tau_s)
        self._fn = np.empty((4, n))

    def keep(self, index: np.ndarray) -> None:
        """Drop every vehicle not in ``index``."""
        self.armed, self.braking = self.armed[index], self.braking[index]
        self.master_prev_pa = self.master_prev_pa[index]
        for name in (
            "handed_back",
            "underbrake_s",
            "voltage_v",
            "modulate",
            "valve_error_pa",
            "pressure_prev_pa",
            "modulated_prev",
        ):
            setattr(self, name, getattr(self, name)[:, index])
        self._fn = np.empty((4, index.shape[0]))

    def step(
        self,
        wheel_speed_radps: FloatArray,
        brake_pressure_pa: FloatArray,
        accel_mps2: FloatArray,
        master_pressure_pa: FloatArray,
        pedal: np.ndarray,
        true_speed_mps: FloatArray,
        true_slip_rate_per_s: FloatArray,
    ) -> tuple[FloatArray, np.ndarray, FloatArray]:
        """One period; returns ``(voltage_v, modulate, slip)`` (4, N), slip being the ECU's estimate."""
        p, n = self.p, self.p.plant
        r = n.wheel_radius_m
        ax = np.where((accel_mps2 >= -p.max_accel_mps2) & (accel_mps2 <= p.max_accel_mps2), accel_mps2, 0.0)
        # reference speed, ideal sensing: the harness's true speed when plausible, else the fastest wheel
        w_max = p.max_speed_mps / r
        plausible_w = np.where(wheel_speed_radps <= w_max, wheel_speed_radps, 0.0)
        fastest = np.maximum(plausible_w.max(axis=0), 0.0) * r
        plausible_v = (true_speed_mps >= 0.0) & (true_speed_mps <= p.max_speed_mps)
        speed = np.where(plausible_v, true_speed_mps, fastest)
        speed = np.minimum(speed, p.max_speed_mps)
        v_model = np.maximum(speed, p.min_model_speed_mps)
        lam = np.where(speed <= 0.0, 0.0, (speed - r * wheel_speed_radps) / v_model)
        lam_dot = true_slip_rate_per_s

        # activation (step.py): armed on the braking edge above abs_on, disarmed on release / below abs_off
        p_mc = np.where(
            (master_pressure_pa >= 0.0) & (master_pressure_pa <= p.max_pressure_pa), master_pressure_pa, 0.0
        )
        brake_on = pedal | (master_pressure_pa > p.brake_on_pressure_pa)
        self.armed = (self.armed | (brake_on & ~self.braking & (speed > p.abs_on_speed_mps))) & ~(
            ~brake_on | (speed < p.abs_off_speed_mps)
        )
        self.braking = brake_on

        # nominal normal loads from the measured deceleration (eqs. 16-17, ECU calibration)
        k = n.mass_kg / (2.0 * (n.l_front_m + n.l_rear_m))
        fn = self._fn
        fn[0] = k * (n.g_mps2 * n.l_rear_m - ax * n.h_cg_m)
        fn[1] = fn[0]
        fn[2] = k * (n.g_mps2 * n.l_front_m + ax * n.h_cg_m)
        fn[3] = fn[2]
        g = smc.control_gain(p, v_model)
        phi = boundary_layer(p, v_model)
        usable = (
            (wheel_speed_radps >= 0.0)
            & (wheel_speed_radps <= w_max)
            & (brake_pressure_pa >= 0.0)
            & (brake_pressure_pa <= p.max_pressure_pa)
        )

        # under-braking watchdog (step.py): hand a wheel back to conventional braking
        target_slip = p.road.target_slip
        hb = np.where(self.armed, self.handed_back & ~(lam > target_slip), False)
        ub = np.where(self.armed, self.underbrake_s, 0.0)
        active = usable & self.armed & ~hb
        under = (lam < p.underbrake_slip_ratio * target_slip) & (brake_pressure_pa < n.eta_b * p_mc)
        ub = np.where(active, np.where(under, ub + p.period_s, 0.0), ub)
        trip = active & (ub > p.underbrake_timeout_s)
        self.handed_back = hb | trip
        self.underbrake_s = np.where(trip, 0.0, ub)
        active &= ~trip

        # valve-model error estimate (estimator.valve_model_error): stack uncertainty seen in P_B
        if p.valve_error_filter_s > 0.0:
            decay = self._decay
            update = active & self.modulated_prev
            tgt = np.maximum(
                n.valve_gain_pa_per_v * self.voltage_v + n.eta_b * self.master_prev_pa + n.valve_offset_pa,
                0.0,
            )
            pred = tgt + (self.pressure_prev_pa - tgt) * decay
            sample = np.clip(
                (brake_pressure_pa - pred) / (1.0 - decay), -p.valve_error_max_pa, p.valve_error_max_pa
            )
            k_f = p.period_s / p.valve_error_filter_s
            self.valve_error_pa = np.where(
                update, self.valve_error_pa + (sample - self.valve_error_pa) * k_f, self.valve_error_pa
            )
            self.pressure_prev_pa = np.array(brake_pressure_pa, dtype=float)
        self.modulated_prev = active
        self.master_prev_pa = p_mc

        sv = smc.surface(p, lam, lam_dot)
        f = smc.drift_term(
            self._pa,
            v_model,
            ax,
            lam,
            lam_dot,
            fn,
            brake_pressure_pa,
            p_mc,  # type: ignore[arg-type]
            self.valve_error_pa,
        )
        target = np.where(active, smc_voltage(p, sv, lam_dot, f, g, phi), 0.0)
        target = np.where(np.isnan(target), 0.0, target)
        target = np.clip(target, p.voltage_min_v, p.voltage_max_v)
        prev = self.voltage_v
        max_step = p.slew_rate_vps * p.period_s
        hi, lo = prev + max_step, prev - max_step
        self.voltage_v = np.where(target > hi, hi, np.where(target < lo, lo, target))
        self.modulate = active
        return self.voltage_v, active, lam


@dataclass(slots=True)
class BatchResult:
    """Per-vehicle figures of one batch (arrays of length N, in the input order)."""

    stop_distance_m: FloatArray
    stop_time_s: FloatArray
    stopped: np.ndarray
    slip_rms: FloatArray  # (4, N), true slip vs the target
    robust_margin_per_s2: FloatArray  # min over the stop of K_eff - eq. 33 bound (NaN: never modulated)
    periods: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def robust_held(self) -> np.ndarray:
        """True where eq. 33 held at every checked instant of the stop."""
        return ~(self.robust_margin_per_s2 <= 0.0)


def run_batch(
    surface: Surface,
    initial_speed_mps: FloatArray,
    gamma1: FloatArray | None = None,
    gamma2: FloatArray | None = None,
    noise_scale: FloatArray | None = None,
    plant: PlantParams | None = None,
    ecu: ControllerParams | None = None,
    maneuver: BrakeManeuver | None = None,
    seed: int = 0,
    wheel_noise_radps: float = 0.05,
    pressure_noise_pa: float = 0.2e5,
    accel_noise_mps2: float = 0.05,
    progress: Callable[[int], None] | None = None,
) -> BatchResult:
    """Simulate N controlled stops on ``surface`` at once.

    ``initial_speed_mps`` (N,) m/s; ``gamma1``, ``gamma2`` (4, N) stack uncertainty (default 0);
    ``noise_scale`` (N,) multiplies the white-noise standard deviations ``wheel_noise_radps``,
    ``pressure_noise_pa`` (brake and master cylinder) and ``accel_noise_mps2`` (default 0: noise-free);
    ``progress(k)`` is called with the number of vehicles that stopped in each period.
    """
    v0 = np.asarray(initial_speed_mps, dtype=float)
    n_all = v0.shape[0]
    g1 = np.zeros((4, n_all)) if gamma1 is None else np.asarray(gamma1, dtype=float)
    g2 = np.zeros((4, n_all)) if gamma2 is None else np.asarray(gamma2, dtype=float)
    pp = plant or PlantParams()
    man = maneuver or BrakeManeuver()
    base = ecu or ControllerParams().for_road(road_calibration(surface))
    from dataclasses import replace

    p = replace(base, ideal_sensing=True)
    bp = BatchPlant(pp, surface, v0, g1, g2, man, period_s=p.period_s)
    ctl = BatchController(p, n_all)
    rng = np.random.default_rng(seed)
    noise = None if noise_scale is None else np.asarray(noise_scale, dtype=float)
    if noise is not None and not np.any(noise > 0.0):
        noise = None

    # Per-vehicle columns of the running batch, compacted together with the plant and controller.
    ids = np.arange(n_all)
    target = surface.slip_peak
    sq_err = np.zeros((4, n_all))
    count = np.zeros(n_all)
    margin = np.full(n_all, math.inf)
    modulated = np.zeros(n_all, dtype=bool)
    out_dist = np.full(n_all, math.nan)
    out_time = np.full(n_all, math.nan)
    out_stopped = np.zeros(n_all, dtype=bool)
    out_sq = np.zeros((4, n_all))
    out_count = np.zeros(n_all)
    out_margin = np.full(n_all, math.inf)
    out_mod = np.zeros(n_all, dtype=bool)
    sc = noise

    # eq. 33 terms that depend only on the vehicle's stack errors
    nom = p.plant
    dg = nom.gain_uncertainty * np.abs(g1)  # |Delta g| = |gamma1| phi1/a_hat
    df_v = (
        nom.wheel_radius_m
        * nom.brake_gain_nm_per_pa
        * nom.offset_uncertainty_pa
        * np.abs(g2)
        / (nom.wheel_inertia_kgm2 * nom.valve_tau_s)
    )  # |Delta f| * V
    inv_1_dg = 1.0 / (1.0 - dg)
    eta = 0.01 * p.k_lambda_per_s2
    k_eff = p.k_lambda_per_s2 / (1.0 + p.reaching_delay_factor * p.c_lambda_per_s * p.period_s)
    c_lam = p.c_lambda_per_s
    r = pp.vehicle.wheel_radius_m
    n_max = int(MAX_SIM_TIME_S / p.period_s)
    eps = 0.05  # plant_sim.dynamics.SLIP_SPEED_EPS_MPS
    rms_start = man.onset_s + SLIP_RMS_START_S
    pending = 0  # stopped vehicles still in the arrays (dropped in bulk: compaction is not free)
    k = 0

    def flush(index: np.ndarray) -> None:
        out_sq[:, ids[index]] = sq_err[:, index]
        out_count[ids[index]] = count[index]
        out_margin[ids[index]] = margin[index]
        out_mod[ids[index]] = modulated[index]

    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        while k < n_max and pending < bp.size:
            t = bp.time_s
            v = bp.speed_mps
            omega = bp.wheel_speed_radps
            ax = bp.ax_mps2
            m = bp.size
            # ground truth as Plant.sample: slip (eq. 18) and slip rate from the last sub-step
            v_den = np.maximum(v, eps)
            slip = (v - r * omega) / v_den
            slip_rate = ((1.0 - slip) * ax - r * bp.wheel_accel_radps2) / v_den
            p_mc = bp.master_pressure(t)
            w_meas, p_meas, a_meas = omega, bp.brake_pressure_pa, ax
            mc_meas = np.full(m, p_mc)
            if sc is not None:
                w_meas = omega + (wheel_noise_radps * sc) * rng.standard_normal((4, m), dtype=np.float32)
                p_meas = p_meas + (pressure_noise_pa * sc) * rng.standard_normal((4, m), dtype=np.float32)
                a_meas = ax + (accel_noise_mps2 * sc) * rng.standard_normal(m, dtype=np.float32)
                mc_meas += (pressure_noise_pa * sc) * rng.standard_normal(m, dtype=np.float32)
            pedal = np.full(m, p_mc > 2.0e5)
            volts, mod, _ = ctl.step(w_meas, p_meas, a_meas, mc_meas, pedal, v, slip_rate)
            # figures of the stop at t_k (sim.offline: slip error after 0.3 s above 2 m/s)
            if t >= rms_start:
                win = v >= SLIP_RMS_MIN_SPEED_MPS
                e = slip - target
                e *= e
                e *= win
                sq_err += e
                count += win
                check = mod & win
                if check.any():
                    bound = np.abs(c_lam * slip_rate)
                    bound *= dg
                    bound += df_v / v_den
                    bound += eta
                    bound *= inv_1_dg
                    np.subtract(k_eff, bound, out=bound)
                    bound[~check] = math.inf
                    np.minimum(margin, bound.min(axis=0), out=margin)
                    modulated |= check.any(axis=0)
            newly = bp.step(volts, mod)
            k += 1
            if newly.any():
                done = ids[newly]
                out_dist[done] = bp.stop_distance_m[newly]
                out_time[done] = bp.stop_time_s[newly] - man.onset_s
                out_stopped[done] = True
                pending += int(done.shape[0])
                if progress is not None:
                    progress(int(done.shape[0]))
                if pending >= max(1, bp.size // 16):
                    flush(np.nonzero(bp.stopped)[0])
                    keep = np.nonzero(~bp.stopped)[0]
                    bp.keep(keep)
                    ctl.keep(keep)
                    ids = ids[keep]
                    sq_err, count = sq_err[:, keep], count[keep]
                    margin, modulated = margin[keep], modulated[keep]
                    dg, df_v, inv_1_dg = dg[:, keep], df_v[:, keep], inv_1_dg[:, keep]
                    sc = None if sc is None else sc[keep]
                    pending = 0
    flush(np.arange(bp.size))
    running = ~bp.stopped
    if running.any():  # not stopped within MAX_SIM_TIME_S: distance so far, as sim.offline
        out_dist[ids[running]] = bp.distance_m[running]
        out_time[ids[running]] = bp.time_s
    with np.errstate(invalid="ignore", divide="ignore"):
        slip_rms = np.sqrt(out_sq / out_count)
    margin = np.where(out_mod, out_margin, math.nan)
    return BatchResult(out_dist, out_time, out_stopped, slip_rms, margin, periods=k)


def calibration_for(surface: Surface) -> RoadCalibration:
    """The ECU road calibration the batch uses for ``surface`` (as :func:`sim.offline.road_calibration`)."""
    return road_calibration(surface)
