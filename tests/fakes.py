"""Fake time for the real-time loops (common.realtime): one fake clock and a bus that waits on it.

Both process runtimes take a clock (``now_ns()``, ``sleep(s)``), so their loops run here without real
time: every clock read advances ``tick_ns`` (a spin terminates), a sleep advances by its duration, and
:class:`FakeClockBus` blocks on the fake clock instead of the wall clock.  Used by tests/test_runtime.py,
tests/test_watchdog.py and tests/test_realtime.py (and the ``fake_clock`` fixture of conftest.py).
"""

from __future__ import annotations

from collections import deque

import can

PERIOD_NS = 1_000_000
TICK_NS = 1_000  # each clock read advances 1 us, so spinning terminates


class FakeClock:
    """Monotonic fake: ``t`` ns, starting at ``start_ns`` (10 periods: no negative release times)."""

    def __init__(self, start_ns: int = 10 * PERIOD_NS, tick_ns: int = TICK_NS) -> None:
        self.t = start_ns
        self.tick_ns = tick_ns

    def now_ns(self) -> int:
        self.t += self.tick_ns
        return self.t

    def sleep(self, seconds: float) -> None:
        self.t += int(seconds * 1e9)


class FakeClockBus(can.BusABC):
    """A python-can bus whose ``recv`` returns the queued ``rx`` frames, or waits its timeout on the fake
    clock (``BusABC.recv`` re-polls on the wall clock).  Subclasses record what is sent."""

    def __init__(self, clock: FakeClock) -> None:
        self.clock = clock
        self.rx: deque[can.Message] = deque()
        super().__init__(channel="fake")

    def recv(self, timeout: float | None = None) -> can.Message | None:
        if self.rx:
            return self.rx.popleft()
        if timeout:
            self.clock.sleep(timeout)
        return None

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        raise AssertionError("not used")
