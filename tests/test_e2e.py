"""E2E P11C: CRC check values, full-frame vectors, receiver state machine (notes-reliability 1.2-1.4)."""

from __future__ import annotations

import crccheck.crc
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dbc import e2e
from dbc.e2e import E2EStatus, P11Receiver, P11Sender

CHECK = b"123456789"


def test_crc_check_values() -> None:
    assert e2e.crc8_p11(CHECK, 0, 9) == 0x37
    assert e2e.crc8_sae_j1850(CHECK, 0, 9) == 0x4B
    assert e2e.crc8_h2f(CHECK, 0, 9) == 0xDF


@pytest.mark.parametrize(
    ("data", "j1850", "h2f", "p11"),
    [
        ("00000000", 0x59, 0x12, 0x00),
        ("F20183", 0x37, 0xC2, 0xC6),
        ("0FAA0055", 0x79, 0xC6, 0x20),
        ("00FF5511", 0xB8, 0x77, 0xE1),
        ("332255AABBCCDDEEFF", 0xCB, 0x11, 0xB7),
        ("926B55", 0x8C, 0x33, 0x7D),
        ("FFFFFFFF", 0x74, 0x6C, 0x2D),
    ],
)
def test_autosar_crc_library_table(data: str, j1850: int, h2f: int, p11: int) -> None:
    raw = bytes.fromhex(data)
    assert e2e.crc8_sae_j1850(raw, 0, len(raw)) == j1850
    assert e2e.crc8_h2f(raw, 0, len(raw)) == h2f
    assert e2e.crc8_p11(raw, 0, len(raw)) == p11


@given(st.binary(max_size=16))
def test_crc_against_crccheck(data: bytes) -> None:
    assert e2e.crc8_p11(data, 0, len(data)) == crccheck.crc.Crc8GsmA.calc(data)
    assert e2e.crc8_sae_j1850(data, 0, len(data)) == crccheck.crc.Crc8SaeJ1850.calc(data)
    assert e2e.crc8_h2f(data, 0, len(data)) == crccheck.crc.Crc8Autosar.calc(data)


def test_pair_table_is_two_single_steps() -> None:
    t, t2 = e2e.CRC8_1D_TABLE, e2e.CRC8_1D_PAIR_TABLE
    for crc, b1, b2 in ((0, 0, 0), (0x5A, 0x12, 0xFE), (0xFF, 0xFF, 0xFF), (0x01, 0x80, 0x7F)):
        assert t2[(b2 << 8) | (crc ^ b1)] == t[t[crc ^ b1] ^ b2]


def test_full_frame_nibble_vectors() -> None:
    buf = bytearray(8)
    e2e.p11_protect(buf, 8, 0x0123, 0)
    assert buf.hex() == "2a10000000000000"
    e2e.p11_protect(buf, 8, 0x0123, 1)
    assert buf.hex() == "7711000000000000"


def test_sender_counter_wraps_14_to_0_and_never_sends_15() -> None:
    tx = P11Sender(0x0123, 8)
    buf = bytearray(8)
    seen = [tx.protect(buf) for _ in range(32)]
    assert seen[:16] == [*range(15), 0]
    assert 15 not in seen
    assert e2e.next_counter(14) == 0


def _frames(data_id: int, counters: list[int], length: int = 8) -> list[bytes]:
    out = []
    for c in counters:
        buf = bytearray(length)
        buf[3] = 0xA5
        e2e.p11_protect(buf, length, data_id, c)
        out.append(bytes(buf))
    return out


def test_receiver_sequence_including_wrap() -> None:
    rx = P11Receiver(0x0123, 8, max_delta_counter=2)
    counters = [*range(15), 0, 1]
    statuses = [rx.check(f, 8) for f in _frames(0x0123, counters)]
    assert statuses[0] == E2EStatus.INITIAL
    assert all(s == E2EStatus.OK for s in statuses[1:])  # 14 -> 0 is a step of one
    assert rx.counter == 1


