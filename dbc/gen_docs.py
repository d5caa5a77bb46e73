"""Regenerate the generated sections of docs/can.md from the DBC: ``python -m dbc.gen_docs [--check]``.

Two blocks are generated so that they cannot drift from ``dbc/abs_piezo.dbc``: the message/signal
catalogue tables and the bit layouts, which are the verbatim output of ``python -m cantools dump``.
``--check`` exits 1 (and rewrites nothing) when docs/can.md is stale; tests/test_dbc.py runs it.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

from common.outputs import update_generated
from dbc import DBC_PATH, load_database
from dbc.codec import SignalSpec, message_attribute

DOC_PATH = Path(__file__).resolve().parents[1] / "docs" / "can.md"
BLOCKS = ("catalogue", "dump")


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def catalogue() -> str:
    """Markdown tables: one row per message, then one row per signal (DBC order)."""
    db = load_database()
    out = ["| ID | Message | DLC | Cycle | Send type | Sender | Receivers | E2E DataID |",
           "|---|---|---|---|---|---|---|---|"]
    for m in sorted(db.messages, key=lambda m: m.frame_id):
        protected = message_attribute(m, "E2E_Profile", "") == "P11C"
        did = int(message_attribute(m, "E2E_DataID", -1)) if protected else -1
        receivers = ", ".join(sorted({r for s in m.signals for r in s.receivers}))
        out.append(f"| 0x{m.frame_id:03X} | `{m.name}` | {m.length} | {m.cycle_time} ms | {m.send_type} | "
                   f"{m.senders[0]} | {receivers} | {f'0x{did:03X}' if did >= 0 else '-'} |")
    out += ["",
            "| Message | Signal | Start\\|len | Type | Factor | Offset | Min | Max | Unit | Init "
            "| SNA / values |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for m in sorted(db.messages, key=lambda m: m.frame_id):
        for i, s in enumerate(m.signals):
            spec = SignalSpec(i, s)
            choices = ", ".join(f"{k}={v}" for k, v in sorted((s.choices or {}).items()))
            out.append(f"| {m.name} | `{s.name}` | {s.start}\\|{s.length} | {'s' if s.is_signed else 'u'} | "
                       f"{_fmt(spec.scale)} | {_fmt(spec.offset)} | {_fmt(spec.minimum)} | "
                       f"{_fmt(spec.maximum)} | "
                       f"{s.unit} | {spec.initial_raw} | {choices} |")
    return "\n".join(out)


def dump() -> str:
    """Verbatim ``python -m cantools dump`` of the DBC, as a fenced block."""
    res = subprocess.run([sys.executable, "-m", "cantools", "dump", str(DBC_PATH)], check=True,
                         capture_output=True, text=True)
    body = "\n".join(line.rstrip() for line in res.stdout.splitlines()).strip("\n")
    return f"```text\n{body}\n```"


def render(text: str) -> str:
    """``text`` with every generated block replaced by its current content."""
    gen = {"catalogue": catalogue(), "dump": dump()}
    for name in BLOCKS:
        begin, end = f"<!-- BEGIN GENERATED {name} -->\n", f"<!-- END GENERATED {name} -->"
        pattern = re.compile(f"({re.escape(begin)}).*?({re.escape(end)})", re.S)
        if not pattern.search(text):
            raise ValueError(f"docs/can.md lacks the markers of block {name!r}")
        text = pattern.sub(lambda mt, body=gen[name]: mt.group(1) + body + "\n" + mt.group(2), text)
    return text


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    p = argparse.ArgumentParser(prog="python -m dbc.gen_docs", description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="exit 1 if docs/can.md is out of date")
    p.add_argument("--doc", type=Path, default=DOC_PATH)
    args = p.parse_args(argv)
    return update_generated(args.doc, render(args.doc.read_text(encoding="utf-8")), args.check,
                            "python -m dbc.gen_docs")


if __name__ == "__main__":
    sys.exit(main())
