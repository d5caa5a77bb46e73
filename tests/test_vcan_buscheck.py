"""``abs-buscheck`` live on a real SocketCAN vcan0 against the running ECU and plant (marker ``vcan``).

One harness session (QEMU guest here, directly on a host with vcan0) runs
``tests/vcan_buscheck_session.py``: the checker listens on ``-i socketcan -c vcan0`` while ``abs-ecu`` and
``abs-plant`` do one lockstep stop (timestamps are real, but a lockstep run's pace is the guest's, not
the DBC's: ``--no-timing``), and ``candump -L`` records the same bus.  The host then checks that the live
verdict is "conforms", that the live checker saw exactly the frames candump saw, and that checking the
candump file afterwards gives the same findings.  ``VCAN_BUSCHECK_OUT=DIR`` reuses an earlier session.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import can
import pytest

from buscheck.cli import main as buscheck_main
from dbc import load_database

pytestmark = pytest.mark.vcan

REPO = Path(__file__).resolve().parents[1]
HARNESS = [sys.executable, "-m", "tools.vcan_guest"]
GUEST_TIMEOUT_S = 300
DB = load_database()


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    reuse = os.environ.get("VCAN_BUSCHECK_OUT")
    if reuse:
        out = Path(reuse).resolve()
    else:
        det = subprocess.run([*HARNESS, "detect"], cwd=REPO, capture_output=True, text=True, timeout=60,
                             check=False)  # fmt: skip
        if det.returncode == 2 and not os.environ.get("CI"):
            pytest.skip(f"no vcan0 and no QEMU guest here: {det.stderr.strip()}")
        out = tmp_path_factory.mktemp("vcan-buscheck")
        t0 = time.monotonic()
        proc = subprocess.run(
            [*HARNESS, "run", "--out", str(out), "--timeout", str(GUEST_TIMEOUT_S), "--",
             sys.executable, str(REPO / "tests" / "vcan_buscheck_session.py"), str(out)],
            cwd=REPO, capture_output=True, text=True, timeout=GUEST_TIMEOUT_S + 60, check=False,
        )  # fmt: skip
        print(f"vcan buscheck session: {time.monotonic() - t0:.1f} s wall")
        log = out / "buscheck.out"
        checker = log.read_text(errors="replace") if log.exists() else ""
        assert proc.returncode == 0, proc.stdout + proc.stderr + checker
    return out, json.loads((out / "session.json").read_text())


def test_live_check_on_vcan0_conforms(session: tuple[Path, dict[str, Any]]) -> None:
    out, s = session
    assert s["run"]["ok"] and s["candump_rc"] == 0, s
    text = (out / "buscheck.out").read_text()
    assert s["buscheck_rc"] == 0, text  # exit 0: the traffic conforms
    rep = json.loads((out / "live.json").read_text())
    assert rep["conforms"] and rep["source"].startswith("live ") and "vcan0" in rep["source"]
    assert not rep["timing_checked"] and "timing NOT checked" in text
    assert {m["name"]: m["verdict"] for m in rep["messages"]} == {m.name: "ok" for m in DB.messages}
    assert rep["unknown"] == [] and rep["error_frames"] == 0
    # stdout is a file, not a terminal: periodic status lines while it ran, the final table at the end
    assert "CONFORMS" in text.splitlines()[-1]
    assert any(line.startswith("[") and "frames" in line for line in text.splitlines())


def test_live_checker_saw_every_frame_candump_saw(session: tuple[Path, dict[str, Any]]) -> None:
    out, _ = session
    rep = json.loads((out / "live.json").read_text())
    seen = Counter(DB.get_message_by_frame_id(m.arbitration_id).name
                   for m in can.LogReader(str(out / "candump.log")))
    assert {m["name"]: m["count"] for m in rep["messages"]} == {m.name: seen[m.name] for m in DB.messages}
    assert rep["frames"] == sum(seen.values()) > 1000


def test_candump_capture_gives_the_same_findings(session: tuple[Path, dict[str, Any]],
                                                 tmp_path: Path) -> None:
    out, _ = session
    rc = buscheck_main(["--log", str(out / "candump.log"), "--no-timing", "--json", str(tmp_path / "c.json")])
    assert rc == 0
    live = json.loads((out / "live.json").read_text())
    logged = json.loads((tmp_path / "c.json").read_text())
    # the "first: frame N" texts may differ: two sockets can read frames in different orders (the
    # timestamps, by which both check, are the kernel's and the same)
    keys = ("name", "count", "verdict", "dlc_mismatch", "crc_error", "wrong_data_id", "invalid_counter",
            "repeated", "skipped", "wrong_sequence", "lost", "out_of_range", "sna")
    assert [{k: m[k] for k in keys} for m in logged["messages"]] == [{k: m[k] for k in keys} for m in
                                                                      live["messages"]]
    for key in ("unknown", "frames", "violations"):
        assert logged[key] == live[key], key
