"""The compiled codec backend (dbc/_ccodec.c) is bit-identical to the generated Python one.

tests/test_codec.py shows each backend equals cantools on in-range values; this module shows the two
backends agree bit for bit on every valid call, including the inputs cantools refuses (NaN, inf, out of
range, half-way values, garbage frames, wrong DLCs, data shorter or longer than the DLC; misuse such as
a too-short output buffer raises on both, with different exception types), and that the C receiver and
sender behave exactly like :class:`dbc.e2e.P11Receiver` / :class:`dbc.e2e.P11Sender`. It also holds the
static no-allocation scan of the C hot path and the check that the extension really gets built (from the
sources in the tree) where a compiler is.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import struct
import subprocess
import sys
import sysconfig
from array import array
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dbc import codec as codec_mod
from dbc import e2e, load_database
from dbc.codec import Codec, MessageCodec
from dbc.e2e import E2EStatus

DB = load_database()
HAVE_C = codec_mod.c_backend_available()
needs_c = pytest.mark.skipif(not HAVE_C, reason=codec_mod.BACKEND_REASON)
SETTINGS = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
NAMES = [m.name for m in DB.messages]
PROTECTED = [m.name for m in Codec(DB, backend="python").messages if m.rx is not None]
C_SOURCE = Path(codec_mod.__file__).with_name("_ccodec.c")


def _pair() -> tuple[Codec, Codec]:
    return Codec(DB, backend="python"), Codec(DB, backend="c")


def _bits(values: array) -> bytes:
    """Exact bit pattern of a float array (NaN == NaN, -0.0 != 0.0)."""
    return struct.pack(f"<{len(values)}d", *values)


def _rx_state(mc: MessageCodec) -> tuple[int, int, int] | None:
    return None if mc.rx is None else (mc.rx.counter, mc.rx.status, mc.rx.lost)


def _signal_values(mc: MessageCodec) -> st.SearchStrategy[list[float]]:
    """Per signal: in-range values, exact half-way raw codes, limits, and what cantools would refuse."""
    parts = []
    for s in mc.signals:
        raw = st.integers(-(1 << s.length), 1 << s.length)
        parts.append(st.one_of(
            st.floats(s.minimum, s.maximum),
            raw.map(lambda r, s=s: (r + 0.5) * s.scale + s.offset),  # ties: round half even
            raw.map(lambda r, s=s: r * s.scale + s.offset),
            st.sampled_from([s.minimum, s.maximum, -0.0, 0.0, math.nan, math.inf, -math.inf, 1e308, -1e308,
                             5e-324]),
            st.floats(allow_nan=True, allow_infinity=True),
        ))
    return st.tuples(*parts).map(list)


@needs_c
@pytest.mark.parametrize("name", NAMES)
def test_pack_is_bit_identical(name: str) -> None:
    py, c = (x.message(name) for x in _pair())

    @SETTINGS
    @given(_signal_values(py))
    def check(vals: list[float]) -> None:
        values = array("d", vals)
        b_py, b_c = bytearray(py.length), bytearray(c.length)
        py.pack(values, b_py)
        c.pack(values, b_c)
        assert b_py == b_c
        if py.pack_protected is not None and c.pack_protected is not None:
            assert py.pack_protected(values, b_py) == c.pack_protected(values, b_c)
            assert b_py == b_c
            assert py.tx is not None and c.tx is not None and py.tx.counter == c.tx.counter

    check()


def _frames(length: int) -> st.SearchStrategy[tuple[bytes, int]]:
    """(data, dlc): right-length frames, wrong DLCs, and data shorter or longer than the DLC."""
    return st.tuples(st.binary(min_size=0, max_size=8),
                     st.one_of(st.just(length), st.integers(0, 8), st.integers(-3, 70)))


@needs_c
@pytest.mark.parametrize("name", NAMES)
def test_unpack_of_arbitrary_frames_is_bit_identical(name: str) -> None:
    py, c = (x.message(name) for x in _pair())
    assert py.e2e_data_id == c.e2e_data_id
    buffer_types = st.sampled_from([bytes, bytearray, memoryview])

    @SETTINGS
    @given(st.lists(_frames(py.length), min_size=1, max_size=20), buffer_types)
    def check(frames: list[tuple[bytes, int]], kind: type) -> None:
        out_py = array("d", [7.0] * len(py.signals))
        out_c = array("d", out_py)
        for data, dlc in frames:
            assert py.unpack(kind(data), dlc, out_py) == c.unpack(kind(data), dlc, out_c)
            assert _bits(out_py) == _bits(out_c)
            assert py.sna == c.sna
            assert _rx_state(py) == _rx_state(c)

    check()


@needs_c
@pytest.mark.parametrize("name", PROTECTED)
def test_unpack_of_valid_and_corrupted_streams_is_bit_identical(name: str) -> None:
    """Mostly well-formed protected frames (so the accepted paths and SNA codes are covered), some mutated."""
    py, c = (x.message(name) for x in _pair())
    src = Codec(DB, backend="python").message(name)

    @SETTINGS
    @given(st.lists(st.tuples(_signal_values(py), st.integers(0, 3), st.integers(0, 63), st.booleans()),
                    min_size=1, max_size=30))
    def check(steps: list[tuple[list[float], int, int, bool]]) -> None:
        out_py = array("d", [7.0] * len(py.signals))
        out_c = array("d", out_py)
        buf = bytearray(src.length)
        for vals, skip, flip_bit, corrupt in steps:
            for _ in range(skip + 1):  # skip > 0 drops frames: OK_SOME_LOST / WRONG_SEQUENCE
                src.pack_protected(array("d", vals), buf)
            frame = bytearray(buf)
            if corrupt:
                bit = flip_bit % (8 * len(frame))
                frame[bit // 8] ^= 1 << (bit % 8)
            assert py.unpack(frame, len(frame), out_py) == c.unpack(frame, len(frame), out_c)
            assert _bits(out_py) == _bits(out_c)
            assert py.sna == c.sna
            assert _rx_state(py) == _rx_state(c)

    check()


_RX_OPS = st.lists(st.one_of(
    st.tuples(st.just("check_sequence"), st.integers(0, 15)),
    st.tuples(st.just("reject"), st.sampled_from([int(s) for s in E2EStatus])),
    st.tuples(st.just("reset"), st.none()),
    st.tuples(st.just("no_new_data"), st.none()),
    st.tuples(st.just("check"), st.integers(0, 40)),
), min_size=1, max_size=60)


@needs_c
@pytest.mark.parametrize("max_delta", [1, 2, 7, 14])
def test_receiver_equals_p11receiver(max_delta: int) -> None:
    from dbc import _ccodec

    tx = e2e.P11Sender(0x123, 8)
    frames = []
    for k in range(30):
        f = bytearray(8)
        f[2:] = bytes([k, 2 * k, 3, 4, 5, 6])
        tx.protect(f)
        frames.append(bytes(f))
    frames += [frames[3][:7], bytes(8), b"\xff" * 8, bytes([frames[4][0] ^ 1]) + frames[4][1:]]

    @SETTINGS
    @given(_RX_OPS)
    def check(ops: list[tuple[str, int | None]]) -> None:
        ref = e2e.P11Receiver(0x123, 8, max_delta)
        cr = _ccodec.Receiver(0x123, 8, max_delta)
        for op, arg in ops:
            if op == "check":
                assert arg is not None
                f = frames[arg % len(frames)]
                got = (ref.check(f, len(f)), cr.check(f, len(f)))
            elif arg is None:
                got = (getattr(ref, op)(), getattr(cr, op)())
            else:
                got = (getattr(ref, op)(arg), getattr(cr, op)(arg))
            assert got[0] == got[1]
            assert (ref.counter, ref.status, ref.lost) == (cr.counter, cr.status, cr.lost)
        assert (cr.data_id, cr.length, cr.max_delta_counter) == (0x123, 8, max_delta)

    check()


@needs_c
def test_sender_equals_p11sender() -> None:
    from dbc import _ccodec

    ref, cs = e2e.P11Sender(0x2A5, 6), _ccodec.Sender(0x2A5, 6)
    for k in range(40):
        a, b = bytearray([0, 0, k, 1, 2, 3]), bytearray([0, 0, k, 1, 2, 3])
        assert ref.protect(a) == cs.protect(b) == k % 15
        assert a == b and ref.counter == cs.counter
    cs.reset()
    assert cs.counter == 0 and (cs.data_id, cs.length) == (0x2A5, 6)


@needs_c
@pytest.mark.parametrize(("args", "error"), [
    ((0x1000, 8), "12 bit"), ((-1, 8), "12 bit"), ((0x100, 1), "classic CAN"), ((0x100, 9), "classic CAN"),
])
def test_c_state_objects_refuse_bad_configuration(args: tuple[int, int], error: str) -> None:
    from dbc import _ccodec

    with pytest.raises(ValueError, match=error):
        _ccodec.Receiver(*args)
    with pytest.raises(ValueError, match=error):
        _ccodec.Sender(*args)
    with pytest.raises(ValueError, match="MaxDeltaCounter"):
        _ccodec.Receiver(0x100, 8, 15)


@needs_c
def test_c_engine_refuses_misuse_with_clear_errors() -> None:
    mc = Codec(DB, backend="c").message("ABS_PiezoCmd")
    buf = bytearray(mc.length)
    with pytest.raises(TypeError, match="bytes-like"):
        mc.pack([0.0] * len(mc.signals), buf)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"array\('d'\)"):
        mc.pack(array("f", mc.values), buf)
    with pytest.raises(TypeError, match=r"array\('d'\)"):
        mc.pack(array("d", mc.values[:-1]), buf)
    with pytest.raises(ValueError, match="shorter than the message"):
        mc.pack(mc.values, bytearray(mc.length - 1))
    with pytest.raises(BufferError):
        mc.pack(mc.values, bytes(mc.length))  # read-only output buffer
    with pytest.raises(TypeError, match="3 arguments"):
        mc.unpack(buf, mc.length)  # type: ignore[call-arg]
    with pytest.raises(TypeError):
        mc.unpack(None, mc.length, mc.values)  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        mc.unpack(buf, "8", mc.values)  # type: ignore[arg-type]
    diag = Codec(DB, backend="c").message("ABS_Diag")
    assert diag.pack_protected is None and diag.rx is None
    # a bad values argument is refused before the receiver sees the frame: no counter is consumed
    tx = Codec(DB, backend="c").message("ABS_PiezoCmd")
    assert tx.pack_protected is not None and mc.rx is not None
    tx.pack_protected(tx.values, tx.buf)
    before = (mc.rx.counter, mc.rx.status, mc.rx.lost)
    with pytest.raises(TypeError):
        mc.unpack(tx.buf, mc.length, [0.0] * len(mc.signals))  # type: ignore[arg-type]
    assert (mc.rx.counter, mc.rx.status, mc.rx.lost) == before
    assert mc.unpack(tx.buf, mc.length, mc.values) == E2EStatus.INITIAL


@needs_c
def test_backend_selection(monkeypatch: pytest.MonkeyPatch) -> None:
    assert codec_mod.resolve_backend("python") == "python"
    assert codec_mod.resolve_backend("auto") == "c"
    monkeypatch.setenv(codec_mod.BACKEND_ENV, "python")
    assert Codec(DB).backend == "python"
    assert all(m.backend == "python" and isinstance(m.rx, e2e.P11Receiver | None) for m in Codec(DB).messages)
    monkeypatch.setenv(codec_mod.BACKEND_ENV, "C")
    assert Codec(DB).backend == "c"
    monkeypatch.setenv(codec_mod.BACKEND_ENV, "fortran")
    with pytest.raises(ValueError, match="auto, c, python"):
        Codec(DB)
    backend, reason = codec_mod._default_backend()  # what BACKEND / BACKEND_REASON say at import
    assert backend == "unavailable" and "raises" in reason and "fortran" in reason
    assert "backend='c'" in repr(Codec(DB, backend="c").message("ABS_PiezoCmd"))


_WIDE_DBC = """VERSION ""
NS_ :
BS_:
BU_: A B
BO_ 100 Wide: 8 A
 SG_ W32 : 0|32@1+ (1,0) [0|1e30] "" B
 SG_ WS32 : 32|32@1- (1,0) [-1e30|1e30] "" B
