"""One chunk of a sweep: sample its vehicles from (sweep seed, chunk index), run one batch, return columns.

:func:`compute_chunk` is what a Dask worker (or this process) runs.  Its argument, a :class:`ChunkTask`,
is small and self-contained (the case's values in SI, the surface object, the distributions), so a
worker needs nothing but this package; it returns one array per table column, ``size`` long.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from controller.core.params import ControllerParams
from plant_sim.batch import VehicleSpread
from plant_sim.tyre import Surface
from sim.batch import run_batch
from sim.offline import road_calibration
from sim.sweep.spec import PARAMETERS, WHEELS, Distribution, SweepSpec

Columns = dict[str, np.ndarray]


@dataclass(frozen=True, slots=True)
class ChunkTask:
    """Everything one chunk needs (picklable, a few hundred bytes)."""

    index: int
    seed: int
    size: int
    first_stop: int
    case: int
    values: tuple[tuple[str, float | str], ...]  # per-batch values and constant / grid per-vehicle ones, SI
    dists: tuple[tuple[str, Distribution], ...]
    surface: Surface


def tasks(spec: SweepSpec) -> list[ChunkTask]:
    """The chunk tasks of ``spec`` in chunk order."""
    cases = spec.cases()
    dists = tuple(spec.dists.items())
    out = []
    for c in spec.chunks():
        case = cases[c.case]
        surf = spec.surfaces[str(case.get("surface"))]
        out.append(ChunkTask(c.index, spec.seed, c.size, c.first_stop, c.case, case.values, dists, surf))
    return out


def _mean(d: Distribution) -> float:
    if d.kind == "uniform":
        return 0.5 * (d.arg("low") + d.arg("high"))
    if d.kind == "triangular":
        return (d.arg("low") + d.arg("mode") + d.arg("high")) / 3.0
    if d.kind == "choice":
        vals = np.asarray(d.arg("values"))
        w = d.arg("weights")
        return float(np.mean(vals) if w is None else np.dot(vals, w))
    return float(d.arg("mean"))


def _typical(task: ChunkTask, name: str) -> float:
    """The mean of a sampled parameter, or its value in the chunk's case."""
    dists = dict(task.dists)
    return _mean(dists[name]) if name in dists else float(dict(task.values)[name])


def estimated_cost(task: ChunkTask) -> float:
    """Relative cost of a chunk: stops x expected stop time (start speed over the surface's grip).

    Chunks on slippery roads or from high speeds cost more; the cluster starts the costly ones first
    (longest-processing-time first), which shortens the tail.
    """
    grip = task.surface.mu_peak * _typical(task, "mu_scale")
    return task.size * _typical(task, "start_speed") / max(grip, 1e-3)


def draw(d: Distribution, rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Samples of ``d`` (SI)."""
    if d.kind == "uniform":
        return rng.uniform(d.arg("low"), d.arg("high"), shape)
    if d.kind == "triangular":
        return rng.triangular(d.arg("low"), d.arg("mode"), d.arg("high"), shape)
    if d.kind == "choice":
        vals = np.asarray(d.arg("values"), dtype=float)
        w = d.arg("weights")
        return vals[rng.choice(vals.shape[0], size=shape, p=None if w is None else np.asarray(w))]
    if d.kind == "normal":  # truncated by rejection: redraw the samples outside [low, high]
        lo, hi = d.arg("low", -math.inf), d.arg("high", math.inf)
        x = rng.normal(d.arg("mean"), d.arg("std"), shape)
        bad = (x < lo) | (x > hi)
        while bad.any():
            x[bad] = rng.normal(d.arg("mean"), d.arg("std"), int(bad.sum()))
            bad = (x < lo) | (x > hi)
        return x
    raise ValueError(f"unknown distribution {d.kind!r}")


def sample(task: ChunkTask, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """The per-vehicle parameters of the chunk: (N,) or (4, N) arrays in SI, in PARAMETERS order."""
    n = task.size
    dists = dict(task.dists)
    values = dict(task.values)
    out: dict[str, np.ndarray] = {}
    for name, p in PARAMETERS.items():
        if p.scope != "vehicle":
            continue
        shape = (4, n) if p.per_wheel else (n,)
        out[name] = draw(dists[name], rng, shape) if name in dists else np.full(shape, float(values[name]))
    return out


def spread_of(par: dict[str, np.ndarray]) -> VehicleSpread:
    """The per-vehicle plant parameters of the sampled columns (sampled or constant, SI)."""
    return VehicleSpread(mass_kg=par["mass"], h_cg_m=par["cg_height"], l_front_m=par["cg_to_front_axle"],
                         supply_pressure_pa=par["supply_pressure"], mu_scale=par["mu_scale"])


def compute_chunk(task: ChunkTask, progress: Callable[[int], None] | None = None) -> Columns:
    """Run the chunk's stops in one batch; returns its columns (parameters sampled, then outcomes)."""
    ss = np.random.SeedSequence(task.seed, spawn_key=(task.index,))
    sample_ss, noise_ss = ss.spawn(2)
    par = sample(task, np.random.default_rng(sample_ss))
    values = dict(task.values)
    surface = task.surface
    # the ECU is calibrated for the nominal surface whatever the tyre scale (a tolerance, not a new road)
    # and for its nominal vehicle whatever the spread of mass, CG and supply pressure
    ecu = ControllerParams().for_road(road_calibration(surface))
    noise = par["noise_scale"]
    res = run_batch(
        surface, par["start_speed"], par["gamma1"], par["gamma2"],
        noise_scale=noise if np.any(noise > 0.0) else None,
        ecu=ecu, seed=int(noise_ss.generate_state(1)[0]), spread=spread_of(par),
        wheel_noise_radps=float(values["wheel_speed_noise"]),
        pressure_noise_pa=float(values["pressure_noise"]),
        accel_noise_mps2=float(values["accel_noise"]),
        progress=progress,
    )
    cols: Columns = {"stop": np.arange(task.first_stop, task.first_stop + task.size, dtype=np.int64),
                     "case": np.full(task.size, task.case, dtype=np.int64),
                     "chunk": np.full(task.size, task.index, dtype=np.int64)}
    for name, arr in par.items():
        p = PARAMETERS[name]
        if p.per_wheel:
            for i, w in enumerate(WHEELS):
                cols[f"{p.column}_{w}"] = arr[i]
        else:
            cols[p.column] = arr
    d = res.stop_distance_m
    with np.errstate(divide="ignore", invalid="ignore"):
        cols["distance_m"] = d
        cols["time_s"] = res.stop_time_s
        cols["decel_mps2"] = par["start_speed"] ** 2 / (2.0 * d)
        for i, w in enumerate(WHEELS):
            cols[f"slip_rms_{w}"] = res.slip_rms[i]
        rms = res.slip_rms
        worst = np.where(np.isnan(rms), -np.inf, rms).max(axis=0)
        cols["slip_rms_max"] = np.where(np.isinf(worst), math.nan, worst)
    cols["peak_voltage_v"] = res.peak_voltage_v
    cols["longest_lock_s"] = res.longest_lock_s
    cols["robust_margin_per_s2"] = res.robust_margin_per_s2
    cols["robust_held"] = np.asarray(res.robust_held, dtype=bool)
    cols["stopped"] = np.asarray(res.stopped, dtype=bool)
    return cols
