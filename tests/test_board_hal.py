"""The integrated board's side of the node's HAL (tools/board/firmware/board_hal.c over
controller/c/abs_hal.h), built for the host with gcc and driven through ctypes.

What is checked is the contract abs_hal.h writes down for a board: the piezo outputs go through the
amplifier's own safety logic (a node that stops calling abs_hal_piezo_write() gets PASS_THROUGH and
discharged stacks after the 50 ms command timeout, across the clock's wrap), the discharge request takes
effect at once, the output limit holds, and CAN transmit reports a full mailbox set and bus-off instead of
blocking, with recovery started only from bus-off.  The M4F compile and MISRA check are in
tests/test_board.py.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GCC = shutil.which("gcc")
INCLUDES = [ROOT / "controller" / "c", ROOT / "common" / "c", ROOT / "piezo_amp" / "c",
            ROOT / "dbc" / "c", ROOT / "tools" / "board" / "firmware"]
SOURCES = [ROOT / "tools" / "board" / "firmware" / "board_hal.c", ROOT / "piezo_amp" / "c" / "amp_safety.c",
           ROOT / "dbc" / "c" / "abs_e2e.c"]
PASS_THROUGH, MODULATE = 0, 1
TX_OK, TX_FULL, TX_BUS_OFF = 0, 1, 2
CAN_ACTIVE, CAN_BUS_OFF, CAN_RECOVERING = 0, 3, 4

pytestmark = pytest.mark.skipif(GCC is None, reason="gcc not found on PATH; the board HAL is not checked")


class PiezoCmd(ctypes.Structure):
    _fields_ = [("voltage_v", ctypes.c_float * 4), ("mode", ctypes.c_int * 4), ("discharge", ctypes.c_bool)]


class CanStatus(ctypes.Structure):
    _fields_ = [("state", ctypes.c_int), ("tec", ctypes.c_uint8), ("rec", ctypes.c_uint8),
                ("bus_off_count", ctypes.c_uint32), ("rx_overruns", ctypes.c_uint32)]


class Frame(ctypes.Structure):
    _fields_ = [("id", ctypes.c_uint32), ("timestamp_us", ctypes.c_uint32), ("dlc", ctypes.c_uint8),
                ("data", ctypes.c_uint8 * 8)]


class Hal:
    def __init__(self, so: ctypes.CDLL) -> None:
        self.so = so
        so.abs_hal_piezo_write.argtypes = [ctypes.POINTER(PiezoCmd)]
        so.abs_hal_can_send.argtypes = [ctypes.POINTER(Frame)]
        so.abs_hal_can_send.restype = ctypes.c_int
        so.abs_hal_time_us.restype = ctypes.c_uint32
        so.board_hal_init()

    def at(self, now_us: int) -> None:
        ctypes.c_uint32.in_dll(self.so, "board_hal_time_us").value = now_us % (1 << 32)

    def write(self, volts: list[float], modes: list[int], discharge: bool = False) -> None:
        cmd = PiezoCmd((ctypes.c_float * 4)(*volts), (ctypes.c_int * 4)(*modes), discharge)
        self.so.abs_hal_piezo_write(ctypes.byref(cmd))

    def outputs(self) -> tuple[list[float], list[bool], bool]:
        dac = list((ctypes.c_float * 4).in_dll(self.so, "board_hal_dac_v"))
        mod = list((ctypes.c_bool * 4).in_dll(self.so, "board_hal_modulate"))
        return dac, mod, ctypes.c_bool.in_dll(self.so, "board_hal_enable").value


@pytest.fixture
def hal(tmp_path: Path) -> Hal:
    out = tmp_path / "libboardhal.so"
    subprocess.run([GCC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Wconversion", "-Wdouble-promotion",
                    "-pedantic", "-Werror", "-ffp-contract=off", "-DAMP_SAFETY_REAL_FLOAT",
                    *(f"-I{d}" for d in INCLUDES), "-shared", "-fPIC", *map(str, SOURCES), "-o", str(out)],
                   check=True)
    return Hal(ctypes.CDLL(str(out)))


@pytest.mark.parametrize("start_us", [0, (1 << 32) - 20_000])
def test_a_node_that_stops_writing_gets_the_safe_state(hal: Hal, start_us: int) -> None:
    hal.at(start_us)
    hal.so.board_hal_init()
    for k in range(20):
        hal.at(start_us + k * 1000)
        hal.write([100.0, -50.0, 400.0, 0.25], [MODULATE, MODULATE, PASS_THROUGH, MODULATE])
        hal.so.board_hal_amp_tick()
        dac, mod, enabled = hal.outputs()
        assert enabled and dac == [100.0, -50.0, 350.0, 0.25] and mod == [True, True, False, True]
    last = start_us + 19 * 1000
    for dt in range(1000, 52_000, 1000):
        hal.at(last + dt)
        hal.so.board_hal_amp_tick()
        assert hal.outputs()[2] is (dt <= 50_000), dt
    dac, mod, enabled = hal.outputs()
    assert not enabled and mod == [False] * 4


def test_discharge_request_disables_at_once(hal: Hal) -> None:
    hal.at(1000)
    hal.write([10.0] * 4, [MODULATE] * 4)
    hal.so.board_hal_amp_tick()
    assert hal.outputs()[2]
    hal.write([10.0] * 4, [MODULATE] * 4, discharge=True)
    hal.so.board_hal_amp_tick()
    assert hal.outputs()[1:] == ([False] * 4, False)


def test_can_send_never_blocks(hal: Hal) -> None:
    f = Frame(id=0x010, dlc=8)
    assert [hal.so.abs_hal_can_send(ctypes.byref(f)) for _ in range(4)] == [TX_OK, TX_OK, TX_OK, TX_FULL]
    can = CanStatus.in_dll(hal.so, "board_hal_can")
    hal.so.abs_hal_can_recover()  # not bus-off: nothing to recover
    assert can.state == CAN_ACTIVE and ctypes.c_uint32.in_dll(hal.so, "board_hal_recover_requests").value == 0
    can.state = CAN_BUS_OFF
    ctypes.c_uint32.in_dll(hal.so, "board_hal_mailbox_used").value = 0
    assert hal.so.abs_hal_can_send(ctypes.byref(f)) == TX_BUS_OFF
    hal.so.abs_hal_can_recover()
    assert can.state == CAN_RECOVERING and hal.so.abs_hal_can_send(ctypes.byref(f)) == TX_BUS_OFF
    got = CanStatus()
    hal.so.abs_hal_can_status(ctypes.byref(got))
    assert got.state == CAN_RECOVERING
