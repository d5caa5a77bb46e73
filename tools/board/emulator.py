"""Run a linked Cortex-M4F image in the Unicorn emulator and count the instructions a call executes.

The memory map is the linker script's (``firmware/board.ld``): 512 KiB flash at 0x08000000, 128 KiB
SRAM at 0x20000000, plus the System Control Space page at 0xE000E000 as plain memory so the start-up
code's FPU enable (CPACR) lands somewhere.  :meth:`Board.reset` runs ``Reset_Handler`` (``.data``
copy, ``.bss`` clear, FPU on, ``board_main``) until it reaches ``board_idle``; :meth:`Board.call` then
calls a function with the AAPCS (integer/pointer arguments in r0..r3, return in r0, hard-float ``s0``)
and returns when it comes back to a sentinel return address.

Counting: every executed instruction counts once, whatever it is (a ``vdiv.f32`` costs 14 cycles on
the M4, a ``mov`` 1; instructions are the figure Unicorn gives exactly, cycles it does not model).
An instruction of an IT block that fails its condition counts too: the core issues it as a no-op
(one cycle on the M4), and the architecture counts it as executed.  The count is taken per translated
basic block (one hook call per block; the Thumb-2 width of each instruction is decoded from its first
halfword, so a block's bytes give its instruction count) rather than per instruction, which is several
times slower in Python.  ``mode="code"`` counts per instruction hook instead; Unicorn skips that hook
for an IT instruction whose condition fails, and tests/test_board.py checks that exactly those make
the difference.
"""

from __future__ import annotations

import re
import struct
from pathlib import Path
from typing import Any

from tools.board import toolchain

FLASH_BASE = 0x0800_0000
FLASH_SIZE = 512 * 1024
RAM_BASE = 0x2000_0000
RAM_SIZE = 128 * 1024
SCS_BASE = 0xE000_E000
SCS_SIZE = 0x1000
# Return address of a call: the last halfword of flash, never code in the image (the linker puts
# the image at the start of flash), so reaching it means the callee returned.
RETURN_SENTINEL = FLASH_BASE + FLASH_SIZE - 2
MAX_INSTRUCTIONS = 1_000_000  # per call: a runaway loop stops here with an error

PT_LOAD = 1
# RCC_CSR's reset flags of the integrated board's HAL (firmware/board_hal.h, BOARD_HAL_RESET_*): the variable
# that stands for the register, and its values, read from the header (one definition).
RESET_FLAGS_SYMBOL = "board_hal_reset_flags"
_BOARD_HAL_H = Path(__file__).resolve().parent / "firmware" / "board_hal.h"
RESET_FLAGS: dict[str, int] = {
    m[1].lower(): int(m[2], 16)
    for m in re.finditer(r"^#define BOARD_HAL_RESET_(\w+) \((0x[0-9A-Fa-f]+)u\)", _BOARD_HAL_H.read_text(),
                         re.MULTILINE)
}


class EmulationError(RuntimeError):
    """The emulated code faulted or did not return within :data:`MAX_INSTRUCTIONS`."""


def load_segments(elf: bytes) -> list[tuple[int, bytes]]:
    """``(load address, bytes)`` of each PT_LOAD segment of a little-endian ELF32 image."""
    if elf[:4] != b"\x7fELF" or elf[4] != 1 or elf[5] != 1:
        raise ValueError("not a little-endian ELF32 file")
    (phoff,) = struct.unpack_from("<I", elf, 28)
    phentsize, phnum = struct.unpack_from("<HH", elf, 42)
    segs = []
    for i in range(phnum):
        p_type, off, _vaddr, paddr, filesz, _memsz, _flags, _align = struct.unpack_from(
            "<8I", elf, phoff + i * phentsize
        )
        if p_type == PT_LOAD and filesz:
            segs.append((paddr, elf[off : off + filesz]))
    return segs


def thumb_instructions(code: bytes) -> list[tuple[int, bool]]:
    """``(offset, in_it_block)`` of each Thumb-2 instruction in ``code`` (a whole basic block).

    A halfword whose top five bits are 0b11101, 0b11110 or 0b11111 starts a 32-bit instruction; every
    other halfword is a 16-bit instruction (ARMv7-M ARM, A5.1).  ``in_it_block`` marks the up to four
    instructions an ``IT`` (0xBFxy with a non-zero mask) makes conditional: the ones that may fail
    their condition, execute as no-ops and, in Unicorn, get no per-instruction hook call.
    """
    out: list[tuple[int, bool]] = []
    it_left = 0
    i = 0
    end = len(code) - 1
    while i < end:
        hw = code[i] | (code[i + 1] << 8)
        out.append((i, it_left > 0))
        if it_left:
            it_left -= 1
        if (hw & 0xFF00) == 0xBF00 and (hw & 0x000F) != 0:
            mask = hw & 0xF
            it_left = 4 - ((mask & -mask).bit_length() - 1)  # 4 - trailing zeros of the mask
        i += 4 if (hw >> 11) >= 0b11101 else 2
    return out


