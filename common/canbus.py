"""The bus layer both processes run on: open the python-can bus and log of a command line, send and log.

``abs-ecu`` and ``abs-plant`` take the same bus options (``can.cli.add_bus_arguments``) and open them
with :func:`open_bus` (the same checks and one-line errors) and :func:`open_log`; their loops send
through one :class:`BusLink`, which logs every frame sent and received and never lets a full TX queue or
a failing log writer stop the loop.

Neutral ground (``common/``): python-can only, nothing of the project (tests/test_architecture.py).
"""

from __future__ import annotations

import argparse
import struct
import time
from pathlib import Path
from typing import Any

import can
import can.cli

from common.cli import UsageError

#: python-can interfaces refused: ``udp_multicast`` joins a multicast group on the default route, so its
#: frames would leave the machine (use socketcan, virtual or a python-can-remote hub on 127.0.0.1).
REFUSED_INTERFACES = {"udp_multicast": "socketcan, virtual or a remote hub"}


def check_interface(ns: argparse.Namespace) -> None:
    """Refuse an interface the project never uses (:data:`REFUSED_INTERFACES`): :class:`UsageError`."""
    use = REFUSED_INTERFACES.get(getattr(ns, "interface", None) or "")
    if use is not None:
        # it joins a multicast group on the default route: frames would leave the machine
        raise UsageError(f"{ns.interface} is not supported (use {use})")


def open_bus(ns: argparse.Namespace, hint: str = "") -> can.BusABC:
    """The bus of ``can.cli.add_bus_arguments`` options (checked by :func:`check_interface`); a bus that
    cannot be opened is one :class:`UsageError` line naming the interface, channel and cause, then
    ``hint`` (what else the tool accepts) where given."""
    check_interface(ns)
    try:
        return can.cli.create_bus_from_namespace(ns)
    except Exception as exc:  # python-can raises many types for a bad interface/channel/config
        cause = exc.__cause__ or exc  # python-can wraps the backend error in an ArgumentError
        where = f"interface {getattr(ns, 'interface', None)}, channel {getattr(ns, 'channel', None)}"
        more = f"; {hint}" if hint else ""
        raise UsageError(f"cannot open the CAN bus ({where}): {cause}{more}") from None


def open_log(path: Path | None) -> Any | None:
    """A python-can writer for ``--log`` (format by extension: .log .asc .blf), its folder created; None
    without a path."""
    if path is None:
        return None
    path.parent.mkdir(parents=True, exist_ok=True)
    return can.Logger(str(path))


class BusLink:
    """A loop's side of the bus: send classic 11-bit frames and log every frame sent and received.

    ``log``: a python-can listener (``can.Logger``) or None.  ``send`` returns False for a frame lost to a
    full TX queue (``can.CanError``; the receiver's E2E check sees the gap) and counts the frames sent in
    ``frames_tx``; a log writer that fails (disk full, a frame the format cannot hold) is counted in
    ``log_errors`` and the loop goes on.
    """

    def __init__(self, bus: can.BusABC, log: Any | None = None, channel: str | None = None) -> None:
        self.bus = bus
        self.log = log
        self.channel = channel
        self.frames_tx = 0
        self.log_errors = 0

    def send(self, frame_id: int, data: bytes, dlc: int) -> bool:
        """Send one frame (``data``: bytes, python-can keeps a bytearray by reference); logged when sent."""
        msg = can.Message(arbitration_id=frame_id, data=data, is_extended_id=False, dlc=dlc,
                          is_rx=False, timestamp=time.time(), channel=self.channel)
        try:
            self.bus.send(msg)
        except can.CanError:
            return False
        self.frames_tx += 1
        if self.log is not None:
            self.record(msg)
        return True

    def record(self, msg: can.Message) -> None:
        """Log one frame (a received one, or one sent elsewhere); a failing writer is counted, not raised."""
        try:
            self.log.on_message_received(msg)  # type: ignore[union-attr]
        except (OSError, ValueError, struct.error):
            self.log_errors += 1

    def close_log(self) -> None:
        """Flush and close the log (once)."""
        if self.log is not None:
            self.log.stop()
            self.log = None
