"""The result table: one row per stop, every parameter (SI, unit in the column name) and every outcome.

Assembled from the chunk store in chunk order, so the table is the same whatever order the chunks
finished in.  Written as Parquet when ``pyarrow`` is installed, CSV otherwise (or as asked).
"""

from __future__ import annotations

import csv
import importlib.util
import io
import math

import numpy as np

from common.outputs import atomic_path, atomic_write_text
from sim.sweep.spec import OUTCOMES, PARAMETERS, SweepSpec
from sim.sweep.store import ChunkStore

Table = dict[str, np.ndarray]


def have_pyarrow() -> bool:
    return importlib.util.find_spec("pyarrow") is not None


def assemble(spec: SweepSpec, store: ChunkStore) -> Table:
    """All chunks of ``spec`` from ``store`` as one table (columns of equal length, rows by stop)."""
    cases = spec.cases()
    parts = [store.get(c.index) for c in spec.chunks()]
    cols: Table = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    case_idx = cols["case"]
    table: Table = {"stop": cols["stop"], "case": cols["case"], "chunk": cols["chunk"]}
    for name, p in PARAMETERS.items():
        if p.scope == "vehicle":
            for c in p.columns():
                table[c] = cols[c]
        elif p.quantity == "name":
            vals = np.array([str(c.get(name)) for c in cases], dtype=object)
            table[p.column] = vals[case_idx]
        else:
            table[p.column] = np.array([float(c.get(name)) for c in cases])[case_idx]
    for k in OUTCOMES:
        table[k] = cols[k]
    return table


def rows_equal(a: Table, b: Table) -> bool:
    """True when both tables have the same columns and equal rows (NaN equals NaN)."""
    if list(a) != list(b):
        return False
    for k in a:
        x, y = a[k], b[k]
        if x.shape != y.shape:
            return False
        if x.dtype.kind == "f":
            if not np.array_equal(x, y, equal_nan=True):
                return False
        elif not np.array_equal(x, y):
            return False
    return True


def write_table(table: Table, path_stem: str, fmt: str = "auto") -> str:
    """Write ``table`` to ``path_stem`` + ``.parquet`` or ``.csv`` atomically; returns the path."""
    if fmt == "auto":
        fmt = "parquet" if have_pyarrow() else "csv"
    if fmt == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        path = f"{path_stem}.parquet"
        arrays = {k: pa.array(v.tolist() if v.dtype == object else v) for k, v in table.items()}
        with atomic_path(path) as tmp:
            pq.write_table(pa.table(arrays), tmp)
        return path
    path = f"{path_stem}.csv"
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    names = list(table)
    w.writerow(names)
    cols = [table[k].tolist() for k in names]
    for row in zip(*cols, strict=True):
        w.writerow(["nan" if isinstance(x, float) and math.isnan(x) else x for x in row])
    atomic_write_text(path, buf.getvalue())
    return path


def read_table(path: str) -> Table:
    """Read a table written by :func:`write_table` back into numpy columns (for tests and scripts)."""
    if path.endswith(".parquet"):
        import pyarrow.parquet as pq

        t = pq.read_table(path)
        return {k: t.column(k).to_numpy(zero_copy_only=False) for k in t.column_names}
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    out: Table = {}
    for j, name in enumerate(rows[0]):
        vals = [r[j] for r in rows[1:]]
        if name == "surface":
            out[name] = np.array(vals, dtype=object)
        elif vals and vals[0] in ("True", "False"):
            out[name] = np.array([v == "True" for v in vals])
        elif name in ("stop", "case", "chunk"):
            out[name] = np.array([int(v) for v in vals], dtype=np.int64)
        else:
            out[name] = np.array([float(v) for v in vals])
    return out
