"""Import rules: the ECU never imports the plant simulator, and the plant never imports the ECU.

Only ``sim/`` (the in-process composition root), ``bench/`` and ``tests/`` may import both; the wire
contract ``dbc/`` is shared by both sides and imports neither; ``piezo_amp/`` (the amplifier node's
safety logic, which the plant's amplifier emulation runs) imports neither and no ECU code imports it;
``common/`` (CLI and output conventions, and the real-time and bus layer both processes run on) imports
nothing of the project.  Both process runtimes are built on that one layer (``common.realtime.Ratekeeper``,
``common.canbus.BusLink``), and no file of the ECU or the plant re-implements it (clock reads, sleeps,
scheduler, gc, frames, buses).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = {
    "controller": {"plant_sim", "sim", "bench", "piezo_amp"},
    "plant_sim": {"controller", "sim", "bench"},
    "dbc": {"controller", "plant_sim", "sim", "bench", "piezo_amp"},
    # neutral ground every process may use (CLI and output-file conventions)
    "common": {"controller", "plant_sim", "sim", "bench", "dbc", "tools", "piezo_amp"},
    # the amplifier node's own logic: the plant emulates an amplifier with it, so it is neither ECU nor plant
    "piezo_amp": {"controller", "plant_sim", "sim", "bench", "tools"},
    # the bus checker judges any node from the DBC alone: the contract, the CLI conventions, cantools and
    # python-can (allow-list below), never the ECU's or the plant's own code
    "buscheck": {"controller", "plant_sim", "sim", "bench", "tools"},
}
ALLOWED = {
    "buscheck": {"buscheck", "dbc", "common", "cantools", "can"},
}


def _imports(path: Path) -> set[str]:
    roots: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split(".")[0])
    return roots


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_import_boundaries(package: str) -> None:
    files = sorted((ROOT / package).rglob("*.py"))
    assert files
    bad = {str(f.relative_to(ROOT)): sorted(_imports(f) & FORBIDDEN[package]) for f in files}
    assert not {k: v for k, v in bad.items() if v}


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_import_allow_list(package: str) -> None:
    """Packages with an allow-list import nothing else of the project or of PyPI (stdlib is free)."""
    import sys

    files = sorted((ROOT / package).rglob("*.py"))
    assert files
    bad = {str(f.relative_to(ROOT)): sorted(r for r in _imports(f) - ALLOWED[package]
                                            if r not in sys.stdlib_module_names and r != "__future__")
           for f in files}
    assert not {k: v for k, v in bad.items() if v}


# ---------------------------------------------------------------------------- the shared real-time layer
#: The process runtimes and the layer they share (common.realtime, common.canbus).
PROCESS_RUNTIMES = ("controller/runtime.py", "plant_sim/runtime.py")
#: What only the shared layer does: read or wait on the clock, set the scheduler, pause the collector,
#: build and send python-can frames, open buses and logs.
RT_PRIMITIVES = {
    ("time", "monotonic"), ("time", "monotonic_ns"), ("time", "perf_counter"), ("time", "perf_counter_ns"),
    ("time", "sleep"), ("time", "time"), ("os", "sched_setscheduler"), ("gc", "disable"), ("gc", "freeze"),
    ("can", "Message"), ("can", "Logger"), ("cli", "create_bus_from_namespace"),
}


def _attribute_calls(path: Path) -> set[tuple[str, str]]:
    """``(name, attr)`` of every ``name.attr(...)`` call (``can.cli.f(...)`` counts as ``("cli", "f")``)."""
    calls: set[tuple[str, str]] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            base = node.func.value
            if isinstance(base, ast.Name):
                calls.add((base.id, node.func.attr))
            elif isinstance(base, ast.Attribute):
                calls.add((base.attr, node.func.attr))
    return calls


def _imported_from(path: Path, module: str) -> set[str]:
    return {a.name for n in ast.walk(ast.parse(path.read_text(), filename=str(path)))
            if isinstance(n, ast.ImportFrom) and n.module == module for a in n.names}


def _classes(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    return {n.name for n in ast.walk(tree) if isinstance(n, ast.ClassDef)}


@pytest.mark.parametrize("path", PROCESS_RUNTIMES)
def test_both_processes_run_on_the_shared_realtime_layer(path: str) -> None:
    """The ECU and the plant runtime build their loop on common.realtime.Ratekeeper and send through
    common.canbus.BusLink (imported and constructed there, not re-implemented)."""
    assert "Ratekeeper" in _imported_from(ROOT / path, "common.realtime")
    assert "BusLink" in _imported_from(ROOT / path, "common.canbus")
    calls = {n.func.id for n in ast.walk(ast.parse((ROOT / path).read_text()))
             if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)}
    assert {"Ratekeeper", "BusLink"} <= calls, f"{path} does not build its loop on the shared layer"


def test_both_runtimes_hold_the_same_ratekeeper() -> None:
    """At run time: an ECU runtime and a plant runtime each hold a common.realtime.Ratekeeper (on the
    clock they were given) and a common.canbus.BusLink."""
    import uuid

    import can
    from fakes import FakeClock

    from common.canbus import BusLink
    from common.realtime import Ratekeeper
    from controller.runtime import EcuConfig, EcuNode, EcuRuntime
    from plant_sim.runtime import PlantRun, PlantRuntime, Scenario

    bus = can.Bus(interface="virtual", channel=f"arch-{uuid.uuid4().hex[:12]}-virtual")
    try:
        clock = FakeClock()
        ecu = EcuRuntime(EcuNode(EcuConfig()), bus, clock=clock)
        plant = PlantRuntime(PlantRun(Scenario()), bus, clock=clock)
        for rt in (ecu, plant):
            assert type(rt.rk) is Ratekeeper and rt.rk.clock is clock
            assert type(rt.link) is BusLink and rt.link.bus is bus
    finally:
        bus.shutdown()


@pytest.mark.parametrize("package", ["controller", "plant_sim"])
def test_no_process_reimplements_the_realtime_layer(package: str) -> None:
    """No file of the ECU or the plant reads the clock, sleeps, sets the scheduler, pauses the collector,
    builds frames or opens a bus itself: that is common.realtime / common.canbus, written once."""
    files = sorted((ROOT / package).rglob("*.py"))
    bad = {str(f.relative_to(ROOT)): sorted(f"{a}.{b}" for a, b in _attribute_calls(f) & RT_PRIMITIVES)
           for f in files}
    assert not {k: v for k, v in bad.items() if v}
    own = {str(f.relative_to(ROOT)): sorted(_classes(f) & {"Ratekeeper", "Clock", "BusLink"}) for f in files}
    assert not {k: v for k, v in own.items() if v}


def test_shared_layer_is_neutral() -> None:
    """common.realtime and common.canbus import only the standard library, python-can and common itself:
    either process may use them without importing the other (or anything else of the project)."""
    import sys

    for name in ("realtime.py", "canbus.py"):
        roots = _imports(ROOT / "common" / name)
        extra = {r for r in roots if r not in sys.stdlib_module_names} - {"__future__", "can", "common"}
        assert not extra, f"common/{name} imports {sorted(extra)}"
