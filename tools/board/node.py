"""The whole ECU node (controller/c) on the emulated board, and its calibration headers.

``abs_node_board.c`` (the node's side of abs_hal.h around one static ``abs_node_t``) includes two
generated ``const`` headers: ``abs_core_params.h`` (:mod:`controller.core.gen_params`) and
``abs_safety_params.h``, the monitors' calibration and the receive timeouts from the DBC cycle times
(:func:`render_safety_params_header`, hexadecimal literals: exact for ``real_t`` = double, rounded to
nearest for float, as the core's header); ``abs_node_init`` runs that one calibration.  ``abs-ecu-c`` (the
host build, double) starts the same node with ``abs_node_board_init`` and ``abs-ecu``'s whole table
(:func:`render_posix_calibration_header`: ``controller/c/posix/abs_ecu_calibration.h``, target adaptive /
paper x road x sensing, each entry ``EcuConfig(target_mode=...).calibration(road, ideal)``, the entries the
host C node ``controller._cnode`` is packed with).  Both files in ``controller/c/posix`` are kept in the
tree; ``python -m tools.board.node`` rewrites them and tests/test_ecu_c.py checks they are current.

:func:`build_node` builds the node in the board configuration (``real_t`` = float) with the integrated
board's HAL (``firmware/board_hal.c``, the amplifier side's safety behind ``abs_hal_piezo_write``) and
``firmware/board_node.c`` (CAN RX ISR and 1 kHz tick) around it. :func:`cycle_instructions` replays the
plant frames of recorded stops through the image in Unicorn: per period, every frame through the RX ISR,
then the tick (drain, supervision, step, encode, transmit).
"""

from __future__ import annotations

import argparse
import struct
import sys
from dataclasses import dataclass
from pathlib import Path

from controller.core import gen_params
from controller.core.params import ControllerParams
from controller.safety.backend import PARAM_FIELDS, param_values
from tools.board.build import FIRMWARE_DIR, REPO, BoardBuild, Firmware, build
from tools.board.safety import rx_timeouts_ns

NODE_DIR = REPO / "controller" / "c"
POSIX_SAFETY_HEADER = NODE_DIR / "posix" / "abs_safety_params.h"
POSIX_CALIBRATION_HEADER = NODE_DIR / "posix" / "abs_ecu_calibration.h"
#: abs-ecu's --target choices, in the table's first index order (abs_node_board_calibration_t.paper_target)
POSIX_TARGETS = ("adaptive", "paper")
SAFETY_DIR = REPO / "controller" / "safety" / "c"
CORE_DIR = REPO / "controller" / "core" / "c"
DBC_DIR = REPO / "dbc" / "c"
COMMON_DIR = REPO / "common" / "c"
AMP_DIR = REPO / "piezo_amp" / "c"
#: the node's library: what the board links for the ECU node (measured: flash, static RAM, stack)
NODE_SOURCES = (
    NODE_DIR / "abs_node_board.c", NODE_DIR / "abs_node.c", NODE_DIR / "abs_shell.c",
    *(SAFETY_DIR / f"{m}.c" for m in ("abs_rx", "abs_dtc", "abs_monitors", "abs_modes", "abs_supervisor")),
    CORE_DIR / "abs_core.c", CORE_DIR / "abs_expf.c",
    DBC_DIR / "abs_codec.c", DBC_DIR / "abs_piezo_tables.c", DBC_DIR / "abs_e2e.c",
    COMMON_DIR / "abs_rx_ring.c",
)  # fmt: skip
#: the integrated board around it: its HAL (with the amplifier side's own safety) and the application
HARNESS = (FIRMWARE_DIR / "board_node.c", FIRMWARE_DIR / "board_hal.c", AMP_DIR / "amp_safety.c")
BOARD_DEFINES = ("ABS_CORE_REAL_FLOAT", "ABS_CODEC_REAL_FLOAT", "AMP_SAFETY_REAL_FLOAT")
TICK = "board_tick_isr"
NODE_TICK = "abs_node_tick"
RX_ISR = "board_can_rx_isr"
FRAME_FMT = "<IIB8s3x"  # abs_can_frame_t on the M4F: id, timestamp_us, dlc, data[8], padding (20 bytes)


