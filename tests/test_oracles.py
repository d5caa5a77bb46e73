"""Independent oracles: the E2E Profile 11 code against PyPI ``autosar-e2e``, the DBC against ``canmatrix``.

Neither package is used by the product; they are second implementations written by other people (the
``test`` extras install them). ``autosar-e2e`` (module ``e2e``) implements AUTOSAR E2E P11 in C; its
``E2E_P11_DATAID_NIBBLE`` mode is our 11C layout (CRC over DataID low byte, 0x00, bytes 1..; DataID bits 8..11
in byte 1's high nibble). ``canmatrix`` parses the DBC with its own grammar (the product uses cantools).
"""

from __future__ import annotations

import math

import canmatrix.formats
import e2e.p11 as oracle
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import dbc.codec as codec_mod
from controller.runtime import EcuConfig, EcuNode
from dbc import DBC_PATH, e2e, load_database
from dbc.codec import Codec
from plant_sim.runtime import Scenario
from sim import codec_loop

DB = load_database()
PROTECTED = {m.name: (m.frame_id, m.length, int(m.dbc.attributes["E2E_DataID"].value)) for m in DB.messages
             if "E2E_Profile" in m.dbc.attributes and m.dbc.attributes["E2E_Profile"].value}
BACKENDS = ["python", *(["c"] if codec_mod.c_backend_available() else [])]
CODECS = {b: Codec(DB, backend=b) for b in BACKENDS}  # built once: a receiver is reset per example
NIBBLE = oracle.E2E_P11_DATAID_NIBBLE


def oracle_ok(data: bytes, data_id: int) -> bool:
    return oracle.e2e_p11_check(bytearray(data), data_id, data_id_mode=NIBBLE)


def oracle_frame(payload: bytes, counter: int, data_id: int) -> bytes:
    """The oracle's protection of ``payload`` (bytes 2.. kept) with ``counter``."""
    buf = bytearray(payload)
    buf[1] = (buf[1] & 0xF0) | counter  # the oracle takes the counter from byte 1 and writes the nibble
    oracle.e2e_p11_protect(buf, data_id, data_id_mode=NIBBLE, increment_counter=False)
    return bytes(buf)


def test_every_protected_message_is_p11c_with_a_12_bit_data_id() -> None:
    assert len(PROTECTED) == 9  # ABS_PiezoCmd, ABS_Status(Dtc) and the 6 supervised messages
    for name, (_, length, data_id) in PROTECTED.items():
        assert 0 < data_id < 0x1000 and length >= 2, name


@pytest.fixture(scope="module")
def recorded_stop() -> list[tuple[int, bytes, int]]:
    """Every frame of one codec-loop stop (dry asphalt, 10 m/s, realistic): plant -> ECU and ECU -> plant."""
    frames: list[tuple[int, bytes, int]] = []
    real_on_frame = EcuNode.on_frame

    def on_frame(self: EcuNode, frame_id: int, data: bytes | bytearray, dlc: int, now_ns: int) -> int:
        frames.append((frame_id, bytes(data), dlc))
        return real_on_frame(self, frame_id, data, dlc, now_ns)

    def observer(k: int, node: EcuNode, pr: object) -> None:
        for j in range(node.n_tx):
            frames.append((node.tx[j].frame_id, bytes(node.tx[j].buf), node.tx[j].length))

    EcuNode.on_frame = on_frame  # type: ignore[method-assign]
    try:
        sc = Scenario(road="dry_asphalt", sensing="realistic", initial_speed_mps=10.0, seed=3)
        # the Python node: its on_frame is the seam that records the plant's frames
        r = codec_loop.run(sc, EcuConfig(period_s=sc.period_s, ecu_backend="python"), observer=observer)
    finally:
        EcuNode.on_frame = real_on_frame  # type: ignore[method-assign]
    assert r.stopped
    return frames


def test_every_protected_frame_of_a_recorded_stop_passes_the_oracle(
        recorded_stop: list[tuple[int, bytes, int]]) -> None:
    by_id = {fid: (name, data_id) for name, (fid, _, data_id) in PROTECTED.items()}
    seen: dict[str, int] = dict.fromkeys(PROTECTED, 0)
    counters: dict[int, int] = {}
    for fid, data, dlc in recorded_stop:
        if fid not in by_id:
            continue
        name, data_id = by_id[fid]
        assert dlc == PROTECTED[name][1] == len(data), name
        assert oracle_ok(data, data_id), (name, data.hex())
        assert oracle_frame(data, data[1] & 0x0F, data_id) == data, name  # same CRC and nibble
        cnt = data[1] & 0x0F
        assert cnt <= 14, name
        if fid in counters:
            assert cnt == (counters[fid] + 1) % 15, name  # P11: 0..14, +1 per frame, 14 wraps to 0
        counters[fid] = cnt
        seen[name] += 1
    assert all(n >= 15 for n in seen.values()), seen  # every protected message, with a counter wrap


