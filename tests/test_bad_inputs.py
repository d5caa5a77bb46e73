"""Every program refuses bad input the same way (issue 15): exit status 2, exactly one line on stderr, no
traceback, nothing created and nothing started.

The programs are discovered, not listed: every console script of pyproject's ``[project.scripts]`` (so
scripts added later are covered) and every ``python -m bench.*`` module with a ``__main__`` block.  Each
program's parser is captured (``parse_args`` intercepted) and its options are attacked by what their
``type=`` says they take (:func:`common.cli.number`, :func:`common.cli.input_file`,
:func:`common.outputs.output_file`, :func:`common.outputs.output_dir`, schema options of
:mod:`plant_sim.inputs`, choices): wrong types, NaN/inf, out-of-range values, unwritable paths, unknown
options.  Programs that read scenario or surface TOML files also get generated bad files (wrong types,
non-finite and out-of-range values, missing and unknown keys, curves that push the car forward).

The programs run in this process (``main(argv)``, which proves the same exit status and stderr as the
console script, cheaply); a few subprocess runs prove that the installed scripts behave the same and
that no traceback reaches stderr.  The issue's own examples follow as named regression tests.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import tomllib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any
from unittest import mock

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from plant_sim import inputs

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
SCRIPTS: dict[str, str] = PYPROJECT["project"]["scripts"]
#: bench modules not driven here, with the reason (every other bench module with a __main__ is).
BENCH_EXCLUDED = {
    "monte_carlo": "being rebuilt as the abs-sweep console script (another engineer); covered through "
                   "[project.scripts] once merged",
    "atheris_decoder": "libFuzzer parses its argv (needs the optional atheris package)",
}
BENCH = sorted(p.stem for p in (ROOT / "bench").glob("*.py")
               if 'if __name__ == "__main__"' in p.read_text() and p.stem not in BENCH_EXCLUDED)
#: name -> "module:function"
ENTRIES: dict[str, str] = {**SCRIPTS, **{f"python -m bench.{b}": f"bench.{b}:main" for b in BENCH},
                           "python -m sim.logplot": "sim.logplot:main"}
SETTINGS = settings(max_examples=12, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


class _Captured(BaseException):
    """Raised instead of parsing: the parser was captured."""


class _Started(BaseException):
    """A program tried to start a process after bad input."""


def entry_main(name: str) -> Callable[[list[str]], int]:
    module, _, func = ENTRIES[name].partition(":")
    return getattr(importlib.import_module(module), func)


def capture_parser(name: str) -> argparse.ArgumentParser:
    """The parser a program's ``main`` builds (its ``parse_args`` is intercepted)."""
    captured: list[argparse.ArgumentParser] = []

    def fake(self: argparse.ArgumentParser, *_: Any, **__: Any) -> None:
        captured.append(self)
        raise _Captured

    with mock.patch.object(argparse.ArgumentParser, "parse_args", fake), contextlib.suppress(_Captured):
        entry_main(name)([])
    assert captured, f"{name}: main() did not parse its arguments"
    return captured[0]


PARSERS: dict[str, argparse.ArgumentParser] = {}


def parser_of(name: str) -> argparse.ArgumentParser:
    if name not in PARSERS:
        PARSERS[name] = capture_parser(name)
    return PARSERS[name]


def _files(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


@contextlib.contextmanager
def sandbox() -> Iterator[Path]:
    """A fresh working folder; no process may start in it."""
    old = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="abs-bad-") as d:
        os.chdir(d)
        try:
            started = _Started("a process was started")
            with mock.patch.object(subprocess.Popen, "__init__", side_effect=started):
                yield Path(d)
        finally:
            os.chdir(old)


def refuse(name: str, argv: list[str], folder: Path) -> str:
    """Run program ``name`` in-process; assert the refusal contract; returns the stderr line."""
    before = _files(folder)
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = entry_main(name)(argv)
        except SystemExit as exc:
            code = exc.code
    text = err.getvalue()
    where = f"{name} {argv}: exit {code}, stderr {text!r}"
    assert code == 2, where
    assert text.count("\n") == 1 and text.endswith("\n") and text.strip(), where
    assert "Traceback" not in text and "internal error" not in text, where
    assert _files(folder) == before, f"{where}: created {sorted(_files(folder) - before)}"
    return text.strip()