# ----------------------------------------------------------------------------- calibration header
def _literals(params: ControllerParams, real_float: bool) -> list[str]:
    out = []
    for name, value in zip(PARAM_FIELDS, param_values(params), strict=True):
        lit = gen_params._literal(name, value, real_float)  # the core header's literals: one rounding rule
        out.append(f"    {lit}, /* {name} */")
    return out


def render_safety_params_header(params: ControllerParams, command: str) -> str:
    """``abs_safety_params.h`` for both builds: ``ABS_SAFETY_PARAMS`` (the monitors' calibration, in
    :data:`controller.safety.backend.PARAM_FIELDS` order) and ``ABS_SAFETY_RX_TIMEOUT_NS`` (ns per slot)."""
    timeouts = ", ".join(str(t) for t in rx_timeouts_ns())
    return "\n".join([
        "/*",
        " * abs_safety_params.h - calibration of the monitors, receive timeouts. GENERATED, do not edit:",
        f" * {command}",
        " *",
        " * From controller.core.params.ControllerParams through controller.safety.backend.param_values, and",
        " * the DBC cycle times (controller.safety.rx.timeout_for_cycle_s): hexadecimal literals, exact for",
        " * real_t = double, rounded to nearest for real_t = float (ABS_CORE_REAL_FLOAT).",
        " * Include in the one C file that sets up the node (abs_node_board.c).",
        " */",
        "#ifndef ABS_SAFETY_PARAMS_H",
        "#define ABS_SAFETY_PARAMS_H",
        "",
        '#include "abs_monitors.h"',
        '#include "abs_rx.h"',
        "",
        "#if ABS_CORE_REAL_IS_FLOAT",
        "static const abs_safety_params_t ABS_SAFETY_PARAMS = {",
        *_literals(params, True),
        "};",
        "#else",
        "static const abs_safety_params_t ABS_SAFETY_PARAMS = {",
        *_literals(params, False),
        "};",
        "#endif",
        "",
        f"static const int64_t ABS_SAFETY_RX_TIMEOUT_NS[ABS_RX_MAX_SLOTS] = {{{timeouts}}};",
        "",
        "#endif /* ABS_SAFETY_PARAMS_H */",
        "",
    ])  # fmt: skip


POSIX_COMMAND = "python -m tools.board.node (abs-ecu's calibrations, EcuConfig at 1 kHz)"


def posix_calibration() -> ControllerParams:
    """``abs_node_init``'s monitors' calibration in abs-ecu-c's build (``abs_safety_params.h``): what
    ``abs-ecu`` (``EcuConfig()``) starts with, dry asphalt and realistic sensing, SIM_Control's defaults.
    abs-ecu-c itself starts with ``abs_node_board_init`` on :func:`posix_calibration_table`."""
    from controller.core.params import Road
    from controller.node import EcuConfig
    from dbc.codes import SensingMode

    return EcuConfig().params_for(int(Road.DRY_ASPHALT), int(SensingMode.REALISTIC))


def posix_calibration_table() -> list[tuple[str, int, bool, ControllerParams]]:
    """abs-ecu-c's calibrations in the order of ``ABS_ECU_CALIBRATION[target][road][ideal]``: what abs-ecu's
    node uses for each ``--target``, road and sensing (:meth:`controller.node.EcuConfig.calibration`)."""
    from controller.core.params import ROAD_CALIBRATIONS, Road
    from controller.node import EcuConfig

    roads = sorted(int(r) for r in ROAD_CALIBRATIONS)
    assert roads == list(range(len(roads))), roads  # the C table's road index is the Road value
    return [(t, r, ideal, EcuConfig(target_mode=t).calibration(Road(r), ideal))
            for t in POSIX_TARGETS for r in roads for ideal in (False, True)]


def _designated(params: ControllerParams) -> list[str]:
    """The monitors' calibration as designated initializer lines (``abs_safety_params_t`` is flat: the leaf
    of each :data:`PARAM_FIELDS` path), double literals."""
    return [f"                    .{name.rpartition('.')[2]} = {gen_params._literal(name, value, False)},"
            for name, value in zip(PARAM_FIELDS, param_values(params), strict=True)]


