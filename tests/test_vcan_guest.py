"""Tests of the vcan0 guest harness (``python -m tools.vcan_guest``).

One guest session per module runs the built-in self-test (candump, cansend, can.logger and a python-can
socketcan ping-pong between two processes) and exits with a chosen code; several tests then check its
files on the host. Two more short sessions prove that ``--timeout`` and SIGTERM kill the guest and leave
no qemu behind. On a host with kernel CAN the same tests run without the VM.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import pytest

from tools.vcan_guest.selftest import parse_capture

pytestmark = pytest.mark.vcan

REPO = Path(__file__).resolve().parents[1]
HARNESS = [sys.executable, "-m", "tools.vcan_guest"]
SESSION_RC = 42


def _harness(
    *args: str, timeout: float = 300, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*HARNESS, *args], cwd=REPO, capture_output=True, text=True, timeout=timeout, env=env, check=False
    )


def _frames(path: Path) -> list[tuple[str, str, str]]:
    """(channel, id, data) of each frame line of a candump -L / python-can .log capture, in bus order
    (kernel timestamp order: on an SMP guest two sockets may *read* a ping and its pong in different
    orders, see ``parse_capture``)."""
    return parse_capture(path.read_text())


def _procs_mentioning(token: str) -> list[str]:
    """Command lines of live processes whose argv contains ``token`` (this test process excluded)."""
    found = []
    for p in Path("/proc").iterdir():
        if not p.name.isdigit() or int(p.name) == os.getpid():
            continue
        try:
            cmdline = (p / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = next(
                (ln for ln in (p / "status").read_text().splitlines() if ln.startswith("State:")), ""
            )
        except OSError:
            continue
        if token in cmdline and "zombie" not in state:
            found.append(f"{p.name}: {cmdline}")
    return found


@pytest.fixture(scope="module")
def mode() -> str:
    """``host`` or ``vm``: what the harness will use here (skips where neither works, outside CI)."""
    res = _harness("detect", timeout=60)
    if res.returncode == 2 and not os.environ.get("CI"):
        pytest.skip(f"no vcan0 and no QEMU guest here: {res.stderr.strip()}")
    assert res.returncode == 0, res.stderr
    return res.stdout.split(":", 1)[0]


@dataclass
class Session:
    """Result of the module's one guest session."""

    out: Path
    proc: subprocess.CompletedProcess
    wall_s: float

    @property
    def selftest(self) -> dict:
        return json.loads((self.out / "selftest.json").read_text())


