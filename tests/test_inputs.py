"""plant_sim.inputs: the schema of every input file, its one-line messages, docs/inputs.md made from it."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from plant_sim import inputs
from plant_sim.faults import FaultSpec, fault_from_dict, parse_fault
from plant_sim.gen_inputs_doc import DOC_PATH, render
from plant_sim.runtime import Scenario, ScenarioError, load_scenario
from plant_sim.tyre import SurfaceError, get_surface, surface_from_dict


def test_docs_inputs_md_is_current() -> None:
    assert DOC_PATH.read_text(encoding="utf-8") == render(), (
        "docs/inputs.md is stale: run python -m plant_sim.gen_inputs_doc")


def test_docs_list_every_key_of_every_format() -> None:
    text = render()
    models = [inputs.ScenarioModel, inputs.FaultModel, *inputs.SURFACE_MODELS.values()]
    for model in models:
        for key in model.model_fields:
            assert f"| `{key}` |" in text, (model.__name__, key)
    assert "| `initial_speed_mps` | finite number | m/s | (0, 70] | `20.0` |" in text


@pytest.mark.parametrize(("data", "message"), [
    ({"initial_speed_mps": "fast"},
     "initial_speed_mps = 'fast': expected a finite number (m/s) within (0, 70]"),
    ({"initial_speed_mps": math.inf}, "initial_speed_mps = inf: expected a finite number"),
    ({"controller": 1}, "controller = 1: expected a boolean"),
    ({"seed": 1.5}, "seed = 1.5: expected an integer within [0, 4294967295]"),
    ({"period_s": 0.5}, "period_s = 0.5: expected a finite number (s) within [0.0001, 0.02]"),
    ({"onset_s": -1.0}, "onset_s = -1.0: expected a finite number (s) within [0, 10]"),
    ({"speed": 3}, "unknown key 'speed' (known: road, initial_speed_mps"),
])
def test_scenario_messages_name_the_key_the_value_and_what_is_expected(data: dict, message: str) -> None:
    with pytest.raises(inputs.InputError) as exc:
        inputs.validate(inputs.ScenarioModel, data, "run.toml: [scenario]")
    assert str(exc.value).startswith(f"run.toml: [scenario]: {message}"), str(exc.value)


def test_more_than_one_problem_is_counted() -> None:
    with pytest.raises(inputs.InputError, match=r"\(and 2 more problems\)$"):
        inputs.validate(inputs.ScenarioModel, {"seed": -1, "onset_s": -1.0, "sensing": "x"}, "f")


def test_scenario_validate_uses_the_schema() -> None:
    Scenario(initial_speed_mps=10).validate()  # an int is a number
    with pytest.raises(ScenarioError, match="initial_speed_mps = nan"):
        Scenario(initial_speed_mps=math.nan).validate()
    with pytest.raises(ScenarioError, match="controller = 'yes': expected a boolean"):
        Scenario(controller="yes").validate()  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match=r"scenario: \[\[faults\]\] #1: jitter_s = -1.0"):
        Scenario(faults=(FaultSpec("delay", jitter_s=-1.0),)).validate()


def test_fault_tables_and_specs_share_one_rule_set() -> None:
    assert fault_from_dict({"kind": "sensor_stuck", "wheel": "rl"}) == FaultSpec("sensor_stuck", wheel=2)
    for table, spec, message in [
        ({"kind": "delay", "value": -0.1}, "delay,value=-0.1", "delay value = -0.1: expected a number (s)"),
        ({"kind": "bus_flood", "value": 2.5}, "bus_flood,value=2.5",
         "bus_flood value = 2.5: expected a whole"),
        ({"kind": "sensor_noise", "value": -1.0}, "sensor_noise,value=-1", "sensor_noise value = -1.0"),
        ({"kind": "replay", "value": 0.0}, "replay,value=0", "replay value = 0.0: expected a number (s) "
                                                              "within (0, 10]"),
        ({"kind": "bus_flood", "value": math.inf}, "bus_flood,value=inf", "value = inf: expected a finite"),
    ]:
        with pytest.raises(inputs.InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
            fault_from_dict(table, "f.toml: [[faults]] #1")
        with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
            parse_fault(spec)
    with pytest.raises(inputs.InputError, match="missing key 'kind'"):
        fault_from_dict({"start_s": 1.0}, "f")
    with pytest.raises(inputs.InputError, match="unknown key 'whell'"):
        fault_from_dict({"kind": "amp_open", "whell": 1}, "f")


@pytest.mark.parametrize(("data", "message"), [
    ({"name": "x", "model": "table", "slip": [0.0, 0.6, 0.5, 1.0], "mu": [0, 1, 1, 1]},
     "slip values must be strictly increasing (slip[1] = 0.6, slip[2] = 0.5)"),
    ({"name": "x", "model": "table", "slip": [0.0, 0.5, 1.0], "mu": [0.0, -0.1, 0.5]},
     "mu[1] = -0.1: expected a finite number within [0, 2.5]"),
    ({"name": "x", "c1": 1.0, "c2": 20.0, "c3": 0.0}, "the friction peak is at slip"),
    ({"name": "x", "c1": 0.5, "c2": 20.0, "c3": 2.0}, "is negative: the tyre would push the car forward"),
    ({"name": "x", "model": "magic_formula", "B": 9.0, "C": 1.5}, "missing key 'D'"),
    ({"name": "x", "model": "burckhardt", "slip_peak": 0.2, "mu_peak": 0.8, "mu_lock": 0.6, "colour": 1},
     "unknown key 'colour'"),
    ({"name": "../x", "c1": 1.0, "c2": 23.0, "c3": 0.26},
     "name = '../x': expected a name of letters, digits, _ . -"),
])
def test_surface_messages(data: dict, message: str) -> None:
    with pytest.raises(SurfaceError) as exc:
        surface_from_dict(data, "s.toml")
    assert str(exc.value).startswith("s.toml: ") and message in str(exc.value), str(exc.value)


def test_builtin_surfaces_and_x_keys_pass() -> None:
    s = surface_from_dict({"name": "x", "c1": 1.0, "c2": 23.0, "c3": 0.26, "x_measured_on": "2026-01-01"})
    assert s.extra == {"x_measured_on": "2026-01-01"}
    for road in ("dry_asphalt", "wet_asphalt", "wet_jennite"):
        get_surface(road)


def test_scenario_surface_file_is_checked_at_load(tmp_path: Path) -> None:
    (tmp_path / "s.toml").write_text('road = "mine.toml"\n')
    with pytest.raises(ScenarioError, match="surface file not found"):
        load_scenario(tmp_path / "s.toml")
    (tmp_path / "mine.toml").write_text('name = "mine"\nc1 = 1.0\nc2 = 23.0\nc3 = 0.26\n')
    assert load_scenario(tmp_path / "s.toml").road == str(tmp_path / "mine.toml")


def test_a_key_the_fault_kind_does_not_use_is_refused() -> None:
    """Nothing given is dropped silently: ``rate`` on a stuck sensor would have no effect."""
    msg = ("sensor_stuck faults do not use key 'rate' (it would have no effect; they use: start_s, end_s, "
           "wheel")
    with pytest.raises(inputs.InputError, match=msg.replace("(", r"\(").replace(")", r"\)")):
        fault_from_dict({"kind": "sensor_stuck", "rate": 0.5}, "f")
    with pytest.raises(ValueError, match="sensor_stuck faults do not use key 'rate'"):
        parse_fault("sensor_stuck,rate=1.0")  # even at its default value: it was given
    with pytest.raises(ValueError, match="ecu_silent faults do not use key 'wheel'"):
        FaultSpec("ecu_silent", wheel=2).validate()
    for kind, keys in inputs.FAULT_KEYS_USED.items():
        assert set(keys) <= set(inputs.FaultModel.model_fields), kind
