"""A local python-can-remote hub: ``python -m can_remote --interface virtual`` bound to 127.0.0.1.

Two processes on a machine without kernel CAN share a bus through it: each opens
``can.Bus(interface="remote", channel=hub.channel)``.  The hub serves python-can's in-process
``virtual`` interface, so every client sees every other client's frames (not its own), in order.
Bound to 127.0.0.1 only: nothing leaves the machine (unlike ``udp_multicast``, which is never used).

    with Hub() as hub:
        print(hub.channel)          # ws://127.0.0.1:PORT/
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import TracebackType

HOST = "127.0.0.1"


def free_port() -> int:
    """A TCP port that was free on 127.0.0.1 a moment ago (the hub start retries on a race)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((HOST, 0))
        return int(s.getsockname()[1])


class HubError(RuntimeError):
    """The hub did not come up."""


class Hub:
    """Start/stop a ``can_remote`` hub subprocess on a free 127.0.0.1 port."""

    def __init__(self, port: int | None = None, log_path: str | Path | None = None,
                 start_timeout_s: float = 20.0, rt_priority: int | None = None) -> None:
        """``rt_priority``: try SCHED_FIFO for the hub (it forwards every frame; on a loaded machine its
        scheduling latency is the transport latency).  Silently stays normal where not permitted."""
        self.port = port
        self.rt_priority = rt_priority
        self.start_timeout_s = start_timeout_s
        default_log = Path(tempfile.gettempdir()) / f"can_remote_hub_{id(self)}.log"
        self.log_path = Path(log_path) if log_path else default_log
        self.proc: subprocess.Popen[bytes] | None = None

    @property
    def channel(self) -> str:
        """python-can channel of the ``remote`` interface for this hub."""
        return f"ws://{HOST}:{self.port}/"

    def bus_args(self) -> list[str]:
        """CLI arguments (python-can convention) for ``abs-ecu`` / ``abs-plant``."""
        return ["-i", "remote", "-c", self.channel]

    def start(self) -> Hub:
        for _attempt in range(3):
            if self.port is None or _attempt:
                self.port = free_port()
            with open(self.log_path, "wb") as log:
                self.proc = subprocess.Popen(
                    [sys.executable, "-m", "can_remote", "--interface", "virtual", "-H", HOST,
                     "-p", str(self.port)],
                    stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                )
            if self._wait_ready():
                if self.rt_priority is not None and self.proc is not None:
                    with contextlib.suppress(AttributeError, OSError):  # not permitted: normal priority
                        os.sched_setscheduler(self.proc.pid, os.SCHED_FIFO, os.sched_param(self.rt_priority))
                return self
            self.stop()
        raise HubError(f"python-can-remote hub did not start (see {self.log_path})")

    def _wait_ready(self) -> bool:
        end = time.monotonic() + self.start_timeout_s
        while time.monotonic() < end:
            if self.proc is None or self.proc.poll() is not None:
                return False
            try:
                with socket.create_connection((HOST, int(self.port or 0)), timeout=0.5):
                    return True
            except OSError:
                time.sleep(0.05)
        return False

    def stop(self) -> None:
        """Terminate the hub (SIGTERM, then SIGKILL after 5 s)."""
        p, self.proc = self.proc, None
        if p is None or p.poll() is not None:
            return
        p.terminate()
        try:
            p.wait(5.0)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5.0)

    def __enter__(self) -> Hub:
        return self.start()

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()
