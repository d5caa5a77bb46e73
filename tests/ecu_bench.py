"""A bench for the ECU node in one process: plant traffic per DBC cycle time, the ECU's frames decoded.

Not a test module: the supervision tests (test_supervision_spec.py, test_fault_kinds.py) drive an
:class:`controller.runtime.EcuNode` through it. Every period ``k`` (1 ms) the due frames of the received
messages are packed with their own E2E counters (``Codec``), optionally dropped or replaced, fed to the node,
then the node runs one cycle; the ECU's ``ABS_PiezoCmd`` / ``ABS_Status`` / ``ABS_StatusDtc`` are decoded with
cantools (not the project's codec) so the assertions read what a bus tool reads.

Two scenes: ``BRAKING`` (driver braking at 100 bar, both front wheels slipping so their channels modulate, the
amplifier echoing the commanded voltage) and ``ROLLING`` (no braking, all wheels at 60 rad/s).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

from controller.core.types import Mode
from controller.io.shell import RX_MESSAGES
from controller.runtime import EcuConfig, EcuNode
from dbc import load_database
from dbc.codec import Codec, MessageCodec

DB = load_database()
MS = 1_000_000
WHEELS = ("FL", "FR", "RL", "RR")
Frame = tuple[int, bytes, int]
#: (message name, period k, make_frame) -> frame to send instead, or None to drop it
Mutator = Callable[[str, int, Callable[[], Frame]], Frame | None]

_HARNESS = {
    "PIEZO_AmpFault": {"PzHvRailVolt": 400.0, "PzAmpTemp": 40.0},
    "SIM_Control": {"SimRunState": 2.0, "SimSensingMode": 0.0, "SimInitSpeed": 18.0, "SimCustomMu": 1.0},
    "SIM_TruthSpeed": {"SimVehSpd": 18.0},
    "SIM_TruthSlipRate": {},
    "PIEZO_AmpStatus": {"PzAmpState": 2.0},
}
ROLLING: dict[str, dict[str, float]] = {
    **_HARNESS,
    "PIEZO_BrakePressure": {f"BrkPrs_{w}": 0.0 for w in WHEELS},
    "WSS_WhlSpdFront": {"WhlSpd_FL": 60.0, "WhlSpd_FR": 60.0},
    "WSS_WhlSpdRear": {"WhlSpd_RL": 60.0, "WhlSpd_RR": 60.0},
    "VEH_Sensors": {"VehAccLong": 0.0, "MstCylPrs": 0.0, "BrkPedalSw": 0.0},
}
BRAKING: dict[str, dict[str, float]] = {
    **_HARNESS,
    "PIEZO_BrakePressure": {f"BrkPrs_{w}": 80.0 for w in WHEELS},
    "WSS_WhlSpdFront": {"WhlSpd_FL": 45.0, "WhlSpd_FR": 45.0},
    "WSS_WhlSpdRear": {"WhlSpd_RL": 60.0, "WhlSpd_RR": 60.0},
    "VEH_Sensors": {"VehAccLong": -8.0, "MstCylPrs": 100.0, "BrkPedalSw": 1.0},
}
#: what makes the codec send a signal's SNA raw code: NaN (finite values are clamped to the DBC range)
SNA = {"WhlSpd": float("nan"), "BrkPrs": float("nan"), "MstCylPrs": float("nan"), "VehAccLong": float("nan"),
       "PzMeasVolt": float("nan"), "PzFault": 15.0}


def pack_frame(m: MessageCodec) -> Frame:
    """Pack codec message ``m`` with its current ``values`` (protected ones with the next E2E counter)."""
    if m.pack_protected is not None:
        m.pack_protected(m.values, m.buf)
    else:
        m.pack(m.values, m.buf)
    return m.frame_id, bytes(m.buf), m.length


def decode(name: str, buf: bytes | bytearray) -> dict[str, float]:
    return DB.decode_message(name, bytes(buf), decode_choices=False)  # type: ignore[return-value]


class EcuBench:
    """One ECU node fed with plant traffic; ``run`` advances periods, the decoded outputs are kept."""

    ECHO: ClassVar[bool] = True

    def __init__(self, scene: dict[str, dict[str, float]] | None = None, config: EcuConfig | None = None,
                 echo: bool = True, hydraulics: bool | None = None) -> None:
        self.codec = Codec(DB)
        self.node = EcuNode(config or EcuConfig(), Codec(DB))
        self.k = 0
        self.echo = echo  # the amplifier reports the commanded voltage as measured
        # wheel pressures follow the command through the nominal valve (the braking scene's default)
        self.hydraulics = scene is BRAKING if hydraulics is None else hydraulics
        #: per wheel: added to the pressure the hydraulics produce (bar), or a fixed reading (bar) if not None
        self.pressure_offset_bar = [0.0] * 4
        self.pressure_fixed_bar: list[float | None] = [None] * 4
        #: per wheel: a fixed measured stack voltage (V) instead of the echoed command, or None
        self.meas_fixed_v: list[float | None] = [None] * 4
        self.cmd: dict[str, float] = {}
        self.status: dict[str, float] = {}
        self.dtc: dict[str, float] = {}
        self.cycles: dict[str, int] = {n: max(1, int(DB.get_message_by_name(n).cycle_time or 1))
                                       for n in RX_MESSAGES}
        self.last_sent_ns: dict[str, int] = {}
        for name, sig in (scene or ROLLING).items():
            self.set(name, **sig)
        self._p_bar = [self.get("PIEZO_BrakePressure", f"BrkPrs_{w}") for w in WHEELS]
        #: the driver's master-cylinder pressure the hydraulics see (bar), whatever its sensor reports
        self.master_bar = self.get("VEH_Sensors", "MstCylPrs")

    # ------------------------------------------------------------------ plant side
    def set(self, name: str, **signals: float) -> None:
        m = self.codec.message(name)
        for k, v in signals.items():
            m.values[m.index(k)] = v

    def get(self, name: str, signal: str) -> float:
        m = self.codec.message(name)
        return float(m.values[m.index(signal)])

    def make_frame(self, name: str) -> Frame:
        """Pack ``name`` with its current values (the E2E counter advances)."""
        return pack_frame(self.codec.message(name))

    def _valves(self) -> None:
        """First-order wheel pressure per period: modulating -> K_v V + offset + eta_B p_mc, pass-through ->
        p_mc (the nominal valve of docs/model.md with the ECU's nominal parameters; a fault-free sensor)."""
        n = self.node.params.plant
        dt = self.node.params.period_s
        pmc = self.master_bar * 1e5
        for i, w in enumerate(WHEELS):
            if self.cmd[f"VlvMode_{w}"]:
                target, tau = n.valve_gain_pa_per_v * self.cmd[f"PzCmdVolt_{w}"] + n.valve_offset_pa \
                    + n.eta_b * pmc, n.valve_tau_s
            else:
                target, tau = pmc, 0.005
            p_pa = self._p_bar[i] * 1e5
            p_pa += dt / (tau + dt) * (max(target, 0.0) - p_pa)
            self._p_bar[i] = p_pa / 1e5
            fixed = self.pressure_fixed_bar[i]
            shown = fixed if fixed is not None else max(self._p_bar[i] + self.pressure_offset_bar[i], 0.0)
            self.set("PIEZO_BrakePressure", **{f"BrkPrs_{w}": shown})

    def due(self, k: int) -> list[str]:
        out = [n for n in RX_MESSAGES if k % self.cycles[n] == 0 and n != "PIEZO_BrakePressure"]
        return [*out, "PIEZO_BrakePressure"]  # the set's trigger frame last, as from the real plant

    # ------------------------------------------------------------------ running
    def run(self, periods: int, mutate: Mutator | None = None, drop: tuple[str, ...] = (),
            until: Callable[[EcuBench], bool] | None = None,
            before_cycle: Callable[[EcuBench], None] | None = None) -> int:
        """Advance ``periods`` periods (or until ``until(self)`` after a period); ``before_cycle(self)`` is
        called after the frames, before the node's cycle. Returns the periods run."""
        for j in range(periods):
            now = self.k * MS
            if self.echo and self.cmd:
                for i, w in enumerate(WHEELS):
                    fixed_v = self.meas_fixed_v[i]
                    self.set("PIEZO_AmpStatus", **{
                        f"PzMeasVolt_{w}": self.cmd[f"PzCmdVolt_{w}"] if fixed_v is None else fixed_v})
            if self.hydraulics and self.cmd:
                self._valves()
            for name in self.due(self.k):
                if name in drop:
                    continue
                if mutate is not None:
                    f = mutate(name, self.k, lambda name=name: self.make_frame(name))
                    if f is None:
                        continue
                else:
                    f = self.make_frame(name)
                self.node.on_frame(*f, now)
                self.last_sent_ns[name] = now
            if before_cycle is not None:
                before_cycle(self)
            n = self.node.cycle(now)
            sh = self.node.shell
            self.cmd = decode("ABS_PiezoCmd", sh.cmd.buf)
            if n > 1:
                self.status = decode("ABS_Status", sh.status.buf)
                self.dtc = decode("ABS_StatusDtc", sh.dtc.buf)
            self.k += 1
            if until is not None and until(self):
                return j + 1
        return periods

    def start(self, periods: int = 60) -> None:
        """Run fault-free until ACTIVE with no DTC (fails otherwise)."""
        self.run(periods)
        assert self.node.mode == Mode.ACTIVE, Mode(self.node.mode).name
        assert not self.node.shell.monitor.active(), [e.text for e in self.node.shell.monitor.active()]

    # ------------------------------------------------------------------ ECU side, as decoded from its frames
    @property
    def mode(self) -> int:
        return int(self.status["EcuMode"])

    @property
    def lamp(self) -> int:
        return int(self.status["WarnLamp"])

    @property
    def discharge(self) -> int:
        return int(self.status["PzDischReq"])

    def valve(self, wheel: int) -> int:
        return int(self.cmd[f"VlvMode_{WHEELS[wheel]}"])

    def volt(self, wheel: int) -> float:
        return float(self.cmd[f"PzCmdVolt_{WHEELS[wheel]}"])

    def active_dtcs(self) -> set[str]:
        return {e.text for e in self.node.shell.monitor.active()}

    def ever_failed(self) -> set[str]:
        return {e.text for e in self.node.shell.monitor.ever_failed()}


def dtc_code(text: str) -> int:
    """``"C0035-18"`` -> 0x403518 (ISO 15031-6 letter bits, by hand: P=00, C=01, B=10, U=11)."""
    letter = {"P": 0, "C": 1, "B": 2, "U": 3}[text[0]]
    return (letter << 22) | (int(text[1:5], 16) << 8) | int(text[6:8], 16)
