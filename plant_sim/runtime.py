"""Plant simulator on CAN: scenario, frame I/O through the shared codec, real-time and lockstep loops.

Per control period k (T = ``Scenario.period_s``, default 1 ms), :class:`PlantRun`:

1. samples the plant at t_k and encodes the frames due in period k (DBC ``GenMsgCycleTime`` and
   ``GenMsgStartDelayTime`` as divisors/offsets of k), in a fixed order that ends with
   ``PIEZO_BrakePressure`` (the frame that closes the sensor set for a lockstep ECU);
2. applies the ECU's latest accepted ``ABS_PiezoCmd`` (E2E checked) and integrates [t_k, t_k+1).

:class:`PlantRuntime` moves the frames over a python-can bus:

* ``realtime``: step k is released at ``t_0 + k*T`` (absolute schedule, hybrid sleep/spin); the command
  used is the latest one received before the release, or, if none arrived since the period's sensor
  frames were sent, the first one within ``GRACE_S`` after it.  An ECU silent for longer than
  ``ecu_timeout_s`` (E2E-accepted ``ABS_PiezoCmd`` missing) makes the plant fall back to
  pass-through (master-cylinder braking, amplifier disabled = stacks discharged) and report it.
* ``lockstep``: after sending period k's frames the plant waits for the ECU's next ``ABS_PiezoCmd``
  (the alive counter following the last accepted one), then steps.  No answer within
  ``lockstep_timeout_s`` = ECU timeout, same fallback, and the run finishes free-running.

The run stops by itself when the vehicle stops; the result (distance, time, slip RMS per wheel) goes
to stdout and, with ``--results``, to a JSON file.  This module is the plant's composition root; it
never imports the controller.
"""

from __future__ import annotations

import json
import struct
import time
from array import array
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, Final

import can
import numpy as np

from common.outputs import atomic_write_text
from dbc.codec import Codec, MessageCodec
from plant_sim import inputs
from plant_sim.faults import FaultInjector, FaultSpec, fault_from_dict
from plant_sim.inputs import InputError
from plant_sim.metrics import slip_rms, slip_rms_window
from plant_sim.params import PlantParams
from plant_sim.plant import BrakeManeuver, Plant, PlantCommand, PlantSample
from plant_sim.road import RoadProfile, map_surface_names, parse_road
from plant_sim.tyre import Surface

WHEELS: Final = ("FL", "FR", "RL", "RR")
# Real time: when no command has arrived since the period's sensor frames went out, the plant waits up
# to this long past the release for it (transport jitter of a desktop OS / websocket hub).  The schedule
# stays absolute; a late period only shortens the next wait.  0 = strictly the latest command at release.
GRACE_S: Final = 5.0e-4
PA_TO_BAR: Final = 1.0e-5
MAX_SIM_TIME_S: Final = 60.0
ROAD_CODES: Final = {"dry_asphalt": 0, "wet_asphalt": 1, "wet_jennite": 2}  # SIM_Control SimSurface
ROAD_CUSTOM: Final = 3
RUN_RUNNING: Final = 2
RUN_STOPPED: Final = 3
AMP_READY: Final = 2
AMP_OFF: Final = 0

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


class ScenarioError(InputError):
    """A scenario file or option is invalid (the CLI turns it into exit status 2)."""


