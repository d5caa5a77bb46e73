"""Self-test of the vcan0 path, meant to run *inside* the harness (guest or vcan host).

``python -m tools.vcan_guest.selftest OUT_DIR`` does, on vcan0:

1. starts ``candump -L vcan0 > OUT/candump.log`` and ``python -m can.logger -i socketcan -c vcan0
   -f OUT/canlogger.log`` in the background;
2. ``cansend vcan0 123#DEADBEEF`` (and an extended-id frame);
3. a python-can ``socketcan`` ping-pong between two python processes: this one sends ``0x200`` frames,
   a responder process (``--responder``) answers each with ``0x201`` and the payload reversed;
4. stops the recorders and writes ``OUT/selftest.json`` (expected frames, round-trip times, verdict).

It exits 0 when every step worked and both captures hold exactly the expected frames in order.
Host-side tests re-check the capture files independently.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

IFACE = "vcan0"
PING_ID = 0x200
PONG_ID = 0x201
N_PINGS = 20
CANSEND_FRAMES = ("123#DEADBEEF", "1ABCDEF0#0102030405060708")
_FRAME_RE = re.compile(r"^\((\d+\.\d+)\)\s+(\S+)\s+([0-9A-Fa-f]+)#([0-9A-Fa-f]*)")


def parse_capture(text: str) -> list[tuple[str, str, str]]:
    """``(channel, id, data)`` of each frame line of a ``candump -L`` / python-can ``.log`` file, in
    *bus order*: sorted (stably) by the kernel receive timestamp, not in the order the file has them.

    Ids are upper-case hex as written (3 digits standard, 8 extended), data upper-case hex.

    Why not file order: vcan loops each frame back through the *sending* CPU's backlog and delivers it
    to the sockets one after the other.  On an SMP kernel a frame sent meanwhile from another CPU (the
    responder's pong, sent as soon as the responder's socket got the ping) can reach some sockets
    before the ping does, so one recorder reads ``pong, ping`` while the other reads ``ping, pong``
    (the selftest's rare "42 vs 42 frames" failure under load).  The timestamp is taken when the frame
    enters the stack, before any delivery, so it orders causally related frames correctly everywhere.
    """
    frames = []
    for line in text.splitlines():
        m = _FRAME_RE.match(line.strip())
        if m:
            frames.append((float(m.group(1)), m.group(2), m.group(3).upper(), m.group(4).upper()))
    frames.sort(key=lambda f: f[0])
    return [f[1:] for f in frames]


def _ping_payload(i: int) -> bytes:
    return bytes([i & 0xFF, 0xA5, 0x5A, (i * 7) & 0xFF])


def expected_frames() -> list[tuple[str, str, str]]:
    """The frames, in order, that every capture of one self-test run must contain."""
    exp = []
    for f in CANSEND_FRAMES:
        ident, data = f.split("#")
        exp.append((IFACE, ident.upper(), data.upper()))
    for i in range(N_PINGS):
        p = _ping_payload(i)
        exp.append((IFACE, f"{PING_ID:03X}", p.hex().upper()))
        exp.append((IFACE, f"{PONG_ID:03X}", p[::-1].hex().upper()))
    return exp


def responder(n: int, timeout_s: float) -> int:
    """Answer ``n`` ping frames with pong frames (payload reversed) over python-can socketcan."""
    import can

    with can.Bus(interface="socketcan", channel=IFACE) as bus:
        print("READY", flush=True)
        done = 0
        deadline = time.monotonic() + timeout_s
        while done < n and time.monotonic() < deadline:
            msg = bus.recv(timeout=1.0)
            if msg is None or msg.arbitration_id != PING_ID or msg.is_extended_id:
                continue
            bus.send(can.Message(arbitration_id=PONG_ID, is_extended_id=False, data=bytes(msg.data)[::-1]))
            done += 1
    print(f"ANSWERED {done}", flush=True)
    return 0 if done == n else 1


def _wait_line(proc: subprocess.Popen[str], prefix: str, timeout_s: float) -> bool:
    """Read ``proc``'s stdout until a line starting with ``prefix`` (or EOF/timeout)."""
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout_s
    os.set_blocking(proc.stdout.fileno(), True)
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            return False
        if line.startswith(prefix):
            return True
    return False


def run(out: Path) -> int:
    """The whole self-test; returns 0 when it passed."""
    import can

    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    result: dict[str, object] = {"iface": IFACE, "mode": os.environ.get("VCAN_GUEST_MODE", "?")}
    errors: list[str] = []
    t0 = time.monotonic()
    with (out / "candump.log").open("wb") as dump_fh:
        candump = subprocess.Popen(["candump", "-L", IFACE], stdout=dump_fh, stderr=subprocess.PIPE)
    logger = subprocess.Popen(
        [sys.executable, "-m", "can.logger", "-i", "socketcan", "-c", IFACE,
         "-f", str(out / "canlogger.log")],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
    )  # fmt: skip
    peer = subprocess.Popen(
        [sys.executable, "-m", "tools.vcan_guest.selftest", "--responder", str(N_PINGS)],
        stdout=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    try:
        if not _wait_line(logger, "Connected to", 120):
            errors.append("can.logger did not connect")
        if not _wait_line(peer, "READY", 120):
            errors.append("responder did not start")
        result["recorders_ready_s"] = round(time.monotonic() - t0, 3)
        if candump.poll() is not None:
            errors.append(f"candump exited early ({candump.returncode})")
        result["cansend_rc"] = [
            subprocess.run(["cansend", IFACE, f], check=False).returncode for f in CANSEND_FRAMES
        ]
        if any(result["cansend_rc"]):  # type: ignore[arg-type]
            errors.append(f"cansend failed: {result['cansend_rc']}")
        rtts: list[float] = []
        with can.Bus(interface="socketcan", channel=IFACE) as bus:
            for i in range(N_PINGS):
                payload = _ping_payload(i)
                t = time.perf_counter()
                bus.send(can.Message(arbitration_id=PING_ID, is_extended_id=False, data=payload))
                deadline = t + 10.0
                got = None
                while time.perf_counter() < deadline:
                    msg = bus.recv(timeout=1.0)
                    if msg is not None and msg.arbitration_id == PONG_ID:
                        got = msg
                        break
                rtts.append((time.perf_counter() - t) * 1e6)
                if got is None or bytes(got.data) != payload[::-1]:
                    errors.append(f"ping {i}: no or wrong pong ({got})")
                    break
        result["rtt_us"] = {
            "n": len(rtts),
            "median": round(statistics.median(rtts), 1) if rtts else None,
            "max": round(max(rtts), 1) if rtts else None,
        }
        if peer.wait(timeout=30) != 0:
            errors.append(f"responder exited {peer.returncode}")
        time.sleep(0.5)  # let the recorders see the last frame
    finally:
        logger.send_signal(signal.SIGINT)  # can.logger closes its file on KeyboardInterrupt
        candump.send_signal(signal.SIGTERM)  # candump flushes and exits on SIGTERM
        for p in (logger, candump, peer):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    result["candump_rc"] = candump.returncode
    result["logger_rc"] = logger.returncode
    expected = expected_frames()
    dump = parse_capture((out / "candump.log").read_text(errors="replace"))
    logged = parse_capture((out / "canlogger.log").read_text(errors="replace"))
    result["expected"] = [list(f) for f in expected]
    result["candump_frames"] = len(dump)
    result["canlogger_frames"] = len(logged)
    if dump != expected:
        first = next((i for i, (a, b) in enumerate(zip(dump, expected, strict=False)) if a != b), None)
        detail = "" if first is None else f"; first difference at {first}: {dump[first]} != {expected[first]}"
        errors.append(f"candump capture != expected ({len(dump)} vs {len(expected)} frames){detail}")
    if logged != dump:
        errors.append(f"can.logger capture differs from candump's ({len(logged)} vs {len(dump)} frames)")
    result["errors"] = errors
    result["ok"] = not errors
    result["wall_s"] = round(time.monotonic() - t0, 3)
    (out / "selftest.json").write_text(json.dumps(result, indent=1) + "\n")
    verdict = "PASS" if not errors else "FAIL: " + "; ".join(errors)
    rtt = result["rtt_us"]
    print(f"selftest on {IFACE} ({result['mode']}): {verdict}; {len(dump)} frames captured; rtt {rtt} us")
    return 0 if not errors else 1


def main(argv: list[str] | None = None) -> int:
    """``python -m tools.vcan_guest.selftest OUT_DIR`` (or ``--responder N``, used internally)."""
    ap = argparse.ArgumentParser(prog="python -m tools.vcan_guest.selftest", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    ap.add_argument("out", nargs="?", type=Path, help="folder for candump.log, canlogger.log, selftest.json")
    ap.add_argument("--responder", type=int, metavar="N", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.responder is not None:
        return responder(args.responder, timeout_s=120.0)
    if args.out is None:
        ap.error("OUT_DIR is required")
    return run(args.out)


if __name__ == "__main__":
    sys.exit(main())
