"""Bus timing of the wire contract: the DBC's bitrate and the worst-case length of a frame on the wire.

Shared by the plant's bus-flood model (:mod:`plant_sim.faults`), the design-time bus-load budget
(``python -m bench.busload``) and the conformance checker (``abs-buscheck``), which measures the load of
the frames it observes with the same frame model, so all three count the same bits.
"""

from __future__ import annotations

from cantools.database.can import Database

from dbc import load_database

__all__ = ["bitrate", "bitrate_bps", "frame_bits_worst_case"]


def frame_bits_worst_case(dlc: int, extended: bool = False) -> int:
    """Worst-case bits on the wire of a classic CAN data frame with ``dlc`` bytes (0..8).

    Stuff bits at their worst case and the 3-bit interframe space included (can-utils ``canframelen.h``,
    after Davis et al. 2007): ``55 + 10 * dlc`` for an 11-bit ID, ``80 + 10 * dlc`` for a 29-bit ID (135 bits
    for an 8-byte standard frame).
    """
    return (80 if extended else 55) + 10 * dlc


def bitrate(db: Database) -> int | None:
    """Nominal bitrate in bit/s from the DBC's ``BA_ "Baudrate"`` attribute or its default (``None``: none).

    For any DBC a user hands in (the bus checker); :func:`bitrate_bps` for ours, which must have one.
    """
    dbc = db.dbc
    if dbc is None:
        return None
    if "Baudrate" in dbc.attributes:
        return int(dbc.attributes["Baudrate"].value)
    if "Baudrate" in dbc.attribute_definitions:
        default = dbc.attribute_definitions["Baudrate"].default_value
        return int(default) if default is not None else None
    return None


def bitrate_bps(db: Database | None = None) -> int:
    """Nominal bitrate in bit/s of ``db`` (default: the project's DBC); ``ValueError`` if it states none."""
    rate = bitrate(db or load_database())
    if rate is None:
        raise ValueError("the database states no bitrate (no Baudrate attribute)")
    return rate
