"""Minimal per-message reception supervision: freshness from the DBC cycle times.

This is the seam for the full supervisor (E2E state machine / leaky bucket, plausibility, DTC
debouncing, mode manager: a later issue).  Today it only answers "was an accepted frame of this
message received within its timeout?", with

    timeout_s = max(TIMEOUT_CYCLES * GenMsgCycleTime, TIMEOUT_MIN_S)

Times are integers in ns on the caller's clock: ``time.monotonic_ns`` in real time, the step index
times the period in lockstep (so a lockstep run, and its replay, are deterministic).
Allocation-free after construction (``array`` slots, integer arithmetic only).
"""

from __future__ import annotations

from array import array
from typing import Final

# Four cycles: a single lost frame (E2E OK_SOME_LOST) or one late 1-ms frame must not invalidate the
# input; the floor keeps 1-ms messages usable across the jitter of a desktop OS / websocket hub.
TIMEOUT_CYCLES: Final = 4
TIMEOUT_MIN_S: Final = 0.010


def timeout_for_cycle_s(cycle_time_s: float) -> float:
    """Reception timeout in s for a message with DBC cycle time ``cycle_time_s`` (0 = not cyclic)."""
    if cycle_time_s <= 0.0:
        return TIMEOUT_MIN_S * 10.0
    return max(TIMEOUT_CYCLES * cycle_time_s, TIMEOUT_MIN_S)


class RxSupervisor:
    """Freshness of ``n`` supervised messages (slot numbers are assigned by the I/O shell)."""

    __slots__ = ("accepted", "last_ok_ns", "rejected", "seen", "timeout_ns")

    def __init__(self, timeouts_s: list[float]) -> None:
        """``timeouts_s[slot]``: reception timeout of each slot in s."""
        n = len(timeouts_s)
        self.timeout_ns = array("q", [round(t * 1e9) for t in timeouts_s])
        self.last_ok_ns = array("q", [0] * n)
        self.seen = array("b", [0] * n)  # 1 once an accepted frame arrived
        self.accepted = array("q", [0] * n)  # counters for diagnostics
        self.rejected = array("q", [0] * n)

    def ok(self, slot: int, now_ns: int) -> None:
        """An accepted (E2E OK / OK_SOME_LOST / INITIAL) frame of ``slot`` arrived at ``now_ns``."""
        self.last_ok_ns[slot] = now_ns
        self.seen[slot] = 1
        self.accepted[slot] += 1

    def bad(self, slot: int) -> None:
        """A frame of ``slot`` was rejected by the codec (DLC, CRC, counter)."""
        self.rejected[slot] += 1

    def fresh(self, slot: int, now_ns: int) -> bool:
        """True if ``slot`` had an accepted frame within its timeout before ``now_ns``."""
        return self.seen[slot] != 0 and now_ns - self.last_ok_ns[slot] <= self.timeout_ns[slot]

    def reset(self) -> None:
        """Forget all receptions (restart)."""
        for i in range(len(self.seen)):
            self.seen[i] = 0
            self.last_ok_ns[i] = 0
