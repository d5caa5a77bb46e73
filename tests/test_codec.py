"""dbc.codec equals cantools, clamps as documented, and allocates nothing on the hot path."""

from __future__ import annotations

import ast
import gc
import inspect
import math
import textwrap
import tracemalloc
from array import array
from collections.abc import Callable

import crccheck.crc
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dbc import codec as codec_mod
from dbc import e2e, load_database
from dbc.codec import Codec, MessageCodec, SignalSpec
from dbc.e2e import E2EStatus

DB = load_database()
# Every behavioural test runs on both backends; tests/test_codec_backends.py shows they are bit-identical.
_BUILT = ("python", "c") if codec_mod.c_backend_available() else ("python",)
CODECS = {b: Codec(DB, backend=b) for b in _BUILT}
BACKENDS = [pytest.param(b) for b in ("python", "c") if b in CODECS] + (
    [] if "c" in CODECS else [pytest.param("c", marks=pytest.mark.skip(reason=codec_mod.BACKEND_REASON))])
CODEC = CODECS["python"]  # the generated source (static scan) is the same on both backends
NAMES = [m.name for m in CODEC.messages]
SETTINGS = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _raw_range(spec: SignalSpec) -> tuple[int, int]:
    """Raw codes whose physical value lies in [minimum, maximum] (the valid, non-SNA codes)."""
    lo = math.ceil((spec.minimum - spec.offset) / spec.scale - 1e-9)
    hi = math.floor((spec.maximum - spec.offset) / spec.scale + 1e-9)
    return lo, hi


def _raws(mc: MessageCodec) -> st.SearchStrategy[list[int]]:
    parts = []
    for spec in mc.signals:
        lo, hi = _raw_range(spec)
        s = st.integers(lo, hi)
        if spec.sna_raw is not None:
            s = st.one_of(s, st.just(spec.sna_raw))
        parts.append(s)
    return st.tuples(*parts).map(list)


def _phys(mc: MessageCodec, raws: list[int]) -> array:
    pairs = zip(mc.signals, raws, strict=True)
    return array("d", [math.nan if r == s.sna_raw else s.raw_to_phys(r) for s, r in pairs])


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("backend", BACKENDS)
def test_pack_unpack_equals_cantools(name: str, backend: str) -> None:
    mc = CODECS[backend].message(name)
    msg = DB.get_message_by_name(name)

    @SETTINGS
    @given(_raws(mc))
    def check(raws: list[int]) -> None:
        if mc.e2e_data_id is not None:
            raws[2] = mc.e2e_data_id >> 8  # a foreign nibble is a WRONG_CRC case, tested in test_e2e
        values = _phys(mc, raws)
        buf = bytearray(mc.length)
        mc.pack(values, buf)
        ref = msg.encode(dict(zip(mc.signal_names, raws, strict=True)), scaling=False, strict=True)
        assert bytes(buf) == ref
        decoded_raw = msg.decode(ref, scaling=False, decode_choices=False)
        assert [decoded_raw[n] for n in mc.signal_names] == raws
        if mc.rx is not None:
            mc.rx.reset()  # the random CRC is checked below against the oracle, not here
            frame = bytearray(ref)
            frame[0] = crccheck.crc.Crc8GsmA.calc(bytes([mc.e2e_data_id & 0xFF, 0]) + frame[1:])
            ref = bytes(frame)
            raws[0] = frame[0]
        out = array("d", bytes(8 * len(raws)))
        assert mc.unpack(ref, mc.length, out) in (E2EStatus.OK, E2EStatus.INITIAL)
        phys = msg.decode(ref, decode_choices=False)
        for i, spec in enumerate(mc.signals):
            if raws[i] == spec.sna_raw:
                assert math.isnan(out[i]) and mc.is_sna(i)
            else:
                assert abs(out[i] - phys[spec.name]) <= spec.scale / 2
                assert not mc.is_sna(i)

    check()


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("backend", BACKENDS)
def test_physical_rounding_equals_cantools(name: str, backend: str) -> None:
    mc = CODECS[backend].message(name)
    msg = DB.get_message_by_name(name)
    strategies = [st.floats(s.minimum, s.maximum, allow_nan=False) for s in mc.signals]

    @SETTINGS
    @given(st.tuples(*strategies))
    def check(phys: tuple[float, ...]) -> None:
        buf = bytearray(mc.length)
        mc.pack(array("d", phys), buf)
        assert bytes(buf) == msg.encode(dict(zip(mc.signal_names, phys, strict=True)), strict=True)

    check()


