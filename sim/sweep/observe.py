"""Figures :func:`sim.batch.run_batch` does not return: peak command voltage and longest wheel lock.

``run_batch`` returns distance, time, slip RMS and the eq. 33 margin per vehicle.  The sweep also reports
per stop

* ``peak_voltage_v``: the largest |stack voltage command| of the stop (as :mod:`sim.offline`'s
  ``peak_voltage_v``: every command up to and including the period in which the vehicle stops), V;
* ``longest_lock_s``: the longest run of control periods over which a wheel stood still
  (omega = 0 at the period's end) while the vehicle moved faster than 2 m/s (the slip-RMS window of
  :mod:`sim.offline`; below it the ECU hands back to conventional braking), s, resolution one period.

They are observed on the batch plant: :func:`observed` substitutes, for the duration of one
``run_batch`` call, a subclass of :class:`plant_sim.batch.BatchPlant` that records them in ``step`` and
carries them through ``keep`` (compaction).  The plant's physics is untouched (the subclass only reads
its state).  The substitution is held under a lock, so chunks in one process run one at a time; if
``run_batch`` stops building its plant through ``sim.batch.BatchPlant`` the call fails loudly instead of
returning empty figures.  (A ``run_batch`` that returned these figures itself would make this module
unnecessary.)
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

import sim.batch as _batch
from plant_sim.batch import BatchPlant, FloatArray
from sim.offline import SLIP_RMS_MIN_SPEED_MPS

_LOCK = threading.Lock()


class _ObservedPlant(BatchPlant):
    """:class:`BatchPlant` that records peak command voltage and lock runs per vehicle."""

    recorders: list[_ObservedPlant] | None = None

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        n = self.size
        self.ids = np.arange(n)
        self._peak = np.zeros(n)
        self._run = np.zeros((4, n))
        self._longest = np.zeros((4, n))
        self._prev_stopped = np.zeros(n, dtype=bool)
        self._running = False  # some lock run is in progress
        self.peak_voltage_v = np.zeros(n)
        self.longest_lock_periods = np.zeros(n)
        if _ObservedPlant.recorders is not None:
            _ObservedPlant.recorders.append(self)

    def step(self, voltage_v: FloatArray, modulate: np.ndarray) -> np.ndarray:
        # sim.offline records the command of every period up to the one in which the vehicle stops
        cmd = np.abs(voltage_v).max(axis=0)
        cmd[self._prev_stopped] = 0.0
        np.maximum(self._peak, cmd, out=self._peak)
        self._prev_stopped = self.stopped.copy()
        newly = super().step(voltage_v, modulate)
        locked = self.wheel_speed_radps <= 0.0
        if self._running or locked.any():  # locks are rare under the ABS: skip the bookkeeping without one
            locked &= self.speed_mps > SLIP_RMS_MIN_SPEED_MPS
            self._run += 1.0
            self._run *= locked
            np.maximum(self._longest, self._run, out=self._longest)
            self._running = bool(locked.any())
        return newly

    def _flush(self, index: np.ndarray) -> None:
        ids = self.ids[index]
        self.peak_voltage_v[ids] = self._peak[index]
        self.longest_lock_periods[ids] = self._longest[:, index].max(axis=0)

    def keep(self, index: np.ndarray) -> None:
        drop = np.ones(self.size, dtype=bool)
        drop[index] = False
        self._flush(np.nonzero(drop)[0])
        super().keep(index)
        self.ids = self.ids[index]
        self._peak, self._prev_stopped = self._peak[index], self._prev_stopped[index]
        self._run, self._longest = self._run[:, index], self._longest[:, index]

    def finish(self) -> None:
        self._flush(np.arange(self.size))


@contextmanager
def observed() -> Iterator[list[_ObservedPlant]]:
    """Within the block, ``run_batch`` builds :class:`_ObservedPlant`; yields the list of those built."""
    with _LOCK:
        built: list[_ObservedPlant] = []
        original = _batch.BatchPlant
        _batch.BatchPlant = _ObservedPlant  # type: ignore[misc]
        _ObservedPlant.recorders = built
        try:
            yield built
        finally:
            _batch.BatchPlant = original  # type: ignore[misc]
            _ObservedPlant.recorders = None
