"""The board utilities shared by both nodes (common/c): the wrap-safe clock helpers and the SPSC receive ring.

Built for the host with gcc at test time (``-std=c99 -Wall -Wextra -Wconversion -pedantic -Werror``) and
driven through ctypes: hypothesis checks the clock helpers against modulo-2^32 arithmetic across the wrap,
a stateful test drives the ring against a bounded FIFO model, and a two-thread run (producer = the CAN
ISR's role, consumer = the tick's) checks that every frame arrives once, in order and intact, or is counted
as dropped.  The Cortex-M4F build and MISRA check of the same files are in tests/test_board.py.
"""

from __future__ import annotations

import ctypes
import platform
import shutil
import subprocess
from collections import deque
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, rule

ROOT = Path(__file__).resolve().parents[1]
COMMON_C = ROOT / "common" / "c"
TEST_C = ROOT / "tests" / "c"
GCC = shutil.which("gcc")
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wconversion", "-pedantic", "-Werror", f"-I{COMMON_C}"]
WRAP = 1 << 32
HALF = 1 << 31
u32 = st.integers(0, WRAP - 1)

pytestmark = pytest.mark.skipif(GCC is None, reason="gcc not found on PATH; board utilities not checked")


class Frame(ctypes.Structure):
    _fields_ = [("id", ctypes.c_uint32), ("timestamp_us", ctypes.c_uint32), ("dlc", ctypes.c_uint8),
                ("data", ctypes.c_uint8 * 8)]


def _barrier_flags() -> list[str]:
    # x86-64 (TSO) tests the ring's own compiler barrier; other hosts need a real fence (abs_rx_ring.h)
    if platform.machine() in ("x86_64", "AMD64"):
        return []
    return ["-DABS_RX_RING_BARRIER()=__sync_synchronize()"]