BO_ 101 Big: 8 A
 SG_ U64 : 0|64@1+ (1,0) [0|18446744073709551615] "" B
BO_ 102 Neg: 2 A
 SG_ N16 : 0|16@1- (-0.5,0) [-16384|16383.5] "" B
"""


@needs_c
def test_limits_wider_than_the_raw_range_and_negative_scale_are_bit_identical() -> None:
    """DBC limits beyond what the bits hold wrap like Python's ``int & mask``, in C too (no UB)."""
    import cantools

    db = cantools.database.load_string(_WIDE_DBC, database_format="dbc", strict=True)
    py, c = Codec(db, backend="python"), Codec(db, backend="c")
    edges = st.sampled_from([2.0**63, 2.0**64, -2.0**63])
    wide = st.one_of(st.floats(-1e30, 1e30), st.floats(0, 2.0**64), edges)

    @SETTINGS
    @given(st.sampled_from([m.name for m in db.messages]), st.lists(wide, min_size=2, max_size=2))
    def check(name: str, vals: list[float]) -> None:
        mp, mc = py.message(name), c.message(name)
        values = array("d", vals[:len(mp.signals)])
        bp, bc = bytearray(mp.length), bytearray(mc.length)
        mp.pack(values, bp)
        mc.pack(values, bc)
        assert bp == bc
        op, oc = array("d", values), array("d", values)
        assert mp.unpack(bp, mp.length, op) == mc.unpack(bc, mc.length, oc)
        assert _bits(op) == _bits(oc)

    check()


