"""The ECU's supervisor: receive status and monitors -> DTCs -> mode, once per period.

:meth:`Supervisor.step` is the per-period entry point, shaped like the core's
``step(params, state, inputs, outputs)``: the supervisor object holds the calibration and the state
(:class:`Monitors`, :class:`DtcMemory`, :class:`ModeManager`), :class:`SafetyInputs` the node's
per-period facts, :class:`controller.safety.rx.RxStatus` and the core's ``Inputs`` what the I/O shell
decoded, :class:`SafetyOutputs` the decision.  The steps, in order:

1. communication monitors (timeout, E2E_SM, counter bucket of every supervised message);
2. signal monitors of the usable messages (range / SNA, jumps, dropout, spread, the pressure model,
   stack-voltage tracking, amplifier fault codes);
3. the ECU's own timing (deadline misses in a row, a stall), internal errors, its CAN controller's
   state (error passive, bus-off) and the cause of its last reset (the hardware watchdog);
4. DTC debounce (:meth:`DtcMemory.debounce`);
5. the mode decision (:meth:`ModeManager.decide`).

Times are integers in ns on the caller's clock.  Allocation-free after construction: ``array`` slots,
integer/float arithmetic only (tests/test_shell.py checks memory growth of the whole cycle).
"""

from __future__ import annotations

from typing import Final

from controller.core.params import ControllerParams
from controller.core.types import Inputs, Mode
from controller.safety.dtc import DtcEntry, DtcMemory, FaultKind
from controller.safety.modes import ModeManager, SafetyOutputs
from controller.safety.monitors import Monitors
from controller.safety.rx import (
    N_SLOTS,
    SLOT_AMP_FAULT,
    SLOT_AMP_STATUS,
    SLOT_PRESSURE,
    SLOT_VEH,
    SLOT_WSS_FRONT,
    SLOT_WSS_REAR,
    TIMEOUT_MIN_S,
    RxChecker,
    RxStatus,
)

# Watchdog for one long stall: a cycle that ends this long after its deadline (the runtime measures it and
# counts it in ``stalls``) is a DEADLINE fault at once, whatever the period. Equal to the ECU's shortest
# receive timeout: after such a gap its inputs went stale and the estimator integrated over a hole. Five
# late cycles in a row never see it (the loop catches up in one). Armed only once the ECU has left INIT:
# real-time start-up is slow.
STALL_MAX_S: Final = TIMEOUT_MIN_S
_INIT: Final = int(Mode.INIT)


class SafetyInputs:
    """The node's per-period facts for the supervisor (C: one struct)."""

    __slots__ = ("can_state", "deadline_misses", "now_ns", "ready", "reset_cause", "stalls")

    def __init__(self) -> None:
        self.now_ns = 0  #: time of this period, ns on the node's clock
        self.ready = False  #: every input the core needs is valid (the shell's refresh)
        self.deadline_misses = 0  #: running count of late cycles (the runtime)
        self.stalls = 0  #: running count of cycles that ended STALL_MAX_S or more after their deadline
        #: the own CAN controller's state this period (controller.node.CAN_*: 0 active .. 4 recovering)
        self.can_state = 0
        #: why the node last started (controller.node.RESET_*: 0 power-on, 1 watchdog, 2 other); set once
        self.reset_cause = 0


