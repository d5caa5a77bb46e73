"""Cortex-M4F build of board firmware: compile, link against newlib, read back symbols, sizes and stack.

A :class:`Firmware` names the sources of one image: the measured library (the controller core, or the
E2E code) plus the harness in ``tools/board/firmware/`` (start-up code, linker script, the board
application that calls the library each tick).  :func:`build` compiles every source with the project's
board flags (:mod:`tools.board.toolchain`: ``-Werror -Wconversion -Wdouble-promotion -ffp-contract=off``,
no ``-ffast-math``) and links the image with newlib (``nosys.specs``, ``-lm -lc -lgcc``): the link is
where a stray ``printf``, ``malloc``, libm ``expf`` or a software double helper would appear, so the
checks read the linked image rather than trusting the sources.
"""

from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from tools.board import toolchain
from tools.board.stack import INDIRECT, CallGraph, helper_frame

REPO = Path(__file__).resolve().parents[2]
FIRMWARE_DIR = Path(__file__).resolve().parent / "firmware"
LINKER_SCRIPT = FIRMWARE_DIR / "board.ld"
STARTUP = FIRMWARE_DIR / "startup.c"

# Run-time helpers of libgcc for double precision (add, mul, div, compare, conversions): with a float
# build on an FPU that has no double unit, any of these in the image is a double that leaked in.
DOUBLE_HELPER = re.compile(r"^__aeabi_(d\w+|\w+2d)$|^__\w*df[0-9]?$|^__(truncdf|fixdf|fixunsdf)\w*$")
# Library functions a control tick must never reach: heap, stdio, and newlib's errno machinery
# (pulled in by libm's expf; the core uses its own expf so host and board compute the same bits).
FORBIDDEN = re.compile(
    r"^(malloc|free|calloc|realloc|_malloc_r|_free_r|_sbrk|sbrk"
    r"|printf|sprintf|snprintf|vprintf|vsnprintf|puts|putchar|_printf_r|_vfprintf_r|_svfprintf_r"
    r"|__errno|_impure_ptr|_impure_data|impure_data|errno)$"
)


@dataclass(frozen=True, slots=True)
class Firmware:
    """One board image: ``library`` is what is measured, ``harness`` the code around it."""

    name: str
    library: tuple[Path, ...]  # the sources whose size and stack are reported
    harness: tuple[Path, ...]  # board application (calls the library each tick)
    include_dirs: tuple[Path, ...] = ()
    defines: tuple[str, ...] = ()
    entry: str = ""  # the per-tick library function: stack root and the emulator's call target
    library_flags: tuple[str, ...] = ()  # extra compiler flags for the library's sources only

    @property
    def sources(self) -> tuple[Path, ...]:
        return (STARTUP, *self.harness, *self.library)


E2E_FIRMWARE = Firmware(
    name="e2e",
    library=(REPO / "dbc" / "c" / "abs_e2e.c",),
    harness=(FIRMWARE_DIR / "board_e2e.c",),
    include_dirs=(REPO / "dbc" / "c", FIRMWARE_DIR),
    entry="abs_e2e_p11_check",
)


AMP_C_DIRS = (REPO / "piezo_amp" / "c", REPO / "common" / "c", REPO / "dbc" / "c")
# The PIEZO_AMP node (split deployment): its safety logic, the receive ring, the E2E check and the board
# codec with the DBC's tables, around firmware/board_amp.c (receive ISR, 1 kHz tick, status frames).
AMP_FIRMWARE = Firmware(
    name="amp",
    library=(REPO / "piezo_amp" / "c" / "amp_safety.c", REPO / "common" / "c" / "abs_rx_ring.c",
             REPO / "dbc" / "c" / "abs_codec.c", REPO / "dbc" / "c" / "abs_piezo_tables.c",
             REPO / "dbc" / "c" / "abs_e2e.c"),
    harness=(FIRMWARE_DIR / "board_amp.c",),
    include_dirs=(*AMP_C_DIRS, FIRMWARE_DIR),
    defines=("AMP_SAFETY_REAL_FLOAT", "ABS_CODEC_REAL_FLOAT"),
    entry="board_tick_isr",
)


@dataclass(frozen=True, slots=True)
class Symbol:
    name: str
    address: int
    size: int
    kind: str  # nm type letter: T/t code, D/d data, B/b bss, R/r read-only


