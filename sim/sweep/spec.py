"""The sweep specification: a TOML file naming what to vary (with units), what to hold, how many stops.

::

    [sweep]
    name = "tolerances"
    stops = 2000        # stops per case (a case is one point of the grids below)
    seed = 1
    chunk = 2000        # stops per batch (part of the result: see below)
    metrics = ["distance_m", "decel_mps2", "slip_rms_max", "peak_voltage_v"]
    rank_by = "decel_mps2"
    worst = 10

    [fixed]
    supply_pressure = { value = 6.0, unit = "bar" }

    [vary]
    surface = { values = ["dry_asphalt", "wet_asphalt"] }
    mass = { dist = "normal", mean = 1500, std = 100, low = 1200, high = 1800, unit = "kg" }
    start_speed = { dist = "uniform", low = 10, high = 30, unit = "m/s" }
    gamma1 = { dist = "uniform", low = -1, high = 1, unit = "1" }

Every parameter is in :data:`PARAMETERS`, with its SI unit, the units it accepts and its valid range.
A parameter is either *per vehicle* (each stop may draw its own value: distributions ``uniform``,
``normal`` (``low``/``high`` truncate it), ``triangular``, ``choice``; the start speed, stack errors, noise
scale and the plant's mass, CG, supply pressure and tyre scale, which :func:`sim.batch.run_batch` takes as
arrays) or *per batch* (one value for a whole call of :func:`sim.batch.run_batch`: the surface, with the
ECU calibrated for it, and the noise levels): per-batch parameters take a grid only (``values = [...]``
or ``start``/``stop``/``num``).  Grids of any parameter span the cases; every case gets ``stops`` stops.

The spec is checked completely when it is loaded (:func:`load_spec`): an unknown key or parameter, a
distribution a parameter cannot take, a unit of the wrong quantity, a number outside the physical range
(eq. 6: ``|gamma| <= 1``) all raise :class:`SpecError` with one line naming the entry.  Nothing is run or
written before that.

Determinism: the stops are cut into chunks of ``chunk`` stops within each case; chunk ``k`` samples its
vehicles and its measurement noise from ``SeedSequence(seed, spawn_key=(k,))``, so a table depends on the
spec only (``chunk`` included), never on the number of workers, their order or the scheduler.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from plant_sim.tyre import Burckhardt, Surface, SurfaceError, builtin_surfaces, get_surface

SPEC_VERSION = 1

WHEELS = ("fl", "fr", "rl", "rr")

#: accepted units per quantity: name -> factor to the SI unit (the first entry is the SI unit)
UNITS: dict[str, dict[str, float]] = {
    "speed": {"m/s": 1.0, "km/h": 1.0 / 3.6},
    "mass": {"kg": 1.0, "t": 1000.0},
    "length": {"m": 1.0, "cm": 1.0e-2, "mm": 1.0e-3},
    "pressure": {"Pa": 1.0, "kPa": 1.0e3, "bar": 1.0e5, "MPa": 1.0e6},
    "ratio": {"1": 1.0, "%": 1.0e-2},
    "angular_speed": {"rad/s": 1.0},
    "acceleration": {"m/s^2": 1.0, "m/s2": 1.0},
    "name": {},
}


class SpecError(ValueError):
    """A sweep spec that cannot be run; ``str()`` is one line naming the entry at fault."""


@dataclass(frozen=True, slots=True)
class ParamDef:
    """One sweepable parameter: spec name, table column (SI), quantity, scope, default and valid range."""

    name: str
    column: str
    quantity: str
    scope: str  # "vehicle": one value per stop; "batch": one value per run_batch call
    default: float | str
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False  # True: lo itself is not allowed
    per_wheel: bool = False  # four values per stop (FL, FR, RL, RR), drawn independently
    doc: str = ""

    def columns(self) -> list[str]:
        return [f"{self.column}_{w}" for w in WHEELS] if self.per_wheel else [self.column]

    def check_value(self, x: float, where: str) -> None:
        bad = not math.isfinite(x) or x > self.hi or x < self.lo or (self.lo_open and x == self.lo)
        if bad:
            lo = "(" if self.lo_open else "["
            si = next(iter(UNITS[self.quantity]), "")
            si = "" if si == "1" else f" {si}"
            raise SpecError(f"{where}: {x:g}{si} is outside {lo}{self.lo:g}, {self.hi:g}]{si} "
                            f"for {self.name}")


_WHEELBASE_M = 2.6  # VehicleParams l_front_m + l_rear_m: kept when the CG moves

#: Every parameter a sweep can set; the batch simulator can express these and only these.
PARAMETERS: dict[str, ParamDef] = {p.name: p for p in (
    ParamDef("start_speed", "start_speed_mps", "speed", "vehicle", 20.0, 0.0, 70.0, lo_open=True,
             doc="vehicle speed at brake onset"),
    ParamDef("gamma1", "gamma1", "ratio", "vehicle", 0.0, -1.0, 1.0, per_wheel=True,
             doc="stack gain error a = a_hat + gamma1*phi1 per wheel (eq. 6)"),
    ParamDef("gamma2", "gamma2", "ratio", "vehicle", 0.0, -1.0, 1.0, per_wheel=True,
             doc="stack offset error b = b_hat + gamma2*phi2 per wheel (eq. 6)"),
    ParamDef("noise_scale", "noise_scale", "ratio", "vehicle", 0.0, 0.0, 100.0,
             doc="multiplies the white measurement noise of wheel speeds, pressures and accelerometer"),
    ParamDef("surface", "surface", "name", "batch", "dry_asphalt",
             doc="built-in road name or a surface .toml (Burckhardt curves only)"),
    ParamDef("mu_scale", "mu_scale", "ratio", "vehicle", 1.0, 0.0, 3.0, lo_open=True,
             doc="tyre curve scaling: mu(slip) times this (c1, c3); the ECU keeps the nominal calibration"),
    ParamDef("mass", "mass_kg", "mass", "vehicle", 1500.0, 0.0, 10000.0, lo_open=True,
             doc="vehicle mass (the ECU keeps its nominal 1500 kg)"),
    ParamDef("cg_height", "cg_height_m", "length", "vehicle", 0.55, 0.0, 2.0, lo_open=True,
             doc="centre-of-gravity height"),
    ParamDef("cg_to_front_axle", "cg_to_front_axle_m", "length", "vehicle", 1.2, 0.0, _WHEELBASE_M,
             lo_open=True, doc="CG position: distance to the front axle, the wheelbase stays 2.6 m"),
    ParamDef("supply_pressure", "supply_pressure_pa", "pressure", "vehicle", 0.6e6, 0.0, 2.0e6, lo_open=True,
             doc="valve supply pressure P_s (gauge): moves the valve gain (eq. 12) and time constant"),
    ParamDef("wheel_speed_noise", "wheel_speed_noise_radps", "angular_speed", "batch", 0.05, 0.0, 10.0,
             doc="wheel-speed noise std at noise_scale 1"),
    ParamDef("pressure_noise", "pressure_noise_pa", "pressure", "batch", 0.2e5, 0.0, 20.0e5,
             doc="brake and master-cylinder pressure noise std at noise_scale 1"),
    ParamDef("accel_noise", "accel_noise_mps2", "acceleration", "batch", 0.05, 0.0, 10.0,
             doc="accelerometer noise std at noise_scale 1"),
)}

#: Outcome columns of the result table and whether a larger value is worse (for "worst stops").
OUTCOMES: dict[str, bool] = {
    "distance_m": True,
    "time_s": True,
    "decel_mps2": False,
    **{f"slip_rms_{w}": True for w in WHEELS},
    "slip_rms_max": True,
    "peak_voltage_v": True,
    "longest_lock_s": True,
    "robust_margin_per_s2": False,
    "robust_held": False,
    "stopped": False,
}
DEFAULT_METRICS = ("distance_m", "time_s", "decel_mps2", "slip_rms_max", "peak_voltage_v", "longest_lock_s",
                   "robust_margin_per_s2")
DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "triangular": ("low", "mode", "high"),
    "choice": ("values",),
}
_OPTIONAL = {"normal": ("low", "high"), "choice": ("weights",)}


@dataclass(frozen=True, slots=True)
class Distribution:
    """A per-vehicle distribution, numbers in SI."""

    kind: str
    args: tuple[tuple[str, Any], ...]

    def arg(self, key: str, default: Any = None) -> Any:
        return dict(self.args).get(key, default)

    def describe(self) -> dict[str, Any]:
        return {"dist": self.kind, **{k: (list(v) if isinstance(v, tuple) else v) for k, v in self.args}}


@dataclass(frozen=True, slots=True)
class Case:
    """One grid point: the per-batch values (SI) and the constant per-vehicle ones."""

    index: int
    values: tuple[tuple[str, float | str], ...]

    def get(self, name: str) -> float | str:
        return dict(self.values)[name]


@dataclass(frozen=True, slots=True)
class ChunkPlan:
    """One chunk: ``size`` stops of ``case``, global stops ``first_stop`` ..; seeded by ``index``."""

    index: int
    case: int
    first_stop: int
    size: int


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep: see the module docstring.  All numbers SI."""

    name: str
    stops: int
    seed: int
    chunk: int
    metrics: tuple[str, ...]
    rank_by: str
    worst: int
    fixed: dict[str, float | str]
    grids: dict[str, tuple[float | str, ...]]
    dists: dict[str, Distribution]
    surfaces: dict[str, Surface] = field(default_factory=dict, compare=False)
    source: str = "<spec>"

    # ---- derived structure
    def cases(self) -> list[Case]:
        names = list(self.grids)
        out = []
        for i, combo in enumerate(itertools.product(*(self.grids[n] for n in names))):
            vals = dict(self.fixed)
            vals.update(zip(names, combo, strict=True))
            out.append(Case(i, tuple(vals.items())))
        return out

    def chunks(self) -> list[ChunkPlan]:
        """The chunks in order: per case, ``ceil(stops/chunk)`` chunks of near-equal size."""
        plans: list[ChunkPlan] = []
        per_case = max(1, math.ceil(self.stops / self.chunk))
        base, extra = divmod(self.stops, per_case)
        for case in range(len(self.cases())):
            first = case * self.stops
            for j in range(per_case):
                size = base + (1 if j < extra else 0)
                plans.append(ChunkPlan(len(plans), case, first, size))
                first += size
        return plans

    @property
    def total_stops(self) -> int:
        return self.stops * len(self.cases())

    def varied(self) -> list[str]:
        """The parameters that vary (grids with more than one value, distributions), in spec order."""
        return [n for n in (*self.grids, *self.dists) if n in self.dists or len(self.grids[n]) > 1]

    def canonical(self) -> dict[str, Any]:
        """Everything that determines the result table (hashed into the chunk store's manifest)."""
        surf = {k: [type(s.curve).__name__, *_curve_coeffs(s), s.slip_peak] for k, s in self.surfaces.items()}
        return {
            "version": SPEC_VERSION, "stops": self.stops, "seed": self.seed, "chunk": self.chunk,
            "fixed": self.fixed, "grids": {k: list(v) for k, v in self.grids.items()},
            "dists": {k: d.describe() for k, d in self.dists.items()}, "surfaces": surf,
        }

    def digest(self) -> str:
        text = json.dumps(self.canonical(), sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()


def _curve_coeffs(s: Surface) -> list[float]:
    c = s.curve
    return [c.c1, c.c2, c.c3] if isinstance(c, Burckhardt) else []


# ---------------------------------------------------------------------------------------------- parsing

def _number(x: Any, where: str) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float):
        raise SpecError(f"{where}: expected a number, got {x!r}")
    if not math.isfinite(x):
        raise SpecError(f"{where}: expected a finite number, got {x!r}")
    return float(x)