# ------------------------------------------------------------------------ bad option values, by type
def _below(lo: float, lo_open: bool, integer: bool) -> list[str]:
    out = [repr(lo)] if lo_open else []
    out.append(str(int(lo) - 1) if integer else repr(lo - max(1.0, abs(lo))))
    return out


def _above(hi: float, hi_open: bool, integer: bool) -> list[str]:
    out = [repr(hi)] if hi_open else []
    out.append(str(int(hi) + 1) if integer else repr(hi + max(1.0, abs(hi))))
    return out


def bad_values(action: argparse.Action, folder: Path) -> list[str]:
    """Values that ``action`` must refuse, from what its ``type=`` / ``choices`` declare."""
    t = action.type
    kind = getattr(t, "arg_kind", None)
    vals: list[str] = []
    if action.choices is not None:
        vals += ["psychic", "", "AUTO " * 3]
    if kind == "number":
        vals += ["fast", "", "1,5", "nan", "NaN"]
        if not t.inf:  # type: ignore[union-attr]
            vals += ["inf", "-inf", "1e999"]
        if t.integer:  # type: ignore[union-attr]
            vals += ["1.5", "2e0"]
        if t.lo is not None:  # type: ignore[union-attr]
            vals += _below(t.lo, t.lo_open, t.integer)  # type: ignore[union-attr]
        if t.hi is not None:  # type: ignore[union-attr]
            vals += _above(t.hi, t.hi_open, t.integer)  # type: ignore[union-attr]
    elif kind == "output_file":
        suffix = (t.suffixes or (".out",))[0]  # type: ignore[union-attr]
        vals += [str(folder / "a_file" / f"x{suffix}"), f"/proc/piezo-abs/x{suffix}", str(folder),
                 f"/proc/x{suffix}"]
        if t.suffixes:  # type: ignore[union-attr]
            vals.append(str(folder / "x.wrong-type"))
    elif kind == "output_dir":
        vals += [str(folder / "a_file"), str(folder / "a_file" / "sub"), "/proc/piezo-abs-out"]
    elif kind == "input_file":
        vals += [str(folder / "missing.toml"), str(folder)]
    elif t is int:  # a plain argparse int (a program added later): at least the type is checked
        vals += ["fast", "", "1.5"]
    elif t is float:  # a plain float lets NaN and inf through: this makes such an option fail here
        vals += ["fast", "", "nan", "inf"]
    return vals


def attackable(name: str) -> list[tuple[str, argparse.Action]]:
    out = []
    for a in parser_of(name)._actions:
        if a.option_strings and (a.choices is not None or getattr(a.type, "arg_kind", None)
                                 or a.type in (int, float)):
            out.append((a.option_strings[-1], a))
    return out


@pytest.mark.parametrize("name", sorted(ENTRIES))
def test_every_program_uses_the_shared_conventions(name: str) -> None:
    """One-line errors need common.cli's parser; typed options make the attacks below possible."""
    from common.cli import ArgumentParser

    ap = parser_of(name)
    assert isinstance(ap, ArgumentParser), f"{name}: build its parser with common.cli.ArgumentParser"
    assert attackable(name) or name.endswith("calibrate_surfaces"), (
        f"{name}: no typed option (use common.cli.number, common.cli.input_file, common.outputs.output_file "
        "or output_dir as type=)")


@pytest.mark.parametrize("name", sorted(ENTRIES))
@SETTINGS
@given(data=st.data())
def test_bad_option_values_are_refused(name: str, data: st.DataObject) -> None:
    with sandbox() as folder:
        (folder / "a_file").write_text("not a folder\n")
        options = attackable(name)
        if not options:
            refuse(name, ["--no-such-option"], folder)
            return
        flag, action = data.draw(st.sampled_from(options), label="option")
        value = data.draw(st.sampled_from(bad_values(action, folder)), label="value")
        line = refuse(name, [f"{flag}={value}"], folder)
        assert flag in line or "error" in line


@pytest.mark.parametrize("name", sorted(ENTRIES))
def test_unknown_option_and_missing_value(name: str) -> None:
    with sandbox() as folder:
        line = refuse(name, ["--no-such-option"], folder)
        assert "unrecognized arguments: --no-such-option" in line or "arguments are required" in line
        for flag, action in attackable(name):
            if action.nargs is None:
                refuse(name, [flag], folder)  # expected one argument


