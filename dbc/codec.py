"""Allocation-free CAN codec with E2E, compiled once from cantools' own signal definitions.

Two backends run the same algorithm from the same :class:`SignalSpec` objects (read from the loaded
:class:`cantools.database.can.Database` at start-up -- nothing is hand-typed) and give bit-identical frames
and values (tests/test_codec_backends.py):

* ``"c"`` (default where it is built): the extension :mod:`dbc._ccodec` (dbc/_ccodec.c), a table-driven
  loop over the signal specs that does its CRC, counter and sequence checks with the board's own E2E code
  (dbc/c/abs_e2e.c). It is what makes the codec at least 10x faster than ``cantools`` (the goal of
  ``python -m bench.codec``; bench/README.md has the numbers): in CPython every byte of the CRC and every
  signal of a decode is interpreted bytecode, however the Python is written.
* ``"python"`` (fallback where no C compiler was available at install time): straight-line code generated
  per message (constants folded in: start bit, mask, sign bit, scale, offset, limits, SNA), kept in
  :attr:`MessageCodec.source` for review and for the static no-allocation scan (tests/test_codec.py).

``Codec(db, backend=...)`` chooses; the default comes from the environment variable ``ABS_CODEC_BACKEND``
(``auto`` | ``c`` | ``python``; ``auto`` = C if importable). :data:`BACKEND` is what ``Codec()`` uses and
:data:`BACKEND_REASON` says why. Only Intel (little-endian) integer signals are supported; anything else
is refused at build time with ``NotImplementedError``.

Semantics (all physical values in DBC units, in DBC signal order, as ``float`` in an ``array('d')``):

* ``pack(values, buf)``: every signal, E2E signals included, is written from ``values``. A value outside
  the DBC ``[minimum, maximum]`` is **clamped** to the limit (a too-large voltage command saturates, it never
  wraps). ``NaN`` encodes the signal's SNA raw value if it has one (a ``VAL_`` entry named ``SNA``), else its
  ``GenSigStartValue``. The physical value is converted like cantools: ``round((v - offset) / scale)``.
* ``pack_protected(values, buf) -> int``: as ``pack`` but the E2E signals in ``values`` are ignored; the next
  alive counter, the Data-ID nibble and the P11C CRC are written instead. Returns the counter used.
* ``unpack(data, length, values) -> int``: checks DLC (``length`` must equal the DBC length), then for E2E
  messages CRC + Data-ID nibble, counter 0xF and sequence (state in :attr:`MessageCodec.rx`). Only if the
  status is OK, OK_SOME_LOST or INITIAL are ``values`` and :attr:`MessageCodec.sna` written -- all of them;
  otherwise nothing is touched (no partial update). A signal at its SNA raw value decodes to ``NaN`` and sets
  ``sna[i] = 1``. Returns an :class:`dbc.e2e.E2EStatus` value (non-E2E messages: OK or WRONG_DLC).

Per call these functions build no list/dict/set/tuple, no string, keep no new objects and raise nothing
on valid arguments (misuse -- e.g. ``values`` not an ``array('d')`` -- raises; docs/can.md section 6).
"""

from __future__ import annotations

import linecache
import math
import os
import struct
from array import array
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Final

import cantools
from cantools.database.can import Database, Message

from common.extensions import default_backend, import_checked, sources_hash
from dbc import e2e

if TYPE_CHECKING:
    from dbc._ccodec import Engine as CEngine
    from dbc._ccodec import Receiver as CReceiver
    from dbc._ccodec import Sender as CSender

#: C sources the extension is built from; setup.py compiles their SHA-256 into it (``SOURCE_HASH``).
C_SOURCES: Final = ("_ccodec.c", "c/abs_e2e.c", "c/abs_e2e.h")


def c_sources_hash(root: Path) -> str:
    """SHA-256 over :data:`C_SOURCES` below ``root`` (the ``dbc`` package folder), as setup.py computes it."""
    return sources_hash(root, C_SOURCES)


def _import_ccodec() -> tuple[ModuleType | None, str]:
    """The extension, or ``None`` and why not: not built, or built from other sources than those here."""
    here = Path(__file__).resolve().parent
    return import_checked("dbc._ccodec", lambda: c_sources_hash(here), "the fast backend")


_ccodec, _CCODEC_MISSING = _import_ccodec()

