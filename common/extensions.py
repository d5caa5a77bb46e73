"""Import of an optional compiled extension, refused when built from other C sources than the tree's.

``pip install`` builds the C extensions (``dbc._ccodec``, ``controller.core._ccore``) where a compiler
exists, with the SHA-256 of their C sources compiled in (``SOURCE_HASH``).  An edited C file with an old build
(e.g. a rebuild that failed quietly) would run, test and ship code that is not in the tree, so such a build is
refused with the reason; the caller then falls back to its Python reference.  :func:`default_backend` says
which backend a package's constructor picks without a ``backend`` argument, and why.
"""

from __future__ import annotations

import hashlib
import importlib
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from types import ModuleType


def sources_hash(folder: Path, names: Iterable[str]) -> str:
    """SHA-256 over the C sources ``names`` below ``folder``, each its name then its bytes (as setup.py)."""
    h = hashlib.sha256()
    for name in names:
        h.update(name.encode())
        h.update((folder / name).read_bytes())
    return h.hexdigest()


def import_checked(modname: str, sources_hash: Callable[[], str],
                   purpose: str) -> tuple[ModuleType | None, str]:
    """``(module, "")``, or ``(None, why)`` when ``modname`` is not built or is stale.

    ``sources_hash()`` hashes the C sources beside the package (``OSError``: they are not shipped, so there is
    nothing to compare against and the build is taken as it is); ``purpose`` ends the not-built message.
    """
    try:
        mod = importlib.import_module(modname)
    except ImportError as exc:  # not built: no compiler or Python headers at install time
        return None, f"{modname} is not built ({exc}); reinstall with a C compiler for {purpose}"
    try:
        current = sources_hash()
    except OSError:
        return mod, ""
    if getattr(mod, "SOURCE_HASH", "") != current:
        return None, (f"{modname} ({mod.__file__}) is stale: it was built from other C sources than those "
                      f"beside it; rebuild with `pip install -e .` (add -v to see compiler errors)")
    return mod, ""


def default_backend(resolve: Callable[[], str], call: str, compiled: str, missing: str,
                    env: str) -> tuple[str, str]:
    """``(backend, why)`` for what ``call`` without a ``backend`` argument uses in this process.

    ``resolve()`` is the package's own choice from the environment variable ``env`` (``"c"`` or ``"python"``;
    ``ValueError`` / ``RuntimeError`` for a value it cannot honour, reported as ``"unavailable"``);
    ``compiled`` names the extension, ``missing`` is why it could not be imported (``""`` if it could).
    """
    try:
        chosen = resolve()
    except (ValueError, RuntimeError) as exc:
        return "unavailable", f"{call} without a backend argument raises: {exc}"
    if chosen == "c":
        return "c", f"compiled extension {compiled}"
    if missing and os.environ.get(env, "auto").strip().lower() in ("", "auto"):
        return "python", missing
    return "python", f"{env}=python"
