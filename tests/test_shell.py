"""ECU I/O shell: decode + E2E into Inputs, validity (timeout, SNA), safe start, encode of the ECU frames."""

from __future__ import annotations

import math

import pytest

from controller.core.params import ROAD_CALIBRATIONS, Road
from controller.core.types import Mode
from controller.io.shell import SLOT_PRESSURE, EcuShell
from controller.runtime import EcuConfig, EcuNode
from controller.safety.rx import TIMEOUT_MIN_S, timeout_for_cycle_s
from dbc import load_database
from dbc.codec import Codec

DB = load_database()
MS = 1_000_000
#: every test once on the Python node and once on the board's C node (tests/conftest.py)
pytestmark = pytest.mark.usefixtures("ecu_backend")


def new_shell() -> EcuShell:
    """A shell on its own: EcuShell on the Python backend, the C node's shell (abs_shell_t) on the C one."""
    node = EcuNode(EcuConfig(), Codec(DB))
    return node.shell if node.backend == "c" else EcuShell(Codec(DB))


class Sender:
    """The plant side: its own codec (own E2E counters), frames as bytes."""

    def __init__(self) -> None:
        self.codec = Codec(DB)

    def frame(self, name: str, **signals: float) -> tuple[int, bytes, int]:
        m = self.codec.message(name)
        for k, v in signals.items():
            m.values[m.index(k)] = v
        if m.pack_protected is not None:
            m.pack_protected(m.values, m.buf)
        else:
            m.pack(m.values, m.buf)
        return m.frame_id, bytes(m.buf), m.length


def full_set(tx: Sender, speed_radps: float = 30.0, prs_bar: float = 10.0) -> list[tuple[int, bytes, int]]:
    return [
        tx.frame("VEH_Sensors", VehAccLong=-1.0, MstCylPrs=100.0, BrkPedalSw=1),
        tx.frame("WSS_WhlSpdFront", WhlSpd_FL=speed_radps, WhlSpd_FR=speed_radps),
        tx.frame("WSS_WhlSpdRear", WhlSpd_RL=speed_radps, WhlSpd_RR=speed_radps),
        tx.frame("PIEZO_BrakePressure", BrkPrs_FL=prs_bar, BrkPrs_FR=prs_bar, BrkPrs_RL=prs_bar,
                 BrkPrs_RR=prs_bar),
    ]


def decoded_cmd(node: EcuNode) -> dict[str, float]:
    return DB.decode_message("ABS_PiezoCmd", bytes(node.shell.cmd.buf), decode_choices=False)


def is_safe(cmd: dict[str, float]) -> bool:
    return all(cmd[f"PzCmdVolt_{w}"] == 0 and cmd[f"VlvMode_{w}"] == 0 for w in ("FL", "FR", "RL", "RR"))


def test_decode_converts_units_and_sets_valid() -> None:
    shell, tx = new_shell(), Sender()
    for f in full_set(tx, 25.0, 12.5):
        assert shell.on_frame(*f, 0) >= 0
    assert shell.refresh(0)
    inp = shell.inputs
    assert list(inp.wheel_speed_radps) == [25.0] * 4
    assert list(inp.brake_pressure_pa) == [12.5e5] * 4  # bar on the wire, Pa in the core
    assert inp.master_pressure_pa == 100.0e5 and inp.master_valid == 1 and inp.pedal_pressed == 1
    assert inp.accel_mps2 == -1.0 and inp.accel_valid == 1
    assert list(inp.wheel_speed_valid) == [1] * 4 and list(inp.pressure_valid) == [1] * 4


def test_corrupted_frame_is_rejected_and_not_applied() -> None:
    shell, tx = new_shell(), Sender()
    for f in full_set(tx, 20.0):
        shell.on_frame(*f, 0)
    fid, data, dlc = tx.frame("WSS_WhlSpdFront", WhlSpd_FL=5.0, WhlSpd_FR=5.0)
    bad = bytearray(data)
    bad[0] ^= 0xFF  # CRC
    shell.on_frame(fid, bytes(bad), dlc, MS)
    assert shell.inputs.wheel_speed_radps[0] == 20.0
    assert shell.frames_rejected == 1
    assert shell.on_frame(fid, data[:4], 4, MS) >= 0  # wrong DLC
    assert shell.frames_rejected == 2


def test_sna_invalidates_only_that_wheel() -> None:
    shell, tx = new_shell(), Sender()
    for f in full_set(tx):
        shell.on_frame(*f, 0)
    shell.on_frame(*tx.frame("WSS_WhlSpdFront", WhlSpd_FL=math.nan, WhlSpd_FR=30.0), MS)
    assert not shell.refresh(MS)
    assert list(shell.inputs.wheel_speed_valid) == [0, 1, 1, 1]


def test_timeout_from_dbc_cycle_time() -> None:
    shell, tx = new_shell(), Sender()
    for f in full_set(tx):
        shell.on_frame(*f, 0)
    t_prs = timeout_for_cycle_s(0.001)
    assert t_prs == TIMEOUT_MIN_S
    assert shell.refresh(int(t_prs * 1e9))
    assert not shell.refresh(int(t_prs * 1e9) + 1)
    assert list(shell.inputs.pressure_valid) == [0] * 4
    # VEH_Sensors (5 ms cycle) lives longer: 4 cycles = 20 ms
    assert shell.inputs.master_valid == 1
    shell.refresh(int(0.020e9) + 1)
    assert shell.inputs.master_valid == 0 and shell.inputs.pedal_pressed == 0


