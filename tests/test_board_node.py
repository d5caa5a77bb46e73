"""The whole ECU node (controller/c) on the emulated integrated board: the Cortex-M4F float build links
clean (no software double, no heap, stdio or errno), fits the issue's budgets (flash <= 32 KiB, static
RAM <= 8 KiB, stack <= 1 KiB, <= 20,000 instructions per period), has no fused multiply-add, and, fed the
plant frames of a recorded stop period by period, runs the reference's schedule and modes with commands
within the float32 rounding of the Python node's.

Numbers are printed (``-s``); docs/porting.md section 7 has them. Board tools missing: skipped, except in
CI (as in test_board.py).
"""

from __future__ import annotations

import re

import pytest
from test_board import _need

from controller.core.types import Mode
from dbc import load_database
from tools.board import toolchain
from tools.board.build import BoardBuild

TEXT_GOAL_BYTES = 32 * 1024
RAM_GOAL_BYTES = 8 * 1024
STACK_GOAL_BYTES = 1024
INSTRUCTIONS_GOAL = 20_000
DB = load_database()
CMD, STATUS, DTC, DIAG = (DB.get_message_by_name(n) for n in ("ABS_PiezoCmd", "ABS_Status", "ABS_StatusDtc",
                                                              "ABS_Diag"))
WHEELS = ("FL", "FR", "RL", "RR")


@pytest.fixture(scope="module")
def node_image(tmp_path_factory: pytest.TempPathFactory) -> BoardBuild:
    _need(toolchain.check_board_tools)
    from tools.board.node import build_node, posix_calibration

    return build_node(posix_calibration(), tmp_path_factory.mktemp("board-node"))


@pytest.fixture(scope="module")
def replay(node_image: BoardBuild) -> tuple:
    _need(toolchain.check_unicorn)
    from tools.board.node import record_stop, replay_stop

    stop = record_stop("dry_asphalt", 20.0)
    periods, high_water = replay_stop(node_image, stop)
    return stop, periods, high_water


def test_node_image_links_clean_within_budget(node_image: BoardBuild) -> None:
    assert node_image.double_helpers() == []
    assert node_image.forbidden_symbols() == []
    text, ram = node_image.library_text_bytes(), node_image.library_ram_bytes()
    print(f"node library: {text} B flash, {ram} B static RAM (image {node_image.image_text_bytes()} B)")
    assert 10_000 < text <= TEXT_GOAL_BYTES
    assert 0 < ram <= RAM_GOAL_BYTES  # the one static node, its ring and calibration (abs_node_board.c)


def test_node_code_has_no_fused_multiply_add(node_image: BoardBuild) -> None:
    ops = [op for func in ("abs_core_step", "abs_shell_encode_cmd", "abs_monitors_check_pressure_model")
           for op in node_image.mnemonics(func)]
    assert {"vmul.f32"} <= set(ops)
    assert [op for op in ops if re.match(r"^vf[mn]", op)] == []


def test_worst_stack_is_bounded_and_non_recursive(node_image: BoardBuild) -> None:
    """Static bounds from -fstack-usage and the call graph (libgcc's 64-bit division helpers included,
    bounded from their disassembly): the tick and the RX ISR that can preempt it, within 1 KiB together."""
    tick, tick_chain = node_image.worst_stack("abs_node_tick")
    rx, rx_chain = node_image.worst_stack("board_can_rx_isr")
    print(f"stack: tick {tick} B ({' -> '.join(tick_chain)}), RX ISR {rx} B ({' -> '.join(rx_chain)})")
    assert tick_chain[0] == "abs_node_tick" and rx_chain[:2] == ("board_can_rx_isr", "abs_node_can_rx")
    # + the exception frames of the two interrupt entries (26 words each with the FPU state)
    assert 0 < tick + rx + 2 * 104 <= STACK_GOAL_BYTES


def test_libgcc_helper_frames_are_read_from_the_disassembly() -> None:
    from tools.board.stack import StackError, helper_frame

    text = """
08003e4c <__aeabi_ldivmod>:
 8003e6a:	b.w	80041a8 <__aeabi_idiv0>
 8003e6e:	sub.w	ip, sp, #8
 8003e72:	strd	ip, lr, [sp, #-16]!
 8003e7e:	bl	8003eec <__udivmoddi4>
 8003e8a:	add	sp, #16
 8003e90:	blt.n	8003e8e <__aeabi_ldivmod+0x42>
 8003eec:	stmdb	sp!, {r4, r5, r6, r7, r8, r9, sl, lr}
 8003ef0:	vpush	{d8-d9}
 8003ef4:	sub	sp, #24
"""
    assert helper_frame("__aeabi_ldivmod", text) == (16 + 32 + 16 + 24, {"__aeabi_idiv0", "__udivmoddi4"})
    with pytest.raises(StackError, match="SP written"):
        helper_frame("__x", " 8000000:\tmov\tsp, r3\n")


