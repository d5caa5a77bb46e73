"""A braking run as the plant executes it: :class:`Scenario` and its TOML loader :func:`load_scenario`.

Keys, units and ranges: docs/inputs.md (the schema is :class:`plant_sim.inputs.ScenarioModel`, shared
with the command-line options).  Road strings are :mod:`plant_sim.road`'s; injected faults are
:mod:`plant_sim.faults`'.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from plant_sim import inputs
from plant_sim.faults import FaultSpec, fault_from_dict
from plant_sim.inputs import InputError
from plant_sim.plant import BrakeManeuver
from plant_sim.road import RoadProfile, map_surface_names, parse_road
from plant_sim.tyre import Surface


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
