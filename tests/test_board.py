"""The board side of the C: the Cortex-M4F build, its stack, its instruction count in Unicorn, MISRA.

The board tools are Debian ``gcc-arm-none-eabi``, ``libnewlib-arm-none-eabi``, ``cppcheck`` and PyPI
``unicorn`` (``.ci/run`` and the ``test`` extras install them).  Where one is missing the tests that need
it skip with the reason, except in CI (``CI=true``), where a missing tool is a failure: the board checks
must never pass by not running.
"""

from __future__ import annotations

import random
import re
import textwrap
from collections.abc import Callable
from pathlib import Path

import pytest

from dbc import e2e
from tools.board import misra, toolchain
from tools.board.build import BoardBuild
from tools.board.core import Replay
from tools.board.emulator import Board
from tools.board.record import RecordedStop
from tools.board.stack import CallGraph, StackError

ROOT = Path(__file__).resolve().parents[1]
STACK_LIMIT_BYTES = 256


def _need(*checks: Callable[[], object]) -> None:
    """Skip (developer machine) or fail (CI=true) when a board tool is missing."""
    for check in checks:
        try:
            check()
        except toolchain.ToolMissingError as exc:
            if toolchain.in_ci():
                pytest.fail(f"{exc} -- CI=true: the board tools must be installed (see .ci/board-tools)")
            pytest.skip(str(exc))


def _need_cppcheck() -> None:
    _need(lambda: toolchain.require("cppcheck"), toolchain.misra_addon)


# ----------------------------------------------------------------------------- pure Python parts
def test_thumb_decoder_widths_and_it_blocks() -> None:
    from tools.board.emulator import thumb_instructions

    # subs r2,r1,r2 | it mi | addmi r2,#15 | cbnz r2,.. | ldrsb.w r2,[r0,#4] (32 bit) | nop (0xbf00, no IT)
    code = bytes.fromhex("8a1a" "48bf" "0f32" "1ab9" "90f90420" "00bf")
    assert [(off, it) for off, it in thumb_instructions(code)] == [
        (0, False), (2, False), (4, True), (6, False), (8, False), (12, False),
    ]  # fmt: skip
    # itete eq covers four instructions
    assert [it for _, it in thumb_instructions(bytes.fromhex("05bf" "0020" "0120" "0220" "0320" "0420"))] == [
        False, True, True, True, True, False,
    ]  # fmt: skip


def _write_graph(tmp: Path, frames: dict[str, int], edges: list[tuple[str, str]], extern: tuple[str, ...] = ()
                 ) -> CallGraph:
    su = tmp / "a.su"
    su.write_text("".join(f"a.c:1:1:{f}\t{n}\tstatic\n" for f, n in frames.items()))
    nodes = [f'node: {{ title: "{f}" label: "{f}\\na.c:1:1\\n{n} bytes (static)" }}'
             for f, n in frames.items()]
    nodes += [f'node: {{ title: "{f}" label: "{f}\\n<built-in>" shape : ellipse }}' for f in extern]
    es = [f'edge: {{ sourcename: "{a}" targetname: "{b}" label: "a.c:2:3" }}' for a, b in edges]
    ci = tmp / "a.ci"
    ci.write_text('graph: { title: "a.c"\n' + "\n".join(nodes + es) + "\n}\n")
    return CallGraph.from_files([su], [ci])


def test_stack_worst_chain_and_refusals(tmp_path: Path) -> None:
    g = _write_graph(tmp_path, {"step": 40, "est": 24, "law": 56, "expf": 8},
                     [("step", "est"), ("step", "law"), ("law", "expf"), ("est", "expf")])  # fmt: skip
    assert g.worst("step") == (40 + 56 + 8, ("step", "law", "expf"))
    rec = _write_graph(tmp_path, {"a": 8, "b": 8}, [("a", "b"), ("b", "a")])
    with pytest.raises(StackError, match="recursion: a -> b -> a"):
        rec.worst("a")
    ext = _write_graph(tmp_path, {"a": 8}, [("a", "memset")], extern=("memset",))
    with pytest.raises(StackError, match="memset: frame unknown"):
        ext.worst("a")
    ind = _write_graph(tmp_path, {"a": 8}, [("a", "__indirect_call")], extern=("__indirect_call",))
    with pytest.raises(StackError, match="indirect call"):
        ind.worst("a")