@needs_c
def test_rounding_does_not_depend_on_the_fpu_rounding_mode() -> None:
    """Python's round() ignores fesetround(); the C backend must too (it does not use rint)."""
    import ctypes
    import ctypes.util
    import platform

    if platform.machine() not in ("x86_64", "AMD64") or ctypes.util.find_library("m") is None:
        pytest.skip("FE_UPWARD value known for x86-64 glibc only")
    libm = ctypes.CDLL(ctypes.util.find_library("m"))
    fe_upward = 0x800
    py, c = (x.message("SIM_Control") for x in _pair())
    values = array("d", py.values)
    values[0] = 1.2
    bp, bc = bytearray(py.length), bytearray(c.length)
    old = libm.fegetround()
    assert libm.fesetround(fe_upward) == 0
    try:
        py.pack(values, bp)
        c.pack(values, bc)
    finally:
        libm.fesetround(old)
    assert bp == bc


@needs_c
def test_uninitialised_or_failed_objects_raise_instead_of_crashing() -> None:
    from dbc import _ccodec

    with pytest.raises(RuntimeError, match="not initialised"):
        _ccodec.Sender.__new__(_ccodec.Sender).protect(bytearray(8))
    engine = _ccodec.Engine.__new__(_ccodec.Engine)
    for call in (lambda: engine.pack(array("d"), bytearray(8)),
                 lambda: engine.unpack(bytes(8), 8, array("d")),
                 lambda: engine.pack_protected(array("d"), bytearray(8))):
        with pytest.raises(RuntimeError, match="not initialised"):
            call()
    mc = Codec(DB, backend="python").message("ABS_PiezoCmd")
    rows = tuple(s.c_layout() for s in mc.signals)
    sna = array("b", bytes(len(rows)))
    bad_rows = [(*rows[:-1], (2 ** 32 - 1, *rows[-1][1:])),  # start bit far outside the frame
                (*rows[:-1], list(rows[-1])),  # not a tuple
                (*rows[:-1], (0, 65, *rows[-1][2:]))]  # 65-bit signal
    for bad in bad_rows:
        failed = _ccodec.Engine.__new__(_ccodec.Engine)
        with pytest.raises((ValueError, TypeError)):
            failed.__init__(mc.length, bad, sna)
        with pytest.raises(RuntimeError, match="not initialised"):
            failed.pack(array("d", mc.values), bytearray(8))
    sna.append(0)  # no buffer export was left behind by the failed constructors
    with pytest.raises(ValueError, match="length differs"):
        _ccodec.Engine(mc.length, rows, sna, _ccodec.Receiver(0x10, 4), _ccodec.Sender(0x10, 4))
    ok = _ccodec.Engine(mc.length, rows, sna)
    with pytest.raises(RuntimeError, match="already initialised"):
        ok.__init__(mc.length, rows, sna)


