"""Command-line conventions: one line on stderr for bad input (exit 2), one line and a report for a bug.

Every console script and ``python -m`` entry point of the project follows the same contract, so that a
user (or a script driving them) can rely on it:

* bad input (a flag, a file, a value) is refused before anything starts, with exactly one line on stderr,
  ``PROG: error: MESSAGE``, and exit status 2; no usage dump, no traceback;
* an internal error (a bug) prints one line, ``PROG: internal error: TYPE: MESSAGE (full report: PATH)``,
  and exit status 1; the report file holds the whole traceback, so nothing is lost;
* Ctrl-C ends with exit status 130 and no traceback.

Use :class:`ArgumentParser` instead of :class:`argparse.ArgumentParser`, raise :class:`UsageError` for
input found bad after parsing, and wrap ``main`` in :func:`run`.  Option values are best checked while
parsing, with the ``type=`` factories :func:`number` and :func:`input_file` here and
:func:`common.outputs.output_file` / :func:`common.outputs.output_dir`: each returned function carries
``arg_kind`` (and its bounds), so tests can generate bad values for every option of every program.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

#: Exit status for bad input (argparse's own convention).
EXIT_USAGE = 2
#: Exit status for an internal error.
EXIT_INTERNAL = 1
#: Exit status after SIGINT (128 + 2, the shell's convention).
EXIT_INTERRUPTED = 130


class UsageError(Exception):
    """Bad input, told to the user in one line (exit status 2).  ``str(exc)`` is that line's message."""


def one_line(text: str) -> str:
    """``text`` folded to one line (a multi-line message would break the one-line contract)."""
    return " ".join(str(text).split())


def fail(prog: str, message: str) -> NoReturn:
    """Print ``PROG: error: MESSAGE`` on stderr and exit with status 2."""
    print(f"{prog}: error: {one_line(message)}", file=sys.stderr, flush=True)
    raise SystemExit(EXIT_USAGE)


class ArgumentParser(argparse.ArgumentParser):
    """argparse with a one-line error (``PROG: error: MESSAGE``, exit 2) instead of the usage dump.

    ``--help`` still prints the full usage; only errors are shortened (the usage is one ``-h`` away and
    buries the message in seven lines).
    """

    def error(self, message: str) -> NoReturn:
        fail(self.prog, f"{message} (see {self.prog} --help)")


def range_text(lo: float | None, hi: float | None, lo_open: bool = False, hi_open: bool = False) -> str:
    """``(0, 70]``, ``>= 1``, or '' (no bounds)."""
    def g(x: float) -> str:
        return f"{x:g}" if isinstance(x, float) else str(x)

    if lo is not None and hi is not None:
        return f"{'(' if lo_open else '['}{g(lo)}, {g(hi)}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {g(lo)}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {g(hi)}"
    return ""


def number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False, hi_open: bool = False,
           unit: str = "", integer: bool = False, inf: bool = False) -> Callable[[str], float]:
    """An argparse ``type=`` for a number within bounds: finite (unless ``inf``), never NaN.

    ``integer``: a whole number (decimal, or with a 0x / 0o / 0b prefix).  The message says what is
    expected, e.g. ``argument --duration: 'abc': expected a finite number (s) > 0``.
    """
    what = "an integer" if integer else ("a number" if inf else "a finite number")
    if unit:
        what += f" ({unit})"
    rng = range_text(lo, hi, lo_open, hi_open)
    if rng:
        what += f" within {rng}" if rng[0] in "[(" else f" {rng}"

    def convert(text: str) -> float:
        try:
            if integer:
                try:
                    value: float = int(text, 10)
                except ValueError:
                    value = int(text, 0)
            else:
                value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}': expected {what}") from None
        ok = not math.isnan(value) and (inf or not math.isinf(value))
        if ok and lo is not None:
            ok = value > lo if lo_open else value >= lo
        if ok and hi is not None:
            ok = value < hi if hi_open else value <= hi
        if not ok:
            raise argparse.ArgumentTypeError(f"'{text}': expected {what}")
        return value

    attrs = {"arg_kind": "number", "lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open,
             "integer": integer, "inf": inf}
    for k, v in attrs.items():
        setattr(convert, k, v)
    convert.__name__ = "integer" if integer else "number"  # argparse names the type in some messages
    return convert


def input_file(what: str = "file") -> Callable[[str], Path]:
    """An argparse ``type=`` for an existing, readable file (checked while parsing)."""

    def convert(text: str) -> Path:
        p = Path(text)
        if not p.exists():
            raise argparse.ArgumentTypeError(f"{what} not found: {p}")
        if not p.is_file():
            raise argparse.ArgumentTypeError(f"{what} {p}: is not a file")
        if not os.access(p, os.R_OK):
            raise argparse.ArgumentTypeError(f"{what} {p}: is not readable")
        return p

    convert.arg_kind = "input_file"  # type: ignore[attr-defined]
    convert.__name__ = "input_file"
    return convert


def write_crash_report(prog: str, exc: BaseException) -> str:
    """Write the traceback of ``exc`` to a new file in the temporary folder; its path ('' on failure)."""
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in prog) or "program"
    try:
        fd, path = tempfile.mkstemp(prefix=f"{safe}-crash-", suffix=".txt")
        with os.fdopen(fd, "w") as f:
            f.write(f"{prog}: internal error\nargv: {sys.argv!r}\n\n")
            f.write("".join(traceback.format_exception(exc)))
    except OSError:
        return ""
    return path


def run(main: Callable[[], int], prog: str) -> int:
    """Call ``main()`` under the contract of this module; returns the exit status.

    :class:`UsageError` -> one line, 2.  :class:`SystemExit` passes through (argparse, :func:`fail`).
    ``KeyboardInterrupt`` -> 130.  Any other exception -> one line with a report path, 1.
    """
    try:
        return main()
    except UsageError as exc:
        print(f"{prog}: error: {one_line(str(exc))}", file=sys.stderr, flush=True)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
    except Exception as exc:
        path = write_crash_report(prog, exc)
        where = f" (full report: {path})" if path else ""
        print(f"{prog}: internal error: {type(exc).__name__}: {one_line(str(exc))}{where}",
              file=sys.stderr, flush=True)
        return EXIT_INTERNAL
