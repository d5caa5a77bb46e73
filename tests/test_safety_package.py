"""The safety package is pure logic shaped for its C port: imports, a static scan, and a run without a shell.

(a) ``controller/safety`` imports only the core's types and params, the DBC codes (:mod:`dbc.codes`) and
the standard library's ``array`` / ``enum`` / ``typing`` (no bus, codec, clock or I/O).
(b) Everything reachable from the per-period entry point :meth:`Supervisor.step` and from the per-frame
entry points (the E2E receive state machine and the per-frame monitors) passes the core's static
allocation scan (tests/test_core_alloc.py): no containers, comprehensions, f-strings, closures,
exceptions or object-building calls.
(c) The supervisor runs on explicit records alone (``SafetyInputs``, ``RxChecker``, ``RxStatus``, the
core's ``Inputs`` -> ``SafetyOutputs``), as a board's test harness would drive the C port.
"""

from __future__ import annotations

import ast
from pathlib import Path

from test_core_alloc import FORBIDDEN_CALLS, FORBIDDEN_MODULES, FORBIDDEN_NODES

import controller.safety as safety_pkg
from controller.core.params import ControllerParams
from controller.core.types import Inputs, Mode
from controller.safety.dtc import FaultKind
from controller.safety.modes import SafetyOutputs, apply_decision
from controller.safety.rx import COM_SLOTS, SLOT_VEH, RxChecker, RxStatus, timeout_for_cycle_s
from controller.safety.supervisor import SafetyInputs, Supervisor
from dbc.e2e import E2EStatus

SAFETY_DIR = Path(safety_pkg.__file__).parent
ALLOWED_IMPORTS = {"__future__", "array", "enum", "typing", "controller.core.params", "controller.core.types",
                   "dbc.codes"}
#: Host-side glue beside the package, not part of the port (as HOST_SIDE in tests/test_core_alloc.py): the
#: backend selection imports the compiled extension and hashes its C sources.
HOST_SIDE = {"backend.py"}
#: per-frame entry points (called by the I/O shell) and the per-period one (called by the node)
ENTRY_POINTS = {"on_status", "fresh", "usable", "wheel_sample", "amp_sample", "command_sent", "step",
                "apply_decision"}


def test_safety_imports_nothing_with_side_effects() -> None:
    for path in sorted(p for p in SAFETY_DIR.glob("*.py") if p.name not in HOST_SIDE):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import | ast.ImportFrom):
                if isinstance(node, ast.ImportFrom):
                    mods = [node.module or ""]
                else:
                    mods = [a.name for a in node.names]
                for mod in mods:
                    assert mod in ALLOWED_IMPORTS or mod.startswith("controller.safety"), (
                        f"{path.name} imports {mod}: the safety logic stays portable (no I/O, clocks, codec)")


def _functions() -> dict[str, list[tuple[str, ast.FunctionDef]]]:
    out: dict[str, list[tuple[str, ast.FunctionDef]]] = {}
    for path in sorted(p for p in SAFETY_DIR.glob("*.py") if p.name not in HOST_SIDE):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.FunctionDef):
                out.setdefault(node.name, []).append((path.name, node))
    return out


def _reachable() -> list[tuple[str, ast.FunctionDef]]:
    funcs = _functions()
    todo = [entry for name in ENTRY_POINTS for entry in funcs[name]]
    seen: dict[tuple[str, str], tuple[str, ast.FunctionDef]] = {}
    while todo:
        module, fn = todo.pop()
        if (module, fn.name) in seen:
            continue
        seen[(module, fn.name)] = (module, fn)
        for node in ast.walk(fn):
            if isinstance(node, ast.Call):
                f = node.func
                name = f.id if isinstance(f, ast.Name) else (f.attr if isinstance(f, ast.Attribute) else "")
                todo.extend(funcs.get(name, []))  # conservative: every safety function of that name
    return list(seen.values())


def test_static_scan_of_the_per_frame_and_per_period_paths() -> None:
    reachable = _reachable()
    names = {fn.name for _, fn in reachable}
    # the scan follows the step into every named monitor, the debounce and the mode decision
    assert {"step", "_monitor_signals", "check_communication", "check_wheel_and_pressure_signals",
            "check_wheel_speeds", "check_vehicle_signals", "check_pressure_model", "reset_pressure_model",
            "check_amplifier_tracking", "check_amplifier_faults", "check_timing", "clear_raw", "debounce",
            "decide", "on_status", "wheel_sample", "amp_sample", "command_sent", "apply_decision"} <= names
    problems: list[str] = []
    for module, fn in reachable:
        for node in ast.walk(fn):
            where = f"{module}:{getattr(node, 'lineno', fn.lineno)} in {fn.name}()"
            if isinstance(node, FORBIDDEN_NODES):
                problems.append(f"{where}: {type(node).__name__}")
            if (isinstance(node, ast.Tuple) and isinstance(node.ctx, ast.Load)
                    and not all(isinstance(e, ast.Constant) for e in node.elts)):
                problems.append(f"{where}: tuple display")
            if isinstance(node, ast.FunctionDef) and node is not fn:
                problems.append(f"{where}: nested function (closure)")
            if isinstance(node, ast.Call):
                f = node.func
                if isinstance(f, ast.Name) and f.id in FORBIDDEN_CALLS:
                    problems.append(f"{where}: call to {f.id}()")
                if (isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name)
                        and f.value.id in FORBIDDEN_MODULES):
                    problems.append(f"{where}: call into {f.value.id}.{f.attr}")
    assert not problems, "\n".join(problems)


def test_supervisor_runs_on_explicit_records_without_a_shell() -> None:
    """Every supervised message VALID and in range -> ACTIVE; one message silent beyond its timeout ->
    COM_TIMEOUT of that slot and PASSIVE, and the decision reaches the core's inputs."""
    p = ControllerParams()
    sup = Supervisor(p)
    checker = RxChecker([timeout_for_cycle_s(0.001)] * 9)
    rx, signals, si, so = RxStatus(), Inputs(), SafetyInputs(), SafetyOutputs()
    for i in range(4):
        signals.wheel_speed_radps[i] = 20.0 / p.plant.wheel_radius_m
        signals.brake_pressure_pa[i] = 0.0
    period_ns = round(p.period_s * 1e9)

    def period(k: int, silent_slot: int = -1) -> int:
        now = k * period_ns
        for slot in COM_SLOTS:
            if slot != silent_slot:
                checker.on_status(slot, int(E2EStatus.OK), now)
        si.now_ns, si.ready = now, True
        return sup.step(si, checker, rx, signals, so)

    assert period(0) == Mode.ACTIVE and so.mode == Mode.ACTIVE and so.lamp == 0 and so.active_dtcs == 0
    for k in range(1, 20):
        mode = period(k, silent_slot=SLOT_VEH)
    assert mode == Mode.PASSIVE and so.discharge == 1 and sup.failed(FaultKind.COM_TIMEOUT, SLOT_VEH)
    timeout_dtc = sup.entries[sup.entry_index(FaultKind.COM_TIMEOUT, SLOT_VEH)].number
    assert so.active_dtcs >= 1 and so.last_dtc == timeout_dtc
    for i in range(4):
        signals.wheel_speed_valid[i] = 1
    apply_decision(so, signals)
    assert list(signals.wheel_speed_valid) == [0] * 4 and signals.master_valid == 0
