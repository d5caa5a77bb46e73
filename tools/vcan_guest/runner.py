"""Run a command on vcan0: directly on a CAN-capable host, or inside the QEMU/TCG guest.

Both paths stream the command's stdout/stderr live, enforce ``timeout`` (the whole process tree or the
guest is killed), kill everything on SIGINT/SIGTERM, write ``<out>/vcan-guest.json`` with timings and
return the command's exit code.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import logging
import os
import select
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import FrameType

from tools.vcan_guest import EXIT_TIMEOUT
from tools.vcan_guest.prepare import GuestImage

log = logging.getLogger("vcan-guest")

#: Exit code when the guest itself failed (boot, module load, mounts) before the command's result.
EXIT_GUEST_FAILED = 3
#: Exit code of the command when its working directory is not visible inside the guest.
EXIT_NO_CWD = 125

#: Environment variables passed into the guest when set on the host (plus LC_* and --env).
SAFE_ENV = (
    "PATH", "HOME", "USER", "LOGNAME", "SHELL", "LANG", "LANGUAGE", "TZ", "TERM",
    "VIRTUAL_ENV", "PYTHONPATH", "PYTHONHASHSEED", "PYTHONDONTWRITEBYTECODE", "PYTHONWARNINGS",
    "PYTHONUNBUFFERED", "PYTHONIOENCODING", "PYTHONUTF8", "CI",
)  # fmt: skip

#: Default scratch mounts inside the guest: (kind, path, mode). /run (required by the init scripts) is an
#: empty tmpfs; /tmp and /var/tmp are overlays (host files stay visible, e.g. a checkout in /tmp;
#: writes go to guest RAM).
DEFAULT_MOUNTS: tuple[tuple[str, str, str], ...] = (
    ("tmpfs", "/run", "0755"),
    ("overlay", "/tmp", "1777"),
    ("overlay", "/var/tmp", "1777"),
)

_PORTS = ("ctl", "out", "err")
_GRACE_AFTER_EXIT_S = 15.0


@dataclass
class RunReport:
    """What ``vcan-guest.json`` records about one run."""

    mode: str
    command: list[str]
    returncode: int
    timed_out: bool = False
    interrupted: bool = False
    boot_s: float | None = None
    command_s: float | None = None
    total_s: float = 0.0
    kernel_version: str | None = None
    guest_uptime_ready_s: float | None = None
    error: str | None = None
    extra: dict[str, object] = field(default_factory=dict)

    def write(self, out_dir: Path) -> None:
        """Write the report as JSON into ``out_dir/vcan-guest.json``."""
        (out_dir / "vcan-guest.json").write_text(json.dumps(asdict(self), indent=1) + "\n")


class _StopSignalError(Exception):
    """Raised from the SIGINT/SIGTERM handler to unwind and kill the child."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


@contextlib.contextmanager
def _signals_raise() -> Iterator[None]:
    """While active, SIGINT/SIGTERM/SIGHUP raise :class:`_StopSignalError` in the main thread."""

    def handler(signum: int, _frame: FrameType | None) -> None:
        raise _StopSignalError(signum)

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _die_with_parent() -> None:
    """preexec_fn: the child gets SIGKILL if the harness dies (even by SIGKILL)."""
    with contextlib.suppress(Exception):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG


def _kill_group(proc: subprocess.Popen[bytes], grace_s: float = 3.0) -> None:
    """SIGTERM the child's process group, then SIGKILL it; reap the child."""
    for sig, wait_s in ((signal.SIGTERM, grace_s), (signal.SIGKILL, 10.0)):
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, sig)
        try:
            proc.wait(timeout=wait_s)
        except subprocess.TimeoutExpired:
            continue
        # the leader is gone; make sure nothing else of its group survives
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)
        return


def _rc_from_wait(rc: int) -> int:
    return 128 - rc if rc < 0 else rc


def guest_env(extra: Sequence[str] = ()) -> dict[str, str]:
    """The environment the command gets inside the guest: a safe subset of ours plus ``extra``.

    ``extra`` items are ``NAME=VALUE`` (set) or ``NAME`` (copied from the host when set).
    """
    env = {k: v for k, v in os.environ.items() if k in SAFE_ENV or k.startswith("LC_")}
    for item in extra:
        name, eq, value = item.partition("=")
        if eq:
            env[name] = value
        elif name in os.environ:
            env[name] = os.environ[name]
    env.setdefault("PATH", "/usr/local/bin:/usr/bin:/bin:/usr/local/sbin:/usr/sbin:/sbin")
    env.setdefault("PYTHONUNBUFFERED", "1")  # the streams are pipes, not a tty: keep python output live
    env["VCAN_GUEST_MODE"] = "vm"
    return env