@dataclass(frozen=True, slots=True)
class Scenario:
    """One braking run as the plant executes it (all SI; keys, units and ranges: docs/inputs.md)."""

    # built-in name or a .toml surface file, or segments per side (plant_sim.road:
    # "wet_jennite,dry_asphalt@12"; "dry_asphalt|wet_jennite" for split-mu)
    road: str = "dry_asphalt"
    initial_speed_mps: float = 20.0
    controller: bool = True  # False: ECU commands are ignored (conventional braking baseline)
    sensing: str = "ideal"  # "ideal" (SIM_Truth* frames sent, noise-free sensors) | "realistic"
    seed: int = 0
    period_s: float = 1.0e-3
    master_pressure_bar: float = 160.0
    onset_s: float = 0.0
    rise_time_s: float = 0.0
    faults: tuple[FaultSpec, ...] = ()  # injected faults (plant_sim.faults), seeded with ``seed``

    def validate(self, where: str = "scenario") -> None:
        """Raise :class:`ScenarioError` on an unusable scenario (the schema of :mod:`plant_sim.inputs`)."""
        values = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "faults"}
        try:
            inputs.validate(inputs.ScenarioModel, values, where)
        except InputError as exc:
            raise ScenarioError(str(exc)) from None
        for i, f in enumerate(self.faults):
            if not isinstance(f, FaultSpec):
                raise ScenarioError(f"{inputs.fault_where(where, i)}: expected a FaultSpec, got {f!r}")
            try:
                f.validate()
            except ValueError as exc:
                raise ScenarioError(f"{inputs.fault_where(where, i)}: {exc}") from None

    def surface(self) -> Surface:
        """The surface under the front-left wheel at brake onset (the whole road when it is uniform)."""
        return self.road_profile().initial

    def road_profile(self) -> RoadProfile:
        """The road (:func:`plant_sim.road.parse_road`): every surface it names is checked like a surface
        file (:mod:`plant_sim.inputs`, :func:`plant_sim.tyre.check_surface`)."""
        try:
            return parse_road(self.road)
        except (OSError, ValueError) as exc:
            raise ScenarioError(str(exc)) from None

    def maneuver(self) -> BrakeManeuver:
        return BrakeManeuver(self.master_pressure_bar * 1e5, self.onset_s, self.rise_time_s)


def load_scenario(path: str | Path, **overrides: Any) -> Scenario:
    """Read a scenario TOML and check it whole, surface included (keys: docs/inputs.md).

    The keys are :class:`Scenario` fields, at the top level or under ``[scenario]``; ``[[faults]]``
    tables are honoured in both layouts (:func:`plant_sim.inputs.scenario_tables`).  ``overrides``
    (command-line flags; ``None`` = not given) replace file values before the check.  A surface file
    named relative to the scenario file is found beside it.  Raises :class:`ScenarioError`.
    """
    try:
        data = inputs.read_toml(path, "scenario")
        values, tables = inputs.scenario_tables(data, str(path))
    except InputError as exc:
        raise ScenarioError(str(exc)) from None
    where = f"{path}: [scenario]" if "scenario" in data else str(path)
    road = values.get("road")
    if isinstance(road, str):

        def relative(name: str) -> str:  # surface files relative to the scenario
            if name.endswith(".toml") and not Path(name).is_absolute():
                return str(Path(path).parent / name)
            return name

        values["road"] = map_surface_names(road, relative)
    values.update({k: v for k, v in overrides.items() if v is not None})
    try:
        model = inputs.validate(inputs.ScenarioModel, values, where)
        faults = tuple(fault_from_dict(t, inputs.fault_where(str(path), i)) for i, t in enumerate(tables))
    except InputError as exc:
        raise ScenarioError(str(exc)) from None
    sc = Scenario(**model.model_dump(), faults=faults)
    try:
        sc.surface()  # a missing or bad surface file is a bad scenario, found now
    except ScenarioError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    return sc


