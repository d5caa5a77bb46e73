"""Which received messages are supervised, with which timeout and which reaction: pinned by hand.

The tables below are written from the DBC (``GenMsgCycleTime``, ``E2E_Profile``) and docs/reliability.md
("timeout max(4 x GenMsgCycleTime, 10 ms)", "per-message codes are U1100 + slot", the fault table's COM rows:
PASSIVE, not latched, lamp on), not read from the code's ``COM_SLOTS`` / ``FAULT_TABLE``: if the code stops
supervising a message, or supervises it with another timeout, DTC or reaction, these tests fail.

Everything is read from the ECU's frames decoded with cantools (``ABS_Status``, ``ABS_StatusDtc``,
``ABS_PiezoCmd``) on the :mod:`ecu_bench` braking scene, where every channel modulates before the fault.
"""

from __future__ import annotations

from collections.abc import Callable

import pytest
from ecu_bench import BRAKING, DB, MS, EcuBench, Frame, dtc_code
from expectations import FAULTS, NOT_SUPERVISED, SUPERVISED, dtc_text

from controller.io.shell import RX_MESSAGES

#: every node built here runs on each safety backend, Python and the board's C (tests/conftest.py)
pytestmark = pytest.mark.usefixtures("safety_backend")

MODE_ACTIVE, MODE_PASSIVE = 1, 3  # DBC value table of EcuMode
ST_TEST_FAILED, ST_WARNING = 0x01, 0x80  # ISO 14229-1 status bits (docs/reliability.md)

#: healing: FDC from +127 to -128 at -2 per passing period ("about 128 ms after the condition disappears")
HEAL_PERIODS = 128


COM_KIND = {"timeout": "COM_TIMEOUT", "e2e": "COM_E2E", "counter": "COM_COUNTER"}


def u_dtc(name: str, fault: str) -> str:
    return dtc_text(COM_KIND[fault], SUPERVISED[name][3])


def test_the_hand_written_table_matches_the_dbc() -> None:
    """The literal table is checked against the DBC (a DBC change must be reflected in the expectations)."""
    assert set(RX_MESSAGES) == set(SUPERVISED) | set(NOT_SUPERVISED)
    for name, (fid, cycle_ms, timeout_ms, _) in SUPERVISED.items():
        m = DB.get_message_by_name(name)
        assert (m.frame_id, m.cycle_time) == (fid, cycle_ms), name
        assert m.dbc.attributes["E2E_Profile"].value == 1, name  # P11C: every supervised message is protected
        assert timeout_ms == max(4 * cycle_ms, 10), name
    assert sorted(s[3] for s in SUPERVISED.values()) == list(range(len(SUPERVISED)))
    assert all(FAULTS[k][:2] == ("PASSIVE", False) for k in COM_KIND.values())


def _assert_passive(b: EcuBench, *dtcs: str) -> None:
    """PASSIVE: all channels PASS_THROUGH, lamp on, discharge request, one of ``dtcs`` reported last."""
    assert b.mode == MODE_PASSIVE and b.lamp == 1 and b.discharge == 1, b.status
    assert all(b.valve(i) == 0 for i in range(4)), b.cmd
    assert int(b.dtc["LastDtc"]) in {dtc_code(d) for d in dtcs}, (hex(int(b.dtc["LastDtc"])), dtcs)
    assert int(b.dtc["LastDtcStatus"]) & (ST_TEST_FAILED | ST_WARNING) == ST_TEST_FAILED | ST_WARNING
    assert int(b.dtc["NumDtcActive"]) >= 1


def _first_failed_ns(b: EcuBench, dtc: str) -> int:
    mon = b.node.shell.monitor
    hits = [mon.first_failed_ns[i] for i, e in enumerate(mon.entries) if e.text == dtc]
    assert len(hits) == 1, dtc  # the DTC exists exactly once
    return hits[0]


def _started() -> EcuBench:
    b = EcuBench(BRAKING)
    b.start(60)
    assert all(b.valve(i) == 1 for i in range(4)) and max(abs(b.volt(i)) for i in range(4)) >= 300.0
    return b


def _until_status(b: EcuBench, **fault: object) -> None:
    """Run (with ``fault``: ``run``'s drop / mutate) to the next ABS_Status frame (10 ms), so the decoded
    status is current."""
    b.run(10, until=lambda x: x.k % 10 == 1, **fault)  # type: ignore[arg-type]


