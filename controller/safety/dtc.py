"""DTC memory: the fault kinds, their DTCs and reactions, and the counter-based debouncing.

One entry per (fault kind, wheel or message), a UDS 3-byte code, the ISO 14229-1 status byte and a
counter-based fault detection counter (FDC, -128..127, AUTOSAR Dem style): failed at +127, passed at -128.
A failing sample jumps up to 0 first; time-qualified monitors step +127 (fail at once), single-sample
conditions step ``+43`` (3 periods).  Healing steps -2 per passing period.  docs/reliability.md has the
fault -> detection -> reaction -> DTC -> lamp table.

Each period the monitors (:mod:`controller.safety.monitors`) write one raw result per entry into
:attr:`DtcMemory.raw` (1 failing, -1 passing, 0 not tested) and :meth:`DtcMemory.debounce` matures them.
Fixed-size ``array`` state built once; no containers per period.
"""

from __future__ import annotations

from array import array
from enum import IntEnum
from typing import Any, Final, NamedTuple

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
    PRS_STUCK = 18  #: brake pressure does not move while the valve model swings (frozen sensor)
    MC_SIGNAL = 9  #: master-cylinder pressure SNA or out of range
    ACC_SIGNAL = 10  #: longitudinal acceleration SNA or out of range
    AMP_TRACKING = 11  #: measured stack voltage far from the command (or SNA)
    AMP_OPEN_LOAD = 12  #: amplifier reports open load on the channel
    AMP_SHORT = 13  #: amplifier reports short / over-current on the channel
    AMP_DEGRADED = 14  #: amplifier reports saturation / over-temperature / tracking error
    DEADLINE = 15  #: own deadline misses in a row (watchdog)
    INTERNAL = 16  #: exception in the ECU cycle
    CAN_ERROR_PASSIVE = 19  #: own CAN controller error passive (or worse): error counters >= 128
    CAN_BUS_OFF = 20  #: own CAN controller bus-off (or recovering from it): off the bus
    WATCHDOG_RESET = 21  #: the node started after a reset by the hardware watchdog (abs_hal_reset_cause)


class Reaction(IntEnum):
    """What an active fault does to the mode (worst one wins)."""

    WARNING = 0  #: lamp on, nothing dropped: the mode stays what the other faults make it
    WHEEL = 1  #: that wheel in pass-through: DEGRADED, PASSIVE from two wheels on
    SENSOR = 2  #: input dropped, ABS continues: DEGRADED (lamp on)
    PASSIVE = 3  #: ABS off, conventional braking, recoverable
    FAILSAFE = 4  #: latched until restart, stacks discharged


class FaultClass(NamedTuple):
    """How one :class:`FaultKind` is reported and what it does."""

    reaction: Reaction
    latched: bool  #: stays active until restart once failed
    fdc_step_up: int  #: FDC step per failing period (FDC_MAX: fail at once, FDC_STEP_SAMPLE: 3 periods)
    letter: str  #: DTC system letter: "C" chassis, "U" network
    codes: tuple[int, ...]  #: DTC number per wheel FL, FR, RL, RR, or one (per message: code + slot)
    failure_type: int  #: ISO 14229-1 failure-type byte