__all__ = ["BACKEND", "BACKEND_REASON", "C_SOURCES", "Codec", "MessageCodec", "SignalSpec",
           "c_backend_available", "c_sources_hash", "message_attribute", "resolve_backend"]

#: Environment variable that selects the default backend: ``auto`` (C if built), ``c`` or ``python``.
BACKEND_ENV: Final = "ABS_CODEC_BACKEND"
_BACKENDS: Final = ("auto", "c", "python")


def c_backend_available() -> bool:
    """True if the compiled backend :mod:`dbc._ccodec` was built and imports."""
    return _ccodec is not None


def resolve_backend(backend: str | None = None) -> str:
    """``"c"`` or ``"python"`` for a requested backend (``None``: the ``ABS_CODEC_BACKEND`` value).

    ``auto`` picks C where it is built. Asking for ``c`` where it is not raises ``RuntimeError`` with the
    reason, rather than silently running 10x slower than expected.
    """
    want = (backend if backend is not None else os.environ.get(BACKEND_ENV, "auto")).strip().lower() or "auto"
    if want not in _BACKENDS:
        raise ValueError(f"codec backend must be one of {', '.join(_BACKENDS)}, got {want!r}")
    if want == "python":
        return "python"
    if _ccodec is None:
        if want == "c":
            raise RuntimeError(_CCODEC_MISSING)
        return "python"
    return "c"


def _default_backend() -> tuple[str, str]:
    return default_backend(resolve_backend, "Codec()", "dbc._ccodec", missing=_CCODEC_MISSING,
                           env=BACKEND_ENV)


#: What ``Codec()`` without a ``backend`` argument uses in this process (``"c"``, ``"python"``, or
#: ``"unavailable"`` when ``ABS_CODEC_BACKEND`` asks for something it cannot have) and why.
#: ``python -m bench.codec`` prints both.
BACKEND, BACKEND_REASON = _default_backend()

#: ``BA_ "E2E_Profile"`` value of a P11C protected message.
E2E_PROFILE_P11C: Final = "P11C"

# Struct formats that write exactly n little-endian bytes from one or two integers (the frame as one int
# ``u`` is split at byte 4 when n is not a power of two), so packing is a single C call, no temporaries.
_PACK_FORMATS: Final = {1: "<B", 2: "<H", 3: "<HB", 4: "<I", 5: "<IB", 6: "<IH", 7: "<IHB", 8: "<Q"}

PackFn = Callable[[array, bytearray], None]
PackProtectedFn = Callable[[array, bytearray], int]
UnpackFn = Callable[[bytes | bytearray | memoryview, int, array], int]


class SignalSpec:
    """Everything the code generator needs about one signal, read from cantools (raw = integer code)."""

    __slots__ = ("index", "initial_raw", "length", "maximum", "minimum", "name", "offset", "raw_hi", "raw_lo",
                 "scale", "signed", "sna_raw", "start", "unit")

    def __init__(self, index: int, signal: cantools.database.can.Signal) -> None:
        """Extract the layout of ``signal`` (position ``index`` in its message)."""
        if signal.byte_order != "little_endian":
            raise NotImplementedError(f"{signal.name}: only Intel byte order is supported")
        if signal.is_float:
            raise NotImplementedError(f"{signal.name}: float signals are not supported")
        self.index = index
        self.name: str = signal.name
        self.start: int = signal.start
        self.length: int = signal.length
        self.signed: bool = signal.is_signed
        self.scale: float = float(signal.scale)
        self.offset: float = float(signal.offset)
        #: Range of the raw integer code the bits can hold (two's complement if signed).
        self.raw_lo: int = -(1 << (self.length - 1)) if self.signed else 0
        self.raw_hi: int = (1 << (self.length - 1)) - 1 if self.signed else (1 << self.length) - 1
        lo = self.raw_lo * self.scale + self.offset
        hi = self.raw_hi * self.scale + self.offset
        if self.scale < 0:
            lo, hi = hi, lo
        self.minimum: float = float(signal.minimum) if signal.minimum is not None else lo
        self.maximum: float = float(signal.maximum) if signal.maximum is not None else hi
        self.unit: str = signal.unit or ""
        self.sna_raw: int | None = None
        for raw, name in (signal.choices or {}).items():
            if str(name) == "SNA":
                self.sna_raw = int(raw)
        initial = signal.raw_initial
        self.initial_raw: int = int(initial) if initial is not None else 0

    @property
    def mask(self) -> int:
        """Raw bit mask (``length`` ones)."""
        return (1 << self.length) - 1

    def raw_to_phys(self, raw: int) -> float:
        """Physical value of ``raw`` exactly as the generated code computes it."""
        return raw * self.scale + self.offset

    @property
    def phys_kind(self) -> int:
        """Conversion case both backends special-case: 0 identity, 1 scale only, 2 scale and offset."""
        if self.scale == 1.0 and self.offset == 0.0:
            return 0
        return 1 if self.offset == 0.0 else 2

    @property
    def raw_limits(self) -> tuple[int, int]:
        """Raw codes written for values below ``minimum`` / above ``maximum`` (the runtime formula)."""
        return (round((self.minimum - self.offset) / self.scale),
                round((self.maximum - self.offset) / self.scale))

    @property
    def nan_raw(self) -> int:
        """Raw code written for NaN: the SNA code if the signal has one, else its initial value."""
        return self.sna_raw if self.sna_raw is not None else self.initial_raw

    def c_layout(self) -> tuple[object, ...]:
        """Row of the :class:`dbc._ccodec.Engine` signal table (see dbc/_ccodec.c ``engine_init``)."""
        mask = self.mask
        raw_min, raw_max = self.raw_limits
        sna: int | None = None
        if self.sna_raw is not None:
            # An SNA code outside the raw range can never be decoded (as in the Python backend).
            sna = self.sna_raw & mask if self.raw_lo <= self.sna_raw <= self.raw_hi else None
        return (self.start, self.length, self.signed, self.phys_kind, self.scale, self.offset,
                self.minimum, self.maximum, (raw_min & mask, raw_max & mask, self.nan_raw & mask), sna)


