"""setup.py's build of the optional C extensions: a failed build is loud, never a silent fallback.

setup.py is imported as a module (``setup()`` runs only as ``__main__``, as pip's build backend runs it);
the compiler is not touched: the failing build is the base class's ``build_extension`` raising what a
compiler error raises.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest
from setuptools import Distribution
from setuptools.command.build_ext import build_ext
from setuptools.errors import CompileError

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def setup_py() -> ModuleType:
    spec = importlib.util.spec_from_file_location("abs_setup", ROOT / "setup.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_extension_says_what_runs_without_it(setup_py: ModuleType) -> None:
    names = [e.name for e in setup_py.EXTENSIONS]
    assert len(names) == len(set(names)) and all(e.optional for e in setup_py.EXTENSIONS)
    assert set(names) == set(setup_py.FALLBACKS)


def test_the_warning_names_the_extension_the_error_and_the_consequence(setup_py: ModuleType) -> None:
    msg = setup_py.build_failure_warning("controller._cnode", CompileError("gcc: command not found"))
    lines = msg.splitlines()
    assert all(line.startswith("WARNING:") for line in lines)
    assert "controller._cnode was NOT built" in lines[0]
    assert "CompileError: gcc: command not found" in lines[0]
    assert "the Python node" in msg and "pip install -v -e ." in msg


def _command(setup_py: ModuleType) -> build_ext:
    cmd = setup_py.BuildExtWithEcuC(Distribution({"ext_modules": list(setup_py.EXTENSIONS)}))
    cmd.ensure_finalized()
    return cmd


def test_a_failed_optional_build_is_reported_and_the_build_goes_on(
        setup_py: ModuleType, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    def fail(self: build_ext, ext: object) -> None:
        raise CompileError("abs_node.c:1: error: expected ';'")

    monkeypatch.setattr(build_ext, "build_extension", fail)
    cmd = _command(setup_py)
    by_name = {e.name: e for e in setup_py.EXTENSIONS}
    cmd.build_extension(by_name["controller._cnode"])
    cmd.build_extension(by_name["dbc._ccodec"])
    assert cmd.failed == ["controller._cnode", "dbc._ccodec"]
    err = capsys.readouterr().err
    assert err.count("was NOT built") == 2
    assert "abs_node.c:1: error" in err and setup_py.FALLBACKS["dbc._ccodec"] in err


def test_a_failed_required_build_still_fails(setup_py: ModuleType, monkeypatch: pytest.MonkeyPatch) -> None:
    def fail(self: build_ext, ext: object) -> None:
        raise CompileError("boom")

    monkeypatch.setattr(build_ext, "build_extension", fail)
    cmd = _command(setup_py)
    ext = setup_py.Extension("abs_required", sources=["x.c"])  # optional=False
    with pytest.raises(CompileError):
        cmd.build_extension(ext)
    assert cmd.failed == []


def test_the_summary_counts_the_failures(setup_py: ModuleType, monkeypatch: pytest.MonkeyPatch,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    """run(): the base build (stubbed) lost two extensions: one summary line after their warnings."""
    cmd = _command(setup_py)

    def base_run(self: build_ext) -> None:
        self.failed.extend(["controller._cnode", "sim._cbatch"])

    monkeypatch.setattr(build_ext, "run", base_run)
    monkeypatch.setattr(setup_py.BuildExtWithEcuC, "_build_ecu_c", lambda self: None)
    monkeypatch.setattr(sys, "platform", "linux")
    cmd.run()
    err = capsys.readouterr().err
    n = len(setup_py.EXTENSIONS)
    assert f"2 of {n} C extensions were not built (controller._cnode, sim._cbatch)" in err
