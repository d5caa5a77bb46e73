"""The controller core is pure and allocation-free: a static scan and a tracemalloc growth test.

(a) Everything reachable from ``controller.core.step.step`` is parsed with ``ast`` and must not
contain container displays, comprehensions, f-strings, lambdas/closures, try/raise, generators or
calls that build objects (list/dict/set/tuple/str/format/print/min/max/sorted/sum, numpy, I/O,
clocks).  (b) After warm-up, 10,000 closed-loop steps show no memory growth attributable to
``controller/core`` under tracemalloc.
"""

from __future__ import annotations

import ast
import gc
import tracemalloc
from pathlib import Path

import controller.core as core_pkg
from controller.core.backend import Core
from controller.core.params import ControllerParams, Road
from plant_sim.params import PlantParams
from plant_sim.plant import Plant, PlantCommand, PlantSample
from plant_sim.tyre import get_surface
from sim.offline import fill_inputs

CORE_DIR = Path(core_pkg.__file__).parent
FORBIDDEN_CALLS = {
    "list",
    "dict",
    "set",
    "tuple",
    "frozenset",
    "str",
    "repr",
    "format",
    "print",
    "open",
    "sorted",
    "min",
    "max",
    "sum",
    "map",
    "filter",
    "zip",
    "enumerate",
    "iter",
    "bytes",
    "bytearray",
    "array",
    "isinstance",
    "getattr",
    "setattr",
    "input",
    "exec",
    "eval",
    "object",
    "type",
}
FORBIDDEN_MODULES = {"np", "numpy", "time", "os", "sys", "logging", "random", "socket", "can"}
FORBIDDEN_NODES = (
    ast.List,
    ast.Dict,
    ast.Set,
    ast.ListComp,
    ast.DictComp,
    ast.SetComp,
    ast.GeneratorExp,
    ast.JoinedStr,
    ast.Lambda,
    ast.Try,
    ast.Raise,
    ast.Yield,
    ast.YieldFrom,
    ast.Await,
    ast.Starred,
    ast.With,
    ast.Global,
    ast.Nonlocal,
    ast.ClassDef,
)


def _functions() -> dict[str, list[tuple[str, ast.FunctionDef]]]:
    """name -> [(module file, def)] for every function and method defined in controller/core."""
    out: dict[str, list[tuple[str, ast.FunctionDef]]] = {}
    for path in sorted(CORE_DIR.glob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef):
                out.setdefault(node.name, []).append((path.name, node))
    return out


def _reachable_from_step() -> list[tuple[str, ast.FunctionDef]]:
    funcs = _functions()
    todo = [("step.py", f) for m, f in funcs["step"] if m == "step.py"]
    seen: dict[tuple[str, str], tuple[str, ast.FunctionDef]] = {}
    while todo:
        module, fn = todo.pop()
        key = (module, fn.name)
        if key in seen:
            continue
        seen[key] = (module, fn)
        for node in ast.walk(fn):
            if isinstance(node, ast.Call):
                name = (
                    node.func.id
                    if isinstance(node.func, ast.Name)
                    else (node.func.attr if isinstance(node.func, ast.Attribute) else None)
                )
                # conservative: follow every core function or method of that name
                todo.extend(funcs.get(name or "", []))
    return list(seen.values())


