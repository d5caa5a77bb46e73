"""ECU runtime: the loops that drive one ECU node (:class:`controller.node.EcuNode`) on a bus.

:class:`EcuRuntime` drives a node on a python-can bus in one of two modes:

* ``realtime``: fixed step on the shared real-time layer (:class:`common.realtime.Ratekeeper`, the
  plant's too): absolute schedule ``t_k = t_0 + k*T`` on an injectable clock (no drift), hybrid wait
  (block in ``recv``, decoding frames as they arrive, until ``spin_s`` before the deadline, then spin),
  ``gc`` frozen and disabled after start-up.  Each cycle drains all received frames without blocking,
  runs the node, sends (:class:`common.canbus.BusLink`).  A *deadline miss* is a cycle whose work ended
  after the next release time; an *overrun* is a whole period skipped (the schedule then jumps by whole
  periods so the phase is kept and no burst of catch-up cycles follows).  Both counters are sent in
  ``ABS_Status``.
  A *stall* is a cycle that ended ``STALL_MAX_S`` (10 ms) or more after its deadline: once the ECU is
  out of INIT the supervisor latches FAILSAFE on it (DEADLINE), whatever the period.
* ``lockstep``: no timer; the node steps once per complete sensor set (the arrival of the set's last
  frame, ``PIEZO_BrakePressure``).  ECU time is ``k*T`` (k = steps done), so the run, and a replay of its
  log, are deterministic.

Clean start: the safe command (0 V, PASS_THROUGH) is sent until every input the core needs has been
valid once.  Clean stop (:meth:`EcuRuntime.request_stop`, wired to SIGINT/SIGTERM): the safe command and
an ``ABS_Status`` with the discharge request are sent, logs are flushed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Final

import can

from common.canbus import BusLink
from common.realtime import MonotonicClock, Ratekeeper, RateKeptLoop, gc_paused
from common.realtime import set_realtime_priority as set_realtime_priority  # re-exported: abs-ecu, bench
from controller.io.shell import SET_TRIGGER_SLOT
from controller.node import CalibrationRefusedError, EcuConfig, EcuNode
from controller.safety.supervisor import STALL_MAX_S
from dbc.codec import MessageCodec

LOCKSTEP_IDLE_S: Final = 3.0  # lockstep: no sensor set for this long -> command the safe state once
HEARTBEAT_S: Final = 0.010  # lockstep, before the first set: ABS_Status so the plant sees the ECU
# Real-time phase lock: a real ABS ECU samples its sensors synchronously with its task; over an
# asynchronous bus the same is obtained by steering the cycle to run just after the sensor set arrives,
# which removes up to one period of transport delay.  The steering is bounded (2 % of T per period), so
# the loop stays a fixed-step loop on its own clock and free-runs when no sensor frames arrive.
SYNC_LEAD_S: Final = 1.0e-4
SYNC_MAX_FRACTION: Final = 0.02


@dataclass(slots=True)
class LoopStats:
    """Timing statistics of a real-time run (ns): wake-up lateness and cycle work time."""

    cycles: int = 0
    deadline_misses: int = 0
    overruns: int = 0
    stalls: int = 0
    lateness_p50_us: float = 0.0
    lateness_p99_us: float = 0.0
    lateness_max_us: float = 0.0
    work_p50_us: float = 0.0
    work_p99_us: float = 0.0
    work_max_us: float = 0.0
    frames_rx: int = 0
    frames_tx: int = 0
    frames_rejected: int = 0
    log_errors: int = 0

    def as_dict(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in self.__slots__}  # type: ignore[attr-defined]


class EcuRuntime(RateKeptLoop):
    """Drives an :class:`EcuNode` on a python-can bus (see the module docstring for the modes).

    The schedule is the shared :class:`common.realtime.Ratekeeper` (``rk``) on ``clock``; frames go out
    and into the log through one :class:`common.canbus.BusLink` (``link``), as in the plant.
    :meth:`request_stop` (signal-handler compatible): the current cycle finishes, the safe state is
    commanded, :meth:`run` returns.
    """

    def __init__(self, node: EcuNode, bus: can.BusABC, log: Any | None = None,
                 clock: MonotonicClock | None = None,
                 spin_s: float = 2.0e-4, channel: str | None = None, sync: bool = True,
                 sync_lead_s: float = SYNC_LEAD_S) -> None:
        """``log``: a python-can listener (``can.Logger``) that gets every received and sent frame.

        ``sync``: real time only, lock the cycle phase onto the arrival of the sensor set (the cycle runs
        ``sync_lead_s`` after it), moving each release by at most ``SYNC_MAX_FRACTION`` of a period.
        """
        self.node = node
        self.bus = bus
        self.link = BusLink(bus, log, channel)
        self.rk = Ratekeeper(node.config.period_s, clock, spin_s)
        self.clock = self.rk.clock
        self.period_ns = self.rk.period_ns
        self.stall_ns = round(STALL_MAX_S * 1e9)
        self.stats = LoopStats()
        self.frames_rx = 0
        self.sync = sync
        self.sync_lead_ns = int(sync_lead_s * 1e9)
        self.sync_max_ns = int(self.period_ns * SYNC_MAX_FRACTION)
        self._trigger_ns = -1  # monotonic arrival of the last sensor-set trigger (-1: none this period)

    # ------------------------------------------------------------------ frame I/O
    def _send_tx(self) -> None:
        node, send = self.node, self.link.send
        for i in range(node.n_tx):
            m = node.tx[i]
            # bytes(): python-can keeps a bytearray by reference, and m.buf is rewritten next period
            send(m.frame_id, bytes(m.buf), m.length)

    def _handle(self, msg: can.Message, now_ns: int) -> int:
        self.frames_rx += 1
        if self.link.log is not None:
            self.link.record(msg)
        if msg.is_error_frame or msg.is_remote_frame:
            self.node.on_error_frame()
            return -1
        if msg.is_extended_id:
            self.node.on_unknown()  # 29-bit 0x020 is not our 11-bit 0x020
            return -1
        try:
            return self.node.on_frame(msg.arbitration_id, msg.data, msg.dlc, now_ns)
        except Exception:  # a decoder failure is an internal error (latched FAILSAFE), not a crash
            self.node.safety.internal_error = 1
            return -1

    def _cycle(self, now_ns: int, stopping: bool = False) -> None:
        """``node.cycle`` guarded: an exception anywhere in the cycle (the core step is guarded inside
        it) is an internal error (latched FAILSAFE from the next cycle on) and this period sends the
        safe command, or nothing if even that fails (the amplifier discharges on a silent bus)."""
        node = self.node
        try:
            node.cycle(now_ns, stopping)
        except CalibrationRefusedError:
            # not a fault to ride through: the ECU was asked to run without a target slip. Safe command,
            # then the loop ends with the message (abs-ecu exit 2), never pass-through braking in silence.
            node.safety.internal_error = 1
            self.send_safe(now_ns)
            raise
        except Exception:
            node.safety.internal_error = 1
            node.n_tx = 0
            try:
                node.tx[0] = node.shell.encode_cmd(node.out, True, node._max_step_v, node._limit_v)
                node.n_tx = 1
            except Exception:
                pass

    def _drain(self, now_ns: int) -> None:
        recv = self.bus.recv
        while True:
            msg = recv(0.0)
            if msg is None:
                return
            if self._handle(msg, now_ns) == SET_TRIGGER_SLOT:
                self._trigger_ns = now_ns

    def _rx_for(self, timeout_s: float) -> None:
        """The sleep of the hybrid wait: block in ``recv`` for at most ``timeout_s`` and decode what comes;
        arrival times of the sensor-set trigger feed the phase lock."""
        msg = self.bus.recv(timeout_s)
        if msg is not None:
            t = self.clock.now_ns()
            if self._handle(msg, t) == SET_TRIGGER_SLOT:
                self._trigger_ns = t

    def send_safe(self, now_ns: int) -> None:
        """Command the safe state: PASS_THROUGH, discharge request, voltage slewed to 0 V (then once more,
        for a lossy bus)."""
        sent = self.node.shell.sent_v
        for k in range(8):
            self._cycle(now_ns + k * self.period_ns, stopping=True)
            self._send_tx()
            if k >= 1 and sent[0] == 0.0 and sent[1] == 0.0 and sent[2] == 0.0 and sent[3] == 0.0:
                break

    # ------------------------------------------------------------------ loops
    def _phase_adjust(self, release_ns: int) -> int:
        """Phase lock onto the sensor set: how much earlier the next release should be (bounded), from
        how long the set waited for the cycle released at ``release_ns`` beyond ``sync_lead_s``."""
        if not self.sync or self._trigger_ns < 0:
            return 0
        err = (release_ns - self._trigger_ns) - self.sync_lead_ns
        self._trigger_ns = -1
        adj = err // 4
        if adj > self.sync_max_ns:
            return self.sync_max_ns
        if adj < -self.sync_max_ns:
            return -self.sync_max_ns
        return adj

    def run_realtime(self, duration_s: float | None = None) -> LoopStats:
        """Fixed-step loop until :meth:`request_stop` (or ``duration_s``); returns timing statistics."""
        rk, node = self.rk, self.node
        with gc_paused():
            t0 = rk.start()
            end_ns = t0 + int(duration_s * 1e9) if duration_s is not None else None
            while not rk.stop_requested:
                start = rk.begin()
                self._drain(start)
                self._cycle(start)
                self._send_tx()
                late = rk.end(self._phase_adjust(rk.release_ns))
                if late > 0:  # the supervisor's inputs (DEADLINE) and ABS_Status' counters
                    node.deadline_misses += 1
                    if late >= self.stall_ns:
                        node.stalls += 1
                    node.overruns += rk.last_skipped
                if end_ns is not None and rk.release_ns >= end_ns:
                    break
                rk.wait(self._rx_for)
            self.send_safe(self.clock.now_ns())
        self._finish_stats(rk.cycles)
        return self.stats

    def run_lockstep(self, duration_s: float | None = None, idle_s: float = LOCKSTEP_IDLE_S) -> LoopStats:
        """Step once per complete sensor set; ECU time = steps * T.  Returns statistics."""
        node, clock, period = self.node, self.clock, self.period_ns
        wall0 = clock.now_ns()
        last_rx = wall0
        last_hb = wall0 - int(HEARTBEAT_S * 1e9)
        idle_safe_sent = False
        with gc_paused():
            while not self.rk.stop_requested:
                if duration_s is not None and clock.now_ns() - wall0 > duration_s * 1e9:
                    break
                msg = self.bus.recv(0.005)
                wall = clock.now_ns()
                if msg is None:
                    if node.k == 0 and wall - last_hb >= HEARTBEAT_S * 1e9:
                        self._send_one(node.heartbeat())
                        last_hb = wall
                    elif node.k > 0 and not idle_safe_sent and wall - last_rx > idle_s * 1e9:
                        # The plant went silent: defined state without waiting for a signal.
                        self.send_safe(node.k * period)
                        idle_safe_sent = True
                    continue
                last_rx = wall
                now = node.k * period
                if self._handle(msg, now) == SET_TRIGGER_SLOT:
                    idle_safe_sent = False
                    self._cycle(now)
                    self._send_tx()
            self.send_safe(node.k * period)
        self._finish_stats(0)
        return self.stats

    def _send_one(self, m: MessageCodec) -> None:
        node = self.node
        node.tx[0] = m
        node.n_tx = 1
        self._send_tx()

    def _finish_stats(self, n: int) -> None:
        st, rk, link = self.stats, self.rk, self.link
        st.cycles = n if n else self.node.k
        st.deadline_misses = self.node.deadline_misses
        st.overruns = self.node.overruns
        st.stalls = self.node.stalls
        st.lateness_p50_us, st.lateness_p99_us, st.lateness_max_us = rk.lateness_us()
        st.work_p50_us, st.work_p99_us, st.work_max_us = rk.work_us()
        st.frames_rx = self.frames_rx
        st.frames_tx = link.frames_tx
        st.frames_rejected = self.node.shell.frames_rejected
        st.log_errors = link.log_errors
        link.close_log()


def replay(log_path: str, config: EcuConfig) -> tuple[list[bytes], list[bytes]]:
    """Feed the non-ECU frames of a lockstep log into a fresh :class:`EcuNode`.

    Returns ``(produced, logged)``: the ``ABS_PiezoCmd`` payloads the fresh ECU computes, one per
    complete sensor set, and those found in the log.  For a lockstep log they are equal byte for byte.
    """
    node = EcuNode(config)
    tx_ids = node.shell.tx_ids
    cmd_id = node.shell.cmd.frame_id
    period = round(config.period_s * 1e9)
    produced: list[bytes] = []
    logged: list[bytes] = []
    for msg in can.LogReader(log_path):
        if msg.is_error_frame:
            continue
        if msg.arbitration_id in tx_ids:
            if msg.arbitration_id == cmd_id:
                logged.append(bytes(msg.data))
            continue
        now = node.k * period
        if node.on_frame(msg.arbitration_id, msg.data, msg.dlc, now) == SET_TRIGGER_SLOT:
            node.cycle(now)
            produced.append(bytes(node.shell.cmd.buf))
    return produced, logged