def _unit_factor(p: ParamDef, entry: Mapping[str, Any], where: str) -> float:
    units = UNITS[p.quantity]
    if p.quantity == "name":
        if "unit" in entry:
            raise SpecError(f"{where}: {p.name} is a name and takes no unit")
        return 1.0
    if "unit" not in entry:
        raise SpecError(f"{where}: give the unit of {p.name} (unit = \"{next(iter(units))}\"; "
                        f"accepted: {', '.join(units)})")
    unit = entry["unit"]
    if unit not in units:
        raise SpecError(f"{where}: unit {unit!r} is not a {p.quantity.replace('_', ' ')} "
                        f"(accepted for {p.name}: {', '.join(units)})")
    return units[unit]


def _check_keys(entry: Mapping[str, Any], allowed: set[str], where: str) -> None:
    extra = sorted(set(entry) - allowed)
    if extra:
        raise SpecError(f"{where}: unknown key '{extra[0]}' (allowed: {', '.join(sorted(allowed))})")


def _param(name: str, where: str) -> ParamDef:
    if name not in PARAMETERS:
        raise SpecError(f"{where}: unknown parameter '{name}' (known: {', '.join(PARAMETERS)})")
    return PARAMETERS[name]


def _value(p: ParamDef, x: Any, factor: float, where: str) -> float | str:
    if p.quantity == "name":
        if not isinstance(x, str) or not x:
            raise SpecError(f"{where}: expected a surface name or .toml path, got {x!r}")
        return x
    v = _number(x, where) * factor
    p.check_value(v, where)
    return v