def test_static_scan_of_everything_reachable_from_step() -> None:
    reachable = _reachable_from_step()
    names = {fn.name for _, fn in reachable}
    # the scan really follows the call graph into the estimator, the SMC law and the road curve
    assert {
        "step",
        "reference_speed",
        "slip_and_rate",
        "smc_voltage",
        "drift_term",
        "control_gain",
        "mu",
        "dmu_dslip",
        "boundary_layer",
    } <= names
    problems: list[str] = []
    for module, fn in reachable:
        for node in ast.walk(fn):
            where = f"{module}:{getattr(node, 'lineno', fn.lineno)} in {fn.name}()"
            if isinstance(node, FORBIDDEN_NODES):
                problems.append(f"{where}: {type(node).__name__}")
            if (
                isinstance(node, ast.Tuple)
                and isinstance(node.ctx, ast.Load)
                and not all(isinstance(e, ast.Constant) for e in node.elts)
            ):
                problems.append(f"{where}: tuple display")
            if isinstance(node, ast.FunctionDef) and node is not fn:
                problems.append(f"{where}: nested function (closure)")
            if isinstance(node, ast.Call):
                f = node.func
                if isinstance(f, ast.Name) and f.id in FORBIDDEN_CALLS:
                    problems.append(f"{where}: call to {f.id}()")
                if (
                    isinstance(f, ast.Attribute)
                    and isinstance(f.value, ast.Name)
                    and f.value.id in FORBIDDEN_MODULES
                ):
                    problems.append(f"{where}: call into {f.value.id}.{f.attr}")
                if node.keywords and any(k.arg is None for k in node.keywords):
                    problems.append(f"{where}: **kwargs call")
    assert not problems, "\n".join(problems)


# Host-side tooling that lives beside the core but is not part of the port: backend selection (imports the
# compiled extension) and the board's parameter-header generator.  No module of the port may import them.
HOST_SIDE = {"backend.py", "gen_params.py"}


def test_core_imports_nothing_with_side_effects() -> None:
    for path in CORE_DIR.glob("*.py"):
        tree = ast.parse(path.read_text())
        if path.name in HOST_SIDE:
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                mod = node.module if isinstance(node, ast.ImportFrom) else node.names[0].name
                root = (mod or "").split(".")[0]
                assert root in {"__future__", "controller", "math", "array", "enum", "dataclasses"}, (
                    f"{path.name} imports {mod}: the core must stay portable (no I/O, clocks, numpy, plant)"
                )
                names = {a.name for a in node.names} if isinstance(node, ast.ImportFrom) else set()
                for host in HOST_SIDE:
                    stem = host.removesuffix(".py")
                    assert mod != f"controller.core.{stem}" and stem not in names, (
                        f"{path.name} imports the host-side module {stem}: the port must not depend on it"
                    )


def _core_step(core: Core, p: object, st: object, inp: object, out: object) -> None:
    core.step(p, st, inp, out)


# What the compiled step allocates is attributed to the Python line that calls it.
STEP_CALL_LINE = _core_step.__code__.co_firstlineno + 1


def test_no_memory_growth_over_10000_steps(core: Core) -> None:
    """Run on each built backend (tests/conftest.py): the Python core and the board's C."""
    p = core.params(ControllerParams().for_road(Road.WET_ASPHALT))
    surface = get_surface("wet_asphalt")
    plants = [Plant(PlantParams(), surface, 35.0, ideal_sensors=False)]
    sample, cmd = PlantSample(), PlantCommand()
    st, inp, out = core.State(), core.Inputs(), core.Outputs()
    stops = 0

    def cycle() -> None:
        nonlocal stops
        plant = plants[0]
        if plant.stopped:  # next stop; the core's state carries over like on a real car
            stops += 1
            plants[0] = plant = Plant(PlantParams(), surface, 35.0, ideal_sensors=False, seed=stops)
        plant.sample(sample)
        fill_inputs(sample, inp, truth=False)
        _core_step(core, p, st, inp, out)
        for i in range(4):
            cmd.voltage_v[i] = out.voltage_v[i]
            cmd.modulate[i] = out.modulate[i] != 0
        plant.step(cmd)

    for _ in range(1000):  # warm-up: ABS engaged, every branch visited
        cycle()
    assert sum(out.abs_active) == 4
    gc.collect()
    tracemalloc.start(5)
    before = tracemalloc.take_snapshot()
    for _ in range(10_000):
        cycle()
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    core_filter = [tracemalloc.Filter(True, str(CORE_DIR / "*")),
                   tracemalloc.Filter(True, __file__, STEP_CALL_LINE)]
    growth = sum(
        s.size_diff
        for s in after.filter_traces(core_filter).compare_to(before.filter_traces(core_filter), "filename")
    )
    assert growth < 1024, f"controller/core grew by {growth} B over 10,000 steps"
    assert stops >= 1  # the steps covered whole stops: engagement, control and hand-back