def _qemu_path(p: Path | str) -> str:
    """Escape a path for a QEMU ``-option key=value,...`` list (commas are doubled)."""
    return str(p).replace(",", ",,")


def _check_path(p: str, what: str) -> None:
    if "\n" in p or "\r" in p:
        raise ValueError(f"{what} must not contain a newline: {p!r}")


def _host_env() -> str:
    """The host's ``env`` program as a shell word (busybox env only as a last resort)."""
    for cand in ("/usr/bin/env", "/bin/env"):
        if Path(cand).is_file():
            return shlex.quote(cand)
    return "/run/vcan-guest/busybox env"


def write_job(
    job_dir: Path,
    cmd: Sequence[str],
    *,
    cwd: Path,
    out_dir: Path,
    env: Mapping[str, str],
    mounts: Sequence[tuple[str, str, str]],
    ifaces: Sequence[tuple[str, int]],
) -> None:
    """Write the per-run files of the read-only ``job`` share (see ``scripts.py``)."""
    if cmd and "=" in cmd[0]:
        raise ValueError(f"the command name must not contain '=': {cmd[0]!r}")
    lines = []
    for kind, path, mode in mounts:
        _check_path(path, "a scratch mount path")
        lines.append(f"{kind} {mode} {path}")
    _check_path(str(out_dir), "--out")
    lines.append(f"9p out {out_dir}")
    (job_dir / "mounts").write_text("\n".join(lines) + "\n")
    (job_dir / "ifaces").write_text("".join(f"{n} {mtu}\n" for n, mtu in ifaces))
    q = shlex.quote
    msg = (
        f"vcan-guest: cannot cd to {cwd} inside the guest (hidden by a tmpfs, or missing); run from elsewhere"
    )
    script = [
        f"cd -- {q(str(cwd))} 2>/dev/null || {{ echo {q(msg)} >&2; exit {EXIT_NO_CWD}; }}",
        # the host's env by absolute path: busybox's would run its own applets instead of host programs
        f"exec {_host_env()} -i "
        + " ".join(q(f"{k}={v}") for k, v in sorted(env.items()))
        + " "
        + " ".join(q(a) for a in cmd),
    ]
    (job_dir / "job.sh").write_text("\n".join(script) + "\n")


def qemu_argv(
    image: GuestImage, job_dir: Path, out_dir: Path, sock_dir: Path, *, memory_mb: int, smp: int
) -> list[str]:
    """The qemu-system-x86_64 command line (TCG, no network, no display, 9p shares, virtio-serial)."""
    qemu = shutil.which("qemu-system-x86_64") or "qemu-system-x86_64"
    argv = [
        # -cpu max: the default qemu64 model lacks SSSE3/SSE4.x/POPCNT, and numpy 2.x (the plant) dies
        # with SIGILL at import on it
        qemu, "-accel", "tcg", "-cpu", "max",
        "-nodefaults", "-no-user-config", "-display", "none", "-no-reboot",
        "-m", str(memory_mb), "-smp", str(smp), "-nic", "none",
        "-kernel", str(image.vmlinuz), "-initrd", str(image.initrd),
        "-append", "console=ttyS0 panic=-1 loglevel=4 quiet edd=off mitigations=off tsc=reliable",
        "-chardev", f"file,id=con,path={_qemu_path(out_dir / 'vcan-guest-console.log')}",
        "-serial", "chardev:con",
        "-fsdev", "local,id=fsroot,path=/,security_model=none,readonly=on,multidevs=remap",
        "-device", "virtio-9p-pci,fsdev=fsroot,mount_tag=host",
        "-fsdev", f"local,id=fsjob,path={_qemu_path(job_dir)},security_model=none,readonly=on",
        "-device", "virtio-9p-pci,fsdev=fsjob,mount_tag=job",
        "-fsdev", f"local,id=fsout,path={_qemu_path(out_dir)},security_model=none,multidevs=remap",
        "-device", "virtio-9p-pci,fsdev=fsout,mount_tag=out",
        "-device", "virtio-serial-pci,id=vser",
    ]  # fmt: skip
    for port in _PORTS:
        argv += [
            "-chardev", f"socket,id=ch{port},path={_qemu_path(sock_dir / f'{port}.sock')}",
            "-device", f"virtserialport,bus=vser.0,chardev=ch{port},name=vcan-guest.{port}",
        ]  # fmt: skip
    return argv