class Board:
    """One emulated Cortex-M4F with ``elf`` loaded; symbol addresses from ``symbols`` (name -> address)."""

    def __init__(self, elf: Path, symbols: dict[str, int], mode: str = "block",
                 watch: frozenset[int] = frozenset()) -> None:
        """``watch``: instruction addresses counted separately in :attr:`watched` (e.g. the ``vdiv.f32``)."""
        toolchain.check_unicorn()
        import unicorn
        from unicorn import arm_const

        if mode not in ("block", "code"):
            raise ValueError(f"mode must be 'block' or 'code', got {mode!r}")
        self._uc_mod = unicorn
        self._arm = arm_const
        self.symbols = symbols
        uc = unicorn.Uc(unicorn.UC_ARCH_ARM, unicorn.UC_MODE_THUMB | unicorn.UC_MODE_MCLASS)
        uc.ctl_set_cpu_model(arm_const.UC_CPU_ARM_CORTEX_M4)
        uc.mem_map(FLASH_BASE, FLASH_SIZE, unicorn.UC_PROT_READ | unicorn.UC_PROT_EXEC)
        uc.mem_map(RAM_BASE, RAM_SIZE, unicorn.UC_PROT_READ | unicorn.UC_PROT_WRITE)
        uc.mem_map(SCS_BASE, SCS_SIZE, unicorn.UC_PROT_READ | unicorn.UC_PROT_WRITE)
        for addr, data in load_segments(elf.read_bytes()):
            uc.mem_write(addr, data)
        self.uc = uc
        self.instructions = 0
        self.watched = 0
        self._watch = watch
        self._block_counts: dict[tuple[int, int], tuple[int, int]] = {}
        if mode == "block":
            uc.hook_add(unicorn.UC_HOOK_BLOCK, self._on_block)
        else:
            uc.hook_add(unicorn.UC_HOOK_CODE, self._on_code)
        (self.initial_sp,) = struct.unpack("<I", uc.mem_read(FLASH_BASE, 4))
        if RESET_FLAGS_SYMBOL in symbols:
            self.set_reset_flags("power_on")  # a fresh board has just been powered: PORRSTF | BORRSTF

    def set_reset_flags(self, cause: str) -> None:
        """Set RCC_CSR's flags as a reset of ``cause`` (``power_on`` | ``watchdog``) leaves them, for the next
        :meth:`reset` (the start-up does not clear them: board.ld's ``.noinit``)."""
        self.write(self.symbols[RESET_FLAGS_SYMBOL], struct.pack("<I", RESET_FLAGS[cause]))

    # --- hooks
    def _on_block(self, uc: Any, address: int, size: int, _user: object) -> None:
        key = (address, size)
        counts = self._block_counts.get(key)
        if counts is None:
            offsets = [off for off, _ in thumb_instructions(bytes(uc.mem_read(address, size)))]
            counts = (len(offsets), sum(1 for off in offsets if address + off in self._watch))
            self._block_counts[key] = counts
        self.instructions += counts[0]
        self.watched += counts[1]

    def _on_code(self, _uc: Any, address: int, _size: int, _user: object) -> None:
        self.instructions += 1
        self.watched += address in self._watch

    # --- running
    def _start(self, begin: int, until: int) -> int:
        self.instructions = 0
        self.watched = 0
        try:
            self.uc.emu_start(begin | 1, until, count=MAX_INSTRUCTIONS)
        except self._uc_mod.UcError as exc:
            pc = self.uc.reg_read(self._arm.UC_ARM_REG_PC)
            raise EmulationError(f"{exc} at pc=0x{pc:08x} after {self.instructions} instructions") from exc
        pc = self.uc.reg_read(self._arm.UC_ARM_REG_PC)
        if pc != until:
            raise EmulationError(
                f"stopped at pc=0x{pc:08x} after {self.instructions} instructions (limit {MAX_INSTRUCTIONS})"
            )
        return self.instructions

    def reset(self) -> int:
        """Run the reset handler up to ``board_idle``; returns its instruction count."""
        self.uc.reg_write(self._arm.UC_ARM_REG_SP, self.initial_sp)
        return self._start(self.symbols["Reset_Handler"], self.symbols["board_idle"])

    def call(self, function: str, *args: int) -> tuple[int, int]:
        """Call ``function(args...)`` (up to four integer/pointer arguments) on a fresh stack.

        Returns ``(r0, instructions executed)``, the count including the call's own return.
        """
        if len(args) > 4:
            raise ValueError("at most four register arguments")
        arm = self._arm
        regs = (arm.UC_ARM_REG_R0, arm.UC_ARM_REG_R1, arm.UC_ARM_REG_R2, arm.UC_ARM_REG_R3)
        for reg, val in zip(regs, args, strict=False):
            self.uc.reg_write(reg, val & 0xFFFF_FFFF)
        self.uc.reg_write(arm.UC_ARM_REG_SP, self.initial_sp)
        self.uc.reg_write(arm.UC_ARM_REG_LR, RETURN_SENTINEL | 1)
        n = self._start(self.symbols[function], RETURN_SENTINEL)
        return self.uc.reg_read(arm.UC_ARM_REG_R0), n

    def stack_high_water(self, fill: int = 0xA5) -> int:
        """Bytes below the initial SP that differ from ``fill`` (paint with :meth:`paint_stack` first)."""
        size = 4096
        data = bytes(self.uc.mem_read(self.initial_sp - size, size))
        for i, b in enumerate(data):
            if b != fill:
                return size - i
        return 0

    def paint_stack(self, fill: int = 0xA5, size: int = 4096) -> None:
        self.uc.mem_write(self.initial_sp - size, bytes([fill]) * size)

    # --- memory
    def write(self, address: int, data: bytes) -> None:
        self.uc.mem_write(address, data)

    def read(self, address: int, size: int) -> bytes:
        return bytes(self.uc.mem_read(address, size))
