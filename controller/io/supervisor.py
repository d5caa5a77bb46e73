"""ECU supervision: reception checks, plausibility monitors, DTC debouncing and the mode manager.

Layers (docs/reliability.md has the full fault -> detection -> reaction -> DTC -> lamp table):

1. **Reception** (:class:`RxSupervisor`, once per received frame): the codec has already checked DLC, the
   P11C CRC/Data-ID nibble and the counter (:mod:`dbc.e2e`).  Per message this adds

   * the AUTOSAR ``E2E_SM`` window state machine NODATA -> INIT -> VALID <-> INVALID over the last
     ``E2E_WINDOW`` check results (OK / ERROR counts; REPEATED and WRONG_SEQUENCE count as neither, as in
     ``E2E_SM.c``).  Data of a message is used only in VALID;
   * an opendbc-style leaky bucket for counters beyond the tolerance (REPEATED, WRONG_SEQUENCE, 0xF):
     +1 per bad counter, -1 per good one, fault at ``MAX_WRONG_COUNTERS``;
   * deadline monitoring: ``timeout_s = max(TIMEOUT_CYCLES * GenMsgCycleTime, TIMEOUT_MIN_S)``, checked
     every ECU period, so a silent message is detected at most one period after its timeout.

2. **Monitors** (:class:`Supervisor.update`, once per period): signal range / SNA, wheel-speed jump beyond
   physical acceleration (GM "erratic"), one wheel at zero while the others move (GM "dropout"),
   brake pressure against the nominal valve model driven by the measured stack voltage, measured stack
   voltage against the command, amplifier fault codes, own deadline misses in a row.

3. **DTCs**: one entry per (fault kind, wheel or message), UDS 3-byte code, ISO 14229-1 status byte and
   a counter-based fault detection counter (FDC, -128..127, AUTOSAR Dem style): failed at +127, passed
   at -128.  A failing sample jumps up to 0 first; time-qualified monitors step +127 (fail at once),
   single-sample conditions step ``+43`` (3 periods).  Healing steps -2 per passing period.

4. **Modes** (:class:`controller.core.types.Mode`): INIT (lamp on, self-check until every supervised
   message is VALID and fresh) -> ACTIVE; DEGRADED = one wheel channel in pass-through; PASSIVE = ABS off,
   conventional braking, recoverable; FAILSAFE latched until restart.  Decisions reach the core through
   the ``*_valid`` flags (:meth:`Supervisor.apply`); the safe output itself is written by the shell.

Times are integers in ns on the caller's clock.  Allocation-free after construction: ``array`` slots,
integer/float arithmetic only (tests/test_shell.py checks memory growth of the whole cycle).
"""

from __future__ import annotations

from array import array
from enum import IntEnum
from typing import Final

from controller.core.params import ControllerParams
from controller.core.types import Inputs, Mode

# Four cycles: a single lost frame (E2E OK_SOME_LOST) or one late 1-ms frame must not invalidate the
# input; the floor keeps 1-ms messages usable across the jitter of a desktop OS / websocket hub.
TIMEOUT_CYCLES: Final = 4
TIMEOUT_MIN_S: Final = 0.010

# Receive slots of the ECU (index into RxSupervisor); the order is also the shell's dispatch order.
SLOT_PRESSURE: Final = 0
SLOT_WSS_FRONT: Final = 1
SLOT_WSS_REAR: Final = 2
SLOT_VEH: Final = 3
SLOT_AMP_STATUS: Final = 4
SLOT_AMP_FAULT: Final = 5
SLOT_SIM_CONTROL: Final = 6
SLOT_TRUTH_SPEED: Final = 7
SLOT_TRUTH_SLIP: Final = 8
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

