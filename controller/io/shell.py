"""ECU I/O shell: CAN frames <-> the core's ``Inputs`` / ``Outputs`` (opendbc carstate/carcontroller style).

Receive side (:meth:`EcuShell.on_frame`, once per received frame): the frame is decoded and E2E-checked
by the shared codec (:mod:`dbc.codec`) into that message's preallocated ``values``; the check result goes
to the E2E receive state machine (:class:`controller.safety.rx.RxChecker`, :attr:`EcuShell.rx_check`), and
only an accepted frame (E2E OK, OK_SOME_LOST, INITIAL) updates the physical inputs, the receive-status
record (:class:`controller.safety.rx.RxStatus`, :attr:`EcuShell.rx`: SNA flags, amplifier codes) and the
per-frame monitors of the supervisor (:attr:`EcuShell.safety`).  Signal indices are resolved once, by DBC
name, here.

Per period (:meth:`EcuShell.refresh`, before the core step): the ``*_valid`` flags are recomputed from
freshness (DBC cycle-time timeouts) and SNA.  A wheel whose speed or pressure is not valid is put in
pass-through by the core.

Transmit side: :meth:`encode_cmd` packs ``ABS_PiezoCmd`` (every period) and :meth:`encode_status` /
:meth:`encode_dtc` / :meth:`encode_diag` the ECU status frames, all with counter and CRC from
``pack_protected``.  The payload is left in the message codec's ``buf`` (no container per frame).

Units: the DBC carries bar for pressures; the core works in Pa (conversion here, ``BAR_TO_PA``).
Wheel order everywhere FL, FR, RL, RR.  Sample time: the ECU period (default 1 ms).
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Callable
from typing import Any, Final

from controller.core.params import ControllerParams
from controller.core.types import Inputs, Mode, Outputs
from controller.safety.modes import SafetyOutputs
from controller.safety.monitors import AMP_CODE_SNA
from controller.safety.rx import (
    COM_SLOTS,
    SLOT_AMP_FAULT,
    SLOT_AMP_STATUS,
    SLOT_PRESSURE,
    SLOT_SIM_CONTROL,
    SLOT_TRUTH_SLIP,
    SLOT_TRUTH_SPEED,
    SLOT_VEH,
    SLOT_WSS_FRONT,
    SLOT_WSS_REAR,
    RxChecker,
    RxStatus,
    timeout_for_cycle_s,
)
from controller.safety.supervisor import Supervisor
from dbc.codec import Codec, MessageCodec
from dbc.codes import PedalSwitch, ValveMode, WarnLamp

BAR_TO_PA: Final = 1.0e5
WHEELS: Final = ("FL", "FR", "RL", "RR")

# Receive slots (SLOT_* in controller.safety.rx, re-exported here) in this message order.
__all__ = ["COM_SLOTS", "RX_MESSAGES", "SET_TRIGGER_SLOT", "SLOT_AMP_FAULT", "SLOT_AMP_STATUS",
           "SLOT_PRESSURE", "SLOT_SIM_CONTROL", "SLOT_TRUTH_SLIP", "SLOT_TRUTH_SPEED", "SLOT_VEH",
           "SLOT_WSS_FRONT", "SLOT_WSS_REAR", "TX_MESSAGES", "EcuShell", "ShellNames"]
RX_MESSAGES: Final = (
    "PIEZO_BrakePressure",
    "WSS_WhlSpdFront",
    "WSS_WhlSpdRear",
    "VEH_Sensors",
    "PIEZO_AmpStatus",
    "PIEZO_AmpFault",
    "SIM_Control",
    "SIM_TruthSpeed",
    "SIM_TruthSlipRate",
)
#: Messages this ECU transmits (a replay feeds everything else).
TX_MESSAGES: Final = ("ABS_PiezoCmd", "ABS_Status", "ABS_StatusDtc", "ABS_Diag")
#: In lockstep the ECU steps when this frame arrives: the plant sends it last in each period because it
#: is the only sensor frame with a 1-ms cycle (docs/porting.md, "Lockstep").
SET_TRIGGER_SLOT: Final = SLOT_PRESSURE

COUNTER_12BIT_MAX: Final = 4095
# DBC codes as the floats the codec's values hold (dbc.codes)
_PEDAL_PRESSED: Final = float(PedalSwitch.PRESSED)
_VALVE_MODULATE: Final = float(ValveMode.MODULATE)
_VALVE_PASS_THROUGH: Final = float(ValveMode.PASS_THROUGH)


class ShellNames:
    """The old names of a shell's two receive-side objects, for both shell forms (this one and the C node's,
    :class:`controller.cnode.CShell`)."""

    rx_check: Any
    safety: Any

    # Old names of the two receive-side objects, which said the opposite of what they are (the E2E
    # checker was ``supervisor``, the supervisor ``monitor``).  Kept read-only for the existing tests;
    # new code uses ``rx_check`` / ``safety``.
    @property
    def supervisor(self) -> RxChecker:
        """Deprecated name of :attr:`rx_check`."""
        return self.rx_check

    @property
    def monitor(self) -> Supervisor:
        """Deprecated name of :attr:`safety`."""
        return self.safety


class EcuShell(ShellNames):
    """Decode/check received frames into ``inputs``; encode outputs into the ECU's frames."""

    def __init__(self, codec: Codec, period_s: float = 1.0e-3, inputs: Inputs | None = None,
                 safety: Supervisor | None = None, rx_checker: Callable[[list[float]], Any] = RxChecker,
                 rx_status: Callable[[], Any] = RxStatus) -> None:
        """Resolve messages and signal indices once (``KeyError`` if the DBC lacks one).

        ``inputs``: the core's input struct to fill (the compiled core's ``Inputs`` on the C backend,
        :class:`controller.core.backend.Core`); default a :class:`controller.core.types.Inputs`.
        ``safety``: the supervisor whose per-frame monitors the frames feed (the node passes its own, built
        on the node's calibration); default one on the default calibration, for a shell on its own.
        ``rx_checker`` / ``rx_status``: the types of the receive records, from the same safety backend as
        ``safety`` (:mod:`controller.safety.backend`; the compiled supervisor reads its own structs).
        """
        self.codec = codec
        self.period_s = period_s
        self.inputs = inputs if inputs is not None else Inputs()
        rx = [codec.message(n) for n in RX_MESSAGES]
        self.rx_codecs: tuple[MessageCodec, ...] = tuple(rx)
        #: E2E receive state machine, counter bucket and deadline of every receive slot
        self.rx_check = rx_checker([timeout_for_cycle_s(m.cycle_time_s) for m in rx])
        #: latest SNA flags and amplifier codes of the accepted frames (the supervisor reads it)
        self.rx = rx_status()
        if safety is None:
            safety = Supervisor(ControllerParams(period_s=period_s), len(rx))
        self.safety = safety
        # frame id -> slot; a dict lookup per frame is the one unavoidable hash (no allocation).
        self._slot_by_id: dict[int, int] = {m.frame_id: i for i, m in enumerate(rx)}
        self.tx_ids: frozenset[int] = frozenset(codec.message(n).frame_id for n in TX_MESSAGES)

        p = codec.message("PIEZO_BrakePressure")
        self._i_prs = tuple(p.index(f"BrkPrs_{w}") for w in WHEELS)
        f = codec.message("WSS_WhlSpdFront")
        r = codec.message("WSS_WhlSpdRear")
        self._i_wss_f = (f.index("WhlSpd_FL"), f.index("WhlSpd_FR"))
        self._i_wss_r = (r.index("WhlSpd_RL"), r.index("WhlSpd_RR"))
        v = codec.message("VEH_Sensors")
        self._i_acc = v.index("VehAccLong")
        self._i_mc = v.index("MstCylPrs")
        self._i_pedal = v.index("BrkPedalSw")
        a = codec.message("PIEZO_AmpStatus")
        self._i_meas = tuple(a.index(f"PzMeasVolt_{w}") for w in WHEELS)
        af = codec.message("PIEZO_AmpFault")
        self._i_fault = tuple(af.index(f"PzFault_{w}") for w in WHEELS)
        c = codec.message("SIM_Control")
        self._i_run, self._i_surf, self._i_sens = c.index("SimRunState"), c.index("SimSurface"), c.index(
            "SimSensingMode"
        )
        ts = codec.message("SIM_TruthSpeed")
        self._i_tspd = ts.index("SimVehSpd")
        tr = codec.message("SIM_TruthSlipRate")
        self._i_tslip = tuple(tr.index(f"SimSlipRate_{w}") for w in WHEELS)

        self.cmd = codec.message("ABS_PiezoCmd")
        self._i_volt = tuple(self.cmd.index(f"PzCmdVolt_{w}") for w in WHEELS)
        self._i_mode = tuple(self.cmd.index(f"VlvMode_{w}") for w in WHEELS)
        self.status = codec.message("ABS_Status")
        s = self.status
        self._i_ecumode = s.index("EcuMode")
        self._i_lamp = s.index("WarnLamp")
        self._i_disch = s.index("PzDischReq")
        self._i_absact = tuple(s.index(f"AbsActive_{w}") for w in WHEELS)
        self._i_dlmiss, self._i_overrun, self._i_alive = s.index("DlMissCnt"), s.index("OverrunCnt"), s.index(
            "EcuAliveCnt"
        )
        self.dtc = codec.message("ABS_StatusDtc")
        d = self.dtc
        self._i_ndtc, self._i_lastdtc, self._i_lastst = d.index("NumDtcActive"), d.index("LastDtc"), d.index(
            "LastDtcStatus")
        self.diag = codec.message("ABS_Diag")
        self._i_vest = self.diag.index("VehSpdEst")
        self._i_slip = tuple(self.diag.index(f"Slip_{w}") for w in WHEELS)

        self._pedal_pressed = 0
        #: last command sent (physical V, before quantisation) and valve mode, for the safe-state slew
        self.sent_v = array("d", [0.0] * 4)
        self.sent_mod = array("b", [0] * 4)
        #: SIM_Control content (-1 until received): road (Road value), sensing (0 ideal, 1 realistic),
        #: run state
        self.sim_road = -1
        self.sim_sensing = -1
        self.sim_run_state = -1
        self.alive_counter = 0
        self.frames_rejected = 0
        self.frames_unknown = 0  # IDs this ECU does not read (and extended IDs): ignored, counted
        self.error_frames = 0  # CAN error frames and remote frames: ignored, counted

    # ------------------------------------------------------------------ receive
    def slot_of(self, frame_id: int) -> int:
        """Receive slot of ``frame_id`` or -1 for a frame this ECU does not read."""
        return self._slot_by_id.get(frame_id, -1)

    def on_frame(self, frame_id: int, data: bytes | bytearray, dlc: int, now_ns: int) -> int:
        """Decode one received frame at ``now_ns``; returns its slot (-1: not ours), rejects counted."""
        slot = self._slot_by_id.get(frame_id, -1)
        if slot < 0:
            self.frames_unknown += 1
            return -1
        m = self.rx_codecs[slot]
        v = m.values
        status = m.unpack(data, dlc, v)
        if not self.rx_check.on_status(slot, status, now_ns):  # not OK / OK_SOME_LOST / INITIAL
            self.frames_rejected += 1
            return slot
        inp = self.inputs
        sna = m.sna
        rx = self.rx
        if slot == SLOT_PRESSURE:
            prs_sna = rx.prs_sna
            for i in range(4):
                j = self._i_prs[i]
                prs_sna[i] = sna[j]
                if not sna[j]:
                    inp.brake_pressure_pa[i] = v[j] * BAR_TO_PA
        elif slot in (SLOT_WSS_FRONT, SLOT_WSS_REAR):
            idx = self._i_wss_f if slot == SLOT_WSS_FRONT else self._i_wss_r
            base = 0 if slot == SLOT_WSS_FRONT else 2
            mon = self.safety.monitors
            for k in range(2):
                j = idx[k]
                rx.wss_sna[base + k] = sna[j]
                if not sna[j]:
                    inp.wheel_speed_radps[base + k] = v[j]
                    mon.wheel_sample(base + k, v[j], now_ns)
        elif slot == SLOT_VEH:
            rx.acc_sna = sna[self._i_acc]
            rx.mc_sna = sna[self._i_mc]
            if not rx.acc_sna:
                inp.accel_mps2 = v[self._i_acc]
            if not rx.mc_sna:
                inp.master_pressure_pa = v[self._i_mc] * BAR_TO_PA
            # SNA or an undefined code: not pressed
            self._pedal_pressed = 1 if v[self._i_pedal] == _PEDAL_PRESSED else 0
        elif slot == SLOT_AMP_STATUS:
            mon = self.safety.monitors
            for i in range(4):
                j = self._i_meas[i]
                if not sna[j]:
                    inp.stack_voltage_v[i] = v[j]
                mon.amp_sample(i, v[j])
        elif slot == SLOT_AMP_FAULT:
            codes = rx.amp_fault_code
            for i in range(4):
                x = v[self._i_fault[i]]
                codes[i] = AMP_CODE_SNA if x != x else int(x)
        elif slot == SLOT_SIM_CONTROL:
            self.sim_run_state = int(v[self._i_run])
            self.sim_road = int(v[self._i_surf])
            self.sim_sensing = int(v[self._i_sens])
        elif slot == SLOT_TRUTH_SPEED:
            inp.true_speed_mps = v[self._i_tspd]
        elif slot == SLOT_TRUTH_SLIP:
            for i in range(4):
                inp.true_slip_rate_per_s[i] = v[self._i_tslip[i]]
        return slot

    def on_error_frame(self) -> None:
        """A CAN error frame (or remote frame) was received: ignored, counted."""
        self.error_frames += 1

    def on_unknown(self) -> None:
        """A frame this ECU does not read (e.g. an extended ID) was received: ignored, counted."""
        self.frames_unknown += 1

    def refresh(self, now_ns: int) -> bool:
        """Recompute the ``*_valid`` flags at ``now_ns``; True when every input the core needs is valid.

        A message counts when it is fresh (timeout), E2E_SM VALID and its counters are within tolerance.
        The supervisor's decisions (faulty wheels, safe modes) are applied on top by
        :func:`controller.safety.modes.apply_decision`.
        """
        sup = self.rx_check
        rx = self.rx
        inp = self.inputs
        ok_p = sup.usable(SLOT_PRESSURE, now_ns)
        ok_f = sup.usable(SLOT_WSS_FRONT, now_ns)
        ok_r = sup.usable(SLOT_WSS_REAR, now_ns)
        ok_v = sup.usable(SLOT_VEH, now_ns)
        all_ok = ok_v and not rx.mc_sna
        wss_sna, prs_sna = rx.wss_sna, rx.prs_sna
        for i in range(4):
            ws = (ok_f if i < 2 else ok_r) and not wss_sna[i]
            ps = ok_p and not prs_sna[i]
            inp.wheel_speed_valid[i] = 1 if ws else 0
            inp.pressure_valid[i] = 1 if ps else 0
            all_ok = all_ok and ws and ps
        inp.accel_valid = 1 if ok_v and not rx.acc_sna else 0
        inp.master_valid = 1 if ok_v and not rx.mc_sna else 0
        inp.pedal_pressed = self._pedal_pressed if ok_v else 0
        truth = sup.fresh(SLOT_TRUTH_SPEED, now_ns) and sup.fresh(SLOT_TRUTH_SLIP, now_ns)
        inp.truth_valid = 1 if truth else 0
        return all_ok

    # ------------------------------------------------------------------ transmit
    def encode_cmd(self, out: Outputs, safe: bool, max_step_v: float = 200.0,
                   limit_v: float = 350.0) -> MessageCodec:
        """Pack ``ABS_PiezoCmd`` from ``out`` or, with ``safe``, the safe command into ``cmd.buf``.

        Safe command: PASS_THROUGH and the voltage driven to 0 V at most ``max_step_v`` per period (a
        charged stack is discharged in a controlled way, never switched off).  Whatever ``out`` holds,
        the sent voltage is finite, within +-``limit_v`` and moves at most ``max_step_v`` per period
        (a second guard behind the core's own invariant).
        """
        m = self.cmd
        v = m.values
        sent = self.sent_v
        for i in range(4):
            prev = sent[i]
            if safe:
                target = 0.0
                mod = 0
            else:
                target = out.voltage_v[i]
                mod = 1 if out.modulate[i] else 0
                if target != target:
                    target = 0.0
                    mod = 0
            if target > limit_v:
                target = limit_v
            elif target < -limit_v:
                target = -limit_v
            if target > prev + max_step_v:
                target = prev + max_step_v
            elif target < prev - max_step_v:
                target = prev - max_step_v
            sent[i] = target
            self.sent_mod[i] = mod
            v[self._i_volt[i]] = target
            v[self._i_mode[i]] = _VALVE_MODULATE if mod else _VALVE_PASS_THROUGH
        m.pack_protected(v, m.buf)
        self.safety.monitors.command_sent(sent, self.sent_mod)
        return m

    def encode_status(self, mode: int, out: Outputs, discharge: bool, deadline_misses: int,
                      overruns: int, lamp: int = -1) -> MessageCodec:
        """Pack ``ABS_Status`` (10 ms): mode, ABS active, lamp, discharge request, timing counters."""
        m = self.status
        v = m.values
        v[self._i_ecumode] = float(mode)
        for i in range(4):
            v[self._i_absact[i]] = 1.0 if (mode != Mode.INIT and out.abs_active[i]) else 0.0
        if lamp < 0:
            lamp = WarnLamp.OFF if mode == Mode.ACTIVE else WarnLamp.ON
        v[self._i_lamp] = float(lamp)
        v[self._i_disch] = 1.0 if discharge else 0.0
        # 12-bit counters saturate (the codec clamps to the DBC maximum as well)
        v[self._i_dlmiss] = float(min(deadline_misses, COUNTER_12BIT_MAX))
        v[self._i_overrun] = float(min(overruns, COUNTER_12BIT_MAX))
        v[self._i_alive] = float(self.alive_counter)
        self.alive_counter = (self.alive_counter + 1) & 0xFF
        m.pack_protected(v, m.buf)
        return m

    def encode_dtc(self, safety: SafetyOutputs) -> MessageCodec:
        """Pack ``ABS_StatusDtc`` (10 ms): number of active DTCs, the most recent DTC and its status byte."""
        m = self.dtc
        v = m.values
        v[self._i_ndtc] = float(safety.active_dtcs)
        v[self._i_lastdtc] = float(safety.last_dtc)
        v[self._i_lastst] = float(safety.last_dtc_status)
        m.pack_protected(v, m.buf)
        return m

    def encode_diag(self, out: Outputs, valid: bool) -> MessageCodec:
        """Pack ``ABS_Diag`` (20 ms, no E2E): reference speed and slip estimates (SNA before start)."""
        m = self.diag
        v = m.values
        nan = math.nan
        v[self._i_vest] = out.speed_estimate_mps if valid else nan
        for i in range(4):
            v[self._i_slip[i]] = out.slip[i] if valid else nan
        m.pack(v, m.buf)
        return m