_WSS: Final = (0x0035, 0x0040, 0x0045, 0x0050)  # GM wheel-speed sensor codes FL, FR, RL, RR
_PRS: Final = (0x0131, 0x0132, 0x0133, 0x0134)  # brake-pressure sensors (project codes)
_AMP: Final = (0x1001, 0x1002, 0x1003, 0x1004)  # piezo channels (manufacturer range C1xxx)
_COM: Final = (0x1100,)  # U1100 + receive slot
FAULT_TABLE: Final[dict[FaultKind, FaultClass]] = {
    FaultKind.COM_TIMEOUT: FaultClass(Reaction.PASSIVE, False, FDC_MAX, "U", _COM, 0x87),
    FaultKind.COM_E2E: FaultClass(Reaction.PASSIVE, False, FDC_MAX, "U", _COM, 0x83),
    FaultKind.COM_COUNTER: FaultClass(Reaction.PASSIVE, False, FDC_MAX, "U", _COM, 0x82),
    FaultKind.WSS_SIGNAL: FaultClass(Reaction.WHEEL, False, FDC_STEP_SAMPLE, "C", _WSS, 0x29),
    FaultKind.WSS_ERRATIC: FaultClass(Reaction.WHEEL, True, FDC_MAX, "C", _WSS, 0x0F),
    FaultKind.WSS_DROPOUT: FaultClass(Reaction.WHEEL, True, FDC_MAX, "C", _WSS, 0x18),
    FaultKind.WSS_SPREAD: FaultClass(Reaction.WHEEL, True, FDC_MAX, "C", _WSS, 0x64),
    FaultKind.PRS_SIGNAL: FaultClass(Reaction.WHEEL, False, FDC_STEP_SAMPLE, "C", _PRS, 0x29),
    FaultKind.PRS_PLAUSIBILITY: FaultClass(Reaction.WHEEL, True, FDC_MAX, "C", _PRS, 0x64),
    # SAE J2012 failure type 0x26: "signal rate of change below threshold"
    FaultKind.PRS_STUCK: FaultClass(Reaction.WHEEL, True, FDC_MAX, "C", _PRS, 0x26),
    FaultKind.MC_SIGNAL: FaultClass(Reaction.PASSIVE, False, FDC_STEP_SAMPLE, "C", (0x0136,), 0x29),
    FaultKind.ACC_SIGNAL: FaultClass(Reaction.SENSOR, False, FDC_STEP_SAMPLE, "C", (0x0190,), 0x29),
    FaultKind.AMP_TRACKING: FaultClass(Reaction.WHEEL, True, FDC_MAX, "C", _AMP, 0x92),
    FaultKind.AMP_OPEN_LOAD: FaultClass(Reaction.WHEEL, True, FDC_STEP_SAMPLE, "C", _AMP, 0x13),
    FaultKind.AMP_SHORT: FaultClass(Reaction.FAILSAFE, True, FDC_STEP_SAMPLE, "C", _AMP, 0x11),
    FaultKind.AMP_DEGRADED: FaultClass(Reaction.WHEEL, True, FDC_STEP_SAMPLE, "C", _AMP, 0x1C),
    FaultKind.DEADLINE: FaultClass(Reaction.FAILSAFE, True, FDC_MAX, "C", _COM, 0x47),
    FaultKind.INTERNAL: FaultClass(Reaction.FAILSAFE, True, FDC_MAX, "C", _COM, 0x49),
    # U0001 "high speed CAN communication bus": the ECU's own controller. Failure type 0x88 is SAE J2012's
    # "bus off"; J2012 has none for error passive, 0x8F ("erratic") is the project's choice for it. Listed
    # after the others so that a bus-off found in the same period as error passive is LastDtc.
    FaultKind.CAN_ERROR_PASSIVE: FaultClass(Reaction.WARNING, False, FDC_MAX, "U", (0x0001,), 0x8F),
    FaultKind.CAN_BUS_OFF: FaultClass(Reaction.PASSIVE, False, FDC_MAX, "U", (0x0001,), 0x88),
    # C1101-47: J2012 failure type 0x47 "watchdog / safety uC failure", as DEADLINE's C1100-47 (the node's
    # own watchdog of a starved tick) with the next code: the same fault seen by the hardware watchdog, the
    # same reaction (FAILSAFE, latched until the next power-on). Raised in the first period after the reset.
    FaultKind.WATCHDOG_RESET: FaultClass(Reaction.FAILSAFE, True, FDC_MAX, "C", (0x1101,), 0x47),
}
WHEEL_KINDS: Final = frozenset(k for k, v in FAULT_TABLE.items() if len(v.codes) == 4)
COM_KINDS: Final = (FaultKind.COM_TIMEOUT, FaultKind.COM_E2E, FaultKind.COM_COUNTER)


def dtc_number(letter: str, code: int, failure_type: int) -> int:
    """24-bit UDS DTC: ``dtc_number("C", 0x0035, 0x18) == 0x403518`` (C0035-18)."""
    return ((("PCBU".index(letter) << 14) | code) << 8) | failure_type


def dtc_text(number: int) -> str:
    """ISO text form of a 24-bit DTC, e.g. ``C0035-18``."""
    hi = number >> 8
    return f"{'PCBU'[hi >> 14]}{hi & 0x3FFF:04X}-{number & 0xFF:02X}"


class DtcEntry(NamedTuple):
    """Description of one DTC slot (built once; the per-period state lives in :class:`DtcMemory`)."""

    kind: FaultKind
    index: int  #: wheel 0..3, message slot, or 0
    number: int  #: 24-bit UDS DTC
    reaction: int  #: :class:`Reaction` value
    latched: bool
    step_up: int  #: FDC step per failing period

    @property
    def text(self) -> str:
        return dtc_text(self.number)


def _entries(n_slots: int) -> tuple[tuple[DtcEntry, ...], list[int]]:
    """All DTC entries in :data:`FAULT_TABLE` order and the first entry index of each kind."""
    entries: list[DtcEntry] = []
    base = [0] * (max(FaultKind) + 1)
    for kind, fc in FAULT_TABLE.items():
        base[kind] = len(entries)
        if kind in COM_KINDS:
            numbers = [dtc_number(fc.letter, fc.codes[0] + slot, fc.failure_type) for slot in range(n_slots)]
        else:
            numbers = [dtc_number(fc.letter, code, fc.failure_type) for code in fc.codes]
        entries.extend(DtcEntry(kind, i, number, int(fc.reaction), fc.latched, fc.fdc_step_up)
                       for i, number in enumerate(numbers))
    return tuple(entries), base