@pytest.mark.parametrize("name", [m.name for m in CODEC.messages if m.rx is not None])
@pytest.mark.parametrize("backend", BACKENDS)
def test_pack_protected_matches_oracle_and_round_trips(name: str, backend: str) -> None:
    mc = CODECS[backend].message(name)
    msg = DB.get_message_by_name(name)
    tx = e2e.P11Sender(mc.e2e_data_id, mc.length)
    rx = e2e.P11Receiver(mc.e2e_data_id, mc.length)
    mc.tx.reset()
    mc.rx.reset()
    values = array("d", mc.values)
    for k in range(20):
        buf = bytearray(mc.length)
        assert mc.pack_protected(values, buf) == k % 15
        crc_input = bytes([mc.e2e_data_id & 0xFF, 0x00]) + bytes(buf[1:])
        assert buf[0] == crccheck.crc.Crc8GsmA.calc(crc_input)
        other = bytearray(buf)  # the e2e module's generic path yields the same frame
        other[0] = 0
        tx.protect(other)
        assert other == buf
        assert rx.check(buf, mc.length) == mc.unpack(buf, mc.length, mc.values)
        decoded = msg.decode(bytes(buf), decode_choices=False)
        assert decoded[f"{name}_CNT"] == k % 15 and decoded[f"{name}_DataIDNib"] == mc.e2e_data_id >> 8


@pytest.mark.parametrize("backend", BACKENDS)
def test_clamping_and_nan(backend: str) -> None:
    cmd = CODECS[backend].message("ABS_PiezoCmd")
    v = array("d", cmd.values)
    fl, fr, rl, rr = (cmd.index(f"PzCmdVolt_{w}") for w in ("FL", "FR", "RL", "RR"))
    v[fl], v[fr], v[rl], v[rr] = 1e9, -400.0, math.nan, math.inf
    cmd.pack(v, cmd.buf)
    raw = DB.get_message_by_name("ABS_PiezoCmd").decode(bytes(cmd.buf), decode_choices=False)
    assert raw["PzCmdVolt_FL"] == 350 and raw["PzCmdVolt_FR"] == -350
    assert raw["PzCmdVolt_RL"] == 0  # no SNA on a command: NaN -> GenSigStartValue (0 V, safe)
    assert raw["PzCmdVolt_RR"] == 350
    wss = CODECS[backend].message("WSS_WhlSpdFront")
    w = array("d", wss.values)
    w[wss.index("WhlSpd_FL")] = math.nan
    w[wss.index("WhlSpd_FR")] = -3.0
    wss.pack(w, wss.buf)
    raw = DB.get_message_by_name("WSS_WhlSpdFront").decode(bytes(wss.buf), decode_choices=False,
                                                           scaling=False)
    assert raw["WhlSpd_FL"] == 0xFFFF and raw["WhlSpd_FR"] == 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_no_partial_update_on_error(backend: str) -> None:
    mc = CODECS[backend].message("PIEZO_BrakePressure")
    mc.rx.reset()
    src = array("d", mc.values)
    src[mc.index("BrkPrs_FL")] = 100.0
    buf = bytearray(mc.length)
    cnt = mc.pack_protected(src, buf)
    out = array("d", [7.0] * len(src))
    bad = bytearray(buf)
    bad[4] ^= 1
    assert mc.unpack(bad, mc.length, out) == E2EStatus.WRONG_CRC
    assert mc.unpack(buf, mc.length - 1, out) == E2EStatus.WRONG_DLC
    assert list(out) == [7.0] * len(src)
    assert mc.unpack(buf, mc.length, out) == E2EStatus.INITIAL
    assert out[mc.index("BrkPrs_FL")] == pytest.approx(100.0)
    out2 = array("d", [7.0] * len(src))
    assert mc.unpack(buf, mc.length, out2) == E2EStatus.REPEATED  # stale data is not delivered
    assert list(out2) == [7.0] * len(src)
    assert mc.rx_counter == cnt


@pytest.mark.parametrize("backend", BACKENDS)
def test_codec_lookup(backend: str) -> None:
    assert CODECS[backend].by_id(0x010) is CODECS[backend].message("ABS_PiezoCmd")
    assert CODECS[backend].by_id(0x7FF) is None
    assert Codec.from_path().message("ABS_Diag").pack_protected is None
    diag = CODECS[backend].message("ABS_Diag")
    assert diag.unpack(bytes(8), 7, diag.values) == E2EStatus.WRONG_DLC
    assert CODECS[backend].message("ABS_PiezoCmd").cycle_time_s == 0.001


# -- allocation-free proof ------------------------------------------------------------------------------

FORBIDDEN_CALLS = {"list", "dict", "set", "tuple", "str", "format", "print", "sorted", "repr", "bytes",
                   "bytearray", "array", "frozenset", "map", "filter", "zip", "enumerate"}


