"""Robustness sweeps of the ABS: ``abs-sweep SPEC.toml`` and its Python API.

* :mod:`sim.sweep.spec`: the TOML spec (parameters with units, distributions, grids), checked on load;
* :mod:`sim.sweep.chunk`: one chunk = one :func:`sim.batch.run_batch` call, seeded from (seed, chunk);
* :mod:`sim.sweep.store`: completed chunks on disk (resume, nothing computed twice);
* :mod:`sim.sweep.execute`: in-process, Dask ``LocalCluster`` (127.0.0.1) or an existing cluster;
* :mod:`sim.sweep.results`, :mod:`sim.sweep.summary`, :mod:`sim.sweep.plots`: table, summary, figures;
* :mod:`sim.sweep.cli`: the ``abs-sweep`` command.

Python use::

    from sim.sweep import load_spec, sweep
    table, summary, stats = sweep(load_spec("my.toml"), "out/")
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sim.sweep.execute import RunStats, run_chunks
from sim.sweep.results import Table, assemble
from sim.sweep.spec import SpecError, SweepSpec, load_spec, parse_spec
from sim.sweep.store import ChunkStore
from sim.sweep.summary import summarise

__all__ = ["ChunkStore", "RunStats", "SpecError", "SweepSpec", "load_spec", "parse_spec", "sweep"]


def sweep(spec: SweepSpec, out: str | Path, client: Any | None = None, progress: bool = False,
          ) -> tuple[Table, dict[str, Any], RunStats]:
    """Run (or resume) ``spec`` with its chunk store in ``out``; returns the table, summary and run stats.

    ``client``: a ``distributed.Client`` to run the chunks on; None runs them in this process.
    """
    store = ChunkStore(Path(out), spec)
    stats = run_chunks(spec, store, client, progress=progress)
    table = assemble(spec, store)
    return table, summarise(spec, table), stats