def message_attribute(message: Message, name: str, default: int | str) -> int | str:
    """Value of the DBC message attribute ``name`` (ENUM values as their string), else ``default``."""
    attrs = message.dbc.attributes if message.dbc is not None else {}
    if name not in attrs:
        return default
    attr = attrs[name]
    value = attr.value
    choices = getattr(attr.definition, "choices", None)
    if choices and isinstance(value, int):
        return str(choices[value])
    return value


def _lit(x: float) -> str:
    """Exact Python literal of a float (repr round-trips)."""
    return repr(float(x))


class MessageCodec:
    """Preallocated codec of one DBC message. Build through :class:`Codec`.

    Attributes: ``name``, ``frame_id``, ``length`` (DLC), ``cycle_time_s``, ``signal_names`` (DBC order),
    ``signals`` (:class:`SignalSpec` tuple), ``values`` (``array('d')`` scratch of physical values),
    ``buf`` (``bytearray(length)`` scratch frame), ``sna`` (``array('b')``, 1 where the last accepted frame
    carried SNA), ``e2e_data_id`` (``None`` if unprotected), ``tx`` / ``rx`` (sender / receiver state with
    the API of :class:`dbc.e2e.P11Sender` / :class:`dbc.e2e.P11Receiver` -- those classes on the Python
    backend, :class:`dbc._ccodec.Sender` / ``Receiver`` on the C one -- or ``None``), ``backend``
    (``"c"`` | ``"python"``), ``source`` (generated Python, also kept on the C backend as the readable
    reference), and the hot-path callables ``pack``, ``pack_protected`` (``None`` if unprotected) and
    ``unpack`` (see module docstring).
    """

    __slots__ = ("_engine", "_index", "backend", "buf", "cycle_time_s", "e2e_data_id", "frame_id", "length",
                 "name", "pack", "pack_protected", "rx", "signal_names", "signals", "sna", "source", "tx",
                 "unpack", "values")

    def __init__(self, message: Message, max_delta_counter: int = e2e.DEFAULT_MAX_DELTA_COUNTER,
                 backend: str | None = None) -> None:
        """Compile the codec of ``message``; ``max_delta_counter`` configures its E2E receiver.

        ``backend``: ``"auto"``, ``"c"`` or ``"python"`` (``None``: ``ABS_CODEC_BACKEND``, see
        :func:`resolve_backend`).
        """
        self.backend: str = resolve_backend(backend)
        if message.is_multiplexed() or message.is_container:
            raise NotImplementedError(f"{message.name}: multiplexed/container messages are not supported")
        self.name: str = message.name
        self.frame_id: int = message.frame_id
        self.length: int = message.length
        self.cycle_time_s: float = (message.cycle_time or 0) / 1000.0
        self.signals: tuple[SignalSpec, ...] = tuple(SignalSpec(i, s) for i, s in enumerate(message.signals))
        self.signal_names: tuple[str, ...] = tuple(s.name for s in self.signals)
        self._index: dict[str, int] = {n: i for i, n in enumerate(self.signal_names)}
        self.values = array("d", [s.raw_to_phys(s.initial_raw) for s in self.signals])
        self.sna = array("b", bytes(len(self.signals)))
        self.buf = bytearray(self.length)
        profile = message_attribute(message, "E2E_Profile", "NONE")
        self.e2e_data_id: int | None = None
        self.tx: e2e.P11Sender | CSender | None = None
        self.rx: e2e.P11Receiver | CReceiver | None = None
        ext = _ccodec if self.backend == "c" else None
        if profile == E2E_PROFILE_P11C:
            self.e2e_data_id = int(message_attribute(message, "E2E_DataID", -1))
            self._check_e2e_layout()
            # Validates data ID, length and max_delta_counter with clear errors on both backends.
            self.tx = e2e.P11Sender(self.e2e_data_id, self.length)
            self.rx = e2e.P11Receiver(self.e2e_data_id, self.length, max_delta_counter)
            if ext is not None:
                self.tx = ext.Sender(self.e2e_data_id, self.length)
                self.rx = ext.Receiver(self.e2e_data_id, self.length, max_delta_counter)
        self.source = self._generate()
        self._engine: CEngine | None = None
        self.pack: PackFn
        self.unpack: UnpackFn
        self.pack_protected: PackProtectedFn | None
        if ext is not None:
            c_rx = self.rx if isinstance(self.rx, ext.Receiver) else None
            c_tx = self.tx if isinstance(self.tx, ext.Sender) else None
            rows = tuple(s.c_layout() for s in self.signals)
            self._engine = ext.Engine(self.length, rows, self.sna, c_rx, c_tx)
            self.pack = self._engine.pack
            self.unpack = self._engine.unpack
            self.pack_protected = self._engine.pack_protected if c_rx is not None else None
            return
        namespace = self._namespace()
        filename = f"<dbc.codec generated {self.name}>"
        # Registered so that tracebacks and tracemalloc show the generated lines.
        linecache.cache[filename] = (len(self.source), None, self.source.splitlines(True), filename)
        exec(compile(self.source, filename, "exec"), namespace)
        self.pack = namespace["pack"]  # type: ignore[assignment]
        self.unpack = namespace["unpack"]  # type: ignore[assignment]
        self.pack_protected = namespace.get("pack_protected")  # type: ignore[assignment]

    # -- introspection (not hot path) -------------------------------------------------------------------

    def index(self, name: str) -> int:
        """Position of signal ``name`` in ``values`` (DBC order); ``KeyError`` if unknown."""
        return self._index[name]

    def is_sna(self, index: int) -> bool:
        """True if signal ``index`` carried its SNA value in the last accepted frame (no allocation)."""
        return self.sna[index] != 0

    @property
    def rx_counter(self) -> int:
        """Alive counter of the last accepted frame (-1 before the first one or if unprotected)."""
        return self.rx.counter if self.rx is not None else -1

    def __repr__(self) -> str:
        return (f"MessageCodec({self.name!r}, frame_id=0x{self.frame_id:03X}, length={self.length}, "
                f"backend={self.backend!r})")

    # -- code generation --------------------------------------------------------------------------------

    def _check_e2e_layout(self) -> None:
        """The generated code relies on the P11C layout; refuse a DBC that deviates from it."""
        want = ((f"{self.name}_CRC", 0, 8), (f"{self.name}_CNT", 8, 4), (f"{self.name}_DataIDNib", 12, 4))
        got = tuple((s.name, s.start, s.length) for s in self.signals[:3])
        if got != want:
            raise ValueError(f"{self.name}: E2E signals must come first as {want}, got {got}")
        if not 0 <= (self.e2e_data_id or 0) <= 0xFFF:
            raise ValueError(f"{self.name}: E2E_DataID must be 12 bit")

    def _namespace(self) -> dict[str, object]:
        fmt = _PACK_FORMATS[self.length]
        return {
            "__builtins__": {"round": round},
            "pack_into": struct.Struct(fmt).pack_into,
            "from_bytes": int.from_bytes,
            "NAN": math.nan,
            "T": e2e.CRC8_1D_TABLE,
            "T2": e2e.CRC8_1D_PAIR_TABLE,
            "S": self.sna,
            "tx": self.tx,
            "rx_seq": self.rx.check_sequence if self.rx is not None else None,
            "rx_reject": self.rx.reject if self.rx is not None else None,
        }

    def _store_line(self) -> str:
        n = self.length
        if n in (1, 2, 4, 8):
            return "    pack_into(buf, 0, u)"
        if n == 3:
            return "    pack_into(buf, 0, u & 0xFFFF, u >> 16)"
        if n == 7:
            return "    pack_into(buf, 0, u & 0xFFFFFFFF, (u >> 32) & 0xFFFF, u >> 48)"
        return "    pack_into(buf, 0, u & 0xFFFFFFFF, u >> 32)"

    def _crc_lines(self, src: str) -> list[str]:
        """CRC over bytes 1..length-1 of the frame held in integer ``src``, two bytes per lookup."""
        lines = [f"    c = {e2e.p11_crc_start(self.e2e_data_id or 0)}"]
        byte = 1
        while byte < self.length:
            if byte + 1 < self.length:
                lines.append(f"    c = T2[(({src} >> {8 * byte}) & 0xFFFF) ^ c]")
                byte += 2
            else:
                lines.append(f"    c = T[(({src} >> {8 * byte}) & 0xFF) ^ c]")
                byte += 1
        return lines

    def _encode_lines(self, spec: SignalSpec, first: bool) -> list[str]:
        i = spec.index
        nan_raw = spec.nan_raw
        kind = spec.phys_kind
        if kind == 0:
            conv = "round(x)"
        elif kind == 1:
            conv = f"round(x / {_lit(spec.scale)})"
        else:
            conv = f"round((x - {_lit(spec.offset)}) / {_lit(spec.scale)})"
        # Raw codes of the clamp limits, computed once with the same formula as the runtime conversion.
        raw_min, raw_max = spec.raw_limits
        op = "=" if first else "|="
        return [
            f"    x = values[{i}]  # {spec.name} [{spec.unit}]",
            "    if x != x:",
            f"        r = {nan_raw}",
            f"    elif x < {_lit(spec.minimum)}:",
            f"        r = {raw_min}",
            f"    elif x > {_lit(spec.maximum)}:",
            f"        r = {raw_max}",
            "    else:",
            f"        r = {conv}",
            f"    u {op} (r & {spec.mask:#x}) << {spec.start}",
        ]

    def _decode_lines(self, spec: SignalSpec) -> list[str]:
        i = spec.index
        raw = f"(u >> {spec.start}) & {spec.mask:#x}" if spec.start else f"u & {spec.mask:#x}"
        if spec.signed:
            sign = 1 << (spec.length - 1)
            raw = f"(({raw}) ^ {sign:#x}) - {sign:#x}"
        # array('d') converts ints on store, so integer signals need no float arithmetic.
        kind = spec.phys_kind
        if kind == 0:
            phys = "{r}"
        elif kind == 1:
            phys = f"({{r}}) * {_lit(spec.scale)}"
        else:
            phys = f"({{r}}) * {_lit(spec.scale)} + {_lit(spec.offset)}"
        if spec.sna_raw is None:
            return [f"    values[{i}] = {phys.format(r=raw)}  # {spec.name}"]
        return [
            f"    r = {raw}  # {spec.name}",
            f"    if r == {spec.sna_raw}:",
            f"        values[{i}] = NAN",
            f"        S[{i}] = 1",
            "    else:",
            f"        values[{i}] = {phys.format(r='r')}",
            f"        S[{i}] = 0",
        ]

    def _generate(self) -> str:
        protected = self.e2e_data_id is not None
        payload = self.signals[3:] if protected else self.signals
        out: list[str] = [f"# Generated by dbc.codec from the DBC definition of {self.name} "
                          f"(0x{self.frame_id:03X}, {self.length} bytes). Do not edit.", ""]
        out.append("def pack(values, buf):")
        out.append('    """Pack all signals of values into buf (clamped; NaN -> SNA or initial)."""')
        for k, spec in enumerate(self.signals):
            out += self._encode_lines(spec, k == 0)
        out.append(self._store_line())
        out.append("")
        if protected:
            nib = ((self.e2e_data_id or 0) >> 8) & 0xF
            out.append("def pack_protected(values, buf):")
            out.append('    """Pack payload, next counter, DataID nibble, CRC; return counter."""')
            out.append("    cnt = tx.counter")
            out.append(f"    u = {nib << 12:#x} | (cnt << 8)")
            for spec in payload:
                out += self._encode_lines(spec, False)
            out += self._crc_lines("u")
            out.append("    u |= c")
            out.append(self._store_line())
            # Only a frame that was written consumes a counter (pack_into raises on a short buffer).
            out.append(f"    tx.counter = cnt + 1 if cnt < {e2e.COUNTER_MAX} else 0")
            out.append("    return cnt")
            out.append("")
        out.append("def unpack(data, length, values):")
        out.append('    """Check DLC (and E2E), then decode all signals into values; return the status."""')
        out.append(f"    if length != {self.length}:")
        if protected:
            out.append(f"        return rx_reject({int(e2e.E2EStatus.WRONG_DLC)})")
        else:
            out.append(f"        return {int(e2e.E2EStatus.WRONG_DLC)}")
        out.append("    u = from_bytes(data, 'little')")
        if protected:
            nib = ((self.e2e_data_id or 0) >> 8) & 0xF
            out += self._crc_lines("u")
            out.append(f"    if c != (u & 0xFF) or ((u >> 12) & 0xF) != {nib}:")
            out.append(f"        return rx_reject({int(e2e.E2EStatus.WRONG_CRC)})")
            out.append("    st = rx_seq((u >> 8) & 0xF)")
            ok, lost, init = (int(e2e.E2EStatus.OK), int(e2e.E2EStatus.OK_SOME_LOST),
                              int(e2e.E2EStatus.INITIAL))
            out.append(f"    if st != {ok} and st != {lost} and st != {init}:")
            out.append("        return st")
        for spec in self.signals:
            out += self._decode_lines(spec)
        out.append("    return st" if protected else f"    return {int(e2e.E2EStatus.OK)}")
        out.append("")
        return "\n".join(out)


