"""Offline closed loop: the plant and the controller core in one process, no CAN.

Each control period k (T = ``ControllerParams.period_s``):

1. the plant's sensors are sampled at t_k (:meth:`plant_sim.plant.Plant.sample`);
2. the samples are copied into the core's :class:`~controller.core.types.Inputs` (the same
   mapping the ECU's I/O shell does after decoding CAN frames; ground truth only in ideal sensing);
3. the controller core computes the commands: the backend ``RunConfig.core_backend`` names
   (:mod:`controller.core.backend`; default the board's C compiled for the host where it is built, else
   the Python reference :func:`controller.core.step.step` -- bit-identical either way);
4. the plant integrates [t_k, t_k+1) with the commands held.

This module is the composition root for in-process runs: it is the only place besides the CAN
harness that imports both ``controller`` and ``plant_sim`` (the ECU never imports the plant).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controller.core import backend
from controller.core.params import ControllerParams, RoadCalibration
from controller.core.types import Inputs, Outputs
from plant_sim.metrics import slip_rms, slip_rms_window
from plant_sim.params import PlantParams
from plant_sim.plant import BrakeManeuver, Plant, PlantCommand, PlantSample
from plant_sim.road import RoadProfile, as_profile
from plant_sim.tyre import Burckhardt, Surface

MAX_SIM_TIME_S = 60.0
# The slip RMS metric is plant_sim.metrics' (one definition for the plant process, this loop and the
# batch).

SERIES = (
    "time_s",
    "speed_mps",
    "distance_m",
    "ax_mps2",
    "wheel_speed_radps",
    "slip",
    "slip_rate_per_s",
    "pressure_pa",
    "voltage_cmd_v",
    "stack_voltage_v",
    "slip_est",
    "speed_est_mps",
    "modulate",
    "master_pressure_pa",
    "tyre_force_n",
    "yaw_moment_nm",
    "surface_slip_peak",
    "target_slip",
    "peak_slip_estimate",
    "mu_estimate",
)


@dataclass(frozen=True, slots=True)
class RunConfig:
    """One closed-loop run.

    ``surface``: one surface, or a :class:`plant_sim.road.RoadProfile` (segments along the road, per
    side); the default ECU calibration is the one of the surface under the front-left wheel at onset.
    """

    surface: Surface | RoadProfile
    initial_speed_mps: float
    controller: bool = True
    sensing: str = "ideal"  # "ideal" | "realistic"
    seed: int = 0
    plant: PlantParams = field(default_factory=PlantParams)
    ecu: ControllerParams | None = None  # default: calibrated for ``surface``
    maneuver: BrakeManeuver = field(default_factory=BrakeManeuver)
    record: bool = True
    command_delay_periods: int = 0  # transport delay ECU -> valve in whole periods (CAN, driver board)
    core_backend: str | None = None  # controller.core.backend name; None: ABS_CORE_BACKEND / C if built
    # slip target when ``ecu`` is None: "paper" (the road told: the calibration of the surface under the
    # front-left wheel at onset) or "adaptive" (the peak search, controller.core.estimator.peak_search)
    target_mode: str = "paper"
    # paper mode told the road under each wheel as it changes (the oracle of bench.adaptive): one paper-mode
    # core per wheel, each calibrated for the surface under its wheel at every instant and recalibrated when
    # that surface changes; wheel i's command is core i's. Split-mu included.
    oracle: bool = False

    def controller_params(self) -> ControllerParams:
        from dataclasses import replace

        if self.ecu is not None:
            return replace(self.ecu, ideal_sensing=(self.sensing == "ideal"))
        cal = road_calibration(as_profile(self.surface).initial)
        return replace(ControllerParams().for_road(cal), ideal_sensing=(self.sensing == "ideal"),
                       target_mode=self.target_mode)


def road_calibration(surface: Surface) -> RoadCalibration:
    """The ECU calibration for a surface: target slip at the curve's peak and its Burckhardt slope.

    Non-Burckhardt user curves get a Burckhardt curve through the same peak and locked friction
    (the controller only needs an approximate slope for its nominal model).
    """
    curve = surface.curve
    if not isinstance(curve, Burckhardt):
        curve = Burckhardt.through(surface.slip_peak, surface.mu_peak, surface.mu_lock)
    return RoadCalibration(surface.slip_peak, curve.c1, curve.c2, curve.c3)


@dataclass(slots=True)
class RunResult:
    """Figures of one run plus its time series (``series[name]`` -> numpy array).

    ``stop_distance_m`` / ``stop_time_s`` are the stop's when ``stopped``; otherwise the run was cut at
    ``MAX_SIM_TIME_S`` and they are the distance and time at the cut-off, with the vehicle still at
    ``end_speed_mps`` (:meth:`outcome`, :meth:`summary` and the plots say so).
    """

    config: RunConfig
    stop_distance_m: float
    stop_time_s: float
    stopped: bool
    slip_rms: list[float]
    peak_voltage_v: float
    peak_pressure_pa: list[float]
    series: dict[str, np.ndarray]
    peak_yaw_moment_nm: float = 0.0  # max |M_z| of the longitudinal tyre forces over the stop
    end_speed_mps: float = 0.0
    cut_off_s: float = math.nan  # simulated time after which an unfinished run is cut

    @property
    def road_name(self) -> str:
        return as_profile(self.config.surface).name

    def outcome(self) -> str:
        """'stopped in 14.32 m and 2.861 s' or 'did not stop: 1398.13 m and 60.000 s at the 60 s
        cut-off, still at 12.30 m/s'."""
        return describe_outcome(self.stopped, self.stop_distance_m, self.stop_time_s, self.end_speed_mps,
                                self.cut_off_s)

    def summary(self) -> dict[str, object]:
        """JSON-ready figures; a run that did not stop has no stop distance/time (null), only the
        distance, time and speed at the cut-off."""
        stopped = self.stopped
        return {
            "road": self.road_name,
            "v0_mps": self.config.initial_speed_mps,
            "controller": self.config.controller,
            "sensing": self.config.sensing,
            "seed": self.config.seed,
            "outcome": "stopped" if stopped else "did not stop",
            "stopped": stopped,
            "stop_distance_m": self.stop_distance_m if stopped else None,
            "stop_time_s": self.stop_time_s if stopped else None,
            "distance_m": self.stop_distance_m,
            "time_s": self.stop_time_s,
            "end_speed_mps": self.end_speed_mps,
            "cut_off_s": None if stopped else self.cut_off_s,
            "slip_rms": self.slip_rms,
            "peak_voltage_v": self.peak_voltage_v,
            "peak_pressure_bar": [p / 1e5 for p in self.peak_pressure_pa],
            "peak_yaw_moment_nm": self.peak_yaw_moment_nm,
        }


