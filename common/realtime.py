"""The real-time layer both processes run on: clock, absolute-deadline rate keeper, priority, gc policy.

The ECU runtime (:mod:`controller.runtime`) and the plant runtime (:mod:`plant_sim.runtime`) keep their
period with the same :class:`Ratekeeper` on the same injectable :class:`Clock` (tests pass a fake one:
``tests/fakes.py``), after openpilot's ``Ratekeeper`` and ``config_realtime_process``:

* **absolute schedule**: release k is ``t_0 + k*T`` (plus any phase steering the caller asks for), never
  "now + T", so the period does not drift with the work or the wake-up latency;
* **skip-ahead**: a cycle that ends a whole period or more late skips the missed releases (counted as
  overruns) and keeps the phase, instead of a burst of catch-up cycles;
* **hybrid wait**: sleep (or block in a receive, through ``idle``) until ``spin_s`` before the deadline,
  then spin on the clock: a desktop kernel wakes a sleeper up to ~100 us late, a spin does not;
* **statistics**: wake-up lateness (start - release) and work time per cycle, kept in a ring of
  ``LATENESS_RING`` samples for percentiles, plus deadline misses and overruns.

Neutral ground (``common/``): it imports nothing of the project (tests/test_architecture.py).
"""

from __future__ import annotations

import gc
import os
import sys
import time
from array import array
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Final, Protocol

LATENESS_RING: Final = 1 << 16  # lateness/work samples kept for percentiles (~65 s at 1 kHz)


class MonotonicClock(Protocol):
    """What a loop reads time from: monotonic nanoseconds and a sleep (a fake in tests)."""

    def now_ns(self) -> int: ...

    def sleep(self, seconds: float) -> None: ...


class Clock:
    """The real time source: ``time.monotonic_ns`` and ``time.sleep``."""

    def now_ns(self) -> int:
        return time.monotonic_ns()

    def sleep(self, seconds: float) -> None:
        time.sleep(seconds)


def set_realtime_priority(priority: int) -> str | None:
    """Try SCHED_FIFO at ``priority`` (1..99) for this process; returns an error text or None.

    Like openpilot's ``config_realtime_process``: on a loaded machine a normal-priority 1-kHz loop is
    preempted for whole milliseconds.  Needs CAP_SYS_NICE (root or an rtprio limit).
    """
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError, ValueError) as exc:
        return str(exc)
    return None


def request_realtime_priority(prog: str, priority: int | None) -> None:
    """``--rt-priority N`` of a process: SCHED_FIFO, or one warning line on stderr and normal priority."""
    if priority is None:
        return
    err = set_realtime_priority(int(priority))
    if err is not None:
        print(f"{prog}: warning: SCHED_FIFO not available ({err}); normal priority", file=sys.stderr)


@contextmanager
def gc_paused() -> Iterator[None]:
    """No collector pauses inside a real-time loop: collect once, freeze the start-up objects (never
    scanned again), disable; restored on exit.  The loops' hot paths create no reference cycles."""
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()
        gc.unfreeze()


