"""Plant simulator on CAN: the run loop (:class:`PlantRun`) and the loops that drive it on a bus.

Per control period k (T = ``Scenario.period_s``, default 1 ms), :class:`PlantRun`:

1. samples the plant at t_k and encodes the frames due in period k (:class:`plant_sim.io.PlantIO`: DBC
   cycle times as divisors/offsets of k, a fixed order that ends with ``PIEZO_BrakePressure``, the frame
   that closes the sensor set for a lockstep ECU);
2. applies the ECU's latest accepted ``ABS_PiezoCmd`` (E2E checked) and integrates [t_k, t_k+1).

:class:`PlantRuntime` moves the frames over a python-can bus, on the real-time and bus layer the ECU
uses too (:class:`common.realtime.Ratekeeper` on an injectable clock, :class:`common.canbus.BusLink`):

* ``realtime``: step k is released at ``t_0 + k*T`` (absolute schedule, hybrid sleep/spin, skip-ahead
  after a whole period lost); the command used is the latest one received before the release, or, if
  none arrived since the period's sensor frames were sent, the first one within ``GRACE_S`` after it.
  An ECU silent for longer than ``ecu_timeout_s`` (E2E-accepted ``ABS_PiezoCmd`` missing) makes the
  plant fall back to pass-through (master-cylinder braking, amplifier disabled = stacks discharged)
  and report it.
* ``lockstep``: after sending period k's frames the plant waits for the ECU's next ``ABS_PiezoCmd``
  (the alive counter following the last accepted one), then steps.  No answer within
  ``lockstep_timeout_s`` = ECU timeout, same fallback, and the run finishes free-running.

The run stops by itself when the vehicle stops; the result (:class:`plant_sim.metrics.PlantResult`:
distance, time, slip RMS per wheel) goes to stdout and, with ``--results``, to a JSON file.  The
scenario is :mod:`plant_sim.scenario`'s.  This module is the plant's composition root; it never imports
the controller.
"""

from __future__ import annotations

from array import array
from typing import Any, Final

import can
import numpy as np

from common.canbus import BusLink
from common.realtime import MonotonicClock, Ratekeeper, RateKeptLoop
from dbc.codec import Codec
from dbc.codes import AmpFault
from plant_sim.faults import FaultInjector
from plant_sim.io import TRUTH_MESSAGES, TX_ORDER, PlantIO
from plant_sim.metrics import MAX_SIM_TIME_S, PlantResult, slip_rms, slip_rms_window, write_results
from plant_sim.params import PlantParams
from plant_sim.plant import Plant, PlantCommand, PlantSample
from plant_sim.scenario import Scenario, ScenarioError, load_scenario

# The plant's public names, wherever they are defined (abs-plant, sim/, bench/ and the tests import them
# from here).
__all__ = [
    "GRACE_S",
    "MAX_SIM_TIME_S",
    "TRUTH_MESSAGES",
    "TX_ORDER",
    "PlantIO",
    "PlantResult",
    "PlantRun",
    "PlantRuntime",
    "Scenario",
    "ScenarioError",
    "load_scenario",
    "write_results",
]

# Real time: when no command has arrived since the period's sensor frames went out, the plant waits up
# to this long past the release for it (transport jitter of a desktop OS / websocket hub).  The schedule
# stays absolute; a late period only shortens the next wait.  0 = strictly the latest command at release.
GRACE_S: Final = 5.0e-4
_AMP_OK: Final = int(AmpFault.OK)  # PIEZO_AmpFault codes (dbc.codes), as ints for the per-period check
_AMP_SATURATION: Final = int(AmpFault.SATURATION)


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
                if code == _AMP_SATURATION and abs(self.io.cmd.voltage_v[i]) <= fi.amp_limit_v[i]:
                    code = _AMP_OK  # saturation is reported only while the output clips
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
            extra={} if self.faults is None else {"fault_frames": self.faults.counts()},
        )


