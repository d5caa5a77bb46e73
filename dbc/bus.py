"""Bus-level facts of a DBC: its bitrate and the worst-case length of a frame on the wire.

Shared by the design-time bus-load budget (``python -m bench.busload``) and the conformance checker
(``abs-buscheck``), which measures the load of the frames it observes with the same frame model.
"""

from __future__ import annotations

from cantools.database.can import Database

__all__ = ["bitrate", "frame_bits_worst_case"]


def frame_bits_worst_case(dlc: int, extended: bool = False) -> int:
    """Worst-case bits on the wire of a classic CAN data frame with ``dlc`` bytes (0..8).

    Stuff bits at their worst case and the 3-bit interframe space included (can-utils ``canframelen.h``,
    after Davis et al. 2007): ``55 + 10 * dlc`` for an 11-bit ID, ``80 + 10 * dlc`` for a 29-bit ID.
    """
    return (80 if extended else 55) + 10 * dlc


def bitrate(db: Database) -> int | None:
    """Nominal bitrate in bit/s from the DBC's ``BA_ "Baudrate"`` attribute (``None`` if it has none)."""
    attrs = db.dbc.attributes if db.dbc is not None else {}
    if "Baudrate" in attrs:
        return int(attrs["Baudrate"].value)
    if db.dbc is not None and "Baudrate" in db.dbc.attribute_definitions:
        default = db.dbc.attribute_definitions["Baudrate"].default_value
        return int(default) if default is not None else None
    return None