# --- plausibility calibration (SI) -------------------------------------------------------------
# Wheel-speed jump: a wheel cannot change speed faster than (full-scale brake torque + peak tyre
# torque) / inertia; beyond that *plus* a sensor margin the sample is an "erratic" occurrence.
# GM "erratic": >= 20 km/h within 10 ms (556 m/s^2, /r = wheel rad/s^2), three times with at most 0.2 s
# between them.  A single jump beyond the physical bound is erratic at once.
WSS_JUMP_MARGIN_RADPS: Final = 3.0  # tone-ring quantisation / jitter allowance per sample
WSS_ERRATIC_MPS2: Final = (20.0 / 3.6) / 0.010
WSS_ERRATIC_COUNT: Final = 3
WSS_ERRATIC_WINDOW_S: Final = 0.2
# Spread: a wheel faster than every other wheel by more than 2 m/s + 30 % of their fastest for 0.3 s
# (a braked wheel cannot be faster than the vehicle; stuck or offset sensors are).
WSS_SPREAD_MPS: Final = 2.0
WSS_SPREAD_RATIO: Final = 0.3
WSS_SPREAD_S: Final = 0.3
# Dropout (GM C0035 etc., SI): one wheel at zero while the others are above 8 km/h and within
# 11 km/h of each other, for 0.2 s.
WSS_ZERO_MPS: Final = 0.1
WSS_DROPOUT_OTHERS_MPS: Final = 8.0 / 3.6
WSS_DROPOUT_SPREAD_MPS: Final = 11.0 / 3.6
WSS_DROPOUT_S: Final = 0.2
# Brake pressure against the nominal valve model (ECU side: ControllerParams().plant).
PRS_RESIDUAL_PA: Final = 40.0e5  # fixed part: offset uncertainty, sensor, model lag
PRS_RESIDUAL_GAIN: Final = 0.3  # + this share of |K_v*V| (stack gain uncertainty is 20 %)
PRS_RESIDUAL_S: Final = 0.10  # continuous disagreement needed
PASS_THROUGH_TAU_S: Final = 0.005  # nominal bypass time constant (hydraulics, calibration)
# Stack voltage: measured (PIEZO_AmpStatus, 10 ms) against the last commands.
AMP_TRACK_V: Final = 40.0
AMP_TRACK_FRAMES: Final = 3  # consecutive AmpStatus frames (30 ms)
CMD_HISTORY: Final = 8  # commands kept for the comparison (transport delay of a bus)
DEADLINE_MISSES_IN_A_ROW: Final = 5  # watchdog: the loop is late 5 periods in a row
# Watchdog for one long stall: a cycle that ends this long after its deadline (the runtime measures it and
# counts it in ``stalls``) is a DEADLINE fault at once, whatever the period. Equal to the ECU's shortest
# receive timeout: after such a gap its inputs went stale and the estimator integrated over a hole. Five
# late cycles in a row never see it (the loop catches up in one). Armed only once the ECU has left INIT:
# real-time start-up is slow.
STALL_MAX_S: Final = TIMEOUT_MIN_S
# DTC maturation
FDC_MAX: Final = 127
FDC_MIN: Final = -128
FDC_STEP_SAMPLE: Final = 43  # single-sample condition: failed after 3 periods
FDC_STEP_DOWN: Final = 2  # healing: about 128 periods from failed to passed
CONFIRM_S: Final = 0.1  # testFailed this long in the operation cycle -> confirmedDTC

# ISO 14229-1 DTC status bits
ST_TEST_FAILED: Final = 0x01
ST_FAILED_THIS_CYCLE: Final = 0x02
ST_PENDING: Final = 0x04
ST_CONFIRMED: Final = 0x08
ST_NOT_COMPLETED_SINCE_CLEAR: Final = 0x10
ST_FAILED_SINCE_CLEAR: Final = 0x20
ST_NOT_COMPLETED_THIS_CYCLE: Final = 0x40
ST_WARNING_INDICATOR: Final = 0x80
ST_INITIAL: Final = ST_NOT_COMPLETED_SINCE_CLEAR | ST_NOT_COMPLETED_THIS_CYCLE
# an entry with none of these bits, not latched and passed (or untested) is settled: debounce skips it
_FAILED_OR_LAMP: Final = ST_TEST_FAILED | ST_WARNING_INDICATOR


class FaultKind(IntEnum):
    """Supervised fault kinds; each has one DTC per wheel or per message (docs/reliability.md)."""

    COM_TIMEOUT = 1  #: supervised message missing beyond its timeout
    COM_E2E = 2  #: E2E_SM INVALID: CRC / DLC / counter-0xF errors in the window
    COM_COUNTER = 3  #: repeated or skipped counters beyond tolerance (leaky bucket)
    WSS_SIGNAL = 4  #: wheel speed SNA or out of range
    WSS_ERRATIC = 5  #: wheel speed jumps beyond physical acceleration
    WSS_DROPOUT = 6  #: wheel at zero while the others move
    WSS_SPREAD = 17  #: wheel faster than all the others beyond the braking spread (stuck / offset)
    PRS_SIGNAL = 7  #: brake pressure SNA or out of range
    PRS_PLAUSIBILITY = 8  #: brake pressure disagrees with the valve model of the command
    MC_SIGNAL = 9  #: master-cylinder pressure SNA or out of range
    ACC_SIGNAL = 10  #: longitudinal acceleration SNA or out of range
    AMP_TRACKING = 11  #: measured stack voltage far from the command (or SNA)
    AMP_OPEN_LOAD = 12  #: amplifier reports open load on the channel
    AMP_SHORT = 13  #: amplifier reports short / over-current on the channel
    AMP_DEGRADED = 14  #: amplifier reports saturation / over-temperature / tracking error
    DEADLINE = 15  #: own deadline misses in a row (watchdog)
    INTERNAL = 16  #: exception in the ECU cycle


class Reaction(IntEnum):
    """What an active fault does to the mode (worst one wins)."""

    WHEEL = 1  #: that wheel in pass-through: DEGRADED, PASSIVE from two wheels on
    SENSOR = 2  #: input dropped, ABS continues: DEGRADED (lamp on)
    PASSIVE = 3  #: ABS off, conventional braking, recoverable
    FAILSAFE = 4  #: latched until restart, stacks discharged


