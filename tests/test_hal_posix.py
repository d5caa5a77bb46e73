"""The POSIX board under the node's HAL (controller/c/posix/abs_hal_posix.c), the part that runs without
kernel CAN: tests/c/test_hal_posix.c built with gcc and run.

Checked: the SocketCAN error-frame state machine (warning, passive, bus-off counted once per entry,
restarted, overflow, error counters), the open error path naming the failing step, the wrapping
microsecond clock, absolute-deadline sleeps returning only after their deadline (lateness printed, never
asserted), SIGTERM ending a 30 s sleep through the stop flag, SCHED_FIFO taken or refused cleanly, the
recorded piezo command and watchdog kicks.  The socket itself needs a CAN interface: here PF_CAN is not
even available (the open fails at socket()), and the vcan guest (tools/vcan_guest) does not run it yet.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GCC = shutil.which("gcc")

pytestmark = pytest.mark.skipif(GCC is None or not sys.platform.startswith("linux"),
                                reason="needs gcc and Linux (SocketCAN headers)")


def test_posix_hal_without_kernel_can(tmp_path: Path) -> None:
    exe = tmp_path / "test_hal_posix"
    node = ROOT / "controller" / "c"
    inc = [node, node / "posix", ROOT / "common" / "c"]
    subprocess.run([GCC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Wconversion", "-pedantic", "-Werror",
                    *(f"-I{d}" for d in inc), str(ROOT / "tests" / "c" / "test_hal_posix.c"),
                    str(node / "posix" / "abs_hal_posix.c"), "-o", str(exe)],
                   check=True)
    res = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60, check=False)
    print(res.stdout)
    lines = res.stdout.splitlines()
    assert res.returncode == 0 and not [ln for ln in lines if ln.startswith("FAIL")], res.stdout + res.stderr
    names = {ln.split()[1] for ln in lines}
    assert {"bus-off", "error-passive", "open-error", "open-long-name", "clock-us", "sleep-until",
            "sigterm-ends-sleep", "stop-is-sticky", "sched-fifo", "safe-state", "reset-cause"} <= names
