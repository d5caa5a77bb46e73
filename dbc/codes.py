"""The codes of the DBC's value tables (``VAL_`` lines of ``abs_piezo.dbc``) as ``IntEnum`` types.

The DBC is the one source of these numbers; this module spells them out so that type checkers and readers
see names (``AmpState.READY``, ``AmpFault.SATURATION``) where the code would otherwise hold ``2`` or ``5``.
``tests/test_codes.py`` checks every enum against the DBC member by member (names and values) and that
every signal with a value table of more than ``SNA`` has one, so an edit of the DBC that these enums do not
follow fails the tests.  They are written out instead of built from cantools' ``choices`` at import so that
they load without the DBC and mypy sees the members.  The ECU's core, the board's code that imports nothing
outside itself, spells out its ``Mode`` and ``Road`` the same way; the same test holds them equal to
:class:`EcuMode` and :class:`Surface`.

:data:`SIGNAL_CODES` names the enum of each signal.  Value tables that hold only ``SNA`` (the raw
"signal not available" value of an analog signal, e.g. ``BrkPrs_FL 4095``) have no enum: the codec
decodes them to NaN from the DBC itself (:mod:`dbc.codec`).

``LastDtc`` (``ABS_StatusDtc``) has no value table: it carries a 24-bit UDS DTC number
(``0x403518`` = C0035-18) built from the ECU's fault table (one DTC per fault kind and wheel or
message, docs/reliability.md), which is where those numbers live.  ``LastDtcStatus`` is the ISO
14229-1 status byte, a bit field rather than a code.

The E2E receiver statuses are no wire value (a receiver computes them, no frame carries them); they
are :class:`dbc.e2e.E2EStatus`, kept equal to ``abs_e2e_status_t`` in ``dbc/c/abs_e2e.h``, and
re-exported here so that every named code of the contract is found in one module.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Final

from dbc.e2e import E2EStatus

__all__ = [
    "SIGNAL_CODES",
    "AmpFault",
    "AmpState",
    "E2EStatus",
    "EcuMode",
    "PedalSwitch",
    "RunState",
    "SensingMode",
    "Surface",
    "ValveMode",
    "WarnLamp",
]


class ValveMode(IntEnum):
    """``VlvMode_FL..RR`` (``ABS_PiezoCmd``): what the amplifier does with the wheel's valve."""

    PASS_THROUGH = 0  # valve open, driver's brake pressure goes straight to the wheel
    MODULATE = 1  # the commanded stack voltage modulates the pressure


class PedalSwitch(IntEnum):
    """``BrkPedalSw`` (``VEH_Sensors``)."""

    RELEASED = 0
    PRESSED = 1
    SNA = 3


class AmpState(IntEnum):
    """``PzAmpState`` (``PIEZO_AmpStatus``): the amplifier's supply state."""

    OFF = 0
    PRECHARGE = 1
    READY = 2
    DISCHARGING = 3
    FAULT = 4
    SNA = 7


class AmpFault(IntEnum):
    """``PzFault_FL..RR`` (``PIEZO_AmpFault``): the amplifier's diagnosis of one channel."""

    OK = 0
    OPEN_LOAD = 1  # stack disconnected: it keeps its charge
    SHORT = 2  # output shorted: no voltage across the stack
    OVER_CURRENT = 3
    OVER_TEMP = 4
    SATURATION = 5  # output limited below the commanded voltage
    TRACKING_ERROR = 6
    SNA = 15  # diagnosis not available


class EcuMode(IntEnum):
    """``EcuMode`` (``ABS_Status``): the ECU's operating mode."""

    INIT = 0  # lamp on, self-check, conventional braking
    ACTIVE = 1  # ABS available on all wheels
    DEGRADED = 2  # one wheel channel faulty: that wheel in pass-through
    PASSIVE = 3  # ABS off, conventional braking, lamp on (recoverable)
    FAILSAFE = 4  # latched until restart: valves pass-through, stacks discharged


class WarnLamp(IntEnum):
    """``WarnLamp`` (``ABS_Status``): the ABS warning lamp request."""

    OFF = 0
    ON = 1
    FLASHING = 2


class RunState(IntEnum):
    """``SimRunState`` (``SIM_Control``, simulation harness only): where the plant's run is."""

    IDLE = 0
    ARMED = 1
    RUNNING = 2
    STOPPED = 3  # the car stopped (or the run reached its cut-off)
    ABORTED = 4


class Surface(IntEnum):
    """``SimSurface`` (``SIM_Control``, simulation harness only): the road the plant simulates."""

    DRY_ASPHALT = 0
    WET_ASPHALT = 1
    WET_JENNITE = 2
    CUSTOM = 3  # friction given by SimCustomMu


class SensingMode(IntEnum):
    """``SimSensingMode`` (``SIM_Control``, simulation harness only)."""

    IDEAL = 0  # the plant also sends the SIM_Truth* frames
    REALISTIC = 1


#: Signal name -> the enum of its value table (every DBC signal whose table holds more than ``SNA``).
SIGNAL_CODES: Final[dict[str, type[IntEnum]]] = {
    **{f"VlvMode_{w}": ValveMode for w in ("FL", "FR", "RL", "RR")},
    "BrkPedalSw": PedalSwitch,
    "PzAmpState": AmpState,
    **{f"PzFault_{w}": AmpFault for w in ("FL", "FR", "RL", "RR")},
    "EcuMode": EcuMode,
    "WarnLamp": WarnLamp,
    "SimRunState": RunState,
    "SimSurface": Surface,
    "SimSensingMode": SensingMode,
}
