"""Import of an optional compiled extension, refused when built from other C sources than the tree's.

``pip install`` builds the C extensions (``dbc._ccodec``, ``controller.core._ccore``) where a compiler
exists, with the SHA-256 of their C sources compiled in (``SOURCE_HASH``).  An edited C file with an old build
(e.g. a rebuild that failed quietly) would run, test and ship code that is not in the tree, so such a build is
refused with the reason; the caller then falls back to its Python reference.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from types import ModuleType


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
