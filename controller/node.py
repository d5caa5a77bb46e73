"""The ECU node: the I/O shell, the safety supervisor and the controller core, one period at a time.

:class:`EcuNode` is bus-free and clock-free: frames in (``on_frame``), one cycle (``cycle``: refresh
validity, supervision, core ``step``, encode), frames out (``tx[0:n_tx]``, payload in each codec's ``buf``).
The CAN runtime (:mod:`controller.runtime`), the in-process codec loop (:mod:`sim.codec_loop`) and the log
replay all use it, so there is one implementation of the ECU behaviour.  It composes

* :mod:`controller.io.shell`: frames <-> the core's inputs / outputs, the receive status;
* :mod:`controller.safety`: monitors, DTCs and the mode, on the node's own calibration (``params``)
  (Python or C backend, :mod:`controller.safety.backend`);
* :mod:`controller.core`: the sliding-mode controller (Python or C backend).

:class:`EcuConfig` is its start-up configuration; the calibration follows the harness frame ``SIM_Control``
until the ECU has started.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Final

from controller import ecu_backend
from controller.core import backend
from controller.core.params import ROAD_CALIBRATIONS, ControllerParams, Road
from controller.core.types import Mode
from controller.io.shell import EcuShell
from controller.safety import backend as safety_backend
from dbc.codec import Codec, MessageCodec
from dbc.codes import SensingMode, WarnLamp

#: CAN controller states (controller/c/abs_hal.h abs_hal_can_state_t) the node's CAN monitor tells apart
CAN_ACTIVE: Final = 0
CAN_WARNING: Final = 1
CAN_PASSIVE: Final = 2
CAN_BUS_OFF: Final = 3
CAN_RECOVERING: Final = 4
#: time the node stays off the bus after a bus-off before it asks for recovery (ABS_NODE_BUS_OFF_WAIT_NS)
BUS_OFF_WAIT_NS: Final = 100_000_000
#: why the node last started (controller/c/abs_hal.h abs_hal_reset_cause_t, the board's abs_hal_reset_cause())
RESET_POWER_ON: Final = 0
RESET_WATCHDOG: Final = 1  #: the hardware watchdog reset the MCU: DTC WATCHDOG_RESET (C1101-47), FAILSAFE
RESET_OTHER: Final = 2  #: pin, software or brown-out reset: no DTC

CALIBRATION_REFUSED: Final = (
    "the harness reports a custom road (SIM_Control SimSurface = CUSTOM: a surface file, "
    "segments or split-mu), whose target slip the ECU is not told; paper target mode needs one "
    "of the calibrated roads (--road dry_asphalt|wet_asphalt|wet_jennite) -- or use --target "
    "adaptive")


class CalibrationRefusedError(ValueError):
    """Paper mode was asked to brake on a road it has no target slip for (a custom surface over CAN)."""


# deliberate duplicate: a frozen dataclass of optional fields, declarations only (the same shape by nature)
@dataclass(frozen=True, slots=True)
class EcuConfig:
    """Start-up configuration of the ECU.

    ``road`` / ``sensing`` = None: taken from the harness frame ``SIM_Control`` when it arrives
    (until then dry asphalt, realistic sensing). ``target_mode``: ``"adaptive"`` (default) estimates the
    friction peak per wheel and needs no road; ``"paper"`` uses the road's calibrated target slip (the
    paper's controller) and refuses a custom surface (:class:`CalibrationRefusedError`), whose target slip
    SIM_Control does not carry, instead of braking with another road's.
    """

    road: Road | None = None
    sensing: str | None = None  # "ideal" | "realistic" | None
    period_s: float = 1.0e-3
    #: core backend (controller.core.backend): None = the process default (ABS_CORE_BACKEND, C if built)
    core_backend: str | None = None
    #: safety backend (controller.safety.backend): None = the process default (ABS_SAFETY_BACKEND, C if built)
    safety_backend: str | None = None
    target_mode: str = "adaptive"  # "adaptive" | "paper"
    #: node backend (controller.ecu_backend): None = the process default (ABS_ECU_BACKEND, C node if built)
    ecu_backend: str | None = None
    #: why the node started (``RESET_*``; a board's abs_hal_reset_cause()): after a watchdog reset the node
    #: raises WATCHDOG_RESET (C1101-47, FAILSAFE, latched) in its first period. A process: power-on.
    reset_cause: int = RESET_POWER_ON

    def __post_init__(self) -> None:
        if self.reset_cause not in (RESET_POWER_ON, RESET_WATCHDOG, RESET_OTHER):
            raise ValueError(f"reset_cause must be 0 (power-on), 1 (watchdog) or 2 (other), got "
                             f"{self.reset_cause!r}")

    def calibration(self, road: Road, ideal: bool) -> ControllerParams:
        """The calibration of a calibrated ``road`` and sensing (the entries of the C node's table)."""
        # now_estimate off: the core's wheel speed of now (estimator.tone_ring_now) needs a fresh tone-ring
        # report every period, and WSS_WhlSpd* come every 2 ms on the bus (dbc GenMsgCycleTime): a bound
        # falling every other period reads as edges. abs-launch lockstep from 3.5 m/s, off / on: dry 0.76 /
        # 0.73 m, wet 0.94 / 0.88 m, but wet jennite 2.17 / 2.34 m, snow 4.45 / 4.74 m (docs/model.md sec. 7)
        p = replace(ControllerParams(period_s=self.period_s).for_road(road), ideal_sensing=ideal,
                    target_mode=self.target_mode, now_estimate=False)
        p.validate()
        return p

    def params_for(self, road: int, sensing: int) -> ControllerParams:
        """Calibration for a ``SIM_Control`` road / sensing value (-1 = unknown)."""
        if self.road is not None:
            r = self.road
        elif road == Road.CUSTOM and self.target_mode == "paper":
            raise CalibrationRefusedError(CALIBRATION_REFUSED)
        else:
            r = Road(road) if road in ROAD_CALIBRATIONS else Road.DRY_ASPHALT
        ideal = self.sensing == "ideal" if self.sensing is not None else sensing == SensingMode.IDEAL
        return self.calibration(r, ideal)


def core_step(core: backend.Core, params: Any, state: Any, inputs: Any, outputs: Any) -> None:
    """One period of the controller core on ``core``'s backend (module level: the seam fault-injection
    tests wrap)."""
    core.step(params, state, inputs, outputs)


class EcuNode:
    """Shell + safety + core for one ECU: ``on_frame`` per received frame, ``cycle`` once per period.

    ``core`` is the controller core's backend (:func:`controller.core.backend.core` of
    ``config.core_backend``): its ``State`` / ``Inputs`` / ``Outputs`` are ``state``, ``shell.inputs`` and
    ``out``; ``params`` stays the Python :class:`ControllerParams` (the one source of truth) and
    ``core_params`` is what the backend's step reads, rebuilt from it.  ``safety`` is the supervisor
    (:class:`controller.safety.supervisor.Supervisor`, on ``params`` too), ``safety_in`` / ``safety_out``
    its per-period inputs and decision; ``safety_impl`` the safety backend
    (:func:`controller.safety.backend.safety` of ``config.safety_backend``) they come from.

    ``EcuNode(config)`` builds the node of ``config.ecu_backend`` (:mod:`controller.ecu_backend`): this
    class, the readable reference, or :class:`controller.cnode.CEcuNode`, the board's C node with the same
    interface (the default where built).

    CAN controller state (:meth:`can_status`, the board's or runtime's report before each cycle): error
    passive lights the lamp; bus-off (and the recovery after it) takes the safe state and reports PASSIVE.
    The supervisor gets the state too (``SafetyInputs.can_state``): DTCs U0001-8F (error passive, a warning)
    and U0001-88 (bus-off, PASSIVE). ``config.reset_cause`` goes to it as ``SafetyInputs.reset_cause``: after
    a watchdog reset, C1101-47 (WATCHDOG_RESET, FAILSAFE, latched) from the first period.
    """

    backend: Final = "python"

    def __new__(cls, config: EcuConfig, codec: Codec | None = None) -> Any:
        if cls is EcuNode:
            chosen = ecu_backend.resolve_backend(config.ecu_backend, config.core_backend,
                                                 config.safety_backend)
            if chosen != "python":
                from controller.cnode import CEcuNode, CEcuNodeF32

                return (CEcuNode if chosen == "c" else CEcuNodeF32)(config, codec)
        return super().__new__(cls)

    def __init__(self, config: EcuConfig, codec: Codec | None = None) -> None:
        self.config = config
        self.core = backend.core(config.core_backend)
        self.params = config.params_for(-1, -1)
        self.core_params = self.core.params(self.params)
        self.safety_impl = sb = safety_backend.safety(config.safety_backend)
        self.safety = sb.Supervisor(self.params)
        self.safety_in = sb.SafetyInputs()
        self.safety_in.reset_cause = config.reset_cause  # fixed for the node's life: the supervisor's input
        self.safety_out = sb.SafetyOutputs()
        self.shell = EcuShell(codec or Codec.from_path(), config.period_s, self.core.Inputs(), self.safety,
                              sb.RxChecker, sb.RxStatus)
        self._apply_decision = sb.apply_decision
        self._max_step_v = self.params.slew_rate_vps * self.params.period_s
        self._limit_v = max(-self.params.voltage_min_v, self.params.voltage_max_v)
        self._params_key = (-1, -1)
        self.state = self.core.State()
        self.out = self.core.Outputs()
        self.started = False  # latched when the supervisor left INIT (clean start)
        self.k = 0  # cycles done
        period = config.period_s
        self._div_status = max(1, round(self.shell.status.cycle_time_s / period))
        self._div_diag = max(1, round(self.shell.diag.cycle_time_s / period))
        # Transmit schedule as countdowns (periods until the message is due; the C port's uint32_t, no
        # division per period). ABS_Diag is phased half a status cycle after the status pair (DBC
        # GenMsgStartDelayTime 5 ms), so no period queues more than three frames: a bxCAN board has three
        # transmit mailboxes (docs/porting.md). With div_status 1 (a period >= the status cycle) no phase
        # can avoid the pair; the divisors come from the DBC's 10 / 20 ms cycle times.
        self._status_wait = 0
        self._diag_wait = self._div_status // 2
        # The previous period's discharge request (ABS_Status PzDischReq; the C node's ``discharge``): a
        # change sends ABS_Status in that period, between its cycles (DBC GenMsgSendType
        # CyclicAndSpontan), so the amplifier never acts on a stale request for up to a status cycle.
        self.discharge = True
        self.tx: list[MessageCodec] = [self.shell.cmd] * 4  # preallocated send list, first n_tx used
        self.n_tx = 0
        self.mode = int(Mode.INIT)
        self.deadline_misses = 0
        self.overruns = 0
        self.stalls = 0  # cycles that ended >= STALL_MAX_S after their deadline (supervisor: DEADLINE)
        self.can_state = CAN_ACTIVE
        self.bus_off_since_ns = -1
        self.bus_off_count = 0

    def on_frame(self, frame_id: int, data: bytes | bytearray, dlc: int, now_ns: int) -> int:
        """Decode one frame (see :meth:`EcuShell.on_frame`); returns its slot."""
        return self.shell.on_frame(frame_id, data, dlc, now_ns)

    def can_status(self, state: int, now_ns: int) -> bool:
        """The CAN controller's state at ``now_ns`` (``CAN_*``), once per period before :meth:`cycle`; True
        when the board should start bus-off recovery now (``BUS_OFF_WAIT_NS`` after the bus-off, then again
        one wait later while it stays off): the node decides, so a babbling node does not rejoin at full rate.
        """
        if not CAN_ACTIVE <= state <= CAN_RECOVERING:
            raise ValueError(f"CAN state must be 0..4 (abs_hal_can_state_t), got {state}")
        recover = False
        if state == CAN_BUS_OFF:
            if self.bus_off_since_ns < 0:
                self.bus_off_since_ns = now_ns
                self.bus_off_count += 1
            elif now_ns - self.bus_off_since_ns >= BUS_OFF_WAIT_NS:
                recover = True
                self.bus_off_since_ns = now_ns
        elif state != CAN_RECOVERING:
            self.bus_off_since_ns = -1
        self.can_state = state
        return recover

    def _maybe_reconfigure(self) -> None:
        sh = self.shell
        key = (sh.sim_road, sh.sim_sensing)
        if key != self._params_key and not self.started:
            # Only before the start: a calibration switch mid-stop would be a discontinuity.
            self._params_key = key
            self.params = self.config.params_for(sh.sim_road, sh.sim_sensing)
            self.core_params = self.core.params(self.params)
            self.safety.set_params(self.params)

    def cycle(self, now_ns: int, stopping: bool = False) -> int:
        """One control period at ``now_ns``: validity, supervision, core step, encode; returns ``n_tx``.

        The supervisor (:class:`controller.safety.supervisor.Supervisor`) decides the mode from the
        monitors; the core runs in every mode after INIT with the decision expressed in the validity
        flags, and in INIT, PASSIVE, FAILSAFE (and when stopping) the shell sends the safe command:
        PASS_THROUGH, voltage slewed to 0 V, discharge request.
        """
        sh = self.shell
        if sh.sim_road != self._params_key[0] or sh.sim_sensing != self._params_key[1]:
            self._maybe_reconfigure()
        si, so = self.safety_in, self.safety_out
        bus_off = self.can_state == CAN_BUS_OFF or self.can_state == CAN_RECOVERING
        si.now_ns = now_ns
        si.ready = sh.refresh(now_ns)
        si.deadline_misses = self.deadline_misses
        si.stalls = self.stalls
        si.can_state = self.can_state
        mode = self.safety.step(si, sh.rx_check, sh.rx, sh.inputs, so)
        if mode != Mode.INIT and not self.started:
            self.started = True
        self._apply_decision(so, sh.inputs)
        safe = stopping or bus_off or mode == Mode.INIT or mode == Mode.PASSIVE or mode == Mode.FAILSAFE
        if self.started:
            try:
                core_step(self.core, self.core_params, self.state, sh.inputs, self.out)
            except Exception:  # any failure of the core is a latched FAILSAFE
                self.safety.internal_error = 1
                safe = True
        self.mode = int(Mode.PASSIVE) if (stopping or bus_off) and mode != Mode.FAILSAFE else mode
        discharge = stopping or bus_off or so.discharge != 0
        n = 0
        self.tx[n] = sh.encode_cmd(self.out, safe, self._max_step_v, self._limit_v)
        n += 1
        status_due = self._status_wait == 0
        self._status_wait = self._div_status - 1 if status_due else self._status_wait - 1
        diag_due = self._diag_wait == 0
        self._diag_wait = self._div_diag - 1 if diag_due else self._diag_wait - 1
        changed = discharge != self.discharge
        self.discharge = discharge
        if stopping or status_due or changed:
            lamp = WarnLamp.ON if stopping or self.can_state >= CAN_PASSIVE else so.lamp
            self.tx[n] = sh.encode_status(self.mode, self.out, discharge, self.deadline_misses, self.overruns,
                                          lamp)
            n += 1
            if stopping or status_due:  # a spontaneous ABS_Status goes alone: with ABS_Diag 3 frames at most
                self.tx[n] = sh.encode_dtc(so)
                n += 1
        if diag_due and not stopping:  # stopping sends the status pair every period: no room for diag
            self.tx[n] = sh.encode_diag(self.out, not safe)
            n += 1
        self.k += 1
        self.n_tx = n
        return n

    def heartbeat(self) -> MessageCodec:
        """``ABS_Status`` outside the cycle (lockstep start-up): tells the plant the ECU is on the bus."""
        return self.shell.encode_status(self.mode, self.out, True, self.deadline_misses, self.overruns)

    def on_error_frame(self) -> None:
        """An error or remote frame arrived: ignored, counted."""
        self.shell.on_error_frame()

    def on_unknown(self) -> None:
        """A frame the ECU does not read (extended ID): ignored, counted."""
        self.shell.on_unknown()