class Codec:
    """All message codecs of one DBC, compiled once at start-up.

    >>> codec = Codec.from_path()
    >>> cmd = codec.message("ABS_PiezoCmd")
    >>> cmd.values[cmd.index("PzCmdVolt_FL")] = 120.0
    >>> cmd.pack_protected(cmd.values, cmd.buf)
    0
    >>> codec.by_id(0x010) is cmd
    True
    """

    __slots__ = ("_by_id", "_by_name", "backend", "db", "messages")

    def __init__(self, db: Database, max_delta_counter: int = e2e.DEFAULT_MAX_DELTA_COUNTER,
                 backend: str | None = None) -> None:
        """Compile every message of ``db``; ``max_delta_counter`` is used for all E2E receivers.

        ``backend``: ``"auto"`` | ``"c"`` | ``"python"``, ``None`` = ``ABS_CODEC_BACKEND`` (module docstring).
        """
        self.db = db
        self.backend: str = resolve_backend(backend)
        self.messages: tuple[MessageCodec, ...] = tuple(
            MessageCodec(m, max_delta_counter, self.backend) for m in db.messages
        )
        self._by_name: dict[str, MessageCodec] = {m.name: m for m in self.messages}
        self._by_id: dict[int, MessageCodec] = {m.frame_id: m for m in self.messages}

    @classmethod
    def from_path(cls, path: str | Path | None = None, max_delta_counter: int = e2e.DEFAULT_MAX_DELTA_COUNTER,
                  backend: str | None = None) -> Codec:
        """Load ``path`` (default: the packaged ``abs_piezo.dbc``) with ``strict=True`` and compile it."""
        if path is None:
            from dbc import load_database

            return cls(load_database(), max_delta_counter, backend)
        return cls(cantools.database.load_file(str(path), strict=True), max_delta_counter, backend)

    def message(self, name: str) -> MessageCodec:
        """Codec of message ``name``; ``KeyError`` if unknown."""
        return self._by_name[name]

    def by_id(self, frame_id: int) -> MessageCodec | None:
        """Codec of ``frame_id`` or ``None`` for a foreign ID (hot path: one dict lookup, no allocation)."""
        return self._by_id.get(frame_id)

    def reset_e2e(self) -> None:
        """Reset every sender counter and receiver state (after an ECU or plant restart)."""
        for m in self.messages:
            if m.tx is not None:
                m.tx.reset()
            if m.rx is not None:
                m.rx.reset()
