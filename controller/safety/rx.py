"""Receive supervision: the per-message E2E state machine, the counter bucket and deadline monitoring.

Once per received frame the I/O shell hands the codec's E2E check result (:class:`dbc.codes.E2EStatus`; the
codec has already checked DLC, the P11C CRC/Data-ID nibble and the counter) to :meth:`RxChecker.on_status`.
Per message this adds

* the AUTOSAR ``E2E_SM`` window state machine NODATA -> INIT -> VALID <-> INVALID over the last
  ``E2E_WINDOW`` check results (OK / ERROR counts; REPEATED and WRONG_SEQUENCE count as neither, as in
  ``E2E_SM.c``).  Data of a message is used only in VALID;
* an opendbc-style leaky bucket for counters beyond the tolerance (REPEATED, WRONG_SEQUENCE, 0xF):
  +1 per bad counter, -1 per good one, fault at ``MAX_WRONG_COUNTERS``;
* deadline monitoring: ``timeout_s = max(TIMEOUT_CYCLES * GenMsgCycleTime, TIMEOUT_MIN_S)``, checked
  every ECU period (:meth:`RxChecker.fresh` / :meth:`RxChecker.usable`), so a silent message is detected at
  most one period after its timeout.

:class:`RxStatus` is the record the shell fills beside it from the accepted frames' signals (SNA flags, the
amplifier's fault codes) for the per-period monitors (:mod:`controller.safety.monitors`).

Pure logic: no I/O, no clock reads (times in ns arrive as arguments), fixed-size ``array`` state.
"""

from __future__ import annotations

from array import array
from typing import Final

from dbc.codes import E2EStatus

# Four cycles: a single lost frame (E2E OK_SOME_LOST) or one late 1-ms frame must not invalidate the
# input; the floor keeps 1-ms messages usable across the jitter of a desktop OS / websocket hub.
TIMEOUT_CYCLES: Final = 4
TIMEOUT_MIN_S: Final = 0.010

# Receive slots of the ECU (index into RxChecker); the order is also the shell's dispatch order
# (controller.io.shell.RX_MESSAGES).
SLOT_PRESSURE: Final = 0
SLOT_WSS_FRONT: Final = 1
SLOT_WSS_REAR: Final = 2
SLOT_VEH: Final = 3
SLOT_AMP_STATUS: Final = 4
SLOT_AMP_FAULT: Final = 5
SLOT_SIM_CONTROL: Final = 6
SLOT_TRUTH_SPEED: Final = 7
SLOT_TRUTH_SLIP: Final = 8
N_SLOTS: Final = 9
#: Slots whose loss or corruption is a fault (the SIM_* harness frames are not vehicle messages).
COM_SLOTS: Final = (SLOT_PRESSURE, SLOT_WSS_FRONT, SLOT_WSS_REAR, SLOT_VEH, SLOT_AMP_STATUS, SLOT_AMP_FAULT)

# AUTOSAR E2E_SM configuration (E2E_SM.h names).  Window of 4 results: one corrupted frame is tolerated,
# two in four make the message INVALID; leaving INVALID needs a window with 3 OKs and no error.
E2E_WINDOW: Final = 4
MIN_OK_INIT: Final = 1
MAX_ERR_INIT: Final = 1
MIN_OK_VALID: Final = 1
MAX_ERR_VALID: Final = 1
MIN_OK_INVALID: Final = 3
MAX_ERR_INVALID: Final = 0
MAX_WRONG_COUNTERS: Final = 5  # opendbc safety.h: leaky bucket limit of bad counters

# E2E_SM states
SM_NODATA: Final = 0
SM_INIT: Final = 1
SM_VALID: Final = 2
SM_INVALID: Final = 3

_POPCOUNT4: Final = b"\x00\x01\x01\x02\x01\x02\x02\x03\x01\x02\x02\x03\x02\x03\x03\x04"

# Plain ints of the E2E statuses (a per-frame path: no enum attribute loads there).
_OK: Final = int(E2EStatus.OK)
_OK_SOME_LOST: Final = int(E2EStatus.OK_SOME_LOST)
_INITIAL: Final = int(E2EStatus.INITIAL)
_WRONG_CRC: Final = int(E2EStatus.WRONG_CRC)
_WRONG_DLC: Final = int(E2EStatus.WRONG_DLC)
_INVALID_COUNTER: Final = int(E2EStatus.INVALID_COUNTER)


def timeout_for_cycle_s(cycle_time_s: float) -> float:
    """Reception timeout in s for a message with DBC cycle time ``cycle_time_s`` (0 = not cyclic)."""
    if cycle_time_s <= 0.0:
        return TIMEOUT_MIN_S * 10.0
    return max(TIMEOUT_CYCLES * cycle_time_s, TIMEOUT_MIN_S)


