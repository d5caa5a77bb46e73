"""The controller core on the emulated board: its image, and a replay of a recorded stop through it.

:func:`build_core` writes the board's const calibration header for a :class:`ControllerParams`
(:mod:`controller.core.gen_params`), builds
``controller/core/c/abs_core.c`` + ``abs_expf.c`` in the board configuration (``real_t`` = ``float``:
``-DABS_CORE_REAL_FLOAT``) with ``firmware/board_core.c`` around it, and links the image.
:class:`CoreBoard` runs that image in Unicorn: each :meth:`CoreBoard.step` writes one period's inputs
into ``board_core_inputs`` (at the offsets the image itself reports, ``board_core_inputs_layout``),
calls ``abs_core_step`` and reads ``board_core_outputs`` back, with the instructions it executed.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

from controller.core import gen_params
from controller.core.params import ControllerParams
from tools.board.build import FIRMWARE_DIR, REPO, BoardBuild, Firmware, build
from tools.board.emulator import Board
from tools.board.record import INPUT_FIELDS, OUTPUT_FIELDS, RecordedStop, Snapshot

CORE_DIR = REPO / "controller" / "core" / "c"
CORE_SOURCES = (CORE_DIR / "abs_core.c", CORE_DIR / "abs_expf.c")
BOARD_DEFINES = ("ABS_CORE_REAL_FLOAT",)
STEP = "abs_core_step"
FP_LONG_OPS = ("vdiv", "vsqrt")


# ----------------------------------------------------------------------------- calibration header
def write_params_header(params: ControllerParams, path: Path) -> None:
    """Board's const calibration header ``abs_core_params.h`` (:mod:`controller.core.gen_params`)."""
    path.write_text(gen_params.render(params, "tools.board.core.build_core (calibration of the stop)"))


def core_firmware(gen_dir: Path) -> Firmware:
    return Firmware(
        name="core",
        library=CORE_SOURCES,
        harness=(FIRMWARE_DIR / "board_core.c",),
        include_dirs=(gen_dir, CORE_DIR, FIRMWARE_DIR),  # gen_dir first: its abs_core_params.h wins
        defines=BOARD_DEFINES,
        entry=STEP,
    )


def build_core(params: ControllerParams, out_dir: Path) -> BoardBuild:
    """Build the board image of the core calibrated with ``params`` into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    write_params_header(params, out_dir / "abs_core_params.h")
    return build(core_firmware(out_dir), out_dir)


# ----------------------------------------------------------------------------- emulated core
class CoreBoard:
    """The core image in the emulator: write inputs, step, read outputs."""

    def __init__(self, image: BoardBuild, mode: str = "block") -> None:
        self.image = image
        # the FPU's divide and square root take 14 cycles each on the M4 (1 for most others): counted apart
        self.board = Board(image.elf, {n: s.address for n, s in image.symbols.items()},
                           mode=mode, watch=image.addresses_of(FP_LONG_OPS))
        self.board.reset()
        self.divides = 0
        self._in = image.address("board_core_inputs")
        self._out = image.address("board_core_outputs")
        self._args = (
            self._read_word(image.address("board_core_params")),
            image.address("board_core_state"),
            self._in,
            self._out,
        )
        self.input_offsets = self._layout("board_core_inputs_layout", INPUT_FIELDS, "board_core_inputs")
        self.output_offsets = self._layout("board_core_outputs_layout", OUTPUT_FIELDS, "board_core_outputs")

    def _read_word(self, address: int) -> int:
        return struct.unpack("<I", self.board.read(address, 4))[0]

    def _layout(self, table: str, fields: tuple[tuple[str, str, int], ...], obj: str) -> list[int]:
        sym = self.image.symbols[table]
        words = struct.unpack(f"<{sym.size // 4}I", self.board.read(sym.address, sym.size))
        if len(words) != len(fields) + 2:
            raise ValueError(f"{table}: {len(words)} entries for {len(fields)} fields (+ 2 sizes)")
        if words[-1] != 4:
            raise ValueError(f"{table}: sizeof(real_t) = {words[-1]}, the board build needs float")
        if words[-2] != self.image.symbols[obj].size:
            raise ValueError(f"{table}: struct size {words[-2]} != {obj} {self.image.symbols[obj].size}")
        return list(words[: len(fields)])

    def reset(self) -> None:
        """Power-on state again (``abs_core_init``)."""
        self.board.call("abs_core_init", self._args[1])

    def step(self, inputs: Snapshot) -> tuple[Snapshot, int]:
        """One period: returns the outputs and the instructions ``abs_core_step`` executed.

        :attr:`divides` is then the number of those that were ``vdiv.f32``/``vsqrt.f32``.
        """
        b = self.board
        for (name, kind, count), off in zip(INPUT_FIELDS, self.input_offsets, strict=True):
            b.write(self._in + off, struct.pack(f"<{count}{kind}", *inputs[name]))
        _, n = b.call(STEP, *self._args)
        self.divides = b.watched
        out: Snapshot = {}
        for (name, kind, count), off in zip(OUTPUT_FIELDS, self.output_offsets, strict=True):
            size = struct.calcsize(f"<{count}{kind}")
            out[name] = struct.unpack(f"<{count}{kind}", b.read(self._out + off, size))
        return out, n


@dataclass(frozen=True, slots=True)
class Replay:
    """Per period of a recorded stop: the board's outputs and its instruction count."""

    outputs: tuple[Snapshot, ...]
    instructions: tuple[int, ...]
    divides: tuple[int, ...]  # of which vdiv.f32 / vsqrt.f32 (14 cycles each on the M4)


def replay(stop: RecordedStop, out_dir: Path, image: BoardBuild | None = None) -> Replay:
    """Feed every recorded period's inputs into the board build (fresh state), open loop."""
    image = image or build_core(stop.params, out_dir)
    board = CoreBoard(image)
    outs, counts, divides = [], [], []
    for snap in stop.inputs:
        o, n = board.step(snap)
        outs.append(o)
        counts.append(n)
        divides.append(board.divides)
    return Replay(tuple(outs), tuple(counts), tuple(divides))
