"""Figures of merit of a braking run, one definition for every runner.

The plant process (:mod:`plant_sim.runtime`), the offline loop (:mod:`sim.offline`) and the vehicle
batch (:mod:`sim.batch`) all judge a stop with these functions, so their numbers mean the same thing.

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

import math
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

SLIP_RMS_START_S: Final = 0.3  # after brake onset: excludes the reaching phase
SLIP_RMS_MIN_SPEED_MPS: Final = 2.0  # below this the ABS is about to hand back to conventional braking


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