def run_vm(
    image: GuestImage,
    cmd: Sequence[str],
    *,
    out_dir: Path,
    timeout_s: float,
    memory_mb: int = 1024,
    smp: int = 2,
    env_extra: Sequence[str] = (),
    tmpfs: Sequence[str] = (),
    ifaces: Sequence[tuple[str, int]] = (("vcan0", 16),),
) -> RunReport:
    """Boot the guest, run ``cmd`` on vcan0 inside, stream its output; return the report."""
    t0 = time.monotonic()
    report = RunReport(mode="vm", command=list(cmd), returncode=EXIT_GUEST_FAILED)
    report.kernel_version = image.kernel_version
    mounts = [*DEFAULT_MOUNTS, *(("tmpfs", str(Path(p).resolve()), "1777") for p in tmpfs)]
    with tempfile.TemporaryDirectory(prefix="vcan-guest-") as tmp:
        tmpd = Path(tmp)
        job_dir = tmpd / "job"
        job_dir.mkdir()
        write_job(
            job_dir,
            cmd,
            cwd=Path.cwd(),
            out_dir=out_dir,
            env=guest_env(env_extra),
            mounts=mounts,
            ifaces=ifaces,
        )
        listeners: dict[str, socket.socket] = {}
        for port in _PORTS:
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            s.bind(str(tmpd / f"{port}.sock"))
            s.listen(1)
            s.setblocking(False)
            listeners[port] = s
        argv = qemu_argv(image, job_dir, out_dir, tmpd, memory_mb=memory_mb, smp=smp)
        log.debug("qemu: %s", shlex.join(argv))
        log.info("booting the guest (kernel %s, TCG, %d MiB, %d vCPU)", image.kernel_version, memory_mb, smp)
        proc: subprocess.Popen[bytes] | None = None
        try:
            with _signals_raise():
                proc = subprocess.Popen(
                    argv,
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.PIPE,
                    start_new_session=True,
                    preexec_fn=_die_with_parent,
                )
                _Pump(proc, listeners, report, t0).run(t0 + timeout_s, timeout_s)
        except _StopSignalError as stop:
            report.interrupted = True
            report.returncode = 128 + stop.signum
            report.error = f"interrupted by signal {stop.signum}; guest killed"
            log.error("%s", report.error)
        finally:
            if proc is not None and proc.poll() is None:
                _kill_group(proc)
            elif proc is not None:
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.killpg(proc.pid, signal.SIGKILL)
            for s in listeners.values():
                s.close()
    report.total_s = round(time.monotonic() - t0, 3)
    return report


class _Pump:
    """Forward the guest's ports to our stdout/stderr and follow ``ctl`` until qemu exits."""

    def __init__(
        self, proc: subprocess.Popen[bytes], listeners: dict[str, socket.socket], report: RunReport, t0: float
    ) -> None:
        self.proc = proc
        self.listeners = listeners
        self.report = report
        self.t0 = t0
        self.conns: dict[socket.socket, str] = {}
        self.ctl_buf = b""
        self.qemu_err = b""
        self.qemu_stderr_open = True
        self.t_ready: float | None = None
        self.t_exit: float | None = None
        self.sinks = {"out": sys.stdout.buffer, "err": sys.stderr.buffer}

    def _handle(self, r: object) -> None:
        proc = self.proc
        assert proc.stderr is not None
        if r is proc.stderr:
            chunk = os.read(proc.stderr.fileno(), 65536)
            if not chunk:
                self.qemu_stderr_open = False
            self.qemu_err = (self.qemu_err + chunk)[-8192:]
            return
        assert isinstance(r, socket.socket)
        for name, lsock in self.listeners.items():
            if lsock is r:
                with contextlib.suppress(BlockingIOError):
                    c, _ = r.accept()
                    self.conns[c] = name
                return
        name = self.conns[r]
        try:
            data = r.recv(65536)
        except OSError:
            data = b""
        if not data:
            r.close()
            del self.conns[r]
            return
        if name == "ctl":
            self.ctl_buf += data
            while b"\n" in self.ctl_buf:
                line, self.ctl_buf = self.ctl_buf.split(b"\n", 1)
                self.t_ready, self.t_exit = _on_ctl(
                    line.decode(errors="replace"), self.report, self.t0, self.t_ready, self.t_exit
                )
        else:
            self.sinks[name].write(data)
            self.sinks[name].flush()

    def _fds(self) -> list[object]:
        fds: list[object] = [*self.listeners.values(), *self.conns]
        if self.qemu_stderr_open:
            fds.append(self.proc.stderr)
        return fds

    def run(self, deadline: float, timeout_s: float) -> None:
        """Loop until qemu exited and its ports are drained, or the deadline passed."""
        report = self.report
        while self.proc.poll() is None:
            now = time.monotonic()
            if now >= deadline:
                report.timed_out = True
                report.returncode = EXIT_TIMEOUT
                report.error = f"timeout after {timeout_s:g} s; guest killed"
                log.error("%s", report.error)
                _kill_group(self.proc)
                break
            if self.t_exit is not None and now - self.t_exit > _GRACE_AFTER_EXIT_S:
                log.warning("guest did not power off %g s after the command; killing it", _GRACE_AFTER_EXIT_S)
                _kill_group(self.proc)
                break
            ready, _, _ = select.select(self._fds(), [], [], min(0.25, max(0.0, deadline - now)))
            for r in ready:
                self._handle(r)
        # qemu is gone: its sockets are at EOF after what is still buffered; drain that
        drain_until = time.monotonic() + 2.0
        while self.conns and time.monotonic() < drain_until:
            ready, _, _ = select.select(list(self.conns), [], [], 0.1)
            if not ready:
                break
            for r in ready:
                self._handle(r)
        for c in self.conns:
            c.close()
        if self.qemu_stderr_open and self.proc.stderr is not None and self.proc.poll() is not None:
            self.qemu_err += self.proc.stderr.read()
        if self.qemu_err.strip():
            for line in self.qemu_err.decode(errors="replace").strip().splitlines()[-5:]:
                log.warning("qemu: %s", line)
        if self.t_exit is None and not report.timed_out and report.error is None:
            report.returncode = EXIT_GUEST_FAILED
            report.error = (
                "the guest stopped before the command finished (see vcan-guest-console.log in --out)"
            )
            log.error("%s", report.error)


