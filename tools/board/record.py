"""Record the per-period core inputs of one closed-loop stop, to replay them into the board build.

The stop is :mod:`sim.offline`'s loop (the same plant, the same sensor models, the same mapping of
sensor samples onto :class:`~controller.core.types.Inputs` by :func:`sim.offline.fill_inputs`) with the
Python reference core in the loop; this module only keeps a copy of what the core saw each period and
what it commanded.  Replaying those inputs into another build of the core is open loop: the plant does
not react to the replayed commands, which is what an instruction count needs (the same work as in the
stop) and what a bit-for-bit comparison of two builds needs (the same inputs).
"""

from __future__ import annotations

from dataclasses import dataclass

from controller.core.params import ControllerParams
from controller.core.step import step as reference_step
from controller.core.types import Inputs, Outputs, State
from plant_sim.plant import Plant, PlantCommand, PlantSample
from plant_sim.tyre import get_surface
from sim.offline import MAX_SIM_TIME_S, RunConfig, fill_inputs

# Fields of Inputs in the order of abs_core_inputs_t (controller/core/c/abs_core.h): name, kind, count
# with kind "f" a real_t and "B" a uint8_t flag.
INPUT_FIELDS: tuple[tuple[str, str, int], ...] = (
    ("wheel_speed_radps", "f", 4),
    ("brake_pressure_pa", "f", 4),
    ("stack_voltage_v", "f", 4),
    ("true_slip_rate_per_s", "f", 4),
    ("accel_mps2", "f", 1),
    ("master_pressure_pa", "f", 1),
    ("true_speed_mps", "f", 1),
    ("wheel_speed_valid", "B", 4),
    ("pressure_valid", "B", 4),
    ("accel_valid", "B", 1),
    ("master_valid", "B", 1),
    ("pedal_pressed", "B", 1),
    ("truth_valid", "B", 1),
)
OUTPUT_FIELDS: tuple[tuple[str, str, int], ...] = (
    ("voltage_v", "f", 4),
    ("speed_estimate_mps", "f", 1),
    ("slip", "f", 4),
    ("slip_rate_per_s", "f", 4),
    ("sliding_surface", "f", 4),
    ("mu_estimate", "f", 4),
    ("peak_slip_estimate", "f", 4),
    ("target_slip", "f", 4),
    ("modulate", "B", 4),
    ("abs_active", "B", 4),
)

Snapshot = dict[str, tuple[float, ...] | tuple[int, ...]]


def snapshot(obj: object, fields: tuple[tuple[str, str, int], ...]) -> Snapshot:
    """Copy of the listed fields of an Inputs/Outputs object (scalars as 1-tuples)."""
    out: Snapshot = {}
    for name, _kind, count in fields:
        value = getattr(obj, name)
        out[name] = tuple(value) if count > 1 else (value,)
    return out


def apply(snap: Snapshot, obj: object) -> None:
    """Write a snapshot back into an Inputs/Outputs object."""
    for name, values in snap.items():
        target = getattr(obj, name)
        if isinstance(target, int | float):
            setattr(obj, name, values[0])
        else:
            for i, v in enumerate(values):
                target[i] = v


@dataclass(frozen=True, slots=True)
class RecordedStop:
    """What the reference core saw (``inputs``) and produced (``outputs``) in each period of a stop."""

    road: str
    initial_speed_mps: float
    sensing: str
    seed: int
    params: ControllerParams
    inputs: tuple[Snapshot, ...]
    outputs: tuple[Snapshot, ...]


def record_stop(
    road: str = "dry_asphalt",
    initial_speed_mps: float = 20.0,
    sensing: str = "realistic",
    seed: int = 0,
    max_periods: int | None = None,
) -> RecordedStop:
    """Run one stop (ECU calibrated for ``road``) and record it; ``max_periods`` cuts it short."""
    cfg = RunConfig(get_surface(road), initial_speed_mps, sensing=sensing, seed=seed, record=False)
    ecu = cfg.controller_params()
    plant = Plant(
        cfg.plant, cfg.surface, cfg.initial_speed_mps, cfg.maneuver,
        period_s=ecu.period_s, seed=cfg.seed, ideal_sensors=(sensing == "ideal"),
    )  # fmt: skip
    inp, out, st = Inputs(), Outputs(), State()
    cmd, sample = PlantCommand(), PlantSample()
    truth = sensing == "ideal"
    n_max = int(MAX_SIM_TIME_S / ecu.period_s) if max_periods is None else max_periods
    inputs: list[Snapshot] = []
    outputs: list[Snapshot] = []
    for _ in range(n_max):
        plant.sample(sample)
        fill_inputs(sample, inp, truth)
        inputs.append(snapshot(inp, INPUT_FIELDS))
        reference_step(ecu, st, inp, out)
        outputs.append(snapshot(out, OUTPUT_FIELDS))
        for i in range(4):
            cmd.voltage_v[i] = out.voltage_v[i]
            cmd.modulate[i] = out.modulate[i] != 0
        if plant.stopped:
            break
        plant.step(cmd)
    return RecordedStop(road, initial_speed_mps, sensing, seed, ecu, tuple(inputs), tuple(outputs))