class Supervisor:
    """Monitors, DTC memory and the mode manager of one ECU (allocation-free after construction).

    The I/O shell feeds the per-frame monitors (:attr:`monitors`: ``wheel_sample``, ``amp_sample``,
    ``command_sent``) and fills ``rx`` (:class:`RxStatus`) beside the E2E checker; the node calls
    :meth:`step` once per period, then :func:`controller.safety.modes.apply_decision` to express the
    decision in the core's inputs.
    """

    def __init__(self, params: ControllerParams, n_slots: int = N_SLOTS) -> None:
        """``params``: the node's calibration (plant model, signal ranges, period); ``n_slots``: receive
        slots, one COM_* DTC each."""
        self.dtcs = DtcMemory(n_slots, params.period_s)
        self.monitors = Monitors(params, self.dtcs)
        self.modes = ModeManager()
        self.internal_error = 0  #: set to 1 by the node / runtime on an exception in the cycle (latched)
        self._stall_armed = 0  # the stall watchdog: set by the first decision other than INIT
        # the DTC memory's arrays, for diagnostics and tests
        self.entries: tuple[DtcEntry, ...] = self.dtcs.entries
        self.fdc = self.dtcs.fdc
        self.status = self.dtcs.status
        self.latched = self.dtcs.latched
        self.first_failed_ns = self.dtcs.first_failed_ns

    def set_params(self, params: ControllerParams) -> None:
        """The node switched its calibration (before the start): monitors use the new one."""
        self.monitors.set_params(params)

    # ------------------------------------------------------------------ lookups
    @property
    def mode(self) -> int:
        """The current :class:`Mode` value."""
        return self.modes.mode

    @property
    def failsafe_latched(self) -> int:
        return self.modes.failsafe_latched

    def entry_index(self, kind: FaultKind, index: int = 0) -> int:
        """Index of the DTC entry of ``kind`` for wheel / slot ``index``."""
        return self.dtcs.entry_index(kind, index)

    def failed(self, kind: FaultKind, index: int = 0) -> bool:
        """testFailed (or latched) for that entry."""
        return self.dtcs.failed(kind, index)

    def active(self) -> list[DtcEntry]:
        """Entries with testFailed or latched (diagnostics; allocates)."""
        return self.dtcs.active()

    def ever_failed(self) -> list[DtcEntry]:
        """Entries that failed in this operation cycle (diagnostics; allocates)."""
        return self.dtcs.ever_failed()

    # ------------------------------------------------------------------ per period
    def step(self, inp: SafetyInputs, checker: RxChecker, rx: RxStatus, signals: Inputs,
             out: SafetyOutputs) -> int:
        """One period: monitors, debounce, mode decision into ``out``; returns the mode.

        ``checker`` / ``rx``: the shell's receive state; ``signals``: the core's inputs as the shell decoded
        them (before :func:`controller.safety.modes.apply_decision`).
        """
        now_ns = inp.now_ns
        self.dtcs.clear_raw()
        self._monitor_signals(now_ns, checker, rx, signals)
        self.monitors.check_timing(inp.deadline_misses, inp.stalls, self._stall_armed != 0,
                                   self.internal_error != 0)
        self.monitors.check_can(inp.can_state)
        self.monitors.check_reset(inp.reset_cause)
        dtcs = self.dtcs
        dtcs.debounce(now_ns)
        out.active_dtcs = dtcs.active_dtcs
        out.last_dtc = dtcs.last_dtc
        out.last_dtc_status = dtcs.last_dtc_status
        mode = self.modes.decide(inp.ready, dtcs, out)
        if mode != _INIT:
            self._stall_armed = 1
        return mode

    def _monitor_signals(self, now_ns: int, checker: RxChecker, rx: RxStatus, signals: Inputs) -> None:
        """Communication monitors, then each signal monitor while the message carrying it is usable."""
        mon = self.monitors
        mon.check_communication(now_ns, checker)
        ok_f = checker.usable(SLOT_WSS_FRONT, now_ns)
        ok_r = checker.usable(SLOT_WSS_REAR, now_ns)
        ok_p = checker.usable(SLOT_PRESSURE, now_ns)
        ok_v = checker.usable(SLOT_VEH, now_ns)
        ok_a = checker.usable(SLOT_AMP_STATUS, now_ns)
        if mon.check_wheel_and_pressure_signals(rx, signals, ok_f, ok_r, ok_p):
            mon.check_wheel_speeds(now_ns, signals.wheel_speed_radps)
        mc_ok = ok_v and mon.check_vehicle_signals(rx, signals)
        if ok_p and mc_ok and ok_a:
            mon.check_pressure_model(now_ns, signals)
        else:
            mon.reset_pressure_model()
        if ok_a:
            mon.check_amplifier_tracking()
        if checker.usable(SLOT_AMP_FAULT, now_ns):
            mon.check_amplifier_faults(rx)