class DtcLookups:
    """Diagnostics lookups over a DTC memory's arrays (``entries``, the entry bases ``_base``, ``status``,
    ``latched``): shared by :class:`DtcMemory` and the C backend's view of ``abs_dtc_memory_t``
    (:class:`controller.safety.backend.DtcDiagnostics`), so both answer the same queries."""

    entries: tuple[DtcEntry, ...]
    _base: list[int]
    status: Any
    latched: Any

    def entry_index(self, kind: FaultKind, index: int = 0) -> int:
        """Index of the DTC entry of ``kind`` for wheel / slot ``index``."""
        return self._base[kind] + index

    def failed(self, kind: FaultKind, index: int = 0) -> bool:
        """testFailed (or latched) for that entry."""
        e = self._base[kind] + index
        return (self.status[e] & ST_TEST_FAILED) != 0 or self.latched[e] != 0

    def active(self) -> list[DtcEntry]:
        """Entries with testFailed or latched (diagnostics; allocates)."""
        status, latched = self.status, self.latched
        return [e for i, e in enumerate(self.entries) if status[i] & ST_TEST_FAILED or latched[i]]

    def ever_failed(self) -> list[DtcEntry]:
        """Entries that failed in this operation cycle (diagnostics; allocates)."""
        return [e for i, e in enumerate(self.entries) if self.status[i] & ST_FAILED_THIS_CYCLE]


class DtcMemory(DtcLookups):
    """Status, FDC and latch of every DTC entry; :meth:`debounce` once per period."""

    def __init__(self, n_slots: int, period_s: float) -> None:
        """``n_slots``: receive slots (one COM_* entry each); ``period_s``: the ECU period (confirmation)."""
        self.entries, self._base = _entries(n_slots)
        m = len(self.entries)
        self.confirm_periods = round(CONFIRM_S / period_s)
        self.step = array("h", [e.step_up for e in self.entries])
        self.reaction = array("b", [e.reaction for e in self.entries])
        self.latch_cfg = array("b", [1 if e.latched else 0 for e in self.entries])
        self.wheel_of = array("b", [e.index if e.kind in WHEEL_KINDS else -1 for e in self.entries])
        self.fdc = array("h", [0] * m)
        self.status = array("B", [ST_INITIAL] * m)
        self.latched = array("b", [0] * m)
        self.failed_periods = array("q", [0] * m)
        self.first_failed_ns = array("q", [-1] * m)  # for the fault benchmark (detection time)
        #: this period's monitor results: 1 failing, -1 passing, 0 not tested
        self.raw = array("b", [0] * m)
        self._raw_clear = array("b", [0] * m)
        self.last_dtc = 0  #: the DTC that failed most recently (ABS_StatusDtc)
        self.last_dtc_status = 0  #: its status byte
        self._last_e = -1
        self.active_dtcs = 0  #: entries testFailed or latched after the last debounce

    # ------------------------------------------------------------------ lookups
    def base(self, kind: int) -> int:
        """Index of the first entry of ``kind`` (entries of a kind are consecutive: wheel or slot order)."""
        return self._base[kind]

    # ------------------------------------------------------------------ per period
    def clear_raw(self) -> None:
        """Start of a period: every entry "not tested" (a slice copy: no per-entry loop, no allocation)."""
        self.raw[:] = self._raw_clear

    def debounce(self, now_ns: int) -> None:
        """Mature this period's raw results into FDC, status byte and latch; counts the active entries."""
        raw = self.raw
        fdc = self.fdc
        status = self.status
        latched = self.latched
        step = self.step
        confirm = self.confirm_periods
        active = 0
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
                f = (f if f > 0 else 0) + step[e]
                if f >= FDC_MAX:
                    f = FDC_MAX
                    if not st & ST_TEST_FAILED:
                        st |= ST_TEST_FAILED | ST_FAILED_THIS_CYCLE | ST_PENDING | ST_FAILED_SINCE_CLEAR
                        if self.first_failed_ns[e] < 0:
                            self.first_failed_ns[e] = now_ns
                        if self.latch_cfg[e]:
                            latched[e] = 1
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
            if st & ST_TEST_FAILED or latched[e]:
                st |= ST_WARNING_INDICATOR
                active += 1
            else:
                st &= ~ST_WARNING_INDICATOR & 0xFF
            status[e] = st
        self.active_dtcs = active
        if self._last_e >= 0:
            self.last_dtc_status = status[self._last_e]
