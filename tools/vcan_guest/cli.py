"""Command line of the vcan0 guest harness: ``python -m tools.vcan_guest {run,prepare,detect,selftest}``."""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from common import cli
from tools.vcan_guest import EXIT_UNAVAILABLE
from tools.vcan_guest.hostcan import probe
from tools.vcan_guest.prepare import GuestUnavailableError, cache_root, prepare
from tools.vcan_guest.runner import RunReport, run_host, run_vm

log = logging.getLogger("vcan-guest")

REPO_ROOT = Path(__file__).resolve().parents[2]
FORCE_ENV = "VCAN_GUEST_FORCE_MODE"
MODES = ("auto", "host", "vm", "unavailable")

DESCRIPTION = """\
Run a command where a real SocketCAN vcan0 exists.

If the host kernel has CAN (vcan0 exists, or `modprobe vcan; ip link add dev vcan0 type vcan` works) the
command runs directly. Otherwise a QEMU guest (TCG, no network) boots Debian's stock kernel with the host
root shared read-only over 9p, creates vcan0, runs the command in the caller's working directory with
the caller's PATH/HOME/LANG/PYTHON* environment, streams its stdout/stderr back live, and exits with the
command's exit code. Missing Debian packages (qemu-system-x86, busybox-static, can-utils) are installed
with apt-get when running as root; the kernel (linux-image-*) is fetched with `apt-get download` and
unpacked into the cache, never installed. Cache: $XDG_CACHE_HOME/piezo-abs/vcan-guest/<kernel-version>/.
"""

RUN_EPILOG = """\
inside the guest:
  the host root is read-only; writable are --out DIR (same absolute path, lands on the host),
  /tmp and /var/tmp (overlays: the host's files are visible, writes stay in guest RAM), empty tmpfs
  on /run and /dev/shm, and any --tmpfs PATH. The command runs in the caller's working directory.
  PYTHONUNBUFFERED=1 is set unless given. VCAN_GUEST_MODE is "vm" in the guest, "host" without VM.
  The kernel console goes to DIR/vcan-guest-console.log; DIR/vcan-guest.json has the timings.

exit status:
  the command's own code; 124 on --timeout; 128+N when the harness got signal N; 2 when neither a
  host vcan0 nor a guest is possible; 3 when the guest failed before the command finished.

examples:
  python -m tools.vcan_guest run --out out/vcan -- sh -c 'candump -L vcan0 > out/vcan/c.log & sleep 1;
      cansend vcan0 123#DEADBEEF; sleep 1; kill %1'
  python -m tools.vcan_guest run --out out/vcan --timeout 300 -- .venv/bin/python -m pytest -m vcan
"""


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-install", action="store_true", help="never run apt-get install/download")
    p.add_argument("-v", "--verbose", action="store_true", help="debug messages (e.g. the qemu command line)")
    p.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors on stderr")