class PlantRuntime(RateKeptLoop):
    """Runs a :class:`PlantRun` on a python-can bus (see the module docstring for the modes).

    ``clock``: the time source of both loops and of the waits (default monotonic; tests pass a fake).
    :meth:`request_stop` (signal-handler compatible): the run ends after the current period and the partial
    result is kept.
    """

    def __init__(self, run: PlantRun, bus: can.BusABC, log: Any | None = None, spin_s: float = 2.0e-4,
                 ecu_timeout_s: float = 0.05, lockstep_timeout_s: float = 3.0, wait_ecu_s: float = 30.0,
                 channel: str | None = None, grace_s: float = GRACE_S,
                 clock: MonotonicClock | None = None) -> None:
        self.run = run
        self.grace_ns = int(grace_s * 1e9)
        self.bus = bus
        self.link = BusLink(bus, log, channel)
        self.rk = Ratekeeper(run.scenario.period_s, clock, spin_s)
        self.clock = self.rk.clock
        self.ecu_timeout_ns = int(ecu_timeout_s * 1e9)
        self.lockstep_timeout_ns = int(lockstep_timeout_s * 1e9)
        self.wait_ecu_ns = int(wait_ecu_s * 1e9)
        self.on_start: Any = None  # callback once the run starts (the CLI prints "running")

    def _send_period(self) -> None:
        send = self.link.send
        for fid, data, dlc in self.run.outgoing():
            send(fid, data, dlc)  # a frame lost to a full TX queue: the ECU's E2E check sees the gap

    def _handle(self, msg: can.Message) -> bool:
        if self.link.log is not None:
            self.link.record(msg)
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id or self.run.ecu_silent():
            return False
        return self.run.io.on_frame(msg.arbitration_id, msg.data, msg.dlc)

    def _wait_for_ecu(self) -> bool:
        """Block until the ECU is heard (ABS_Status / ABS_PiezoCmd) or ``wait_ecu_s`` passes."""
        if not self.run.scenario.controller:
            return True
        end = self.clock.now_ns() + self.wait_ecu_ns
        while not self.stop_requested and self.clock.now_ns() < end:
            msg = self.bus.recv(0.05)
            if msg is not None:
                self._handle(msg)
                if self.run.io.ecu_seen:
                    return True
        return False

    def execute(self, mode: str) -> PlantResult:
        """Run until the vehicle stops (or a stop request); returns the result.  Flushes the log."""
        t_wall = self.clock.now_ns()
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
            self.link.close_log()
        result = self.run.result(mode, aborted=aborted, wall_time_s=(self.clock.now_ns() - t_wall) / 1e9)
        result.extra["log_errors"] = self.link.log_errors
        return result

    def _announce_stop(self) -> None:
        self.run.io.encode_stop(self.run.sample)
        self._send_period()

    def _lockstep(self) -> None:
        run, bus, clock = self.run, self.bus, self.clock
        while not self.stop_requested:
            if run.begin_period() == 0 and run.done:
                return
            self._send_period()
            if run.scenario.controller and not run.ecu_timeout:
                end = clock.now_ns() + self.lockstep_timeout_ns
                got = False
                while not got and not self.stop_requested:
                    remaining = end - clock.now_ns()
                    if remaining <= 0:
                        run.fall_back()
                        break
                    msg = bus.recv(remaining / 1e9)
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
        run, rk, clock = self.run, self.rk, self.clock
        last_cmd = rk.start()
        while not self.stop_requested:
            if run.begin_period() == 0 and run.done:
                return
            accepted_before = run.io.cmds_accepted
            self._send_period()
            release = rk.advance()
            rk.wait()
            self._drain()
            if run.io.cmds_accepted == accepted_before and run.scenario.controller and not run.ecu_timeout:
                # no command since this period's sensor frames: allow the transport a short grace
                grace_end = release + self.grace_ns
                while run.io.cmds_accepted == accepted_before:
                    remaining = grace_end - clock.now_ns()
                    if remaining <= 0:
                        break
                    msg = self.bus.recv(remaining / 1e9)
                    if msg is not None:
                        self._handle(msg)
            now = clock.now_ns()
            if run.io.cmds_accepted != accepted_before:
                last_cmd = now
            elif (run.scenario.controller and not run.ecu_timeout
                  and now - last_cmd > self.ecu_timeout_ns):
                run.fall_back()
            rk.skip_ahead(now)  # late by a whole period or more: keep the phase, skip ahead
            run.end_period()
