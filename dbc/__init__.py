"""The ABS piezo-valve CAN contract: ``abs_piezo.dbc``, its codec (:mod:`dbc.codec`) and E2E (:mod:`dbc.e2e`).

``DBC_PATH`` points at the DBC both in a source checkout and in an installed wheel (it is package data).
"""

from __future__ import annotations

import functools
from importlib import resources
from pathlib import Path
from typing import Final

import cantools
from cantools.database.can import Database

__all__ = ["DBC_NAME", "DBC_PATH", "load_database"]

DBC_NAME: Final = "abs_piezo.dbc"


def _find_dbc() -> Path:
    # importlib.resources resolves package data for regular installs and checkouts alike; fall back to
    # __file__ for the rare loader that does not expose a file system path.
    try:
        path = Path(str(resources.files(__name__).joinpath(DBC_NAME)))
    except (ModuleNotFoundError, TypeError):  # pragma: no cover - exotic loaders only
        path = Path(__file__).with_name(DBC_NAME)
    return path


#: Absolute path of ``abs_piezo.dbc``.
DBC_PATH: Final[Path] = _find_dbc()


@functools.cache
def load_database() -> Database:
    """Load ``DBC_PATH`` once with ``strict=True`` (overlapping or out-of-frame signals raise)."""
    db = cantools.database.load_file(str(DBC_PATH), strict=True)
    assert isinstance(db, Database)
    return db