def render_posix_calibration_header() -> str:
    """``controller/c/posix/abs_ecu_calibration.h``: ``ABS_ECU_CALIBRATION``, abs-ecu's calibration table
    as ``abs_node_calibration_t`` (core and monitors), double only (the host build; exact literals)."""
    from controller.core.params import Road

    table = posix_calibration_table()
    n_roads = len(table) // (2 * len(POSIX_TARGETS))
    lines = []
    for i, (target, road, ideal, p) in enumerate(table):
        if i % (2 * n_roads) == 0:
            lines.append("    {" + f" /* target {target} */")
        if i % 2 == 0:
            lines.append("        {" + f" /* {Road(road).name.lower()} */")
        core = gen_params._initializer(p, False, "                ")[1:-1]  # the braces' contents
        lines += [f"            {{ /* {'ideal' if ideal else 'realistic'} sensing */",
                  "                .core = {", *core, "                },",
                  "                .safety = {", *_designated(p),
                  "                },", "            },"]
        if i % 2 == 1:
            lines.append("        },")
        if i % (2 * n_roads) == 2 * n_roads - 1:
            lines.append("    },")
    return "\n".join([
        "/*",
        " * abs_ecu_calibration.h - abs-ecu-c's calibration table. GENERATED, do not edit:",
        f" * {POSIX_COMMAND}",
        " *",
        " * ABS_ECU_CALIBRATION[target][road][ideal]: target 0 adaptive / 1 paper (abs-ecu --target), road",
        " * Road.DRY_ASPHALT .. WET_JENNITE, ideal 0 realistic / 1 ideal sensing; each entry",
        " * controller.node.EcuConfig(target_mode=...).calibration(road, ideal) (the core's fields through",
        " * controller.core.backend.param_values, the monitors' through",
        " * controller.safety.backend.param_values): hexadecimal literals, exact for real_t = double.",
        " * Include in abs_ecu_node.c only.",
        " */",
        "#ifndef ABS_ECU_CALIBRATION_H",
        "#define ABS_ECU_CALIBRATION_H",
        "",
        '#include "abs_node.h"',
        "",
        "#if ABS_CORE_REAL_IS_FLOAT",
        "#error \"abs_ecu_calibration.h: the host build of abs-ecu-c is real_t = double\"",
        "#endif",
        "",
        f"static const abs_node_calibration_t ABS_ECU_CALIBRATION[{len(POSIX_TARGETS)}][{n_roads}][2] = {{",
        *lines,
        "};",
        "",
        "#endif /* ABS_ECU_CALIBRATION_H */",
        "",
    ])  # fmt: skip


def posix_headers() -> dict[Path, str]:
    """What ``controller/c/posix``'s generated headers must hold: ``abs_safety_params.h`` (the receive
    timeouts, and ``abs_node_init``'s default monitors' calibration) and ``abs_ecu_calibration.h``."""
    return {POSIX_SAFETY_HEADER: render_safety_params_header(posix_calibration(), POSIX_COMMAND),
            POSIX_CALIBRATION_HEADER: render_posix_calibration_header()}


# ----------------------------------------------------------------------------- board image
def node_firmware(gen_dir: Path) -> Firmware:
    return Firmware(
        name="node",
        library=NODE_SOURCES,
        harness=HARNESS,
        # gen_dir first: its abs_core_params.h / abs_safety_params.h win over the tree's defaults
        include_dirs=(gen_dir, NODE_DIR, SAFETY_DIR, CORE_DIR, DBC_DIR, COMMON_DIR, AMP_DIR, FIRMWARE_DIR),
        defines=BOARD_DEFINES,
        entry=TICK,
        # the node's array clears stay loops: a memset call would be newlib code outside the stack bound
        library_flags=("-fno-tree-loop-distribute-patterns",),
    )


