"""What the DBC promises: one :class:`MessageRule` per message, read from a cantools database.

Attributes used (all optional in a DBC; a message without them is checked for what it has):
``GenMsgCycleTime`` (ms, 0 = not cyclic), ``GenMsgSendType`` (``Cyclic`` must be on the bus whenever its
sender is, ``CyclicIfActive`` only while active, e.g. the harness truth frames of IDEAL runs;
``CyclicAndSpontan`` is ``Cyclic`` plus frames between the cycles on an event, e.g. ``ABS_Status`` in the
period its discharge request changes: the period is measured on the cyclic frames only),
``E2E_Profile`` / ``E2E_DataID`` (``P11C``: :mod:`dbc.e2e`), ``Baudrate`` (bus load).  Signal limits are
the DBC ``[minimum|maximum]``; a ``VAL_`` entry named ``SNA`` marks the signal's not-available code.
"""

from __future__ import annotations

from dataclasses import dataclass

from cantools.database.can import Database, Message, Signal

from dbc.codec import E2E_PROFILE_P11C, message_attribute

__all__ = ["MessageRule", "SignalRule", "message_rules"]

#: Send types whose absence is a violation once the sender is on the bus.
REQUIRED_SEND_TYPES = ("Cyclic", "CyclicAndSpontan", "CyclicAndSpontanWithDelay")
#: Send types whose period is checked against ``GenMsgCycleTime`` while they are sent.
CYCLIC_SEND_TYPES = ("Cyclic", "CyclicIfActive", "CyclicAndSpontan", "CyclicAndSpontanWithDelay",
                     "CyclicIfActiveAndSpontan", "CyclicIfActiveAndSpontanWD")
#: Cyclic send types that may also send between the cycles (Vector's GenMsgSendType enumeration).
SPONTANEOUS_SEND_TYPES = ("CyclicAndSpontan", "CyclicAndSpontanWithDelay", "CyclicIfActiveAndSpontan",
                          "CyclicIfActiveAndSpontanWD")


@dataclass(frozen=True, slots=True)
class SignalRule:
    """Range and SNA code of one payload signal (physical limits in DBC units)."""

    name: str
    unit: str
    minimum: float | None
    maximum: float | None
    scale: float
    offset: float
    sna_raw: int | None

    @classmethod
    def from_signal(cls, s: Signal) -> SignalRule:
        sna = next((int(raw) for raw, label in (s.choices or {}).items() if str(label) == "SNA"), None)
        return cls(s.name, s.unit or "", None if s.minimum is None else float(s.minimum),
                   None if s.maximum is None else float(s.maximum), float(s.scale), float(s.offset), sna)

    def physical(self, raw: float) -> float:
        return raw * self.scale + self.offset

    def out_of_range(self, phys: float) -> bool:
        """True if ``phys`` lies outside ``[minimum, maximum]`` by more than half a resolution step (the
        limits themselves are on the signal's grid; the half step absorbs float rounding only)."""
        half = abs(self.scale) / 2.0
        return ((self.minimum is not None and phys < self.minimum - half)
                or (self.maximum is not None and phys > self.maximum + half))


@dataclass(frozen=True, slots=True)
class MessageRule:
    """Everything checked about one DBC message."""

    name: str
    frame_id: int
    extended: bool
    length: int
    senders: tuple[str, ...]
    cycle_ms: int | None  # None: no GenMsgCycleTime (or 0): the period is not checked
    send_type: str
    e2e_data_id: int | None  # None: not E2E protected
    signals: tuple[SignalRule, ...]  # payload signals (the E2E bytes are the E2E check's)
    message: Message

    @property
    def required(self) -> bool:
        """Must be on the bus whenever one of its senders is."""
        return self.send_type in REQUIRED_SEND_TYPES

    @property
    def timed(self) -> bool:
        return self.cycle_ms is not None and self.send_type in CYCLIC_SEND_TYPES

    @property
    def spontaneous(self) -> bool:
        """Frames between the cycles are allowed (an event), not a period violation."""
        return self.send_type in SPONTANEOUS_SEND_TYPES

    @classmethod
    def from_message(cls, m: Message) -> MessageRule:
        data_id: int | None = None
        signals = list(m.signals)
        if message_attribute(m, "E2E_Profile", "NONE") == E2E_PROFILE_P11C:
            data_id = int(message_attribute(m, "E2E_DataID", 0))
            # P11C owns bytes 0 and 1 (CRC, counter, Data-ID nibble): those signals are the E2E check's
            signals = [s for s in signals
                       if not (s.byte_order == "little_endian" and s.start + s.length <= 16)]
        cycle = int(m.cycle_time) if m.cycle_time else None
        send_type = str(m.send_type) if m.send_type is not None else "Cyclic"
        return cls(m.name, m.frame_id, bool(m.is_extended_frame), int(m.length), tuple(m.senders or ()),
                   cycle, send_type, data_id, tuple(SignalRule.from_signal(s) for s in signals), m)


def message_rules(db: Database) -> tuple[MessageRule, ...]:
    """One rule per message of ``db``, in frame-ID order."""
    return tuple(MessageRule.from_message(m) for m in sorted(db.messages, key=lambda m: m.frame_id))
