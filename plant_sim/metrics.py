"""Figures of merit of a braking run, one definition for every runner, and the plant's result record.

The plant process (:mod:`plant_sim.runtime`), the offline loop (:mod:`sim.offline`) and the vehicle
batch (:mod:`sim.batch`) all judge a stop with these functions, so their numbers mean the same thing.
:class:`PlantResult` is what the plant process reports (stdout line, ``--results`` JSON).

**Slip RMS error** per wheel (FL, FR, RL, RR)::

    slip_rms_i = sqrt( mean over the window of (slip_i(t_k) - slip_peak_i(t_k))**2 )

with the plant's true slip and the peak slip of the road under that wheel at t_k (so a road that
changes under the car is judged against the road actually there).  The window
(:func:`slip_rms_window`) is the periods from ``SLIP_RMS_START_S`` after brake onset (the sliding
mode's reaching phase excluded) while the vehicle is faster than ``SLIP_RMS_MIN_SPEED_MPS`` (below it the
ABS hands back to conventional braking).  An empty window gives NaN.

Two forms of the same sum: :func:`slip_rms` on a recorded series (one run, time along axis 0), and
:func:`accumulate_slip_error` + :func:`slip_rms_from_sums` for a run that does not keep its series
(one period at a time, any array shape, e.g. ``(4, M)`` for M vehicles in a batch).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from common.outputs import atomic_write_text
from plant_sim.plant import WHEELS

SLIP_RMS_START_S: Final = 0.3  # after brake onset: excludes the reaching phase
SLIP_RMS_MIN_SPEED_MPS: Final = 2.0  # below this the ABS is about to hand back to conventional braking
MAX_SIM_TIME_S: Final = 60.0  # simulated time after which a run that has not stopped is cut


def slip_rms_window(time_s: ArrayLike, speed_mps: ArrayLike, onset_s: float) -> NDArray[np.bool_]:
    """True for the periods that count for the slip RMS error (scalars or arrays, broadcast).

    ``time_s``: time of the sample, s; ``speed_mps``: vehicle speed, m/s; ``onset_s``: brake onset, s.
    """
    return np.asarray((np.asarray(time_s) >= onset_s + SLIP_RMS_START_S)
                      & (np.asarray(speed_mps) >= SLIP_RMS_MIN_SPEED_MPS))


def slip_rms(slip: ArrayLike, slip_peak: ArrayLike, window: ArrayLike) -> list[float]:
    """Slip RMS error per wheel of a recorded run.

    ``slip``, ``slip_peak``: ``(N, 4)`` series (period k along axis 0, wheels FL, FR, RL, RR along axis
    1), dimensionless; ``window``: ``(N,)`` booleans (:func:`slip_rms_window`).  Returns 4 floats, NaN
    for every wheel when the window is empty.
    """
    w = np.asarray(window, dtype=bool)
    if not w.any():
        return [math.nan] * 4
    err = np.asarray(slip, dtype=float)[w] - np.asarray(slip_peak, dtype=float)[w]
    return [float(np.sqrt(np.mean(err[:, i] ** 2))) for i in range(err.shape[1])]


def accumulate_slip_error(sq_err_sum: NDArray[np.float64], count: NDArray[np.float64],
                          slip: NDArray[np.float64], slip_peak: NDArray[np.float64],
                          window: NDArray[np.bool_]) -> None:
    """Add one period to running sums, in place: ``sq_err_sum += (slip - slip_peak)**2 * window`` and
    ``count += window``.

    Shapes broadcast as numpy does, e.g. ``slip``, ``slip_peak``, ``sq_err_sum``: ``(4, M)`` and
    ``window``, ``count``: ``(M,)`` for M vehicles.  Finish with :func:`slip_rms_from_sums`.
    """
    e = slip - slip_peak
    e *= e
    e *= window
    sq_err_sum += e
    count += window


def slip_rms_from_sums(sq_err_sum: ArrayLike, count: ArrayLike) -> NDArray[np.float64]:
    """``sqrt(sq_err_sum / count)`` elementwise, NaN where ``count`` is 0 (an empty window)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.asarray(np.sqrt(np.asarray(sq_err_sum, dtype=float) / np.asarray(count, dtype=float)))


@dataclass(slots=True)
class PlantResult:
    """Outcome of one plant run (what stdout and the JSON results file report)."""

    road: str
    v0_mps: float
    controller: bool
    sensing: str
    seed: int
    mode: str
    stop_distance_m: float
    stop_time_s: float
    stopped: bool
    slip_rms: list[float]
    periods: int
    ecu_timeout: bool = False
    ecu_timeout_at_s: float | None = None
    aborted: bool = False
    cmds_accepted: int = 0
    cmds_rejected: int = 0
    wall_time_s: float = 0.0
    peak_yaw_moment_nm: float = 0.0  # max |M_z| of the longitudinal tyre forces (split-mu)
    end_speed_mps: float = 0.0
    cut_off_s: float = MAX_SIM_TIME_S  # simulated time after which an unfinished run is cut
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def outcome(self) -> str:
        """'stopped', 'did not stop' (cut at ``MAX_SIM_TIME_S``) or 'aborted' (a stop request)."""
        return "stopped" if self.stopped else ("aborted" if self.aborted else "did not stop")

    def to_json(self) -> str:
        """The result as JSON.  A run that did not stop has ``stop_distance_m`` / ``stop_time_s`` null and
        tells ``distance_m``, ``time_s`` and ``end_speed_mps`` at its end (``cut_off_s`` when cut)."""
        d = asdict(self)
        d["outcome"] = self.outcome
        d["distance_m"], d["time_s"] = self.stop_distance_m, self.stop_time_s
        d["cut_off_s"] = self.cut_off_s if self.outcome == "did not stop" else None
        if not self.stopped:
            d["stop_distance_m"] = d["stop_time_s"] = None
        return json.dumps(d, indent=2, allow_nan=True)

    def line(self) -> str:
        rms = " ".join(f"{w}={x:.4f}" for w, x in zip(WHEELS, self.slip_rms, strict=True))
        state = self.outcome
        if state == "did not stop":
            state += f" within the {self.cut_off_s:g} s cut-off (still at {self.end_speed_mps:.2f} m/s)"
        elif state == "aborted":
            state += f" (still at {self.end_speed_mps:.2f} m/s)"
        ecu = f", ECU timeout at {self.ecu_timeout_at_s:.3f} s (pass-through)" if self.ecu_timeout else ""
        ff = self.extra.get("fault_frames")
        faults = (f", fault frames lost {ff['lost']} / corrupted {ff['corrupted']} / injected "
                  f"{ff['injected']}" if ff else "")
        return (f"plant: {self.road} {self.v0_mps:g} m/s {self.sensing} {self.mode}: {state}, "
                f"distance {self.stop_distance_m:.4f} m, time {self.stop_time_s:.4f} s, slip RMS {rms}{ecu}"
                f"{faults}")


def write_results(result: PlantResult, path: str | Path) -> None:
    """JSON results file, written atomically (floats as JSON numbers; NaN as the JSON extension ``NaN``)."""
    atomic_write_text(path, result.to_json() + "\n")
