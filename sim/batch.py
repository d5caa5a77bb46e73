"""Batch closed loop for Monte Carlo: N vehicles, the vectorised plant and the controller core, per period T.

The control law exists in exactly two forms, the Python reference (:mod:`controller.core`) and its C port
(controller/core/c/abs_core.c); this module restates none of it. Per period:

1. sample the batch plant (:class:`plant_sim.batch.BatchPlant`) at t_k: ideal sensors (the paper's
   case: the harness's true speed and slip rate) plus optional white measurement noise on the wheel
   speeds, brake and master-cylinder pressures and the accelerometer;
2. :class:`BatchController` steps the core for every vehicle: with the compiled core one C loop over N
   ``abs_core_*_t`` structs (:func:`controller.core._ccore.step_batch`, the structs held in numpy
   structured arrays laid out by the extension), else the scalar Python core once per vehicle (the
   fallback where nothing was compiled; same results bit for bit, about 100x slower);
3. the plant integrates [t_k, t_k+1) with the commands held; vehicles that stopped are dropped.

Noise-free, a stop equals :func:`sim.offline.run` with ideal sensing run by run (stopping distance within
1e-9 relative in tests/test_batch.py: the plants agree to rounding, the controllers exactly). Not covered:
realistic sensing (the tone-ring model is not vectorised) and the second-order / nonlinear valve models.

Per vehicle the run also records

* the slip RMS error per wheel, the one metric of :mod:`sim.offline` (:func:`sim.offline.slip_rms_window`):
  the true slip against the road's peak slip, over the periods from ``SLIP_RMS_START_S`` = 0.3 s after
  brake onset while the vehicle is faster than ``SLIP_RMS_MIN_SPEED_MPS`` = 2 m/s;
* the margin of the SMC robustness condition, eq. 33 (docs/model.md section 7):
  ``K_eff - (|Delta f| + |Delta g| |f'| + eta)/(1 - |Delta g|)`` with this vehicle's own stack errors,
  ``|Delta g| = |gamma1| phi1/a_hat``, ``|Delta f| = R K_B |gamma2| (A1/A2)(C2/C1)(l2/l1) phi2/(I V tau)``,
  ``f' = C e2``, ``eta = 1 % of K`` and ``K_eff = K/(1 + alpha C T)`` (the reaching gain of the discrete
  realisation, ``ControllerParams.derived.reach_scale``; alpha = ``reaching_delay_factor`` = 2 by
  default), on every wheel the ABS modulates. The condition held for a stop when its minimum margin is
  positive.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from controller.core import backend
from controller.core.params import ControllerParams, RoadCalibration
from plant_sim.batch import BatchPlant, FloatArray
from plant_sim.params import PlantParams
from plant_sim.plant import BrakeManeuver
from plant_sim.tyre import Surface
from sim.offline import MAX_SIM_TIME_S, SLIP_RMS_MIN_SPEED_MPS, road_calibration, slip_rms_window

_KIND_DTYPES = {"B": np.uint8, "I": np.uint32}
# Input flags the batch never clears: every sensor of the batch plant is valid, ground truth included.
_VALID_FLAGS = ("wheel_speed_valid", "pressure_valid", "accel_valid", "master_valid", "truth_valid")


def struct_dtype(core: backend.Core, kind: str) -> np.dtype:
    """numpy structured dtype laid out exactly as the C struct ``kind`` (``"state"``, ``"inputs"``, ...)."""
    assert core.module is not None
    size, rows = core.module.layout()[kind]
    real = np.float32 if core.real == "float32" else np.float64
    formats = [(real if k == "r" else _KIND_DTYPES[k], (count,)) if count > 1 else (real if k == "r" else
               _KIND_DTYPES[k]) for _, _, k, count in rows]
    return np.dtype({"names": [r[0] for r in rows], "formats": formats, "offsets": [r[1] for r in rows],
                     "itemsize": size})


class BatchController:
    """The controller core (:func:`controller.core.step.step`, ideal sensing) for N vehicles.

    ``core_backend`` as :func:`controller.core.backend.core` (default: the compiled core where built).
    On a compiled core the N states, inputs and outputs are numpy structured arrays (``states``,
    ``inputs``, ``outputs``) stepped by one ``step_batch`` call; on the Python core, lists of the scalar
    objects stepped one by one.
    """

    def __init__(self, params: ControllerParams, n: int, core_backend: str | None = None) -> None:
        if not params.ideal_sensing:
            raise ValueError("the batch controller implements ideal sensing only")
        params.validate()
        self.p = params
        self.core = backend.core(core_backend)
        self._cp = self.core.params(params)
        self.n = n
        if self.core.compiled:
            self.states = np.zeros(n, struct_dtype(self.core, "state"))  # == abs_core_init(): all zero
            self.inputs = np.zeros(n, struct_dtype(self.core, "inputs"))
            self.outputs = np.zeros(n, struct_dtype(self.core, "outputs"))
            for name in _VALID_FLAGS:
                self.inputs[name] = 1
        else:
            c = self.core
            self._scalar = [(c.State(), c.Inputs(), c.Outputs()) for _ in range(n)]
            for _, inp, _ in self._scalar:
                for name in _VALID_FLAGS:
                    if name in ("wheel_speed_valid", "pressure_valid"):
                        arr = getattr(inp, name)
                        for i in range(4):
                            arr[i] = 1
                    else:
                        setattr(inp, name, 1)
            self._volts = np.zeros((4, n))
            self._mod = np.zeros((4, n), dtype=bool)

    def keep(self, index: np.ndarray) -> None:
        """Drop every vehicle not in ``index``."""
        if self.core.compiled:
            self.states = self.states[index]
            self.inputs = self.inputs[index]
            self.outputs = self.outputs[index]
        else:
            self._scalar = [self._scalar[j] for j in index.tolist()]
            self._volts, self._mod = self._volts[:, index], self._mod[:, index]
        self.n = int(index.shape[0])

    def step(
        self,
        wheel_speed_radps: FloatArray,
        brake_pressure_pa: FloatArray,
        accel_mps2: FloatArray,
        master_pressure_pa: FloatArray,
        pedal: np.ndarray,
        true_speed_mps: FloatArray,
        true_slip_rate_per_s: FloatArray,
    ) -> tuple[FloatArray, np.ndarray]:
        """One period for all vehicles (wheel arrays (4, N), vehicle arrays (N,)); returns the commands
        ``(voltage_v, modulate)`` as (4, N) arrays."""
        if self.core.compiled:
            inp = self.inputs
            inp["wheel_speed_radps"] = wheel_speed_radps.T
            inp["brake_pressure_pa"] = brake_pressure_pa.T
            inp["true_slip_rate_per_s"] = true_slip_rate_per_s.T
            inp["accel_mps2"] = accel_mps2
            inp["master_pressure_pa"] = master_pressure_pa
            inp["pedal_pressed"] = pedal
            inp["true_speed_mps"] = true_speed_mps
            self.core.module.step_batch(self._cp, self.states, inp, self.outputs)  # type: ignore[union-attr]
            out = self.outputs
            return out["voltage_v"].T, out["modulate"].T != 0
        return self._step_scalar(wheel_speed_radps, brake_pressure_pa, accel_mps2, master_pressure_pa, pedal,
                                 true_speed_mps, true_slip_rate_per_s)

    def _step_scalar(self, w: FloatArray, pb: FloatArray, ax: FloatArray, mc: FloatArray, pedal: np.ndarray,
                     v: FloatArray, rate: FloatArray) -> tuple[FloatArray, np.ndarray]:
        step, cp = self.core.step, self._cp
        w_l, pb_l, rate_l = w.T.tolist(), pb.T.tolist(), rate.T.tolist()
        ax_l, mc_l, ped_l, v_l = ax.tolist(), mc.tolist(), pedal.tolist(), v.tolist()
        volts, mod = self._volts, self._mod
        for j, (st, inp, out) in enumerate(self._scalar):
            ws, ps, rs = w_l[j], pb_l[j], rate_l[j]
            for i in range(4):
                inp.wheel_speed_radps[i] = ws[i]
                inp.brake_pressure_pa[i] = ps[i]
                inp.true_slip_rate_per_s[i] = rs[i]
            inp.accel_mps2 = ax_l[j]
            inp.master_pressure_pa = mc_l[j]
            inp.pedal_pressed = 1 if ped_l[j] else 0
            inp.true_speed_mps = v_l[j]
            step(cp, st, inp, out)
            for i in range(4):
                volts[i, j] = out.voltage_v[i]
                mod[i, j] = out.modulate[i] != 0
        return volts, mod


@dataclass(slots=True)
class BatchResult:
    """Per-vehicle figures of one batch (arrays of length N, in the input order)."""

    stop_distance_m: FloatArray
    stop_time_s: FloatArray
    stopped: np.ndarray
    slip_rms: FloatArray  # (4, N), true slip vs the target
    robust_margin_per_s2: FloatArray  # min over the stop of K_eff - eq. 33 bound (NaN: never modulated)
    peak_voltage_v: FloatArray  # largest |stack command| up to and including the period the vehicle stops, V
    longest_lock_s: FloatArray  # longest time a wheel stood still above SLIP_RMS_MIN_SPEED_MPS, s (1 period)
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
    peak_v = np.zeros(n_all)
    lock_run = np.zeros((4, n_all))  # periods each wheel has stood still so far (0: turning)
    lock_max = np.zeros((4, n_all))
    locking = False  # some wheel is standing still: locks are rare under the ABS, skip the bookkeeping
    out_peak = np.zeros(n_all)
    out_lock = np.zeros(n_all)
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
    k_eff = p.k_lambda_per_s2 * p.derived.reach_scale  # K/(1 + alpha*C*T)
    c_lam = p.c_lambda_per_s
    r = pp.vehicle.wheel_radius_m
    n_max = int(MAX_SIM_TIME_S / p.period_s)
    eps = 0.05  # plant_sim.dynamics.SLIP_SPEED_EPS_MPS
    pending = 0  # stopped vehicles still in the arrays (dropped in bulk: compaction is not free)
    k = 0

    def flush(index: np.ndarray) -> None:
        out_sq[:, ids[index]] = sq_err[:, index]
        out_count[ids[index]] = count[index]
        out_margin[ids[index]] = margin[index]
        out_mod[ids[index]] = modulated[index]
        out_peak[ids[index]] = peak_v[index]
        out_lock[ids[index]] = lock_max[:, index].max(axis=0) * p.period_s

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
            volts, mod = ctl.step(w_meas, p_meas, a_meas, mc_meas, pedal, v, slip_rate)
            # figures of the stop at t_k (sim.offline: slip error after 0.3 s above 2 m/s)
            win = slip_rms_window(t, v, man.onset_s)
            if win.any():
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
            # as sim.offline: every command up to and including the period in which the vehicle stops
            cmd = np.abs(volts).max(axis=0)
            cmd[bp.stopped] = 0.0
            np.maximum(peak_v, cmd, out=peak_v)
            newly = bp.step(volts, mod)
            k += 1
            locked = bp.wheel_speed_radps <= 0.0
            if locking or locked.any():
                locked &= bp.speed_mps > SLIP_RMS_MIN_SPEED_MPS
                lock_run += 1.0
                lock_run *= locked
                np.maximum(lock_max, lock_run, out=lock_max)
                locking = bool(locked.any())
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
                    peak_v, lock_run, lock_max = peak_v[keep], lock_run[:, keep], lock_max[:, keep]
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
    return BatchResult(out_dist, out_time, out_stopped, slip_rms, margin, out_peak, out_lock, periods=k)


def calibration_for(surface: Surface) -> RoadCalibration:
    """The ECU road calibration the batch uses for ``surface`` (as :func:`sim.offline.road_calibration`)."""
    return road_calibration(surface)
