"""The ECU node in C (controller/c: abs_shell, abs_node, abs_node_board) against the Python node.

* the host extension ``controller._cnode`` is built from the tree and selected by ``ABS_ECU_BACKEND``;
* the same traffic gives the same frames on both node backends, every period: a fuzz campaign, the CAN
  controller state (error passive, bus-off, the node-decided recovery), a refused calibration;
* the board entry points of abs_hal.h (abs_node_init / abs_node_can_rx / abs_node_tick in
  abs_node_board.c) on a fake HAL (tests/c/test_node_board.c): bus-off -> the safe state at once, recovery
  requested by the node 100 ms later, the COM-timeout DTCs, back to ACTIVE; a starved tick -> FAILSAFE with
  the DEADLINE DTC, latched; error passive -> the lamp; the watchdog kicked after every passing cycle;
* the node's C builds warning-free (-Werror, double and float) and, for the Cortex-M4F, without software
  double arithmetic.

The behaviour tests (test_shell.py, test_safety.py, test_watchdog.py, test_fault_kinds.py,
test_supervision_spec.py) run on the C node through the fixtures of tests/conftest.py; the recorded stops
are compared bit for bit in test_safety_backends.py, the fault table in test_fault_table.py and the
lockstep log replay in test_processes.py.
"""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import replace
from pathlib import Path
from typing import Final

import pytest
from ecu_bench import BRAKING, DB, ROLLING, EcuBench, dtc_code
from expectations import MODE, dtc_text

from bench import faults as bench_faults
from bench.fuzz import Fuzzer
from controller import ecu_backend
from controller.core.params import ControllerParams, Road
from controller.core.types import Mode
from controller.io.shell import RX_MESSAGES
from controller.node import (
    BUS_OFF_WAIT_NS,
    CAN_BUS_OFF,
    CAN_PASSIVE,
    RESET_OTHER,
    RESET_POWER_ON,
    RESET_WATCHDOG,
    CalibrationRefusedError,
    EcuConfig,
    EcuNode,
)
from controller.safety.dtc import DtcMemory, FaultKind
from dbc.codec import message_attribute
from tools.board.safety import render_params_header

ROOT = Path(__file__).resolve().parents[1]
MS = 1_000_000
GCC = shutil.which("gcc")
ARM_GCC = shutil.which("arm-none-eabi-gcc")
NODE_C = [ROOT / "controller" / "c" / f for f in ("abs_shell.c", "abs_node.c")]
LIB_C = [ROOT / p for p in ("common/c/abs_rx_ring.c", "dbc/c/abs_codec.c", "dbc/c/abs_piezo_tables.c",
                            "dbc/c/abs_e2e.c", "controller/core/c/abs_core.c")] + \
    sorted((ROOT / "controller" / "safety" / "c").glob("*.c"))
INCLUDES = [f"-I{ROOT / d}" for d in ("controller/c", "common/c", "dbc/c", "controller/core/c",
                                      "controller/safety/c")]
WARNINGS = ["-std=c99", "-ffp-contract=off", "-Wall", "-Wextra", "-Wconversion", "-Wdouble-promotion",
            "-Wpedantic", "-Werror"]
FLOAT = ["-DABS_CORE_REAL_FLOAT", "-DABS_CODEC_REAL_FLOAT"]

needs_cnode = pytest.mark.skipif(not ecu_backend.available(), reason=ecu_backend.unavailable_reason())
needs_gcc = pytest.mark.skipif(GCC is None, reason="gcc not found on PATH")