# ------------------------------------------------------------------------ bad TOML files
def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def toml_text(top: dict[str, Any], table: str | None = None, faults: list[dict[str, Any]] = ()) -> str:
    lines = [f"[{table}]"] if table else []
    lines += [f"{k} = {toml_value(v)}" for k, v in top.items()]
    for f in faults:
        lines.append("[[faults]]")
        lines += [f"{k} = {toml_value(v)}" for k, v in f.items()]
    return "\n".join(lines) + "\n"


def wrong_type(value: Any) -> st.SearchStrategy[Any]:
    if isinstance(value, bool):
        return st.sampled_from(["yes", 1, 0.5, [True]])
    if isinstance(value, int | float):
        return st.sampled_from(["fast", "", True, [1.0], {"x": 1}])
    if isinstance(value, str):
        return st.sampled_from([1, 2.5, True, ["dry_asphalt"]])
    return st.just("not a list")


def out_of_range(model: type, key: str) -> list[Any]:
    """Values outside ``model.key``'s declared range (or non-finite), [] if it has none."""
    tp, info = inputs.leaf(model, key)
    if tp not in (float, int):
        return []
    lo, hi, lo_open, hi_open = inputs.constraints(info)
    vals: list[Any] = []
    if tp is float:
        vals += [math.nan] + ([] if inputs.extra_of(info).get("inf") else [math.inf, -math.inf])
    if lo is not None:
        vals += ([tp(lo)] if lo_open else []) + [tp(lo) - (1 if tp is int else max(1.0, abs(lo)))]
    if hi is not None:
        vals += ([tp(hi)] if hi_open else []) + [tp(hi) + (1 if tp is int else max(1.0, abs(hi)))]
    return vals


GOOD_SCENARIO = {"road": "dry_asphalt", "initial_speed_mps": 10.0, "controller": True, "sensing": "ideal",
                 "seed": 0, "period_s": 0.001, "master_pressure_bar": 160.0, "onset_s": 0.0,
                 "rise_time_s": 0.0}
GOOD_FAULT = {"kind": "sensor_stuck", "start_s": 0.5, "end_s": 1.0, "wheel": 2, "signal": "wheel_speed"}
GOOD_FAULTS = [
    GOOD_FAULT,
    {"kind": "delay", "start_s": 0.1, "message": "VEH_Sensors", "value": 0.003, "jitter_s": 0.001},
    {"kind": "frame_loss", "message": "WSS_WhlSpdFront", "rate": 0.5},
    {"kind": "sensor_noise", "wheel": "FR", "signal": "pressure", "value": 2.0e4},
    {"kind": "bus_flood", "value": 3.0, "flood_id": 16},
]
GOOD_SURFACES = [
    {"name": "s", "model": "burckhardt", "slip_peak": 0.2, "mu_peak": 0.9, "mu_lock": 0.7},
    {"name": "s", "model": "burckhardt", "c1": 1.0, "c2": 23.0, "c3": 0.26},
    {"name": "s", "model": "magic_formula", "B": 9.0, "C": 1.5, "D": 0.95, "E": 0.0},
    {"name": "s", "model": "table", "slip": [0.0, 0.1, 0.3, 1.0], "mu": [0.0, 0.8, 0.7, 0.5]},
]
#: physically impossible curves with every key in range
BAD_PHYSICS = [
    {"name": "s", "model": "burckhardt", "c1": 0.5, "c2": 20.0, "c3": 2.0},  # mu(1) < 0: pushes forward
    {"name": "s", "model": "burckhardt", "c1": 1.0, "c2": 20.0, "c3": 0.0},  # no peak inside (0, 1)
    {"name": "s", "model": "table", "slip": [0.0, 0.5, 0.4, 1.0], "mu": [0.0, 0.8, 0.7, 0.5]},
    {"name": "s", "model": "table", "slip": [0.0, 0.5], "mu": [0.0, 0.8]},  # does not cover [0, 1]
    {"name": "s", "model": "table", "slip": [0.1, 1.0], "mu": [0.1, 0.8]},  # does not start at 0
    {"name": "s", "model": "table", "slip": [0.0, 0.2, 1.0], "mu": [0.0, 0.8]},  # lengths differ
    {"name": "s", "model": "table", "slip": [0.0, 0.2, 1.0], "mu": [0.0, 0.8, 0.0]},  # locked wheel: mu 0
    {"name": "s", "model": "burckhardt", "slip_peak": 0.2, "mu_peak": 0.5, "mu_lock": 0.6},
    {"name": "s", "model": "magic_formula", "B": 9.0, "C": 3.0, "D": 0.95},  # negative at high slip
    {"name": "s", "model": "burckhardt", "c1": 1.0, "c2": 23.0, "c3": 0.26, "mu_peak": 1.0},  # two forms
    {"name": "s", "model": "spline"},
    {"model": "burckhardt", "slip_peak": 0.2, "mu_peak": 0.9, "mu_lock": 0.7},  # no name
]


