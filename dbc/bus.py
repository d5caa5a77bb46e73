"""Bus timing of the wire contract: the DBC's bitrate and the worst-case length of a frame on the wire.

Shared by the plant's bus-flood model (:mod:`plant_sim.faults`) and the bus-load budget (:mod:`bench.busload`)
so both count the same bits.
"""

from __future__ import annotations

from cantools.database.can import Database

from dbc import load_database

__all__ = ["bitrate_bps", "frame_bits_worst_case"]


def bitrate_bps(db: Database | None = None) -> int:
    """Nominal bitrate in bit/s: the DBC's ``Baudrate`` attribute (``BA_ "Baudrate"``), or its default."""
    dbc = (db or load_database()).dbc
    if dbc is None:
        raise ValueError("the database has no DBC attributes (no Baudrate)")
    if "Baudrate" in dbc.attributes:
        return int(dbc.attributes["Baudrate"].value)
    return int(dbc.attribute_definitions["Baudrate"].default_value)


def frame_bits_worst_case(dlc: int, extended: bool = False) -> int:
    """Worst-case bits on the wire of a classic CAN data frame with ``dlc`` bytes, incl. bit stuffing and the
    3-bit interframe space (can-utils ``canframelen.h``, after Davis et al. 2007): ``55 + 10 n`` for an 11-bit
    ID, ``80 + 10 n`` for a 29-bit ID (135 bits for an 8-byte standard frame)."""
    return (80 if extended else 55) + 10 * dlc
