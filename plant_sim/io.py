"""The plant's side of the bus: encode its sensor frames, decode and E2E-check the ECU's command.

Per control period k (T = ``Scenario.period_s``), :meth:`PlantIO.encode_period` encodes the frames due in
period k (DBC ``GenMsgCycleTime`` and ``GenMsgStartDelayTime`` as divisors/offsets of k) from one
:class:`plant_sim.plant.PlantSample`, in the fixed order :data:`TX_ORDER`, which ends with
``PIEZO_BrakePressure`` (the frame that closes the sensor set for a lockstep ECU).  The schedule, the
signal indices and the function that fills each message are resolved once, at start-up, from the DBC
(through the shared :class:`dbc.codec.Codec`); nothing is looked up by name per frame.
:meth:`PlantIO.on_frame` takes ``ABS_PiezoCmd`` (the command, accepted only when its E2E check passes)
and ``ABS_Status`` (the discharge request).  Bus-free: :mod:`plant_sim.runtime` moves the bytes.
"""

from __future__ import annotations

from collections.abc import Callable, MutableSequence
from typing import Final

from dbc.codec import Codec, MessageCodec
from dbc.codes import AmpState, PedalSwitch, RunState, SensingMode
from dbc.codes import Surface as SurfaceCode
from dbc.e2e import status_accepted
from plant_sim.plant import WHEELS, PlantCommand, PlantSample
from plant_sim.scenario import Scenario
from plant_sim.tyre import Surface

PA_TO_BAR: Final = 1.0e-5
#: SIM_Control SimSurface of a built-in road name (dbc.codes.Surface); any other road is CUSTOM
ROAD_CODES: Final = {s.name.lower(): s for s in SurfaceCode if s is not SurfaceCode.CUSTOM}
# The codes the fill functions write, from the DBC's value tables (dbc.codes), as floats once: the
# codec's values are floats, and an enum member lookup per frame would cost more than the constant.
_AMP_READY: Final = float(AmpState.READY)
_AMP_OFF: Final = float(AmpState.OFF)
_AMP_DISCHARGING: Final = float(AmpState.DISCHARGING)
_PEDAL_PRESSED: Final = float(PedalSwitch.PRESSED)
_PEDAL_RELEASED: Final = float(PedalSwitch.RELEASED)
#: ABS_Status cycles without an accepted frame after which the amplifier discharges on its own (the ECU's
#: heartbeat lost), counted in accepted ABS_PiezoCmd frames (see PlantIO.status_timeout_cmds)
STATUS_LOSS_CYCLES: Final = 3
HV_RAIL_V: Final = 400.0  # PIEZO_AmpFault PzHvRailVolt: the emulated amplifier's rail
AMP_TEMP_DEGC: Final = 40.0  # PIEZO_AmpFault PzAmpTemp

#: Order of the frames in one period; the last one closes the sensor set (lockstep trigger).
TX_ORDER: Final = (
    "SIM_Control",
    "VEH_Sensors",
    "PIEZO_AmpStatus",
    "PIEZO_AmpFault",
    "WSS_WhlSpdFront",
    "WSS_WhlSpdRear",
    "SIM_TruthSpeed",
    "SIM_TruthSlipRate",
    "PIEZO_BrakePressure",
)
TRUTH_MESSAGES: Final = ("SIM_TruthSpeed", "SIM_TruthSlipRate")
#: Signals each message carries, in the order its fill function writes them.
SIGNALS: Final = {
    "PIEZO_BrakePressure": tuple(f"BrkPrs_{w}" for w in WHEELS),
    "WSS_WhlSpdFront": ("WhlSpd_FL", "WhlSpd_FR"),
    "WSS_WhlSpdRear": ("WhlSpd_RL", "WhlSpd_RR"),
    "VEH_Sensors": ("VehAccLong", "MstCylPrs", "BrkPedalSw"),
    "PIEZO_AmpStatus": (*(f"PzMeasVolt_{w}" for w in WHEELS), "PzAmpState"),
    "PIEZO_AmpFault": (*(f"PzFault_{w}" for w in WHEELS), "PzHvRailVolt", "PzAmpTemp"),
    "SIM_Control": ("SimRunState", "SimSurface", "SimSensingMode", "SimInitSpeed", "SimCustomMu"),
    "SIM_TruthSpeed": ("SimVehSpd", "SimVehAccLong", "SimTime"),
    "SIM_TruthSlipRate": tuple(f"SimSlipRate_{w}" for w in WHEELS),
}
#: values, signal indices, sample -> the message's values filled in place
Fill = Callable[[MutableSequence[float], tuple[int, ...], PlantSample], None]


def _pack(m: MessageCodec) -> None:
    if m.pack_protected is not None:
        m.pack_protected(m.values, m.buf)  # counter and CRC (E2E) added
    else:
        m.pack(m.values, m.buf)


