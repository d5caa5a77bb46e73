"""Command-line conventions: one line on stderr for bad input (exit 2), one line and a report for a bug.

Every console script and ``python -m`` entry point of the project follows the same contract, so that a
user (or a script driving them) can rely on it:

* bad input (a flag, a file, a value) is refused before anything starts, with exactly one line on stderr,
  ``PROG: error: MESSAGE``, and exit status 2; no usage dump, no traceback;
* an internal error (a bug) prints one line, ``PROG: internal error: TYPE: MESSAGE (full report: PATH)``,
  and exit status 1; the report file holds the whole traceback, so nothing is lost;
* Ctrl-C ends with exit status 130 and no traceback.

Use :class:`ArgumentParser` instead of :class:`argparse.ArgumentParser`, raise :class:`UsageError` for
input found bad after parsing, and wrap ``main`` in :func:`run`.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import traceback
from collections.abc import Callable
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