@pytest.mark.parametrize("backend", BACKENDS)
@settings(max_examples=300, deadline=None)
@given(name=st.sampled_from(sorted(PROTECTED)), payload=st.binary(min_size=8, max_size=8),
       counter=st.integers(0, 14))
def test_generated_frames_agree_with_the_oracle(
        backend: str, name: str, payload: bytes, counter: int) -> None:
    """Our protect equals the oracle's; the codec backend's receiver accepts the oracle's frame and rejects
    a one-bit corruption of it that the oracle rejects."""
    _, length, data_id = PROTECTED[name]
    want = oracle_frame(payload[:length], counter, data_id)
    buf = bytearray(payload[:length])
    e2e.p11_protect(buf, length, data_id, counter)
    assert bytes(buf) == want
    rx = CODECS[backend].message(name).rx
    assert rx is not None
    rx.reset()
    assert rx.check(want, length) in (int(e2e.E2EStatus.INITIAL), int(e2e.E2EStatus.OK))
    bit = (counter * 7 + length) % (8 * length)
    bad = bytearray(want)
    bad[bit // 8] ^= 1 << (bit % 8)
    if not oracle_ok(bytes(bad), data_id):
        assert rx.check(bytes(bad), length) == int(e2e.E2EStatus.WRONG_CRC)


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_codecs_sender_matches_the_oracle_over_a_counter_cycle(backend: str) -> None:
    for name, (_, length, data_id) in PROTECTED.items():
        m = Codec(DB, backend=backend).message(name)
        for j in range(30):
            m.pack_protected(m.values, m.buf)  # type: ignore[misc]
            frame = bytes(m.buf[:length])
            assert frame[1] & 0x0F == j % 15, (name, j)
            assert oracle_ok(frame, data_id), (name, j)


# ---------------------------------------------------------------------------------- DBC, read by canmatrix
@pytest.fixture(scope="module")
def matrix() -> canmatrix.CanMatrix:
    return canmatrix.formats.loadp_flat(str(DBC_PATH))


def test_canmatrix_reads_the_same_messages(matrix: canmatrix.CanMatrix) -> None:
    ours = {m.name: m for m in DB.messages}
    theirs = {f.name: f for f in matrix.frames}
    assert set(ours) == set(theirs)
    for name, m in ours.items():
        f = theirs[name]
        assert f.arbitration_id.id == m.frame_id and not f.arbitration_id.extended, name
        assert f.size == m.length, name
        assert int(f.cycle_time) == m.cycle_time, name
        assert f.transmitters == m.senders, name
        assert f.attributes.get("E2E_Profile", "NONE") == ("P11C" if name in PROTECTED else "NONE"), name
        if name in PROTECTED:
            assert int(f.attributes["E2E_DataID"]) == PROTECTED[name][2], name


def test_canmatrix_reads_the_same_signals(matrix: canmatrix.CanMatrix) -> None:
    for m in DB.messages:
        f = matrix.frame_by_name(m.name)
        assert {s.name for s in f.signals} == {s.name for s in m.signals}, m.name
        for s in m.signals:
            t = f.signal_by_name(s.name)
            where = (m.name, s.name)
            assert (t.start_bit, t.size) == (s.start, s.length), where
            assert t.is_little_endian == (s.byte_order == "little_endian"), where
            assert t.is_signed == s.is_signed, where
            assert float(t.factor) == s.scale and float(t.offset) == s.offset, where
            assert math.isclose(float(t.min), s.minimum) and math.isclose(float(t.max), s.maximum), where
            assert (t.unit or "") == (s.unit or ""), where
            assert set(t.receivers) == set(s.receivers), where
            ours = {int(k): str(v) for k, v in (s.choices or {}).items()}
            assert {int(k): str(v) for k, v in t.values.items()} == ours, where
            initial = (s.raw_initial or 0) * s.scale + s.offset  # GenSigStartValue (raw) as a physical value
            assert math.isclose(float(t.initial_value), initial, abs_tol=1e-9), where
            assert (t.comment or "") == (s.comment or ""), where
        assert (f.comment or "") == (m.comment or ""), m.name


def test_canmatrix_reads_the_bus_attributes(matrix: canmatrix.CanMatrix) -> None:
    assert int(matrix.attributes["Baudrate"]) == 1_000_000
    assert matrix.attributes["BusType"] == "CAN"