def test_clean_start_safe_until_all_inputs_valid() -> None:
    node, tx = EcuNode(EcuConfig(), Codec(DB)), Sender()
    frames = full_set(tx)
    for f in frames[:2]:  # no rear wheel speeds yet, no pressures
        node.on_frame(*f, 0)
    node.cycle(0)
    assert not node.started and node.mode == Mode.INIT and is_safe(decoded_cmd(node))
    for f in frames[2:]:
        node.on_frame(*f, MS)
    node.cycle(MS)
    assert node.started and node.mode == Mode.ACTIVE


def test_stop_commands_safe_state_and_discharge() -> None:
    node, tx = EcuNode(EcuConfig(), Codec(DB)), Sender()
    for k in range(30):
        for f in full_set(tx, 30.0, 100.0):
            node.on_frame(*f, k * MS)
        node.cycle(k * MS)
    node.cycle(30 * MS, stopping=True)
    first = decoded_cmd(node)
    assert all(first[f"VlvMode_{w}"] == 0 for w in ("FL", "FR", "RL", "RR"))  # pass-through at once ...
    assert all(abs(first[f"PzCmdVolt_{w}"]) <= 350.0 - 200.0 for w in ("FL", "FR", "RL", "RR"))  # ... slewed
    node.cycle(31 * MS, stopping=True)
    assert is_safe(decoded_cmd(node))  # 0 V after at most 350 / 200 periods
    st = DB.decode_message("ABS_Status", bytes(node.shell.status.buf), decode_choices=False)
    assert st["PzDischReq"] == 1 and st["EcuMode"] == Mode.PASSIVE and st["WarnLamp"] == 1


def test_sim_control_selects_calibration_before_start() -> None:
    node, tx = EcuNode(EcuConfig(), Codec(DB)), Sender()
    node.on_frame(*tx.frame("SIM_Control", SimRunState=2, SimSurface=int(Road.WET_JENNITE), SimSensingMode=0,
                            SimInitSpeed=20.0, SimCustomMu=0.3), 0)
    node.cycle(0)
    assert node.params.road == ROAD_CALIBRATIONS[Road.WET_JENNITE] and node.params.ideal_sensing
    pinned = EcuNode(EcuConfig(road=Road.DRY_ASPHALT, sensing="realistic"), Codec(DB))
    pinned.on_frame(*tx.frame("SIM_Control", SimSurface=int(Road.WET_JENNITE), SimSensingMode=0), 0)
    pinned.cycle(0)
    assert pinned.params.road == ROAD_CALIBRATIONS[Road.DRY_ASPHALT] and not pinned.params.ideal_sensing


def test_status_counters_saturate_and_e2e_is_valid() -> None:
    node = EcuNode(EcuConfig(), Codec(DB))
    node.deadline_misses, node.overruns = 5000, 4096
    node.cycle(0)
    rx = Codec(DB).message("ABS_Status")
    assert rx.unpack(bytes(node.shell.status.buf), rx.length, rx.values) in (0x00, 0x04)
    st = DB.decode_message("ABS_Status", bytes(node.shell.status.buf), decode_choices=False)
    assert st["DlMissCnt"] == 4095 and st["OverrunCnt"] == 4095


def test_trigger_is_the_pressure_frame() -> None:
    shell, tx = new_shell(), Sender()
    assert shell.on_frame(*full_set(tx)[-1], 0) == SLOT_PRESSURE
    assert shell.on_frame(0x7FF, b"\0" * 8, 8, 0) == -1


@pytest.mark.parametrize("period_s", [1e-3, 2e-3])
def test_status_cadence_follows_dbc_cycle(period_s: float) -> None:
    node = EcuNode(EcuConfig(period_s=period_s), Codec(DB))
    sent = []
    for k in range(40):
        node.cycle(int(k * period_s * 1e9))
        sent.append(sum(1 for i in range(node.n_tx) if node.tx[i].name == "ABS_Status"))
    per = round(0.010 / period_s)
    assert sum(sent) == 40 // per and all(sent[k] == (1 if k % per == 0 else 0) for k in range(40))


def test_shell_hot_path_does_not_grow_memory() -> None:
    """on_frame + cycle (decode, validity, core step, encode) keep no new objects (tracemalloc)."""
    import gc
    import tracemalloc

    node, tx = EcuNode(EcuConfig(), Codec(DB)), Sender()
    sets = [full_set(tx, 30.0 - 0.001 * k, 50.0) for k in range(3000)]  # frames built before measuring
    for k in range(500):
        for f in sets[k]:
            node.on_frame(*f, k * MS)
        node.cycle(k * MS)
    gc.collect()
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for k in range(500, 3000):
        for f in sets[k]:
            node.on_frame(*f, k * MS)
        node.cycle(k * MS)
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    grown = sum(s.size_diff for s in after.compare_to(before, "filename")
                if "controller" in s.traceback[0].filename or "dbc" in s.traceback[0].filename)
    assert grown < 1024, grown
