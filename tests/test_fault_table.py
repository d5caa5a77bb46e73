"""The plant-side fault injection end to end: every ``plant_sim.faults`` kind through the codec loop, and the
fault table of docs/reliability.md regenerated and compared (as docs/can.md is by test_dbc).

One run of all :data:`bench.faults.CASES` (dry asphalt, 25 m/s, realistic sensing, seed 1) serves every test.
The expected outcome of each case is written by hand from the fault table's detection and reaction columns.
"""

from __future__ import annotations

import re
from typing import Any

import pytest

from bench import faults as bench_faults
from controller import ecu_backend
from plant_sim.faults import FAULT_KINDS

#: case -> (mode reached, regular expression every one of its first DTCs matches; None: no DTC)
EXPECTED: dict[str, tuple[str, str | None]] = {
    "none (reference)": ("ACTIVE", None),
    "frame loss 100 % WSS_WhlSpdFront": ("PASSIVE", r"U1101-87"),
    "frame loss 30 % all frames": ("PASSIVE", r"U110[0-5]-87"),
    "delay 3 ms + jitter 2 ms": ("ACTIVE", None),  # 5 ms late at most: inside every timeout
    "corrupt CRC 70 % PIEZO_BrakePressure": ("PASSIVE", r"U1100-83"),
    "frozen counter VEH_Sensors": ("PASSIVE", r"U1103-8[23]"),  # E2E window without an OK, or the bucket
    "WSS dropout FL": ("DEGRADED", r"C0035-(0F|18)"),  # the drop to 0 is a jump beyond the physical bound
    "WSS stuck RL": ("DEGRADED", r"C0045-64"),
    "WSS jump +40 rad/s FR": ("DEGRADED", r"C0040-0F"),
    "WSS noise burst 15 rad/s RR 0.2 s": ("DEGRADED", r"C0050-0F"),
    # a reading at 0 bar through the ABS's valve changes: PRS_PLAUSIBILITY's residual (C013x-64) finds it at
    # 100 ms since the low-speed entry, the wheel speed of now and the bumpless nominal curve changed the
    # adaptive stop's pressures (before them PRS_STUCK, C013x-26, at 162 ms; the residual at 282 ms before
    # PRS_STUCK existed)
    "pressure dropout FL": ("DEGRADED", r"C0131-64"),
    # inside PRS_PLAUSIBILITY's residual bound the whole stop: only PRS_STUCK finds it (docs/reliability.md)
    "pressure stuck FR": ("DEGRADED", r"C0132-26"),
    "amplifier open FL": ("DEGRADED", r"C1001-13"),
    "amplifier short FR": ("FAILSAFE", r"C1002-11"),
    "amplifier saturation 50 V RL": ("DEGRADED", r"C1003-1C"),
    "bus flood ID 0x001, 3 frames/ms (bus not saturated)": ("ACTIVE", None),
    "bus flood ID 0x001, 5 frames/ms (bus saturated)": ("PASSIVE", r"U110[0-5]-87"),
    "replay of frames 0.2 s old": ("PASSIVE", r"U110[0-5]-8[23]"),
    "ECU silent (plant side)": ("PASSIVE", r"C100[1-4]-92"),  # the plant discharges: measured V != command
}
UNDETECTED: set[str] = set()  # real faults the ECU does not find (they may cost distance): none today
FAULT_AT_MS = 1000.0 * bench_faults.FAULT_AT_S
MESSAGE_TIMEOUT_MS = 40.0  # the longest supervised timeout (10 ms messages, tests/expectations.py)


@pytest.fixture(scope="module")
def rows() -> list[dict[str, Any]]:
    return [bench_faults.run_case(name, f) for name, f in bench_faults.CASES]


def test_every_plant_fault_kind_is_a_case() -> None:
    kinds = {s.kind for _, specs in bench_faults.CASES for s in specs}
    assert kinds == set(FAULT_KINDS)
    assert [name for name, _ in bench_faults.CASES] == list(EXPECTED)


@pytest.mark.slow
def test_each_case_is_detected_with_its_dtc_and_mode(rows: list[dict[str, Any]]) -> None:
    for r in rows:
        mode, dtc = EXPECTED[r["fault"]]
        assert not r["crash"] and r["stopped"], r
        assert r["max_abs_voltage_v"] <= 350.0, r
        assert r["mode_reached"] == mode, (r["fault"], r["mode_reached"], r["modes"])
        if dtc is None:
            assert r["detection_ms"] is None and not r["dtcs"], r
            continue
        assert r["dtcs"] and all(re.fullmatch(dtc, d) for d in r["dtcs"]), (r["fault"], r["dtcs"])
        assert r["safe_after_detection_ms"] is not None and r["safe_after_detection_ms"] <= 10.0, r
        if dtc.startswith("U"):  # communication faults: within 3 cycles of the message timeout (issue 6)
            assert r["detection_ms"] <= MESSAGE_TIMEOUT_MS + 3 * 10.0, r


