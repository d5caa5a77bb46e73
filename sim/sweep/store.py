"""The chunk store: a sweep's completed chunks on disk, so an interrupted sweep resumes where it was.

Layout of the output folder::

    OUT/manifest.json            spec digest, code digest, chunk count (written before the first chunk)
    OUT/chunks/chunk-000017.npz  one file per completed chunk, written atomically as it finishes

A chunk is stored by the process that drives the sweep (the Dask client, not the worker), the moment its
result arrives, so the store works with any cluster and nothing a worker loses was ever stored.  On
start, the chunks already stored are skipped: nothing is computed twice.  A folder whose manifest names
another spec or another version of the simulator is refused (mixing them would silently change the
table); choose another folder.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from common.cli import UsageError
from common.outputs import atomic_write_bytes, atomic_write_text
from sim import batch
from sim.sweep.spec import SweepSpec

#: what computes a chunk: the plant and the ECU packages whole, these files of ``sim`` (the batch loop's C
#: included) and the batch backend in use (the numpy reference and the C loop differ in the last bits
#: where numpy's exp is not libm's: a table must not mix them)
_CODE_PACKAGES = ("plant_sim", "controller")
_CODE_MODULES = ("sim/batch.py", "sim/batch_noise.py", "sim/offline.py", "sim/sweep/chunk.py",
                 "sim/sweep/spec.py", "sim/_cbatch.c", "sim/c/abs_batch_loop.c", "sim/c/abs_batch_loop.h",
                 "sim/c/abs_batch_noise.c", "sim/c/abs_batch_noise.h", "sim/c/abs_batch_exp.c")
_CODE_SUFFIXES = (".py", ".c", ".h", ".toml")


def code_digest() -> str:
    """SHA-256 over the sources that compute a chunk: same digest, same physics and sampling."""
    h = hashlib.sha256()
    files: list[tuple[str, Path]] = []
    for pkg in _CODE_PACKAGES:
        root = Path(str(resources.files(pkg)))
        files += [(str(f.relative_to(root.parent)), f) for f in root.rglob("*")
                  if f.suffix in _CODE_SUFFIXES and f.is_file() and "__pycache__" not in f.parts]
    sim_root = Path(str(resources.files("sim"))).parent
    files += [(m, sim_root / m) for m in _CODE_MODULES]
    for name, f in sorted(files):
        h.update(name.encode())
        h.update(f.read_bytes())
    h.update(f"batch backend {batch.BACKEND}".encode())
    return h.hexdigest()


class ChunkStore:
    """Completed chunks of one sweep in ``folder`` (see the module docstring)."""

    def __init__(self, folder: Path, spec: SweepSpec, code: str | None = None) -> None:
        self.folder = Path(folder)
        self.chunk_dir = self.folder / "chunks"
        self.manifest_path = self.folder / "manifest.json"
        self.n_chunks = len(spec.chunks())
        self.manifest: dict[str, Any] = {
            "format": "abs-sweep chunk store 1",
            "spec_digest": spec.digest(),
            "code_digest": code or code_digest(),
            "chunks": self.n_chunks,
            "stops": spec.total_stops,
            "spec": spec.canonical(),
        }
        self.writes = 0

    def check(self) -> None:
        """UsageError if the folder holds chunks of another sweep or another simulator version."""
        if not self.manifest_path.exists():
            return
        try:
            old = json.loads(self.manifest_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise UsageError(f"output folder {self.folder}: unreadable manifest.json ({exc})") from None
        if old.get("spec_digest") != self.manifest["spec_digest"]:
            raise UsageError(f"output folder {self.folder} holds chunks of another sweep spec; "
                             f"choose another --out (or delete that folder)")
        if old.get("code_digest") != self.manifest["code_digest"]:
            raise UsageError(f"output folder {self.folder} holds chunks computed by another version of the "
                             f"simulator; choose another --out (or delete that folder)")

    def open(self) -> None:
        """Check, then create the folder and the manifest (idempotent)."""
        self.check()
        self.chunk_dir.mkdir(parents=True, exist_ok=True)
        if not self.manifest_path.exists():
            atomic_write_text(self.manifest_path, json.dumps(self.manifest, indent=1, default=repr) + "\n")

    def path(self, index: int) -> Path:
        return self.chunk_dir / f"chunk-{index:06d}.npz"

    def done(self) -> set[int]:
        """Indices of the chunks stored (and readable)."""
        out = set()
        if not self.chunk_dir.is_dir():
            return out
        for i in range(self.n_chunks):
            p = self.path(i)
            if p.exists() and zipfile.is_zipfile(p):
                out.add(i)
        return out

    def put(self, index: int, cols: dict[str, np.ndarray]) -> None:
        buf = io.BytesIO()
        np.savez(buf, **cols)
        atomic_write_bytes(self.path(index), buf.getvalue())
        self.writes += 1

    def get(self, index: int) -> dict[str, np.ndarray]:
        with np.load(self.path(index), allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