_WSS: Final = (0x0035, 0x0040, 0x0045, 0x0050)  # GM wheel-speed sensor codes FL, FR, RL, RR
_PRS: Final = (0x0131, 0x0132, 0x0133, 0x0134)  # brake-pressure sensors (project codes)
_AMP: Final = (0x1001, 0x1002, 0x1003, 0x1004)  # piezo channels (manufacturer range C1xxx)
#: kind -> (reaction, latched, FDC step up, DTC letter, DTC base number, failure-type byte)
#: Per wheel kinds use base + wheel offset (FL, FR, RL, RR), per message kinds base + slot.
FAULT_TABLE: Final[dict[FaultKind, tuple[Reaction, bool, int, str, tuple[int, ...], int]]] = {
    FaultKind.COM_TIMEOUT: (Reaction.PASSIVE, False, FDC_MAX, "U", (0x1100,), 0x87),
    FaultKind.COM_E2E: (Reaction.PASSIVE, False, FDC_MAX, "U", (0x1100,), 0x83),
    FaultKind.COM_COUNTER: (Reaction.PASSIVE, False, FDC_MAX, "U", (0x1100,), 0x82),
    FaultKind.WSS_SIGNAL: (Reaction.WHEEL, False, FDC_STEP_SAMPLE, "C", _WSS, 0x29),
    FaultKind.WSS_ERRATIC: (Reaction.WHEEL, True, FDC_MAX, "C", _WSS, 0x0F),
    FaultKind.WSS_DROPOUT: (Reaction.WHEEL, True, FDC_MAX, "C", _WSS, 0x18),
    FaultKind.WSS_SPREAD: (Reaction.WHEEL, True, FDC_MAX, "C", _WSS, 0x64),
    FaultKind.PRS_SIGNAL: (Reaction.WHEEL, False, FDC_STEP_SAMPLE, "C", _PRS, 0x29),
    FaultKind.PRS_PLAUSIBILITY: (Reaction.WHEEL, True, FDC_MAX, "C", _PRS, 0x64),
    FaultKind.MC_SIGNAL: (Reaction.PASSIVE, False, FDC_STEP_SAMPLE, "C", (0x0136,), 0x29),
    FaultKind.ACC_SIGNAL: (Reaction.SENSOR, False, FDC_STEP_SAMPLE, "C", (0x0190,), 0x29),
    FaultKind.AMP_TRACKING: (Reaction.WHEEL, True, FDC_MAX, "C", _AMP, 0x92),
    FaultKind.AMP_OPEN_LOAD: (Reaction.WHEEL, True, FDC_STEP_SAMPLE, "C", _AMP, 0x13),
    FaultKind.AMP_SHORT: (Reaction.FAILSAFE, True, FDC_STEP_SAMPLE, "C", _AMP, 0x11),
    FaultKind.AMP_DEGRADED: (Reaction.WHEEL, True, FDC_STEP_SAMPLE, "C", _AMP, 0x1C),
    FaultKind.DEADLINE: (Reaction.FAILSAFE, True, FDC_MAX, "C", (0x1100,), 0x47),
    FaultKind.INTERNAL: (Reaction.FAILSAFE, True, FDC_MAX, "C", (0x1100,), 0x49),
}
WHEEL_KINDS: Final = frozenset(k for k, v in FAULT_TABLE.items() if len(v[4]) == 4)
COM_KINDS: Final = (FaultKind.COM_TIMEOUT, FaultKind.COM_E2E, FaultKind.COM_COUNTER)
# Plain ints of the kinds the per-period loops index with (no enum attribute lookups there).
_COM_TIMEOUT: Final = int(FaultKind.COM_TIMEOUT)
_COM_E2E: Final = int(FaultKind.COM_E2E)
_COM_COUNTER: Final = int(FaultKind.COM_COUNTER)
_WSS_SIGNAL: Final = int(FaultKind.WSS_SIGNAL)
_WSS_ERRATIC: Final = int(FaultKind.WSS_ERRATIC)
_PRS_SIGNAL: Final = int(FaultKind.PRS_SIGNAL)
_AMP_TRACKING: Final = int(FaultKind.AMP_TRACKING)
_AMP_OPEN_LOAD: Final = int(FaultKind.AMP_OPEN_LOAD)
_AMP_SHORT: Final = int(FaultKind.AMP_SHORT)
_AMP_DEGRADED: Final = int(FaultKind.AMP_DEGRADED)

# PIEZO_AmpFault codes (DBC value table)
AMP_CODE_OPEN: Final = 1
AMP_CODE_SHORT: Final = 2
AMP_CODE_OVER_CURRENT: Final = 3
AMP_CODE_SNA: Final = 15


def dtc_number(letter: str, code: int, failure_type: int) -> int:
    """24-bit UDS DTC: ``dtc_number("C", 0x0035, 0x18) == 0x403518`` (C0035-18)."""
    return ((("PCBU".index(letter) << 14) | code) << 8) | failure_type


def dtc_text(number: int) -> str:
    """ISO text form of a 24-bit DTC, e.g. ``C0035-18``."""
    hi = number >> 8
    return f"{'PCBU'[hi >> 14]}{hi & 0x3FFF:04X}-{number & 0xFF:02X}"