@pytest.mark.slow
def test_faults_cost_distance_and_the_fault_free_runs_do_not(rows: list[dict[str, Any]]) -> None:
    ref = rows[0]["stop_distance_m"]
    for r in rows:
        if EXPECTED[r["fault"]][1] is None and r["fault"] not in UNDETECTED:
            assert r["stop_distance_m"] == pytest.approx(ref, rel=0.005), r["fault"]
        elif r["mode_reached"] in ("PASSIVE", "FAILSAFE"):
            assert r["stop_distance_m"] > ref * 1.05, r["fault"]  # conventional braking for part of the stop


@pytest.mark.slow
def test_a_stuck_pressure_sensor_is_found_as_a_pressure_fault(rows: list[dict[str, Any]]) -> None:
    """PRS_STUCK: the frozen FR reading found as FR's pressure sensor (not its wheel-speed sensor, as before
    the monitor existed), within 0.1 s of the first 20 bar valve swing plus that swing's build-up."""
    r = next(x for x in rows if x["fault"] == "pressure stuck FR")
    assert r["dtcs"] and r["dtcs"][0].startswith("C0132-"), r["dtcs"]
    assert r["detection_ms"] is not None and r["detection_ms"] <= 250.0, r


@pytest.mark.slow
def test_docs_reliability_fault_table_is_current(rows: list[dict[str, Any]]) -> None:
    assert bench_faults.doc_block() == bench_faults.render(rows), \
        "docs/reliability.md's fault table is stale: run python -m bench.faults"


# ---------------------------------------------------------------------------------- the bus-flood model
def test_bus_capacity_is_the_dbcs_bitrate_with_worst_case_frame_lengths() -> None:
    from plant_sim.faults import BusArbiter

    a = BusArbiter(1e-3)
    assert a.bitrate_bps == 1_000_000  # BA_ "Baudrate" 1000000 (by hand from dbc/abs_piezo.dbc)
    assert a.bits_per_period == pytest.approx(1000.0)
    assert a.flood_bits == 135  # 55 + 10 x 8 bytes (can-utils canframelen.h worst case)
    # ECU frames (by hand): ABS_PiezoCmd 8 B / 1 ms, ABS_Status 8 B / 10 ms, ABS_StatusDtc 8 B / 10 ms,
    # ABS_Diag 8 B / 20 ms -> 135 + 13.5 + 13.5 + 6.75 bits per ms
    assert dict(a.ecu_load) == pytest.approx({0x010: 135.0, 0x100: 13.5, 0x101: 13.5, 0x300: 6.75})


def _plant_period(k: int) -> list[tuple[int, bytes, int]]:
    """The plant's frames of period k (IDs, DLCs and cycles by hand from the DBC; payload irrelevant)."""
    out = [(0x020, bytes(8), 8)]
    out.append((0x030, bytes(6), 6) if k % 2 == 0 else (0x031, bytes(6), 6))
    if k % 5 == 0:
        out.append((0x040, bytes(6), 6))
    if k % 10 == 0:
        out += [(0x080, bytes(8), 8), (0x081, bytes(6), 6)]
    return out


@pytest.mark.parametrize(("n_flood", "starved"), [(4, False), (5, True)])
def test_a_flood_starves_the_plant_only_beyond_the_bus_capacity(n_flood: int, starved: bool) -> None:
    """Plant frames need 135 + 115 + 115/5 + (135 + 115)/10 = 298 bits/ms, the ECU's command 135: a flood of
    4 x 135 bits/ms leaves 325 (frames wait, none is lost), one of 5 leaves 190 and the highest IDs starve."""
    from plant_sim.faults import BusArbiter

    a = BusArbiter(1e-3)
    sent: dict[int, int] = {}
    lost = 0
    for k in range(1000):
        out, n_sent, n_lost = a.arbitrate(_plant_period(k), 0x001, n_flood)
        assert n_sent == n_flood  # the lowest ID always wins
        lost += n_lost
        for f in out:
            sent[f[0]] = sent.get(f[0], 0) + 1
    if starved:
        assert lost > 0 and sent.get(0x081, 0) < 10 and sent.get(0x040, 0) < 100
        assert sent[0x020] >= 990  # the highest-priority plant frame still gets through
    else:
        assert lost == 0 and sent == {0x020: 1000, 0x030: 500, 0x031: 500, 0x040: 200, 0x080: 100, 0x081: 100}


@pytest.mark.slow
@pytest.mark.skipif(not ecu_backend.available(), reason=ecu_backend.unavailable_reason())
def test_the_fault_table_is_the_same_on_both_node_backends(rows: list[dict[str, Any]]) -> None:
    """Every case on the other node backend (the Python node where the C one ran, and back): the same row,
    detection and safe times, DTCs, modes, distances, voltages, field for field."""
    assert {r["backend"] for r in rows} == {ecu_backend.BACKEND}
    other = "python" if ecu_backend.BACKEND == "c" else "c"
    others = [bench_faults.run_case(name, f, ecu_backend=other) for name, f in bench_faults.CASES]
    assert {r["backend"] for r in others} == {other}
    for a, b in zip(rows, others, strict=True):
        assert {k: v for k, v in a.items() if k not in ("backend", "wall_s")} == \
            {k: v for k, v in b.items() if k not in ("backend", "wall_s")}, a["fault"]
    assert bench_faults.table(rows) == bench_faults.table(others)