def build_node(params: ControllerParams, out_dir: Path) -> BoardBuild:
    """Build the board image of the ECU node calibrated with ``params`` into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    what = "tools.board.node.build_node (calibration of the image)"
    (out_dir / "abs_core_params.h").write_text(gen_params.render(params, what))
    (out_dir / "abs_safety_params.h").write_text(render_safety_params_header(params, what))
    return build(node_firmware(out_dir), out_dir)


@dataclass(slots=True)
class Period:
    """One emulated period: instructions of the RX ISR calls and of the node's tick, the frames queued."""

    rx_instructions: int
    tick_instructions: int
    sent: list[tuple[int, bytes]]

    @property
    def instructions(self) -> int:
        """The node's period: its frames received (ISR), supervision, step, encode, transmit."""
        return self.rx_instructions + self.tick_instructions


class NodeBoard:
    """The node image in the emulator: frames into the RX ISR, ticks, the frames the tick queued.

    Per period: ``board_hal_time_us`` = the period's time, each frame written into the controller's
    receive register and ``board_can_rx_isr`` called, then ``abs_node_tick`` (the node's whole cycle),
    then ``board_hal_amp_tick`` (the output stages' own timer, not counted: not the node's work). The
    mailboxes are emptied before each tick (the bus sent last period's frames).
    """

    def __init__(self, image: BoardBuild, reset_cause: str = "power_on") -> None:
        """``reset_cause``: the reset the start-up follows (RCC_CSR's flags, :meth:`Board.set_reset_flags`):
        ``power_on`` (a fresh board) or ``watchdog``."""
        from tools.board.emulator import Board

        self.image = image
        self.board = Board(image.elf, {n: s.address for n, s in image.symbols.items()})
        self.board.set_reset_flags(reset_cause)
        self.addr = image.address
        self.now_us = 0
        self._set_time()
        self.board.reset()

    def _set_time(self) -> None:
        self.board.write(self.addr("board_hal_time_us"), struct.pack("<I", self.now_us & 0xFFFFFFFF))

    def period(self, frames: list[tuple[int, bytes, int]], period_us: int = 1000) -> Period:
        """Frames ``(id, data, dlc)`` through the RX ISR at the period's time, then the tick."""
        b, addr = self.board, self.addr
        self._set_time()
        rx = 0
        for fid, data, dlc in frames:
            frame = struct.pack(FRAME_FMT, fid, 0, dlc, bytes(data).ljust(8, b"\0"))  # the ISR stamps it
            b.write(addr("board_node_rx_frame"), frame)
            rx += b.call(RX_ISR)[1]
        b.write(addr("board_hal_mailbox_used"), struct.pack("<I", 0))
        tick = b.call(NODE_TICK)[1]
        used = struct.unpack("<I", b.read(addr("board_hal_mailbox_used"), 4))[0]
        raw = b.read(addr("board_hal_mailbox"), 20 * used)
        sent = []
        for i in range(used):
            fid, _, dlc, data = struct.unpack_from(FRAME_FMT, raw, 20 * i)
            sent.append((fid, bytes(data[:dlc])))
        b.call("board_hal_amp_tick")
        self.now_us += period_us
        return Period(rx, tick, sent)


@dataclass(slots=True)
class RecordedStop:
    """A stop closed over the Python ECU (:mod:`sim.codec_loop`): per period the plant's frames, and the
    reference node's ``ABS_PiezoCmd`` payload, mode and discharge request (a change sends ``ABS_Status``)."""

    road: str
    speed_mps: float
    frames: list[list[tuple[int, bytes, int]]]
    cmds: list[bytes]
    modes: list[int]
    discharges: list[int]


def record_stop(road: str, speed_mps: float, sensing: str = "realistic", seed: int = 0) -> RecordedStop:
    """Run the stop in-process through the codec and keep what the board replay needs."""
    from plant_sim.runtime import Scenario
    from sim import codec_loop

    frames: list[list[tuple[int, bytes, int]]] = []
    modes: list[int] = []
    discharges: list[int] = []
    cmds: list[bytes] = []

    def keep(_k: int, node: object, plant_run: object) -> None:
        frames.append(plant_run.outgoing())  # type: ignore[attr-defined]  # the period's frames, still held
        modes.append(int(node.mode))  # type: ignore[attr-defined]
        discharges.append(int(node.discharge))  # type: ignore[attr-defined]

    codec_loop.run(Scenario(road=road, initial_speed_mps=speed_mps, sensing=sensing, seed=seed), trace=cmds,
                   observer=keep)
    return RecordedStop(road, speed_mps, frames, cmds, modes, discharges)


