"""The schema of every file the plant reads: road surfaces, scenarios and fault specs (pydantic v2).

One place states each key's type, unit and allowed range; the loaders (:mod:`plant_sim.tyre`,
:mod:`plant_sim.scenario`, :mod:`plant_sim.faults`) and the command-line options that set the same
values all check through it, and ``docs/inputs.md`` is generated from it (``python -m
plant_sim.inputs``).  Values are taken strictly as TOML gives them: a string is never read as a number,
``nan`` is never a number, ``inf`` only where a key says so; unknown keys are refused.

A refusal is one :class:`InputError` whose message names the file, the key, the value found and what
was expected, e.g. ``s.toml: [scenario] initial_speed_mps = 'fast': expected a number (m/s) within
(0, 70]``.  Physical checks that need the whole curve (finite, non-negative friction over the slip
range, a peak the ABS can target) are done on the built :class:`~plant_sim.tyre.Surface` by
:func:`check_surface`.
"""

from __future__ import annotations

import argparse
import itertools
import math
import tomllib
import types
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, Final, Literal

import annotated_types as at
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    TypeAdapter,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic.fields import FieldInfo

from common import cli

#: Fault kinds (plant_sim.faults explains each).
FAULT_KINDS: Final = ("frame_loss", "delay", "corrupt_crc", "frozen_counter", "sensor_dropout",
                      "sensor_stuck", "sensor_jump", "sensor_noise", "amp_open", "amp_short",
                      "amp_saturation", "bus_flood", "replay", "ecu_silent")
#: The wheel order of the whole plant (FL, FR, RL, RR): ``plant_sim.plant.WHEELS`` is this tuple.
WHEEL_NAMES: Final = ("FL", "FR", "RL", "RR")
#: Highest friction coefficient accepted anywhere (racing slicks reach ~1.7; SIM_Control's SimCustomMu
#: carries at most 2.55).
MU_MAX: Final = 2.5
#: Highest initial speed the vehicle model is meant for (m/s, 252 km/h).
SPEED_MAX_MPS: Final = 70.0
#: Slip points at which a surface's curve is checked (0, 1/N, ..., 1).
CHECK_POINTS: Final = 1000


class InputError(ValueError):
    """An input file or option is invalid; ``str(exc)`` is the one-line message for the user."""


def _unit(unit: str, description: str, inf: bool = False) -> dict[str, Any]:
    return {"description": description, "json_schema_extra": {"unit": unit, "inf": inf}}


def _num(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False, hi_open: bool = False,
         unit: str = "-", doc: str = "", inf: bool = False) -> Any:
    """A float field within the given bounds (open or closed), finite unless ``inf``."""
    kw: dict[str, Any] = {}
    if lo is not None:
        kw["gt" if lo_open else "ge"] = lo
    if hi is not None:
        kw["lt" if hi_open else "le"] = hi
    return Annotated[float, Field(allow_inf_nan=inf, **kw, **_unit(unit, doc, inf))]


def _int(lo: int, hi: int, unit: str = "-", doc: str = "") -> Any:
    return Annotated[int, Field(ge=lo, le=hi, **_unit(unit, doc))]


class _Strict(BaseModel):
    # defer_build: a validator is built on its first use (programs start faster)
    model_config = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False, frozen=True, defer_build=True)


# ----------------------------------------------------------------------------------------- surfaces
class SurfaceCommon(_Strict):
    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$",
                               description="surface name (also in output file names)",
                               json_schema_extra={"unit": "", "expect": "a name of letters, digits, _ . -"})]
    description: Annotated[str, Field(**_unit("", "free text"))] = ""
    source: Annotated[str, Field(**_unit("", "where the numbers come from (free text)"))] = ""
    slip_peak: _num(0.0, 1.0, lo_open=True, hi_open=True,
                    doc="slip of maximum friction = the ABS target slip (default: the curve's argmax)"
                    ) | None = None


