"""Batch closed loop for Monte Carlo: N vehicles, the vectorised plant and the controller core, per period T.

The control law exists in exactly two forms, the Python reference (:mod:`controller.core`) and its C port
(controller/core/c/abs_core.c), the batch plant in two, :mod:`plant_sim.batch` and its C port
(plant_sim/c/abs_batch_plant.c); this module restates neither. Per period (:func:`_period`, the reference):

1. sample the batch plant (:class:`plant_sim.batch.BatchPlant`) at t_k: ideal sensors (the paper's
   case: the harness's true speed and slip rate) plus optional white measurement noise on the wheel
   speeds, brake and master-cylinder pressures and the accelerometer;
2. :class:`BatchController` steps the core for every vehicle: with the compiled core one C loop over N
   ``abs_core_*_t`` structs (:func:`controller.core._ccore.step_batch`, the structs held in numpy
   structured arrays laid out by the extension), else the scalar Python core once per vehicle;
3. accumulate the figures of the stop (below) and integrate the plant over [t_k, t_k+1) with the commands
   held.

Two backends run these periods (:data:`BACKEND`, chosen by ``ABS_BATCH_BACKEND`` = ``auto`` | ``c`` |
``numpy``, or the ``backend`` argument):

* ``"c"`` (default where built): :mod:`sim._cbatch`, the period above in C (sim/c/abs_batch_loop.c, the port
  of :func:`_period`, calling the plant's and the core's C), over a block of ``BLOCK_PERIODS`` periods for
  every vehicle with the GIL released: Python runs once per block, not once per period.
* ``"numpy"``: this module's :func:`_period` over :class:`~plant_sim.batch.BatchPlant` and
  :class:`BatchController` (with whichever core :mod:`controller.core.backend` gives): the readable
  reference, and the fallback where nothing was compiled or the Python core is forced
  (``ABS_CORE_BACKEND=python``, as tools/mutants.py does).

Both run the same blocks (stopped vehicles are dropped only between blocks). The measurement noise is
counter-based (:mod:`sim.batch_noise`): each standard normal is a function of (the batch's seed, the
vehicle's index in the batch, the period, the row), which the C loop draws inside its period loop
(sim/c/abs_batch_noise.c) and the reference per block with numpy, the same numbers bit for bit; so neither
the block length nor when stopped vehicles are dropped changes a vehicle's noise. The backends give the same
results bit for bit when the reference's ``np.exp`` is libm's ``exp`` (tests/test_batch.py); numpy's own
AVX-512 ``exp`` differs from libm's in the last bit for a few per cent of arguments, which the closed loop
carries into the last digits of the figures (see README, sweeps). Either backend alone is deterministic: the
figures depend on the inputs and the seed only.

Noise-free, a stop equals :func:`sim.offline.run` with ideal sensing run by run (stopping distance within
1e-9 relative in tests/test_batch.py: the plants agree to rounding, the controllers exactly). Not covered:
realistic sensing (the tone-ring model is not vectorised) and the second-order / nonlinear valve models.

Per vehicle the run also records

* the slip RMS error per wheel, the one metric of :mod:`plant_sim.metrics` (its window and running sums,
  :func:`~plant_sim.metrics.accumulate_slip_error`; the C loop accumulates the same sums in the same
  order): the true slip against the road's peak slip, over the periods from ``SLIP_RMS_START_S`` = 0.3 s
  after brake onset while the vehicle is at least ``SLIP_RMS_MIN_SPEED_MPS`` = 2 m/s fast;
* the margin of the SMC robustness condition, eq. 33 (docs/model.md section 7):
  ``K_eff - (|Delta f| + |Delta g| |f'| + eta)/(1 - |Delta g|)`` with this vehicle's own stack errors,
  ``|Delta g| = |gamma1| phi1/a_hat``, ``|Delta f| = R K_B |gamma2| (A1/A2)(C2/C1)(l2/l1) phi2/(I V tau)``,
  ``f' = C e2`` (the true slip rate), ``eta = 1 % of K`` and ``K_eff = K * reach_scale``, the reaching gain
  the ECU realises (``ControllerParams.derived.reach_scale``: ``1/(1 + alpha C T)`` with alpha =
  ``reaching_delay_factor``, 2 by default, when ``discrete_reaching``, else 1), checked on every wheel the
  ABS modulates inside the slip window. The condition held for a stop when its minimum margin is positive;
* the largest stack command up to and including the period the vehicle stops, and the longest time a
  wheel stood still while the vehicle was faster than 2 m/s.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import ModuleType
from typing import Any, Final

import numpy as np

from common.extensions import import_checked, sources_hash
from controller.core import backend
from controller.core.params import ControllerParams
from plant_sim.batch import BatchPlant, FloatArray, VehicleSpread
from plant_sim.dynamics import SLIP_SPEED_EPS_MPS
from plant_sim.metrics import (
    SLIP_RMS_MIN_SPEED_MPS,
    SLIP_RMS_START_S,
    accumulate_slip_error,
    slip_rms_from_sums,
    slip_rms_window,
)
from plant_sim.params import PlantParams
from plant_sim.plant import STOP_SPEED_MPS, BrakeManeuver
from plant_sim.tyre import Surface
from sim import batch_noise
from sim.offline import MAX_SIM_TIME_S, road_calibration

#: Periods per block: Python runs once per block; the noise is drawn and stopped vehicles dropped per block.
BLOCK_PERIODS: Final = 64
#: Noise rows per vehicle and period: wheel speeds FL..RR, brake pressures FL..RR, accelerometer, master.
NOISE_ROWS: Final = batch_noise.ROWS
PEDAL_ON_PA: Final = 2.0e5  # the pedal reads pressed above 2 bar master-cylinder pressure

# --- backend selection (as controller.core.backend)

#: C sources of :mod:`sim._cbatch`, from the repository root; setup.py compiles their SHA-256 in.
C_SOURCES: Final = ("sim/_cbatch.c", "sim/c/abs_batch_loop.c", "sim/c/abs_batch_loop.h",
                    "sim/c/abs_batch_noise.c", "sim/c/abs_batch_noise.h", "sim/c/abs_batch_exp.c",
                    "plant_sim/c/abs_batch_plant.c", "plant_sim/c/abs_batch_plant.h",
                    "controller/core/c/abs_core.c", "controller/core/c/abs_core.h")
#: Environment variable that selects the default backend: ``auto`` (C if built), ``c`` or ``numpy``.
BACKEND_ENV: Final = "ABS_BATCH_BACKEND"
_CHOICES: Final = ("auto", "c", "numpy")


def c_sources_hash(root: Path | None = None) -> str:
    """SHA-256 over :data:`C_SOURCES` below ``root`` (default: the folder above this package), as setup.py."""
    base = root if root is not None else Path(__file__).resolve().parents[1]
    return sources_hash(base, C_SOURCES)


def _import() -> tuple[ModuleType | None, str]:
    mod, why = import_checked("sim._cbatch", c_sources_hash, "the C batch loop")
    if mod is None:
        return None, why
    if not backend.available("c"):
        return None, f"sim._cbatch needs the compiled core's struct layout: {backend.unavailable_reason('c')}"
    sizes = mod.layout()["core_sizes"]
    core_sizes = {k: v[0] for k, v in backend.core("c").module.layout().items()}  # type: ignore[union-attr]
    if sizes != core_sizes:
        return None, f"sim._cbatch and controller.core._ccore lay the core structs out differently: {sizes}"
    return mod, ""


_EXT, _EXT_REASON = _import()


def available() -> bool:
    """True if :mod:`sim._cbatch` is built from these sources (and matches the compiled core)."""
    return _EXT is not None


def unavailable_reason() -> str:
    """Why the C batch loop is not available (empty if it is)."""
    return _EXT_REASON


def resolve_backend(name: str | None = None) -> str:
    """``"c"`` or ``"numpy"`` for a requested backend (``None``: ``ABS_BATCH_BACKEND``, default ``auto``).

    ``auto`` picks C where it is built and the compiled core is the core in use (``ABS_CORE_BACKEND=python``
    selects the numpy loop with the Python core). Asking for ``c`` where it is not built raises
    ``RuntimeError`` with the reason.
    """
    # deliberate duplicate: dbc.codec.resolve_backend parses its backend variable alike
    want = (name if name is not None else os.environ.get(BACKEND_ENV, "auto")).strip().lower() or "auto"
    if want not in _CHOICES:
        raise ValueError(f"batch backend must be one of {', '.join(_CHOICES)}, got {want!r}")
    if want == "numpy":
        return "numpy"
    if want == "auto":
        return "c" if _EXT is not None and backend.resolve_backend() == "c" else "numpy"
    if _EXT is None:
        raise RuntimeError(_EXT_REASON)
    return "c"


def _default() -> tuple[str, str]:
    try:
        chosen = resolve_backend()
    except (ValueError, RuntimeError) as exc:
        return "unavailable", f"run_batch() without a backend argument raises: {exc}"
    if chosen == "c":
        return "c", "compiled extension sim._cbatch (the period loop in C with the board's core)"
    if os.environ.get(BACKEND_ENV, "auto").strip().lower() == "numpy":
        return "numpy", f"{BACKEND_ENV}=numpy"
    if _EXT is None:
        return "numpy", _EXT_REASON
    return "numpy", f"the controller core backend is {backend.BACKEND} ({backend.BACKEND_REASON})"


#: What ``run_batch`` uses without a ``backend`` argument (``"c"``, ``"numpy"`` or ``"unavailable"``) and why.
BACKEND, BACKEND_REASON = _default()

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
    backend: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def robust_held(self) -> np.ndarray:
        """True where eq. 33 held at every checked instant of the stop."""
        return ~(self.robust_margin_per_s2 <= 0.0)


@dataclass(frozen=True, slots=True)
class _Constants:
    """What every period of a batch reads besides the vehicles (abs_batch_loop_params_t in the C loop)."""

    target_slip: float  # the road's peak slip, the slip RMS reference
    onset_s: float
    c_lambda_per_s: float
    eta_per_s2: float  # eq. 33: 1 % of K
    k_eff_per_s2: float  # K * reach_scale
    wheel_noise_radps: float  # standard deviations at noise_scale 1
    pressure_noise_pa: float
    accel_noise_mps2: float


@dataclass(slots=True)
class _Figures:
    """Per-vehicle figures accumulated over the stop, and the vehicle's eq. 33 terms: (4, N) / (N,) arrays.

    The C loop keeps the same columns in abs_batch_figures_t (sim/c/abs_batch_loop.h).
    """

    sq_err: FloatArray  # sum of (slip - target)^2 over the slip window
    count: FloatArray  # periods in the window
    margin_per_s2: FloatArray  # min of K_eff - eq. 33 bound over the checked instants (inf: none)
    modulated: np.ndarray  # the ABS modulated some wheel inside the window
    peak_voltage_v: FloatArray
    lock_run: FloatArray  # periods each wheel has stood still so far (0: turning)
    lock_max: FloatArray
    dg: FloatArray  # |Delta g| = |gamma1| phi1/a_hat
    df_v: FloatArray  # |Delta f| * V
    inv_1_dg: FloatArray  # 1/(1 - |Delta g|)
    noise_scale: FloatArray
    noise_key: np.ndarray  # (2, N) uint32: the vehicle's noise key (sim.batch_noise), low and high halves
    locking: bool = False  # some wheel stands still: locks are rare under the ABS, skip the bookkeeping

    @classmethod
    def start(cls, p: ControllerParams, gamma1: FloatArray, gamma2: FloatArray, noise_scale: FloatArray,
              noise_key: np.ndarray) -> _Figures:
        """Nothing accumulated yet; the eq. 33 terms that depend only on the vehicle's stack errors;
        ``noise_key`` (N,) uint64."""
        n = gamma1.shape[1]
        nom = p.plant
        dg = nom.gain_uncertainty * np.abs(gamma1)
        df_v = (nom.wheel_radius_m * nom.brake_gain_nm_per_pa * nom.offset_uncertainty_pa * np.abs(gamma2)
                / (nom.wheel_inertia_kgm2 * nom.valve_tau_s))
        return cls(np.zeros((4, n)), np.zeros(n), np.full(n, math.inf), np.zeros(n, dtype=bool), np.zeros(n),
                   np.zeros((4, n)), np.zeros((4, n)), dg, df_v, 1.0 / (1.0 - dg), noise_scale.copy(),
                   np.stack([noise_key & np.uint64(0xFFFFFFFF),
                             noise_key >> np.uint64(32)]).astype(np.uint32))

    def keys(self) -> np.ndarray:
        """The vehicles' noise keys, (N,) uint64."""
        return self.noise_key[0].astype(np.uint64) | (self.noise_key[1].astype(np.uint64) << np.uint64(32))

    def take(self, index: np.ndarray) -> _Figures:
        """The figures of the vehicles ``index``."""
        return _Figures(*(getattr(self, f)[..., index] for f in _FIGURE_ARRAYS), locking=self.locking)