class PlantIO:
    """Plant side of the bus: encode sensor frames, decode and E2E-check the ECU's command.

    ``tx[0:n_tx]``: the frames of the last :meth:`encode_period` (payload in each codec's ``buf``).
    ``cmd``: the latest accepted ``ABS_PiezoCmd``, with ``cmd.discharge`` the latest accepted
    ``ABS_Status.PzDischReq`` (``discharge_requested``) as it stood when that command arrived (the amplifier
    discharges the stacks while it holds where it acts on the request, ``PzAmpState`` DISCHARGING);
    ``amp_enable`` / ``amp_codes`` (``dbc.codes.AmpFault``
    per channel) / ``run_state`` (``dbc.codes.RunState``): what ``PIEZO_AmpStatus``, ``PIEZO_AmpFault``
    and ``SIM_Control`` report (set by the run).
    """

    def __init__(self, codec: Codec, scenario: Scenario, surface: Surface) -> None:
        self.codec = codec
        period = scenario.period_s
        ideal = scenario.sensing == "ideal"
        names = [n for n in TX_ORDER if ideal or n not in TRUTH_MESSAGES]
        self.tx_codecs: tuple[MessageCodec, ...] = tuple(codec.message(n) for n in names)
        fills: dict[str, Fill] = {
            "PIEZO_BrakePressure": self._fill_brake_pressure,
            "WSS_WhlSpdFront": self._fill_wheel_speed_front,
            "WSS_WhlSpdRear": self._fill_wheel_speed_rear,
            "VEH_Sensors": self._fill_vehicle,
            "PIEZO_AmpStatus": self._fill_amp_status,
            "PIEZO_AmpFault": self._fill_amp_fault,
            "SIM_Control": self._fill_sim_control,
            "SIM_TruthSpeed": self._fill_truth_speed,
            "SIM_TruthSlipRate": self._fill_truth_slip_rate,
        }
        self._ix: dict[str, tuple[int, ...]] = {
            n: tuple(codec.message(n).index(x) for x in sig) for n, sig in SIGNALS.items()
        }
        db = codec.db
        plan = []
        for m in self.tx_codecs:
            msg = db.get_message_by_name(m.name)
            cyc_s = (msg.cycle_time or 1) / 1000.0
            delay_s = float(msg.dbc.attributes["GenMsgStartDelayTime"].value) / 1000.0 if (
                msg.dbc is not None and "GenMsgStartDelayTime" in msg.dbc.attributes) else 0.0
            plan.append((m, max(1, round(cyc_s / period)), round(delay_s / period), fills[m.name],
                         self._ix[m.name]))
        #: per frame of TX_ORDER: codec, period divisor, offset (periods), fill function, signal indices
        self._plan: tuple[tuple[MessageCodec, int, int, Fill, tuple[int, ...]], ...] = tuple(plan)
        self.tx: list[MessageCodec] = list(self.tx_codecs)
        self.n_tx = 0
        self.ideal = ideal
        self._sensing = float(SensingMode.IDEAL if ideal else SensingMode.REALISTIC)
        self.road_code = ROAD_CODES.get(scenario.road, SurfaceCode.CUSTOM)
        self.scenario = scenario
        self.mu_peak = surface.mu_peak
        self.run_state = RunState.RUNNING
        self.cmd_codec = codec.message("ABS_PiezoCmd")
        c = self.cmd_codec
        self._i_volt = tuple(c.index(f"PzCmdVolt_{w}") for w in WHEELS)
        self._i_mode = tuple(c.index(f"VlvMode_{w}") for w in WHEELS)
        self.status_codec = codec.message("ABS_Status")
        self._i_disch = self.status_codec.index("PzDischReq")
        # Heartbeat loss: more than STATUS_LOSS_CYCLES ABS_Status cycles of commands (DBC cycle times:
        # 3 x 10 ms / 1 ms = 30) without an accepted ABS_Status. Counted in accepted commands, not in
        # periods: the ECU sends its status after the period's command, and that order is the same on every
        # transport (in-process, lockstep, real time), while the period a frame is read in is not.
        self.status_timeout_cmds = STATUS_LOSS_CYCLES * max(
            1, round(self.status_codec.cycle_time_s / codec.message("ABS_PiezoCmd").cycle_time_s))
        self.cmds_since_status = -1  # accepted ABS_PiezoCmd since the last accepted ABS_Status (-1: none yet)
        self.status_lost = False  # heartbeat lost: discharge as if requested (docs/can.md section 1.1)
        self._sim_control = codec.message("SIM_Control")
        self.cmd = PlantCommand()
        self.cmd_counter = -1
        self.cmds_accepted = 0
        self.cmds_rejected = 0
        self.ecu_seen = False  # any accepted ABS_Status or ABS_PiezoCmd
        self.discharge_requested = False  # the latest accepted ABS_Status.PzDischReq
        self.amp_enable = True
        self.amp_codes = [0, 0, 0, 0]  # PIEZO_AmpFault code per channel (fault injection)

    def encode_period(self, k: int, s: PlantSample) -> int:
        """Encode the frames due in period ``k`` from sample ``s`` into their codecs; returns ``n_tx``."""
        n = 0
        for m, div, off, fill, ix in self._plan:
            if k < off or (k - off) % div:
                continue
            fill(m.values, ix, s)
            _pack(m)
            self.tx[n] = m
            n += 1
        self.n_tx = n
        return n

    def encode_stop(self, s: PlantSample) -> int:
        """The run is over: ``SIM_Control`` with ``SimRunState`` = STOPPED as the only frame; returns 1."""
        self.run_state = RunState.STOPPED
        m = self._sim_control
        self._fill_sim_control(m.values, self._ix[m.name], s)
        _pack(m)
        self.tx[0] = m
        self.n_tx = 1
        return 1

    # One fill function per message (resolved in __init__): sample -> physical signal values.
    def _fill_brake_pressure(self, v: MutableSequence[float], ix: tuple[int, ...], s: PlantSample) -> None:
        for i in range(4):
            v[ix[i]] = s.brake_pressure_pa[i] * PA_TO_BAR

    def _fill_wheel_speed_front(self, v: MutableSequence[float], ix: tuple[int, ...], s: PlantSample) -> None:
        v[ix[0]] = s.wheel_speed_radps[0]
        v[ix[1]] = s.wheel_speed_radps[1]

    def _fill_wheel_speed_rear(self, v: MutableSequence[float], ix: tuple[int, ...], s: PlantSample) -> None:
        v[ix[0]] = s.wheel_speed_radps[2]
        v[ix[1]] = s.wheel_speed_radps[3]

    def _fill_vehicle(self, v: MutableSequence[float], ix: tuple[int, ...], s: PlantSample) -> None:
        v[ix[0]] = s.accel_mps2
        v[ix[1]] = s.master_pressure_pa * PA_TO_BAR
        v[ix[2]] = _PEDAL_PRESSED if s.pedal_pressed else _PEDAL_RELEASED

    def _fill_amp_status(self, v: MutableSequence[float], ix: tuple[int, ...], s: PlantSample) -> None:
        for i in range(4):
            v[ix[i]] = s.stack_voltage_v[i]
        v[ix[4]] = _AMP_OFF if not self.amp_enable else _AMP_DISCHARGING if s.amp_discharging else _AMP_READY

    def _fill_amp_fault(self, v: MutableSequence[float], ix: tuple[int, ...], s: PlantSample) -> None:
        for i in range(4):
            v[ix[i]] = float(self.amp_codes[i])
        v[ix[4]] = HV_RAIL_V
        v[ix[5]] = AMP_TEMP_DEGC

    def _fill_sim_control(self, v: MutableSequence[float], ix: tuple[int, ...], s: PlantSample) -> None:
        v[ix[0]] = float(self.run_state)
        v[ix[1]] = float(self.road_code)
        v[ix[2]] = self._sensing
        v[ix[3]] = self.scenario.initial_speed_mps
        v[ix[4]] = self.mu_peak

    def _fill_truth_speed(self, v: MutableSequence[float], ix: tuple[int, ...], s: PlantSample) -> None:
        v[ix[0]] = s.speed_mps
        v[ix[1]] = s.true_ax_mps2
        v[ix[2]] = float(round(s.time_s * 1000.0))

    def _fill_truth_slip_rate(self, v: MutableSequence[float], ix: tuple[int, ...], s: PlantSample) -> None:
        for i in range(4):
            v[ix[i]] = s.slip_rate_per_s[i]

    def on_frame(self, frame_id: int, data: bytes | bytearray, dlc: int) -> bool:
        """Decode an ECU frame; True when it was an accepted ``ABS_PiezoCmd`` (``cmd`` updated)."""
        c = self.cmd_codec
        if frame_id == c.frame_id:
            if not status_accepted(c.unpack(data, dlc, c.values)):
                self.cmds_rejected += 1
                return False
            v = c.values
            for i in range(4):
                self.cmd.voltage_v[i] = v[self._i_volt[i]]
                self.cmd.modulate[i] = v[self._i_mode[i]] >= 0.5
            # The discharge request takes effect with the command: the ECU sends ABS_Status after the period's
            # ABS_PiezoCmd, so in lockstep / real time it reaches the plant after that period's step; applied
            # here, every transport (in-process, lockstep, real time) applies it in the same period.
            if self.cmds_since_status >= 0:
                self.cmds_since_status += 1
                if self.cmds_since_status > self.status_timeout_cmds:
                    self.status_lost = True
            self.cmd.discharge = self.discharge_requested or self.status_lost
            self.cmd_counter = c.rx_counter
            self.cmds_accepted += 1
            self.ecu_seen = True
            return True
        s = self.status_codec
        if frame_id == s.frame_id and status_accepted(s.unpack(data, dlc, s.values)):
            self.ecu_seen = True
            self.discharge_requested = s.values[self._i_disch] >= 0.5  # held until the next ABS_Status
            self.cmds_since_status = 0
            self.status_lost = False
        return False