@dataclass(slots=True)
class BoardBuild:
    """The linked image and what the compiler and linker wrote beside it."""

    firmware: Firmware
    elf: Path
    objects: dict[Path, Path]  # source -> object
    map_file: Path
    symbols: dict[str, Symbol] = field(default_factory=dict)

    def su_files(self, sources: tuple[Path, ...] | None = None) -> list[Path]:
        src = self.firmware.sources if sources is None else sources
        return [self.objects[s].with_suffix(".su") for s in src]

    def ci_files(self, sources: tuple[Path, ...] | None = None) -> list[Path]:
        src = self.firmware.sources if sources is None else sources
        return [self.objects[s].with_suffix(".ci") for s in src]

    def call_graph(self) -> CallGraph:
        """Frames and edges of the image's sources, plus the library code they reach (libgcc's run-time
        helpers, newlib's ``memcpy`` for a struct copy: defined in the image but compiled without
        ``-fstack-usage``), bounded from its disassembly (:func:`stack.helper_frame`)."""
        g = CallGraph.from_files(self.su_files(), self.ci_files())
        todo = sorted({c for cs in g.callees.values() for c in cs} - set(g.frame_bytes))
        while todo:
            name = todo.pop()
            if name not in self.symbols or name in g.frame_bytes or name == INDIRECT:
                continue  # not in the image: worst() says so with the chain
            text = _run([toolchain.require("arm-none-eabi-objdump"), "-d", "--no-show-raw-insn",
                         f"--disassemble={name}", str(self.elf)])  # fmt: skip
            frame, callees = helper_frame(name, text)
            g.add_helper(name, frame, callees, "library (linked image)")
            todo += sorted(callees - set(g.frame_bytes))
        return g

    def worst_stack(self, entry: str | None = None) -> tuple[int, tuple[str, ...]]:
        """Worst stack bytes (and the chain) of the tick entry: the library's call tree from ``entry``."""
        return self.call_graph().worst(entry or self.firmware.entry)

    def library_text_bytes(self) -> int:
        """Flash the library takes in the linked image: its code and constants the linker kept.

        Read from the link map (input sections of the library's objects after ``--gc-sections``), so a
        function the board never calls does not count.
        """
        kept = linked_flash_bytes(self.map_file)
        return sum(kept.get(str(self.objects[s]), 0) for s in self.firmware.library)

    def library_ram_bytes(self) -> int:
        """``.data`` + ``.bss`` (+ ``.noinit``) of the library in the link: its mutable globals (the core must
        have none)."""
        kept = linked_bytes(self.map_file, ("data", "bss", "noinit"))
        return sum(kept.get(str(self.objects[s]), 0) for s in self.firmware.library)

    def image_text_bytes(self) -> int:
        """Flash of the whole linked image (harness, start-up and library code included)."""
        return object_text_bytes(self.elf)

    def double_helpers(self) -> list[str]:
        """Software double-precision helpers present in the image (must be empty for a float build)."""
        return sorted(n for n in self.symbols if DOUBLE_HELPER.match(n))

    def forbidden_symbols(self) -> list[str]:
        """Heap, stdio and errno symbols present in the image (must be empty)."""
        return sorted(n for n in self.symbols if FORBIDDEN.match(n))

    def addresses_of(self, prefixes: tuple[str, ...]) -> frozenset[int]:
        """Addresses of every instruction in the image whose mnemonic starts with one of ``prefixes``."""
        out = _run([toolchain.require("arm-none-eabi-objdump"), "-d", "--no-show-raw-insn", str(self.elf)])
        found = set()
        for line in out.splitlines():
            parts = line.split("\t")
            if len(parts) >= 2 and parts[0].strip().endswith(":") and parts[1].strip().startswith(prefixes):
                found.add(int(parts[0].strip()[:-1], 16))
        return frozenset(found)

    def mnemonics(self, function: str) -> list[str]:
        """Instruction mnemonics of ``function`` in the linked image (``arm-none-eabi-objdump -d``)."""
        out = _run([toolchain.require("arm-none-eabi-objdump"), "-d", "--no-show-raw-insn",
                    f"--disassemble={function}", str(self.elf)])  # fmt: skip
        body = out.split(f"<{function}>:", 1)
        if len(body) != 2:
            raise KeyError(f"{function}: not in {self.elf.name}")
        found = []
        for line in body[1].splitlines():
            parts = line.split("\t")
            if len(parts) >= 2 and parts[0].strip().endswith(":"):
                found.append(parts[1].strip())
        return found

    def address(self, name: str) -> int:
        try:
            return self.symbols[name].address
        except KeyError:
            raise KeyError(f"{name}: not in {self.elf.name} (kept by the linker?)") from None