def timeout_for_cycle_s(cycle_time_s: float) -> float:
    """Reception timeout in s for a message with DBC cycle time ``cycle_time_s`` (0 = not cyclic)."""
    if cycle_time_s <= 0.0:
        return TIMEOUT_MIN_S * 10.0
    return max(TIMEOUT_CYCLES * cycle_time_s, TIMEOUT_MIN_S)


class RxSupervisor:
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
        ok = status == 0x00 or status == 0x20 or status == 0x04  # OK, OK_SOME_LOST, INITIAL
        err = status == 0x02 or status == 0x03 or status == 0x05  # WRONG_CRC, WRONG_DLC, counter 0xF
        if ok:
            self.accepted[slot] += 1
            self.last_ok_ns[slot] = now_ns
            self.seen[slot] = 1
            if status == 0x20:
                self.lost[slot] += 1
            if self.bucket[slot] > 0:
                self.bucket[slot] -= 1
        else:
            self.rejected[slot] += 1
            if status == 0x02 or status == 0x05:
                self.crc_errors[slot] += 1
            elif status == 0x03:
                self.dlc_errors[slot] += 1
            if not err or status == 0x05:
                self.counter_errors[slot] += 1
                if self.bucket[slot] < MAX_WRONG_COUNTERS:
                    self.bucket[slot] += 1
        # E2E_SM window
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

    def ok(self, slot: int, now_ns: int) -> None:
        """An accepted frame of ``slot`` arrived at ``now_ns`` (same as ``on_status(slot, OK, now_ns)``)."""
        self.on_status(slot, 0x00, now_ns)

    def bad(self, slot: int) -> None:
        """A frame of ``slot`` was rejected (wrong CRC)."""
        self.on_status(slot, 0x02, 0)

    def fresh(self, slot: int, now_ns: int) -> bool:
        """True if ``slot`` had an accepted frame within its timeout before ``now_ns``."""
        return self.seen[slot] != 0 and now_ns - self.last_ok_ns[slot] <= self.timeout_ns[slot]

    def usable(self, slot: int, now_ns: int) -> bool:
        """Fresh, E2E_SM VALID and counters within tolerance: the slot's data may be used."""
        return (self.seen[slot] != 0 and now_ns - self.last_ok_ns[slot] <= self.timeout_ns[slot]
                and self.sm[slot] == SM_VALID and self.bucket[slot] < MAX_WRONG_COUNTERS)

    def reset(self) -> None:
        """Forget all receptions (restart)."""
        for i in range(len(self.seen)):
            self.seen[i] = 0
            self.last_ok_ns[i] = 0
            self.sm[i] = SM_NODATA
            self.ok_bits[i] = 0
            self.err_bits[i] = 0
            self.bucket[i] = 0


class DtcEntry:
    """Description of one DTC slot (built once; the per-period state lives in :class:`Supervisor`)."""

    __slots__ = ("index", "kind", "latched", "number", "reaction", "step_up")

    def __init__(self, kind: FaultKind, index: int, number: int) -> None:
        reaction, latched, step, _, _, _ = FAULT_TABLE[kind]
        self.kind = kind
        self.index = index  # wheel 0..3, message slot, or 0
        self.number = number
        self.reaction = int(reaction)
        self.latched = latched
        self.step_up = step

    @property
    def text(self) -> str:
        return dtc_text(self.number)