class BurckhardtSurface(SurfaceCommon):
    """``mu = c1*(1 - exp(-c2*slip)) - c3*slip``; give either c1, c2, c3 or slip_peak, mu_peak, mu_lock."""

    model: Literal["burckhardt"] = "burckhardt"
    c1: _num(0.0, 3.0, lo_open=True, doc="Burckhardt c1") | None = None
    c2: _num(0.0, 1000.0, lo_open=True, doc="Burckhardt c2") | None = None
    c3: _num(0.0, 3.0, doc="Burckhardt c3") | None = None
    mu_peak: _num(0.0, MU_MAX, lo_open=True, doc="friction at slip_peak (with slip_peak, mu_lock)"
                  ) | None = None
    mu_lock: _num(0.0, MU_MAX, lo_open=True, doc="friction of a locked wheel, slip 1 (below mu_peak)"
                  ) | None = None

    @model_validator(mode="after")
    def _one_form(self) -> BurckhardtSurface:
        coeffs = [k for k in ("c1", "c2", "c3") if getattr(self, k) is not None]
        levels = [k for k in ("mu_peak", "mu_lock") if getattr(self, k) is not None]
        if coeffs and levels:
            raise ValueError(f"give either c1, c2, c3 or slip_peak, mu_peak, mu_lock, not both "
                             f"(found {', '.join(coeffs + levels)})")
        need = ("c1", "c2", "c3") if coeffs else ("slip_peak", "mu_peak", "mu_lock")
        missing = [k for k in need if getattr(self, k) is None]
        if missing:
            raise ValueError(f"model 'burckhardt' needs key '{missing[0]}' "
                             f"(give c1, c2, c3 or slip_peak, mu_peak, mu_lock)")
        return self


class MagicFormulaSurface(SurfaceCommon):
    """Pacejka ``mu = D*sin(C*atan(B*s - E*(B*s - atan(B*s))))``."""

    model: Literal["magic_formula"]
    B: _num(0.0, 100.0, lo_open=True, doc="stiffness factor")
    C: _num(0.0, 3.0, lo_open=True, doc="shape factor")
    D: _num(0.0, MU_MAX, lo_open=True, doc="peak factor (about the peak friction)")
    E: _num(-10.0, 1.0, doc="curvature factor") = 0.0


class TableSurface(SurfaceCommon):
    """Piecewise-linear mu(slip) through measured points."""

    model: Literal["table"]
    slip: Annotated[list[_num(0.0, 1.0)], Field(min_length=2, max_length=10_000,
                                                **_unit("-", "slip points, strictly increasing from 0 to 1"))]
    mu: Annotated[list[_num(0.0, MU_MAX)], Field(min_length=2, max_length=10_000,
                                                 **_unit("-", "friction at each slip point"))]

    @field_validator("slip")
    @classmethod
    def _increasing(cls, v: list[float]) -> list[float]:
        for i, (a, b) in enumerate(itertools.pairwise(v)):
            if not b > a:
                raise ValueError(f"slip values must be strictly increasing (slip[{i}] = {a:g}, "
                                 f"slip[{i + 1}] = {b:g})")
        if v[0] > 0.0 or v[-1] < 1.0:
            raise ValueError(f"slip values must cover [0, 1] (they span [{v[0]:g}, {v[-1]:g}])")
        return v

    @model_validator(mode="after")
    def _same_length(self) -> TableSurface:
        if len(self.slip) != len(self.mu):
            raise ValueError(f"'slip' and 'mu' must be equally long ({len(self.slip)} and {len(self.mu)})")
        return self


SURFACE_MODELS: Final[dict[str, type[SurfaceCommon]]] = {
    "burckhardt": BurckhardtSurface, "magic_formula": MagicFormulaSurface, "table": TableSurface}


# ----------------------------------------------------------------------------------------- faults
#: Per fault kind, the range of ``value``: (low, high, low excluded, unit, whole numbers only).
VALUE_RANGES: Final[dict[str, tuple[float, float, bool, str, bool]]] = {
    "delay": (0.0, 10.0, False, "s", False),
    "replay": (0.0, 10.0, True, "s", False),
    "sensor_noise": (0.0, 1.0e7, False, "rad/s or Pa; a standard deviation", False),
    "amp_saturation": (0.0, 400.0, False, "V", False),
    "bus_flood": (0.0, 1000.0, False, "frames per period", True),
}