@needs_c
@pytest.mark.parametrize("backend", ["python", "c"])
def test_a_frame_that_could_not_be_written_consumes_no_counter(backend: str) -> None:
    mc = Codec(DB, backend=backend).message("ABS_PiezoCmd")
    assert mc.tx is not None and mc.pack_protected is not None
    with pytest.raises((ValueError, struct.error)):
        mc.pack_protected(mc.values, bytearray(mc.length - 1))
    assert mc.tx.counter == 0
    assert mc.pack_protected(mc.values, mc.buf) == 0


@needs_c
def test_receiver_argument_contract() -> None:
    from dbc import _ccodec

    cr, ref = _ccodec.Receiver(0x123, 8), e2e.P11Receiver(0x123, 8)
    assert cr.check_sequence(300) == ref.check_sequence(300) == E2EStatus.INVALID_COUNTER
    with pytest.raises(ValueError, match="not negative"):
        cr.check_sequence(-1)
    with pytest.raises(ValueError, match="one byte"):
        cr.reject(2**32)
    assert cr.check(bytes(8), 2**70) == ref.check(bytes(8), 2**70) == E2EStatus.WRONG_DLC
    mc = Codec(DB, backend="c").message("ABS_PiezoCmd")
    assert mc.unpack(bytes(8), 2**70, mc.values) == E2EStatus.WRONG_DLC