@pytest.fixture(scope="module")
def session(mode: str, tmp_path_factory: pytest.TempPathFactory) -> Session:
    """Boot once: self-test on vcan0, markers on stdout/stderr, then exit with SESSION_RC."""
    out = tmp_path_factory.mktemp("vcan-session")
    work = tmp_path_factory.mktemp("vcan-cwd")  # a cwd under /tmp: must be visible inside the guest
    (work / "marker.txt").write_text("cwd-visible\n")
    script = (
        'cat marker.txt; echo OUT-MARK; echo ERR-MARK >&2; "$1" -m tools.vcan_guest.selftest "$2"; '
        f'echo "selftest-rc=$?"; exit {SESSION_RC}'
    )
    pythonpath = os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))
    t0 = time.monotonic()
    proc = subprocess.run(
        [*HARNESS, "run", "--out", str(out), "--timeout", "240", "--",
         "sh", "-c", script, "vcan-session", sys.executable, str(out)],
        cwd=work, env=dict(os.environ, PYTHONPATH=pythonpath),
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    return Session(out=out, proc=proc, wall_s=time.monotonic() - t0)


def test_exit_code_propagates(session: Session) -> None:
    assert session.proc.returncode == SESSION_RC, session.proc.stderr
    assert "selftest-rc=0" in session.proc.stdout, session.proc.stdout + session.proc.stderr


def test_candump_capture_on_host(session: Session) -> None:
    frames = _frames(session.out / "candump.log")
    assert ("vcan0", "123", "DEADBEEF") in frames
    assert ("vcan0", "1ABCDEF0", "0102030405060708") in frames
    expected = [tuple(f) for f in session.selftest["expected"]]
    assert frames == expected


def test_python_can_between_two_processes(session: Session) -> None:
    st = session.selftest
    assert st["ok"], st["errors"]
    assert st["rtt_us"]["n"] == 20
    frames = _frames(session.out / "candump.log")
    pings = [f for f in frames if f[1] == "200"]
    pongs = [f for f in frames if f[1] == "201"]
    assert len(pings) == len(pongs) == 20
    for ping, pong in zip(pings, pongs, strict=True):
        assert bytes.fromhex(pong[2]) == bytes.fromhex(ping[2])[::-1]


def test_can_logger_agrees_with_candump(session: Session) -> None:
    logged = _frames(session.out / "canlogger.log")
    assert logged
    assert logged == _frames(session.out / "candump.log")


def test_streams_are_separate_and_clean(session: Session) -> None:
    out, err = session.proc.stdout.splitlines(), session.proc.stderr.splitlines()
    assert out[0] == "cwd-visible", "the caller's working directory (under /tmp) is not the guest's cwd"
    assert "OUT-MARK" in out and "OUT-MARK" not in err
    assert "ERR-MARK" in err and "ERR-MARK" not in out
    kernel = re.compile(r"^\[\s*\d+\.\d+\]")
    assert not [ln for ln in out if kernel.match(ln)], "kernel messages leaked into stdout"


def test_run_report(session: Session, mode: str) -> None:
    report = json.loads((session.out / "vcan-guest.json").read_text())
    assert report["mode"] == mode
    assert report["returncode"] == SESSION_RC
    if mode == "vm":
        assert report["boot_s"] and report["command_s"]
        assert (session.out / "vcan-guest-console.log").exists()
        assert "vm: boot" in session.proc.stderr
    boot, cmd = report["boot_s"], report["command_s"]
    print(f"session: {mode}, boot {boot} s, command {cmd} s, wall {session.wall_s:.1f} s")


def test_timeout_kills_guest(mode: str, tmp_path: Path) -> None:
    token = f"vcan-timeout-{uuid.uuid4().hex[:8]}"
    out = tmp_path / token
    t0 = time.monotonic()
    res = _harness("run", "--out", str(out), "--timeout", "12", "--", "sh", "-c", "sleep 300", token)
    elapsed = time.monotonic() - t0
    assert res.returncode == 124, res.stderr
    assert "timeout after 12 s" in res.stderr
    assert elapsed < 40
    time.sleep(0.5)
    assert _procs_mentioning(str(out)) == []
    assert _procs_mentioning(token) == []
    assert [p for p in _procs_mentioning("qemu-system") if token in p] == []


def test_sigterm_kills_guest_and_output_is_live(mode: str, tmp_path: Path) -> None:
    token = f"vcan-sigterm-{uuid.uuid4().hex[:8]}"
    out = tmp_path / token
    proc = subprocess.Popen(
        [
            *HARNESS,
            "run",
            "--out",
            str(out),
            "--timeout",
            "200",
            "--",
            "sh",
            "-c",
            "echo STARTED; sleep 300",
            token,
        ],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    watchdog = threading.Timer(120, proc.kill)
    watchdog.start()
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()  # arrives while the command still runs: output is streamed live
        assert line.strip() == "STARTED"
        assert proc.poll() is None
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 128 + signal.SIGTERM
    finally:
        watchdog.cancel()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    time.sleep(0.5)
    assert _procs_mentioning(str(out)) == []
    assert _procs_mentioning(token) == []


@pytest.mark.parametrize("how", ["flag", "env"])
def test_unavailable_error(how: str, tmp_path: Path) -> None:
    env = dict(os.environ)
    args = ["run", "--out", str(tmp_path / "x"), "--", "true"]
    if how == "flag":
        args[1:1] = ["--force-mode", "unavailable"]
    else:
        env["VCAN_GUEST_FORCE_MODE"] = "unavailable"
    res = _harness(*args, timeout=60, env=env)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("vcan-guest: error: no vcan0 possible here:")
    assert not (tmp_path / "x").exists()


def test_help_documents_usage() -> None:
    res = _harness("run", "--help", timeout=60)
    assert res.returncode == 0
    for word in ("--out DIR", "--timeout", "--memory", "-- CMD", "exit status", "vcan0"):
        assert word in res.stdout


def test_prepare_is_warm(mode: str) -> None:
    if mode != "vm":
        pytest.skip("host has vcan0; no guest image needed")
    t0 = time.monotonic()
    res = _harness("prepare", timeout=600)
    assert res.returncode == 0, res.stderr
    assert re.search(r"^initrd .*initrd-[0-9a-f]{16}\.cpio\.gz$", res.stdout, re.MULTILINE)
    assert time.monotonic() - t0 < 30


def test_forced_host_mode_without_kernel_can(mode: str, tmp_path: Path) -> None:
    if mode != "vm":
        pytest.skip("this host has kernel CAN")
    res = _harness("run", "--force-mode", "host", "--out", str(tmp_path / "x"), "--", "true", timeout=60)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == [res.stderr.strip()]
    assert "host mode forced but" in res.stderr
