"""Expected supervision behaviour, written by hand from the DBC and docs/reliability.md (not from the code).

The supervisor's own tables (``COM_SLOTS``, ``FAULT_TABLE``, ``timeout_for_cycle_s``) are what these pin: a
test that derived its expectation from them would follow any change of the code. Used by
test_supervision_spec.py, test_fault_kinds.py and test_safety.py.
"""

from __future__ import annotations

from typing import Final

#: message -> (frame id, GenMsgCycleTime ms, timeout ms = max(4 cycles, 10 ms), slot n of its U110n DTCs)
SUPERVISED: Final[dict[str, tuple[int, int, int, int]]] = {
    "PIEZO_BrakePressure": (0x020, 1, 10, 0),
    "WSS_WhlSpdFront": (0x030, 2, 10, 1),
    "WSS_WhlSpdRear": (0x031, 2, 10, 2),
    "VEH_Sensors": (0x040, 5, 20, 3),
    "PIEZO_AmpStatus": (0x080, 10, 40, 4),
    "PIEZO_AmpFault": (0x081, 10, 40, 5),
}
#: harness frames the ECU reads but whose loss is no fault (not vehicle messages)
NOT_SUPERVISED: Final = ("SIM_Control", "SIM_TruthSpeed", "SIM_TruthSlipRate")

WHEEL_DTC: Final = {"WSS": ("C0035", "C0040", "C0045", "C0050"), "PRS": ("C0131", "C0132", "C0133", "C0134"),
                    "AMP": ("C1001", "C1002", "C1003", "C1004")}
#: FaultKind name -> (reaction, latched until restart, DTC prefix per index, failure-type byte); the fault
#: table of docs/reliability.md. Prefixes: a 4-tuple per wheel FL..RR, "U110n" per message slot, or one code.
FAULTS: Final[dict[str, tuple[str, bool, tuple[str, ...] | str, str]]] = {
    "COM_TIMEOUT": ("PASSIVE", False, "U110n", "87"),
    "COM_E2E": ("PASSIVE", False, "U110n", "83"),
    "COM_COUNTER": ("PASSIVE", False, "U110n", "82"),
    "WSS_SIGNAL": ("WHEEL", False, WHEEL_DTC["WSS"], "29"),
    "WSS_ERRATIC": ("WHEEL", True, WHEEL_DTC["WSS"], "0F"),
    "WSS_DROPOUT": ("WHEEL", True, WHEEL_DTC["WSS"], "18"),
    "WSS_SPREAD": ("WHEEL", True, WHEEL_DTC["WSS"], "64"),
    "PRS_SIGNAL": ("WHEEL", False, WHEEL_DTC["PRS"], "29"),
    "PRS_PLAUSIBILITY": ("WHEEL", True, WHEEL_DTC["PRS"], "64"),
    "PRS_STUCK": ("WHEEL", True, WHEEL_DTC["PRS"], "26"),
    "MC_SIGNAL": ("PASSIVE", False, "C0136", "29"),
    "ACC_SIGNAL": ("SENSOR", False, "C0190", "29"),
    "AMP_TRACKING": ("WHEEL", True, WHEEL_DTC["AMP"], "92"),
    "AMP_OPEN_LOAD": ("WHEEL", True, WHEEL_DTC["AMP"], "13"),
    "AMP_SHORT": ("FAILSAFE", True, WHEEL_DTC["AMP"], "11"),
    "AMP_DEGRADED": ("WHEEL", True, WHEEL_DTC["AMP"], "1C"),
    "DEADLINE": ("FAILSAFE", True, "C1100", "47"),
    "INTERNAL": ("FAILSAFE", True, "C1100", "49"),
    "CAN_ERROR_PASSIVE": ("WARNING", False, "U0001", "8F"),
    "CAN_BUS_OFF": ("PASSIVE", False, "U0001", "88"),
    "WATCHDOG_RESET": ("FAILSAFE", True, "C1101", "47"),
}
#: PzFault_* value table of the DBC (PIEZO_AmpFault) -> FaultKind it raises (None: no fault)
AMP_CODES: Final[dict[int, str | None]] = {
    0: None,  # OK
    1: "AMP_OPEN_LOAD",  # OPEN_LOAD
    2: "AMP_SHORT",  # SHORT
    3: "AMP_SHORT",  # OVER_CURRENT
    4: "AMP_DEGRADED",  # OVER_TEMP
    5: "AMP_DEGRADED",  # SATURATION
    6: "AMP_DEGRADED",  # TRACKING_ERROR
    15: "AMP_DEGRADED",  # SNA (diagnosis not available)
}
#: EcuMode value table of the DBC
MODE: Final = {"INIT": 0, "ACTIVE": 1, "DEGRADED": 2, "PASSIVE": 3, "FAILSAFE": 4}


def dtc_text(kind: str, index: int = 0) -> str:
    """Expected DTC of ``kind`` for wheel / message slot ``index``, e.g. ``dtc_text("WSS_DROPOUT", 0)``."""
    _, _, prefix, ft = FAULTS[kind]
    if prefix == "U110n":
        return f"U{0x1100 + index:04X}-{ft}"
    if isinstance(prefix, tuple):
        return f"{prefix[index]}-{ft}"
    return f"{prefix}-{ft}"