#: Per fault kind, the keys it uses besides ``kind``, ``start_s`` and ``end_s``; giving any other key is
#: refused (it would have no effect).
FAULT_KEYS_USED: Final[dict[str, tuple[str, ...]]] = {
    "frame_loss": ("message", "rate"),
    "delay": ("message", "value", "jitter_s"),
    "corrupt_crc": ("message", "rate"),
    "frozen_counter": ("message",),
    "sensor_dropout": ("wheel", "signal"),
    "sensor_stuck": ("wheel", "signal"),
    "sensor_jump": ("wheel", "signal", "value"),
    "sensor_noise": ("wheel", "signal", "value"),
    "amp_open": ("wheel",),
    "amp_short": ("wheel",),
    "amp_saturation": ("wheel", "value"),
    "bus_flood": ("value", "flood_id"),
    "replay": ("message", "value"),
    "ecu_silent": (),
}


def value_range_text(kind: str) -> str:
    """'a time in s within [0, 10]'-style text for ``value`` of fault ``kind``."""
    lo, hi, lo_open, unit, whole = VALUE_RANGES[kind]
    what = "a whole number" if whole else "a number"
    return f"{what} ({unit}) within {'(' if lo_open else '['}{lo:g}, {hi:g}]"


class FaultModel(_Strict):
    """One injected fault (``[[faults]]`` table or ``--fault KIND[,key=value]...``)."""

    kind: Annotated[Literal[FAULT_KINDS], Field(**_unit("", "what goes wrong (docs/reliability.md)"))]  # type: ignore[valid-type]
    start_s: _num(0.0, unit="s", doc="plant time the fault begins") = 0.0
    end_s: _num(0.0, lo_open=True, inf=True, unit="s", doc="plant time it ends (after start_s; inf = never)"
                ) = math.inf
    message: Annotated[str, Field(**_unit("", "DBC message name the frame faults apply to ('' = every "
                                              "plant frame)"))] = ""
    wheel: _int(0, 3, doc="wheel or amplifier channel: 0..3 or FL, FR, RL, RR") = 0
    signal: Annotated[Literal["wheel_speed", "pressure"], Field(**_unit("", "sensor faults: which sensor"))
                      ] = "wheel_speed"
    rate: _num(0.0, 1.0, doc="probability per frame (frame_loss, corrupt_crc)") = 1.0
    value: _num(-1.0e7, 1.0e7, unit="s|rad/s|Pa|V|frames",
                doc="delay/replay: s (0..10); sensor_jump: rad/s or Pa; sensor_noise: std dev >= 0; "
                    "amp_saturation: V >= 0; bus_flood: whole frames per period 0..1000") = 0.0
    jitter_s: _num(0.0, 10.0, unit="s", doc="delay: extra uniform jitter 0..jitter_s") = 0.0
    flood_id: _int(0, 0x7FF, doc="bus_flood: 11-bit CAN ID of the flood frames") = 0x001

    @field_validator("wheel", mode="before")
    @classmethod
    def _wheel_name(cls, v: Any) -> Any:
        if isinstance(v, str) and v.upper() in WHEEL_NAMES:
            return WHEEL_NAMES.index(v.upper())
        return v

    @field_validator("message")
    @classmethod
    def _in_dbc(cls, v: str) -> str:
        if v:
            from dbc import load_database

            names = [m.name for m in load_database().messages]
            if v not in names:
                raise ValueError(f"message '{v}' is not in the DBC (known: {', '.join(names)})")
        return v

    @model_validator(mode="after")
    def _kind_ranges(self) -> FaultModel:
        if not self.end_s > self.start_s:
            raise ValueError(f"the fault window needs start_s < end_s (start_s = {self.start_s:g}, "
                             f"end_s = {self.end_s:g})")
        k, v = self.kind, self.value
        unused = sorted(self.model_fields_set - {"kind", "start_s", "end_s", *FAULT_KEYS_USED[k]})
        if unused:
            uses = ", ".join(("start_s", "end_s", *FAULT_KEYS_USED[k]))
            raise ValueError(f"{k} faults do not use key '{unused[0]}' (it would have no effect; they use: "
                             f"{uses})")
        if k in VALUE_RANGES:
            lo, hi, lo_open, _, whole = VALUE_RANGES[k]
            if not ((v > lo if lo_open else v >= lo) and v <= hi and (not whole or v == int(v))):
                raise ValueError(f"{k} value = {v!r}: expected {value_range_text(k)}")
        return self