@pytest.fixture(scope="module")
def lib(tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    out = tmp_path_factory.mktemp("board_utils") / "libboardutils.so"
    subprocess.run([GCC, *CFLAGS, *_barrier_flags(), "-shared", "-fPIC", str(TEST_C / "board_utils_shim.c"),
                    str(COMMON_C / "abs_rx_ring.c"), "-o", str(out)], check=True)
    so = ctypes.CDLL(str(out))
    u, b = ctypes.c_uint32, ctypes.c_bool
    for name, args, res in (("shim_elapsed_us", [u, u], u), ("shim_deadline_us", [u, u], u),
                            ("shim_reached", [u, u], b), ("shim_remaining_us", [u, u], u),
                            ("shim_expired", [u, u, u], b), ("shim_ring_size", [], u),
                            ("shim_ring_capacity", [], u)):
        f = getattr(so, name)
        f.argtypes, f.restype = args, res
    so.abs_rx_ring_push.argtypes = [ctypes.c_void_p, ctypes.POINTER(Frame)]
    so.abs_rx_ring_push.restype = b
    so.abs_rx_ring_pop.argtypes = [ctypes.c_void_p, ctypes.POINTER(Frame)]
    so.abs_rx_ring_pop.restype = b
    so.abs_rx_ring_count.argtypes = [ctypes.c_void_p]
    so.abs_rx_ring_count.restype = u
    so.abs_rx_ring_init.argtypes = [ctypes.c_void_p]
    return so


# ------------------------------------------------------------------------------------------ the clock
@given(now=u32, since=u32)
def test_elapsed_is_difference_modulo_2_32(lib: ctypes.CDLL, now: int, since: int) -> None:
    assert lib.shim_elapsed_us(now, since) == (now - since) % WRAP


@given(start=u32, delay=st.integers(0, HALF - 1), late=st.integers(-(HALF - 1), HALF - 1))
@settings(max_examples=300)
def test_deadline_reached_across_the_wrap(lib: ctypes.CDLL, start: int, delay: int, late: int) -> None:
    """A deadline ``delay`` after ``start``, checked ``late`` us after it (negative: before), wherever the
    wrap falls: reached iff late >= 0, and the time left is exactly -late before it."""
    deadline = lib.shim_deadline_us(start, delay)
    assert deadline == (start + delay) % WRAP
    now = (deadline + late) % WRAP
    assert lib.shim_reached(now, deadline) == (late >= 0)
    assert lib.shim_remaining_us(now, deadline) == max(0, -late)


@pytest.mark.parametrize("since", [WRAP - 1, WRAP - 500, WRAP - 50_000, 0])
def test_timeout_across_the_wrap(lib: ctypes.CDLL, since: int) -> None:
    """A 50 ms timeout started just before the wrap expires 50,001 us later, not at the wrap."""
    timeout = 50_000
    for dt, expired in ((0, False), (1, False), (timeout - 1, False), (timeout, False), (timeout + 1, True),
                        (HALF, True)):
        assert lib.shim_expired((since + dt) % WRAP, since, timeout) is expired, dt
    # the naive comparison the helpers replace is wrong here
    if since > WRAP - timeout:
        assert (since + timeout + 1) % WRAP < since


# ------------------------------------------------------------------------------------------- the ring
def _frame(seq: int) -> Frame:
    f = Frame(id=seq & 0x7FF, timestamp_us=seq % WRAP, dlc=seq % 9)
    for k in range(8):
        f.data[k] = (seq * 31 + k) & 0xFF
    return f


def _ring(lib: ctypes.CDLL) -> ctypes.Array:
    buf = (ctypes.c_uint8 * lib.shim_ring_size())()
    lib.abs_rx_ring_init(buf)
    return buf


def test_ring_capacity_fill_drop_and_order(lib: ctypes.CDLL) -> None:
    cap = lib.shim_ring_capacity()
    assert cap == 32 and cap & (cap - 1) == 0
    ring = _ring(lib)
    out = Frame()
    assert not lib.abs_rx_ring_pop(ring, ctypes.byref(out))
    for seq in range(cap):
        assert lib.abs_rx_ring_push(ring, ctypes.byref(_frame(seq)))
    assert lib.abs_rx_ring_count(ring) == cap  # every slot is used
    assert not lib.abs_rx_ring_push(ring, ctypes.byref(_frame(999)))  # full: the new frame is dropped
    dropped = ctypes.c_uint32.from_buffer(ring, lib.shim_ring_size() - 4)
    assert dropped.value == 1
    for seq in range(cap):
        assert lib.abs_rx_ring_pop(ring, ctypes.byref(out))
        assert out.timestamp_us == seq and bytes(out.data) == bytes(_frame(seq).data)
    assert lib.abs_rx_ring_count(ring) == 0


class RingModel(RuleBasedStateMachine):
    lib: ctypes.CDLL
    """The ring against a bounded FIFO that drops new items when full; indices start near the wrap."""

    def __init__(self) -> None:
        super().__init__()
        self.lib = RingModel.lib
        self.cap = self.lib.shim_ring_capacity()
        self.ring = _ring(self.lib)
        # head and tail start 5 frames short of the uint32_t wrap (the first two words after the slots)
        start = WRAP - 5
        off = self.cap * ctypes.sizeof(Frame)
        ctypes.c_uint32.from_buffer(self.ring, off).value = start
        ctypes.c_uint32.from_buffer(self.ring, off + 4).value = start
        self.model: deque[int] = deque()
        self.seq = 0
        self.dropped = 0

    @rule(n=st.integers(1, 40))
    def push(self, n: int) -> None:
        for _ in range(n):
            ok = self.lib.abs_rx_ring_push(self.ring, ctypes.byref(_frame(self.seq)))
            assert ok == (len(self.model) < self.cap)
            if ok:
                self.model.append(self.seq)
            else:
                self.dropped += 1
            self.seq += 1

    @rule(n=st.integers(1, 40))
    def pop(self, n: int) -> None:
        out = Frame()
        for _ in range(n):
            ok = self.lib.abs_rx_ring_pop(self.ring, ctypes.byref(out))
            assert ok == bool(self.model)
            if ok:
                want = self.model.popleft()
                assert out.timestamp_us == want and out.dlc == want % 9
                assert bytes(out.data) == bytes(_frame(want).data)

    @invariant()
    def count_matches(self) -> None:
        assert self.lib.abs_rx_ring_count(self.ring) == len(self.model)


def test_ring_against_fifo_model(lib: ctypes.CDLL) -> None:
    RingModel.lib = lib
    RingModel.TestCase.settings = settings(max_examples=60, stateful_step_count=30, deadline=None)
    RingModel.TestCase().runTest()


def test_ring_two_threads_lose_nothing_unaccounted(tmp_path: Path) -> None:
    exe = tmp_path / "spsc"
    subprocess.run([GCC, *CFLAGS, *_barrier_flags(), "-pthread", str(TEST_C / "test_rx_ring_spsc.c"),
                    str(COMMON_C / "abs_rx_ring.c"), "-o", str(exe)], check=True)
    n = 1_000_000
    res = subprocess.run([str(exe), str(n)], capture_output=True, text=True, timeout=120, check=False)
    assert res.returncode == 0, res.stdout + res.stderr
    pushed, popped, dropped = map(int, res.stdout.split())
    assert pushed == popped and pushed + dropped == n
    assert popped > 0 and dropped > 0  # both paths ran: frames through the ring and drops when full