def _next_frame_k(b: EcuBench, name: str, n: int = 1) -> int:
    """Period of the ``n``-th frame of ``name`` from now on."""
    cycle = SUPERVISED[name][1]
    first = -(-b.k // cycle) * cycle
    return first + (n - 1) * cycle


def _assert_recovers(b: EcuBench, dtc: str, heal_from_k: int) -> None:
    """Not latched: the DTC passes HEAL_PERIODS after the condition went (``heal_from_k``: first passing
    period), the ECU is ACTIVE again with the lamp off; all with good traffic from now on."""
    b.run(heal_from_k + HEAL_PERIODS - 8 - b.k)
    assert dtc in b.active_dtcs()  # still failed 8 periods before the FDC can reach -128
    b.run(30)
    _until_status(b)
    assert dtc not in b.active_dtcs() and not b.active_dtcs()
    assert b.mode == MODE_ACTIVE and b.lamp == 0 and b.discharge == 0, b.status
    assert any(b.valve(i) for i in range(4))


@pytest.mark.parametrize("name", SUPERVISED)
def test_silence_is_a_timeout_one_period_after_the_timeout_and_recovers(name: str) -> None:
    b = _started()
    dtc = u_dtc(name, "timeout")
    timeout_ns = SUPERVISED[name][2] * MS
    b.run(1, drop=(name,))
    last_ns = b.last_sent_ns[name]
    # from one side: still fresh at exactly the timeout after the last accepted frame
    b.run(1000, drop=(name,), until=lambda x: (x.k - 1) * MS >= last_ns + timeout_ns)
    assert dtc not in b.ever_failed() and b.node.mode == MODE_ACTIVE
    # from the other: failed in the next period, PASSIVE in that same period
    b.run(1, drop=(name,))
    assert dtc in b.active_dtcs()
    assert _first_failed_ns(b, dtc) == last_ns + timeout_ns + MS
    assert b.node.mode == MODE_PASSIVE
    assert all(b.valve(i) == 0 for i in range(4))  # pass-through in the detection period
    _until_status(b, drop=(name,))
    _assert_passive(b, dtc)
    assert all(b.volt(i) == 0.0 for i in range(4))
    _assert_recovers(b, dtc, _next_frame_k(b, name))


def _corrupt(name: str) -> Callable[[str, int, Callable[[], Frame]], Frame | None]:
    def mutate(n: str, k: int, make: Callable[[], Frame]) -> Frame | None:
        fid, data, dlc = make()
        if n == name:
            data = bytes([data[0] ^ 0x5A]) + data[1:]
        return fid, data, dlc

    return mutate


@pytest.mark.parametrize("name", SUPERVISED)
def test_corrupted_crc_is_an_e2e_fault_at_the_second_bad_frame_and_recovers(name: str) -> None:
    b = _started()
    dtc = u_dtc(name, "e2e")
    cycle = SUPERVISED[name][1]
    seen: list[int] = []

    def count(n: str, k: int, make: Callable[[], Frame]) -> Frame | None:
        if n == name:
            seen.append(k)
        return _corrupt(name)(n, k, make)

    b.run(1000, mutate=count, until=lambda x: len(seen) == 1)
    assert dtc not in b.ever_failed()  # one bad frame in the window of 4 is tolerated
    b.run(cycle, mutate=count)
    assert len(seen) == 2 and dtc in b.active_dtcs()
    assert _first_failed_ns(b, dtc) == seen[1] * MS
    assert b.node.mode == MODE_PASSIVE
    assert u_dtc(name, "timeout") not in b.ever_failed()  # the E2E fault comes first
    b.run(1, mutate=_corrupt(name))
    _until_status(b, mutate=_corrupt(name))
    _assert_passive(b, dtc, u_dtc(name, "timeout"))  # no frame accepted: the timeout follows
    # back to good frames: INVALID -> VALID needs a window of 4 without an error, then the DTC heals
    _assert_recovers(b, dtc, _next_frame_k(b, name, 4))


@pytest.mark.parametrize("name", SUPERVISED)
def test_repeated_counters_fill_the_bucket_a_counter_fault(name: str) -> None:
    """Every third frame new, the two between repeat it (frozen sender / replay): the window keeps an OK and
    the frames stay fresh, so only the opendbc-style bucket (+1 per repeat, -1 per good, fault at 5) trips."""
    b = _started()
    dtc = u_dtc(name, "counter")
    last: dict[str, Frame] = {}
    n_frames = [0]

    def stutter(n: str, k: int, make: Callable[[], Frame]) -> Frame | None:
        if n != name:
            return make()
        n_frames[0] += 1
        if n_frames[0] % 3 == 1 or n not in last:
            last[n] = make()
        return last[n]

    # bucket after frame j (1 = new): 0, 1, 2, 1, 2, 3, 2, 3, 4, 3, 4, 5 -> the 12th frame trips it
    b.run(1000, mutate=stutter, until=lambda x: n_frames[0] == 11)
    assert dtc not in b.ever_failed()
    b.run(SUPERVISED[name][1], mutate=stutter)
    assert n_frames[0] == 12 and dtc in b.active_dtcs()
    assert u_dtc(name, "e2e") not in b.ever_failed() and u_dtc(name, "timeout") not in b.ever_failed()
    assert b.node.mode == MODE_PASSIVE
    _until_status(b, mutate=stutter)
    _assert_passive(b, dtc)


@pytest.mark.parametrize("name", NOT_SUPERVISED)
def test_harness_frames_are_not_supervised(name: str) -> None:
    b = _started()
    b.run(200, drop=(name,))
    _until_status(b)
    assert b.mode == MODE_ACTIVE and b.lamp == 0 and not b.ever_failed()
    b.run(200, mutate=_corrupt(name))
    _until_status(b)
    assert b.mode == MODE_ACTIVE and b.lamp == 0 and not b.ever_failed()