# ----------------------------------------------------------------------------------------- scenarios
class ScenarioModel(_Strict):
    """One braking run (``[scenario]`` table, or the same keys at the top level of the file)."""

    road: Annotated[str, Field(min_length=1, **_unit(
        "", "built-in surface name or a surface .toml file (relative to the scenario file); or segments "
            "along the road, SURFACE,SURFACE@START_M,... (m from the front axle at brake onset), and "
            "LEFT|RIGHT for different sides (plant_sim.road)"))] = "dry_asphalt"
    initial_speed_mps: _num(0.0, SPEED_MAX_MPS, lo_open=True, unit="m/s", doc="vehicle speed at t = 0") = 20.0
    controller: Annotated[bool, Field(**_unit("", "false: the plant ignores the ECU (no-ABS baseline)"))
                          ] = True
    sensing: Annotated[Literal["ideal", "realistic"], Field(**_unit(
        "", "ideal: exact sensors and SIM_Truth* frames; realistic: noise and quantisation"))] = "ideal"
    seed: _int(0, 2**32 - 1, doc="sensor-noise and fault seed") = 0
    period_s: _num(1.0e-4, 0.02, unit="s", doc="control period") = 1.0e-3
    master_pressure_bar: _num(0.0, 400.0, lo_open=True, unit="bar", doc="driver's master-cylinder pressure"
                              ) = 160.0
    onset_s: _num(0.0, 10.0, unit="s", doc="time the driver starts braking") = 0.0
    rise_time_s: _num(0.0, 10.0, unit="s", doc="master-pressure ramp from 0 to master_pressure_bar") = 0.0


# ----------------------------------------------------------------------------------------- messages
def constraints(info: FieldInfo) -> tuple[Any, Any, bool, bool]:
    """``(low, high, low excluded, high excluded)`` of a field's bounds (None where unbounded)."""
    lo = hi = None
    lo_open = hi_open = False
    for m in info.metadata:
        if isinstance(m, at.Gt):
            lo, lo_open = m.gt, True
        elif isinstance(m, at.Ge):
            lo = m.ge
        elif isinstance(m, at.Lt):
            hi, hi_open = m.lt, True
        elif isinstance(m, at.Le):
            hi = m.le
    return lo, hi, lo_open, hi_open


def _strip_optional(tp: Any) -> Any:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return tp


def annotated_info(tp: Any) -> tuple[Any, FieldInfo | None]:
    """The base type and the FieldInfo of an ``Annotated[T, Field(...)]`` (else None)."""
    tp = _strip_optional(tp)
    if typing.get_origin(tp) is Annotated:
        base, *meta = typing.get_args(tp)
        infos = [m for m in meta if isinstance(m, FieldInfo)]
        return base, FieldInfo.merge_field_infos(*infos) if infos else None
    return tp, None


def range_text(info: FieldInfo) -> str:
    """``(0, 70]``, ``>= 0``, or '' for an unbounded field (:func:`common.cli.range_text`)."""
    return cli.range_text(*constraints(info))


