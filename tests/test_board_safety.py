"""The ECU's safety logic (controller/safety/c) on the board: the Cortex-M4F float build links clean (no
software double, no heap, stdio or errno, no mutable globals), has no fused multiply-add, a bounded
non-recursive stack, and runs a supervised period in the emulator with the decisions of the reference.

Sizes and instruction counts are printed (``-s``) and bounded loosely: they are measurements to report
(docs/porting.md), the bounds only catch a blow-up. Board tools missing: skipped, except in CI
(as in test_board.py).
"""

from __future__ import annotations

import re

import pytest
from test_board import _need

from controller.core.params import ControllerParams
from controller.core.types import Mode
from tools.board import toolchain
from tools.board.build import BoardBuild

STACK_LIMIT_BYTES = 256
TEXT_LIMIT_BYTES = 8192


@pytest.fixture(scope="module")
def safety_image(tmp_path_factory: pytest.TempPathFactory) -> BoardBuild:
    _need(toolchain.check_board_tools)
    from tools.board.safety import build_safety

    return build_safety(ControllerParams(), tmp_path_factory.mktemp("board-safety"))


def test_safety_image_has_no_double_helper_heap_or_stdio(safety_image: BoardBuild) -> None:
    assert safety_image.double_helpers() == []
    assert safety_image.forbidden_symbols() == []
    assert safety_image.library_ram_bytes() == 0  # all state is in the structs the application passes in
    text = safety_image.library_text_bytes()
    print(f"safety library text in the link: {text} B")
    assert 2000 < text < TEXT_LIMIT_BYTES


def test_safety_code_has_no_fused_multiply_add(safety_image: BoardBuild) -> None:
    for func in ("abs_monitors_check_pressure_model", "abs_monitors_wheel_sample", "abs_monitors_set_params"):
        ops = safety_image.mnemonics(func)
        assert {"vmul.f32"} <= set(ops)  # the disassembly was read
        assert [op for op in ops if re.match(r"^vf[mn]", op)] == [], func


def test_safety_worst_stack_is_bounded_and_non_recursive(safety_image: BoardBuild) -> None:
    stack, chain = safety_image.worst_stack()  # raises on recursion, function pointers, unknown frames
    tick, tick_chain = safety_image.worst_stack("board_tick_isr")
    print(f"stack: abs_supervisor_step {stack} B ({' -> '.join(chain)}), board tick {tick} B")
    assert chain[0] == "abs_supervisor_step"
    assert 0 < stack <= tick <= STACK_LIMIT_BYTES, tick_chain


def test_emulated_supervised_period_decides_like_the_reference(safety_image: BoardBuild) -> None:
    """Clean frames: ACTIVE from the first tick; the brake-pressure frame failing its CRC from tick 200:
    PASSIVE at the second bad frame (E2E_SM window, COM_E2E at once), as test_supervision_spec has it."""
    _need(toolchain.check_unicorn)
    from tools.board.safety import tick_instructions

    counts, modes = tick_instructions(safety_image, ticks=400, fault_at=200)
    assert modes[0] == Mode.ACTIVE and set(modes[:200]) == {Mode.ACTIVE}
    assert modes[200] == Mode.ACTIVE and modes[201] == Mode.PASSIVE
    assert set(modes[201:]) == {Mode.PASSIVE}
    print(f"instructions per tick (6 frames + supervision): clean max {max(counts[:200])}, "
          f"faulted max {max(counts[200:])}, min {min(counts)}")
    assert max(counts) < 20_000  # the node budget of issue 12 for the whole period