class PlantIO:
    """Plant side of the bus: encode sensor frames, decode and E2E-check the ECU's command."""

    def __init__(self, codec: Codec, scenario: Scenario, surface: Surface) -> None:
        self.codec = codec
        period = scenario.period_s
        ideal = scenario.sensing == "ideal"
        names = [n for n in TX_ORDER if ideal or n not in TRUTH_MESSAGES]
        self.tx_codecs: tuple[MessageCodec, ...] = tuple(codec.message(n) for n in names)
        db = codec.db
        div, off = [], []
        for n in names:
            m = db.get_message_by_name(n)
            cyc_s = (m.cycle_time or 1) / 1000.0
            delay_s = float(m.dbc.attributes["GenMsgStartDelayTime"].value) / 1000.0 if (
                m.dbc is not None and "GenMsgStartDelayTime" in m.dbc.attributes) else 0.0
            div.append(max(1, round(cyc_s / period)))
            off.append(round(delay_s / period))
        self._div = tuple(div)
        self._off = tuple(off)
        self.tx: list[MessageCodec] = list(self.tx_codecs)
        self.n_tx = 0
        self._by_name = {m.name: m for m in self.tx_codecs}
        self.ideal = ideal
        self.road_code = ROAD_CODES.get(scenario.road, ROAD_CUSTOM)
        self.scenario = scenario
        self.mu_peak = surface.mu_peak
        self.run_state = RUN_RUNNING
        signals = {
            "PIEZO_BrakePressure": [f"BrkPrs_{w}" for w in WHEELS],
            "WSS_WhlSpdFront": ["WhlSpd_FL", "WhlSpd_FR"],
            "WSS_WhlSpdRear": ["WhlSpd_RL", "WhlSpd_RR"],
            "VEH_Sensors": ["VehAccLong", "MstCylPrs", "BrkPedalSw"],
            "PIEZO_AmpStatus": [*(f"PzMeasVolt_{w}" for w in WHEELS), "PzAmpState"],
            "PIEZO_AmpFault": [*(f"PzFault_{w}" for w in WHEELS), "PzHvRailVolt", "PzAmpTemp"],
            "SIM_Control": ["SimRunState", "SimSurface", "SimSensingMode", "SimInitSpeed", "SimCustomMu"],
            "SIM_TruthSpeed": ["SimVehSpd", "SimVehAccLong", "SimTime"],
            "SIM_TruthSlipRate": [f"SimSlipRate_{w}" for w in WHEELS],
        }
        self._ix: dict[str, tuple[int, ...]] = {
            n: tuple(codec.message(n).index(x) for x in sig) for n, sig in signals.items()
        }
        self.cmd_codec = codec.message("ABS_PiezoCmd")
        c = self.cmd_codec
        self._i_volt = tuple(c.index(f"PzCmdVolt_{w}") for w in WHEELS)
        self._i_mode = tuple(c.index(f"VlvMode_{w}") for w in WHEELS)
        self.status_codec = codec.message("ABS_Status")
        self._i_disch = self.status_codec.index("PzDischReq")
        self.cmd = PlantCommand()
        self.cmd_counter = -1
        self.cmds_accepted = 0
        self.cmds_rejected = 0
        self.ecu_seen = False  # any accepted ABS_Status or ABS_PiezoCmd
        self.discharge_requested = False
        self.amp_enable = True
        self.amp_codes = [0, 0, 0, 0]  # PIEZO_AmpFault code per channel (fault injection)

    def encode_period(self, k: int, s: PlantSample) -> int:
        """Encode the frames due in period ``k`` from sample ``s`` into their codecs; returns ``n_tx``."""
        n = 0
        for j, m in enumerate(self.tx_codecs):
            if k < self._off[j] or (k - self._off[j]) % self._div[j]:
                continue
            self._fill(m, s)
            if m.pack_protected is not None:
                m.pack_protected(m.values, m.buf)
            else:
                m.pack(m.values, m.buf)
            self.tx[n] = m
            n += 1
        self.n_tx = n
        return n

    def _fill(self, m: MessageCodec, s: PlantSample) -> None:
        # indices resolved once by name in _resolve (no string building per frame)
        v = m.values
        name = m.name
        ix = self._ix[name]
        if name == "PIEZO_BrakePressure":
            for i in range(4):
                v[ix[i]] = s.brake_pressure_pa[i] * PA_TO_BAR
        elif name == "WSS_WhlSpdFront":
            v[ix[0]] = s.wheel_speed_radps[0]
            v[ix[1]] = s.wheel_speed_radps[1]
        elif name == "WSS_WhlSpdRear":
            v[ix[0]] = s.wheel_speed_radps[2]
            v[ix[1]] = s.wheel_speed_radps[3]
        elif name == "VEH_Sensors":
            v[ix[0]] = s.accel_mps2
            v[ix[1]] = s.master_pressure_pa * PA_TO_BAR
            v[ix[2]] = 1.0 if s.pedal_pressed else 0.0
        elif name == "PIEZO_AmpStatus":
            for i in range(4):
                v[ix[i]] = s.stack_voltage_v[i]
            v[ix[4]] = float(AMP_READY if self.amp_enable else AMP_OFF)
        elif name == "PIEZO_AmpFault":
            for i in range(4):
                v[ix[i]] = float(self.amp_codes[i])
            v[ix[4]] = 400.0  # HV rail, V
            v[ix[5]] = 40.0  # amplifier temperature, degC
        elif name == "SIM_Control":
            v[ix[0]] = float(self.run_state)
            v[ix[1]] = float(self.road_code)
            v[ix[2]] = 0.0 if self.ideal else 1.0
            v[ix[3]] = self.scenario.initial_speed_mps
            v[ix[4]] = self.mu_peak
        elif name == "SIM_TruthSpeed":
            v[ix[0]] = s.speed_mps
            v[ix[1]] = s.true_ax_mps2
            v[ix[2]] = float(round(s.time_s * 1000.0))
        elif name == "SIM_TruthSlipRate":
            for i in range(4):
                v[ix[i]] = s.slip_rate_per_s[i]

    def on_frame(self, frame_id: int, data: bytes | bytearray, dlc: int) -> bool:
        """Decode an ECU frame; True when it was an accepted ``ABS_PiezoCmd`` (``cmd`` updated)."""
        c = self.cmd_codec
        if frame_id == c.frame_id:
            st = c.unpack(data, dlc, c.values)
            if st not in (0x00, 0x20, 0x04):
                self.cmds_rejected += 1
                return False
            v = c.values
            for i in range(4):
                self.cmd.voltage_v[i] = v[self._i_volt[i]]
                self.cmd.modulate[i] = v[self._i_mode[i]] >= 0.5
            self.cmd_counter = c.rx_counter
            self.cmds_accepted += 1
            self.ecu_seen = True
            return True
        s = self.status_codec
        if frame_id == s.frame_id and s.unpack(data, dlc, s.values) in (0x00, 0x20, 0x04):
            self.ecu_seen = True
            self.discharge_requested = s.values[self._i_disch] >= 0.5
        return False


