"""Which ECU node runs: the board's whole node in C (compiled for the host) or the Python reference.

Two forms of the same node (the panda pattern, docs/porting.md section 7):

* ``"c"``: :mod:`controller._cnode`, the board's C node (controller/c/abs_node.c + abs_shell.c over the
  safety, core and codec C) with ``real_t`` = double, compiled by ``pip install`` where a C compiler exists,
  wrapped as :class:`controller.cnode.CEcuNode` with :class:`controller.node.EcuNode`'s interface. It runs
  its own C core and C safety (the node is one piece of C on a board).
* ``"python"``: :class:`controller.node.EcuNode` (shell, supervisor and core on their own backends).

``ABS_ECU_BACKEND`` (``auto`` | ``c`` | ``python``) or ``EcuConfig(ecu_backend=...)`` chooses, read when an
``EcuNode`` is built. ``auto`` = C where built *and* the core and safety backends the node would otherwise use
are C too (``ABS_CORE_BACKEND`` / ``ABS_SAFETY_BACKEND`` or the config's), so asking for the Python core or
safety still gets them. ``c`` with a Python core or safety asked for is refused (``RuntimeError``).
:data:`BACKEND` / :data:`BACKEND_REASON` say what runs in this process, as the codec, core and safety
backends do. A build from other C sources than those in the tree is refused (``SOURCE_HASH``).
"""

from __future__ import annotations

import os
from pathlib import Path
from types import ModuleType
from typing import Final

from common.extensions import default_backend, import_checked, sources_hash
from controller.core import backend as core_backend
from controller.safety import backend as safety_backend

__all__ = ["BACKEND", "BACKEND_ENV", "BACKEND_REASON", "C_SOURCES", "available", "c_sources_hash", "module",
           "resolve_backend", "unavailable_reason"]

_SAFETY_C: Final = tuple(f"controller/safety/{n}" for n in safety_backend.C_SOURCES if n.startswith("c/"))
#: C sources of the extension, as setup.py hashes them (paths from the repository root).
C_SOURCES: Final = ("controller/c/_cnode.c", "controller/c/_pyarg.h", "controller/c/abs_node.c",
                    "controller/c/abs_node.h",
                    "controller/c/abs_shell.c", "controller/c/abs_shell.h", *_SAFETY_C,
                    "controller/core/c/abs_core.c", "controller/core/c/abs_core.h",
                    "dbc/c/abs_codec.c", "dbc/c/abs_codec.h", "dbc/c/abs_piezo_tables.c",
                    "dbc/c/abs_piezo_tables.h", "dbc/c/abs_e2e.c", "dbc/c/abs_e2e.h",
                    "controller/core/c/abs_expf.c", "controller/core/c/abs_expf.h")

BACKEND_ENV: Final = "ABS_ECU_BACKEND"
_CHOICES: Final = ("auto", "c", "python")
_MODULE: Final = "controller._cnode"
#: the compiled builds: real_t = double (the default where built) and = float (the board's arithmetic)
_MODULES: Final = {"c": _MODULE, "c_f32": "controller._cnode_f32"}
_ROOT: Final = Path(__file__).resolve().parents[1]


def c_sources_hash(root: Path | None = None) -> str:
    """SHA-256 over :data:`C_SOURCES` below ``root`` (default: the repository), as setup.py computes it."""
    return sources_hash(root if root is not None else _ROOT, C_SOURCES)


_EXTS: Final = {name: import_checked(mod, c_sources_hash, "the compiled ECU node")
                for name, mod in _MODULES.items()}
_EXT: Final = _EXTS["c"]


def available(name: str = "c") -> bool:
    """True if the compiled node ``name`` (``"c"``, ``"c_f32"``) was built from these sources."""
    return _EXTS[name][0] is not None


def unavailable_reason(name: str = "c") -> str:
    """Why the compiled node ``name`` is not available (empty if it is)."""
    return _EXTS[name][1]


def module(name: str = "c") -> ModuleType:
    """The compiled node ``name`` (``RuntimeError`` with the reason where it is not available)."""
    mod, why = _EXTS[name]
    if mod is None:
        raise RuntimeError(why)
    return mod


def _requested(backend: str | None) -> str:
    """The asked-for backend, normalised (``ABS_ECU_BACKEND`` when ``backend`` is None); ``ValueError`` for an
    unknown one."""
    raw = os.environ.get(BACKEND_ENV, "auto") if backend is None else backend
    want = raw.strip().lower() or "auto"
    if want in _CHOICES or want == "c_f32":
        return want
    raise ValueError(f"ECU backend must be one of {', '.join(_CHOICES)} (or c_f32), got {want!r}")


def resolve_backend(backend: str | None = None, core: str | None = None, safety: str | None = None) -> str:
    """``"c"``, ``"c_f32"`` or ``"python"`` for a requested node backend (``None``: ``ABS_ECU_BACKEND``).

    ``core`` / ``safety``: the node's requested core and safety backends (``EcuConfig.core_backend`` /
    ``safety_backend``; ``None``: their environment variables). ``c_f32`` (the float build) is only ever
    explicit: it is not bit-identical to the Python node.
    """
    want = _requested(backend)
    if want not in ("auto", "python") and not available(want):  # an explicit compiled node that is not there
        raise RuntimeError(unavailable_reason(want))
    if want in ("python", "c_f32"):
        return want
    parts_c = core_backend.resolve_backend(core) == "c" and safety_backend.resolve_backend(safety) == "c"
    if want == "auto":
        return "c" if available() and parts_c else "python"
    if not parts_c:
        raise RuntimeError("the C node runs the C core and the C safety; a Python core or safety backend was "
                           f"asked for ({core_backend.BACKEND_ENV} / {safety_backend.BACKEND_ENV} or the "
                           f"EcuConfig): use {BACKEND_ENV}=python for it")
    return "c"


def _default() -> tuple[str, str]:
    return default_backend(resolve_backend, "EcuNode()",
                           f"{_MODULE} (the board's C node, real_t = double, bit-identical)", _EXT[1],
                           BACKEND_ENV)


#: What an ``EcuNode`` without ``ecu_backend`` runs in this process (``"c"``, ``"python"``, or
#: ``"unavailable"`` when ``ABS_ECU_BACKEND`` asks for something it cannot have) and why.
BACKEND, BACKEND_REASON = _default()