def test_emulated_stop_runs_the_reference_schedule(replay: tuple) -> None:
    """Every period: one ABS_PiezoCmd; ABS_Status + ABS_StatusDtc every 10th, ABS_Status alone in a period
    whose discharge request changed, ABS_Diag every 20th from its start delay (5 ms, never with the status
    pair): every frame finds one of the board's three transmit mailboxes, none refused (docs/porting.md);
    the reported mode and discharge request are the Python node's in every status frame; commands within
    1.5 V (3 codec steps) of the double reference with the same valve modes, instructions and stack within
    the issue's goals."""
    stop, periods, high_water = replay
    assert len(periods) == len(stop.cmds) > 1000
    changed = [k for k in range(1, len(periods)) if stop.discharges[k] != stop.discharges[k - 1]]
    assert changed and any(k % 10 for k in changed)  # a spontaneous ABS_Status is replayed
    for k, p in enumerate(periods):
        ids = [fid for fid, _ in p.sent]
        status = [STATUS.frame_id, DTC.frame_id] if k % 10 == 0 else [STATUS.frame_id] if k in changed else []
        expected = [CMD.frame_id] + status + ([DIAG.frame_id] if k % 20 == 5 else [])
        assert ids == expected, k
        if status:
            st = DB.decode_message(STATUS.frame_id, p.sent[1][1], decode_choices=False)
            assert (st["EcuMode"], st["PzDischReq"]) == (stop.modes[k], stop.discharges[k]), k
    modes = {m for k, m in enumerate(stop.modes) if k % 10 == 0}
    assert int(Mode.ACTIVE) in modes
    worst_v = 0.0
    identical = 0
    for k, (p, ref) in enumerate(zip(periods, stop.cmds, strict=True)):
        got = DB.decode_message(CMD.frame_id, p.sent[0][1], decode_choices=False)
        want = DB.decode_message(CMD.frame_id, ref, decode_choices=False)
        assert [got[f"VlvMode_{w}"] for w in WHEELS] == [want[f"VlvMode_{w}"] for w in WHEELS], k
        dv = max(abs(got[f"PzCmdVolt_{w}"] - want[f"PzCmdVolt_{w}"]) for w in WHEELS)
        worst_v = max(worst_v, dv)
        identical += dv == 0.0
    n = [p.instructions for p in periods]
    print(f"board node over {len(periods)} periods: voltages identical in {identical}, worst {worst_v} V; "
          f"instructions per period median {sorted(n)[len(n) // 2]}, max {max(n)} (RX ISR max "
          f"{max(p.rx_instructions for p in periods)}); stack high water {high_water} B")
    assert worst_v <= 1.5
    assert max(n) <= INSTRUCTIONS_GOAL
    assert 0 < high_water <= STACK_GOAL_BYTES


def test_a_fresh_emulated_board_reads_a_power_on_reset(node_image: BoardBuild) -> None:
    """A freshly started emulated board holds the flags of a power-on reset in its RCC_CSR
    (``board_hal_reset_flags``): ``abs_hal_reset_cause()`` reads POWER_ON, and the read clears them (RMVF),
    so a second read is OTHER. The flags survive the start-up (board.ld's ``.noinit``, not ``.bss``): after
    the flags of a watchdog reset the node's first ABS_Status is FAILSAFE with WATCHDOG_RESET (C1101-47),
    after a power-on the node starts in INIT."""
    _need(toolchain.check_unicorn)
    from tools.board.emulator import Board
    from tools.board.node import NodeBoard

    board = Board(node_image.elf, {n: s.address for n, s in node_image.symbols.items()})
    assert board.call("abs_hal_reset_cause")[0] == 0  # ABS_HAL_RESET_POWER_ON
    assert board.call("abs_hal_reset_cause")[0] == 2  # ABS_HAL_RESET_OTHER: the flags were cleared
    for cause, mode, dtc in (("power_on", Mode.INIT, 0), ("watchdog", Mode.FAILSAFE, 0x510147)):
        sent = NodeBoard(node_image, reset_cause=cause).period([]).sent
        assert [fid for fid, _ in sent][:3] == [CMD.frame_id, STATUS.frame_id, DTC.frame_id], cause
        st = DB.decode_message(STATUS.frame_id, sent[1][1], decode_choices=False)
        assert st["EcuMode"] == int(mode), (cause, st)
        if dtc:
            assert DB.decode_message(DTC.frame_id, sent[2][1], decode_choices=False)["LastDtc"] == dtc, cause


def test_the_node_files_are_in_the_misra_ci_list_and_clean() -> None:
    """The node's three files are in ``tools.board.misra.SOURCES`` (the list tests/test_board.py checks clean)
    with the generated calibration headers on the include path, and ``python -m tools.board.node --misra``
    finds nothing: every finding is fixed or a deviation documented in docs/porting.md."""
    from test_board import _need_cppcheck

    from tools.board import misra

    node = {"controller/c/abs_node.c", "controller/c/abs_shell.c", "controller/c/abs_node_board.c"}
    assert node <= {str(p.relative_to(misra.REPO)) for p in misra.SOURCES}
    _need_cppcheck()
    from tools.board.node import main, misra_findings

    assert misra_findings() == []
    assert main(["--misra"]) == 0