#: faults with every key in range that are still wrong
BAD_FAULTS = [
    {"kind": "sensor_stuck", "start_s": 1.0, "end_s": 0.5},  # window ends before it starts
    {"kind": "sensor_stuck", "rate": 0.5},  # a key the kind does not use
    {"kind": "ecu_silent", "wheel": 1},
    {"kind": "delay", "value": 20.0},  # beyond the kind's range
    {"kind": "bus_flood", "value": 2.5},  # not a whole number of frames
    {"kind": "frame_loss", "message": "NO_SUCH_MESSAGE"},
    {"kind": "sensor_stuck", "wheel": "XL"},
]


@st.composite
def bad_mapping(draw: st.DrawFn, good: dict[str, Any], model: type) -> dict[str, Any]:
    """``good`` with one thing wrong: a type, a non-finite or out-of-range value, a missing required key or
    an unknown key."""
    d = dict(good)
    keys = [k for k in d if k != "model"]
    how = draw(st.sampled_from(["type", "range", "unknown", "missing"]))
    required = [k for k in keys if model.model_fields[k].is_required()] if how == "missing" else []
    ranged = [k for k in keys if out_of_range(model, k)]
    if how == "missing" and required:
        del d[draw(st.sampled_from(required))]
    elif how == "range" and ranged:
        k = draw(st.sampled_from(ranged))
        d[k] = draw(st.sampled_from(out_of_range(model, k)))
    elif how == "unknown":
        name = draw(st.from_regex(r"[a-z][a-z_]{0,12}", fullmatch=True).filter(
            lambda s: s not in model.model_fields and s != "faults" and not s.startswith("x_")))
        d[name] = 1.0
    else:
        k = draw(st.sampled_from(keys))
        d[k] = draw(wrong_type(d[k]))
    return d


def _options_with(name: str, dest: str) -> bool:
    return any(a.dest == dest and a.choices is None for a in parser_of(name)._actions)


SCENARIO_PROGRAMS = [n for n in sorted(ENTRIES) if _options_with(n, "scenario")]
ROAD_PROGRAMS = [n for n in sorted(ENTRIES) if _options_with(n, "road")]


def _base_args(name: str) -> list[str]:
    return ["-i", "virtual"] if any(a.dest == "interface" for a in parser_of(name)._actions) else []


@pytest.mark.parametrize("name", SCENARIO_PROGRAMS)
@SETTINGS
@given(data=st.data())
def test_bad_scenario_files_are_refused(name: str, data: st.DataObject) -> None:
    where = data.draw(st.sampled_from(["scenario", "fault"]), label="where")
    table = data.draw(st.sampled_from([None, "scenario"]), label="layout")
    if where == "scenario":
        text = toml_text(data.draw(bad_mapping(GOOD_SCENARIO, inputs.ScenarioModel)), table, [GOOD_FAULT])
    else:
        good_fault = data.draw(st.sampled_from(GOOD_FAULTS), label="fault")
        bad_fault = data.draw(st.one_of(bad_mapping(good_fault, inputs.FaultModel),
                                        st.sampled_from(BAD_FAULTS)), label="bad fault")
        text = toml_text(GOOD_SCENARIO, table, [GOOD_FAULT, bad_fault])
    with sandbox() as folder:
        f = folder / "bad_scenario.toml"
        f.write_text(text)
        line = refuse(name, [*_base_args(name), "--scenario", str(f)], folder)
        assert "bad_scenario.toml" in line, line