class Supervisor:
    """Monitors, DTC memory and the mode manager of the ECU (one instance per ECU, allocation-free).

    The I/O shell owns the frames and calls :meth:`wheel_sample` (per wheel-speed frame) and
    :meth:`update` (per period); ``com_slots`` are the RX slots whose loss is a fault (the harness
    messages are not).
    """

    def __init__(self, params: ControllerParams, com_slots: tuple[int, ...], n_slots: int) -> None:
        self.params = params
        self.com_slots = com_slots
        n = params.plant
        # wheel angular acceleration bound: full-scale brake torque + peak tyre torque (mu 1.2, front
        # load at 1 g deceleration), over the wheel inertia
        fn_max = n.mass_kg / (2.0 * (n.l_front_m + n.l_rear_m)) * n.g_mps2 * (n.l_rear_m + n.h_cg_m)
        torque = n.brake_gain_nm_per_pa * params.max_pressure_pa + 1.2 * fn_max * n.wheel_radius_m
        self.wheel_accel_max_radps2 = torque / n.wheel_inertia_kgm2
        self.wheel_erratic_radps2 = WSS_ERRATIC_MPS2 / n.wheel_radius_m
        entries: list[DtcEntry] = []
        self._base = [0] * (max(FaultKind) + 1)
        for kind, (_, _, _, letter, bases, ft) in FAULT_TABLE.items():
            self._base[kind] = len(entries)
            if kind in COM_KINDS:
                for slot in range(n_slots):
                    entries.append(DtcEntry(kind, slot, dtc_number(letter, bases[0] + slot, ft)))
            elif len(bases) == 4:
                for w in range(4):
                    entries.append(DtcEntry(kind, w, dtc_number(letter, bases[w], ft)))
            else:
                entries.append(DtcEntry(kind, 0, dtc_number(letter, bases[0], ft)))
        self.entries: tuple[DtcEntry, ...] = tuple(entries)
        m = len(entries)
        self._step = array("h", [e.step_up for e in entries])
        self._reaction = array("b", [e.reaction for e in entries])
        self._latch_cfg = array("b", [1 if e.latched else 0 for e in entries])
        self._wheel_of = array("b", [e.index if e.kind in WHEEL_KINDS else -1 for e in entries])
        self.fdc = array("h", [0] * m)
        self.status = array("B", [ST_INITIAL] * m)
        self.latched = array("b", [0] * m)
        self.failed_periods = array("q", [0] * m)
        self.first_failed_ns = array("q", [-1] * m)  # for the fault benchmark (detection time)
        self._raw = array("b", [0] * m)  # this period: 1 failing, -1 passing, 0 not tested
        self._raw_clear = array("b", [0] * m)
        self.mode = int(Mode.INIT)
        self.wheel_failed = array("b", [0] * 4)
        self.accel_failed = 0
        self.last_dtc = 0
        self._last_e = -1
        self.last_dtc_status = 0
        self.active_dtcs = 0
        self.lamp = 1
        self.discharge = 1
        self.failsafe_latched = 0
        self.mode_since_ns = 0
        # monitor state
        self._ws_prev = array("d", [0.0] * 4)
        self._ws_prev_ns = array("q", [-1] * 4)
        self._erratic_n = array("b", [0] * 4)
        self._erratic_last_ns = array("q", [0] * 4)
        self._erratic_hit = array("b", [0] * 4)  # latched until evaluated in update
        self._zero_since_ns = array("q", [-1] * 4)
        self._fast_since_ns = array("q", [-1] * 4)
        self._p_hat = array("d", [0.0] * 4)
        self._p_init = 0
        self._prs_bad_since_ns = array("q", [-1] * 4)
        self._track_bad = array("b", [0] * 4)
        self._track_fail = array("b", [0] * 4)
        self._cmd_hist = array("d", [0.0] * (4 * CMD_HISTORY))
        self._cmd_mod = array("b", [0] * 4)
        self._cmd_idx = 0
        self._dl_prev = 0
        self._dl_run = 0
        self._stalls_prev = 0
        self._armed = 0  # the stall watchdog: set by the first decision other than INIT
        self.internal_error = 0

    # ------------------------------------------------------------------ lookups
    def entry_index(self, kind: FaultKind, index: int = 0) -> int:
        """Index of the DTC entry of ``kind`` for wheel / slot ``index``."""
        return self._base[kind] + index

    def failed(self, kind: FaultKind, index: int = 0) -> bool:
        """testFailed (or latched) for that entry."""
        e = self._base[kind] + index
        return (self.status[e] & ST_TEST_FAILED) != 0 or self.latched[e] != 0

    def active(self) -> list[DtcEntry]:
        """Entries with testFailed or latched (diagnostics; allocates)."""
        return [e for i, e in enumerate(self.entries) if self.status[i] & ST_TEST_FAILED or self.latched[i]]

    def ever_failed(self) -> list[DtcEntry]:
        """Entries that failed in this operation cycle (diagnostics; allocates)."""
        return [e for i, e in enumerate(self.entries) if self.status[i] & ST_FAILED_THIS_CYCLE]

    # ------------------------------------------------------------------ per-frame monitors
    def wheel_sample(self, wheel: int, w_radps: float, now_ns: int) -> None:
        """A new accepted, non-SNA wheel-speed sample: jump check against the previous one."""
        prev_ns = self._ws_prev_ns[wheel]
        if prev_ns >= 0 and now_ns > prev_ns:
            dt = (now_ns - prev_ns) * 1e-9
            if dt < 0.05:  # after a gap the previous sample is no reference
                limit = self.wheel_erratic_radps2 * dt + WSS_JUMP_MARGIN_RADPS
                jump = w_radps - self._ws_prev[wheel]
                if jump < 0.0:
                    jump = -jump
                if jump > limit:
                    if now_ns - self._erratic_last_ns[wheel] > WSS_ERRATIC_WINDOW_S * 1e9:
                        self._erratic_n[wheel] = 0
                    self._erratic_last_ns[wheel] = now_ns
                    if self._erratic_n[wheel] < 100:
                        self._erratic_n[wheel] += 1
                    big = jump > self.wheel_accel_max_radps2 * dt + WSS_JUMP_MARGIN_RADPS
                    if big or self._erratic_n[wheel] >= WSS_ERRATIC_COUNT:
                        self._erratic_hit[wheel] = 1
        self._ws_prev[wheel] = w_radps
        self._ws_prev_ns[wheel] = now_ns

    def amp_sample(self, wheel: int, meas_v: float) -> None:
        """A new measured stack voltage (PIEZO_AmpStatus): compare with the recent commands."""
        best = 1.0e9  # SNA (NaN): a bad frame, debounced like a far reading (3 frames, docs/reliability.md)
        if meas_v == meas_v:
            for k in range(CMD_HISTORY):
                d = meas_v - self._cmd_hist[4 * k + wheel]
                if d < 0.0:
                    d = -d
                if d < best:
                    best = d
        if best > AMP_TRACK_V:
            if self._track_bad[wheel] < AMP_TRACK_FRAMES:
                self._track_bad[wheel] += 1
        else:
            self._track_bad[wheel] = 0
        self._track_fail[wheel] = 1 if self._track_bad[wheel] >= AMP_TRACK_FRAMES else 0

    def command_sent(self, voltage_v: array, modulate: array) -> None:
        """Record the command that went out this period (history for the voltage and pressure checks)."""
        base = 4 * self._cmd_idx
        for i in range(4):
            self._cmd_hist[base + i] = voltage_v[i]
            self._cmd_mod[i] = modulate[i]
        self._cmd_idx = (self._cmd_idx + 1) % CMD_HISTORY

    # ------------------------------------------------------------------ per period
    def _raw_set(self, kind: int, index: int, failing: bool) -> None:
        self._raw[self._base[kind] + index] = 1 if failing else -1

    def update(self, now_ns: int, shell: object, ready: bool, deadline_misses: int, stalls: int) -> int:
        """Run the monitors on the shell's latest data, debounce, decide the mode; returns it.

        ``deadline_misses`` / ``stalls``: the runtime's running counts of late cycles and of cycles that
        ended :data:`STALL_MAX_S` or more after their deadline. DEADLINE fails on
        :data:`DEADLINE_MISSES_IN_A_ROW` late cycles in a row or, once out of INIT, on one stall.
        """
        sh = shell  # EcuShell (not imported: the shell imports this module)
        sup: RxSupervisor = sh.supervisor  # type: ignore[attr-defined]
        inp: Inputs = sh.inputs  # type: ignore[attr-defined]
        p = self.params
        raw = self._raw
        raw[:] = self._raw_clear  # all "not tested" (array slice copy: no per-entry loop, no allocation)
        # The per-slot / per-wheel monitors write raw[] directly (1 failing, -1 passing) rather than through
        # _raw_set: those ~60 method calls plus the per-entry clear loop were about a quarter of update()
        # under cProfile.
        base = self._base
        # --- communication
        b_to, b_e2e, b_cnt = base[_COM_TIMEOUT], base[_COM_E2E], base[_COM_COUNTER]
        seen, sm, bucket = sup.seen, sup.sm, sup.bucket
        for slot in self.com_slots:
            if seen[slot]:
                raw[b_to + slot] = -1 if sup.fresh(slot, now_ns) else 1
            st = sm[slot]
            if st != SM_NODATA:
                raw[b_e2e + slot] = 1 if st == SM_INVALID else -1
                raw[b_cnt + slot] = 1 if bucket[slot] >= MAX_WRONG_COUNTERS else -1
        # --- signals (evaluated only while the carrying message is usable)
        r_m = p.plant.wheel_radius_m
        w_max = p.max_speed_mps / r_m
        ok_f = sup.usable(SLOT_WSS_FRONT, now_ns)
        ok_r = sup.usable(SLOT_WSS_REAR, now_ns)
        ok_p = sup.usable(SLOT_PRESSURE, now_ns)
        ok_v = sup.usable(SLOT_VEH, now_ns)
        ok_a = sup.usable(SLOT_AMP_STATUS, now_ns)
        ok_af = sup.usable(SLOT_AMP_FAULT, now_ns)
        wss_sna = sh.wss_sna  # type: ignore[attr-defined]
        prs_sna = sh.prs_sna  # type: ignore[attr-defined]
        ws = inp.wheel_speed_radps
        pb = inp.brake_pressure_pa
        all_ws = ok_f and ok_r
        b_wss, b_err, b_prs = base[_WSS_SIGNAL], base[_WSS_ERRATIC], base[_PRS_SIGNAL]
        erratic = self._erratic_hit
        p_max = p.max_pressure_pa
        for i in range(4):
            if ok_f if i < 2 else ok_r:
                w = ws[i]
                if wss_sna[i] != 0 or not 0.0 <= w <= w_max:
                    raw[b_wss + i] = 1
                    all_ws = False
                else:
                    raw[b_wss + i] = -1
                raw[b_err + i] = 1 if erratic[i] != 0 else -1
                erratic[i] = 0
            if ok_p:
                x = pb[i]
                raw[b_prs + i] = 1 if prs_sna[i] != 0 or not 0.0 <= x <= p_max else -1
        if all_ws:
            self._dropout(now_ns, ws, r_m)
        mc_ok = False
        if ok_v:
            mc = inp.master_pressure_pa
            mc_bad = sh.mc_sna != 0 or not 0.0 <= mc <= p.max_pressure_pa  # type: ignore[attr-defined]
            self._raw_set(FaultKind.MC_SIGNAL, 0, mc_bad)
            mc_ok = not mc_bad
            a = inp.accel_mps2
            self._raw_set(FaultKind.ACC_SIGNAL, 0,
                          sh.acc_sna != 0 or not -p.max_accel_mps2 <= a <= p.max_accel_mps2)  # type: ignore[attr-defined]
        if ok_p and mc_ok and ok_a:
            self._pressure_model(now_ns, inp, p)
        else:
            self._p_init = 0
            for i in range(4):
                self._prs_bad_since_ns[i] = -1
        if ok_a:
            b_trk = base[_AMP_TRACKING]
            track = self._track_fail
            for i in range(4):
                raw[b_trk + i] = 1 if track[i] != 0 else -1
        if ok_af:
            codes = sh.amp_fault_code  # type: ignore[attr-defined]
            b_open, b_short, b_deg = base[_AMP_OPEN_LOAD], base[_AMP_SHORT], base[_AMP_DEGRADED]
            for i in range(4):
                c = codes[i]
                raw[b_open + i] = 1 if c == AMP_CODE_OPEN else -1
                raw[b_short + i] = 1 if c in (AMP_CODE_SHORT, AMP_CODE_OVER_CURRENT) else -1
                raw[b_deg + i] = 1 if c > AMP_CODE_OVER_CURRENT else -1
        # --- own timing
        if deadline_misses > self._dl_prev:
            self._dl_run += 1
        else:
            self._dl_run = 0
        self._dl_prev = deadline_misses
        stalled = self._armed != 0 and stalls > self._stalls_prev
        self._stalls_prev = stalls
        self._raw_set(FaultKind.DEADLINE, 0, self._dl_run >= DEADLINE_MISSES_IN_A_ROW or stalled)
        self._raw_set(FaultKind.INTERNAL, 0, self.internal_error != 0)
        self._debounce(now_ns)
        mode = self._decide(now_ns, ready)
        if mode != Mode.INIT:
            self._armed = 1
        return mode

    def _dropout(self, now_ns: int, ws: array, r_m: float) -> None:
        for i in range(4):
            # spread: faster than every other wheel beyond what braking slip explains
            hi_other = 0.0
            for j in range(4):
                if j != i and ws[j] > hi_other:
                    hi_other = ws[j]
            if (ws[i] - hi_other) * r_m > WSS_SPREAD_MPS + WSS_SPREAD_RATIO * hi_other * r_m:
                if self._fast_since_ns[i] < 0:
                    self._fast_since_ns[i] = now_ns
                self._raw_set(FaultKind.WSS_SPREAD, i, now_ns - self._fast_since_ns[i] >= WSS_SPREAD_S * 1e9)
            else:
                self._fast_since_ns[i] = -1
                self._raw_set(FaultKind.WSS_SPREAD, i, False)
            if ws[i] * r_m >= WSS_ZERO_MPS:
                self._zero_since_ns[i] = -1
                self._raw_set(FaultKind.WSS_DROPOUT, i, False)
                continue
            lo = 1.0e9
            hi = -1.0
            for j in range(4):
                if j != i:
                    v = ws[j] * r_m
                    if v < lo:
                        lo = v
                    if v > hi:
                        hi = v
            if lo > WSS_DROPOUT_OTHERS_MPS and hi - lo < WSS_DROPOUT_SPREAD_MPS:
                if self._zero_since_ns[i] < 0:
                    self._zero_since_ns[i] = now_ns
                zero_ns = now_ns - self._zero_since_ns[i]
                self._raw_set(FaultKind.WSS_DROPOUT, i, zero_ns >= WSS_DROPOUT_S * 1e9)
            else:
                self._zero_since_ns[i] = -1

    def _pressure_model(self, now_ns: int, inp: Inputs, p: ControllerParams) -> None:
        n = p.plant
        dt = p.period_s
        a_mod = dt / (n.valve_tau_s + dt)
        a_pt = dt / (PASS_THROUGH_TAU_S + dt)
        newest = 4 * ((self._cmd_idx + CMD_HISTORY - 1) % CMD_HISTORY)
        pmc = inp.master_pressure_pa
        for i in range(4):
            pm = inp.brake_pressure_pa[i]
            if not self._p_init:
                self._p_hat[i] = pm
            v = inp.stack_voltage_v[i]
            if v != v:
                v = self._cmd_hist[newest + i]
            kv = n.valve_gain_pa_per_v * v
            if self._cmd_mod[i]:
                target = kv + n.valve_offset_pa + n.eta_b * pmc
                if target < 0.0:
                    target = 0.0
                self._p_hat[i] += a_mod * (target - self._p_hat[i])
            else:
                self._p_hat[i] += a_pt * (pmc - self._p_hat[i])
            r = pm - self._p_hat[i]
            if r < 0.0:
                r = -r
            if kv < 0.0:
                kv = -kv
            if r > PRS_RESIDUAL_PA + PRS_RESIDUAL_GAIN * kv:
                if self._prs_bad_since_ns[i] < 0:
                    self._prs_bad_since_ns[i] = now_ns
                self._raw_set(FaultKind.PRS_PLAUSIBILITY, i,
                              now_ns - self._prs_bad_since_ns[i] >= PRS_RESIDUAL_S * 1e9)
            else:
                self._prs_bad_since_ns[i] = -1
                self._raw_set(FaultKind.PRS_PLAUSIBILITY, i, False)
        self._p_init = 1

    def _debounce(self, now_ns: int) -> None:
        raw = self._raw
        fdc = self.fdc
        status = self.status
        confirm = round(CONFIRM_S / self.params.period_s)
        active = 0
        latched = self.latched
        for e in range(len(raw)):
            r = raw[e]
            st = status[e]
            # Fast path for the common case, an entry passed and settled: nothing below would change it.
            if (
                r <= 0
                and not st & _FAILED_OR_LAMP
                and not latched[e]
                and (r == 0 or (fdc[e] == FDC_MIN and not st & ST_INITIAL))
            ):
                continue
            if r > 0:
                # Dem counter-based debounce with "jump up": a failing sample restarts from 0 (not from the
                # passed end -128), time-qualified monitors (step 127) fail at once
                f = fdc[e]
                f = (f if f > 0 else 0) + self._step[e]
                if f >= FDC_MAX:
                    f = FDC_MAX
                    if not st & ST_TEST_FAILED:
                        st |= ST_TEST_FAILED | ST_FAILED_THIS_CYCLE | ST_PENDING | ST_FAILED_SINCE_CLEAR
                        if self.first_failed_ns[e] < 0:
                            self.first_failed_ns[e] = now_ns
                        if self._latch_cfg[e]:
                            self.latched[e] = 1
                        self.last_dtc = self.entries[e].number
                        self._last_e = e
                fdc[e] = f
                st &= ~(ST_NOT_COMPLETED_SINCE_CLEAR | ST_NOT_COMPLETED_THIS_CYCLE) & 0xFF
            elif r < 0:
                f = fdc[e] - FDC_STEP_DOWN
                if f <= FDC_MIN:
                    f = FDC_MIN
                    st &= ~ST_TEST_FAILED & 0xFF
                fdc[e] = f
                st &= ~(ST_NOT_COMPLETED_SINCE_CLEAR | ST_NOT_COMPLETED_THIS_CYCLE) & 0xFF
            if st & ST_TEST_FAILED:
                self.failed_periods[e] += 1
                if self.failed_periods[e] >= confirm:
                    st |= ST_CONFIRMED
            if st & ST_TEST_FAILED or self.latched[e]:
                st |= ST_WARNING_INDICATOR
                active += 1
            else:
                st &= ~ST_WARNING_INDICATOR & 0xFF
            status[e] = st
        self.active_dtcs = active
        if self._last_e >= 0:
            self.last_dtc_status = status[self._last_e]

    def _decide(self, now_ns: int, ready: bool) -> int:
        for i in range(4):
            self.wheel_failed[i] = 0
        worst = 0
        accel = 0
        status = self.status
        # _debounce counted the failed or latched entries: with none (the normal case) skip the scan.
        for e in range(len(status) if self.active_dtcs else 0):
            if not (status[e] & ST_TEST_FAILED or self.latched[e]):
                continue
            rc = self._reaction[e]
            if rc == 1:  # WHEEL
                self.wheel_failed[self._wheel_of[e]] = 1
            elif rc == 2:  # SENSOR (accelerometer)
                accel = 1
            if rc > worst:
                worst = rc
        n_wheels = self.wheel_failed[0] + self.wheel_failed[1] + self.wheel_failed[2] + self.wheel_failed[3]
        self.accel_failed = accel
        mode = self.mode
        if worst == 4 or self.failsafe_latched:
            self.failsafe_latched = 1
            new = int(Mode.FAILSAFE)
        elif mode == Mode.INIT and not ready:
            new = int(Mode.INIT)  # self-check: every supervised input valid once
        elif worst == 3 or n_wheels >= 2:
            new = int(Mode.PASSIVE)
        elif n_wheels == 1 or accel:
            new = int(Mode.DEGRADED)
        else:
            new = int(Mode.ACTIVE)
        if new != mode:
            self.mode = new
            self.mode_since_ns = now_ns
        self.lamp = 0 if new == Mode.ACTIVE and self.active_dtcs == 0 else 1
        self.discharge = 1 if new == Mode.PASSIVE or new == Mode.FAILSAFE or new == Mode.INIT else 0
        return new

    def apply(self, inp: Inputs) -> None:
        """Express the decision in the core's inputs: faulty wheels and safe modes -> not valid."""
        mode = self.mode
        operational = mode == Mode.ACTIVE or mode == Mode.DEGRADED
        for i in range(4):
            if not operational or self.wheel_failed[i]:
                inp.wheel_speed_valid[i] = 0
                inp.pressure_valid[i] = 0
        if not operational:
            inp.master_valid = 0
            inp.accel_valid = 0
        elif self.accel_failed:
            inp.accel_valid = 0