def _on_ctl(
    line: str, report: RunReport, t0: float, t_ready: float | None, t_exit: float | None
) -> tuple[float | None, float | None]:
    parts = line.split()
    now = time.monotonic()
    if not parts:
        return t_ready, t_exit
    if parts[0] == "READY":
        t_ready = now
        report.boot_s = round(now - t0, 3)
        with contextlib.suppress(IndexError, ValueError):
            report.guest_uptime_ready_s = float(parts[1])
        log.info("guest ready after %.1f s; running: %s", report.boot_s, shlex.join(report.command))
    elif parts[0] == "EXIT":
        t_exit = now
        report.returncode = int(parts[1])
        if t_ready is not None:
            report.command_s = round(now - t_ready, 3)
    elif parts[0] == "FAIL":
        report.returncode = EXIT_GUEST_FAILED
        report.error = "guest setup failed: " + " ".join(parts[1:])
        log.error("%s", report.error)
        t_exit = now
    return t_ready, t_exit


def run_host(
    cmd: Sequence[str], *, out_dir: Path, timeout_s: float, env_extra: Sequence[str] = ()
) -> RunReport:
    """Run ``cmd`` directly (the host has vcan0); same timeout/signal/report behaviour as the VM path."""
    t0 = time.monotonic()
    report = RunReport(mode="host", command=list(cmd), returncode=0)
    env = dict(os.environ)
    for item in env_extra:
        name, eq, value = item.partition("=")
        if eq:
            env[name] = value
    env["VCAN_GUEST_MODE"] = "host"
    log.info("host has vcan0; running directly: %s", shlex.join(cmd))
    proc: subprocess.Popen[bytes] | None = None
    try:
        with _signals_raise():
            try:
                proc = subprocess.Popen(
                    list(cmd), env=env, start_new_session=True, preexec_fn=_die_with_parent
                )
            except OSError as exc:
                report.returncode = 127 if isinstance(exc, FileNotFoundError) else 126
                report.error = f"cannot run {cmd[0]}: {exc.strerror}"
                log.error("%s", report.error)
                return report
            try:
                report.returncode = _rc_from_wait(proc.wait(timeout=timeout_s))
            except subprocess.TimeoutExpired:
                report.timed_out = True
                report.returncode = EXIT_TIMEOUT
                report.error = f"timeout after {timeout_s:g} s; command killed"
                log.error("%s", report.error)
    except _StopSignalError as stop:
        report.interrupted = True
        report.returncode = 128 + stop.signum
        report.error = f"interrupted by signal {stop.signum}; command killed"
        log.error("%s", report.error)
    finally:
        if proc is not None:
            _kill_group(proc)
        report.total_s = round(time.monotonic() - t0, 3)
        report.command_s = report.total_s
    return report