def _violations(tree: ast.AST, where: str) -> list[str]:
    bad: list[str] = []
    top = tree.body if isinstance(tree, ast.Module) else [tree]
    for fn in top:
        for node in ast.walk(fn):
            kind = type(node).__name__
            if isinstance(node, (ast.List, ast.Dict, ast.Set)):
                bad.append(f"{where}: {kind} display")
            elif isinstance(node, ast.Tuple) and not all(isinstance(e, ast.Constant) for e in node.elts):
                bad.append(f"{where}: non-constant tuple")
            elif isinstance(node, (ast.ListComp, ast.DictComp, ast.SetComp, ast.GeneratorExp, ast.JoinedStr,
                                   ast.Lambda, ast.Try, ast.Raise, ast.Yield, ast.YieldFrom, ast.Starred)):
                bad.append(f"{where}: {kind}")
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and node is not fn:
                bad.append(f"{where}: nested {kind}")
            elif isinstance(node, ast.Call):
                f = node.func
                if isinstance(f, ast.Name) and f.id in FORBIDDEN_CALLS:
                    bad.append(f"{where}: call {f.id}()")
                if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) \
                        and f.value.id in ("np", "numpy"):
                    bad.append(f"{where}: numpy call")
                if isinstance(f, ast.Attribute) and f.attr == "format":
                    bad.append(f"{where}: str.format")
            elif isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mod) \
                    and isinstance(node.left, ast.Constant) and isinstance(node.left.value, str):
                bad.append(f"{where}: %-format")
    return bad


HOT_E2E = [e2e.crc8_1d_update, e2e.crc8_p11, e2e.crc8_sae_j1850, e2e.crc8_h2f, e2e.p11_crc_start,
           e2e.p11_crc, e2e.p11_protect, e2e.next_counter, e2e.status_accepted, e2e.P11Sender.protect,
           e2e.P11Receiver.reject, e2e.P11Receiver.no_new_data, e2e.P11Receiver.check_sequence,
           e2e.P11Receiver.check]
HOT_CODEC = [Codec.by_id, MessageCodec.is_sna]


def test_static_scan_detects_allocations() -> None:
    src = textwrap.dedent("""
        def f(x):
            y = [x]
            z = f"{x}"
            try:
                y = 1
            except Exception:
                y = 0
        """)
    assert len(_violations(ast.parse(src), "probe")) == 3


def test_static_scan_hot_path() -> None:
    bad: list[str] = []
    for fn in HOT_E2E + HOT_CODEC:
        tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
        bad += _violations(tree, fn.__qualname__)
    for mc in CODEC.messages:
        bad += _violations(ast.parse(mc.source), f"generated {mc.name}")
    assert bad == []


def test_generated_namespace_has_no_free_builtins() -> None:
    # The generated code may only call what _namespace gives it (round, pack_into, from_bytes, rx_*).
    for mc in CODEC.messages:
        names = {n.func.id for n in ast.walk(ast.parse(mc.source))
                 if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)}
        assert names <= {"round", "pack_into", "from_bytes", "rx_seq", "rx_reject"}


def _growth(cycle: Callable[[], None], n: int) -> tuple[int, list[object]]:
    """Bytes still held after ``n`` more calls of ``cycle`` (warmed up first), and the top lines.

    Allocations made inside C functions are attributed to the Python line that calls them, so this test
    file is traced too: that is what makes the proof cover the compiled backend.
    """
    for _ in range(1000):
        cycle()
    gc.collect()
    filters = [tracemalloc.Filter(True, pattern) for pattern in
               (f"*{codec_mod.__name__.replace('.', '/')}.py", f"*{e2e.__name__.replace('.', '/')}.py",
                "<dbc.codec generated*", __file__)]
    tracemalloc.start(1)
    try:
        before = tracemalloc.take_snapshot().filter_traces(filters)
        for _ in range(n):
            cycle()
        after = tracemalloc.take_snapshot().filter_traces(filters)
    finally:
        tracemalloc.stop()
    growth = sum(max(0, s.size_diff) for s in after.compare_to(before, "filename"))
    return growth, list(after.compare_to(before, "lineno")[:5])


def test_growth_probe_sees_a_leak_in_this_file() -> None:
    kept: list[float] = []

    def leaky() -> None:
        kept.append(float(len(kept)) + 0.5)  # a new float object kept per call

    growth, _ = _growth(leaky, 2000)
    assert growth > 1024


@pytest.mark.parametrize("backend", BACKENDS)
def test_tracemalloc_no_growth(backend: str) -> None:
    msgs = CODECS[backend].messages
    bufs = [bytearray(m.length) for m in msgs]
    outs = [array("d", m.values) for m in msgs]
    pairs = tuple(zip(msgs, bufs, outs, strict=True))

    def cycle() -> None:
        for m, buf, out in pairs:
            if m.pack_protected is not None:
                m.pack_protected(m.values, buf)
            else:
                m.pack(m.values, buf)
            m.unpack(buf, m.length, out)

    growth, top = _growth(cycle, 10_000 // len(msgs) + 1)
    assert growth < 1024, top
    assert all(m.rx is None or m.rx.status == E2EStatus.OK for m in msgs)
