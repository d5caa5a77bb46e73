"""Plant-side fault injection: frames on the wire, sensors, amplifier, the ECU link (seeded).

Faults are listed in the scenario (``[[faults]]`` tables in the scenario TOML, or
``Scenario(faults=(FaultSpec(...),))``); each is active in the periods k with ``start_s <= k T < end_s``
(T the period; counted in whole periods on integer ns, not on the plant's summed float clock, so a fault
at 1.0 s starts in period 1000 at T = 1 ms).
Every random decision comes from one :class:`random.Random` seeded with the scenario seed, so a
faulty run is reproducible bit for bit.

Kinds (``FaultSpec.kind``) and what ``value`` / ``rate`` mean:

=================  ===============================================================================
``frame_loss``     each frame of ``message`` ("" = every plant frame) is lost with probability ``rate``
``delay``          frames of ``message`` arrive ``value`` s late, plus uniform jitter ``0..jitter_s``
``corrupt_crc``    byte 0 (the E2E CRC) of a frame is inverted with probability ``rate``
``frozen_counter`` the E2E counter of ``message`` stays at its value at ``start_s`` (CRC recomputed:
                   a stuck sender, not a corrupted frame)
``sensor_dropout`` wheel ``wheel``'s ``signal`` (``wheel_speed`` | ``pressure``) reads 0
``sensor_stuck``   ... keeps the value it had at ``start_s``
``sensor_jump``    ... is offset by ``value`` (rad/s or Pa)
``sensor_noise``   ... gets Gaussian noise of standard deviation ``value`` (noise burst)
``amp_open``       channel ``wheel`` open load: the stack is disconnected and keeps its charge;
                   the amplifier reports OPEN_LOAD
``amp_short``      channel ``wheel`` shorted: stack voltage 0, amplifier reports SHORT
``amp_saturation`` channel ``wheel`` output limited to +-``value`` V, SATURATION reported while clipping
``bus_flood``      ``value`` 8-byte frames per period of ID ``flood_id`` (default 0x001, wins arbitration):
                   see :class:`BusArbiter` (the DBC's bitrate, worst-case frame lengths, ID order)
``replay``         frames recorded ``value`` s earlier are sent again in addition (replay attack)
``ecu_silent``     nothing the ECU sends reaches the plant (the plant's ECU timeout applies)
=================  ===============================================================================

On a command line (``--fault`` of ``abs-plant``, ``abs-launch``, ``abs-sim --bus virtual``) a fault is
written ``KIND[,key=value]...``, see :func:`parse_fault` and :func:`format_fault`.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import MISSING, dataclass, fields
from typing import Any, Final

from dbc import e2e, load_database
from dbc.bus import bitrate_bps, frame_bits_worst_case
from dbc.codec import Codec
from dbc.codes import AmpFault
from plant_sim import inputs
from plant_sim.inputs import FAULT_KINDS, WHEEL_NAMES

__all__ = ["FAULT_KINDS", "WHEEL_NAMES", "FaultInjector", "FaultSpec", "fault_from_dict", "format_fault",
           "parse_fault"]

SENSOR_KINDS: Final = ("sensor_dropout", "sensor_stuck", "sensor_jump", "sensor_noise")
AMP_KINDS: Final = ("amp_open", "amp_short", "amp_saturation")
FLOOD_DLC: Final = 8  # a flood frame: 8 data bytes (135 bits on the wire, the longest standard frame)

Frame = tuple[int, bytes, int]


@dataclass(frozen=True, slots=True)
class FaultSpec:
    """One injected fault (see the module docstring for the kinds)."""

    kind: str
    start_s: float = 0.0
    end_s: float = math.inf
    message: str = ""
    wheel: int = 0
    signal: str = "wheel_speed"
    rate: float = 1.0
    value: float = 0.0
    jitter_s: float = 0.0
    flood_id: int = 0x001

    def validate(self) -> None:
        """Raise ``ValueError`` (an :class:`~plant_sim.inputs.InputError`) on an unusable spec.

        The rules (types, finiteness, ranges per kind, ``message`` in the DBC) are the schema
        :class:`plant_sim.inputs.FaultModel`, shared with the TOML loader and :func:`parse_fault`.
        """
        given = {f.name: getattr(self, f.name) for f in fields(self)
                 if f.name == "kind" or getattr(self, f.name) != _DEFAULTS[f.name]}
        inputs.validate(inputs.FaultModel, given, "")

    def periods(self, period_s: float) -> tuple[int, float]:
        """``(first, end)``: the fault is active in the periods ``first <= k < end`` (``end`` = inf without
        an end): the first k with ``k * period_s >= start_s``, and with ``>= end_s``, in integer ns.

        Integer periods, not the plant's clock: that clock is a float summed sub-step by sub-step and
        reads 0.9999999999999453 at k = 1000 (dry asphalt, 25 m/s, T = 1 ms), so a comparison on it
        started a fault at 1.0 s in period 1001 (at k = 500 it reads 0.5000000000000003: a fault at 0.5 s
        did start in period 500)."""
        p_ns = round(period_s * 1e9)
        first = -(-round(self.start_s * 1e9) // p_ns)  # ceil on integers
        end = math.inf if math.isinf(self.end_s) else -(-round(self.end_s * 1e9) // p_ns)
        return first, end

    def active(self, k: int, period_s: float) -> bool:
        """True in period ``k`` (its start ``k * period_s``) of a run at ``period_s`` (:meth:`periods`)."""
        first, end = self.periods(period_s)
        return first <= k < end


#: Keys of a command-line fault spec (every FaultSpec field but ``kind``, which comes first).
FAULT_KEYS: Final = tuple(f.name for f in fields(FaultSpec) if f.name != "kind")
#: ``--help`` text of the ``--fault`` options (abs-plant, abs-launch, abs-sim).
FAULT_HELP: Final = (
    "inject a plant-side fault (repeatable): KIND[,key=value]..., e.g. sensor_stuck,wheel=RL,start_s=0.5 or "
    "frame_loss,message=WSS_WhlSpdFront,rate=1.0,start_s=0.5,end_s=0.8; "
    f"kinds: {', '.join(FAULT_KINDS)}; keys: {', '.join(FAULT_KEYS)} "
    "(wheel: FL|FR|RL|RR or 0..3, flood_id: decimal or 0x hex; see docs/reliability.md)"
)
_TYPES: Final = {f.name: f.type if isinstance(f.type, str) else f.type.__name__  # "float" | "int" | "str"
                 for f in fields(FaultSpec)}
_DEFAULTS: Final = {f.name: f.default for f in fields(FaultSpec) if f.default is not MISSING}


def _convert(key: str, raw: str) -> float | int | str:
    """``raw`` as the type of FaultSpec field ``key``; ``ValueError`` with the problem (no spec text)."""
    kind = _TYPES[key]
    if key == "wheel" and raw.upper() in WHEEL_NAMES:
        return WHEEL_NAMES.index(raw.upper())
    if kind == "str":
        return raw
    try:
        if kind == "int":
            try:
                return int(raw, 10)
            except ValueError:
                return int(raw, 0)  # 0x001, 0o17, 0b101
        x = float(raw)
    except ValueError:
        what = "FL, FR, RL, RR or 0..3" if key == "wheel" else "an integer" if kind == "int" else "a number"
        raise ValueError(f"bad value for {key}: '{raw}' (expected {what})") from None
    if math.isnan(x):
        raise ValueError(f"bad value for {key}: '{raw}' (expected a number)")
    return x


def parse_fault(text: str) -> FaultSpec:
    """Parse a command-line fault spec into a validated :class:`FaultSpec`.

    Syntax: ``KIND[,key=value]...``.  ``KIND`` is one of :data:`FAULT_KINDS`; the keys are the
    :class:`FaultSpec` fields (:data:`FAULT_KEYS`: ``start_s``, ``end_s``, ``message``, ``wheel``,
    ``signal``, ``rate``, ``value``, ``jitter_s``, ``flood_id``), each at most once; keys left out keep
    their defaults.  Values are converted by the field's type: float (SI units: s, rad/s, Pa, V;
    ``inf`` allowed, ``nan`` not), int (decimal or with a ``0x`` / ``0o`` / ``0b`` prefix) or str;
    ``wheel`` also takes ``FL`` / ``FR`` / ``RL`` / ``RR`` (case-insensitive).  Whitespace around the
    items is ignored.  Examples::

        sensor_stuck,wheel=RL,start_s=0.5
        frame_loss,message=WSS_WhlSpdFront,rate=1.0,start_s=0.5,end_s=0.8
        bus_flood,flood_id=0x001,value=3
        sensor_jump,wheel=fr,signal=pressure,value=2e5

    Raises ``ValueError`` with a one-line message naming the bad part (unknown kind, unknown key,
    an item without ``=``, a duplicate key, a bad number) or a failed :meth:`FaultSpec.validate` (which
    also checks ``message`` against the DBC).  :func:`format_fault` is the inverse.
    """
    items = [item.strip() for item in text.split(",")]
    where = f"bad fault spec '{text}'"
    kind, kinds, keys = items[0], ", ".join(FAULT_KINDS), ", ".join(FAULT_KEYS)
    if not kind:
        raise ValueError(f"{where}: expected KIND[,key=value]... with KIND one of: {kinds}")
    if "=" in kind:
        raise ValueError(f"{where}: the spec must start with the fault kind (one of: {kinds})")
    if kind not in FAULT_KINDS:
        raise ValueError(f"{where}: unknown fault kind '{kind}' (known: {kinds})")
    values: dict[str, Any] = {}
    for item in items[1:]:
        key, eq, raw = item.partition("=")
        key, raw = key.strip(), raw.strip()
        if not eq:
            what = "empty item (stray ',')" if not item else f"'{item}' is not key=value"
            raise ValueError(f"{where}: {what} (valid keys: {keys})")
        if key == "kind":
            raise ValueError(f"{where}: the kind is the first item, not a key (valid keys: {keys})")
        if key not in FAULT_KEYS:
            raise ValueError(f"{where}: unknown key '{key}' (valid keys: {keys})")
        if key in values:
            raise ValueError(f"{where}: duplicate key '{key}'")
        try:
            values[key] = _convert(key, raw)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
    try:  # the keys as given (a key the kind does not use is refused even at its default value)
        return fault_from_dict({"kind": kind, **values}, "")
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def fault_from_dict(table: Any, where: str = "fault") -> FaultSpec:
    """A validated :class:`FaultSpec` from a ``[[faults]]`` TOML table (``wheel`` may be FL..RR).

    Raises :class:`~plant_sim.inputs.InputError` naming ``where`` and the key.
    """
    model = inputs.validate(inputs.FaultModel, table, where)
    return FaultSpec(**model.model_dump())


def format_fault(spec: FaultSpec) -> str:
    """The command-line text of ``spec`` (kind, then the non-default fields); ``parse_fault`` inverts it.

    Floats are written with ``repr`` (exact round trip), ``wheel`` as FL/FR/RL/RR, ``flood_id`` in hex.
    Raises ``ValueError`` if a string field holds ``,`` or ``=`` (it could not be parsed back).
    """
    parts = [spec.kind]
    for key in FAULT_KEYS:
        v = getattr(spec, key)
        if v == _DEFAULTS[key]:
            continue
        if key == "wheel" and isinstance(v, int) and 0 <= v <= 3:
            text = WHEEL_NAMES[v]
        elif key == "flood_id" and isinstance(v, int) and v >= 0:
            text = f"0x{v:03X}"
        elif isinstance(v, float):
            text = repr(v)
        else:
            text = str(v)
            if "," in text or "=" in text:
                raise ValueError(f"fault {key} '{text}' has ',' or '=': it cannot be written as a fault spec")
        parts.append(f"{key}={text}")
    return ",".join(parts)


class BusArbiter:
    """Which frames get onto the bus in a period when a flood competes for it (the ``bus_flood`` fault).

    The bus carries ``bitrate_bps(db) * period_s`` bits per period (the DBC's ``Baudrate``); a frame takes
    :func:`dbc.bus.frame_bits_worst_case` of its DLC (worst-case stuffing, as ``bench.busload`` counts).
    Frames go in arbitration order, lower ID first: the flood's, the plant's, and the ECU's own cyclic
    frames (DBC senders ``ABS_ECU``) as their average bits per period, since they take the same bus. A frame
    starts if the bus is still free in this period; one that runs past the period end delays the next
    period's frames by its overrun (a deficit carried over); idle time is not saved up.

    A plant frame that does not get the bus waits in its transmit mailbox (one per frame ID) and competes
    again in the next period; a newer frame of the same ID overwrites it (the older one is lost). Flood frames
    that do not get the bus are dropped (the babbling node just keeps sending).
    """

    def __init__(self, period_s: float) -> None:
        db = load_database()
        self.bitrate_bps = bitrate_bps(db)
        self.bits_per_period = self.bitrate_bps * period_s
        self.flood_bits = frame_bits_worst_case(FLOOD_DLC)
        #: (frame id, average bits per period) of the ECU's cyclic frames
        self.ecu_load: tuple[tuple[int, float], ...] = tuple(
            (m.frame_id, frame_bits_worst_case(m.length, m.is_extended_frame) * period_s * 1e3 / m.cycle_time)
            for m in db.messages if "ABS_ECU" in m.senders and m.cycle_time)
        self.pending: dict[int, Frame] = {}  # frame id -> frame waiting in its mailbox
        self._budget = 0.0

    def arbitrate(self, frames: list[Frame], flood_id: int, n_flood: int) -> tuple[list[Frame], int, int]:
        """This period's plant ``frames`` plus ``n_flood`` flood frames -> (plant frames on the bus this
        period, waiting ones first, then in their original order; flood frames sent; plant frames lost)."""
        lost = 0
        waiting = self.pending
        for f in frames:
            if f[0] in waiting:
                lost += 1  # overwritten in its mailbox before it got the bus
            waiting[f[0]] = f
        cands = list(waiting.values())
        budget = (self._budget if self._budget < 0.0 else 0.0) + self.bits_per_period
        # (id, kind, index): kind 0 flood, 1 plant frame, 2 ECU load; equal IDs keep this order
        queue = sorted([(flood_id, 0, j) for j in range(n_flood)]
                       + [(f[0], 1, i) for i, f in enumerate(cands)]
                       + [(fid, 2, j) for j, (fid, _) in enumerate(self.ecu_load)])
        sent = [False] * len(cands)
        n_sent_flood = 0
        for fid, kind, i in queue:
            if budget <= 0.0:
                break
            if kind == 0:
                budget -= self.flood_bits
                n_sent_flood += 1
            elif kind == 1:
                budget -= frame_bits_worst_case(cands[i][2], fid > 0x7FF)
                sent[i] = True
            else:
                budget -= self.ecu_load[i][1]
        self._budget = budget
        out = []
        for i, f in enumerate(cands):
            if sent[i]:
                out.append(f)
                del waiting[f[0]]
        return out, n_sent_flood, lost

    def flush(self) -> list[Frame]:
        """The frames still waiting (when the flood ends they go out at once)."""
        out = list(self.pending.values())
        self.pending.clear()
        self._budget = 0.0
        return out


class FaultInjector:
    """Applies :class:`FaultSpec` s to the plant's samples, amplifier and outgoing frames."""

    def __init__(self, specs: tuple[FaultSpec, ...], seed: int, period_s: float, codec: Codec) -> None:
        for s in specs:
            s.validate()
        self.specs = specs
        self._spans = [s.periods(period_s) for s in specs]  # FaultSpec.periods, once
        self.rng = random.Random(seed ^ 0x5EED)
        self.period_s = period_s
        self.codec = codec
        self._ids = {m.name: m.frame_id for m in codec.messages}
        self._stuck: dict[int, float] = {}
        self._frozen: dict[int, int] = {}  # frame id -> frozen counter
        self._period_ns = round(period_s * 1e9)
        self._delayed: list[tuple[int, Frame]] = []  # (due time [ns], frame)
        self._history: deque[tuple[int, Frame]] = deque()  # (period index k, frame), for replays
        self._arbiter: BusArbiter | None = None  # created by the first bus_flood period
        self.amp_fault: list[AmpFault] = [AmpFault.OK] * 4  # PIEZO_AmpFault per channel this period
        self.amp_limit_v = [math.inf] * 4
        # frames the faults took off the bus, corrupted, or added (replayed, flood): the run reports them
        # (:meth:`counts`, ``PlantResult.extra["fault_frames"]``)
        self.frames_lost = 0
        self.frames_corrupted = 0
        self.frames_injected = 0

    def counts(self) -> dict[str, int]:
        """Frames lost (dropped, delayed and not yet delivered, lost to a flooded bus), corrupted and
        injected (replayed, flood frames) so far."""
        return {"lost": self.frames_lost, "corrupted": self.frames_corrupted,
                "injected": self.frames_injected}

    def _period(self, t_s: float) -> int:
        """The period index of plant time ``t_s`` (a period's start, within float drift of ``k * T``)."""
        return round(t_s / self.period_s)

    def _on(self, i: int, k: int) -> bool:
        """Spec ``i`` active in period ``k`` (:meth:`FaultSpec.active`, with its span computed once)."""
        first, end = self._spans[i]
        return first <= k < end

    # ------------------------------------------------------------------ sensors and amplifier
    def apply_sample(self, t_s: float, wheel_speed: list[float], pressure: list[float]) -> None:
        """Sensor faults, in place on the values about to be encoded."""
        k = self._period(t_s)
        for i, s in enumerate(self.specs):
            if s.kind not in SENSOR_KINDS:
                continue
            vec = wheel_speed if s.signal == "wheel_speed" else pressure
            w = s.wheel
            if not self._on(i, k):
                self._stuck.pop(i, None)
                continue
            if s.kind == "sensor_dropout":
                vec[w] = 0.0
            elif s.kind == "sensor_stuck":
                vec[w] = self._stuck.setdefault(i, vec[w])
            elif s.kind == "sensor_jump":
                vec[w] = max(0.0, vec[w] + s.value)
            else:
                vec[w] = max(0.0, vec[w] + self.rng.gauss(0.0, s.value))

    def update_amplifier(self, t_s: float) -> None:
        """Amplifier fault state for this period (read by the plant's amplifier and its status frame)."""
        for w in range(4):
            self.amp_fault[w] = AmpFault.OK
            self.amp_limit_v[w] = math.inf
        k = self._period(t_s)
        for i, s in enumerate(self.specs):
            if s.kind in AMP_KINDS and self._on(i, k):
                if s.kind == "amp_open":
                    self.amp_fault[s.wheel] = AmpFault.OPEN_LOAD
                elif s.kind == "amp_short":
                    self.amp_fault[s.wheel] = AmpFault.SHORT
                else:
                    self.amp_fault[s.wheel] = AmpFault.SATURATION
                    self.amp_limit_v[s.wheel] = abs(s.value)

    def ecu_silent(self, t_s: float) -> bool:
        """True while nothing from the ECU reaches the plant."""
        k = self._period(t_s)
        return any(s.kind == "ecu_silent" and self._on(i, k) for i, s in enumerate(self.specs))

    # ------------------------------------------------------------------ frames
    def _match(self, s: FaultSpec, frame_id: int) -> bool:
        return not s.message or self._ids[s.message] == frame_id

    def frames(self, t_s: float, frames: list[Frame]) -> list[Frame]:
        """Frame faults on the plant's frames of one period; returns what reaches the bus, in order.

        Time is counted in whole periods (``k = t_s / period_s``) and, for delays, integer nanoseconds, so
        a replay finds exactly the frames of period ``k - value / period_s`` and a delay is due in the period
        it ends, whatever the rounding of the plant's float clock."""
        k = self._period(t_s)
        now_ns = k * self._period_ns
        out: list[Frame] = []
        for f in frames:
            self._history.append((k, f))
            fid, data, dlc = f
            keep = True
            for i, s in enumerate(self.specs):
                on = self._on(i, k)
                if not on or not self._match(s, fid):
                    if s.kind == "frozen_counter" and not on:
                        self._frozen.pop(i * 4096 + fid, None)
                    continue
                if s.kind == "frame_loss" and self.rng.random() < s.rate:
                    keep = False
                elif s.kind == "corrupt_crc" and self.rng.random() < s.rate and dlc >= 2:
                    b = bytearray(data)
                    b[0] ^= 0xFF
                    data = bytes(b)
                    self.frames_corrupted += 1
                elif s.kind == "frozen_counter" and dlc >= 2:
                    m = self.codec.by_id(fid)
                    if m is not None and m.e2e_data_id is not None:
                        cnt = self._frozen.setdefault(i * 4096 + fid, data[1] & 0x0F)
                        b = bytearray(data)
                        e2e.p11_protect(b, dlc, m.e2e_data_id, cnt)
                        data = bytes(b)
                elif s.kind == "delay":
                    late = s.value + (self.rng.uniform(0.0, s.jitter_s) if s.jitter_s > 0.0 else 0.0)
                    self._delayed.append((now_ns + round(late * 1e9), (fid, data, dlc)))
                    keep = False
            if keep:
                out.append((fid, data, dlc))
            else:
                self.frames_lost += 1
        # delayed frames due now (in the order they were sent)
        if self._delayed:
            due = [x for x in self._delayed if x[0] <= now_ns]
            if due:
                self._delayed = [x for x in self._delayed if x[0] > now_ns]
                out.extend(f for _, f in due)
                self.frames_lost -= len(due)
        for i, s in enumerate(self.specs):
            if not self._on(i, k):
                continue
            if s.kind == "replay":
                old = k - round(s.value / self.period_s)
                for hk, f in self._history:
                    if hk > old:
                        break
                    if hk == old and self._match(s, f[0]):
                        out.append(f)
                        self.frames_injected += 1
            elif s.kind == "bus_flood":
                out = self._flood(s, out)
        if self._arbiter is not None and self._arbiter.pending and not any(
                s.kind == "bus_flood" and self._on(i, k) for i, s in enumerate(self.specs)):
            out = self._arbiter.flush() + out
        keep = max([round(s.value / self.period_s) for s in self.specs if s.kind == "replay"], default=0) + 2
        while self._history and self._history[0][0] < k - keep:
            self._history.popleft()
        return out

    def _flood(self, s: FaultSpec, frames: list[Frame]) -> list[Frame]:
        if self._arbiter is None:
            self._arbiter = BusArbiter(self.period_s)
        kept, n_flood, lost = self._arbiter.arbitrate(frames, s.flood_id, int(s.value))
        flood = [(s.flood_id, bytes(self.rng.getrandbits(8) for _ in range(FLOOD_DLC)), FLOOD_DLC)
                 for _ in range(n_flood)]
        self.frames_injected += n_flood
        self.frames_lost += lost
        return flood + kept