def type_text(tp: Any, info: FieldInfo | None) -> str:
    """Readable type: 'number', 'integer', 'boolean', 'string', "one of 'a', 'b'", 'list of ...'."""
    tp = _strip_optional(tp)
    if typing.get_origin(tp) is Annotated:
        tp, info2 = annotated_info(tp)
        info = info2 or info
    origin = typing.get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(tp))
    if origin is list:
        (item,) = typing.get_args(tp)
        base, item_info = annotated_info(item)
        inner = type_text(base, item_info)
        rng = range_text(item_info) if item_info else ""
        return f"list of {inner}s" + (f" within {rng}" if rng else "")
    names = {float: "number", int: "integer", bool: "boolean", str: "string"}
    return names.get(tp, getattr(tp, "__name__", "?"))


def extra_of(info: FieldInfo) -> dict[str, Any]:
    """The project's own annotations of a field: ``unit``, ``inf`` (allowed), ``expect`` (message text)."""
    extra = info.json_schema_extra
    return extra if isinstance(extra, dict) else {}


def unit_of(info: FieldInfo) -> str:
    """The unit of a field ('-' for a dimensionless number, '' for text)."""
    return str(extra_of(info).get("unit", ""))


def leaf(model: type[BaseModel], key: str) -> tuple[Any, FieldInfo]:
    """The value type and the constraints of ``model.key`` (an optional field unwrapped)."""
    info = model.model_fields[key]
    base, inner = annotated_info(info.annotation)
    if inner is not None and not info.metadata:
        return base, inner
    return _strip_optional(info.annotation), info


def describe(tp: Any, info: FieldInfo) -> str:
    """What a value must be, e.g. 'a finite number (m/s) within (0, 70]'."""
    if "expect" in extra_of(info):
        return str(extra_of(info)["expect"])
    kind = type_text(tp, info)
    rng = range_text(info) if kind in ("number", "integer") else ""
    unit = unit_of(info)
    if kind == "number":
        text = "a number" if extra_of(info).get("inf") else "a finite number"
    elif kind in ("integer", "boolean", "string"):
        text = f"{'an' if kind == 'integer' else 'a'} {kind}"
    else:
        text = kind
    if unit and unit != "-":
        text += f" ({unit})"
    if rng:
        text += f" within {rng}" if rng[0] in "[(" else f" {rng}"
    if kind == "number" and extra_of(info).get("inf"):
        text += ", inf allowed"
    return text


def expected(model: type[BaseModel], key: str, item: bool = False) -> str:
    """What a value of ``model.key`` (``item``: one element of that list) must be."""
    tp, info = leaf(model, key)
    if item and typing.get_origin(tp) is list:
        base, item_info = annotated_info(typing.get_args(tp)[0])
        return describe(base, item_info or FieldInfo())
    return describe(tp, info)


def _fmt_value(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _message(exc: ValidationError, model: type[BaseModel], where: str) -> str:
    """One line for the first error of ``exc`` (and how many more there are)."""
    errors = exc.errors(include_url=False)
    e = errors[0]
    loc = [x for x in e["loc"] if x not in SURFACE_MODELS]
    key = str(loc[0]) if loc else ""
    sub = "".join(f"[{x}]" for x in loc[1:])
    kind = e["type"]
    if kind == "missing":
        text = f"missing key '{key}' ({expected(model, key)})"
    elif kind == "extra_forbidden":
        known = ", ".join(model.model_fields)
        text = f"unknown key '{key}' (known: {known})"
    elif kind == "value_error" or not key:
        text = str(e["msg"]).removeprefix("Value error, ")
    elif key in model.model_fields:
        text = f"{key}{sub} = {_fmt_value(e['input'])}: expected {expected(model, key, item=bool(sub))}"
    else:
        text = f"{key}: {e['msg']}"
    more = f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})" if len(errors) > 1 else ""
    return f"{where}: {text}{more}" if where else f"{text}{more}"


def validate(model: type[BaseModel], data: Any, where: str) -> Any:
    """``model`` instance from ``data``; :class:`InputError` naming ``where`` and the key otherwise."""
    if not isinstance(data, dict):
        raise InputError(f"{where or 'input'}: expected a table of keys, got {_fmt_value(data)}")
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise InputError(_message(exc, model, where)) from None