# ----------------------------------------------------------------------------- E2E image
@pytest.fixture(scope="module")
def e2e_build(tmp_path_factory: pytest.TempPathFactory) -> BoardBuild:
    _need(toolchain.check_board_tools)
    from tools.board.build import E2E_FIRMWARE, build

    return build(E2E_FIRMWARE, tmp_path_factory.mktemp("board-e2e"))


def test_e2e_image_links_clean_with_bounded_stack(e2e_build: BoardBuild) -> None:
    assert e2e_build.double_helpers() == []
    assert e2e_build.forbidden_symbols() == []
    assert e2e_build.library_ram_bytes() == 0
    stack, chain = e2e_build.worst_stack()
    assert chain[0] == "abs_e2e_p11_check" and "abs_e2e_check_sequence" in chain
    assert 0 < stack <= STACK_LIMIT_BYTES
    assert 0 < e2e_build.library_text_bytes() < e2e_build.image_text_bytes()


def test_emulated_e2e_check_matches_python(e2e_build: BoardBuild) -> None:
    """The ARM build of abs_e2e_p11_check, run in Unicorn, gives dbc.e2e's status for every frame."""
    _need(toolchain.check_unicorn)
    from tools.board.emulator import Board

    board = Board(e2e_build.elf, {n: s.address for n, s in e2e_build.symbols.items()})
    board.reset()
    rx_addr, frame_addr = e2e_build.address("board_e2e_rx"), e2e_build.address("board_e2e_frame")
    ref = e2e.P11Receiver(0x010, 8)
    rng = random.Random(11)
    counter = 0
    seen = set()
    for _ in range(300):
        buf = bytearray(rng.randbytes(8))
        counter = (counter + rng.choice((0, 1, 1, 1, 2, 3, 7))) % 15
        e2e.p11_protect(buf, 8, 0x010, counter)
        if rng.random() < 0.1:
            buf[rng.randrange(8)] ^= 1 << rng.randrange(8)  # corrupted on the bus
        board.write(frame_addr, bytes(buf))
        status, n = board.call("abs_e2e_p11_check", rx_addr, frame_addr, 8)
        assert status == ref.check(buf, 8)
        assert 0 < n < 200
        seen.add(status)
    assert {e2e.E2EStatus.OK, e2e.E2EStatus.WRONG_CRC, e2e.E2EStatus.REPEATED, e2e.E2EStatus.OK_SOME_LOST,
            e2e.E2EStatus.WRONG_SEQUENCE} <= seen  # fmt: skip


def test_emulator_reports_a_fault_with_its_address(e2e_build: BoardBuild) -> None:
    _need(toolchain.check_unicorn)
    from tools.board.emulator import EmulationError

    board = Board(e2e_build.elf, {n: s.address for n, s in e2e_build.symbols.items()})
    board.reset()
    with pytest.raises(EmulationError, match=r"UC_ERR_READ_UNMAPPED.* at pc=0x0800"):
        board.call("abs_e2e_p11_check", 0x4000_0000, e2e_build.address("board_e2e_frame"), 8)  # rx unmapped


class _HookRecorder:
    """Block and per-instruction hook events of one emulated call, in execution order."""

    def __init__(self, board: Board) -> None:
        import unicorn

        self.board = board
        self.events: list[tuple[str, int, int]] = []
        board.uc.hook_add(unicorn.UC_HOOK_BLOCK, lambda _uc, a, s, _u: self.events.append(("block", a, s)))
        board.uc.hook_add(unicorn.UC_HOOK_CODE, lambda _uc, a, _s, _u: self.events.append(("insn", a, 0)))

    def check(self, counted: int) -> int:
        """Assert ``counted`` == instructions of the executed blocks == hooked instructions + failed IT
        conditions; returns how many of the latter there were.  Clears the events."""
        from tools.board.emulator import thumb_instructions

        ev = self.events
        hooks = sum(1 for e in ev if e[0] == "insn")
        starts = [i for i, e in enumerate(ev) if e[0] == "block"]
        in_blocks = skipped = 0
        for j, i in enumerate(starts):
            _, addr, size = ev[i]
            stop = starts[j + 1] if j + 1 < len(starts) else len(ev)
            hooked = {a for kind, a, _ in ev[i + 1 : stop] if kind == "insn"}
            for off, in_it in thumb_instructions(self.board.read(addr, size)):
                in_blocks += 1
                if addr + off not in hooked:
                    assert in_it, f"0x{addr + off:08x} counted but not hooked, and not in an IT block"
                    skipped += 1
        assert counted == in_blocks == hooks + skipped
        ev.clear()
        return skipped