class BuildError(RuntimeError):
    """The compiler or linker failed; the message carries its diagnostics."""


def _run(cmd: list[str]) -> str:
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise BuildError(f"{' '.join(cmd)}\n{res.stdout}{res.stderr}")
    return res.stdout


def object_text_bytes(path: Path) -> int:
    """``text`` column of ``arm-none-eabi-size`` (Berkeley format): code plus read-only data."""
    out = _run([toolchain.require("arm-none-eabi-size"), str(path)])
    return int(out.splitlines()[1].split()[0])


def linked_bytes(map_file: Path, kinds: tuple[str, ...]) -> dict[str, int]:
    """Bytes per object file of the input sections ``.<kind>*`` kept in the link (GNU ld ``-Map`` output)."""
    section = re.compile(
        rf"^ (?P<sec>\.(?:{'|'.join(kinds)})(?:\.\S*)?)\s+(?:\n\s+)?"
        r"0x(?P<addr>[0-9a-f]+)\s+0x(?P<size>[0-9a-f]+)\s+(?P<obj>\S+)$",
        re.MULTILINE,
    )
    text = map_file.read_text()
    start = text.find("Linker script and memory map")
    sizes: dict[str, int] = {}
    for m in section.finditer(text, max(start, 0)):
        sizes[m["obj"]] = sizes.get(m["obj"], 0) + int(m["size"], 16)
    return sizes


def linked_flash_bytes(map_file: Path) -> dict[str, int]:
    """Bytes of code and read-only data per object file kept in the link."""
    return linked_bytes(map_file, ("text", "rodata"))


def read_symbols(elf: Path) -> dict[str, Symbol]:
    """Every defined symbol of ``elf`` (``arm-none-eabi-nm -S``); local ones included."""
    out = _run([toolchain.require("arm-none-eabi-nm"), "-S", "--defined-only", str(elf)])
    syms: dict[str, Symbol] = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4:
            addr, size, kind, name = parts
        elif len(parts) == 3:
            addr, kind, name = parts
            size = "0"
        else:
            continue
        syms.setdefault(name, Symbol(name, int(addr, 16), int(size, 16), kind))
    return syms


def compile_flags(fw: Firmware) -> list[str]:
    flags = [*toolchain.CPU_FLAGS, *toolchain.WARN_FLAGS, *toolchain.OPT_FLAGS]
    flags += [f"-I{d}" for d in fw.include_dirs]
    flags += [f"-D{d}" for d in fw.defines]
    return flags


def build(fw: Firmware, out_dir: Path) -> BoardBuild:
    """Compile and link ``fw`` into ``out_dir`` (objects, .su, .ci, map and ``<name>.elf``)."""
    toolchain.check_board_tools()
    gcc = toolchain.require("arm-none-eabi-gcc")
    out_dir.mkdir(parents=True, exist_ok=True)
    flags = compile_flags(fw)
    objects: dict[Path, Path] = {}
    for i, src in enumerate(fw.sources):
        obj = out_dir / f"{i:02d}_{src.stem}.o"
        extra = ["-fno-tree-loop-distribute-patterns"] if src == STARTUP else []
        if src in fw.library:
            extra += list(fw.library_flags)
        _run([gcc, *flags, *extra, "-c", str(src), "-o", str(obj)])
        objects[src] = obj
    elf = out_dir / f"{fw.name}.elf"
    map_file = out_dir / f"{fw.name}.map"
    _run([
        gcc, *toolchain.CPU_FLAGS, *toolchain.LINK_FLAGS, "--specs=nosys.specs",
        "-T", str(LINKER_SCRIPT), f"-Wl,-Map={map_file}",
        *(str(o) for o in objects.values()), "-lm", "-lc", "-lgcc", "-o", str(elf),
    ])  # fmt: skip
    b = BoardBuild(firmware=fw, elf=elf, objects=objects, map_file=map_file)
    b.symbols = read_symbols(elf)
    return b