def percentiles_us(samples: array, n: int) -> tuple[float, float, float]:
    """p50, p99 and max in microseconds of the first ``min(n, len(samples))`` samples (ns); zeros if none."""
    if n <= 0:
        return 0.0, 0.0, 0.0
    s = sorted(samples[: min(n, len(samples))])
    m = len(s)
    return s[m // 2] / 1e3, s[min(m - 1, (m * 99) // 100)] / 1e3, s[-1] / 1e3


class Ratekeeper:
    """Absolute-deadline schedule of a fixed-step loop on an injectable clock.

    A cycle is ``begin()`` (wake-up: lateness sample), the caller's work, ``end()`` (work sample, next
    release, deadline-miss count, skip-ahead), then ``wait()`` until the next release.  A loop whose
    period is not bracketed that way (the plant, which waits in the middle of its period) uses the parts:
    :meth:`advance`, :meth:`wait`, :meth:`skip_ahead`.  ``release_ns`` is the next release time on the
    clock.  :meth:`request_stop` (signal-handler compatible) makes every wait return at once.
    """

    def __init__(self, period_s: float, clock: MonotonicClock | None = None, spin_s: float = 2.0e-4,
                 ring: int = LATENESS_RING) -> None:
        if ring <= 0 or ring & (ring - 1):
            raise ValueError(f"ring must be a power of two, got {ring}")
        self.clock: MonotonicClock = clock or Clock()
        self.period_ns = round(period_s * 1e9)
        self.spin_ns = int(spin_s * 1e9)
        self.release_ns = 0
        self.cycles = 0  # cycles ended (end())
        self.deadline_misses = 0  # cycles whose work ended after the next release
        self.overruns = 0  # whole periods skipped
        self.last_skipped = 0  # periods skipped by the last skip-ahead
        self.stop_requested = False
        self._mask = ring - 1
        self._late = array("q", [0] * ring)
        self._work = array("q", [0] * ring)
        self._start_ns = 0

    def request_stop(self, *_: object) -> None:
        """Signal-handler compatible: the current wait returns; the loop checks ``stop_requested``."""
        self.stop_requested = True

    def start(self) -> int:
        """First release = now; returns it."""
        self.release_ns = t0 = self.clock.now_ns()
        return t0

    def begin(self) -> int:
        """Start of a cycle: returns now and keeps its lateness against the release."""
        start = self.clock.now_ns()
        self._late[self.cycles & self._mask] = start - self.release_ns
        self._start_ns = start
        return start

    def end(self, adjust_ns: int = 0) -> int:
        """End of a cycle's work: the next release is one period later (minus ``adjust_ns``: phase steering
        by the caller); a cycle that ended after it is a deadline miss, one a whole period or more late
        skips ahead.  Returns how late the work ended against the next release, ns (> 0: a miss)."""
        done = self.clock.now_ns()
        self._work[self.cycles & self._mask] = done - self._start_ns
        self.cycles += 1
        self.release_ns += self.period_ns - adjust_ns
        late = done - self.release_ns
        self.last_skipped = 0
        if late > 0:
            self.deadline_misses += 1
            self.skip_ahead(done)
        return late

    def advance(self) -> int:
        """Next release, one period on; returns it."""
        self.release_ns += self.period_ns
        return self.release_ns

    def skip_ahead(self, now_ns: int) -> int:
        """Late by a whole period or more at ``now_ns``: move the release on by whole periods (the phase is
        kept, no burst of catch-up cycles follows).  Returns the periods skipped (counted as overruns)."""
        behind = now_ns - self.release_ns
        if behind < self.period_ns:
            self.last_skipped = 0
            return 0
        skipped = behind // self.period_ns
        self.release_ns += skipped * self.period_ns
        self.overruns += skipped
        self.last_skipped = skipped
        return skipped

    def wait(self, idle: Callable[[float], object] | None = None) -> None:
        """Hybrid wait until ``release_ns``: ``idle(timeout_s)`` (default the clock's sleep; a bus receive
        that handles what it gets may return early and is called again) until ``spin_s`` before it, then
        spin on the clock."""
        clock, deadline = self.clock, self.release_ns
        pause = idle if idle is not None else clock.sleep
        while not self.stop_requested:
            remaining = deadline - clock.now_ns()
            if remaining <= self.spin_ns:
                break
            pause((remaining - self.spin_ns) / 1e9)
        while clock.now_ns() < deadline:
            if self.stop_requested:
                return

    def lateness_us(self) -> tuple[float, float, float]:
        """Wake-up lateness (begin - release) p50, p99, max in us over the kept cycles."""
        return percentiles_us(self._late, self.cycles)

    def work_us(self) -> tuple[float, float, float]:
        """Work time (end - begin) p50, p99, max in us over the kept cycles."""
        return percentiles_us(self._work, self.cycles)


class RateKeptLoop:
    """A process loop kept by a :class:`Ratekeeper` ``rk`` (the ECU's and the plant's runtime): its stop
    request is the rate keeper's, so a signal handler (``signal.signal(SIGINT, loop.request_stop)``) ends
    the current wait at once and the loop ends after its current cycle (what it then does is its own)."""

    rk: Ratekeeper

    @property
    def stop_requested(self) -> bool:
        return self.rk.stop_requested

    def request_stop(self, *_: object) -> None:
        """Signal-handler compatible: the loop ends after its current cycle."""
        self.rk.request_stop()