def test_block_count_equals_instruction_hooks_plus_skipped_it(e2e_build: BoardBuild) -> None:
    """Block counting (the fast mode) counts every instruction the per-instruction hook sees, plus
    exactly the IT-block instructions whose condition failed (Unicorn gives those no hook call)."""
    _need(toolchain.check_unicorn)
    from tools.board.emulator import Board

    board = Board(e2e_build.elf, {n: s.address for n, s in e2e_build.symbols.items()}, mode="block")
    board.reset()
    rec = _HookRecorder(board)
    rx, frame = e2e_build.address("board_e2e_rx"), e2e_build.address("board_e2e_frame")
    skipped_it = 0
    for k in range(40):
        buf = bytearray(8)
        buf[2] = k
        e2e.p11_protect(buf, 8, 0x010, (k * 2) % 15)  # every other counter lost: the OK_SOME_LOST path
        board.write(frame, bytes(buf))
        rec.events.clear()
        _, n = board.call("abs_e2e_p11_check", rx, frame, 8)
        skipped_it += rec.check(n)
    assert skipped_it > 0  # the comparison saw the case it is about


# ----------------------------------------------------------------------------- the core on the board
INSTRUCTIONS_LIMIT = 3000  # per 4-wheel step: under 2 % of a 1 ms period at 168 MHz (issue 11)


@pytest.fixture(scope="module")
def stop() -> RecordedStop:
    """One recorded stop: dry asphalt from 20 m/s, realistic sensing (sim.offline's loop, Python core)."""
    from tools.board.record import record_stop

    return record_stop("dry_asphalt", 20.0, sensing="realistic", seed=0)


@pytest.fixture(scope="module")
def core_image(stop: RecordedStop, tmp_path_factory: pytest.TempPathFactory) -> BoardBuild:
    _need(toolchain.check_board_tools)
    from tools.board.core import build_core

    return build_core(stop.params, tmp_path_factory.mktemp("board-core"))


@pytest.fixture(scope="module")
def core_replay(stop: RecordedStop, core_image: BoardBuild) -> Replay:
    _need(toolchain.check_unicorn)
    from tools.board.core import replay

    return replay(stop, core_image.elf.parent, core_image)


def test_core_image_has_no_double_helper_heap_or_stdio(core_image: BoardBuild) -> None:
    """The float build links no software double (__aeabi_d*), no malloc/free/printf, no errno (libm)."""
    assert core_image.double_helpers() == []
    assert core_image.forbidden_symbols() == []
    assert "abs_core_expf" in core_image.symbols and "expf" not in core_image.symbols
    assert core_image.library_ram_bytes() == 0  # no mutable globals: all memory is in the structs passed in
    assert 1000 < core_image.library_text_bytes() < 8192


def test_core_code_has_no_fused_multiply_add(core_image: BoardBuild) -> None:
    """-ffp-contract=off holds in the image: no vfma/vfms/vfnma/vfnms, whose single rounding would make the
    board compute other bits than the host float build (and than the reference's operation order)."""
    for func in ("abs_core_step", "abs_core_expf"):
        ops = core_image.mnemonics(func)
        assert {"vmul.f32", "vadd.f32"} <= set(ops)  # the disassembly was read
        fused = [op for op in ops if re.match(r"^vf[mn]", op)]
        assert fused == [], f"{func}: {fused}"


def test_core_worst_stack_is_bounded_and_non_recursive(core_image: BoardBuild) -> None:
    stack, chain = core_image.worst_stack()  # raises on recursion, function pointers, unknown frames
    assert chain[0] == "abs_core_step"
    assert 0 < stack <= STACK_LIMIT_BYTES, chain


def test_board_checks_catch_double_and_heap(tmp_path: Path) -> None:
    """The image checks are not vacuous: a double multiply, a malloc and mutable globals show up."""
    _need(toolchain.check_board_tools)
    from tools.board.build import FIRMWARE_DIR, Firmware, build

    bad = tmp_path / "bad.c"
    bad.write_text(textwrap.dedent("""\
        #include <stdlib.h>
        #include "board.h"
        volatile double board_x = 2.0;
        void *volatile board_p;
        void board_main(void) { board_idle(); }
        void board_tick_isr(void) { board_x = board_x * 1.5; board_p = malloc(8u); }
        void board_safe_state(void) { free(board_p); }
    """))
    image = build(Firmware("bad", library=(bad,), harness=(), include_dirs=(FIRMWARE_DIR,),
                           entry="board_tick_isr"), tmp_path / "out")  # fmt: skip
    assert "__aeabi_dmul" in image.double_helpers()
    assert {"malloc", "free"} <= set(image.forbidden_symbols())
    assert image.library_ram_bytes() >= 8 + 4  # board_x (.data) and board_p (.bss)