def _add_run_opts(p: argparse.ArgumentParser, *, need_out: bool = True) -> None:
    p.add_argument(
        "--out",
        required=need_out,
        type=Path,
        metavar="DIR",
        help="results folder: created, writable inside the guest at the same path",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=600.0,
        metavar="S",
        help="kill the guest/command after S seconds of wall time incl. boot (default 600)",
    )
    p.add_argument("--memory", type=int, default=1024, metavar="MB", help="guest memory (default 1024)")
    p.add_argument(
        "--smp",
        type=int,
        default=max(1, min(2, os.cpu_count() or 1)),
        metavar="N",
        help="guest vCPUs (default min(2, host cores))",
    )
    p.add_argument("--fd", action="store_true", help="create vcan0 with mtu 72 (CAN FD)")
    p.add_argument(
        "--env",
        action="append",
        default=[],
        metavar="NAME[=VALUE]",
        help="pass NAME (from the host) or set NAME=VALUE in the guest; repeatable",
    )
    p.add_argument(
        "--tmpfs",
        action="append",
        default=[],
        metavar="PATH",
        help="extra writable empty tmpfs at PATH inside the guest; repeatable",
    )
    p.add_argument("--force-mode", choices=MODES, default=os.environ.get(FORCE_ENV, "auto"),
                   help=f"auto (default; env {FORCE_ENV}): host if it has vcan0, else vm; "
                        "'unavailable' simulates a host where neither works")  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser with its four subcommands."""
    ap = cli.ArgumentParser(  # one-line errors; the subcommand parsers inherit the class
        prog="python -m tools.vcan_guest",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = ap.add_subparsers(dest="action", required=True)
    run = sub.add_parser(
        "run", help="run CMD on vcan0 (host or guest)", description=DESCRIPTION, epilog=RUN_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        usage="%(prog)s --out DIR [options] -- CMD [ARGS...]",
    )  # fmt: skip
    _add_run_opts(run)
    _add_common(run)
    run.add_argument("cmd", nargs=argparse.REMAINDER, metavar="-- CMD [ARGS...]", help="the command to run")
    prep = sub.add_parser(
        "prepare", help="install packages and build the cached kernel + initramfs; print timings"
    )
    prep.add_argument("--rebuild", action="store_true", help="rebuild the initramfs even if cached")
    _add_common(prep)
    det = sub.add_parser("detect", help="print which mode `run` would use (host or vm) and why")
    det.add_argument("--force-mode", choices=MODES, default=os.environ.get(FORCE_ENV, "auto"))
    _add_common(det)
    st = sub.add_parser(
        "selftest", help="run the built-in candump/cansend/python-can check on vcan0 and print its verdict"
    )
    _add_run_opts(st, need_out=False)
    _add_common(st)
    return ap


def _setup_logging(args: argparse.Namespace) -> None:
    level = logging.DEBUG if args.verbose else logging.WARNING if args.quiet else logging.INFO
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("vcan-guest: %(message)s"))
    log.handlers[:] = [handler]
    log.setLevel(level)
    log.propagate = False


def _unavailable(why: str) -> int:
    print(f"vcan-guest: error: no vcan0 possible here: {why}", file=sys.stderr, flush=True)
    return EXIT_UNAVAILABLE


def _choose(mode: str, *, install: bool) -> tuple[str, str]:
    """Return ``(mode, host_reason)`` with mode ``host`` or ``vm``.

    Raises:
        GuestUnavailableError: neither is possible (or ``unavailable`` was forced).
    """
    if mode == "unavailable":
        raise GuestUnavailableError(
            "the host kernel has no usable vcan0 and no QEMU guest is possible (forced by --force-mode)"
        )
    if mode == "vm":
        return "vm", "vm mode forced"
    host = probe("vcan0")
    if host.usable:
        return "host", host.reason
    if mode == "host":
        raise GuestUnavailableError(f"host mode forced but {host.reason}")
    return "vm", host.reason


def _run(args: argparse.Namespace, cmd: Sequence[str]) -> int:
    if not cmd:
        print("vcan-guest: error: no command given (usage: run --out DIR -- CMD [ARGS...])", file=sys.stderr)
        return EXIT_UNAVAILABLE
    out_dir = Path(args.out).expanduser().resolve()
    try:
        mode, host_reason = _choose(args.force_mode, install=not args.no_install)
    except GuestUnavailableError as exc:
        return _unavailable(str(exc))
    report: RunReport
    if mode == "host":
        out_dir.mkdir(parents=True, exist_ok=True)
        report = run_host(cmd, out_dir=out_dir, timeout_s=args.timeout, env_extra=args.env)
    else:
        t0 = time.monotonic()
        try:
            image = prepare(install=not args.no_install)
        except GuestUnavailableError as exc:
            return _unavailable(f"{host_reason}, and no QEMU guest: {exc}")
        log.info("%s; using the QEMU guest", host_reason)
        out_dir.mkdir(parents=True, exist_ok=True)
        t_prep = time.monotonic() - t0
        report = run_vm(
            image, cmd, out_dir=out_dir, timeout_s=args.timeout, memory_mb=args.memory, smp=args.smp,
            env_extra=args.env, tmpfs=args.tmpfs, ifaces=(("vcan0", 72 if args.fd else 16),),
        )  # fmt: skip
        report.extra["prepare_s"] = round(t_prep, 3)
    report.write(out_dir)
    if report.mode == "vm":
        boot = f"{report.boot_s:.1f} s" if report.boot_s is not None else "-"
        cmd_s = f"{report.command_s:.1f} s" if report.command_s is not None else "-"
        log.info(
            "vm: boot %s + command %s = %.1f s wall; exit %d", boot, cmd_s, report.total_s, report.returncode
        )
    else:
        log.info("host: command %.1f s wall; exit %d", report.total_s, report.returncode)
    return report.returncode


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    args = build_parser().parse_args(argv)
    _setup_logging(args)
    try:
        return _main(args)
    except KeyboardInterrupt:  # e.g. Ctrl-C during apt-get (the guest run handles its signals itself)
        print("vcan-guest: interrupted", file=sys.stderr)
        return 130


def _main(args: argparse.Namespace) -> int:
    if args.action == "run":
        cmd = list(args.cmd)
        if cmd[:1] == ["--"]:
            cmd = cmd[1:]
        return _run(args, cmd)
    if args.action == "selftest":
        if args.out is None:
            args.out = Path("out/vcan-selftest")
        out = Path(args.out).expanduser().resolve()
        pp = os.environ.get("PYTHONPATH")
        args.env.append(f"PYTHONPATH={REPO_ROOT}{os.pathsep + pp if pp else ''}")
        return _run(args, [sys.executable, "-m", "tools.vcan_guest.selftest", str(out)])
    if args.action == "detect":
        try:
            mode, reason = _choose(args.force_mode, install=not args.no_install)
        except GuestUnavailableError as exc:
            return _unavailable(str(exc))
        print(f"{mode}: {reason}")
        return 0
    # prepare
    t0 = time.monotonic()
    try:
        image = prepare(install=not args.no_install, rebuild=args.rebuild)
    except GuestUnavailableError as exc:
        return _unavailable(f"no QEMU guest: {exc}")
    log.info("prepare: %.1f s total", time.monotonic() - t0)
    print(
        f"kernel {image.kernel_version}\nvmlinuz {image.vmlinuz}\ninitrd {image.initrd}\ncache {cache_root()}"
    )
    return 0