@dataclass(slots=True)
class PlantResult:
    """Outcome of one plant run (what stdout and the JSON results file report)."""

    road: str
    v0_mps: float
    controller: bool
    sensing: str
    seed: int
    mode: str
    stop_distance_m: float
    stop_time_s: float
    stopped: bool
    slip_rms: list[float]
    periods: int
    ecu_timeout: bool = False
    ecu_timeout_at_s: float | None = None
    aborted: bool = False
    cmds_accepted: int = 0
    cmds_rejected: int = 0
    wall_time_s: float = 0.0
    peak_yaw_moment_nm: float = 0.0  # max |M_z| of the longitudinal tyre forces (split-mu)
    end_speed_mps: float = 0.0
    cut_off_s: float = MAX_SIM_TIME_S  # simulated time after which an unfinished run is cut
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def outcome(self) -> str:
        """'stopped', 'did not stop' (cut at ``MAX_SIM_TIME_S``) or 'aborted' (a stop request)."""
        return "stopped" if self.stopped else ("aborted" if self.aborted else "did not stop")

    def to_json(self) -> str:
        """The result as JSON.  A run that did not stop has ``stop_distance_m`` / ``stop_time_s`` null and
        tells ``distance_m``, ``time_s`` and ``end_speed_mps`` at its end (``cut_off_s`` when cut)."""
        d = asdict(self)
        d["outcome"] = self.outcome
        d["distance_m"], d["time_s"] = self.stop_distance_m, self.stop_time_s
        d["cut_off_s"] = self.cut_off_s if self.outcome == "did not stop" else None
        if not self.stopped:
            d["stop_distance_m"] = d["stop_time_s"] = None
        return json.dumps(d, indent=2, allow_nan=True)

    def line(self) -> str:
        rms = " ".join(f"{w}={x:.4f}" for w, x in zip(WHEELS, self.slip_rms, strict=True))
        state = self.outcome
        if state == "did not stop":
            state += f" within the {self.cut_off_s:g} s cut-off (still at {self.end_speed_mps:.2f} m/s)"
        elif state == "aborted":
            state += f" (still at {self.end_speed_mps:.2f} m/s)"
        ecu = f", ECU timeout at {self.ecu_timeout_at_s:.3f} s (pass-through)" if self.ecu_timeout else ""
        return (f"plant: {self.road} {self.v0_mps:g} m/s {self.sensing} {self.mode}: {state}, "
                f"distance {self.stop_distance_m:.4f} m, time {self.stop_time_s:.4f} s, slip RMS {rms}{ecu}")


