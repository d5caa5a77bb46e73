"""Mode manager: the active DTCs' reactions -> the ECU mode, the lamp, the discharge request, and how the
decision reaches the core (its ``*_valid`` flags).

Modes (:class:`controller.core.types.Mode`): INIT (lamp on, self-check until every supervised message is
VALID and fresh) -> ACTIVE; DEGRADED = one wheel channel in pass-through (or the accelerometer dropped);
PASSIVE = ABS off, conventional braking, recoverable; FAILSAFE latched until restart.  The safe output
itself (PASS_THROUGH, 0 V, discharge) is written by the I/O shell.

Pure logic: no I/O, no clock reads, fixed-size state.
"""

from __future__ import annotations

from array import array
from typing import Final

from controller.core.types import Inputs, Mode
from controller.safety.dtc import ST_TEST_FAILED, DtcMemory, Reaction
from dbc.codes import WarnLamp

_INIT: Final = int(Mode.INIT)
_ACTIVE: Final = int(Mode.ACTIVE)
_DEGRADED: Final = int(Mode.DEGRADED)
_PASSIVE: Final = int(Mode.PASSIVE)
_FAILSAFE: Final = int(Mode.FAILSAFE)
_R_WHEEL: Final = int(Reaction.WHEEL)
_R_SENSOR: Final = int(Reaction.SENSOR)
_R_PASSIVE: Final = int(Reaction.PASSIVE)
_R_FAILSAFE: Final = int(Reaction.FAILSAFE)
_LAMP_OFF: Final = int(WarnLamp.OFF)
_LAMP_ON: Final = int(WarnLamp.ON)


class SafetyOutputs:
    """What the supervisor decided this period (read by the node and the shell; C: one struct)."""

    __slots__ = ("accel_failed", "active_dtcs", "discharge", "lamp", "last_dtc", "last_dtc_status", "mode",
                 "wheel_failed")

    def __init__(self) -> None:
        self.mode = _INIT  #: :class:`Mode` value
        self.lamp = _LAMP_ON  #: warning lamp (ABS_Status WarnLamp, :class:`dbc.codes.WarnLamp` value)
        self.discharge = 1  #: piezo discharge request (ABS_Status PzDischReq)
        self.wheel_failed = array("b", [0] * 4)  #: 1 = that wheel in pass-through (a WHEEL reaction)
        self.accel_failed = 0  #: the accelerometer is dropped (a SENSOR reaction)
        self.active_dtcs = 0  #: DTC entries testFailed or latched (ABS_StatusDtc NumDtcActive)
        self.last_dtc = 0  #: the DTC that failed most recently (ABS_StatusDtc LastDtc)
        self.last_dtc_status = 0  #: its ISO 14229-1 status byte


class ModeManager:
    """The mode and its latch; :meth:`decide` once per period after the DTC debounce."""

    def __init__(self) -> None:
        self.mode = _INIT
        self.failsafe_latched = 0

    def decide(self, ready: bool, dtcs: DtcMemory, out: SafetyOutputs) -> int:
        """Worst reaction of the active entries -> mode; writes ``out``, returns the mode.

        ``ready``: every input the core needs is valid (the INIT self-check).
        """
        wheel_failed = out.wheel_failed
        for i in range(4):
            wheel_failed[i] = 0
        worst = 0
        accel = 0
        status = dtcs.status
        latched = dtcs.latched
        reaction = dtcs.reaction
        # the debounce counted the failed or latched entries: with none (the normal case) skip the scan.
        for e in range(len(status) if dtcs.active_dtcs else 0):
            if not (status[e] & ST_TEST_FAILED or latched[e]):
                continue
            rc = reaction[e]
            if rc == _R_WHEEL:
                wheel_failed[dtcs.wheel_of[e]] = 1
            elif rc == _R_SENSOR:  # the accelerometer
                accel = 1
            if rc > worst:
                worst = rc
        n_wheels = wheel_failed[0] + wheel_failed[1] + wheel_failed[2] + wheel_failed[3]
        out.accel_failed = accel
        mode = self.mode
        if worst == _R_FAILSAFE or self.failsafe_latched:
            self.failsafe_latched = 1
            new = _FAILSAFE
        elif mode == _INIT and not ready:
            new = _INIT  # self-check: every supervised input valid once
        elif worst == _R_PASSIVE or n_wheels >= 2:
            new = _PASSIVE
        elif n_wheels == 1 or accel:
            new = _DEGRADED
        else:
            new = _ACTIVE
        self.mode = new
        out.mode = new
        out.lamp = _LAMP_OFF if new == _ACTIVE and dtcs.active_dtcs == 0 else _LAMP_ON
        out.discharge = 1 if new == _PASSIVE or new == _FAILSAFE or new == _INIT else 0
        return new


def apply_decision(out: SafetyOutputs, inp: Inputs) -> None:
    """Express the decision in the core's inputs: faulty wheels and safe modes -> not valid."""
    mode = out.mode
    operational = mode == _ACTIVE or mode == _DEGRADED
    wheel_failed = out.wheel_failed
    for i in range(4):
        if not operational or wheel_failed[i]:
            inp.wheel_speed_valid[i] = 0
            inp.pressure_valid[i] = 0
    if not operational:
        inp.master_valid = 0
        inp.accel_valid = 0
    elif out.accel_failed:
        inp.accel_valid = 0