def test_repeated_and_skipped_counters() -> None:
    rx = P11Receiver(0x0123, 8, max_delta_counter=3)
    f = _frames(0x0123, [5, 5, 7, 10, 11, 3])
    assert rx.check(f[0], 8) == E2EStatus.INITIAL
    assert rx.check(f[1], 8) == E2EStatus.REPEATED
    assert rx.check(f[2], 8) == E2EStatus.OK_SOME_LOST
    assert rx.lost == 1
    assert rx.check(f[3], 8) == E2EStatus.OK_SOME_LOST  # delta 3 == MaxDeltaCounter
    assert rx.lost == 2
    assert rx.check(f[4], 8) == E2EStatus.OK
    assert rx.check(f[5], 8) == E2EStatus.WRONG_SEQUENCE  # 11 -> 3 is delta 7
    assert rx.check(_frames(0x0123, [4])[0], 8) == E2EStatus.OK  # resynchronised on the jump


@pytest.mark.parametrize("max_delta", [1, 2, 7, 14])
def test_max_delta_counter_boundary(max_delta: int) -> None:
    for delta, want in ((max_delta, E2EStatus.OK if max_delta == 1 else E2EStatus.OK_SOME_LOST),
                        (max_delta + 1, E2EStatus.WRONG_SEQUENCE if max_delta < 14 else E2EStatus.REPEATED)):
        rx = P11Receiver(0x0123, 8, max_delta_counter=max_delta)
        first, second = _frames(0x0123, [13, (13 + delta) % 15])
        assert rx.check(first, 8) == E2EStatus.INITIAL
        assert rx.check(second, 8) == want


def test_counter_15_rejected_even_with_good_crc() -> None:
    rx = P11Receiver(0x0123, 8)
    buf = bytearray(8)
    buf[1] = 0x1F  # nibble 1, counter 15
    buf[0] = e2e.p11_crc(buf, 8, 0x0123)
    assert rx.check(buf, 8) == E2EStatus.INVALID_COUNTER
    assert rx.counter == -1


def test_wrong_dlc_bad_crc_wrong_nibble() -> None:
    rx = P11Receiver(0x0123, 8)
    good = _frames(0x0123, [0])[0]
    assert rx.check(good, 7) == E2EStatus.WRONG_DLC
    assert rx.check(good[:6], 6) == E2EStatus.WRONG_DLC
    bad = bytearray(good)
    bad[5] ^= 0x10
    assert rx.check(bad, 8) == E2EStatus.WRONG_CRC
    other_id = _frames(0x0223, [0])[0]  # same low byte, other high nibble: caught by the nibble
    assert rx.check(other_id, 8) == E2EStatus.WRONG_CRC
    other_low = _frames(0x0124, [0])[0]  # same nibble, other low byte: caught by the CRC
    assert rx.check(other_low, 8) == E2EStatus.WRONG_CRC
    assert rx.counter == -1  # nothing was accepted
    assert rx.check(good, 8) == E2EStatus.INITIAL


def test_no_new_data_and_reset() -> None:
    rx = P11Receiver(0x0123, 8)
    assert rx.no_new_data() == E2EStatus.NO_NEW_DATA
    rx.check(_frames(0x0123, [3])[0], 8)
    rx.reset()
    assert rx.check(_frames(0x0123, [9])[0], 8) == E2EStatus.INITIAL


def test_status_accepted() -> None:
    accepted = {s for s in E2EStatus if e2e.status_accepted(s)}
    assert accepted == {E2EStatus.OK, E2EStatus.OK_SOME_LOST, E2EStatus.INITIAL}


@given(st.integers(0, 14), st.integers(0, 14), st.integers(1, 14))
def test_sequence_rule_property(last: int, rx_cnt: int, max_delta: int) -> None:
    rx = P11Receiver(0x0ABC, 6, max_delta_counter=max_delta)
    a, b = _frames(0x0ABC, [last, rx_cnt], length=6)
    rx.check(a, 6)
    delta = (rx_cnt - last) % 15
    got = rx.check(b, 6)
    if delta == 0:
        assert got == E2EStatus.REPEATED
    elif delta == 1:
        assert got == E2EStatus.OK
    elif delta <= max_delta:
        assert got == E2EStatus.OK_SOME_LOST and rx.lost == delta - 1
    else:
        assert got == E2EStatus.WRONG_SEQUENCE


def test_config_validation() -> None:
    with pytest.raises(ValueError):
        P11Receiver(0x1000, 8)
    with pytest.raises(ValueError):
        P11Receiver(0x123, 9)
    with pytest.raises(ValueError):
        P11Receiver(0x123, 8, max_delta_counter=15)
