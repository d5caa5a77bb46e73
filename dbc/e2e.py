"""AUTOSAR E2E Profile 11, variant 11C (== P01 1C wire format) for classic-CAN frames.

Wire layout of every protected frame (see docs/can.md, "E2E"):

* byte 0            CRC8, poly 0x1D, init 0x00, xorout 0x00, computed over
                    ``DataID & 0xFF``, ``0x00`` (the nibble-mode placeholder for the high byte),
                    then bytes 1 .. DLC-1 (byte 1 already holding counter and nibble).
* byte 1 bits 0..3  alive counter 0..14; the sender wraps 14 -> 0 and never sends 0xF.
* byte 1 bits 4..7  ``(DataID >> 8) & 0xF``: the explicit high nibble of the 12-bit Data ID.

Receiver (:class:`P11Receiver`) statuses follow P11 (plus WRONG_DLC / INITIAL / INVALID_COUNTER so that
the reason of a rejection is visible); :class:`E2EStatus` values are identical to ``abs_e2e_status_t`` in
``dbc/c/abs_e2e.h`` so logs read the same on the board and in the simulator.

Hot path rules (enforced by tests/test_codec.py): no container displays, comprehensions, f-strings,
closures or exceptions in the per-frame functions; CRC tables are immutable ``bytes`` built once at import.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Final, TypeAlias

#: Anything indexable byte-wise (``collections.abc.Buffer`` only exists from Python 3.12).
Buffer: TypeAlias = bytes | bytearray | memoryview

__all__ = [
    "ACCEPTED",
    "COUNTER_INVALID",
    "COUNTER_MAX",
    "CRC8_1D_PAIR_TABLE",
    "CRC8_1D_TABLE",
    "CRC8_2F_TABLE",
    "DEFAULT_MAX_DELTA_COUNTER",
    "Buffer",
    "E2EStatus",
    "P11Receiver",
    "P11Sender",
    "crc8_1d_update",
    "crc8_h2f",
    "crc8_p11",
    "crc8_sae_j1850",
    "next_counter",
    "p11_crc",
    "p11_crc_start",
    "p11_protect",
    "status_accepted",
]

COUNTER_MAX: Final = 14  # P11/P01: the counter runs 0..14
# P01 SWS_E2E_00070: 0xF is skipped by the sender and an input error at the receiver.
COUNTER_INVALID: Final = 0xF
# One lost frame in a row is tolerated by default: at 1 ms a single collision/retry must not trip the
# ECU, two consecutive losses already show as OK_SOME_LOST with lost=1 and three as WRONG_SEQUENCE.
DEFAULT_MAX_DELTA_COUNTER: Final = 2


class E2EStatus(IntEnum):
    """Result of one E2E check; values map 1:1 to ``abs_e2e_status_t`` in ``dbc/c/abs_e2e.h``.

    Bit values follow the AUTOSAR P01/P11 receiver status codes where one exists.
    """

    OK = 0x00  #: CRC good, counter = last + 1
    NO_NEW_DATA = 0x01  #: no frame since the previous cycle (reported by :meth:`P11Receiver.no_new_data`)
    WRONG_CRC = 0x02  #: CRC or Data-ID nibble mismatch (frame corrupted or mis-routed)
    WRONG_DLC = 0x03  #: received length differs from the DBC length (not in AUTOSAR: P11 reports ERROR)
    INITIAL = 0x04  #: first good frame after reset; counter synchronised, data accepted
    INVALID_COUNTER = 0x05  #: CRC good but counter = 0xF, which no correct sender transmits
    REPEATED = 0x08  #: CRC good, same counter as last time (stuck sender or replay); data not used
    OK_SOME_LOST = 0x20  #: CRC good, 2..MaxDeltaCounter ahead; data accepted, ``lost`` frames missing
    WRONG_SEQUENCE = 0x40  #: CRC good, counter jumped beyond MaxDeltaCounter; data not used, resync


# Plain ints for the hot path: IntEnum member lookups are attribute loads on a class, ints are constants.
_OK: Final = int(E2EStatus.OK)
_NO_NEW_DATA: Final = int(E2EStatus.NO_NEW_DATA)
_WRONG_CRC: Final = int(E2EStatus.WRONG_CRC)
_WRONG_DLC: Final = int(E2EStatus.WRONG_DLC)
_INITIAL: Final = int(E2EStatus.INITIAL)
_INVALID_COUNTER: Final = int(E2EStatus.INVALID_COUNTER)
_REPEATED: Final = int(E2EStatus.REPEATED)
_OK_SOME_LOST: Final = int(E2EStatus.OK_SOME_LOST)
_WRONG_SEQUENCE: Final = int(E2EStatus.WRONG_SEQUENCE)
#: The statuses whose frame carries data the receiver may use.
ACCEPTED: Final = frozenset((_OK, _OK_SOME_LOST, _INITIAL))


def _build_table(poly: int) -> bytes:
    """Return the 256-entry MSB-first (refin = refout = false) CRC-8 table for ``poly``."""
    table = bytearray(256)
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ poly) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table[byte] = crc
    return bytes(table)


def _build_pair_table(table: bytes) -> bytes:
    """Return a 65536-entry table that advances a CRC-8 over two bytes in one lookup.

    Index ``(b2 << 8) | (crc ^ b1)`` -> ``table[table[crc ^ b1] ^ b2]``. Indexed this way the
    two-byte key is exactly a little-endian 16-bit slice of the frame XOR the running CRC, which lets the
    generated codec advance the CRC straight from the unpacked integer (half the lookups).
    """
    pair = bytearray(65536)
    for hi in range(256):
        base = hi << 8
        for lo in range(256):
            pair[base | lo] = table[table[lo] ^ hi]
    return bytes(pair)


#: CRC-8 poly 0x1D (SAE J1850 / E2E P01, P11), MSB first.
CRC8_1D_TABLE: Final[bytes] = _build_table(0x1D)
#: Two-byte step table for poly 0x1D (see :func:`_build_pair_table`), used by :mod:`dbc.codec`.
CRC8_1D_PAIR_TABLE: Final[bytes] = _build_pair_table(CRC8_1D_TABLE)
#: CRC-8 poly 0x2F (AUTOSAR CRC8H2F, E2E P02/P22), MSB first.
CRC8_2F_TABLE: Final[bytes] = _build_table(0x2F)


def crc8_1d_update(crc: int, data: Buffer, start: int, stop: int) -> int:
    """Advance a raw poly-0x1D CRC-8 (no init/xorout applied) over ``data[start:stop]``."""
    table = CRC8_1D_TABLE
    for i in range(start, stop):
        crc = table[crc ^ data[i]]
    return crc


def crc8_p11(data: Buffer, start: int, stop: int) -> int:
    """E2E P01/P11 CRC-8 (= CRC-8/GSM-A: poly 0x1D, init 0x00, xorout 0x00) of ``data[start:stop]``.

    Check value: ``crc8_p11(b"123456789", 0, 9) == 0x37``.
    """
    return crc8_1d_update(0x00, data, start, stop)


def crc8_sae_j1850(data: Buffer, start: int, stop: int) -> int:
    """AUTOSAR ``Crc_CalculateCRC8`` = CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xorout 0xFF); check 0x4B."""
    return crc8_1d_update(0xFF, data, start, stop) ^ 0xFF


def crc8_h2f(data: Buffer, start: int, stop: int) -> int:
    """AUTOSAR ``Crc_CalculateCRC8H2F`` = CRC-8/AUTOSAR (poly 0x2F, init 0xFF, xorout 0xFF); check 0xDF."""
    table = CRC8_2F_TABLE
    crc = 0xFF
    for i in range(start, stop):
        crc = table[crc ^ data[i]]
    return crc ^ 0xFF


def p11_crc_start(data_id: int) -> int:
    """CRC state after the P11C Data-ID bytes (``DataID & 0xFF``, then ``0x00``); constant per message."""
    table = CRC8_1D_TABLE
    return table[table[data_id & 0xFF]]


def p11_crc(data: Buffer, length: int, data_id: int) -> int:
    """P11C CRC of a frame: over ``DataID & 0xFF``, ``0x00``, then ``data[1:length]`` (byte 0 is the CRC)."""
    return crc8_1d_update(p11_crc_start(data_id), data, 1, length)


def p11_protect(buf: bytearray, length: int, data_id: int, counter: int) -> None:
    """Write counter, Data-ID nibble (byte 1) and CRC (byte 0) into an already packed frame ``buf``.

    ``counter`` must be 0..14; bytes 2..length-1 must already hold the payload.
    """
    buf[1] = (((data_id >> 8) & 0x0F) << 4) | (counter & 0x0F)
    buf[0] = p11_crc(buf, length, data_id)


def next_counter(counter: int) -> int:
    """Sender counter step: 0, 1, .., 14, 0, .. (0xF is never produced)."""
    if counter >= COUNTER_MAX:
        return 0
    return counter + 1


def status_accepted(status: int) -> bool:
    """True when a frame with this status carries data the receiver may use (OK, OK_SOME_LOST, INITIAL)."""
    return status in ACCEPTED


class P11Sender:
    """Sender state of one protected message: the next alive counter (starts at 0, as P01/P11)."""

    __slots__ = ("counter", "data_id", "length")

    def __init__(self, data_id: int, length: int) -> None:
        """``data_id``: 12-bit E2E Data ID; ``length``: DLC in bytes (2..8)."""
        if not 0 <= data_id <= 0xFFF:
            raise ValueError("P11C Data IDs are 12 bit")
        if not 2 <= length <= 8:
            raise ValueError("a P11C frame needs CRC and counter bytes and fits classic CAN")
        self.data_id = data_id
        self.length = length
        self.counter = 0

    def protect(self, buf: bytearray) -> int:
        """Protect a packed frame in place with the next counter; returns the counter written."""
        counter = self.counter
        p11_protect(buf, self.length, self.data_id, counter)
        self.counter = next_counter(counter)
        return counter

    def reset(self) -> None:
        """Restart the counter at 0 (e.g. after an ECU reset)."""
        self.counter = 0


class P11Receiver:
    """Receiver state of one protected message (P11 ``CheckState`` plus the last status).

    Attributes (read them, do not write): ``counter`` last accepted counter (-1 before the first frame),
    ``status`` last :class:`E2EStatus` value, ``lost`` frames lost before the last OK_SOME_LOST frame,
    ``max_delta_counter`` largest counter step still accepted (1 = no loss tolerated, max 14).
    """

    __slots__ = ("counter", "crc_start", "data_id", "length", "lost", "max_delta_counter", "nibble", "status")

    def __init__(self, data_id: int, length: int, max_delta_counter: int = DEFAULT_MAX_DELTA_COUNTER) -> None:
        """``data_id``: 12-bit Data ID; ``length``: expected DLC; ``max_delta_counter``: 1..14."""
        if not 0 <= data_id <= 0xFFF:
            raise ValueError("P11C Data IDs are 12 bit")
        if not 2 <= length <= 8:
            raise ValueError("a P11C frame needs CRC and counter bytes and fits classic CAN")
        if not 1 <= max_delta_counter <= COUNTER_MAX:
            raise ValueError("MaxDeltaCounter must be 1..14 with a 15-value counter")
        self.data_id = data_id
        self.length = length
        self.max_delta_counter = max_delta_counter
        self.nibble = (data_id >> 8) & 0x0F
        self.crc_start = p11_crc_start(data_id)
        self.counter = -1
        self.lost = 0
        self.status = _NO_NEW_DATA

    def reset(self) -> None:
        """Forget the counter: the next good frame reports INITIAL again."""
        self.counter = -1
        self.lost = 0
        self.status = _NO_NEW_DATA

    def reject(self, status: int) -> int:
        """Record a rejection found outside this object (e.g. by the generated codec) and return it."""
        self.status = status
        return status

    def no_new_data(self) -> int:
        """Call once per receive cycle in which no frame of this message arrived; returns NO_NEW_DATA."""
        self.status = _NO_NEW_DATA
        return _NO_NEW_DATA

    def check_sequence(self, counter: int) -> int:
        """Counter check of a frame whose CRC already passed; updates the state and returns the status.

        delta = (counter - last) mod 15: 0 -> REPEATED, 1 -> OK, 2..MaxDeltaCounter -> OK_SOME_LOST,
        larger -> WRONG_SEQUENCE (the state resynchronises to ``counter``, so the next frame is OK).
        """
        if counter > COUNTER_MAX:
            self.status = _INVALID_COUNTER
            return _INVALID_COUNTER
        last = self.counter
        if last < 0:
            self.counter = counter
            self.lost = 0
            self.status = _INITIAL
            return _INITIAL
        delta = counter - last
        if delta < 0:
            delta += COUNTER_MAX + 1
        if delta == 0:
            status = _REPEATED
        elif delta == 1:
            self.lost = 0
            status = _OK
        elif delta <= self.max_delta_counter:
            self.lost = delta - 1
            status = _OK_SOME_LOST
        else:
            status = _WRONG_SEQUENCE
        self.counter = counter
        self.status = status
        return status

    def check(self, data: Buffer, length: int) -> int:
        """Full P11C check of one received frame ``data[:length]``; returns an :class:`E2EStatus` value.

        Order: DLC, CRC (incl. Data-ID nibble), counter 0xF, sequence. Only OK, OK_SOME_LOST and INITIAL
        mean the payload may be used (:func:`status_accepted`).
        """
        if length != self.length:
            self.status = _WRONG_DLC
            return _WRONG_DLC
        byte1 = data[1]
        if (byte1 >> 4) != self.nibble or crc8_1d_update(self.crc_start, data, 1, length) != data[0]:
            self.status = _WRONG_CRC
            return _WRONG_CRC
        return self.check_sequence(byte1 & 0x0F)
