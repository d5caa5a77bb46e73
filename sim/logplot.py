"""Headless plots of a CAN log (any python-can format: .log, .asc, .blf), decoded with the DBC.

    python -m sim.logplot out/plant.log -o out/plant.png

Panels: wheel speeds (WSS) with the truth / estimated vehicle speed as wheel-equivalent, brake and
master-cylinder pressures, piezo voltage commands and valve modes, slip estimates (ABS_Diag).
Time axis: seconds from the first frame (log timestamps; not the control clock).
Uses matplotlib's Agg backend (no display needed).  ``cantools plot`` works on the same ``.log``
files as well: ``python -m cantools plot dbc/abs_piezo.dbc '*WhlSpd*' < out/plant.log``.
"""

from __future__ import annotations

import argparse
import struct
import sys
from collections import defaultdict
from pathlib import Path

import can
from can.io.blf import BLFParseError

from common import cli
from common.outputs import atomic_path, check_output_file, output_file
from dbc import load_database

PROG = "python -m sim.logplot"

WHEELS = ("FL", "FR", "RL", "RR")


def read_series(path: str | Path) -> dict[str, tuple[list[float], list[float]]]:
    """``{signal: (t_s, value)}`` for every decodable signal in the log (E2E not checked here)."""
    db = load_database()
    ids = {m.frame_id for m in db.messages}
    out: dict[str, tuple[list[float], list[float]]] = defaultdict(lambda: ([], []))
    t0: float | None = None
    for msg in can.LogReader(str(path)):
        if msg.is_error_frame or msg.arbitration_id not in ids:
            continue
        t0 = msg.timestamp if t0 is None else t0
        try:
            dec = db.decode_message(msg.arbitration_id, msg.data, decode_choices=False)
        except Exception:  # a corrupt frame in a log must not stop the plot
            continue
        for name, value in dec.items():
            ts, vs = out[name]
            ts.append(msg.timestamp - t0)
            vs.append(float(value))
    return dict(out)


def plot(path: str | Path, png: str | Path) -> Path:
    """Write the figure of log ``path`` to ``png``; returns the PNG path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = read_series(path)
    fig, ax = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    for w in WHEELS:
        if f"WhlSpd_{w}" in s:
            ax[0].plot(*s[f"WhlSpd_{w}"], lw=0.8, label=f"WhlSpd_{w}")
    if "SimVehSpd" in s:
        t, v = s["SimVehSpd"]
        ax[0].plot(t, [x / 0.30 for x in v], "k--", lw=1.0, label="SimVehSpd / r")
    ax[0].set_ylabel("rad/s")
    for w in WHEELS:
        if f"BrkPrs_{w}" in s:
            ax[1].plot(*s[f"BrkPrs_{w}"], lw=0.8, label=f"BrkPrs_{w}")
    if "MstCylPrs" in s:
        ax[1].plot(*s["MstCylPrs"], "k--", lw=1.0, label="MstCylPrs")
    ax[1].set_ylabel("bar")
    for w in WHEELS:
        if f"PzCmdVolt_{w}" in s:
            ax[2].plot(*s[f"PzCmdVolt_{w}"], lw=0.8, label=f"PzCmdVolt_{w}")
    ax[2].set_ylabel("V")
    for w in WHEELS:
        if f"Slip_{w}" in s:
            ax[3].plot(*s[f"Slip_{w}"], lw=0.8, label=f"Slip_{w} (ECU)")
    ax[3].set_ylabel("slip (-)")
    ax[3].set_xlabel("log time (s)")
    for a in ax:
        a.grid(True, alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7, ncol=5, loc="upper right")
    fig.suptitle(str(path))
    fig.tight_layout()
    png = Path(png)
    try:
        with atomic_path(png) as tmp:  # a failed save leaves no partial PNG
            fig.savefig(tmp, dpi=90, format="png")
    finally:
        plt.close(fig)
    return png


def build_parser() -> argparse.ArgumentParser:
    ap = cli.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    ap.add_argument("log", type=cli.input_file("log file"), help="CAN log (.log, .asc, .blf, ...)")
    ap.add_argument("-o", "--output", type=output_file((".png",)), help="PNG path (default: LOG with .png)")
    return ap


def _main(argv: list[str] | None) -> int:
    ns = build_parser().parse_args(argv)
    png = ns.output or check_output_file(ns.log.with_suffix(".png"), "output file", (".png",))
    try:
        png = plot(ns.log, png)
    except (ValueError, OSError, EOFError, struct.error, BLFParseError) as exc:  # not a readable log
        raise cli.UsageError(f"cannot plot {ns.log}: {exc}") from None
    print(png)
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m sim.logplot``: bad input is one line on stderr and exit status 2 (common.cli)."""
    return cli.run(lambda: _main(argv), PROG)


if __name__ == "__main__":
    sys.exit(main())
