"""Worst-case CAN bus load of the DBC schedule: ``python -m bench.busload [--bitrate N] [--json PATH]``.

Frame length, classic CAN, 11-bit ID, worst-case bit stuffing, 3-bit interframe space included
(can-utils ``canframelen.h``, after Davis et al. 2007)::

    bits(n) = 55 + 10 * n        (n = DLC in bytes; 135 bits for an 8-byte frame)

load = sum over messages of bits(DLC) * (1000 / GenMsgCycleTime_ms) / bitrate. The default schedule is every
vehicle message plus ``SIM_Control``; the harness truth frames (``GenMsgSendType = CyclicIfActive``, sent
only in IDEAL-sensing runs) are added with ``--include-sim``. Both totals are always reported.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from cantools.database.can import Database

from bench.common import write_json
from common import cli
from common.outputs import output_file
from dbc import load_database
from dbc.bus import bitrate_bps, frame_bits_worst_case

__all__ = ["DEFAULT_BITRATE", "LOAD_BUDGET_PERCENT", "frame_bits_worst_case", "schedule"]

DEFAULT_BITRATE = bitrate_bps()  # bit/s: the DBC's Baudrate attribute, see docs/can.md "Bitrate"
LOAD_BUDGET_PERCENT = 50.0  # design target for the default schedule


def is_ideal_only(msg: Any) -> bool:
    """Harness frames sent only in IDEAL-sensing runs (not part of the default schedule)."""
    return msg.send_type == "CyclicIfActive"


def schedule(db: Database, bitrate: int, include_sim: bool) -> dict[str, Any]:
    """Per-message and total load of the cyclic schedule at ``bitrate`` bit/s."""
    rows = []
    total_bits = 0.0
    total_frames = 0.0
    for m in sorted(db.messages, key=lambda m: m.frame_id):
        if is_ideal_only(m) and not include_sim:
            continue
        rate = 1000.0 / m.cycle_time
        bits = frame_bits_worst_case(m.length, m.is_extended_frame)
        total_bits += bits * rate
        total_frames += rate
        rows.append({"name": m.name, "frame_id": m.frame_id, "dlc": m.length, "cycle_ms": m.cycle_time,
                     "bits": bits, "frames_per_s": rate, "load_percent": 100.0 * bits * rate / bitrate})
    return {"bitrate": bitrate, "include_sim": include_sim, "load_percent": 100.0 * total_bits / bitrate,
            "bits_per_s": total_bits, "frames_per_s": total_frames, "messages": rows}


def format_table(result: dict[str, Any]) -> str:
    """Human-readable table of one :func:`schedule` result."""
    head = f"{'message':22s} {'id':>5s} {'dlc':>3s} {'cycle':>6s} {'bits':>4s} {'frames/s':>8s} {'load':>7s}"
    lines = [head]
    for r in result["messages"]:
        lines.append(f"{r['name']:22s} 0x{r['frame_id']:03X} {r['dlc']:3d} {r['cycle_ms']:4d}ms "
                     f"{r['bits']:4d} {r['frames_per_s']:8.0f} {r['load_percent']:6.2f}%")
    lines.append(f"{'total':22s} {'':5s} {'':3s} {'':6s} {'':4s} {result['frames_per_s']:8.0f} "
                 f"{result['load_percent']:6.2f}%  at {result['bitrate'] / 1e3:.0f} kbit/s")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    p = cli.ArgumentParser(prog="python -m bench.busload", description=__doc__.splitlines()[0])
    p.add_argument("--bitrate", type=cli.number(10_000, 8_000_000, integer=True, unit="bit/s"),
                   default=DEFAULT_BITRATE, help=f"bit/s (default {DEFAULT_BITRATE}, the DBC's Baudrate)")
    p.add_argument("--json", type=output_file((".json",)), help="write the result as JSON")
    p.add_argument("--include-sim", action="store_true",
                   help="headline figure includes the IDEAL-run truth frames")
    return p


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    db = load_database()
    default = schedule(db, args.bitrate, include_sim=False)
    with_sim = schedule(db, args.bitrate, include_sim=True)
    head = with_sim if args.include_sim else default
    print(format_table(head))
    other = default if args.include_sim else with_sim
    print(f"\n{'with' if other['include_sim'] else 'without'} IDEAL-run truth frames: "
          f"{other['load_percent']:.2f}%  (the {LOAD_BUDGET_PERCENT:.0f}% budget applies to the default "
          "schedule)")
    result = dict(head)
    result["load_percent_default"] = default["load_percent"]
    result["load_percent_with_sim"] = with_sim["load_percent"]
    result["budget_percent"] = LOAD_BUDGET_PERCENT
    result["formula"] = "bits = 55 + 10*DLC (11-bit ID, worst-case stuffing, 3-bit IFS; canframelen.h)"
    write_json(args.json, result)
    return 0 if default["load_percent"] <= LOAD_BUDGET_PERCENT else 1


def main(argv: list[str] | None = None) -> int:
    """CLI entry point; exit code 1 if the default schedule exceeds the 50 % budget, 2 on bad input."""
    return cli.run(lambda: _main(argv), "python -m bench.busload")


if __name__ == "__main__":
    sys.exit(main())