# ------------------------------------------------------------------------------------ the extension
@needs_cnode
def test_the_extension_is_built_from_the_tree_and_is_the_default() -> None:
    mod = ecu_backend.module()
    assert ecu_backend.c_sources_hash() == mod.SOURCE_HASH and mod.REAL == "float64"
    if ecu_backend.available("c_f32"):  # the float build, from the same sources
        f32 = ecu_backend.module("c_f32")
        assert f32.SOURCE_HASH == mod.SOURCE_HASH and f32.REAL == "float32"
        assert EcuNode(EcuConfig(ecu_backend="c_f32")).backend == "c_f32"
    setup = (ROOT / "setup.py").read_text()
    assert all(f'"{s}"' in setup or s.startswith("controller/safety/c/") for s in ecu_backend.C_SOURCES)
    assert ecu_backend.BACKEND in ("c", "python") and ecu_backend.BACKEND_REASON
    node = EcuNode(EcuConfig(ecu_backend="c"))
    assert node.backend == "c" and type(node).__name__ == "CEcuNode"
    assert EcuNode(EcuConfig(ecu_backend="python")).backend == "python"


@needs_cnode
def test_backend_choice(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ValueError, match="ECU backend"):
        ecu_backend.resolve_backend("fortran")
    monkeypatch.setenv("ABS_SAFETY_BACKEND", "python")  # auto keeps a Python safety asked for
    assert EcuNode(EcuConfig()).backend == "python"
    with pytest.raises(RuntimeError, match="C core and the C safety"):
        EcuNode(EcuConfig(ecu_backend="c"))
    monkeypatch.delenv("ABS_SAFETY_BACKEND")
    with pytest.raises(RuntimeError, match="C core and the C safety"):
        EcuNode(EcuConfig(ecu_backend="c", core_backend="python"))
    monkeypatch.setenv(ecu_backend.BACKEND_ENV, "python")
    assert EcuNode(EcuConfig()).backend == "python"


@needs_cnode
def test_calibration_table_and_switch_follow_the_reference() -> None:
    """SIM_Control picks the same calibration on both before the start; paper mode refuses CUSTOM on both,
    and both keep the previous calibration and go on with the same frames."""
    for cfg in (EcuConfig(), EcuConfig(target_mode="paper"), EcuConfig(road=Road.WET_JENNITE),
                EcuConfig(sensing="ideal", target_mode="paper")):
        for road in (0, 1, 2, 3, 7):
            nodes = [EcuNode(replace(cfg, ecu_backend=b)) for b in ("python", "c")]
            bench = EcuBench(ROLLING)
            bench.set("SIM_Control", SimSurface=float(road), SimSensingMode=1.0)
            frame = bench.make_frame("SIM_Control")
            outcomes = []
            for n in nodes:
                n.on_frame(*frame, 0)
                try:
                    n.cycle(0)
                    outcomes.append(("ok", n.params, bytes(n.shell.cmd.buf)))
                except CalibrationRefusedError:
                    n.cycle(MS)  # the next period runs on the previous calibration
                    outcomes.append(("refused", n.params, bytes(n.shell.cmd.buf)))
            assert outcomes[0] == outcomes[1], (cfg, road)
            refused = road == 3 and cfg.target_mode == "paper" and cfg.road is None
            assert (outcomes[0][0] == "refused") == refused


@needs_cnode
def test_fuzz_campaign_is_the_same_on_both_backends() -> None:
    """bench.fuzz's traffic mix (bit flips, wrong DLCs, counters, random ids and payloads, restarts) into
    both node backends: the same modes, voltages and invariant checks, no crash."""
    results = []
    for backend in ("python", "c"):
        fz = Fuzzer(seed=1, ecu_backend=backend)
        fz.run(40_000)
        results.append(fz.result())
    py, c = results
    assert (py.pop("backend"), c.pop("backend")) == ("python", "c")
    assert py == c
    assert c["crashes"] == 0 and c["violations"] == 0 and {"INIT", "ACTIVE"} <= set(c["modes_seen"])