# -- allocation-free proof of the C hot path --------------------------------------------------------

#: Functions reachable from Engine.pack / pack_protected / unpack, and the calls they may make. None of
#: these allocate: the buffer protocol of array/bytearray/bytes only counts exports, PyLong_FromLong of the
#: status (<= 0x40) and counter (<= 14) returns a cached small int. PyErr_SetString only runs on misuse
#: (wrong argument types), where raising is the documented behaviour.
C_HOT_FUNCTIONS = ("engine_pack", "engine_pack_protected", "engine_unpack", "encode_signal", "encode_signals",
                   "round_half_even", "integral_bits", "store_frame", "read_frame", "values_buffer",
                   "frame_buffer", "frame_length", "not_initialised")
C_ALLOWED_CALLS = {
    "PyObject_GetBuffer", "PyBuffer_Release", "PyLong_FromLong", "PyLong_AsSsize_t", "PyErr_Occurred",
    "PyErr_SetString", "PyBytes_CheckExact", "PyBytes_AS_STRING", "PyBytes_GET_SIZE",
    "PyByteArray_CheckExact", "PyByteArray_AS_STRING", "PyByteArray_GET_SIZE", "Py_RETURN_NONE",
    "PyErr_ExceptionMatches", "PyErr_Clear", "memcpy", "memset", "round", "fabs", "fmod", "sizeof",
    "abs_e2e_p11_check", "abs_e2e_p11_protect", "abs_e2e_next_counter", "abs_e2e_accepted",
    *C_HOT_FUNCTIONS,
}
_C_KEYWORDS = {"if", "for", "while", "return", "switch"}


def _c_function_bodies(source: str) -> dict[str, str]:
    """Body text of every top-level function definition in ``source`` (brace matching, no preprocessor)."""
    bodies: dict[str, str] = {}
    for m in re.finditer(r"^[A-Za-z_][\w \*]*?\b(\w+)\s*\([^;{]*?\)\s*\{", source, re.MULTILINE | re.DOTALL):
        depth, i = 1, m.end()
        while depth:
            depth += {"{": 1, "}": -1}.get(source[i], 0)
            i += 1
        bodies[m.group(1)] = source[m.end():i - 1]
    return bodies


def _c_calls(body: str) -> set[str]:
    body = re.sub(r"/\*.*?\*/", "", body, flags=re.DOTALL)
    body = re.sub(r'"(?:\\.|[^"\\])*"', '""', body)
    return {name for name in re.findall(r"\b([A-Za-z_]\w*)\s*\(", body)} - _C_KEYWORDS


def test_c_static_scan_detects_allocations() -> None:
    probe = "static PyObject *f(void)\n{\n    return PyFloat_FromDouble(1.0) + PyList_New(0);\n}\n"
    assert _c_calls(_c_function_bodies(probe)["f"]) - C_ALLOWED_CALLS == {"PyFloat_FromDouble", "PyList_New"}


def test_c_hot_path_calls_no_allocating_api() -> None:
    bodies = _c_function_bodies(C_SOURCE.read_text())
    assert set(C_HOT_FUNCTIONS) <= set(bodies), sorted(set(C_HOT_FUNCTIONS) - set(bodies))
    bad = {f: sorted(_c_calls(bodies[f]) - C_ALLOWED_CALLS) for f in C_HOT_FUNCTIONS}
    assert {f: calls for f, calls in bad.items() if calls} == {}


@needs_c
def test_c_hot_path_is_what_the_codec_binds() -> None:
    mc = Codec(DB, backend="c").message("ABS_PiezoCmd")
    for fn, c_name in ((mc.pack, "pack"), (mc.unpack, "unpack"), (mc.pack_protected, "pack_protected")):
        assert type(fn).__name__ == "builtin_function_or_method" and fn.__name__ == c_name
    assert re.search(r'\{"unpack", \(PyCFunction\)\(void \(\*\)\(void\)\)engine_unpack', C_SOURCE.read_text())


# -- build ---------------------------------------------------------------------------------------------


