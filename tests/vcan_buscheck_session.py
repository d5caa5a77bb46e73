"""Guest side of tests/test_vcan_buscheck.py: ``abs-buscheck`` live on vcan0 while ECU and plant run.

``python tests/vcan_buscheck_session.py OUT_DIR`` (inside ``python -m tools.vcan_guest run``): starts
``candump -L vcan0 > OUT/candump.log`` and ``abs-buscheck -i socketcan -c vcan0 --no-timing --json
OUT/live.json`` (stdout in ``OUT/buscheck.out``), waits until the checker listens, runs one lockstep stop
with ``abs-ecu`` + ``abs-plant`` exactly as :func:`tools.vcan_guest.e2e_run.run_one` does, then ends the
checker with SIGINT (as Ctrl-C) and candump with SIGTERM.  ``OUT/session.json``: the run record, exit codes.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path

from tools.vcan_guest.e2e_run import (
    BUS_ARGS,
    IFACE,
    START_TIMEOUT_S,
    RunSpec,
    _guest_rcvbuf,
    _stop,
    _tool,
    _wait_output,
    run_one,
)

#: One short stop with IDEAL sensing, so every message of the DBC is on the bus.
RUN = RunSpec("dry_asphalt", 3.0, "ideal", 0)


def main(out: Path) -> int:
    out.mkdir(parents=True, exist_ok=True)
    _guest_rcvbuf()  # 8 MiB socket buffers: a descheduled reader must not lose frames (see e2e_run)
    env = dict(os.environ)
    with (out / "candump.log").open("wb") as fh:
        candump = subprocess.Popen(["candump", "-L", IFACE], stdout=fh, stderr=subprocess.DEVNULL,
                                   stdin=subprocess.DEVNULL)
    with (out / "buscheck.out").open("wb") as fh:
        checker = subprocess.Popen([*_tool("abs-buscheck", "buscheck"), *BUS_ARGS, "--no-timing",
                                    "--refresh", "2", "--json", str(out / "live.json")],
                                   stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env)
    result: dict[str, object] = {}
    try:
        if not _wait_output(checker, out / "buscheck.out", "listening on", START_TIMEOUT_S):
            result["error"] = "abs-buscheck did not start listening"
            return 1
        rec = run_one(RUN, out, env)
        result["run"] = asdict(rec)
        time.sleep(0.3)  # the checker has read the ECU's last safe-state frames
        return 0 if rec.ok else 1
    finally:
        result["buscheck_rc"] = _stop(checker, signal.SIGINT)
        result["candump_rc"] = _stop(candump, signal.SIGTERM)
        (out / "session.json").write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1])))