class PlantRun:
    """The plant stepped one period at a time, with the frame encoding and result bookkeeping."""

    def __init__(self, scenario: Scenario, codec: Codec | None = None,
                 params: PlantParams | None = None) -> None:
        scenario.validate()
        self.scenario = scenario
        self.road = scenario.road_profile()
        self.surface = self.road.initial
        self.plant = Plant(params or PlantParams(), self.road, scenario.initial_speed_mps,
                           scenario.maneuver(), period_s=scenario.period_s, seed=scenario.seed,
                           ideal_sensors=(scenario.sensing == "ideal"))
        self.io = PlantIO(codec or Codec.from_path(), scenario, self.surface)
        self.sample = PlantSample()
        self.k = 0
        self.n_max = int(MAX_SIM_TIME_S / scenario.period_s)
        self._t = array("d")
        self._v = array("d")
        self._slip: list[array] = [array("d") for _ in range(4)]
        self._slip_peak: list[array] = [array("d") for _ in range(4)]  # of the road under each wheel
        self.peak_yaw_moment_nm = 0.0
        self.ecu_timeout = False
        self.ecu_timeout_at_s: float | None = None
        self.safe_cmd = PlantCommand(amp_enable=False)
        self.faults: FaultInjector | None = None
        if scenario.faults:
            self.faults = FaultInjector(scenario.faults, scenario.seed, scenario.period_s, self.io.codec)
            self.plant.amplifier.fault = self.faults.amp_fault
            self.plant.amplifier.limit_v = self.faults.amp_limit_v

    @property
    def done(self) -> bool:
        return self.plant.stopped or self.k >= self.n_max

    def begin_period(self) -> int:
        """Sample at t_k and encode the frames due; returns the number of frames (0 when done)."""
        s = self.plant.sample(self.sample)
        self._t.append(s.time_s)
        self._v.append(s.speed_mps)
        for i in range(4):
            self._slip[i].append(s.slip[i])
            self._slip_peak[i].append(s.surface_slip_peak[i])
        if abs(s.yaw_moment_nm) > self.peak_yaw_moment_nm:
            self.peak_yaw_moment_nm = abs(s.yaw_moment_nm)
        if self.done:
            return 0
        fi = self.faults
        if fi is not None:
            fi.apply_sample(s.time_s, s.wheel_speed_radps, s.brake_pressure_pa)
            fi.update_amplifier(s.time_s)
            for i in range(4):
                code = fi.amp_fault[i]
                if code == 5 and abs(self.io.cmd.voltage_v[i]) <= fi.amp_limit_v[i]:
                    code = 0  # saturation is reported only while the output clips
                self.io.amp_codes[i] = code
        return self.io.encode_period(self.k, s)

    def outgoing(self) -> list[tuple[int, bytes, int]]:
        """This period's frames as they reach the bus (after frame faults): ``(id, data, dlc)``."""
        io = self.io
        frames = [(io.tx[i].frame_id, bytes(io.tx[i].buf), io.tx[i].length) for i in range(io.n_tx)]
        if self.faults is not None:
            return self.faults.frames(self.plant.time_s, frames)
        return frames

    def ecu_silent(self) -> bool:
        """Fault injection: nothing from the ECU reaches the plant now."""
        return self.faults is not None and self.faults.ecu_silent(self.plant.time_s)

    def fall_back(self) -> None:
        """ECU timeout: pass-through (master-cylinder braking), amplifier off, reported in the result."""
        if not self.ecu_timeout:
            self.ecu_timeout = True
            self.ecu_timeout_at_s = self.plant.time_s
        self.io.amp_enable = False

    def end_period(self) -> None:
        """Integrate [t_k, t_k+1) with the ECU command (or pass-through without/after losing the ECU)."""
        use_ecu = self.scenario.controller and not self.ecu_timeout
        self.plant.step(self.io.cmd if use_ecu else self.safe_cmd)
        self.k += 1

    def result(self, mode: str, aborted: bool = False, wall_time_s: float = 0.0) -> PlantResult:
        sc, plant = self.scenario, self.plant
        window = slip_rms_window(np.frombuffer(self._t, dtype=float), np.frombuffer(self._v, dtype=float),
                                 sc.onset_s)
        rms = slip_rms(np.column_stack([np.frombuffer(a, dtype=float) for a in self._slip]),
                       np.column_stack([np.frombuffer(a, dtype=float) for a in self._slip_peak]), window)
        return PlantResult(
            road=sc.road, v0_mps=sc.initial_speed_mps, controller=sc.controller, sensing=sc.sensing,
            seed=sc.seed, mode=mode,
            stop_distance_m=plant.stop_distance_m if plant.stopped else plant.distance_m,
            stop_time_s=(plant.stop_time_s - sc.onset_s) if plant.stopped else plant.time_s,
            stopped=plant.stopped, slip_rms=rms, periods=self.k,
            ecu_timeout=self.ecu_timeout, ecu_timeout_at_s=self.ecu_timeout_at_s, aborted=aborted,
            cmds_accepted=self.io.cmds_accepted, cmds_rejected=self.io.cmds_rejected,
            wall_time_s=wall_time_s, peak_yaw_moment_nm=self.peak_yaw_moment_nm,
            end_speed_mps=0.0 if plant.stopped else plant.speed_mps, cut_off_s=self.n_max * sc.period_s,
        )