class RxChecker:
    """Per-message reception state of ``n`` slots (slot numbers are assigned by the I/O shell).

    Counters (``array('q')`` per slot, for diagnostics and tests): ``accepted``, ``rejected``,
    ``crc_errors``, ``dlc_errors``, ``counter_errors`` (repeated, wrong sequence, 0xF), ``lost``
    (frames missing inside the tolerance, OK_SOME_LOST).
    """

    __slots__ = ("accepted", "bucket", "counter_errors", "crc_errors", "dlc_errors", "err_bits", "last_ok_ns",
                 "lost", "ok_bits", "rejected", "seen", "sm", "timeout_ns")

    def __init__(self, timeouts_s: list[float]) -> None:
        """``timeouts_s[slot]``: reception timeout of each slot in s."""
        n = len(timeouts_s)
        self.timeout_ns = array("q", [round(t * 1e9) for t in timeouts_s])
        self.last_ok_ns = array("q", [0] * n)
        self.seen = array("b", [0] * n)  # 1 once an accepted frame arrived
        self.sm = array("b", [SM_NODATA] * n)
        self.ok_bits = array("b", [0] * n)  # window of the last E2E_WINDOW results, newest in bit 0
        self.err_bits = array("b", [0] * n)
        self.bucket = array("b", [0] * n)
        self.accepted = array("q", [0] * n)
        self.rejected = array("q", [0] * n)
        self.crc_errors = array("q", [0] * n)
        self.dlc_errors = array("q", [0] * n)
        self.counter_errors = array("q", [0] * n)
        self.lost = array("q", [0] * n)

    def on_status(self, slot: int, status: int, now_ns: int) -> bool:
        """Account one E2E check result of ``slot``; True when the frame's data may be stored."""
        ok = status == _OK or status == _OK_SOME_LOST or status == _INITIAL
        err = status == _WRONG_CRC or status == _WRONG_DLC or status == _INVALID_COUNTER
        if ok:
            self.accepted[slot] += 1
            self.last_ok_ns[slot] = now_ns
            self.seen[slot] = 1
            if status == _OK_SOME_LOST:
                self.lost[slot] += 1
            if self.bucket[slot] > 0:
                self.bucket[slot] -= 1
        else:
            self.rejected[slot] += 1
            if status == _WRONG_CRC or status == _INVALID_COUNTER:
                self.crc_errors[slot] += 1
            elif status == _WRONG_DLC:
                self.dlc_errors[slot] += 1
            if not err or status == _INVALID_COUNTER:
                self.counter_errors[slot] += 1
                if self.bucket[slot] < MAX_WRONG_COUNTERS:
                    self.bucket[slot] += 1
        # E2E_SM: shift the result into the window, take the state transition (inline: once per frame)
        okb = ((self.ok_bits[slot] << 1) | (1 if ok else 0)) & 0xF
        erb = ((self.err_bits[slot] << 1) | (1 if err else 0)) & 0xF
        self.ok_bits[slot] = okb
        self.err_bits[slot] = erb
        okc = _POPCOUNT4[okb]
        erc = _POPCOUNT4[erb]
        st = self.sm[slot]
        if st == SM_NODATA and not err:
            st = SM_INIT
        if st == SM_INIT:
            if erc > MAX_ERR_INIT:
                st = SM_INVALID
            elif okc >= MIN_OK_INIT:
                st = SM_VALID
        elif st == SM_VALID:
            if erc > MAX_ERR_VALID or okc < MIN_OK_VALID:
                st = SM_INVALID
        elif st == SM_INVALID and erc <= MAX_ERR_INVALID and okc >= MIN_OK_INVALID:
            st = SM_VALID
        self.sm[slot] = st
        return ok

    def fresh(self, slot: int, now_ns: int) -> bool:
        """True if ``slot`` had an accepted frame within its timeout before ``now_ns``."""
        return self.seen[slot] != 0 and now_ns - self.last_ok_ns[slot] <= self.timeout_ns[slot]

    def usable(self, slot: int, now_ns: int) -> bool:
        """Fresh, E2E_SM VALID and counters within tolerance: the slot's data may be used."""
        return (self.seen[slot] != 0 and now_ns - self.last_ok_ns[slot] <= self.timeout_ns[slot]
                and self.sm[slot] == SM_VALID and self.bucket[slot] < MAX_WRONG_COUNTERS)


class RxStatus:
    """Status of the latest accepted signals, filled by the I/O shell per frame, read by the monitors.

    The codec's SNA flags are per message and only describe the last frame, so the shell keeps them per
    wheel here.  C: one struct of fixed-size fields.
    """

    __slots__ = ("acc_sna", "amp_fault_code", "mc_sna", "prs_sna", "wss_sna")

    def __init__(self) -> None:
        self.wss_sna = array("b", [0] * 4)  #: 1 = WhlSpd_<wheel> was SNA in its last accepted frame
        self.prs_sna = array("b", [0] * 4)  #: 1 = BrkPrs_<wheel> was SNA
        self.acc_sna = 0  #: VehAccLong SNA
        self.mc_sna = 0  #: MstCylPrs SNA
        #: PIEZO_AmpFault code per channel (:class:`dbc.codes.AmpFault` value; SNA when not decodable)
        self.amp_fault_code = array("b", [0] * 4)