def _parse_fixed(name: str, entry: Any, where: str) -> float | str:
    p = _param(name, where)
    if p.quantity == "name" and isinstance(entry, str):
        return _value(p, entry, 1.0, where)
    if not isinstance(entry, dict):
        raise SpecError(f"{where}: expected {{ value = ..., unit = ... }}, got {entry!r}")
    _check_keys(entry, {"value", "unit"}, where)
    if "value" not in entry:
        raise SpecError(f"{where}: missing 'value'")
    return _value(p, entry["value"], _unit_factor(p, entry, where), where)


def _parse_vary(name: str, entry: Any, where: str) -> tuple[float | str, ...] | Distribution:
    p = _param(name, where)
    if not isinstance(entry, dict):
        raise SpecError(f"{where}: expected a table (values = [...], start/stop/num, or dist = ...)")
    factor = _unit_factor(p, entry, where)
    if "dist" in entry:
        kind = entry["dist"]
        if kind not in DISTRIBUTIONS:
            raise SpecError(f"{where}: unknown distribution {kind!r} (known: {', '.join(DISTRIBUTIONS)})")
        if p.scope == "batch":
            raise SpecError(f"{where}: {name} is one value per batch (run_batch takes one surface and one "
                            f"set of noise levels per call), so it takes a grid (values = [...]), not a "
                            f"distribution")
        need, opt = DISTRIBUTIONS[kind], _OPTIONAL.get(kind, ())
        _check_keys(entry, {"dist", "unit", *need, *opt}, where)
        missing = [k for k in need if k not in entry]
        if missing:
            raise SpecError(f"{where}: distribution '{kind}' needs {', '.join(need)} (missing {missing[0]})")
        return _parse_dist(p, kind, entry, factor, where)
    if "values" in entry:
        _check_keys(entry, {"values", "unit"}, where)
        vals = entry["values"]
        if not isinstance(vals, list) or not vals:
            raise SpecError(f"{where}: 'values' must be a non-empty list")
        out = tuple(_value(p, x, factor, f"{where}.values[{i}]") for i, x in enumerate(vals))
    elif "start" in entry or "stop" in entry or "num" in entry:
        _check_keys(entry, {"start", "stop", "num", "unit"}, where)
        if p.quantity == "name":
            raise SpecError(f"{where}: a name takes values = [...], not start/stop/num")
        for k in ("start", "stop", "num"):
            if k not in entry:
                raise SpecError(f"{where}: a range grid needs start, stop and num (missing {k})")
        num = entry["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise SpecError(f"{where}.num: expected an integer >= 1, got {num!r}")
        a, b = _number(entry["start"], f"{where}.start"), _number(entry["stop"], f"{where}.stop")
        raw = [a] if num == 1 else [a + (b - a) * i / (num - 1) for i in range(num)]
        out = tuple(_value(p, x, factor, f"{where}") for x in raw)
    else:
        raise SpecError(f"{where}: give values = [...], start/stop/num, or dist = "
                        f"({', '.join(DISTRIBUTIONS)})")
    if len(set(out)) != len(out):
        raise SpecError(f"{where}: repeated grid values")
    return out


def _parse_dist(p: ParamDef, kind: str, entry: Mapping[str, Any], factor: float, where: str) -> Distribution:
    if kind == "choice":
        vals = entry["values"]
        if not isinstance(vals, list) or not vals:
            raise SpecError(f"{where}: 'values' must be a non-empty list")
        values = tuple(float(_value(p, x, factor, f"{where}.values[{i}]")) for i, x in enumerate(vals))
        args: list[tuple[str, Any]] = [("values", values)]
        if "weights" in entry:
            w = entry["weights"]
            if not isinstance(w, list) or len(w) != len(values):
                raise SpecError(f"{where}: 'weights' must be a list as long as 'values'")
            ws = [_number(x, f"{where}.weights") for x in w]
            if any(x < 0.0 for x in ws) or sum(ws) <= 0.0:
                raise SpecError(f"{where}: weights must be >= 0 with a positive sum")
            args.append(("weights", tuple(x / sum(ws) for x in ws)))
        return Distribution(kind, tuple(args))
    nums = {k: _number(entry[k], f"{where}.{k}") * factor
            for k in (*DISTRIBUTIONS[kind], *_OPTIONAL.get(kind, ())) if k in entry}
    if kind == "uniform":
        if not nums["low"] < nums["high"]:
            raise SpecError(f"{where}: need low < high")
        lo, hi = nums["low"], nums["high"]
    elif kind == "triangular":
        if not nums["low"] <= nums["mode"] <= nums["high"] or nums["low"] == nums["high"]:
            raise SpecError(f"{where}: need low <= mode <= high and low < high")
        lo, hi = nums["low"], nums["high"]
    else:  # normal, truncated to [low, high] when given
        if not nums["std"] > 0.0:
            raise SpecError(f"{where}: need std > 0")
        lo, hi = nums.get("low", -math.inf), nums.get("high", math.inf)
        if not lo < hi:
            raise SpecError(f"{where}: need low < high")
        if not lo <= nums["mean"] + 3.0 * nums["std"] or not nums["mean"] - 3.0 * nums["std"] <= hi:
            raise SpecError(f"{where}: [low, high] is more than 3 std away from the mean")
        if (math.isinf(lo) and p.lo > -math.inf) or (math.isinf(hi) and p.hi < math.inf):
            raise SpecError(f"{where}: a normal distribution is unbounded; give low and high within "
                            f"[{p.lo:g}, {p.hi:g}] for {p.name}")
    p.check_value(lo, f"{where}.low")
    p.check_value(hi, f"{where}.high")
    return Distribution(kind, tuple(sorted(nums.items())))


def parse_spec(data: Mapping[str, Any], origin: str = "<spec>", base_dir: Path | None = None) -> SweepSpec:
    """Check a parsed TOML spec and build the :class:`SweepSpec`; :class:`SpecError` on anything wrong."""
    _check_keys(data, {"sweep", "fixed", "vary"}, origin)
    sweep = data.get("sweep", {})
    if not isinstance(sweep, dict):
        raise SpecError(f"{origin}: [sweep] must be a table")
    _check_keys(sweep, {"name", "stops", "seed", "chunk", "metrics", "rank_by", "worst"}, f"{origin} [sweep]")

    def integer(key: str, default: int | None, lo: int) -> int:
        if key not in sweep:
            if default is None:
                raise SpecError(f"{origin} [sweep]: missing '{key}'")
            return default
        x = sweep[key]
        if isinstance(x, bool) or not isinstance(x, int) or x < lo:
            raise SpecError(f"{origin} [sweep].{key}: expected an integer >= {lo}, got {x!r}")
        return x

    stops = integer("stops", None, 1)
    seed = integer("seed", 0, 0)
    chunk = integer("chunk", 2000, 1)
    worst = integer("worst", 10, 0)
    name = sweep.get("name", Path(origin).stem)
    if not isinstance(name, str):
        raise SpecError(f"{origin} [sweep].name: expected a string")
    metrics = sweep.get("metrics", list(DEFAULT_METRICS))
    if not isinstance(metrics, list) or not metrics:
        raise SpecError(f"{origin} [sweep].metrics: expected a non-empty list of outcome names")
    for m in metrics:
        if m not in OUTCOMES:
            raise SpecError(f"{origin} [sweep].metrics: unknown outcome {m!r} (known: {', '.join(OUTCOMES)})")
    rank_by = sweep.get("rank_by", "decel_mps2")
    if rank_by not in OUTCOMES or rank_by in ("stopped", "robust_held"):
        raise SpecError(f"{origin} [sweep].rank_by: {rank_by!r} is not a numeric outcome")

    fixed_in, vary_in = data.get("fixed", {}), data.get("vary", {})
    for sec, tab in (("fixed", fixed_in), ("vary", vary_in)):
        if not isinstance(tab, dict):
            raise SpecError(f"{origin}: [{sec}] must be a table")
    both = sorted(set(fixed_in) & set(vary_in))
    if both:
        raise SpecError(f"{origin}: '{both[0]}' is both fixed and varied")
    fixed = {n: _parse_fixed(n, e, f"{origin} [fixed].{n}") for n, e in fixed_in.items()}
    grids: dict[str, tuple[float | str, ...]] = {}
    dists: dict[str, Distribution] = {}
    for n, e in vary_in.items():
        v = _parse_vary(n, e, f"{origin} [vary].{n}")
        if isinstance(v, Distribution):
            dists[n] = v
        else:
            grids[n] = v
    # every parameter not named keeps its default
    for n, p in PARAMETERS.items():
        if n not in fixed and n not in grids and n not in dists:
            fixed[n] = p.default

    surfaces: dict[str, Surface] = {}
    names = [fixed["surface"]] if "surface" in fixed else list(grids["surface"])
    for s in names:
        surfaces[str(s)] = _load_surface(str(s), origin, base_dir)
    spec = SweepSpec(name=name, stops=stops, seed=seed, chunk=chunk, metrics=tuple(metrics), rank_by=rank_by,
                     worst=worst, fixed=fixed, grids=grids, dists=dists, surfaces=surfaces, source=origin)
    for case in spec.cases():
        vals = dict(case.values)
        if vals["cg_to_front_axle"] >= _WHEELBASE_M:  # type: ignore[operator]
            raise SpecError(f"{origin}: cg_to_front_axle must be below the wheelbase {_WHEELBASE_M} m")
    return spec


def _load_surface(name: str, origin: str, base_dir: Path | None) -> Surface:
    where = f"{origin} surface '{name}'"
    path = name
    if name.endswith(".toml") and base_dir is not None and not Path(name).is_absolute():
        path = str(base_dir / name)
    if not name.endswith(".toml") and name not in builtin_surfaces():
        known = ", ".join(sorted(builtin_surfaces()))
        raise SpecError(f"{where}: unknown road (built-in: {known}; or a .toml file)")
    try:
        surf = get_surface(path)
    except (OSError, SurfaceError, tomllib.TOMLDecodeError) as exc:
        raise SpecError(f"{where}: {exc}") from None
    if not isinstance(surf.curve, Burckhardt):
        raise SpecError(f"{where}: the batch plant simulates Burckhardt curves only, this one is "
                        f"{type(surf.curve).__name__}")
    return surf


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a spec file; :class:`SpecError` (one line) on anything wrong."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecError(f"{p}: cannot read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise SpecError(f"{p}: not a UTF-8 text file") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{p}: not valid TOML ({exc})") from None
    return parse_spec(data, origin=str(p), base_dir=p.parent)