class PlantRuntime:
    """Runs a :class:`PlantRun` on a python-can bus (see the module docstring for the modes)."""

    def __init__(self, run: PlantRun, bus: can.BusABC, log: Any | None = None, spin_s: float = 2.0e-4,
                 ecu_timeout_s: float = 0.05, lockstep_timeout_s: float = 3.0, wait_ecu_s: float = 30.0,
                 channel: str | None = None, grace_s: float = GRACE_S) -> None:
        self.run = run
        self.grace_ns = int(grace_s * 1e9)
        self.bus = bus
        self.log = log
        self.spin_ns = int(spin_s * 1e9)
        self.ecu_timeout_ns = int(ecu_timeout_s * 1e9)
        self.lockstep_timeout_s = lockstep_timeout_s
        self.wait_ecu_s = wait_ecu_s
        self.channel = channel
        self.stop_requested = False
        self.log_errors = 0
        self.on_start: Any = None  # callback once the run starts (the CLI prints "running")

    def request_stop(self, *_: object) -> None:
        self.stop_requested = True

    def _send_period(self) -> None:
        for fid, data, dlc in self.run.outgoing():
            # bytes (in outgoing): python-can keeps a bytearray by reference, and the buf is rewritten
            msg = can.Message(arbitration_id=fid, data=data, is_extended_id=False, dlc=dlc,
                              is_rx=False, timestamp=time.time(), channel=self.channel)
            try:
                self.bus.send(msg)
            except can.CanError:
                continue
            if self.log is not None:
                self._log(msg)

    def _log(self, msg: can.Message) -> None:
        # A failing log writer (disk full, a frame the format cannot hold) must not stop the loop.
        try:
            self.log.on_message_received(msg)
        except (OSError, ValueError, struct.error):
            self.log_errors += 1

    def _handle(self, msg: can.Message) -> bool:
        if self.log is not None:
            self._log(msg)
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id or self.run.ecu_silent():
            return False
        return self.run.io.on_frame(msg.arbitration_id, msg.data, msg.dlc)

    def _wait_for_ecu(self) -> bool:
        """Block until the ECU is heard (ABS_Status / ABS_PiezoCmd) or ``wait_ecu_s`` passes."""
        if not self.run.scenario.controller:
            return True
        end = time.monotonic() + self.wait_ecu_s
        while not self.stop_requested and time.monotonic() < end:
            msg = self.bus.recv(0.05)
            if msg is not None:
                self._handle(msg)
                if self.run.io.ecu_seen:
                    return True
        return False

    def execute(self, mode: str) -> PlantResult:
        """Run until the vehicle stops (or a stop request); returns the result.  Flushes the log."""
        t_wall = time.monotonic()
        aborted = False
        try:
            if not self._wait_for_ecu() and not self.stop_requested:
                self.run.fall_back()  # no ECU at all: conventional braking, reported as ECU timeout
            if self.on_start is not None:
                self.on_start()
            if mode == "lockstep":
                self._lockstep()
            else:
                self._realtime()
            aborted = self.stop_requested
            if not aborted:
                self._announce_stop()
        finally:
            if self.log is not None:
                self.log.stop()
                self.log = None
        result = self.run.result(mode, aborted=aborted, wall_time_s=time.monotonic() - t_wall)
        result.extra["log_errors"] = self.log_errors
        return result

    def _announce_stop(self) -> None:
        io = self.run.io
        io.run_state = RUN_STOPPED
        m = io.codec.message("SIM_Control")
        io._fill(m, self.run.sample)
        m.pack(m.values, m.buf)
        io.tx[0] = m
        io.n_tx = 1
        self._send_period()

    def _lockstep(self) -> None:
        run, bus = self.run, self.bus
        timeout = self.lockstep_timeout_s
        while not self.stop_requested:
            if run.begin_period() == 0 and run.done:
                return
            self._send_period()
            if run.scenario.controller and not run.ecu_timeout:
                end = time.monotonic() + timeout
                got = False
                while not got and not self.stop_requested:
                    remaining = end - time.monotonic()
                    if remaining <= 0.0:
                        run.fall_back()
                        break
                    msg = bus.recv(remaining)
                    if msg is not None:
                        got = self._handle(msg)
            else:
                self._drain()
            run.end_period()

    def _drain(self) -> None:
        while True:
            msg = self.bus.recv(0.0)
            if msg is None:
                return
            self._handle(msg)

    def _realtime(self) -> None:
        run = self.run
        period = round(run.scenario.period_s * 1e9)
        release = time.monotonic_ns()
        last_cmd = release
        while not self.stop_requested:
            if run.begin_period() == 0 and run.done:
                return
            accepted_before = run.io.cmds_accepted
            self._send_period()
            release += period
            self._wait_until(release)
            self._drain()
            if run.io.cmds_accepted == accepted_before and run.scenario.controller and not run.ecu_timeout:
                # no command since this period's sensor frames: allow the transport a short grace
                grace_end = release + self.grace_ns
                while run.io.cmds_accepted == accepted_before:
                    remaining = grace_end - time.monotonic_ns()
                    if remaining <= 0:
                        break
                    msg = self.bus.recv(remaining / 1e9)
                    if msg is not None:
                        self._handle(msg)
            now = time.monotonic_ns()
            if run.io.cmds_accepted != accepted_before:
                last_cmd = now
            elif (run.scenario.controller and not run.ecu_timeout
                  and now - last_cmd > self.ecu_timeout_ns):
                run.fall_back()
            if now > release + period:  # late by more than a period: keep the phase, skip ahead
                release += ((now - release) // period) * period
            run.end_period()

    def _wait_until(self, deadline_ns: int) -> None:
        remaining = deadline_ns - time.monotonic_ns()
        if remaining > self.spin_ns:
            time.sleep((remaining - self.spin_ns) / 1e9)
        while time.monotonic_ns() < deadline_ns:
            pass


def write_results(result: PlantResult, path: str | Path) -> None:
    """JSON results file, written atomically (floats as JSON numbers; NaN as the JSON extension ``NaN``)."""
    atomic_write_text(path, result.to_json() + "\n")