@needs_cnode
def test_no_period_queues_more_than_three_frames_on_either_backend() -> None:
    """The transmit schedule (countdowns): ABS_PiezoCmd every period, the status pair every 10 periods from
    k = 0, ABS_Diag every 20 from its DBC start delay (5 ms, half a status cycle), never in the pair's
    period; while stopping the pair every period and no ABS_Diag. So a board with three transmit mailboxes
    (bxCAN) takes every frame: at most 3 per period, the same send lists on both nodes."""
    m_status, m_diag = (DB.get_message_by_name(n) for n in ("ABS_Status", "ABS_Diag"))
    delay_ms = int(message_attribute(m_diag, "GenMsgStartDelayTime", 0))
    assert (m_status.cycle_time, m_diag.cycle_time, delay_ms) == (10, 20, 5)  # the DBC, at 1 ms periods
    benches = [EcuBench(BRAKING, EcuConfig(ecu_backend=b)) for b in ("python", "c")]
    sends: list[list[tuple[str, ...]]] = [[], []]
    for j, b in enumerate(benches):
        assert b.node.k == 0
        for _ in range(400):
            b.run(1)
            sends[j].append(tuple(m.name for m in b.node.tx[:b.node.n_tx]))
        for k in range(30):  # the stop: the safe command and the status pair every period
            b.node.cycle((400 + k) * MS, stopping=True)
            sends[j].append(tuple(m.name for m in b.node.tx[:b.node.n_tx]))
    assert sends[0] == sends[1]
    assert max(len(s) for s in sends[1]) == 3
    for k, sent in enumerate(sends[1]):
        expect = ["ABS_PiezoCmd"]
        if k >= 400 or k % 10 == 0:
            expect += ["ABS_Status", "ABS_StatusDtc"]
        if k < 400 and k % 20 == delay_ms:
            expect.append("ABS_Diag")
        assert list(sent) == expect, k
    assert benches[1].node.k == benches[0].node.k == 430  # k still counts the cycles


@needs_cnode
def test_a_changed_discharge_request_sends_abs_status_in_that_period_on_both_backends() -> None:
    """PzDischReq changes (bus-off in a period of ABS_Diag: the safe state at once; ACTIVE again once the
    COM timeouts have healed): ABS_Status with the new request goes out in that very period, not up to a
    status cycle later, alone (ABS_StatusDtc keeps its cycle; with ABS_Diag 3 frames, the board's three
    mailboxes), its E2E counter the next one; the 10 ms cycle keeps its phase. The same send lists and
    bytes on both nodes (DBC GenMsgSendType CyclicAndSpontan)."""
    m_status = DB.get_message_by_name("ABS_Status")
    assert m_status.send_type == "CyclicAndSpontan"
    benches = [EcuBench(BRAKING, EcuConfig(ecu_backend=b)) for b in ("python", "c")]
    bus_off_k = 45  # ABS_Diag's period (5 ms phase, 20 ms cycle), between two status cycles
    states = [0] * bus_off_k + [CAN_BUS_OFF] * 40 + [0] * 300
    sends: list[list[tuple[str, ...]]] = [[], []]
    status: list[list[bytes]] = [[], []]
    discharge: list[list[int]] = [[], []]
    for state in states:
        for j, b in enumerate(benches):
            b.run(1, drop=tuple(RX_MESSAGES) if state == CAN_BUS_OFF else (),
                  before_cycle=lambda x, state=state: x.node.can_status(state, x.k * MS))
            sends[j].append(tuple(m.name for m in b.node.tx[:b.node.n_tx]))
            status[j].append(bytes(b.node.shell.status.buf))
            discharge[j].append(int(b.node.discharge))
    assert sends[0] == sends[1] and status[0] == status[1] and discharge[0] == discharge[1]
    d = discharge[1]
    changes = [k for k in range(1, len(d)) if d[k] != d[k - 1]]
    assert changes[0] == bus_off_k and len(changes) == 2 and changes[1] % 10 != 0, changes
    assert benches[1].mode == Mode.ACTIVE
    counter = -1
    for k, sent in enumerate(sends[1]):
        expect = ["ABS_PiezoCmd"]
        if k % 10 == 0:
            expect += ["ABS_Status", "ABS_StatusDtc"]
        elif k in changes:
            expect.append("ABS_Status")
        if k % 20 == 5:
            expect.append("ABS_Diag")
        assert list(sent) == expect, k
        if "ABS_Status" in sent:
            v = m_status.decode(status[1][k], decode_choices=False)
            assert v["PzDischReq"] == d[k], k
            assert counter < 0 or v["ABS_Status_CNT"] == (counter + 1) % 15, k
            counter = int(v["ABS_Status_CNT"])
    assert max(len(s) for s in sends[1]) == 3


