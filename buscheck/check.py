"""The observer: feed it every frame seen on the bus (:meth:`Checker.feed`), read the counts.

Per DBC message (:class:`MessageStats`):

* **DLC**: a frame whose length differs from the DBC's is counted and checked no further (as a receiver
  rejects it: ``E2EStatus.WRONG_DLC``);
* **E2E** (P11C messages), with the project's receiver :class:`dbc.e2e.P11Receiver`
  (``MaxDeltaCounter`` = :data:`dbc.e2e.DEFAULT_MAX_DELTA_COUNTER`, as the ECU): a frame failing the CRC
  check is a *wrong Data-ID nibble* when byte 1's high nibble is not this message's, else a *CRC error*;
  counter 0xF is an *invalid counter*; a good frame with the last counter again is *repeated*; a counter
  step beyond the next one is *skipped* (``lost`` frames missing, up to ``MaxDeltaCounter - 1`` in a row)
  or a *wrong sequence* (a larger jump, which a receiver rejects).  Frames the checker itself rejected
  (DLC, CRC, nibble, counter 0xF) consumed a counter value at the sender, so the step after them is
  expected to be larger by their number: one corrupted frame is one CRC error, not also a skip;
* **signals** of every frame with the right length and a good CRC (decoded raw by cantools): a raw SNA
  code is counted as SNA, any other value outside the DBC ``[minimum|maximum]`` as *out of range*;
* **arrival times** (for the period statistics of :mod:`buscheck.report`).

Frames with an ID the DBC does not define (11- and 29-bit IDs are different IDs), error frames and
remote frames are counted for the whole bus; every data frame adds its worst-case length
(:func:`dbc.bus.frame_bits_worst_case`) to the bus load.
"""

from __future__ import annotations

import heapq
from array import array
from dataclasses import dataclass, field

import can
from cantools.database.can import Database

from buscheck.expect import MessageRule, message_rules
from dbc import e2e
from dbc.bus import frame_bits_worst_case

__all__ = ["REORDER_WINDOW_S", "Checker", "First", "MessageStats", "UnknownStats"]

_COUNTER_MODULO = e2e.COUNTER_MAX + 1
#: Frames are checked in timestamp order within this window (s), see :meth:`Checker.feed`.
REORDER_WINDOW_S = 1.0


@dataclass(slots=True)
class First:
    """Where a finding was first seen: frame number in the input (1-based) and its timestamp."""

    frame: int
    timestamp: float


@dataclass(slots=True)
class MessageStats:
    """What was observed of one DBC message."""

    rule: MessageRule
    count: int = 0
    dlc_mismatch: int = 0
    dlc_seen: set[int] = field(default_factory=set)
    crc_error: int = 0
    wrong_data_id: int = 0
    invalid_counter: int = 0
    repeated: int = 0
    skipped: int = 0
    lost: int = 0
    wrong_sequence: int = 0
    out_of_range: dict[str, int] = field(default_factory=dict)
    extreme: dict[str, tuple[float, float]] = field(default_factory=dict)  # lowest, highest offending
    sna: dict[str, int] = field(default_factory=dict)
    first: dict[str, First] = field(default_factory=dict)  # finding kind -> first occurrence
    stamps: array = field(default_factory=lambda: array("d"))
    rx: e2e.P11Receiver | None = None
    _rejected: int = 0  # frames rejected since the last CRC-good one (each consumed a sender counter)

    def __post_init__(self) -> None:
        if self.rule.e2e_data_id is not None:
            self.rx = e2e.P11Receiver(self.rule.e2e_data_id, self.rule.length)

    def _found(self, kind: str, frame: int, t: float) -> None:
        if kind not in self.first:
            self.first[kind] = First(frame, t)

    def observe(self, msg: can.Message, frame: int) -> None:
        """Check one frame of this message (``frame``: its number in the input, for the report)."""
        t = float(msg.timestamp)
        self.count += 1
        self.stamps.append(t)
        data = bytes(msg.data)
        n = len(data)
        if n != self.rule.length or msg.dlc != self.rule.length:
            self.dlc_mismatch += 1
            self.dlc_seen.add(msg.dlc)
            self._found("dlc", frame, t)
            self._rejected += 1
            return
        rx = self.rx
        if rx is not None:
            last = rx.counter
            status = rx.check(data, n)
            if status == e2e.E2EStatus.WRONG_CRC:
                if (data[1] >> 4) != rx.nibble:
                    self.wrong_data_id += 1
                    self._found("data_id", frame, t)
                else:
                    self.crc_error += 1
                    self._found("crc", frame, t)
                self._rejected += 1
                return
            if status == e2e.E2EStatus.INVALID_COUNTER:
                self.invalid_counter += 1
                self._found("invalid_counter", frame, t)
                self._rejected += 1
                return
            if status == e2e.E2EStatus.REPEATED:
                self.repeated += 1
                self._found("repeated", frame, t)
            elif status in (e2e.E2EStatus.OK_SOME_LOST, e2e.E2EStatus.WRONG_SEQUENCE):
                missing = (rx.counter - last) % _COUNTER_MODULO - 1
                unexplained = missing - self._rejected
                if 0 < unexplained < rx.max_delta_counter:
                    self.skipped += 1
                    self.lost += unexplained
                    self._found("skipped", frame, t)
                elif unexplained > 0:
                    self.wrong_sequence += 1
                    self._found("wrong_sequence", frame, t)
            self._rejected = 0
        self._check_signals(data, frame, t)

    def _check_signals(self, data: bytes, frame: int, t: float) -> None:
        raw = self.rule.message.decode(data, decode_choices=False, scaling=False)
        for s in self.rule.signals:
            r = raw[s.name]
            if s.sna_raw is not None and r == s.sna_raw:
                self.sna[s.name] = self.sna.get(s.name, 0) + 1
                self._found(f"sna:{s.name}", frame, t)
                continue
            phys = s.physical(float(r))
            if s.out_of_range(phys):
                self.out_of_range[s.name] = self.out_of_range.get(s.name, 0) + 1
                lo, hi = self.extreme.get(s.name, (phys, phys))
                self.extreme[s.name] = (min(lo, phys), max(hi, phys))
                self._found(f"range:{s.name}", frame, t)


