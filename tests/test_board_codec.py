"""The board codec (dbc/c/abs_codec.c over the generated dbc/c/abs_piezo_tables.c) against the Python codec.

The issue's wrapper contract: encoding on the board must clamp to the DBC range and map NaN to SNA exactly
as the Python codec does (cantools' default C encoder truncates 100.3 V to 100.0 V where dbc.codec gives
100.5 V, sends 400 V unclamped and converts +-inf to an integer, which is undefined behaviour).

Built for the host with gcc at test time, twice: ``abs_codec_real_t`` = double (must give the Python
codec's bytes for every value: NaN, +-inf, out of range, rounding ties, every message of the DBC) and =
float, the board's arithmetic (the same bytes for NaN, infinities, out-of-range and exact-quotient values;
at most one raw LSB elsewhere, the fraction that differs measured and printed).  Decoding: double bits
identical, float within one float rounding of the Python value.  The Cortex-M4F build and MISRA check of
the same files are in tests/test_board.py.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import struct
import subprocess
from array import array
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dbc import gen_c_tables
from dbc.codec import Codec, SignalSpec
from dbc.e2e import p11_protect

ROOT = Path(__file__).resolve().parents[1]
C_DIR = ROOT / "dbc" / "c"
GCC = shutil.which("gcc")
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wconversion", "-Wdouble-promotion", "-pedantic", "-Werror",
          "-ffp-contract=off", f"-I{C_DIR}", "-shared", "-fPIC"]
CODEC = Codec.from_path(backend="python")
NAMES = [m.name for m in CODEC.messages]

needs_gcc = pytest.mark.skipif(GCC is None, reason="gcc not found on PATH; board codec not checked")


def test_tables_in_the_tree_are_current() -> None:
    header, source = gen_c_tables.render(Codec.from_path(backend="python"))
    assert gen_c_tables.HEADER.read_text() == header and gen_c_tables.SOURCE.read_text() == source, (
        "regenerate: python -m dbc.gen_c_tables")
    assert gen_c_tables.main(["--check"]) == 0


class Lib:
    def __init__(self, path: Path, real: type[ctypes.c_double] | type[ctypes.c_float]) -> None:
        self.so = ctypes.CDLL(str(path))
        self.real = real
        self.so.abs_codec_pack.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        self.so.abs_codec_pack_protected.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                                                     ctypes.c_uint8]
        self.so.abs_codec_unpack.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]

    def msg(self, name: str) -> int:
        return ctypes.addressof(ctypes.c_uint8.in_dll(self.so, f"abs_piezo_{name.lower()}"))

    def pack(self, name: str, values: list[float], counter: int | None = None) -> bytes:
        n = len(values)
        v = (self.real * n)(*values)
        buf = (ctypes.c_uint8 * 8)()
        if counter is None:
            self.so.abs_codec_pack(self.msg(name), v, buf)
        else:
            self.so.abs_codec_pack_protected(self.msg(name), v, buf, counter)
        return bytes(buf)[: CODEC.message(name).length]

    def unpack(self, name: str, frame: bytes) -> list[float]:
        m = CODEC.message(name)
        v = (self.real * len(m.signals))()
        buf = (ctypes.c_uint8 * 8)(*frame.ljust(8, b"\0"))
        self.so.abs_codec_unpack(self.msg(name), buf, v)
        return list(v)


def _build(tmp: Path, real_float: bool) -> Lib:
    out = tmp / f"libboardcodec_{'f32' if real_float else 'f64'}.so"
    defs = ["-DABS_CODEC_REAL_FLOAT"] if real_float else []
    subprocess.run([GCC, *CFLAGS, *defs, str(C_DIR / "abs_codec.c"), str(C_DIR / "abs_piezo_tables.c"),
                    str(C_DIR / "abs_e2e.c"), "-o", str(out)], check=True)
    return Lib(out, ctypes.c_float if real_float else ctypes.c_double)


@pytest.fixture(scope="module")
def f64(tmp_path_factory: pytest.TempPathFactory) -> Lib:
    if GCC is None:
        pytest.skip("gcc not found on PATH; board codec not checked")
    return _build(tmp_path_factory.mktemp("codec64"), False)


@pytest.fixture(scope="module")
def f32(tmp_path_factory: pytest.TempPathFactory) -> Lib:
    if GCC is None:
        pytest.skip("gcc not found on PATH; board codec not checked")
    return _build(tmp_path_factory.mktemp("codec32"), True)


def _py_pack(name: str, values: list[float]) -> bytes:
    m = CODEC.message(name)
    v = array("d", values)
    buf = bytearray(8)
    m.pack(v, buf)
    return bytes(buf[: m.length])


def _signal_values(spec: SignalSpec) -> st.SearchStrategy[float]:
    """Values a signal must survive: anything, its limits and beyond, exact rounding ties, NaN, +-inf."""
    lo, hi = spec.minimum, spec.maximum
    raw_lo, raw_hi = spec.raw_limits
    tie = st.integers(min(raw_lo, raw_hi), max(raw_lo, raw_hi)).map(
        lambda k: (k + 0.5) * spec.scale + spec.offset)
    return st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.floats(min_value=lo - abs(spec.scale) * 4, max_value=hi + abs(spec.scale) * 4),
        st.sampled_from([lo, hi, math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf), math.nan,
                         math.inf, -math.inf, -0.0, 0.0, 100.3, 400.0, -400.0]),
        tie,
    )


def _message_values(name: str) -> st.SearchStrategy[list[float]]:
    return st.tuples(*(_signal_values(s) for s in CODEC.message(name).signals)).map(list)


@st.composite
def _any_message(draw: st.DrawFn) -> tuple[str, list[float]]:
    name = draw(st.sampled_from(NAMES))
    return name, draw(_message_values(name))


def test_the_issue_examples(f64: Lib, f32: Lib) -> None:
    """100.3 V -> 100.5 V (round, not truncate), 400 V -> 350 V (clamp), +-inf -> the limits, and a NaN
    measured voltage -> its SNA code -1024; on both builds, as the Python codec."""
    volt = CODEC.message("PIEZO_AmpStatus")
    for x in (100.3, 400.0, math.inf, -math.inf, math.nan):
        values = [0.0] * len(volt.signals)
        values[volt.index("PzMeasVolt_FL")] = x
        want = _py_pack("PIEZO_AmpStatus", values)
        assert f64.pack("PIEZO_AmpStatus", values) == want == f32.pack("PIEZO_AmpStatus", values), x
        decoded = f64.unpack("PIEZO_AmpStatus", want)[volt.index("PzMeasVolt_FL")]
        assert (math.isnan(decoded) if math.isnan(x) else decoded == {100.3: 100.5, 400.0: 350.0,
                                                                      math.inf: 350.0, -math.inf: -350.0}[x])


@given(case=_any_message())
@settings(max_examples=300, deadline=None)
def test_double_build_packs_like_the_python_codec(f64: Lib, case: tuple[str, list[float]]) -> None:
    name, values = case
    assert f64.pack(name, values) == _py_pack(name, values)


@given(case=_any_message(), counter=st.integers(0, 14))
@settings(max_examples=200, deadline=None)
def test_double_build_pack_protected_like_the_python_codec(f64: Lib, case: tuple[str, list[float]],
                                                            counter: int) -> None:
    name, values = case
    m = CODEC.message(name)
    if m.e2e_data_id is None:
        return
    m.tx.counter = counter  # type: ignore[union-attr]
    buf = bytearray(8)
    assert m.pack_protected(array("d", values), buf) == counter  # type: ignore[misc]
    assert f64.pack(name, values, counter) == bytes(buf[: m.length])


def _bits(x: float) -> bytes:
    return b"nan" if math.isnan(x) else struct.pack("<d", x)


@given(name=st.sampled_from(NAMES), frame=st.binary(min_size=8, max_size=8))
@settings(max_examples=400, deadline=None)
def test_unpack_like_the_python_codec(f64: Lib, f32: Lib, name: str, frame: bytes) -> None:
    m = CODEC.message(name)
    buf = bytearray(frame[: m.length])
    if m.e2e_data_id is not None:
        # the Python codec decodes only frames its E2E check accepts: protect the random payload, and
        # start a fresh receiver (its first good frame is INITIAL, accepted)
        p11_protect(buf, m.length, m.e2e_data_id, int(buf[1] & 0xF) % 15)
        m.rx.reset()  # type: ignore[union-attr]
    data = bytes(buf)
    assert m.unpack(data, m.length, m.values) in (0x00, 0x04)
    ref = list(m.values)
    got64 = f64.unpack(name, data)
    assert [_bits(x) for x in got64] == [_bits(x) for x in ref]
    for g, r in zip(f32.unpack(name, data), ref, strict=True):
        if math.isnan(r):
            assert math.isnan(g)
        else:
            want = struct.unpack("<f", struct.pack("<f", r))[0]
            assert g == want or abs(g - want) <= abs(want) * 2.0**-23, (g, r)


def test_float_build_within_one_lsb(f32: Lib) -> None:
    """The board's float arithmetic: identical codes for NaN, +-inf, out of range and exact ties; elsewhere
    at most one raw LSB, on a measured fraction of random values (printed)."""
    import random

    rng = random.Random(12)
    differing = total = 0
    for name in NAMES:
        m = CODEC.message(name)
        for _ in range(300):
            values = []
            for s in m.signals:
                lo, hi = s.minimum, s.maximum
                r = rng.random()
                x = (rng.choice([math.nan, math.inf, -math.inf, lo - 1.0, hi + 1.0]) if r < 0.2 else
                     rng.uniform(lo, hi))
                values.append(struct.unpack("<f", struct.pack("<f", x))[0])  # what a float board holds
            want, got = _py_pack(name, values), f32.pack(name, values)
            u_want, u_got = int.from_bytes(want, "little"), int.from_bytes(got, "little")
            for spec in m.signals:
                a = (u_want >> spec.start) & spec.mask
                b = (u_got >> spec.start) & spec.mask
                total += 1
                x = values[spec.index]
                if not (lo_ok := spec.minimum <= x <= spec.maximum):
                    assert a == b, (name, spec.name, x)  # NaN, infinities, out of range: exact
                    continue
                if a != b:
                    differing += 1
                    assert lo_ok and (abs(a - b) == 1 or abs(a - b) == spec.mask), (name, spec.name, x, a, b)
    print(f"float build: {differing} of {total} signal codes differ by one LSB from the double codec")
    assert total > 10_000 and differing < total // 100