def test_extension_is_built_where_a_compiler_and_headers_exist() -> None:
    """``pip install -e .`` must build dbc._ccodec on a machine with gcc and Python.h (as CI has), from the
    sources in this tree (a quietly failed rebuild would leave an old one: it must not count as built)."""
    headers = Path(sysconfig.get_paths()["include"], "Python.h")
    if shutil.which("gcc") is None or not headers.exists():
        pytest.skip("no gcc or no Python headers: the pure-Python backend is expected here")
    assert codec_mod.c_backend_available(), codec_mod.BACKEND_REASON
    from dbc import _ccodec

    assert codec_mod.c_sources_hash(C_SOURCE.parent) == _ccodec.SOURCE_HASH


@needs_c
def test_a_stale_build_is_refused_with_the_reason(tmp_path: Path) -> None:
    """The built extension next to C sources it was not built from: the codec falls back and says why."""
    from dbc import _ccodec

    pkg = tmp_path / "dbc"
    shutil.copytree(C_SOURCE.parent, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    assert Path(_ccodec.__file__).name in {p.name for p in pkg.iterdir()}
    with (pkg / "_ccodec.c").open("a") as fh:
        fh.write("/* an edit that was never compiled */\n")
    probe = (f"import dbc, dbc.codec as c; assert dbc.__file__.startswith({str(pkg)!r}); "
             "print(c.BACKEND); print(c.BACKEND_REASON)")
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "ABS_CODEC_BACKEND": "auto"}
    run = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    backend, reason = run.stdout.strip().splitlines()
    assert backend == "python" and "stale" in reason and "pip install -e ." in reason
    env["ABS_CODEC_BACKEND"] = "c"
    forced = subprocess.run([sys.executable, "-c", "import dbc.codec as c; c.Codec.from_path()"],
                            cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert forced.returncode != 0 and "RuntimeError" in forced.stderr and "stale" in forced.stderr


def _sanitizer_runtime(name: str) -> str | None:
    out = subprocess.run(["gcc", f"-print-file-name={name}"], capture_output=True, text=True).stdout.strip()
    return out if out and Path(out).is_absolute() and Path(out).exists() else None


@needs_c
@pytest.mark.slow
def test_c_backend_is_clean_under_asan_and_ubsan(tmp_path: Path) -> None:
    """Rebuild dbc._ccodec with AddressSanitizer + UndefinedBehaviorSanitizer and rerun the codec tests on it.

    UB aborts (``-fno-sanitize-recover``), so any out-of-bounds access, bad shift or overflowing conversion
    that the property tests provoke fails this test, not only wrong bytes.
    """
    asan, ubsan = _sanitizer_runtime("libasan.so"), _sanitizer_runtime("libubsan.so")
    if shutil.which("gcc") is None or asan is None or ubsan is None:
        pytest.skip("gcc with libasan and libubsan is needed")
    repo = Path(__file__).resolve().parents[1]
    pkg = tmp_path / "dbc"
    shutil.copytree(repo / "dbc", pkg, ignore=shutil.ignore_patterns("*.so", "__pycache__"))
    suffix = sysconfig.get_config_var("EXT_SUFFIX")
    cmd = ["gcc", "-shared", "-fPIC", "-O1", "-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined",
           "-fno-sanitize-recover=undefined", "-ffp-contract=off", "-I", str(pkg),
           f'-DABS_CCODEC_SOURCE_HASH="{codec_mod.c_sources_hash(pkg)}"',
           "-I", sysconfig.get_paths()["include"], str(pkg / "_ccodec.c"), str(pkg / "c" / "abs_e2e.c"),
           "-o", str(pkg / f"_ccodec{suffix}")]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    env = {**os.environ, "LD_PRELOAD": f"{asan}:{ubsan}", "ASAN_OPTIONS": "detect_leaks=0:abort_on_error=1",
           "PYTHONPATH": str(tmp_path), "ABS_CODEC_BACKEND": "c"}
    where = subprocess.run([sys.executable, "-c", "import dbc._ccodec as m; print(m.__file__)"], cwd=tmp_path,
                           env=env, capture_output=True, text=True, timeout=120)
    assert where.returncode == 0 and where.stdout.strip().startswith(str(pkg)), where.stderr[-2000:]
    tests = [str(repo / "tests" / "test_codec_backends.py"), str(repo / "tests" / "test_codec.py")]
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-x", *tests,
                          "-k", "not asan and not stale"], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=900)
    assert run.returncode == 0, (run.stdout[-3000:], run.stderr[-3000:])  # a sanitizer report aborts
    summary = run.stdout.strip().splitlines()[-1]
    assert re.search(r"\b\d{2,} passed\b", summary) and " failed" not in summary, summary