_FIGURE_ARRAYS: Final = ("sq_err", "count", "margin_per_s2", "modulated", "peak_voltage_v", "lock_run",
                         "lock_max", "dg", "df_v", "inv_1_dg", "noise_scale", "noise_key")


# --- the period, numpy reference (sim/c/abs_batch_loop.c is its port)

def _period(bp: BatchPlant, ctl: BatchController, fig: _Figures, c: _Constants,
            noise: np.ndarray | None) -> None:
    """One period of every vehicle: sample, sense, control, figures, plant; ``noise`` (N, 10) standard
    normals (:func:`sim.batch_noise.normals`) or None."""
    t, v, omega, ax = bp.time_s, bp.speed_mps, bp.wheel_speed_radps, bp.ax_mps2
    r = bp.params.vehicle.wheel_radius_m
    # ground truth as Plant.sample: slip (eq. 18) and slip rate from the last sub-step
    v_den = np.maximum(v, SLIP_SPEED_EPS_MPS)
    slip = (v - r * omega) / v_den
    slip_rate = ((1.0 - slip) * ax - r * bp.wheel_accel_radps2) / v_den
    p_mc = bp.master_pressure(t)
    w_meas, p_meas, a_meas, mc_meas = _sense(bp, p_mc, fig.noise_scale, noise, c)
    pedal = np.full(bp.size, p_mc > PEDAL_ON_PA)
    volts, mod = ctl.step(w_meas, p_meas, a_meas, mc_meas, pedal, v, slip_rate)
    _accumulate_slip_and_margin(fig, c, t, v, v_den, slip, slip_rate, mod)
    # as sim.offline: every command up to and including the period in which the vehicle stops
    cmd = np.abs(volts).max(axis=0)
    cmd[bp.stopped] = 0.0
    np.maximum(fig.peak_voltage_v, cmd, out=fig.peak_voltage_v)
    bp.step(volts, mod)
    _track_locks(fig, bp)


