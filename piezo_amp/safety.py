"""The amplifier node's safety: accept only E2E-good commands, fall back on a command timeout, report faults.

The reference for ``piezo_amp/c/amp_safety.c`` (the panda pattern, docs/porting.md): the same functions,
the same state, and one set of tests for both (tests/test_amp_safety.py).  What it decides, per channel
FL, FR, RL, RR:

1. **Command acceptance** (:func:`on_command`, once per received ``ABS_PiezoCmd``): the frame's E2E P11
   status (:class:`dbc.e2e.P11Receiver`, ``abs_e2e_p11_check`` on the board) must be OK, OK_SOME_LOST or
   INITIAL; then its voltages and valve modes become the held command and the command clock restarts.
   Anything else (wrong CRC, repeated or out-of-sequence counter, wrong DLC) is counted and ignored: the
   previous command stays, and only the timeout ends it.
2. **Command timeout** (:func:`step`, once per 1 ms tick): more than ``command_timeout_us`` since the last
   accepted command (or since :func:`init`, the power-up) latches the fallback: every valve to
   PASS_THROUGH (master-cylinder braking) and the amplifier disabled (the stacks discharge through their
   bleed resistors).  Latched: a node that went silent once is not trusted again until the amplifier is
   re-initialised (what the plant's emulation does; an ECU that restarts is seen by the driver as a lamp,
   not as ABS resuming mid-stop).
3. **Discharge request** (:func:`on_status`, once per received ``ABS_Status``; :func:`on_command`): an
   E2E-good ``ABS_Status`` sets the request (``PzDischReq``, held until the next one) and restarts the
   heartbeat count; every accepted command counts one, and more than ``status_timeout_cmds`` of them
   (3 ABS_Status cycles of 10 ms = 30 commands of 1 ms) without an accepted ABS_Status is a lost heartbeat,
   which discharges as if requested until an ABS_Status is accepted again (no count before the first one).
   The discharge takes effect with the next accepted command, which holds it (``State.discharge``), as the
   plant's emulation does (``plant_sim.io.PlantIO``: the ECU sends ABS_Status after the period's command,
   on every transport). While it holds, the output stages ignore the command: 0 V set point, the stacks
   bleed through the discharge path (``Outputs.discharge``), the valves keep their held modes,
   PzAmpState DISCHARGING. Not latched: withdrawn, the command is obeyed again.
4. **Status** (:class:`Outputs`): ``amp_state`` for ``PIEZO_AmpStatus.PzAmpState`` (READY while the output
   stage is enabled, DISCHARGING while it discharges, OFF after the fallback) and ``fault`` per channel for
   ``PIEZO_AmpFault.PzFault_*``: the power stage's own detection (open load, short, current limit), except
   that SATURATION is reported only while the held command actually exceeds the stage's output limit.
5. **Command limiting** (:func:`limit_command`, every output update of the stage): a NaN command holds the
   output (a broken command never reaches a DAC), and the command is clamped to the rails and to a
   saturating stage's limit.  :class:`plant_sim.amplifier.Amplifier` uses it on every integrator sub-step.

Times are the amplifier's free-running ``uint32`` microsecond clock; every difference is taken modulo 2^32
(:func:`elapsed_us`, as ``common/c/abs_time.h``), so the timeout is right across the clock's wrap
(71.6 min).  Counters wrap modulo 2^32 as the C ``uint32_t`` do.  Pure and allocation-free per call: no I/O,
no clock reads, no containers created.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

from dbc.codes import AmpFault, AmpState
from dbc.e2e import status_accepted

N_CHANNELS: Final = 4
U32: Final = 0xFFFFFFFF
HALF_RANGE_US: Final = 0x80000000
MAX_STATUS_TIMEOUT_CMDS: Final = 0xFFFF  # the heartbeat count saturates one beyond it (an int32_t in C)
NO_STATUS: Final = -1  # State.cmds_since_status before the first accepted ABS_Status: no heartbeat to lose


def elapsed_us(now_us: int, since_us: int) -> int:
    """Microseconds from ``since_us`` to ``now_us`` on the wrapping uint32 clock (abs_time_elapsed_us)."""
    return (now_us - since_us) & U32


def reached(now_us: int, deadline_us: int) -> bool:
    """``now_us`` is at or after ``deadline_us``, within half the clock range (abs_time_reached)."""
    return ((now_us - deadline_us) & U32) < HALF_RANGE_US


@dataclass(frozen=True, slots=True)
class Params:
    """``amp_safety_params_t``.  ``command_timeout_us``: longest silence of the ECU's accepted commands (50 ms
    = 50 periods of 1 ms, the plant's ``--ecu-timeout`` default), 1..2^31 - 1.  ``status_timeout_cmds``:
    accepted commands without an accepted ABS_Status beyond which the heartbeat is lost (30 = 3 ABS_Status
    cycles of 10 ms at one ABS_PiezoCmd per 1 ms, the plant's ``PlantIO.status_timeout_cmds``),
    1..:data:`MAX_STATUS_TIMEOUT_CMDS`."""

    command_timeout_us: int = 50_000
    status_timeout_cmds: int = 30

    def __post_init__(self) -> None:
        if not isinstance(self.command_timeout_us, int) or not 0 < self.command_timeout_us < HALF_RANGE_US:
            raise ValueError(f"command_timeout_us must be an integer in 1..{HALF_RANGE_US - 1} us, "
                             f"got {self.command_timeout_us!r}")
        if (not isinstance(self.status_timeout_cmds, int)
                or not 0 < self.status_timeout_cmds <= MAX_STATUS_TIMEOUT_CMDS):
            raise ValueError(f"status_timeout_cmds must be an integer in 1..{MAX_STATUS_TIMEOUT_CMDS}, "
                             f"got {self.status_timeout_cmds!r}")


@dataclass(slots=True)
class State:
    """``amp_safety_state_t``: the held command, the command clock and the latched fallback."""

    last_command_us: int = 0
    timed_out: bool = False
    voltage_v: list[float] = field(default_factory=lambda: [0.0] * N_CHANNELS)  # held command, V
    modulate: list[bool] = field(default_factory=lambda: [False] * N_CHANNELS)  # held valve modes
    accepted: int = 0  # commands accepted (uint32, wraps)
    rejected: int = 0  # commands refused by the E2E check (uint32, wraps)
    discharge_requested: bool = False  # the latest accepted ABS_Status.PzDischReq
    cmds_since_status: int = NO_STATUS  # accepted commands since it (saturates at status_timeout_cmds + 1)
    status_lost: bool = False  # heartbeat lost: discharge as if requested
    discharge: bool = False  # the discharge held with the command (request or lost heartbeat at its arrival)


@dataclass(slots=True)
class Inputs:
    """``amp_safety_inputs_t``: this tick's clock and the power stage's own fault detection."""

    now_us: int = 0
    stage_fault: list[int] = field(default_factory=lambda: [AmpFault.OK] * N_CHANNELS)  # PzFault codes
    stage_limit_v: list[float] = field(default_factory=lambda: [float("inf")] * N_CHANNELS)  # |V| limit


@dataclass(slots=True)
class Outputs:
    """``amp_safety_outputs_t``: what the output stages get and what the status frames report."""

    enable: bool = False  # output stages enabled (False: stacks discharging)
    discharge: bool = False  # stages on, command ignored, stacks bleeding through the discharge path
    voltage_v: list[float] = field(default_factory=lambda: [0.0] * N_CHANNELS)
    modulate: list[bool] = field(default_factory=lambda: [False] * N_CHANNELS)
    amp_state: int = AmpState.OFF
    fault: list[int] = field(default_factory=lambda: [AmpFault.OK] * N_CHANNELS)
    timed_out: bool = False


def init(state: State, now_us: int) -> None:
    """Power-up: no command held (0 V, PASS_THROUGH), counters cleared, the command clock starts now."""
    state.last_command_us = now_us & U32
    state.timed_out = False
    for i in range(N_CHANNELS):
        state.voltage_v[i] = 0.0
        state.modulate[i] = False
    state.accepted = 0
    state.rejected = 0
    state.discharge_requested = False
    state.cmds_since_status = NO_STATUS
    state.status_lost = False
    state.discharge = False


def on_command(params: Params, state: State, status: int, voltage_v: list[float], modulate: list[bool],
               now_us: int) -> bool:
    """One received ``ABS_PiezoCmd`` with its E2E ``status``: True when accepted (held from now on)."""
    if not status_accepted(status):
        state.rejected = (state.rejected + 1) & U32
        return False
    for i in range(N_CHANNELS):
        state.voltage_v[i] = voltage_v[i]
        state.modulate[i] = bool(modulate[i])
    state.last_command_us = now_us & U32
    state.accepted = (state.accepted + 1) & U32
    n = state.cmds_since_status
    if n != NO_STATUS:  # the heartbeat: one more command without an ABS_Status
        if n <= params.status_timeout_cmds:
            n += 1
            state.cmds_since_status = n
        if n > params.status_timeout_cmds:
            state.status_lost = True
    state.discharge = state.discharge_requested or state.status_lost
    return True


def on_status(state: State, status: int, discharge_request: bool) -> bool:
    """One received ``ABS_Status`` with its E2E ``status`` and ``PzDischReq``: True when accepted (the request
    held until the next accepted one, the heartbeat restarted; acted on with the next accepted command)."""
    if not status_accepted(status):
        return False
    state.discharge_requested = bool(discharge_request)
    state.cmds_since_status = 0
    state.status_lost = False
    return True


def step(params: Params, state: State, inputs: Inputs, outputs: Outputs) -> None:
    """One tick (1 ms): the command timeout, the outputs for the stages and the status to report."""
    if not state.timed_out and elapsed_us(inputs.now_us, state.last_command_us) > params.command_timeout_us:
        state.timed_out = True
    enable = not state.timed_out
    discharge = enable and state.discharge
    outputs.enable = enable
    outputs.discharge = discharge
    outputs.timed_out = state.timed_out
    outputs.amp_state = AmpState.OFF if not enable else AmpState.DISCHARGING if discharge else AmpState.READY
    drive = enable and not discharge
    for i in range(N_CHANNELS):
        v = state.voltage_v[i]
        outputs.voltage_v[i] = v if drive else 0.0
        outputs.modulate[i] = state.modulate[i] and enable
        outputs.fault[i] = fault_code(inputs.stage_fault[i], v, inputs.stage_limit_v[i])


def fault_code(stage_fault: int, held_v: float, limit_v: float) -> int:
    """``PzFault_*`` of one channel: the stage's detection, SATURATION only while ``|held_v| > limit_v``."""
    if stage_fault == AmpFault.SATURATION and abs(held_v) <= limit_v:
        return AmpFault.OK  # the limit is set, but this command is within it: nothing is clipped
    return stage_fault


def limit_command(cmd_v: float, held_v: float, voltage_min_v: float, voltage_max_v: float,
                  limit_v: float) -> float:
    """The voltage an output stage may be driven to: ``cmd_v`` (``held_v``, the present output, for a NaN
    command) clamped to [``voltage_min_v``, ``voltage_max_v``] and to +-``limit_v`` (a saturating stage; inf
    when none).  The order of the comparisons is part of the contract (the C port makes the same ones)."""
    if cmd_v != cmd_v:
        cmd_v = held_v
    return min(max(cmd_v, voltage_min_v, -limit_v), voltage_max_v, limit_v)