def describe_outcome(stopped: bool, distance_m: float, time_s: float, end_speed_mps: float,
                     cut_off_s: float) -> str:
    """The one true sentence about a run's end (used by the printout and the plots)."""
    if stopped:
        return f"stopped in {distance_m:.2f} m and {time_s:.3f} s"
    return (f"did not stop: {distance_m:.2f} m and {time_s:.3f} s at the {cut_off_s:g} s cut-off, "
            f"still at {end_speed_mps:.2f} m/s")


def fill_inputs(sample: PlantSample, inp: Inputs, truth: bool) -> None:
    """Map plant sensor samples onto the core's inputs (what the ECU shell does after decoding)."""
    for i in range(4):
        inp.wheel_speed_radps[i] = sample.wheel_speed_radps[i]
        inp.wheel_speed_valid[i] = 1
        inp.brake_pressure_pa[i] = sample.brake_pressure_pa[i]
        inp.pressure_valid[i] = 1
        inp.stack_voltage_v[i] = sample.stack_voltage_v[i]
        inp.true_slip_rate_per_s[i] = sample.slip_rate_per_s[i]
    inp.accel_mps2 = sample.accel_mps2
    inp.accel_valid = 1
    inp.master_pressure_pa = sample.master_pressure_pa
    inp.master_valid = 1
    inp.pedal_pressed = 1 if sample.pedal_pressed else 0
    inp.true_speed_mps = sample.speed_mps
    inp.truth_valid = 1 if truth else 0


def run(cfg: RunConfig) -> RunResult:
    """Simulate one stop; see the module docstring for the loop."""
    ecu = cfg.controller_params()
    ecu.validate()
    if cfg.sensing not in ("ideal", "realistic"):
        raise ValueError(f"sensing must be 'ideal' or 'realistic', got '{cfg.sensing}'")
    plant = Plant(
        cfg.plant,
        cfg.surface,
        cfg.initial_speed_mps,
        cfg.maneuver,
        period_s=ecu.period_s,
        seed=cfg.seed,
        ideal_sensors=(cfg.sensing == "ideal"),
    )
    core = backend.core(cfg.core_backend)
    core_params = core.params(ecu)
    if cfg.oracle and ecu.target_mode != "paper":
        raise ValueError("the oracle is paper mode (told the road), not target_mode 'adaptive'")
    controller_step = core.step
    inp, out, st = core.Inputs(), core.Outputs(), core.State()
    # the oracle's per-wheel cores: (surface told, params, state, outputs) of wheel i; wheel 0's are the above
    told = [plant.wheel_surface[i] for i in range(4)]
    oracles = [(core.params(ecu.for_road(road_calibration(told[i]))), core.State(), core.Outputs())
               for i in range(4)] if cfg.oracle else []
    composed = ("slip", "target_slip", "peak_slip_estimate", "mu_estimate")  # recorded: wheel i from core i
    cmd = PlantCommand()
    sample = PlantSample()
    rec: dict[str, list] = {k: [] for k in SERIES}
    n_max = int(MAX_SIM_TIME_S / ecu.period_s)
    truth = cfg.sensing == "ideal"
    delay = cfg.command_delay_periods
    if delay < 0:
        raise ValueError("command_delay_periods must be >= 0")
    # commands in flight: the plant applies the one computed ``delay`` periods ago (safe state before)
    pending: list[tuple[list[float], list[bool]]] = [([0.0] * 4, [False] * 4) for _ in range(delay)]
    for _ in range(n_max):
        plant.sample(sample)
        if cfg.controller and oracles:
            fill_inputs(sample, inp, truth)
            for i in range(4):
                if plant.wheel_surface[i] is not told[i]:
                    told[i] = plant.wheel_surface[i]
                    oracles[i] = (core.params(ecu.for_road(road_calibration(told[i]))), *oracles[i][1:])
                controller_step(*oracles[i][0:2], inp, oracles[i][2])
                for name in composed:
                    getattr(out, name)[i] = getattr(oracles[i][2], name)[i]
            out.speed_estimate_mps = oracles[0][2].speed_estimate_mps
            volts = [oracles[i][2].voltage_v[i] for i in range(4)]
            mods = [oracles[i][2].modulate[i] != 0 for i in range(4)]
            if delay:
                pending.append((volts, mods))
                volts, mods = pending.pop(0)
            for i in range(4):
                cmd.voltage_v[i] = volts[i]
                cmd.modulate[i] = mods[i]
        elif cfg.controller:
            fill_inputs(sample, inp, truth)
            controller_step(core_params, st, inp, out)
            if delay:
                pending.append((list(out.voltage_v), [m != 0 for m in out.modulate]))
                volts, mods = pending.pop(0)
            else:
                volts, mods = out.voltage_v, [m != 0 for m in out.modulate]
            for i in range(4):
                cmd.voltage_v[i] = volts[i]
                cmd.modulate[i] = mods[i]
        if cfg.record:
            _record(rec, sample, cmd, out, cfg.controller)
        if plant.stopped:
            break
        plant.step(cmd)
    return _result(cfg, plant, rec, n_max * ecu.period_s)