@needs_cnode
def test_can_controller_state_same_frames_on_both_backends() -> None:
    """Braking, then error passive (lamp on, ABS continues), bus-off (safe state at once, PASSIVE, nothing
    received; recovery asked for every BUS_OFF_WAIT_NS), back on the bus: the same recovery requests and the
    same frames every period on both nodes."""
    benches = [EcuBench(BRAKING, EcuConfig(ecu_backend=b)) for b in ("python", "c")]
    for b in benches:
        b.start()
    states = [0] * 30 + [CAN_PASSIVE] * 30 + [CAN_BUS_OFF] * 230 + [0] * 200
    recoveries: list[list[int]] = [[], []]
    seen: list[list[tuple[bytes, ...]]] = [[], []]
    for k, state in enumerate(states):
        for j, b in enumerate(benches):
            def report(x: EcuBench, state: int = state, j: int = j) -> None:
                if x.node.can_status(state, x.k * MS):
                    recoveries[j].append(x.k)

            b.run(1, drop=tuple(RX_MESSAGES) if state == CAN_BUS_OFF else (), before_cycle=report)
            sh = b.node.shell
            seen[j].append((bytes(sh.cmd.buf), bytes(sh.status.buf), bytes(sh.dtc.buf)))
        c = benches[1]
        assert seen[0][-1] == seen[1][-1], k
        if state == CAN_PASSIVE and k % 10 == 9:
            assert c.lamp == 1 and c.mode in (Mode.ACTIVE, Mode.DEGRADED)
        if state == CAN_BUS_OFF:
            assert all(c.valve(i) == 0 for i in range(4)) and c.node.mode == Mode.PASSIVE
    assert recoveries[0] == recoveries[1] and len(recoveries[1]) == 2
    start = benches[1].k - 200 - 230
    assert [r - start for r in recoveries[1]] == [BUS_OFF_WAIT_NS // MS, 2 * BUS_OFF_WAIT_NS // MS]
    assert benches[1].node.bus_off_count == benches[0].node.bus_off_count == 1
    assert benches[1].mode == Mode.ACTIVE  # the COM timeouts of the bus-off healed


# ------------------------------------------------------------------------------------ the reset cause
def test_a_watchdog_reset_is_a_latched_failsafe_dtc_from_the_first_period(safety_backend: str) -> None:
    """EcuConfig(reset_cause=RESET_WATCHDOG), the board's abs_hal_reset_cause(): WATCHDOG_RESET (C1101-47) in
    the first period, FAILSAFE with the lamp and the discharge request, the safe command every period,
    latched however good the traffic (every backend: the Python node on either safety, the C node)."""
    b = EcuBench(BRAKING, EcuConfig(reset_cause=RESET_WATCHDOG))
    b.run(1)
    assert b.node.safety_out.mode == MODE["FAILSAFE"]
    assert b.node.safety_out.last_dtc == dtc_code(dtc_text("WATCHDOG_RESET")) == 0x510147
    assert b.active_dtcs() == {"C1101-47"} and b.mode == MODE["FAILSAFE"] and b.lamp == 1 and b.discharge == 1
    assert int(b.dtc["LastDtc"]) == 0x510147 and int(b.dtc["NumDtcActive"]) == 1
    for _ in range(30):  # 300 periods of healthy traffic: nothing heals a latched FAILSAFE
        b.run(10)
        assert b.mode == MODE["FAILSAFE"] and b.active_dtcs() == {"C1101-47"}
        assert all(b.valve(i) == 0 and b.volt(i) == 0.0 for i in range(4)), b.cmd


@pytest.mark.parametrize("cause", [RESET_POWER_ON, RESET_OTHER])
def test_other_reset_causes_raise_nothing(safety_backend: str, cause: int) -> None:
    b = EcuBench(BRAKING, EcuConfig(reset_cause=cause))
    b.start(60)
    assert b.mode == MODE["ACTIVE"] and not b.ever_failed() and all(b.valve(i) == 1 for i in range(4))


def test_a_reset_cause_out_of_range_is_refused() -> None:
    with pytest.raises(ValueError, match="reset_cause"):
        EcuConfig(reset_cause=3)


@needs_cnode
def test_watchdog_reset_same_frames_on_both_backends() -> None:
    """The Python node and the C node after a watchdog reset: the same frames every period."""
    benches = [EcuBench(BRAKING, EcuConfig(reset_cause=RESET_WATCHDOG, ecu_backend=name))
               for name in ("python", "c")]
    for _ in range(50):
        frames = []
        for bench in benches:
            bench.run(1)
            node = bench.node
            frames.append([(node.tx[j].frame_id, bytes(node.tx[j].buf)) for j in range(node.n_tx)])
        assert frames[0] == frames[1]


# ------------------------------------------------------------------------------------ the board C
def _board_program(tmp_path: Path, extra: list[str] | None = None) -> Path:
    gen = tmp_path / "gen"
    gen.mkdir(exist_ok=True)
    (gen / "abs_safety_params.h").write_text(render_params_header(ControllerParams(), "tests/test_cnode.py"))
    exe = tmp_path / ("node_board" + ("_f32" if extra else ""))
    srcs = [ROOT / "tests" / "c" / "test_node_board.c", *NODE_C,
            ROOT / "controller" / "c" / "abs_node_board.c", *LIB_C]
    if extra:
        srcs.append(ROOT / "controller" / "core" / "c" / "abs_expf.c")  # the float core's own expf
    r = subprocess.run([GCC or "gcc", "-O2", *WARNINGS, *(extra or []), *INCLUDES, f"-I{gen}",
                        *map(str, srcs), "-lm", "-o", str(exe)], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    return exe


def _run(exe: Path, scenario: str) -> list[list[float]]:
    out = subprocess.run([str(exe), scenario], capture_output=True, text=True, check=True, timeout=60).stdout
    return [[float(x) for x in line.split()] for line in out.splitlines()]


COLS = {n: i for i, n in enumerate(("tick", "can", "mode", "lamp", "disch", "n_dtc", "last_dtc", "v0", "v1",
                                    "v2", "v3", "m0", "m1", "m2", "m3", "piezo_disch", "kicks", "recover",
                                    "sent", "dl_miss", "overruns"))}


def _col(rows: list[list[float]], name: str, tick: int) -> float:
    return rows[tick][COLS[name]]


def _dtc_numbers(kind: FaultKind) -> set[int]:
    return {e.number for e in DtcMemory(len(RX_MESSAGES), 1e-3).entries if e.kind == kind}


@needs_gcc
@pytest.mark.parametrize("precision", ["double", "float"])
def test_board_node_bus_off_safe_state_dtc_and_recovery(tmp_path: Path, precision: str) -> None:
    rows = _run(_board_program(tmp_path, FLOAT if precision == "float" else None), "bus_off")
    assert len(rows) == 700
    assert _col(rows, "mode", 199) == Mode.ACTIVE and _col(rows, "piezo_disch", 199) == 0
    # bus-off at tick 200: the safe state in that very tick (pass-through, discharge), nothing sent
    assert _col(rows, "piezo_disch", 200) == 1 and all(_col(rows, f"m{i}", 200) == 0 for i in range(4))
    assert all(_col(rows, "piezo_disch", t) == 1 for t in range(200, 450))
    assert _col(rows, "sent", 449) == _col(rows, "sent", 199)
    # the node asks for recovery 100 ms after the bus-off, once (the controller then reads RECOVERING)
    assert _col(rows, "recover", 299) == 0 and _col(rows, "recover", 300) == 1
    assert _col(rows, "recover", 699) == 1
    # back on the bus at 450: PASSIVE with the bus-off DTC, the error-passive warning and the COM timeouts of
    # every supervised message (the last to fail: LastDtc), healing to ACTIVE
    assert _col(rows, "mode", 455) == Mode.PASSIVE and _col(rows, "n_dtc", 455) == 6 + 2
    assert int(_col(rows, "last_dtc", 455)) in _dtc_numbers(FaultKind.COM_TIMEOUT)
    assert _col(rows, "mode", 699) == Mode.ACTIVE and _col(rows, "n_dtc", 699) == 0
    # every cycle completed and passed: one watchdog kick per tick
    assert [r[COLS["kicks"]] for r in rows] == [t + 1 for t in range(700)]


@needs_gcc
@pytest.mark.parametrize("precision", ["double", "float"])
def test_board_node_starved_tick_is_failsafe_with_the_deadline_dtc(tmp_path: Path, precision: str) -> None:
    rows = _run(_board_program(tmp_path, FLOAT if precision == "float" else None), "starve")
    assert _col(rows, "mode", 299) == Mode.ACTIVE and _col(rows, "n_dtc", 299) == 0
    # tick 300 comes 20 ms late: a stall -> DEADLINE, FAILSAFE at once, latched, lamp on, stacks discharged;
    # ABS_Status counts one deadline miss and the 19 ticks that did not happen
    assert _col(rows, "mode", 300) == Mode.FAILSAFE and int(_col(rows, "last_dtc", 300)) in \
        _dtc_numbers(FaultKind.DEADLINE)
    assert (_col(rows, "dl_miss", 299), _col(rows, "overruns", 299)) == (0, 0)
    assert (_col(rows, "dl_miss", 300), _col(rows, "overruns", 300)) == (1, 19)
    for t in range(300, 700):
        assert _col(rows, "mode", t) == Mode.FAILSAFE and _col(rows, "lamp", t) == 1, t
        assert _col(rows, "piezo_disch", t) == 1 and all(_col(rows, f"m{i}", t) == 0 for i in range(4))


@needs_gcc
@pytest.mark.parametrize("precision", ["double", "float"])
def test_board_node_records_a_watchdog_reset_at_init(tmp_path: Path, precision: str) -> None:
    """abs_node_init reads abs_hal_reset_cause() once (the fake HAL checks it): WATCHDOG -> C1101-47 and
    FAILSAFE from the first status frame, latched, the outputs safe, the watchdog still kicked (the node is
    alive: a stuck node would be reset again); OTHER -> the undisturbed start (ACTIVE, no DTC)."""
    exe = _board_program(tmp_path, FLOAT if precision == "float" else None)
    rows = _run(exe, "watchdog_reset")
    assert int(_col(rows, "last_dtc", 0)) == 0x510147 and _col(rows, "mode", 0) == Mode.FAILSAFE
    for t in range(700):
        assert _col(rows, "mode", t) == Mode.FAILSAFE and _col(rows, "lamp", t) == 1, t
        assert _col(rows, "n_dtc", t) == 1 and int(_col(rows, "last_dtc", t)) == 0x510147, t
        assert _col(rows, "piezo_disch", t) == 1 and all(_col(rows, f"m{i}", t) == 0 for i in range(4)), t
    assert [r[COLS["kicks"]] for r in rows] == [t + 1 for t in range(700)]
    other = _run(exe, "other_reset")
    assert _col(other, "mode", 699) == Mode.ACTIVE and _col(other, "n_dtc", 699) == 0


@needs_gcc
def test_board_node_error_passive_lights_the_lamp(tmp_path: Path) -> None:
    rows = _run(_board_program(tmp_path), "passive")
    assert _col(rows, "lamp", 199) == 0
    assert all(_col(rows, "lamp", t) == 1 and _col(rows, "mode", t) == Mode.ACTIVE for t in range(201, 260))
    # the warning DTC U0001-8F from the first status frame of the episode, healed 128 periods after it
    assert _col(rows, "n_dtc", 201) == 1 and int(_col(rows, "last_dtc", 201)) in \
        _dtc_numbers(FaultKind.CAN_ERROR_PASSIVE)
    assert all(_col(rows, "lamp", t) == 1 and _col(rows, "mode", t) == Mode.ACTIVE for t in range(260, 380))
    assert _col(rows, "lamp", 400) == 0 and _col(rows, "n_dtc", 400) == 0 and _col(rows, "n_dtc", 699) == 0


@needs_gcc
@pytest.mark.parametrize("extra", [[], FLOAT], ids=["double", "float"])
def test_node_c_is_warning_free(tmp_path: Path, extra: list[str]) -> None:
    for src in NODE_C:
        r = subprocess.run([GCC or "gcc", "-O2", *WARNINGS, *extra, *INCLUDES, "-c", str(src), "-o",
                            str(tmp_path / (src.stem + ".o"))], capture_output=True, text=True, check=False)
        assert r.returncode == 0, r.stderr


@pytest.mark.skipif(ARM_GCC is None, reason="arm-none-eabi-gcc not found (.ci/board-tools installs it)")
def test_node_c_on_the_cortex_m4f_has_no_double_arithmetic(tmp_path: Path) -> None:
    gen = tmp_path / "gen"
    gen.mkdir()
    (gen / "abs_safety_params.h").write_text(render_params_header(ControllerParams(), "tests/test_cnode.py"))
    for src in [*NODE_C, ROOT / "controller" / "c" / "abs_node_board.c"]:
        obj = tmp_path / (src.stem + ".o")
        r = subprocess.run([ARM_GCC or "", "-O2", "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16",
                            "-mfloat-abi=hard", *WARNINGS, *FLOAT, *INCLUDES, f"-I{gen}", "-c", str(src),
                            "-o", str(obj)], capture_output=True, text=True, check=False)
        assert r.returncode == 0, r.stderr
        nm = subprocess.run([shutil.which("arm-none-eabi-nm") or "nm", "-u", str(obj)], capture_output=True,
                            text=True, check=True).stdout
        assert "__aeabi_d" not in nm and "malloc" not in nm, (src.name, nm)


# ------------------------------------------------------------------------------------ the float build
def _doc_detection_ms() -> dict[str, float | None]:
    """Fault -> detection (ms) of the table in docs/reliability.md."""
    out: dict[str, float | None] = {}
    for line in bench_faults.doc_block().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 2 and cells[0] in {name for name, _ in bench_faults.CASES}:
            out[cells[0]] = None if cells[1] == "-" else float(cells[1])
    return out


#: Cases whose detecting monitor reads the ABS-modulated trajectory at a threshold crossing (below).
TRAJECTORY_DETECTED: Final = {"WSS stuck RL", "ECU silent (plant side)"}
DECIDED: Final = ("detection_ms", "safe_after_detection_ms", "dtcs", "dtcs_all", "modes", "mode_reached")


@pytest.mark.slow
@pytest.mark.skipif(not ecu_backend.available("c_f32"), reason=ecu_backend.unavailable_reason("c_f32"))
def test_float32_node_gives_the_fault_table_of_the_double_build() -> None:
    """Every bench.faults case on the float build of the node (core, monitors and codec in float) and on the
    double build.

    Open loop, exactly: the float node, fed every frame of the double build's closed-loop run at the same
    instants (``run_case(..., shadow_backend="c_f32")``), decides what the double build decided: the same
    detection time, safe state time, first DTCs, DTCs over the run, mode sequence and mode reached, in every
    case, and the detection of docs/reliability.md's table. No tolerance: float's arithmetic does not move a
    fault decision on the same inputs.

    Closed loop (the float node drives the plant): the same mode reached and DTCs over the run, no crash, no
    command beyond 350 V, and for every case but TRAJECTORY_DETECTED the same first DTCs and mode sequence and
    detection within +-1 ms (in "ECU silent" too: its first wheel crosses in the same frame on both builds).
    The float closed loop is a different stop, not a rounding of the double one (measured, "WSS stuck RL"):
    the commands differ by float rounding from period 2 (3 mV in 109 V); the float decode of a brake pressure
    is up to 1 Pa off (the float step at 138 bar is 1 Pa), and the valve-error estimate, which integrates
    pressure differences, is 100 Pa apart by period 66 (commands 13 mV apart); in period 70 the plant's FL
    pressure, moved by those millivolts, reads one 0.1 bar CAN step apart (138.5 against 138.4 bar), the
    valve-error estimate jumps by 7.4 kPa and FL's command by 4.5 V; in period 89 the plant's tone ring
    reports FR's next tooth edge in another period (70.605 against 70.64 rad/s); from there the ABS slip
    cycles run at other phases (commands differ by more than 50 V first at period 216) and the stuck RL sensor
    freezes a different reading at 0.5 s (54.18 against 54.07 rad/s). The two TRAJECTORY_DETECTED monitors
    fire where a modulated signal crosses a bound, so their instant is a property of the trajectory: the
    spread condition (RL faster than the other wheels' fastest by 2 m/s + 30 %) starts at a release dip of RR,
    which comes at 1258 ms instead of 1254 ms in float (detection 1057 against 1053 ms, measured before the
    core changes of 2026-12-24; the double build now detects it at 1031 ms), and in "ECU silent"
    the decaying measured voltages of FL and RR cross the tracking bound in the same or in adjacent
    PIEZO_AmpStatus frames (DEGRADED for one frame, or straight to PASSIVE). Their decisions are compared
    exactly in the open loop above (docs/porting.md section 5)."""
    doc = _doc_detection_ms()
    assert len(doc) == len(bench_faults.CASES) and set(doc) >= TRAJECTORY_DETECTED
    for name, faults in bench_faults.CASES:
        f64 = bench_faults.run_case(name, faults, ecu_backend="c", shadow_backend="c_f32")
        shadow = f64["shadow"]
        assert (shadow["backend"], f64["backend"]) == ("c_f32", "c")
        assert {k: shadow[k] for k in DECIDED} == {k: f64[k] for k in DECIDED}, name
        assert f64["detection_ms"] == doc[name], name
        assert shadow["max_abs_voltage_v"] <= 350.0, name
        f32 = bench_faults.run_case(name, faults, ecu_backend="c_f32")
        assert f32["backend"] == "c_f32"
        assert f32["mode_reached"] == f64["mode_reached"], name
        assert sorted(f32["dtcs_all"]) == sorted(f64["dtcs_all"]), name
        assert (f32["detection_ms"] is None) == (f64["detection_ms"] is None), name
        if name not in TRAJECTORY_DETECTED:
            assert f32["dtcs"] == f64["dtcs"] and f32["modes"] == f64["modes"], name
        if f64["detection_ms"] is not None and name != "WSS stuck RL":  # ECU silent: 1st wheel
            assert abs(f32["detection_ms"] - f64["detection_ms"]) <= 1.0, (name, f32["detection_ms"])
        assert not f32["crash"] and f32["stopped"] and f32["max_abs_voltage_v"] <= 350.0, name
