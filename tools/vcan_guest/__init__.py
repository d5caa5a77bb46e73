"""vcan0 guest harness: run a command where a real ``vcan0`` exists.

On a host whose kernel has CAN (``vcan0`` exists or can be created) the command runs directly.
Otherwise a small QEMU/TCG guest is booted from Debian's stock kernel with the host root shared
read-only over 9p, ``vcan0`` is created inside, the command runs there with its stdout/stderr
streamed back live, and the harness exits with the command's exit code.

Entry point: ``python -m tools.vcan_guest --help``.
"""

from __future__ import annotations

__all__ = ["EXIT_TIMEOUT", "EXIT_UNAVAILABLE"]

#: Exit code when neither a host vcan0 nor a QEMU guest is possible.
EXIT_UNAVAILABLE = 2
#: Exit code when ``--timeout`` expired (same convention as coreutils ``timeout``).
EXIT_TIMEOUT = 124