@dataclass(slots=True)
class UnknownStats:
    """Frames of one ID the DBC does not define."""

    frame_id: int
    extended: bool
    count: int = 0
    dlc_seen: set[int] = field(default_factory=set)
    first: First | None = None


class Checker:
    """Observe a bus against ``db``; ``node``: check only the messages that DBC node sends.

    Messages of other nodes still count for the bus load; unknown IDs are reported whatever ``node`` is
    (they are traffic the DBC does not define, and could be the node under test).
    """

    def __init__(self, db: Database, node: str | None = None) -> None:
        self.db = db
        self.node = node
        self.rules = message_rules(db)
        self.stats: dict[str, MessageStats] = {
            r.name: MessageStats(r) for r in self.rules if node is None or node in r.senders
        }
        self._by_key: dict[tuple[int, bool], MessageRule] = {(r.frame_id, r.extended): r for r in self.rules}
        self.unknown: dict[tuple[int, bool], UnknownStats] = {}
        self.frames = 0  # every frame fed, error frames included
        self.other_node_frames = 0
        self.error_frames = 0
        self.remote_frames = 0
        self.bits = 0  # worst-case bits of the data and remote frames
        self.t_first: float | None = None
        self.t_last: float | None = None
        self.bus_error = ""  # live: why receiving stopped early (the adapter failed), else ""
        self._pending: list[tuple[float, int, can.Message]] = []  # heap: (timestamp, frame number, frame)

    def feed(self, msg: can.Message) -> None:
        """Take one frame as read; it is checked once no earlier-stamped frame can still arrive.

        Frames are checked in timestamp order, not read order: the timestamp is taken when the frame
        enters the host's CAN stack (the bus order), while two sockets may read frames in different
        orders (on an SMP kernel vcan delivers through the sending CPU's backlog; seen in the QEMU guest:
        two ``ABS_Status`` frames 48 ms apart read swapped under load, see tests/test_vcan_e2e.py
        ``bus_order``).  A frame is held until a frame stamped :data:`REORDER_WINDOW_S` later has been
        read (:meth:`flush` releases the rest); frames with equal stamps keep their read order.
        """
        self.frames += 1
        t = float(msg.timestamp)
        self.t_first = t if self.t_first is None else min(self.t_first, t)
        self.t_last = t if self.t_last is None else max(self.t_last, t)
        heapq.heappush(self._pending, (t, self.frames, msg))
        horizon = self.t_last - REORDER_WINDOW_S
        while self._pending and self._pending[0][0] < horizon:
            _, n, m = heapq.heappop(self._pending)
            self._check(m, n)

    def flush(self) -> None:
        """Check every frame still held (end of the input)."""
        while self._pending:
            _, n, m = heapq.heappop(self._pending)
            self._check(m, n)

    @property
    def pending(self) -> int:
        """Frames read but not yet checked (at most :data:`REORDER_WINDOW_S` of traffic)."""
        return len(self._pending)

    def _check(self, msg: can.Message, frame: int) -> None:
        t = float(msg.timestamp)
        if msg.is_error_frame:
            self.error_frames += 1
            return
        self.bits += frame_bits_worst_case(min(msg.dlc, 8), msg.is_extended_id)
        if msg.is_remote_frame:
            self.remote_frames += 1
            return
        key = (msg.arbitration_id, bool(msg.is_extended_id))
        rule = self._by_key.get(key)
        if rule is None:
            u = self.unknown.get(key)
            if u is None:
                u = self.unknown[key] = UnknownStats(*key, first=First(frame, t))
            u.count += 1
            u.dlc_seen.add(msg.dlc)
            return
        st = self.stats.get(rule.name)
        if st is None:
            self.other_node_frames += 1
            return
        st.observe(msg, frame)