@pytest.mark.parametrize("name", ROAD_PROGRAMS)
@SETTINGS
@given(data=st.data())
def test_bad_surface_files_are_refused(name: str, data: st.DataObject) -> None:
    good = data.draw(st.sampled_from(GOOD_SURFACES), label="surface")
    model = inputs.SURFACE_MODELS[good["model"]]
    surface = data.draw(st.one_of(bad_mapping(good, model), st.sampled_from(BAD_PHYSICS)), label="bad")
    with sandbox() as folder:
        f = folder / "bad_surface.toml"
        f.write_text(toml_text(surface))
        line = refuse(name, [*_base_args(name), "--road", str(f)], folder)
        assert "bad_surface.toml" in line, line


def test_the_good_files_of_these_tests_are_accepted(tmp_path: Path) -> None:
    """The mutations start from valid files: a refusal above is due to the one thing made wrong."""
    from plant_sim.runtime import load_scenario
    from plant_sim.tyre import get_surface

    for i, s in enumerate(GOOD_SURFACES):
        (tmp_path / f"s{i}.toml").write_text(toml_text(s))
        get_surface(str(tmp_path / f"s{i}.toml"))
    for table in (None, "scenario"):
        (tmp_path / "sc.toml").write_text(toml_text(GOOD_SCENARIO, table, GOOD_FAULTS))
        assert len(load_scenario(tmp_path / "sc.toml").faults) == len(GOOD_FAULTS)


# ------------------------------------------------------------------------ the installed scripts
def _script(name: str) -> list[str]:
    exe = Path(sys.executable).parent / name
    if exe.exists():
        return [str(exe)]
    module, _, func = SCRIPTS[name].partition(":")
    return [sys.executable, "-c", f"import sys; from {module} import {func}; sys.exit({func}())"]


@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_console_scripts_print_one_line_without_traceback(name: str, tmp_path: Path) -> None:
    r = subprocess.run([*_script(name), "--no-such-option"], capture_output=True, text=True, timeout=120,
                       cwd=tmp_path, check=False)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert not list(tmp_path.iterdir())


def test_python_m_bench_prints_one_line_without_traceback(tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "bench.step", "--json", "/proc/piezo-abs/step.json"],
                       capture_output=True, text=True, timeout=120, cwd=ROOT, check=False)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert "argument --json" in r.stderr