def test_core_instructions_per_step_on_a_recorded_stop(stop: RecordedStop, core_replay: Replay) -> None:
    """Executed instructions of abs_core_step (4 wheels) in Unicorn over every period of the stop."""
    counts = sorted(core_replay.instructions)
    assert len(counts) == len(stop.inputs) > 1000
    median = counts[len(counts) // 2]
    assert median <= INSTRUCTIONS_LIMIT
    assert counts[-1] <= INSTRUCTIONS_LIMIT
    # the stop exercised the law: most periods with ABS modulating, and those cost more than idle ones
    pairs = list(zip(core_replay.instructions, core_replay.outputs, strict=True))
    active = [n for n, o in pairs if any(o["modulate"])]
    idle = [n for n, o in pairs if not any(o["modulate"])]
    assert len(active) > len(stop.inputs) // 2 and idle
    assert min(active) > max(idle)
    # the long FPU operations (vdiv/vsqrt, 14 cycles) are counted apart: some in every active period
    assert all(0 <= d < n for d, n in zip(core_replay.divides, core_replay.instructions, strict=True))
    assert min(d for d, (_, o) in zip(core_replay.divides, pairs, strict=True) if any(o["modulate"])) > 0


def test_core_block_count_is_exact(stop: RecordedStop, core_image: BoardBuild) -> None:
    """On the core too: the block count is exact (hooked instructions + failed IT conditions), and the
    per-instruction mode gives the same outputs and divides."""
    _need(toolchain.check_unicorn)
    from tools.board.core import CoreBoard

    fast, slow = CoreBoard(core_image, mode="block"), CoreBoard(core_image, mode="code")
    rec = _HookRecorder(fast.board)
    skipped = 0
    for snap in stop.inputs[200:1400:20]:
        rec.events.clear()
        out_f, n_f = fast.step(snap)
        skipped += rec.check(n_f)
        out_s, n_s = slow.step(snap)
        assert out_f == out_s and fast.divides == slow.divides > 0
        assert n_s <= n_f
    assert skipped > 0  # the law's clamps are IT blocks: some conditions failed


def test_core_board_outputs_keep_the_invariant(stop: RecordedStop, core_replay: Replay) -> None:
    """The float32 board build, open loop on the stop's inputs: the output invariant holds every period
    and the valve modes equal the Python reference's (voltages differ by float rounding, docs/porting.md)."""
    p = stop.params
    prev = [0.0] * 4
    max_step = p.slew_rate_vps * p.period_s * (1 + 1e-6)
    for out, ref in zip(core_replay.outputs, stop.outputs, strict=True):
        for i, v in enumerate(out["voltage_v"]):
            assert p.voltage_min_v <= v <= p.voltage_max_v
            assert abs(v - prev[i]) <= max_step
            prev[i] = v
        assert out["modulate"] == ref["modulate"]
        assert abs(out["speed_estimate_mps"][0] - ref["speed_estimate_mps"][0]) < 1e-3


def test_emulated_stack_high_water_within_static_bound(stop: RecordedStop, core_image: BoardBuild) -> None:
    _need(toolchain.check_unicorn)
    from tools.board.core import CoreBoard

    board = CoreBoard(core_image)
    board.board.paint_stack()
    for snap in stop.inputs[::7]:
        board.step(snap)
    used = board.board.stack_high_water()
    assert 0 < used <= core_image.worst_stack()[0]


# ----------------------------------------------------------------------------- the PIEZO_AMP node
AMP_TICK_LIMIT = 3000  # instructions per amplifier tick with one ABS_PiezoCmd and the status frames


@pytest.fixture(scope="module")
def amp_build(tmp_path_factory: pytest.TempPathFactory) -> BoardBuild:
    _need(toolchain.check_board_tools)
    from tools.board.build import AMP_FIRMWARE, build

    return build(AMP_FIRMWARE, tmp_path_factory.mktemp("board-amp"))


def test_amp_image_links_clean_with_bounded_stack(amp_build: BoardBuild) -> None:
    """The amplifier node (safety logic, receive ring, E2E, board codec with the DBC tables) links with no
    software double, heap, stdio or errno, keeps no mutable state of its own, and has a bounded stack."""
    assert amp_build.double_helpers() == []
    assert amp_build.forbidden_symbols() == []
    assert amp_build.library_ram_bytes() == 0
    stack, chain = amp_build.worst_stack()
    assert chain[0] == "board_tick_isr"
    assert 0 < stack <= STACK_LIMIT_BYTES
    assert 0 < amp_build.library_text_bytes() < amp_build.image_text_bytes()


def test_hal_board_side_compiles_for_the_m4f(tmp_path: Path) -> None:
    """controller/c/abs_hal.h with the integrated board's side of it (firmware/board_hal.c) under the
    board flags (not an image: the node's side is not ported yet)."""
    _need(toolchain.check_board_tools)
    from tools.board.build import FIRMWARE_DIR, REPO, Firmware, _run, compile_flags

    fw = Firmware(name="hal", library=(), harness=(),
                  include_dirs=(REPO / "controller" / "c", REPO / "common" / "c",
                                REPO / "piezo_amp" / "c", REPO / "dbc" / "c", FIRMWARE_DIR),
                  defines=("AMP_SAFETY_REAL_FLOAT",))
    obj = tmp_path / "board_hal.o"
    _run([toolchain.require("arm-none-eabi-gcc"), *compile_flags(fw), "-c", str(FIRMWARE_DIR / "board_hal.c"),
          "-o", str(obj)])
    assert obj.stat().st_size > 0


FRAME_FMT = "<IIB8s3x"  # abs_can_frame_t on the M4F: id, timestamp_us, dlc, data[8], padding to 20 bytes


def test_emulated_amp_node_behaves_like_the_reference(amp_build: BoardBuild) -> None:
    """The amplifier board in Unicorn, fed ABS_PiezoCmd frames (some corrupted, then none) and ABS_Status
    frames (a discharge request, then none for more than 3 cycles), against the Python reference fed the
    same frames: the same output-stage set points (bits), valve modes, enable and discharge path every tick,
    the discharge and the fallback at the same ticks, and PIEZO_AmpStatus / PIEZO_AmpFault frames that
    decode to the reference's state (DISCHARGING included) and fault codes (a saturating channel
    included)."""
    _need(toolchain.check_unicorn)
    import math
    import struct

    from dbc.codec import Codec
    from dbc.codes import AmpFault
    from piezo_amp import safety
    from tools.board.emulator import Board

    board = Board(amp_build.elf, {n: s.address for n, s in amp_build.symbols.items()})
    board.reset()
    addr = amp_build.address
    ecu = Codec.from_path(backend="python")
    cmd, abs_status = ecu.message("ABS_PiezoCmd"), ecu.message("ABS_Status")
    amp_rx = Codec.from_path(backend="python")  # the reference amplifier's own decoder
    ref_cmd, ref_abs_status = amp_rx.message("ABS_PiezoCmd"), amp_rx.message("ABS_Status")
    i_req = abs_status.index("PzDischReq")
    status_rx, fault_rx = amp_rx.message("PIEZO_AmpStatus"), amp_rx.message("PIEZO_AmpFault")
    p, st, inp, out = safety.Params(), safety.State(), safety.Inputs(), safety.Outputs()
    safety.init(st, 0)
    dac = [0.0] * 4
    limit = [350.0, 100.0, 350.0, 350.0]
    board.write(addr("board_amp_stage_limit_v"), struct.pack("<4f", *limit))
    board.write(addr("board_amp_stage_fault"), bytes([0, AmpFault.SATURATION, 0, 0]))
    inp.stage_fault[:] = [0, AmpFault.SATURATION, 0, 0]
    inp.stage_limit_v[:] = limit
    volt_ix = [cmd.index(f"PzCmdVolt_{w}") for w in ("FL", "FR", "RL", "RR")]
    mode_ix = [cmd.index(f"VlvMode_{w}") for w in ("FL", "FR", "RL", "RR")]
    push_counts, tick_counts, fell_back_at = [], [], None
    statuses_seen = set()
    discharging = []
    for k in range(160):
        now = k * 1000
        if k < 90:
            for i in range(4):
                cmd.values[volt_ix[i]] = ((k * 37 + i * 91) % 900) * 0.9 - 400.0  # beyond the rails too
                cmd.values[mode_ix[i]] = float((k + i) % 3 != 0)
            cmd.pack_protected(cmd.values, cmd.buf)
            frame = bytearray(cmd.buf)
            if k % 11 == 4:
                frame[2] ^= 0x04  # corrupted on the bus
            board.write(addr("board_amp_rx_frame"),
                        struct.pack(FRAME_FMT, cmd.frame_id, now, 8, bytes(frame)))
            _, n = board.call("board_can_rx_isr")
            push_counts.append(n)
            status = ref_cmd.unpack(bytes(frame), 8, ref_cmd.values)
            statuses_seen.add(status)
            safety.on_command(p, st, status, [ref_cmd.values[j] for j in volt_ix],
                              [ref_cmd.values[j] >= 0.5 for j in mode_ix], now)
        if k < 50 and k % 10 == 5:  # ABS_Status after the command, requesting the discharge at 25..35
            abs_status.values[i_req] = 1.0 if 25 <= k <= 35 else 0.0
            abs_status.pack_protected(abs_status.values, abs_status.buf)
            board.write(addr("board_amp_rx_frame"), struct.pack(FRAME_FMT, abs_status.frame_id, now,
                                                                abs_status.length, bytes(abs_status.buf)))
            board.call("board_can_rx_isr")
            status = ref_abs_status.unpack(bytes(abs_status.buf), abs_status.length, ref_abs_status.values)
            safety.on_status(st, status, ref_abs_status.values[i_req] >= 0.5)
        board.write(addr("board_amp_time_us"), struct.pack("<I", now))
        _, n = board.call("board_tick_isr")
        tick_counts.append(n)
        inp.now_us = now
        safety.step(p, st, inp, out)
        for i in range(4):
            f32 = struct.unpack("<f", struct.pack("<f", out.voltage_v[i]))[0]
            dac[i] = struct.unpack("<f", struct.pack("<f", safety.limit_command(f32, dac[i], -350.0, 350.0,
                                                                                 limit[i])))[0]
        got_dac = list(struct.unpack("<4f", board.read(addr("board_amp_dac_v"), 16)))
        assert got_dac == dac, k
        assert list(board.read(addr("board_amp_modulate"), 4)) == [int(m) for m in out.modulate], k
        assert board.read(addr("board_amp_enable"), 1)[0] == int(out.enable), k
        assert board.read(addr("board_amp_discharge"), 1)[0] == int(out.discharge), k
        discharging.append(out.discharge)
        if not out.enable and fell_back_at is None:
            fell_back_at = k
        n_tx = board.read(addr("board_amp_tx_count"), 1)[0]
        assert n_tx == (2 if k % 10 == 0 else 0)
        if n_tx:
            raw = board.read(addr("board_amp_tx"), 40)
            s_id, _, s_dlc, s_data = struct.unpack(FRAME_FMT, raw[:20])
            f_id, _, f_dlc, f_data = struct.unpack(FRAME_FMT, raw[20:])
            assert (s_id, s_dlc, f_id, f_dlc) == (status_rx.frame_id, 8, fault_rx.frame_id, 6)
            assert status_rx.unpack(s_data[:8], 8, status_rx.values) in (0x00, 0x04)
            assert fault_rx.unpack(f_data[:6], 6, fault_rx.values) in (0x00, 0x04)
            assert status_rx.values[status_rx.index("PzAmpState")] == out.amp_state
            codes = [fault_rx.values[fault_rx.index(f"PzFault_{w}")] for w in ("FL", "FR", "RL", "RR")]
            assert codes == out.fault
    assert {0x00, 0x02} <= statuses_seen  # good and corrupted frames both reached the board
    assert fell_back_at == 89 + 51  # last command at tick 89, silence beyond 50 ms
    # requested from the first accepted command after the status at 25 (tick 27: the one at 26 is corrupted)
    # to the one at 45 (withdrawn by the status at 45); from the 31st accepted command after that status (tick
    # 79: the commands at 48, 59 and 70 are corrupted) the heartbeat is lost: discharging until the fallback
    on = [k for k, d in enumerate(discharging) if d]
    assert on == [*range(27, 46), *range(79, 140)], ([k for k in on if k - 1 not in on],
                                                     [k for k in on if k + 1 not in on])
    assert max(tick_counts) <= AMP_TICK_LIMIT and max(push_counts) < 100
    assert not math.isnan(sum(dac))


# ----------------------------------------------------------------------------- MISRA
def test_misra_addon_reports_a_known_violation(tmp_path: Path) -> None:
    """The addon really runs (a broken addon must not look like a clean run)."""
    _need_cppcheck()
    src = tmp_path / "bad.c"
    src.write_text(textwrap.dedent("""\
        int bad(int x);
        int bad(int x)
        {
            if (x > 0) {
                goto out;
            }
            x = 1;
        out:
            return x;
        }
    """))
    rules = {f.rule for f in misra.run([src], suppressions=None)}
    assert "misra-c2012-15.1" in rules  # goto


def test_misra_suppressions_are_documented() -> None:
    """Every deviation in misra_suppressions.txt has its row, with a reason, in docs/porting.md."""
    listed = {(d.rule, d.path) for d in misra.read_deviations()}
    text = (ROOT / "docs" / "porting.md").read_text()
    section = text.split("### MISRA C:2012 deviations", 1)[1].split("\n#", 1)[0]
    rows = re.findall(r"^\| `(misra-c2012-[\d.]+)` \| `([^`]+)` \| (.+?) \|$", section, re.MULTILINE)
    documented = {(rule, path) for rule, path, _ in rows}
    assert listed == documented
    assert all(len(reason.strip()) > 20 for _, _, reason in rows)


def test_misra_clean_except_listed_deviations() -> None:
    """cppcheck + MISRA C:2012 over the board's C: no finding outside the deviations list, and no
    deviation in the list that no longer occurs (cppcheck reports those as unmatchedSuppression)."""
    _need_cppcheck()
    findings = misra.run(misra.SOURCES, misra.INCLUDES, misra.DEFINES)
    assert findings == [], f"{misra.version()}:\n" + "\n".join(map(str, findings))


# ----------------------------------------------------------------------------- bench.c_core and host parity
def _need_host_f32() -> None:
    from controller.core import backend

    if not (backend.available("c") and backend.available("c_f32")):
        reason = f"host core extensions not built: {backend.BACKEND_REASON}"
        if toolchain.in_ci():
            pytest.fail(reason + " -- CI=true: pip install -e . must build them")
        pytest.skip(reason)


def test_board_and_host_float32_builds_compute_the_same_bits(stop: RecordedStop, core_replay: Replay) -> None:
    """The emulated Cortex-M4F image and the host float32 extension (same C, real_t = float, the project's
    expf) give the same output bits for every period of the recorded stop."""
    _need_host_f32()
    import struct

    from controller.core import backend
    from tools.board.record import OUTPUT_FIELDS, apply, snapshot

    f32 = backend.core("c_f32")
    p, st, inp, out = f32.params(stop.params), f32.State(), f32.Inputs(), f32.Outputs()

    def bits(s: dict) -> bytes:
        return b"".join(struct.pack(f"<{n}{k}", *s[name]) for name, k, n in OUTPUT_FIELDS)

    for k, (snap, arm) in enumerate(zip(stop.inputs, core_replay.outputs, strict=True)):
        apply(snap, inp)
        f32.step(p, st, inp, out)
        assert bits(arm) == bits(snapshot(out, OUTPUT_FIELDS)), f"period {k}"


def test_board_struct_layout_equals_host_float32_layout(core_image: BoardBuild) -> None:
    """The emulator fills every input field the C struct has, at the offsets the host float build uses
    (a field added to abs_core_inputs_t without the emulator knowing it would fail here)."""
    _need_host_f32()
    _need(toolchain.check_unicorn)
    from controller.core import backend
    from tools.board.core import CoreBoard
    from tools.board.record import INPUT_FIELDS, OUTPUT_FIELDS

    host = backend.core("c_f32").module.layout()
    board = CoreBoard(core_image)
    for key, fields, offsets, sym in (("inputs", INPUT_FIELDS, board.input_offsets, "board_core_inputs"),
                                      ("outputs", OUTPUT_FIELDS, board.output_offsets, "board_core_outputs")):
        size, host_fields = host[key]
        assert [(n, off, c) for n, off, _k, c in host_fields] == [
            (name, off, count) for (name, _kind, count), off in zip(fields, offsets, strict=True)
        ]
        assert core_image.symbols[sym].size == size


def test_bench_c_core_quick(tmp_path: Path) -> None:
    _need(toolchain.check_board_tools, toolchain.check_unicorn)
    _need_host_f32()
    import json

    from bench import c_core

    out = tmp_path / "c_core.json"
    assert c_core.main(["--quick", "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    keys = ("runs", "double_bit_identical_runs", "float32_max_distance_rel", "float32_max_slip_rms_abs",
            "m4f_text_bytes", "m4f_stack_bytes", "m4f_instructions_per_step_median",
            "m4f_instructions_per_step_max", "m4f_double_helpers")
    assert all(k in r for k in keys)
    assert r["runs"] == 2 and r["double_bit_identical_runs"] == 2
    # float32 is really another arithmetic (not the double build twice), and within the goals
    assert 0.0 < r["float32_max_distance_rel"] <= c_core.DISTANCE_REL_GOAL
    assert 0.0 < r["float32_max_slip_rms_abs"] <= c_core.SLIP_RMS_GOAL
    assert r["m4f_double_helpers"] == []
    assert 0 < r["m4f_stack_bytes"] <= STACK_LIMIT_BYTES
    median, worst = r["m4f_instructions_per_step_median"], r["m4f_instructions_per_step_max"]
    assert 0 < median <= worst <= INSTRUCTIONS_LIMIT
    assert r["m4f_host_f32_identical_periods"] == r["m4f_periods"] == 1500
    # the whole node (tests/test_board_node.py has its behaviour): a 10 m/s stop, within the goals
    assert r["m4f_node_periods"] > 500 and r["m4f_node_double_helpers"] == []
    node_median = r["m4f_node_instructions_per_cycle_median"]
    node_max = r["m4f_node_instructions_per_cycle_max"]
    assert 0 < node_median <= node_max <= 20_000
    assert 0 < r["m4f_node_text_bytes"] <= 32 * 1024 and 0 < r["m4f_node_static_ram_bytes"] <= 8 * 1024
    assert 0 < r["m4f_node_stack_high_water_bytes"] <= r["m4f_node_stack_bytes"] <= 1024


def test_cli_build_emulate_misra(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _need(toolchain.check_board_tools, toolchain.check_unicorn, _need_cppcheck)
    from tools.board.__main__ import main

    assert main(["build", "--out", str(tmp_path)]) == 0
    assert main(["emulate", "--road", "wet_asphalt", "--speed", "10"]) == 0
    assert main(["misra"]) == 0
    text = capsys.readouterr().out
    assert "worst stack" in text and "abs_core_step" in text and "median" in text
    assert "amp stack" in text and "board_tick_isr" in text
    assert "0 finding(s)" in text


# ----------------------------------------------------------------------------- CI installs the tools
def _fake_tools(tmp: Path, installed: set[str], uid: int = 0) -> tuple[Path, Path]:
    """A PATH dir with dpkg-query/apt-get/id stand-ins that log their calls to ``log``."""
    bin_dir = tmp / "bin"
    bin_dir.mkdir()
    log = tmp / "calls.log"
    inst = " ".join(sorted(installed))
    scripts = {
        "dpkg-query": f'for p in {inst}; do [ "$p" = "${{@: -1}}" ] && printf "install ok installed" '
                      "&& exit 0; done; exit 1",
        "apt-get": f'echo "apt-get $*" >> {log}',
        "id": f"echo {uid}",
    }  # fmt: skip
    for name, body in scripts.items():
        p = bin_dir / name
        p.write_text(f"#!/bin/bash\n{body}\n")
        p.chmod(0o755)
    return bin_dir, log


BOARD_PACKAGES = {"gcc-arm-none-eabi", "libnewlib-arm-none-eabi", "cppcheck"}


@pytest.mark.parametrize("installed", [BOARD_PACKAGES, {"cppcheck"}], ids=["all-installed", "two-missing"])
def test_ci_installs_only_missing_board_packages(tmp_path: Path, installed: set[str]) -> None:
    import os
    import subprocess

    bin_dir, log = _fake_tools(tmp_path, installed)
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ['PATH']}"}
    res = subprocess.run([str(ROOT / ".ci" / "board-tools")], env=env, capture_output=True, text=True,
                         timeout=30)
    assert res.returncode == 0, res.stderr
    calls = log.read_text().splitlines() if log.exists() else []
    missing = sorted(BOARD_PACKAGES - installed)
    if not missing:
        assert calls == []  # idempotent and fast: nothing to do, apt-get never runs
    else:
        assert calls[0] == "apt-get update -q"
        assert calls[1].startswith("apt-get install -y -q --no-install-recommends ")
        assert sorted(calls[1].split()[5:]) == missing
    # .ci/run calls it, then exactly the README's test command
    run = (ROOT / ".ci" / "run").read_text()
    readme_cmd = ("python3 -m venv .venv && .venv/bin/pip install -q -e '.[test]' && "
                  ".venv/bin/python -m pytest")
    assert readme_cmd in (ROOT / "README.md").read_text()
    assert run.index(".ci/board-tools") < run.index(readme_cmd)
