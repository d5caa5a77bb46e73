"""The enums of :mod:`dbc.codes` are the DBC's value tables, member by member."""

from __future__ import annotations

from enum import IntEnum

import pytest

from dbc import load_database
from dbc.codes import SIGNAL_CODES, EcuMode, Surface

SIGNALS = {s.name: s for m in load_database().messages for s in m.signals}


def _table(signal: str) -> dict[int, str]:
    return {int(raw): str(label) for raw, label in (SIGNALS[signal].choices or {}).items()}


@pytest.mark.parametrize("signal", sorted(SIGNAL_CODES))
def test_enum_is_the_value_table(signal: str) -> None:
    enum = SIGNAL_CODES[signal]
    assert {int(m): m.name for m in enum} == _table(signal), f"dbc.codes.{enum.__name__} != VAL_ of {signal}"


def test_every_value_table_has_its_enum() -> None:
    """A table with more than SNA is a set of codes the software names; SNA-only tables are the codec's."""
    coded = {name for name in SIGNALS if set(_table(name).values()) - {"SNA"}}
    assert coded == set(SIGNAL_CODES)
    sna_only = {name for name in SIGNALS if set(_table(name).values()) == {"SNA"}}
    assert "BrkPrs_FL" in sna_only and not sna_only & set(SIGNAL_CODES)


def test_core_enums_equal_the_dbc() -> None:
    """The core (the board's code, importing nothing outside itself) spells out its mode and road
    enums; they must be the DBC's member by member, names and values."""
    from controller.core.params import Road
    from controller.core.types import Mode

    assert [(m.name, m.value) for m in Mode] == [(m.name, m.value) for m in EcuMode]
    assert [(m.name, m.value) for m in Road] == [(m.name, m.value) for m in Surface]
    assert all(issubclass(e, IntEnum) for e in SIGNAL_CODES.values())

