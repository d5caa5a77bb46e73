"""The DBC contract: strict load, completeness of every message and signal, ID plan, SNA and Data IDs."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import cantools
import pytest

from dbc import DBC_PATH, load_database
from dbc.codec import message_attribute

DB = load_database()
NODES = {"ABS_ECU", "PIEZO_AMP", "WSS", "VEH_SENS", "SIM_HARNESS"}
# Sensor signals that can fail and therefore must reserve an SNA raw value.
SNA_SIGNALS = [
    *(f"WhlSpd_{w}" for w in ("FL", "FR", "RL", "RR")),
    *(f"BrkPrs_{w}" for w in ("FL", "FR", "RL", "RR")),
    *(f"PzMeasVolt_{w}" for w in ("FL", "FR", "RL", "RR")),
    *(f"PzFault_{w}" for w in ("FL", "FR", "RL", "RR")),
    "VehAccLong", "MstCylPrs", "BrkPedalSw", "PzAmpState", "PzHvRailVolt", "PzAmpTemp", "VehSpdEst",
]
SIGNALS = {s.name: (m, s) for m in DB.messages for s in m.signals}


def test_strict_load_and_ascii() -> None:
    DBC_PATH.read_bytes().decode("ascii")
    db = cantools.database.load_file(str(DBC_PATH), strict=True)
    assert {n.name for n in db.nodes} == NODES
    assert load_database() is load_database()  # cached


def test_bus_attributes() -> None:
    assert DB.dbc.attributes["Baudrate"].value == 1_000_000
    assert DB.dbc.attributes["BusType"].value == "CAN"
    assert all(not m.is_extended_frame and not m.is_fd for m in DB.messages)


@pytest.mark.parametrize("msg", DB.messages, ids=lambda m: m.name)
def test_message_complete(msg: cantools.database.can.Message) -> None:
    assert msg.cycle_time and msg.cycle_time > 0
    assert msg.send_type in ("Cyclic", "CyclicIfActive", "CyclicAndSpontan")
    assert len(msg.senders) == 1 and msg.senders[0] in NODES
    assert msg.comment
    receivers = set().union(*(s.receivers for s in msg.signals))
    assert receivers and receivers <= NODES and msg.senders[0] not in receivers
    assert all(set(s.receivers) == receivers for s in msg.signals)  # whole frame goes to the same nodes


@pytest.mark.parametrize("name", sorted(SIGNALS))
def test_signal_complete(name: str) -> None:
    _, sig = SIGNALS[name]
    assert sig.unit, "unit"
    assert sig.comment, "comment"
    assert sig.minimum is not None and sig.maximum is not None and sig.minimum < sig.maximum
    assert sig.byte_order == "little_endian"
    assert sig.raw_initial is not None
    initial = sig.raw_initial * sig.scale + sig.offset  # .initial is a NamedSignalValue for enums
    assert sig.minimum <= initial <= sig.maximum, "GenSigStartValue inside [min, max]"
    assert len(name) <= 32


def test_signal_names_unique_across_file() -> None:
    names = [s.name for m in DB.messages for s in m.signals]
    assert len(names) == len(set(names))


def test_id_plan() -> None:
    ids = {m.name: m.frame_id for m in DB.messages}
    assert ids["ABS_PiezoCmd"] == min(ids.values())
    fast = [m.frame_id for m in DB.messages if m.frame_id < 0x700 and m.cycle_time <= 5]
    slow = [m.frame_id for m in DB.messages if m.frame_id < 0x700 and m.cycle_time > 5]
    assert max(fast) < min(slow), "command and sensor frames win arbitration over status/diagnostics"
    assert ids["ABS_Diag"] > max(i for n, i in ids.items() if n.startswith(("ABS_Status", "PIEZO_")))
    for m in DB.messages:
        is_harness = m.senders == ["SIM_HARNESS"]
        assert is_harness == (0x700 <= m.frame_id <= 0x7FF) == m.name.startswith("SIM_")
        if is_harness:
            assert "not a vehicle message" in m.comment


@pytest.mark.parametrize("name", SNA_SIGNALS)
def test_sna_reserved_outside_range(name: str) -> None:
    _, sig = SIGNALS[name]
    sna = [raw for raw, label in sig.choices.items() if str(label) == "SNA"]
    assert len(sna) == 1
    raw = sna[0]
    full = (1 << sig.length) - 1
    assert raw == (-(1 << (sig.length - 1)) if sig.is_signed else full), "all ones / most negative code"
    if sig.choices and len(sig.choices) == 1:  # numeric signal: SNA must not be a valid physical value
        phys = raw * sig.scale + sig.offset
        assert not sig.minimum <= phys <= sig.maximum


def test_e2e_layout_and_unique_data_ids() -> None:
    ids = []
    for m in DB.messages:
        profile = message_attribute(m, "E2E_Profile", "NONE")
        if m.senders != ["SIM_HARNESS"] and m.name != "ABS_Diag":
            assert profile == "P11C", m.name
        if profile != "P11C":
            continue
        data_id = message_attribute(m, "E2E_DataID", -1)
        assert isinstance(data_id, int) and 0 < data_id <= 0xFFF
        ids.append(data_id)
        lay = [(s.name, s.start, s.length) for s in m.signals[:3]]
        assert lay == [(f"{m.name}_CRC", 0, 8), (f"{m.name}_CNT", 8, 4), (f"{m.name}_DataIDNib", 12, 4)]
        assert m.get_signal_by_name(f"{m.name}_CNT").maximum == 14
    assert len(ids) == len(set(ids)) == 9
    assert len({i >> 8 for i in ids}) == len(ids), "distinct high nibbles catch mis-routed frames early"


def test_required_resolutions() -> None:
    def sig(n: str) -> cantools.database.can.Signal:
        return SIGNALS[n][1]

    assert sig("PzCmdVolt_FL").scale <= 0.5 and sig("PzCmdVolt_FL").is_signed
    assert sig("PzCmdVolt_FL").minimum == -350 and sig("PzCmdVolt_FL").maximum == 350
    assert sig("WhlSpd_FL").scale <= 0.005 and sig("WhlSpd_FL").maximum >= 300
    assert sig("BrkPrs_FL").scale == 0.1 and sig("BrkPrs_FL").maximum >= 250
    assert sig("MstCylPrs").scale == sig("BrkPrs_FL").scale
    assert sig("VehAccLong").scale <= 0.01 and sig("VehAccLong").minimum <= -20
    assert sig("PzMeasVolt_FL").scale == sig("PzCmdVolt_FL").scale
    assert sig("SimVehSpd").scale <= 0.001
    assert sig("SimSlipRate_FL").scale <= 0.0005 and sig("SimSlipRate_FL").is_signed
    assert sig("LastDtc").length == 24 and sig("LastDtcStatus").length == 8
    modes = {k: str(v) for k, v in sig("EcuMode").choices.items()}
    assert modes == {0: "INIT", 1: "ACTIVE", 2: "DEGRADED", 3: "PASSIVE", 4: "FAILSAFE"}
    assert str(sig("VlvMode_FL").choices[0]) == "PASS_THROUGH" and sig("VlvMode_FL").raw_initial == 0


def test_bus_load_budget() -> None:
    from bench.busload import DEFAULT_BITRATE, frame_bits_worst_case, main, schedule

    assert frame_bits_worst_case(8) == 135 and frame_bits_worst_case(0) == 55
    default = schedule(DB, DEFAULT_BITRATE, include_sim=False)
    assert DEFAULT_BITRATE == 1_000_000
    assert default["load_percent"] <= 50.0
    assert "SIM_TruthSpeed" not in {r["name"] for r in default["messages"]}
    with_sim = schedule(DB, DEFAULT_BITRATE, include_sim=True)
    assert with_sim["load_percent"] > default["load_percent"]
    assert schedule(DB, 500_000, include_sim=False)["load_percent"] > 50.0  # why 1 Mbit/s
    assert main([]) == 0


def test_docs_can_md_is_current() -> None:
    from dbc.gen_docs import DOC_PATH, render

    text = DOC_PATH.read_text(encoding="utf-8")
    assert render(text) == text, "docs/can.md is stale: run python -m dbc.gen_docs"


_NOT_SOURCES = shutil.ignore_patterns(".git", ".venv", "build", "dist", "out", "*.egg-info", "__pycache__",
                                     "*.so", ".hypothesis", ".pytest_cache", ".ruff_cache")


def test_installed_wheel_carries_the_dbc_the_c_sources_and_the_compiled_codec(tmp_path: Path) -> None:
    """Build the wheel from a clean copy of the tree, unpack it and use it with nothing of the checkout on
    the path (``-S``: no .pth files, so not the editable install either): DBC found, C codec imported."""
    repo = Path(__file__).resolve().parents[1]
    src = tmp_path / "src"
    shutil.copytree(repo, src, ignore=_NOT_SOURCES)  # no stale build/ or .so can leak into the wheel
    wheels = tmp_path / "wheels"
    cmd = [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels), str(src)]
    build = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stderr[-2000:]
    (wheel,) = wheels.glob("piezo_abs-*.whl")
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as z:
        z.extractall(site)
    names = {p.relative_to(site).as_posix() for p in site.rglob("*") if p.is_file()}
    shipped = {"dbc/abs_piezo.dbc", "dbc/c/abs_e2e.c", "dbc/c/abs_e2e.h", "dbc/_ccodec.c", "dbc/_ccodec.pyi"}
    assert shipped <= names
    compiler = shutil.which("gcc") is not None
    assert any(n.startswith("dbc/_ccodec.") and n.endswith(".so") for n in names) == compiler
    deps = [p for p in sys.path if p.endswith("site-packages")]  # cantools & co., without their .pth files
    probe = ("import sys; sys.path[:0] = sys.argv[1:]; import dbc, dbc.codec as c; "
             "db = dbc.load_database(); m = c._ccodec; "
             "print(dbc.__file__, dbc.DBC_PATH, m.__file__ if m else '-', len(db.messages), c.BACKEND)")
    run = subprocess.run([sys.executable, "-S", "-c", probe, str(site), *deps], capture_output=True,
                         text=True, cwd=tmp_path, timeout=120)
    assert run.returncode == 0, run.stderr
    init, dbc_path, ext, n_messages, backend = run.stdout.split()
    assert Path(init).is_relative_to(site) and Path(dbc_path).is_relative_to(site)
    assert int(n_messages) == len(DB.messages)
    assert backend == ("c" if compiler else "python")
    if compiler:
        assert Path(ext).is_relative_to(site)