# ------------------------------------------------------------------------ the issue's examples
def _run(main: Callable[[list[str]], int], argv: list[str], capsys: pytest.CaptureFixture[str]
         ) -> tuple[int, str, str]:
    try:
        code = main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_issue15_scenario_speed_given_as_text(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``[scenario] initial_speed_mps = "fast"`` was a TypeError traceback in abs-plant."""
    from plant_sim.__main__ import main

    f = tmp_path / "s.toml"
    f.write_text('[scenario]\ninitial_speed_mps = "fast"\n')
    code, _, err = _run(main, ["-i", "virtual", "--scenario", str(f)], capsys)
    assert code == 2
    assert err == (f"abs-plant: error: {f}: [scenario]: initial_speed_mps = 'fast': expected a finite number "
                   "(m/s) within (0, 70]\n")


def test_issue15_table_surface_with_text_in_slip(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A string in a table's ``slip`` was a ValueError traceback in abs-sim."""
    from sim.cli import main

    f = tmp_path / "t.toml"
    f.write_text('name = "t"\nmodel = "table"\nslip = [0.0, "a", 1.0]\nmu = [0.0, 0.8, 0.6]\n')
    code, _, err = _run(main, ["--road", str(f), "--out", str(tmp_path / "o")], capsys)
    assert (code, err) == (2, f"abs-sim: error: {f}: slip[1] = 'a': expected a finite number within [0, 1]\n")
    assert not (tmp_path / "o").exists()


def test_issue15_surface_with_nan_coefficient(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``c1 = nan`` ran and printed "stopped in nan m"."""
    from sim.cli import main

    f = tmp_path / "n.toml"
    f.write_text('name = "n"\nc1 = nan\nc2 = 20.0\nc3 = 0.2\n')
    code, out, err = _run(main, ["--road", str(f), "--out", str(tmp_path / "o")], capsys)
    assert (code, out) == (2, "")
    assert err == f"abs-sim: error: {f}: c1 = nan: expected a finite number within (0, 3]\n"


def test_issue15_tyre_that_pushes_the_car_forward(tmp_path: Path) -> None:
    """Coefficients with negative friction under braking slip were accepted."""
    from plant_sim.tyre import SurfaceError, get_surface

    f = tmp_path / "push.toml"
    f.write_text('name = "push"\nc1 = 0.5\nc2 = 20.0\nc3 = 2.0\n')
    with pytest.raises(SurfaceError, match=r"push.toml: friction mu\(0.\d+\) = -[\d.]+ is negative: the tyre "
                                           r"would push the car forward while braking"):
        get_surface(str(f))


ICE = 'name = "ice"\nslip_peak = 0.05\nmu_peak = 0.05\nmu_lock = 0.03\n'


def test_issue15_run_cut_off_says_did_not_stop(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """On ice from 45 m/s the run is cut off without stopping: printout, JSON and plots say so.

    The cut-off is lowered from 60 s to 1 s for CI time; the code path is the same.
    """
    import sim.offline
    import sim.plots
    from sim.cli import main

    monkeypatch.setattr(sim.offline, "MAX_SIM_TIME_S", 1.0)
    titles: list[str] = []
    real_save = sim.plots._save

    def save(fig: Any, path: Path) -> None:
        titles.append(fig._suptitle.get_text() if fig._suptitle else "")
        titles.extend(t.get_text() for ax in fig.axes for t in ax.texts)
        real_save(fig, path)

    monkeypatch.setattr(sim.plots, "_save", save)
    f = tmp_path / "ice.toml"
    f.write_text(ICE)
    out_dir = tmp_path / "o"
    code, out, err = _run(main, ["--road", str(f), "--speed", "45", "--out", str(out_dir),
                                 "--json", str(tmp_path / "s.json")], capsys)
    assert (code, err) == (0, "")
    assert "stopped in" not in out
    assert re.search(r"with controller: did not stop: \d+\.\d\d m and 1\.000 s at the 1 s cut-off, still at "
                     r"4\d\.\d\d m/s", out), out
    assert "reduction: none computed (a run did not stop)" in out
    runs = json.loads((tmp_path / "s.json").read_text())["runs"]
    for r in runs:
        assert r["outcome"] == "did not stop" and r["stopped"] is False
        assert r["stop_distance_m"] is None and r["stop_time_s"] is None
        assert r["time_s"] == pytest.approx(1.0) and r["distance_m"] > 40.0 and r["end_speed_mps"] > 40.0
        assert r["cut_off_s"] == 1.0
    assert any("did not stop" in t and "1 s cut-off" in t for t in titles[:1]), titles
    assert sum("did not stop" in t for t in titles[1:]) >= 2, titles  # both distance bars


def test_issue15_plant_result_cut_off_says_did_not_stop(monkeypatch: pytest.MonkeyPatch) -> None:
    """The plant's result line and JSON (abs-plant, abs-launch, abs-sim --bus virtual) say the same."""
    import plant_sim.runtime as rt
    from plant_sim.runtime import PlantRun, Scenario

    monkeypatch.setattr(rt, "MAX_SIM_TIME_S", 0.05)
    run = PlantRun(Scenario(initial_speed_mps=30.0, controller=False))
    while run.begin_period() or not run.done:
        run.end_period()
    res = run.result("lockstep")
    assert not res.stopped and res.outcome == "did not stop"
    assert "did not stop within the 0.05 s cut-off (still at 2" in res.line()
    d = json.loads(res.to_json())
    assert d["stop_distance_m"] is None and d["stop_time_s"] is None and d["cut_off_s"] == 0.05
    assert d["time_s"] == pytest.approx(0.05) and d["end_speed_mps"] > 25.0


@pytest.mark.parametrize(("name", "option", "extra"), [
    ("abs-sim", "--json", []), ("abs-plant", "--log", ["-i", "virtual"]), ("abs-plant", "--results", []),
    ("abs-ecu", "--stats", []), ("python -m bench.paper_table2", "--plots", []),
    ("python -m bench.step", "--json", []), ("abs-launch", "--out", []),
])
def test_issue15_unwritable_output_refused_before_the_run(name: str, option: str, extra: list[str]) -> None:
    """Unwritable ``--json/--log/--results/--stats/--plots`` were found out after the run (traceback)."""
    suffix = {"--log": ".log", "--plots": "", "--out": ""}.get(option, ".json")
    with sandbox() as folder:
        line = refuse(name, [*extra, option, f"/proc/piezo-abs/out{suffix}"], folder)
        assert f"argument {option}:" in line and "/proc/piezo-abs" in line


def test_issue15_faults_next_to_a_scenario_table_are_honoured(tmp_path: Path) -> None:
    """``[[faults]]`` in a ``[scenario]``-style file were dropped without a word."""
    from plant_sim.faults import FaultSpec
    from plant_sim.runtime import ScenarioError, load_scenario

    f = tmp_path / "s.toml"
    f.write_text('[scenario]\nroad = "wet_asphalt"\n\n[[faults]]\nkind = "sensor_stuck"\nwheel = "RL"\n'
                 "start_s = 0.5\n")
    assert load_scenario(f).faults == (FaultSpec("sensor_stuck", 0.5, wheel=2),)
    f.write_text('[scenario]\nroad = "wet_asphalt"\n[[scenario.faults]]\nkind = "ecu_silent"\n')
    assert load_scenario(f).faults == (FaultSpec("ecu_silent"),)
    f.write_text('[scenario]\n[[scenario.faults]]\nkind = "ecu_silent"\n[[faults]]\nkind = "amp_open"\n')
    with pytest.raises(ScenarioError, match="faults given twice"):
        load_scenario(f)
    f.write_text('[scenario]\nroad = "wet_asphalt"\n[vehicle]\nmass_kg = 1200.0\n')
    with pytest.raises(ScenarioError, match="unknown top-level key 'vehicle' next to \\[scenario\\]"):
        load_scenario(f)


def test_issue15_launch_checks_the_plant_inputs_before_anything_starts(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    """abs-launch checked the plant's inputs only after starting the hub and the ECU (message on stdout,
    logs left behind)."""
    import sim.launch

    def no(*_: Any, **__: Any) -> None:
        raise _Started("abs-launch started something")

    monkeypatch.setattr(sim.launch, "Hub", no)
    monkeypatch.setattr(sim.launch, "run_two_processes", no)
    f = tmp_path / "s.toml"
    f.write_text('[scenario]\nroad = "wet_asphalt"\ninitial_speed_mps = -3.0\n')
    out = tmp_path / "run"
    argv = ["--bus", "hub", "--scenario", str(f), "--out", str(out)]
    code, stdout, err = _run(sim.launch.main, argv, capsys)
    assert (code, stdout) == (2, "")
    assert err == (f"abs-launch: error: {f}: [scenario]: initial_speed_mps = -3.0: expected a finite number "
                   "(m/s) within (0, 70]\n")
    assert not out.exists()
    code, stdout, err = _run(sim.launch.main, ["--bus", "hub", "--road", str(tmp_path / "nope.toml"),
                                               "--out", str(out)], capsys)
    assert code == 2 and stdout == "" and "surface file not found" in err and not out.exists()


def test_issue15_argparse_errors_are_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    """argparse printed the whole usage (7 lines) before the message."""
    from sim.cli import main

    code, _, err = _run(main, ["--sensing", "psychic"], capsys)
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("abs-sim: error: argument --sensing: invalid choice: 'psychic'")


def test_issue15_failed_run_leaves_no_output_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """A run that fails (here: a bug) leaves no half-written folder; the user gets one line and a report."""
    import sim.cli

    def boom(_: Any) -> None:
        raise RuntimeError("integrator blew up")

    monkeypatch.setattr(sim.cli, "run", boom)
    out = tmp_path / "o"
    code, _, err = _run(sim.cli.main, ["--out", str(out)], capsys)
    assert code == 1 and not out.exists()
    assert err.count("\n") == 1 and "internal error: RuntimeError: integrator blew up (full report: " in err
    Path(err.rsplit("full report: ", 1)[1].rstrip(")\n")).unlink()


BAD_LOGS = [("g.blf", b"\x00garbage" * 40), ("g.log", b"not a candump line\n"), ("g.xyz", b"x")]


@pytest.mark.parametrize(("name", "file", "content"), [
    *(("abs-ecu", f, c) for f, c in BAD_LOGS), ("abs-ecu", "empty.asc", b""),  # nothing to compare with
    *(("python -m sim.logplot", f, c) for f, c in BAD_LOGS),
])
def test_logs_that_cannot_be_read_are_refused(name: str, file: str, content: bytes) -> None:
    with sandbox() as folder:
        (folder / file).write_bytes(content)
        argv = ["--replay", file] if name == "abs-ecu" else [file, "-o", "p.png"]
        assert file in refuse(name, argv, folder)