def _record(rec: dict[str, list], s: PlantSample, cmd: PlantCommand, out: Outputs, ctl: bool) -> None:
    rec["time_s"].append(s.time_s)
    rec["speed_mps"].append(s.speed_mps)
    rec["distance_m"].append(s.distance_m)
    rec["ax_mps2"].append(s.true_ax_mps2)
    rec["wheel_speed_radps"].append(list(s.true_wheel_speed_radps))
    rec["slip"].append(list(s.slip))
    rec["slip_rate_per_s"].append(list(s.slip_rate_per_s))
    rec["pressure_pa"].append(list(s.true_pressure_pa))
    rec["voltage_cmd_v"].append(list(cmd.voltage_v))
    rec["stack_voltage_v"].append(list(s.stack_voltage_v))
    rec["slip_est"].append(list(out.slip) if ctl else [math.nan] * 4)
    rec["speed_est_mps"].append(out.speed_estimate_mps if ctl else math.nan)
    rec["modulate"].append([1 if m else 0 for m in cmd.modulate])
    rec["master_pressure_pa"].append(s.master_pressure_pa)
    rec["tyre_force_n"].append(list(s.tyre_force_n))
    rec["yaw_moment_nm"].append(s.yaw_moment_nm)
    rec["surface_slip_peak"].append(list(s.surface_slip_peak))
    rec["target_slip"].append(list(out.target_slip) if ctl else [math.nan] * 4)
    rec["peak_slip_estimate"].append(list(out.peak_slip_estimate) if ctl else [math.nan] * 4)
    rec["mu_estimate"].append(list(out.mu_estimate) if ctl else [math.nan] * 4)


def _result(cfg: RunConfig, plant: Plant, rec: dict[str, list], cut_off_s: float) -> RunResult:
    series = {k: np.asarray(v, dtype=float) for k, v in rec.items()}
    rms = [math.nan] * 4
    if cfg.record and len(series["time_s"]):
        # against the peak slip of the road under each wheel at each instant
        window = slip_rms_window(series["time_s"], series["speed_mps"], cfg.maneuver.onset_s)
        rms = slip_rms(series["slip"], series["surface_slip_peak"], window)
    peak_v = float(np.max(np.abs(series["voltage_cmd_v"]))) if cfg.record and len(series["time_s"]) else 0.0
    peak_p = [math.nan] * 4
    if cfg.record and len(series["time_s"]):
        pres = series["pressure_pa"]
        if cfg.controller:
            # While the ABS modulates: the hand-back to conventional braking at walking speed is not ABS.
            pres = np.where(series["modulate"] > 0, pres, 0.0)
        peak_p = [float(x) for x in np.max(pres, axis=0)]
    return RunResult(
        config=cfg,
        stop_distance_m=plant.stop_distance_m if plant.stopped else plant.distance_m,
        stop_time_s=(plant.stop_time_s - cfg.maneuver.onset_s) if plant.stopped else plant.time_s,
        stopped=plant.stopped,
        slip_rms=rms,
        peak_voltage_v=peak_v,
        peak_pressure_pa=peak_p,
        series=series,
        peak_yaw_moment_nm=float(np.max(np.abs(series["yaw_moment_nm"]))) if cfg.record and len(
            series["time_s"]) else math.nan,
        end_speed_mps=0.0 if plant.stopped else plant.speed_mps,
        cut_off_s=cut_off_s,
    )
