"""The POSIX board under the node's HAL (controller/c/posix/abs_hal_posix.c) on a real SocketCAN vcan0.

tests/c/test_hal_posix_vcan.c is built on the host and run by ``python -m tools.vcan_guest`` (the QEMU
guest here, directly on a host with kernel CAN; about 20 s under TCG): the HAL's raw socket against a
second one.  A frame the HAL sends arrives intact and is not echoed back to it; the peer's standard data
frames reach the drain callback in bus order with their payloads and clock stamps, while an extended and a
remote frame are not handed over; vcan reports error-active.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.vcan

ROOT = Path(__file__).resolve().parents[1]
HARNESS = [sys.executable, "-m", "tools.vcan_guest"]
GCC = shutil.which("gcc")
CHECKS = ("open-vcan0", "peer-socket", "send", "peer-receives", "own-frame-not-echoed",
          "drain-standard-data-frames", "bus-order-and-payload", "timestamps", "error-active")


@pytest.mark.skipif(GCC is None, reason="gcc not found on PATH")
def test_posix_hal_on_vcan0(tmp_path: Path) -> None:
    det = subprocess.run([*HARNESS, "detect"], cwd=ROOT, capture_output=True, text=True, timeout=60,
                         check=False)
    if det.returncode == 2 and not os.environ.get("CI"):
        pytest.skip(f"no vcan0 and no QEMU guest here: {det.stderr.strip()}")
    node = ROOT / "controller" / "c"
    exe = tmp_path / "test_hal_posix_vcan"
    subprocess.run([GCC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Wconversion", "-pedantic", "-Werror",
                    f"-I{node}", f"-I{node / 'posix'}", f"-I{ROOT / 'common' / 'c'}",
                    str(ROOT / "tests" / "c" / "test_hal_posix_vcan.c"),
                    str(node / "posix" / "abs_hal_posix.c"), "-o", str(exe)], check=True)
    res = subprocess.run([*HARNESS, "run", "--out", str(tmp_path), "--timeout", "240", "--", str(exe)],
                         cwd=ROOT, capture_output=True, text=True, timeout=300, check=False)
    lines = [ln for ln in res.stdout.splitlines() if ln.startswith(("ok ", "FAIL "))]
    assert res.returncode == 0, res.stdout + res.stderr
    assert [ln.split()[1] for ln in lines] == list(CHECKS) and all(ln.startswith("ok ") for ln in lines)
