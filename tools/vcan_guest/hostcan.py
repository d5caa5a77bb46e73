"""Does this host have a usable vcan0 (kernel CAN) so the command can run without a VM?"""

from __future__ import annotations

import contextlib
import logging
import shutil
import socket
import subprocess
from dataclasses import dataclass
from pathlib import Path

log = logging.getLogger("vcan-guest")


@dataclass(frozen=True)
class HostCan:
    """Result of probing the host: ``usable`` when ``iface`` can be bound with an AF_CAN raw socket."""

    usable: bool
    reason: str


def _af_can_socket() -> socket.socket:
    return socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)


def _ip(*args: str) -> bool:
    ip = shutil.which("ip")
    if ip is None:
        return False
    res = subprocess.run([ip, *args], capture_output=True, text=True, check=False, stdin=subprocess.DEVNULL)
    return res.returncode == 0


def _bindable(iface: str) -> bool:
    try:
        with contextlib.closing(_af_can_socket()) as s:
            s.bind((iface,))
        return True
    except OSError:
        return False


def _is_up(iface: str) -> bool:
    try:
        return bool(int((Path("/sys/class/net") / iface / "flags").read_text(), 16) & 0x1)
    except (OSError, ValueError):
        return False


def probe(iface: str = "vcan0", *, create: bool = True) -> HostCan:
    """Check (and, when allowed, create and bring up) ``iface`` on the host.

    The host counts as usable when an AF_CAN raw socket opens, ``iface`` exists (or ``modprobe vcan`` +
    ``ip link add dev IFACE type vcan`` create it), it is up, and a raw socket binds to it.
    """
    if not hasattr(socket, "AF_CAN"):
        return HostCan(False, "this Python/OS has no AF_CAN")
    try:
        _af_can_socket().close()
    except OSError as exc:
        return HostCan(False, f"the host kernel has no CAN (AF_CAN socket: {exc.strerror})")
    exists = (Path("/sys/class/net") / iface).exists()
    if not exists and create:
        if shutil.which("modprobe"):
            subprocess.run(["modprobe", "vcan"], capture_output=True, check=False, stdin=subprocess.DEVNULL)
        if _ip("link", "add", "dev", iface, "type", "vcan"):
            log.info("created %s on the host", iface)
        exists = (Path("/sys/class/net") / iface).exists()
    if not exists:
        return HostCan(False, f"no {iface} on the host and `ip link add dev {iface} type vcan` failed")
    if not _is_up(iface) and create:
        _ip("link", "set", "up", iface)
    if not _is_up(iface):
        return HostCan(False, f"{iface} exists on the host but is down (ip link set up {iface} failed)")
    if not _bindable(iface):
        return HostCan(False, f"{iface} exists but an AF_CAN raw socket cannot bind to it")
    return HostCan(True, f"the host has {iface}")
