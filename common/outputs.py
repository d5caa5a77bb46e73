"""Output files: checked before any work starts, written atomically, kept inside their folder.

* :func:`check_output_file` / :func:`check_output_dir` prove that a path can be written *before* a run
  (a benchmark must not run for minutes and then fail on its ``--json`` path).  They create nothing that
  stays: the test is a temporary probe file in the nearest existing folder, removed at once, which also
  catches read-only file systems and works as root (where ``os.access`` says yes to everything).
* :func:`atomic_write_text` / :func:`atomic_write_bytes` / :func:`atomic_path` write to a temporary file
  beside the target and rename it into place, so a failure never leaves a half-written file.
* :func:`child_path` keeps a user-supplied name inside the chosen output folder.
* :func:`update_generated` keeps a generated file (docs, headers) current, or with ``--check`` says it is not.

All checks raise :class:`common.cli.UsageError` with a message naming the path and the option.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from common.cli import UsageError

#: python-can's log writers, chosen by file extension (``can.Logger``).
CAN_LOG_SUFFIXES = (".log", ".asc", ".blf", ".csv", ".txt", ".trc")


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists():
        if p.parent == p:
            break
        p = p.parent
    return p


def _probe_dir(folder: Path, what: str, target: Path) -> None:
    """Create and remove a temporary file in ``folder``; UsageError when that is not possible."""
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=".write-probe-")
    except OSError as exc:
        raise UsageError(f"{what} {target}: cannot write in {folder} ({exc.strerror or exc})") from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(name)


def check_output_dir(path: str | os.PathLike[str], what: str = "output folder") -> Path:
    """``path`` as a Path if it is a writable folder or can be created as one; else :class:`UsageError`."""
    target = Path(path)
    if target.exists() and not target.is_dir():
        raise UsageError(f"{what} {target}: exists and is not a folder")
    base = _nearest_existing(target)
    if not base.is_dir():
        raise UsageError(f"{what} {target}: {base} is not a folder")
    _probe_dir(base, what, target)
    return target


def check_output_file(path: str | os.PathLike[str], what: str = "output file",
                      suffixes: tuple[str, ...] = ()) -> Path:
    """``path`` as a Path if a file can be written there (its folder exists or can be created).

    ``suffixes``: the allowed file-name endings (lower case, with the dot), empty for any.
    """
    target = Path(path)
    if suffixes and target.suffix.lower() not in suffixes:
        allowed = ", ".join(suffixes)
        raise UsageError(f"{what} {target}: unsupported file type '{target.suffix}' (use {allowed})")
    if target.name in ("", ".", ".."):
        raise UsageError(f"{what} {target}: not a file name")
    if target.is_dir():
        raise UsageError(f"{what} {target}: is a folder, expected a file")
    if target.exists() and not os.access(target, os.W_OK):
        raise UsageError(f"{what} {target}: exists and is not writable")
    base = _nearest_existing(target.parent)
    if not base.is_dir():
        raise UsageError(f"{what} {target}: {base} is not a folder")
    _probe_dir(base, what, target)
    return target


def child_path(folder: str | os.PathLike[str], name: str, what: str = "name") -> Path:
    """``folder / name``, refusing a ``name`` that would place the file outside ``folder``."""
    bad_char = "/" in name or "\\" in name or "\0" in name
    if not name or name in (".", "..") or bad_char or Path(name).is_absolute():
        raise UsageError(f"{what} '{name}': must be a plain file name inside {folder}")
    base = Path(folder)
    out = base / name
    if out.resolve().parent != base.resolve():
        raise UsageError(f"{what} '{name}': must be a plain file name inside {folder}")
    return out


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix); on success it is renamed onto ``path``.

    For writers that want a file name (``np.savez``, ``Figure.savefig``, ``can.Logger``).  On an
    exception the temporary file is removed and ``path`` is left as it was.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.stem}.", suffix=target.suffix)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, rename)."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def update_generated(path: str | os.PathLike[str], text: str, check: bool, command: str) -> int:
    """Exit status of a generator: with ``check``, 1 (and a note naming ``command``) when ``path`` is not
    ``text``; otherwise ``path`` is written (atomically) where it differs.  0 when all is current."""
    target = Path(path)
    current = target.read_text(encoding="utf-8") if target.exists() else ""
    if check:
        if current != text:
            print(f"{target} is stale: run {command}", file=sys.stderr)
            return 1
        return 0
    if current != text:
        atomic_write_text(target, text)
        print(f"wrote {target}")
    return 0


def output_file(suffixes: tuple[str, ...] = ()) -> Callable[[str], Path]:
    """An argparse ``type=`` running :func:`check_output_file` while parsing (nothing is created)."""

    def convert(text: str) -> Path:
        try:
            return check_output_file(text, "file", suffixes)
        except UsageError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.arg_kind = "output_file"  # type: ignore[attr-defined]
    convert.suffixes = suffixes  # type: ignore[attr-defined]
    convert.__name__ = "output_file"
    return convert


def output_dir() -> Callable[[str], Path]:
    """An argparse ``type=`` running :func:`check_output_dir` while parsing (nothing is created)."""

    def convert(text: str) -> Path:
        try:
            return check_output_dir(text, "folder")
        except UsageError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.arg_kind = "output_dir"  # type: ignore[attr-defined]
    convert.__name__ = "output_dir"
    return convert