def option(model: type[BaseModel], key: str) -> Callable[[str], Any]:
    """An argparse ``type=`` for a command-line flag that sets ``model.key`` (same rules as the file).

    The returned function carries ``arg_kind`` = 'number' and the bounds (see :func:`common.cli.number`)
    for numeric keys, so the bad-input tests cover the flag.
    """
    tp, info = leaf(model, key)
    what = describe(tp, info)
    adapter: TypeAdapter[Any] = TypeAdapter(Annotated[tp, info])

    def convert(text: str) -> Any:
        try:
            if tp is float:
                raw: Any = float(text)
            elif tp is int:
                try:
                    raw = int(text, 10)
                except ValueError:
                    raw = int(text, 0)
            else:
                raw = text
            return adapter.validate_python(raw, strict=True)
        except (ValueError, ValidationError):
            raise argparse.ArgumentTypeError(f"'{text}': expected {what}") from None

    lo, hi, lo_open, hi_open = constraints(info)
    if tp in (float, int):
        attrs = {"arg_kind": "number", "lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open,
                 "integer": tp is int, "inf": bool(extra_of(info).get("inf"))}
        for k, v in attrs.items():
            setattr(convert, k, v)
    convert.__name__ = key
    return convert


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """Parsed TOML of ``path``; :class:`InputError` (``what`` names the kind of file) if it cannot be read."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise InputError(f"{what} file not found: {p}") from None
    except IsADirectoryError:
        raise InputError(f"{what} file {p}: is a folder") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"cannot read {what} file {p}: {exc}") from None


# ----------------------------------------------------------------------------------------- loaders
def surface_spec(data: dict[str, Any], origin: str) -> tuple[SurfaceCommon, dict[str, object]]:
    """The validated surface table and its ``x_*`` extension keys (kept, not checked)."""
    if not isinstance(data, dict):
        raise InputError(f"{origin}: expected a table of keys")
    model = data.get("model", "burckhardt")
    cls = SURFACE_MODELS.get(model) if isinstance(model, str) else None
    if cls is None:
        raise InputError(f"{origin}: model = {_fmt_value(model)}: unknown model "
                         f"(expected one of {', '.join(SURFACE_MODELS)})")
    extra = {k: v for k, v in data.items() if k.startswith("x_")}
    core = {k: v for k, v in data.items() if not k.startswith("x_")}
    return validate(cls, core, origin), extra


def scenario_tables(data: dict[str, Any], origin: str) -> tuple[dict[str, Any], list[Any]]:
    """The scenario keys and the ``[[faults]]`` tables of a scenario file, in either layout.

    Layouts: the keys at the top level with ``[[faults]]``, or a ``[scenario]`` table with ``[[faults]]``
    (top level) or ``[[scenario.faults]]``.  Faults given in both places, or any other top-level key
    next to ``[scenario]``, are refused: nothing in the file is dropped silently.
    """
    if "scenario" in data:
        sc = data["scenario"]
        if not isinstance(sc, dict):
            raise InputError(f"{origin}: 'scenario' must be a table ([scenario])")
        others = sorted(set(data) - {"scenario", "faults"})
        if others:
            known = ", ".join(ScenarioModel.model_fields)
            raise InputError(f"{origin}: unknown top-level key '{others[0]}' next to [scenario] "
                             f"(put scenario keys inside [scenario]; known: {known})")
        sc = dict(sc)
        if "faults" in sc and "faults" in data:
            raise InputError(f"{origin}: faults given twice ([[faults]] and [[scenario.faults]]): use one")
        faults = sc.pop("faults", data.get("faults", []))
    else:
        sc = dict(data)
        faults = sc.pop("faults", [])
    if not isinstance(faults, list):
        raise InputError(f"{origin}: 'faults' must be an array of tables ([[faults]])")
    return sc, faults


def fault_where(origin: str, index: int) -> str:
    return f"{origin}: [[faults]] #{index + 1}"