def replay_stop(image: BoardBuild, stop: RecordedStop) -> tuple[list[Period], int]:
    """Every period of ``stop`` through the image; returns the periods and the stack high water (bytes
    below the initial SP written by any RX ISR or tick call: each call starts on a fresh stack)."""
    nb = NodeBoard(image)
    nb.board.paint_stack()
    periods = [nb.period(f) for f in stop.frames]
    return periods, nb.board.stack_high_water()


def metrics(roads: tuple[str, ...] = ("dry_asphalt",), speed_mps: float = 20.0,
            out_dir: Path | None = None) -> dict[str, object]:
    """``m4f_node_*`` of bench.c_core: one image per road (its calibration: ``abs-ecu``'s for the road,
    realistic sensing), the recorded stop of that road replayed through it."""
    import tempfile

    from controller.core.params import Road
    from controller.node import EcuConfig
    from dbc.codes import SensingMode

    per_stop = []
    counts: list[int] = []
    high_water = 0
    image = None
    with tempfile.TemporaryDirectory(prefix="board-node-") as tmp:
        root = out_dir or Path(tmp)
        for road in roads:
            params = EcuConfig().params_for(int(Road[road.upper()]), int(SensingMode.REALISTIC))
            image = build_node(params, root / road)
            stop = record_stop(road, speed_mps)
            periods, hw = replay_stop(image, stop)
            high_water = max(high_water, hw)
            n = [p.instructions for p in periods]
            counts += n
            per_stop.append({"road": road, "v0_mps": speed_mps, "periods": len(n),
                             "instructions_median": sorted(n)[len(n) // 2], "instructions_max": max(n),
                             "rx_isr_instructions_max": max(p.rx_instructions for p in periods),
                             "tick_instructions_max": max(p.tick_instructions for p in periods)})
        assert image is not None
        rx_stack, _ = image.worst_stack(RX_ISR)
        tick_stack, tick_chain = image.worst_stack(NODE_TICK)
        return {
            "m4f_node_instructions_per_cycle_max": max(counts),
            "m4f_node_instructions_per_cycle_median": sorted(counts)[len(counts) // 2],
            "m4f_node_text_bytes": image.library_text_bytes(),
            "m4f_node_static_ram_bytes": image.library_ram_bytes(),
            "m4f_node_stack_bytes": tick_stack,
            "m4f_node_stack_chain": list(tick_chain),
            "m4f_node_stack_high_water_bytes": high_water,
            "m4f_node_rx_isr_stack_bytes": rx_stack,
            "m4f_node_image_text_bytes": image.image_text_bytes(),
            "m4f_node_double_helpers": image.double_helpers(),
            "m4f_node_forbidden_symbols": image.forbidden_symbols(),
            "m4f_node_periods": len(counts),
            "m4f_node_stops": per_stop,
        }


def misra_findings() -> list[object]:
    """cppcheck + MISRA C:2012 over the board's C, the node's own files (``abs_node.c``, ``abs_shell.c``,
    ``abs_node_board.c``) among them since they joined ``tools.board.misra.SOURCES``, in the board
    configuration, against the project's deviations: every finding (none when clean)."""
    from tools.board import misra

    return list(misra.run(misra.SOURCES, misra.INCLUDES, misra.DEFINES))


def main(argv: list[str] | None = None) -> int:
    """``python -m tools.board.node [--misra]``: rewrite abs-ecu-c's calibration headers in
    controller/c/posix; ``--misra``: instead, list cppcheck's MISRA findings of the board's C with the
    node's files (CI list)."""
    ap = argparse.ArgumentParser(prog="python -m tools.board.node", description=main.__doc__)
    ap.add_argument("--misra", action="store_true",
                    help="list the MISRA findings of the board's C with the node's files; exit 1 if any")
    args = ap.parse_args(argv)
    if args.misra:
        found = misra_findings()
        for f in found:
            print(f)
        print(f"{len(found)} finding(s) in the board's C with the node's files")
        return 1 if found else 0
    for path, text in posix_headers().items():
        path.write_text(text)
        print(f"wrote {path.relative_to(REPO)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
