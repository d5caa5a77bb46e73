"""The Cortex-M4F toolchain and the checkers: where they are, the flags every board build uses.

Debian packages (CI installs them as root in ``.ci/run``): ``gcc-arm-none-eabi`` (compiler, ``nm``,
``size``), ``libnewlib-arm-none-eabi`` (the C library the board links against, so a stray ``printf``
or ``expf`` shows up in the image) and ``cppcheck`` (with its MISRA C:2012 addon).  PyPI ``unicorn``
(the ``test`` extras) runs the image.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

# Cortex-M4F with the single-precision FPU, hard-float ABI (float arguments in s0..s15).
CPU_FLAGS: tuple[str, ...] = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard")
# The project's C rules (GUIDE "How we write C"): C99, warnings as errors, no FMA contraction, no
# -ffast-math (the core's NaN guards depend on IEEE semantics).  -Wdouble-promotion catches a float
# silently widened to double, which on this FPU would call a software double helper (__aeabi_d*).
WARN_FLAGS: tuple[str, ...] = (
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Wconversion",
    "-Wdouble-promotion",
    "-Wpedantic",
    "-Werror",
    "-ffp-contract=off",
)
# -fstack-usage writes one .su per object (frame size per function); -fcallgraph-info=su writes the
# call graph (.ci) so tools/board/stack.py can add the frames along the deepest call chain.
OPT_FLAGS: tuple[str, ...] = (
    "-O2",
    "-ffunction-sections",
    "-fdata-sections",
    "-fstack-usage",
    "-fcallgraph-info=su",
)
LINK_FLAGS: tuple[str, ...] = ("-nostartfiles", "-Wl,--gc-sections")

# executable -> Debian package that provides it
PACKAGES: dict[str, str] = {
    "arm-none-eabi-gcc": "gcc-arm-none-eabi",
    "arm-none-eabi-nm": "binutils-arm-none-eabi",
    "arm-none-eabi-size": "binutils-arm-none-eabi",
    "arm-none-eabi-objdump": "binutils-arm-none-eabi",
    "cppcheck": "cppcheck",
}
NEWLIB_PACKAGE = "libnewlib-arm-none-eabi"


class ToolMissingError(RuntimeError):
    """A tool the board checks need is not installed; the message says what to install."""


def in_ci() -> bool:
    """True in CI (``CI`` set to anything but empty/0/false): missing board tools are then a failure."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def which(tool: str) -> str | None:
    """Absolute path of ``tool`` on PATH, or None."""
    return shutil.which(tool)


def require(tool: str) -> str:
    """Path of ``tool``; raise :class:`ToolMissingError` naming the Debian package otherwise."""
    path = which(tool)
    if path is None:
        pkg = PACKAGES.get(tool, tool)
        raise ToolMissingError(f"{tool} not found on PATH (Debian: apt-get install {pkg})")
    return path


def require_newlib() -> None:
    """Raise :class:`ToolMissingError` unless the arm-none-eabi compiler finds newlib's libc.a."""
    import subprocess

    gcc = require("arm-none-eabi-gcc")
    out = subprocess.run(
        [gcc, *CPU_FLAGS, "-print-file-name=libc.a"], capture_output=True, text=True, check=False
    ).stdout.strip()
    if not out or not Path(out).is_absolute() or not Path(out).exists():
        raise ToolMissingError(
            f"newlib for arm-none-eabi not found (Debian: apt-get install {NEWLIB_PACKAGE})"
        )


def misra_addon() -> Path:
    """Path of cppcheck's MISRA C:2012 addon (``misra.py``), next to the cppcheck it ships with."""
    exe = Path(require("cppcheck")).resolve()
    candidates = [
        Path("/usr/lib/x86_64-linux-gnu/cppcheck/addons/misra.py"),
        Path("/usr/lib/aarch64-linux-gnu/cppcheck/addons/misra.py"),
        exe.parent.parent / "share" / "cppcheck" / "addons" / "misra.py",
        exe.parent / "addons" / "misra.py",
    ]
    candidates += sorted(Path("/usr/lib").glob("*/cppcheck/addons/misra.py"))
    for c in candidates:
        if c.exists():
            return c
    raise ToolMissingError(
        "cppcheck's MISRA addon (addons/misra.py) not found (Debian: apt-get install cppcheck)"
    )


def check_board_tools() -> None:
    """Raise :class:`ToolMissingError` unless compiler, binutils and newlib for the board are all present."""
    for tool in ("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size", "arm-none-eabi-objdump"):
        require(tool)
    require_newlib()


def check_unicorn() -> None:
    """Raise :class:`ToolMissingError` unless the Unicorn emulator (PyPI ``unicorn``) imports."""
    try:
        import unicorn  # noqa: F401
    except ImportError as exc:
        raise ToolMissingError(f"PyPI unicorn is not installed (pip install -e '.[test]'): {exc}") from exc