def _sense(bp: BatchPlant, p_mc: float, scale: FloatArray, noise: np.ndarray | None, c: _Constants
           ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Measured wheel speeds, brake pressures (4, N), acceleration and master pressure (N,): ideal + noise."""
    omega, pres, ax = bp.wheel_speed_radps, bp.brake_pressure_pa, bp.ax_mps2
    mc = np.full(bp.size, p_mc)
    if noise is None:
        return omega, pres, ax, mc
    return (omega + (c.wheel_noise_radps * scale) * noise[:, 0:4].T,
            pres + (c.pressure_noise_pa * scale) * noise[:, 4:8].T,
            ax + (c.accel_noise_mps2 * scale) * noise[:, 8],
            mc + (c.pressure_noise_pa * scale) * noise[:, 9])


def _accumulate_slip_and_margin(fig: _Figures, c: _Constants, t: float, v: FloatArray, v_den: FloatArray,
                                slip: FloatArray, slip_rate: FloatArray, mod: np.ndarray) -> None:
    """Slip error inside the window (sim.offline's) and the eq. 33 margin on the wheels modulated in it."""
    win = slip_rms_window(t, v, c.onset_s)
    if not win.any():
        return
    accumulate_slip_error(fig.sq_err, fig.count, slip, c.target_slip, win)  # type: ignore[arg-type]
    check = mod & win
    if check.any():
        bound = np.abs(c.c_lambda_per_s * slip_rate)
        bound *= fig.dg
        bound += fig.df_v / v_den
        bound += c.eta_per_s2
        bound *= fig.inv_1_dg
        np.subtract(c.k_eff_per_s2, bound, out=bound)
        bound[~check] = math.inf
        np.minimum(fig.margin_per_s2, bound.min(axis=0), out=fig.margin_per_s2)
        fig.modulated |= check.any(axis=0)


def _track_locks(fig: _Figures, bp: BatchPlant) -> None:
    """Periods each wheel has stood still while the vehicle is faster than the hand-back speed."""
    locked = bp.wheel_speed_radps <= 0.0
    if fig.locking or locked.any():
        locked &= bp.speed_mps > SLIP_RMS_MIN_SPEED_MPS
        fig.lock_run += 1.0
        fig.lock_run *= locked
        np.maximum(fig.lock_max, fig.lock_run, out=fig.lock_max)
        fig.locking = bool(locked.any())


# --- the two backends: run a block of periods over the vehicles still in the arrays

class _NumpyBlocks:
    """Blocks of :func:`_period` over the BatchPlant and the BatchController (any core backend)."""

    def __init__(self, bp: BatchPlant, p: ControllerParams, fig: _Figures, c: _Constants) -> None:
        self.bp, self.fig, self.c = bp, fig, c
        self.ctl = BatchController(p, bp.size)

    @property
    def time_s(self) -> float:
        return self.bp.time_s

    def stopped(self) -> np.ndarray:
        return self.bp.stopped.copy()

    def stops(self, index: np.ndarray) -> tuple[FloatArray, FloatArray]:
        return self.bp.stop_distance_m[index], self.bp.stop_time_s[index]

    def distance_m(self, index: np.ndarray) -> FloatArray:
        return self.bp.distance_m[index]

    def figures(self, index: np.ndarray) -> _Figures:
        return self.fig.take(index)

    def run(self, noisy: bool, k0: int, periods: int) -> None:
        noise = batch_noise.normals(self.fig.keys(), k0, periods) if noisy else None
        for k in range(periods):
            _period(self.bp, self.ctl, self.fig, self.c, None if noise is None else noise[:, k, :])
            if self.bp.stopped.all():
                break

    def keep(self, index: np.ndarray) -> None:
        self.bp.keep(index)
        self.ctl.keep(index)
        self.fig = self.fig.take(index)


def _record(layout: tuple[int, tuple[tuple[str, int, str, int], ...]], n: int) -> np.ndarray:
    """Zeroed structured array of ``n`` records laid out as one of the structs of ``sim._cbatch.layout()``."""
    size, rows = layout
    kinds = {"d": np.float64, "B": np.uint8, "I": np.uint32}
    dt = np.dtype({"names": [r[0] for r in rows],
                   "formats": [(kinds[k], (count,)) if count > 1 else kinds[k] for _, _, k, count in rows],
                   "offsets": [r[1] for r in rows], "itemsize": size})
    return np.zeros(n, dt)


def _fill(rec: np.ndarray, values: dict[str, Any]) -> np.ndarray:
    for name, value in values.items():
        rec[name] = value
    return rec


def _advance(t_s: float, periods: int, h_s: float, substeps: int) -> float:
    """The plant's clock after ``periods`` periods, summed sub-step by sub-step as BatchPlant.step sums it."""
    for _ in range(periods * substeps):
        t_s = t_s + h_s
    return t_s


_PLANT_ARRAYS: Final = ("speed_mps", "distance_m", "ax_mps2", "stop_time_s", "stop_distance_m",
                         "wheel_speed_radps", "brake_pressure_pa", "stack_voltage_v", "wheel_accel_radps2")


class CPlant:
    """The C port of a :class:`~plant_sim.batch.BatchPlant` (plant_sim/c/abs_batch_plant.c), same attributes.

    Built from a BatchPlant (its initial state and constants: one place computes them), the vehicles held as
    ``abs_batch_vehicle_t`` records (``vehicles``) and the shared constants as one
    ``abs_batch_plant_params_t`` (``params``). :meth:`step` is one period of the C plant for every vehicle
    that has not stopped (BatchPlant.step steps all; a stopped vehicle's figures no longer change), which is
    what the parity tests compare; the C loop (:class:`_CBlocks`) reads the same two arrays.
    """

    def __init__(self, bp: BatchPlant) -> None:
        assert _EXT is not None, _EXT_REASON
        self.ext = _EXT
        lay = _EXT.layout()
        pp, vp, amp, curve, man = bp.params, bp.params.vehicle, bp.params.amplifier, bp.curve, bp.maneuver
        va = bp.vehicle
        self.params = _fill(_record(lay["plant_params"], 1), {
            "period_s": bp.period_s, "h_s": bp.h_s, "substeps": pp.substeps,
            "voltage_min_v": amp.voltage_min_v, "voltage_max_v": amp.voltage_max_v, "lag_alpha": bp.lag_alpha,
            "max_dv_v": bp.max_dv_v, "eta_b": pp.valve.eta_b, "decay_pass_through": bp.decay_pass_through,
            "wheel_radius_m": vp.wheel_radius_m, "wheel_inertia_kgm2": vp.wheel_inertia_kgm2,
            "brake_gain_nm_per_pa": pp.brake.torque_gain_nm_per_pa, "c2": curve.c2, "g_mps2": va.g_mps2,
            "drag_n_per_mps2": va.drag_n_per_mps2,
            "master_pressure_pa": man.master_pressure_pa, "onset_s": man.onset_s,
            "rise_time_s": man.rise_time_s, "slip_speed_eps_mps": SLIP_SPEED_EPS_MPS,
            "stop_speed_mps": STOP_SPEED_MPS})
        self.vehicles = _fill(_record(lay["vehicle"], bp.size), {
            "mass_kg": va.mass_kg, "h_cg_m": va.h_cg_m, "l_front_m": va.l_front_m, "l_rear_m": va.l_rear_m,
            "wheelbase_m": va.wheelbase_m, "c1": curve.c1, "c3": curve.c3, "c1c2": curve.c1 * curve.c2,
            "decay_modulate": bp.decay_modulate,
            "speed_mps": bp.speed_mps, "distance_m": bp.distance_m, "ax_mps2": bp.ax_mps2,
            "stop_time_s": bp.stop_time_s, "stop_distance_m": bp.stop_distance_m,
            "wheel_speed_radps": bp.wheel_speed_radps.T, "brake_pressure_pa": bp.brake_pressure_pa.T,
            "stack_voltage_v": bp.stack_voltage_v.T, "wheel_accel_radps2": bp.wheel_accel_radps2.T,
            "valve_gain_pa_per_v": bp.valve_gain_pa_per_v.T, "offset_pa": bp.stack_offset_pa.T,
            "stopped": bp.stopped})
        self.time_s = bp.time_s
        self.h_s, self.substeps = bp.h_s, pp.substeps

    def __getattr__(self, name: str) -> np.ndarray:
        """BatchPlant's state arrays: (N,) per vehicle, (4, N) per wheel (views of ``vehicles``)."""
        if name in _PLANT_ARRAYS:
            return self.vehicles[name].T
        if name == "stopped":
            return self.vehicles["stopped"] != 0
        raise AttributeError(name)

    @property
    def size(self) -> int:
        return int(self.vehicles.shape[0])

    def step(self, voltage_v: FloatArray, modulate: np.ndarray) -> None:
        """One period with the commands (4, N) held, for every vehicle that has not stopped."""
        self.ext.plant_step(self.params, self.vehicles, np.ascontiguousarray(voltage_v.T, dtype=np.float64),
                            np.ascontiguousarray(modulate.T, dtype=np.uint8), self.time_s)
        self.time_s = _advance(self.time_s, 1, self.h_s, self.substeps)

    def keep(self, index: np.ndarray) -> None:
        self.vehicles = self.vehicles[index]


class _CBlocks:
    """Blocks of the C loop (sim._cbatch.run_block) over the vehicles as C structs in numpy arrays: the
    plant's (:class:`CPlant`), the figures' and the core's, and the ControllerParams flattened into
    ``abs_core_params_t``."""

    def __init__(self, bp: BatchPlant, p: ControllerParams, fig: _Figures, c: _Constants) -> None:
        self.plant = CPlant(bp)
        self.ext = self.plant.ext
        self.loop_params = _fill(_record(self.ext.layout()["loop_params"], 1), {
            "target_slip": c.target_slip, "window_start_s": c.onset_s + SLIP_RMS_START_S,
            "window_min_speed_mps": SLIP_RMS_MIN_SPEED_MPS, "c_lambda_per_s": c.c_lambda_per_s,
            "eta_per_s2": c.eta_per_s2, "k_eff_per_s2": c.k_eff_per_s2, "pedal_on_pa": PEDAL_ON_PA,
            "wheel_noise_radps": c.wheel_noise_radps, "pressure_noise_pa": c.pressure_noise_pa,
            "accel_noise_mps2": c.accel_noise_mps2})
        core = backend.core("c")
        self.core_params = np.zeros(1, struct_dtype(core, "params"))
        for name, value in zip(backend.PARAM_FIELDS, backend.param_values(p), strict=True):
            self.core_params[name] = value
        self.fig = _fill(_record(self.ext.layout()["figures"], bp.size), {
            name: (value.T if value.ndim == 2 else value) for name, value in
            ((f, getattr(fig, f)) for f in _FIGURE_ARRAYS)})
        self.ctl = BatchController(p, bp.size, core_backend="c")
        self.noise_tables = batch_noise.tables_record(self.ext.layout()["noise_tables"])

    @property
    def time_s(self) -> float:
        return self.plant.time_s

    def stopped(self) -> np.ndarray:
        return self.plant.stopped

    def stops(self, index: np.ndarray) -> tuple[FloatArray, FloatArray]:
        return self.plant.stop_distance_m[index], self.plant.stop_time_s[index]

    def distance_m(self, index: np.ndarray) -> FloatArray:
        return self.plant.distance_m[index]

    def figures(self, index: np.ndarray) -> _Figures:
        f = self.fig[index]
        return _Figures(*(f[name].T if f[name].ndim == 2 else f[name] for name in _FIGURE_ARRAYS))

    def run(self, noisy: bool, k0: int, periods: int) -> None:
        pl, ctl = self.plant, self.ctl
        self.ext.run_block(self.loop_params, pl.params, self.core_params, pl.vehicles, self.fig, ctl.states,
                           ctl.inputs, ctl.outputs, self.noise_tables if noisy else None, k0, periods,
                           pl.time_s)
        pl.time_s = _advance(pl.time_s, periods, pl.h_s, pl.substeps)

    def keep(self, index: np.ndarray) -> None:
        self.plant.keep(index)
        self.fig = self.fig[index]
        self.ctl.keep(index)


# --- run_batch in named steps

@dataclass(slots=True)
class _Outcome:
    """The result columns of all N vehicles, filled as vehicles stop and leave the arrays."""

    n: int
    distance_m: FloatArray = field(init=False)
    time_s: FloatArray = field(init=False)
    stopped: np.ndarray = field(init=False)
    sq_err: FloatArray = field(init=False)
    count: FloatArray = field(init=False)
    margin_per_s2: FloatArray = field(init=False)
    modulated: np.ndarray = field(init=False)
    peak_voltage_v: FloatArray = field(init=False)
    longest_lock_s: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        n = self.n
        self.distance_m, self.time_s = np.full(n, math.nan), np.full(n, math.nan)
        self.stopped, self.modulated = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        self.sq_err, self.count = np.zeros((4, n)), np.zeros(n)
        self.margin_per_s2 = np.full(n, math.inf)
        self.peak_voltage_v, self.longest_lock_s = np.zeros(n), np.zeros(n)

    def store_figures(self, ids: np.ndarray, fig: _Figures, period_s: float) -> None:
        self.sq_err[:, ids] = fig.sq_err
        self.count[ids] = fig.count
        self.margin_per_s2[ids] = fig.margin_per_s2
        self.modulated[ids] = fig.modulated
        self.peak_voltage_v[ids] = fig.peak_voltage_v
        self.longest_lock_s[ids] = fig.lock_max.max(axis=0) * period_s

    def result(self, periods: int, backend_name: str) -> BatchResult:
        slip_rms = slip_rms_from_sums(self.sq_err, self.count)
        margin = np.where(self.modulated, self.margin_per_s2, math.nan)
        return BatchResult(self.distance_m, self.time_s, self.stopped, slip_rms, margin, self.peak_voltage_v,
                           self.longest_lock_s, periods=periods, backend=backend_name)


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
    backend_name: str | None = None,
    spread: VehicleSpread | None = None,
) -> BatchResult:
    """Simulate N controlled stops on ``surface`` at once.

    ``initial_speed_mps`` (N,) m/s; ``gamma1``, ``gamma2`` (4, N) stack uncertainty (default 0);
    ``noise_scale`` (N,) multiplies the white-noise standard deviations ``wheel_noise_radps``,
    ``pressure_noise_pa`` (brake and master cylinder) and ``accel_noise_mps2`` (default 0: noise-free);
    ``progress(k)`` is called with the number of vehicles that stopped in each block of periods;
    ``backend_name`` as :func:`resolve_backend` (default: :data:`BACKEND`); ``spread``: per-vehicle
    mass, CG, supply pressure and tyre scale (:class:`~plant_sim.batch.VehicleSpread`; the ECU keeps its
    nominal calibration ``ecu``).
    """
    v0 = np.asarray(initial_speed_mps, dtype=float)
    n_all = v0.shape[0]
    g1 = np.zeros((4, n_all)) if gamma1 is None else np.asarray(gamma1, dtype=float)
    g2 = np.zeros((4, n_all)) if gamma2 is None else np.asarray(gamma2, dtype=float)
    man = maneuver or BrakeManeuver()
    p = replace(ecu or ControllerParams().for_road(road_calibration(surface)), ideal_sensing=True)
    bp = BatchPlant(plant or PlantParams(), surface, v0, g1, g2, man, period_s=p.period_s, spread=spread)
    scale = np.zeros(n_all) if noise_scale is None else np.asarray(noise_scale, dtype=float)
    noisy = bool(np.any(scale > 0.0))
    consts = _Constants(surface.slip_peak, man.onset_s, p.c_lambda_per_s, 0.01 * p.k_lambda_per_s2,
                        p.k_lambda_per_s2 * p.derived.reach_scale, wheel_noise_radps, pressure_noise_pa,
                        accel_noise_mps2)
    name = resolve_backend(backend_name)
    blocks_cls = _CBlocks if name == "c" else _NumpyBlocks
    fig = _Figures.start(p, g1, g2, scale, batch_noise.vehicle_keys(seed, n_all))
    blocks: _CBlocks | _NumpyBlocks = blocks_cls(bp, p, fig, consts)
    out = _Outcome(n_all)
    ids = np.arange(n_all)  # input index of each vehicle still in the arrays
    n_max = int(MAX_SIM_TIME_S / p.period_s)
    k = pending = 0  # periods run; stopped vehicles still in the arrays (dropped in bulk between blocks)
    while k < n_max and pending < ids.shape[0]:
        periods = min(BLOCK_PERIODS, n_max - k)
        was = blocks.stopped()
        blocks.run(noisy, k, periods)
        k += periods
        newly = np.nonzero(blocks.stopped() & ~was)[0]
        if newly.shape[0]:
            out.distance_m[ids[newly]], stop_t = blocks.stops(newly)
            out.time_s[ids[newly]] = stop_t - man.onset_s
            out.stopped[ids[newly]] = True
            pending += int(newly.shape[0])
            if progress is not None:
                progress(int(newly.shape[0]))
        if pending >= max(1, ids.shape[0] // 16):
            gone, keep = np.nonzero(blocks.stopped())[0], np.nonzero(~blocks.stopped())[0]
            out.store_figures(ids[gone], blocks.figures(gone), p.period_s)
            blocks.keep(keep)
            ids, pending = ids[keep], 0
    everyone = np.arange(ids.shape[0])
    out.store_figures(ids, blocks.figures(everyone), p.period_s)
    running = ~blocks.stopped()
    if running.any():  # not stopped within MAX_SIM_TIME_S: distance so far, as sim.offline
        out.distance_m[ids[running]] = blocks.distance_m(np.nonzero(running)[0])
        out.time_s[ids[running]] = blocks.time_s
    return out.result(k, name)
