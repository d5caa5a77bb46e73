"""``abs-sweep SPEC.toml``: robustness sweep of the ABS over tolerances, in-process or on Dask.

    abs-sweep SPEC.toml [--out DIR] [--workers N | --scheduler tcp://HOST:8786]
              [--format auto|parquet|csv] [--no-plots] [--no-progress]

Writes into ``--out`` (default ``./<sweep name>-sweep``): ``results.parquet`` (or ``.csv``), one row per
stop; ``summary.json`` and ``summary.txt``; ``distributions.png``, ``worst.png``, ``sensitivity.png``; and
the chunk store (``manifest.json``, ``chunks/``).  Run the same command again after an interruption: the
stored chunks are kept and only the missing ones are computed.  Example specs:
``abs-sweep --example NAME`` prints one (``sim/sweep/examples/``).
"""

from __future__ import annotations

import json
import sys
from importlib import resources
from pathlib import Path

from common.cli import ArgumentParser, UsageError, run
from common.outputs import atomic_write_text, check_output_dir
from sim.sweep.execute import check_scheduler_address, local_cluster, remote_client, run_chunks
from sim.sweep.plots import plot_all
from sim.sweep.results import assemble, have_pyarrow, write_table
from sim.sweep.spec import SpecError, load_spec
from sim.sweep.store import ChunkStore
from sim.sweep.summary import format_summary, summarise

PROG = "abs-sweep"


def examples() -> dict[str, str]:
    """Shipped example specs: name -> TOML text."""
    folder = resources.files("sim.sweep") / "examples"
    return {p.name.removesuffix(".toml"): p.read_text(encoding="utf-8")
            for p in folder.iterdir() if p.name.endswith(".toml")}


def build_parser() -> ArgumentParser:
    ap = ArgumentParser(prog=PROG, description="Robustness sweep of the ABS over tolerances (one row per "
                        "stop, summary, plots), in this process or on a Dask cluster. Rerun the same command "
                        "to resume an interrupted sweep.")
    ap.add_argument("spec", nargs="?", help="sweep spec (TOML); see sim/sweep/spec.py or --example")
    ap.add_argument("--out", type=Path, help="output folder (default ./<sweep name>-sweep)")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help="start a Dask LocalCluster of N single-threaded worker processes on 127.0.0.1")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="use this existing Dask cluster (its workers need the same piezo-abs installed)")
    ap.add_argument("--format", choices=("auto", "parquet", "csv"), default="auto",
                    help="result table format (auto: Parquet when pyarrow is installed, else CSV)")
    ap.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--example", metavar="NAME", help="print a shipped example spec and exit")
    return ap


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    if args.example is not None:
        ex = examples()
        if args.example not in ex:
            raise UsageError(f"--example {args.example!r}: unknown (shipped: {', '.join(sorted(ex))})")
        sys.stdout.write(ex[args.example])
        return 0
    if args.spec is None:
        raise UsageError("give a sweep spec (SPEC.toml), or --example NAME for a shipped one")
    # every check before any work: spec, options, output folder, chunk store
    try:
        spec = load_spec(args.spec)
    except SpecError as exc:
        raise UsageError(str(exc)) from None
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise UsageError(f"--workers {args.workers}: expected 1..256")
    if args.scheduler is not None:
        check_scheduler_address(args.scheduler)
    if args.format == "parquet" and not have_pyarrow():
        raise UsageError("--format parquet needs pyarrow (pip install 'piezo-abs[sweep]'); or --format csv")
    if args.workers is not None or args.scheduler is not None:
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise UsageError("--workers/--scheduler need Dask (pip install 'piezo-abs[sweep]')") from None
    out = check_output_dir(args.out if args.out is not None else Path(f"{spec.name}-sweep"), "--out")
    store = ChunkStore(out, spec)
    store.check()

    progress = not args.no_progress
    if args.workers is not None:
        with local_cluster(args.workers) as client:
            print(f"{PROG}: LocalCluster of {args.workers} workers, dashboard {client.dashboard_link}",
                  file=sys.stderr, flush=True)
            stats = run_chunks(spec, store, client, progress=progress)
    elif args.scheduler is not None:
        with remote_client(args.scheduler) as client:
            stats = run_chunks(spec, store, client, progress=progress)
    else:
        stats = run_chunks(spec, store, progress=progress)

    table = assemble(spec, store)
    path = write_table(table, str(out / "results"), args.format)
    summary = summarise(spec, table)
    summary["run"] = {"where": stats.where, "chunks": stats.chunks_total, "computed": stats.chunks_computed,
                      "resumed": stats.chunks_resumed, "wall_s": stats.compute_wall_s,
                      "stops_per_s": stats.stops_per_s}
    text = format_summary(summary)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1, default=float) + "\n")
    atomic_write_text(out / "summary.txt", text + "\n")
    figs = [] if args.no_plots else plot_all(spec, table, summary, out)
    print(text)
    rate = f", {stats.stops_per_s:.0f} stops/s" if stats.chunks_computed else ""
    print(f"{stats.chunks_computed} chunk(s) computed ({stats.where}{rate}), {stats.chunks_resumed} resumed "
          f"from the store; wrote {path}, {out / 'summary.json'}" + "".join(f", {f}" for f in figs))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Console entry point (``abs-sweep``): bad input is one line on stderr and exit status 2 (common.cli)."""
    return run(lambda: _main(argv), PROG)


if __name__ == "__main__":
    sys.exit(main())
