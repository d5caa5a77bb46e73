"""The board's C node as an :class:`controller.node.EcuNode` (``ABS_ECU_BACKEND=c``, the default where built).

:class:`CEcuNode` is :mod:`controller._cnode`'s ``Node`` (one ``abs_node_t`` of controller/c/abs_node.h with
its configuration and calibration table) with the reference's interface, so the runtime
(:mod:`controller.runtime`), the log replay and :mod:`sim.codec_loop` run on it unchanged:

* ``on_frame`` / ``cycle`` / ``heartbeat`` / ``on_error_frame`` / ``on_unknown`` / ``can_status``: the C entry
  points (``on_frame`` is the C method itself; ``cycle`` adds the send list ``tx[0:n_tx]`` and raises
  :class:`controller.node.CalibrationRefusedError` for the C's refusal);
* ``shell``: :class:`CShell`, the C shell's state with :class:`controller.io.shell.EcuShell`'s names
  (``cmd`` / ``status`` / ``dtc`` / ``diag`` with their payload in ``buf``, ``sent_v``, ``inputs``,
  ``rx_check``, ``rx``, the counters, ``refresh``, ``encode_*``);
* ``safety`` (the C-safety backend's ``Supervisor`` with its diagnostics), ``safety_in``, ``safety_out``,
  ``state``, ``out``, ``k``, ``mode``, ``started``, ``deadline_misses``, ``overruns``, ``stalls``.

None of these is a copy: each is a view of the node's one C struct (``storage``, at the offsets of
``_cnode.layout()``): the safety structs as :mod:`controller.safety._csafety` objects, the core's through
:mod:`controller.core._ccore`'s field table. The calibration table (3 roads x ideal / realistic) is packed
from :meth:`controller.node.EcuConfig.calibration`, the one source of truth.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable
from typing import Any, ClassVar, Final

from controller import ecu_backend
from controller.core import backend as core_backend
from controller.core.params import ControllerParams, Road
from controller.io.shell import RX_MESSAGES, TX_MESSAGES, ShellNames
from controller.node import CALIBRATION_REFUSED, CalibrationRefusedError, EcuConfig
from controller.safety import backend as safety_backend
from controller.safety.rx import timeout_for_cycle_s
from dbc.codec import Codec
from dbc.codes import SensingMode

__all__ = ["CEcuNode", "CEcuNodeF32", "CShell", "SupervisorView", "TxFrame"]

_MOD: Final = ecu_backend.module() if ecu_backend.available() else None
_MOD32: Final = ecu_backend.module("c_f32") if ecu_backend.available("c_f32") else None
#: controller.core._ccore(_f32) layout kinds -> struct formats, per real_t format ("d" or "f")
_KINDS: Final = {"B": "B", "I": "I"}
_ROADS: Final = (Road.DRY_ASPHALT, Road.WET_ASPHALT, Road.WET_JENNITE)  # the C table's road index order
_SENSING: Final = {None: -1, "ideal": int(SensingMode.IDEAL), "realistic": int(SensingMode.REALISTIC)}


class TxFrame:
    """One transmitted message of the C node: ``name``, ``frame_id``, ``length``, ``cycle_time_s`` and
    ``buf``, the payload the node last encoded (a view of the C shell's frame buffer)."""

    __slots__ = ("buf", "cycle_time_s", "frame_id", "length", "name")

    def __init__(self, name: str, frame_id: int, length: int, cycle_time_s: float, buf: memoryview) -> None:
        self.name = name
        self.frame_id = frame_id
        self.length = length
        self.cycle_time_s = cycle_time_s
        self.buf = buf

    def __repr__(self) -> str:
        return f"TxFrame({self.name!r}, frame_id=0x{self.frame_id:03X}, buf={bytes(self.buf).hex()})"


class _View:
    """Attributes onto one C struct inside a bytearray (scalars read / written in place, arrays as
    memoryviews): the C node's core structs with :mod:`controller.core.types`' names."""

    __slots__ = ("_mv",)
    _FIELDS: ClassVar[tuple[tuple[str, int, str, int], ...]] = ()

    def __init__(self, storage: bytearray, offset: int) -> None:
        whole = memoryview(storage)
        self._mv = {name: whole[offset + off: offset + off + count * struct.calcsize(fmt)].cast(fmt)
                    for name, off, fmt, count in self._FIELDS}


def _view_class(name: str, fields: Iterable[tuple[str, int, str, int]]) -> type[_View]:
    """A :class:`_View` subclass with one property per field (``(name, offset, format, count)``)."""
    fields = tuple(fields)
    ns: dict[str, Any] = {"__slots__": (), "_FIELDS": fields}
    for field, _off, _fmt, count in fields:
        if count == 1:
            ns[field] = property(lambda self, f=field: self._mv[f][0],
                                 lambda self, v, f=field: self._mv[f].__setitem__(0, v))
        else:
            ns[field] = property(lambda self, f=field: self._mv[f])
    return type(name, (_View,), ns)


def _core_views(core: str, real: str) -> dict[str, type[_View]]:
    """View classes of the core's inputs / state / outputs from the field table of core backend ``core``."""
    layout = core_backend.core(core).module.layout()
    return {kind: _view_class(f"C{kind.capitalize()}View",
                              ((n, off, _KINDS.get(k, real), c) for n, off, k, c in layout[kind][1]))
            for kind in ("inputs", "state", "outputs")}


def _pack_calibration(buf: bytearray, at: int, p: ControllerParams, layout: dict[str, Any], core: str,
                      real: str) -> None:
    """``p`` as one abs_node_calibration_t at ``buf[at:]``: the core's abs_core_params_t by the field table
    of core backend ``core``, then the monitors' abs_safety_params_t (real_t values in PARAM_FIELDS order);
    a float build gets the values rounded to float as C's cast does (struct's "f")."""
    size, core_at, safety_at, safety_size, _n = layout["calibration"]
    core_size, fields = core_backend.core(core).module.layout()["params"]
    values = dict(zip(core_backend.PARAM_FIELDS, core_backend.param_values(p), strict=True))
    if core_at + core_size > size or set(values) != {f[0] for f in fields}:
        raise RuntimeError("the C node and the C core disagree on abs_core_params_t")
    for name, off, kind, _count in fields:
        struct.pack_into(_KINDS.get(kind, real), buf, at + core_at + off, values[name])
    sv = safety_backend.param_values(p)
    if safety_size != struct.calcsize(real) * len(sv):
        raise RuntimeError("the C node's abs_safety_params_t differs from safety backend.PARAM_FIELDS")
    struct.pack_into(f"{len(sv)}{real}", buf, at + safety_at, *sv)


class SupervisorView(safety_backend.DtcDiagnostics):
    """The float node's supervisor as far as a double-build view can read it: its DTC memory and mode
    manager (structs without real_t, the same in both builds) with the reference's diagnostics, and the
    internal-error latch; the monitors' state (real_t in float) is not exposed."""

    def __init__(self, storage: bytearray, layout: dict[str, Any], params: ControllerParams, n_slots: int,
                 csafety: Any) -> None:
        structs = layout["structs"]
        self.dtcs = csafety._view(csafety.DtcMemory, storage, structs["safety.dtcs"][0])
        self.modes = csafety._view(csafety.ModeManager, storage, structs["safety.modes"][0])
        self._internal = memoryview(storage)[layout["items"]["safety.internal_error"][0]:][:1]
        safety_backend.bind_diagnostics(self, self.dtcs, params, n_slots, "controller._cnode_f32")

    @property
    def internal_error(self) -> int:
        return self._internal[0]

    @internal_error.setter
    def internal_error(self, value: int) -> None:
        self._internal[0] = value


class CShell(ShellNames):
    """The C node's shell (abs_shell_t) with :class:`controller.io.shell.EcuShell`'s attributes."""

    def __init__(self, node: CEcuNode, codec: Codec, layout: dict[str, Any]) -> None:
        st = node.storage
        items, structs = layout["items"], layout["structs"]
        self.codec = codec
        self.period_s = node.config.period_s
        self._node = node
        self.rx_codecs = tuple(codec.message(n) for n in RX_MESSAGES)
        self._slot_by_id = {m.frame_id: i for i, m in enumerate(self.rx_codecs)}
        self.tx_ids = frozenset(codec.message(n).frame_id for n in TX_MESSAGES)
        frames = memoryview(st)[items["shell.frame"][0]:][:4 * 8]
        tx = []
        for i, name in enumerate(TX_MESSAGES):
            m = codec.message(name)
            tx.append(TxFrame(name, m.frame_id, m.length, m.cycle_time_s, frames[8 * i: 8 * i + m.length]))
        self.cmd, self.status, self.dtc, self.diag = tx
        self.messages: tuple[TxFrame, ...] = tuple(tx)
        whole = memoryview(st)
        self._items = {n[len("shell."):]: whole[off: off + c * struct.calcsize(f)].cast(f)
                       for n, (off, f, c) in items.items() if n.startswith("shell.")}
        self.sent_v = self._items["sent_v"]
        self.sent_mod = self._items["sent_mod"]
        csafety = node.safety_impl.module
        self.rx_check = csafety._view(csafety.RxChecker, st, structs["rx_check"][0])
        self.rx = csafety._view(csafety.RxStatus, st, structs["rx"][0])
        self.inputs = node._views["inputs"](st, structs["inputs"][0])
        self.safety = node.safety
        self.on_frame = node.on_frame  # the C entry point (abs_node_on_frame = abs_shell_on_frame)
        self.refresh = node.refresh

    # the counters and SIM_Control content, read from the C struct
    frames_rejected = property(lambda self: self._items["frames_rejected"][0])
    frames_unknown = property(lambda self: self._items["frames_unknown"][0])
    error_frames = property(lambda self: self._items["error_frames"][0])
    sim_road = property(lambda self: self._items["sim_road"][0])
    sim_sensing = property(lambda self: self._items["sim_sensing"][0])
    sim_run_state = property(lambda self: self._items["sim_run_state"][0])
    alive_counter = property(lambda self: self._items["alive_counter"][0])

    def slot_of(self, frame_id: int) -> int:
        """Receive slot of ``frame_id`` or -1 for a frame this ECU does not read."""
        return self._slot_by_id.get(frame_id, -1)

    def on_error_frame(self) -> None:
        self._node.on_error_frame()

    def on_unknown(self) -> None:
        self._node.on_unknown()

    def _own(self, obj: object, what: str) -> None:
        if obj is not getattr(self._node, what):
            raise ValueError(f"the C shell encodes from its own node's {what} (node.{what}) only")

    def encode_cmd(self, out: object, safe: bool, max_step_v: float = 200.0,
                   limit_v: float = 350.0) -> TxFrame:
        """ABS_PiezoCmd from the node's outputs or the safe command (:meth:`EcuShell.encode_cmd`)."""
        self._own(out, "out")
        self._node.encode_cmd(safe, max_step_v, limit_v)
        return self.cmd

    def encode_status(self, mode: int, out: object, discharge: bool, deadline_misses: int, overruns: int,
                      lamp: int = -1) -> TxFrame:
        """ABS_Status (:meth:`EcuShell.encode_status`)."""
        self._own(out, "out")
        self._node.encode_status(mode, discharge, deadline_misses, overruns, lamp)
        return self.status

    def encode_dtc(self, safety: object) -> TxFrame:
        """ABS_StatusDtc from the node's safety outputs (:meth:`EcuShell.encode_dtc`)."""
        self._own(safety, "safety_out")
        self._node.encode_dtc()
        return self.dtc

    def encode_diag(self, out: object, valid: bool) -> TxFrame:
        """ABS_Diag (:meth:`EcuShell.encode_diag`)."""
        self._own(out, "out")
        self._node.encode_diag(valid)
        return self.diag




def _node_item(name: str, writable: bool = False) -> property:
    """A property over one scalar of the node's struct (``layout()["items"]``)."""

    def get(self: Any) -> int:
        return self._items[name][0]

    def put(self: Any, value: int) -> None:
        self._items[name][0] = value

    return property(get, put if writable else None)


class _NodeGlue:
    """:class:`controller.node.EcuNode`'s interface over one compiled node (``_EXT``: its module; ``_CORE``:
    the core backend of the same precision, whose field table describes the core's structs; ``_REAL``: the
    struct format of real_t). The concrete classes put the extension's ``Node`` type after this one."""

    backend: ClassVar[str]
    _EXT: ClassVar[Any]
    _CORE: ClassVar[str]
    _REAL: ClassVar[str]
    _VIEWS: ClassVar[dict[str, type[_View]]]

    def __init__(self, config: EcuConfig, codec: Codec | None = None) -> None:
        ext = self._EXT
        if ext is None:
            raise RuntimeError(ecu_backend.unavailable_reason(self.backend))
        codec = codec or Codec.from_path()
        self.config = config
        self.core = core_backend.core(self._CORE)
        self.safety_impl = safety_backend.safety("c")
        layout = ext.layout()
        size, _core_at, _safety_at, _safety_size, n_roads = layout["calibration"]
        table = bytearray(size * n_roads * 2)
        self._calibrations: list[ControllerParams] = []
        for r, road in enumerate(_ROADS[:n_roads]):
            for ideal in (0, 1):
                p = config.calibration(road, bool(ideal))
                _pack_calibration(table, (2 * r + ideal) * size, p, layout, self._CORE, self._REAL)
                self._calibrations.append(p)
        self._initial = config.params_for(-1, -1)
        self._params: dict[tuple[int, int], ControllerParams] = {(-1, -1): self._initial}
        self._last_params = self._initial
        self._max_step_v = self._initial.slew_rate_vps * self._initial.period_s
        self._limit_v = max(-self._initial.voltage_min_v, self._initial.voltage_max_v)
        period = config.period_s
        rx = [codec.message(n) for n in RX_MESSAGES]
        super().__init__(  # type: ignore[call-arg]
            calibration=bytes(table),
            road=-1 if config.road is None else int(config.road),
            sensing=_SENSING[config.sensing],
            paper_target=config.target_mode == "paper",
            max_step_v=self._max_step_v,
            limit_v=self._limit_v,
            div_status=max(1, round(codec.message("ABS_Status").cycle_time_s / period)),
            div_diag=max(1, round(codec.message("ABS_Diag").cycle_time_s / period)),
            timeouts_ns=[round(timeout_for_cycle_s(m.cycle_time_s) * 1e9) for m in rx],
            reset_cause=config.reset_cause,
        )
        if not self._VIEWS:
            self._VIEWS.update(_core_views(self._CORE, self._REAL))
        self._views = self._VIEWS
        st = self.storage
        structs = layout["structs"]
        csafety = self.safety_impl.module
        if self._REAL == "d":
            self.safety = self.safety_impl.Supervisor.view(st, structs["safety"][0], self._initial, len(rx))
        else:
            self.safety = SupervisorView(st, layout, self._initial, len(rx), csafety)
        self.safety_in = csafety._view(csafety.SafetyInputs, st, structs["safety_in"][0])
        self.safety_out = csafety._view(csafety.SafetyOutputs, st, structs["safety_out"][0])
        self.state = self._views["state"](st, structs["state"][0])
        self.out = self._views["outputs"](st, structs["out"][0])
        whole = memoryview(st)
        self._items = {n: whole[off: off + c * struct.calcsize(f)].cast(f)
                       for n, (off, f, c) in layout["items"].items() if not n.startswith("shell.")}
        self._tx_idx = self._items["tx"]
        self.shell = CShell(self, codec, layout)
        self._msgs = self.shell.messages
        self.tx: list[Any] = [self.shell.cmd] * 4  # preallocated send list, first n_tx used
        self.n_tx = 0
        self._c_cycle = ext.Node.cycle.__get__(self)
        self._c_heartbeat = ext.Node.heartbeat.__get__(self)

    # the node's counters and state words, in the C struct
    k = _node_item("k")
    deadline_misses = _node_item("deadline_misses", True)
    overruns = _node_item("overruns", True)
    stalls = _node_item("stalls", True)
    mode = _node_item("mode")
    can_state = _node_item("can_state")
    bus_off_count = _node_item("bus_off_count")
    discharge = _node_item("discharge")  # this period's discharge request (EcuNode.discharge)

    @property
    def started(self) -> bool:
        """Latched when the supervisor left INIT (clean start)."""
        return self._items["started"][0] != 0

    @property
    def params(self) -> ControllerParams:
        """The calibration in use (the C node's choice, as :class:`ControllerParams`)."""
        key = (self._items["key_road"][0], self._items["key_sensing"][0])
        p = self._params.get(key)
        if p is None:
            try:
                p = self.config.params_for(*key)
            except CalibrationRefusedError:  # refused: the node kept the previous one (as EcuNode)
                return self._last_params
            self._params[key] = p
        self._last_params = p
        return p

    def cycle(self, now_ns: int, stopping: bool = False) -> int:
        """One control period at ``now_ns`` (:meth:`controller.node.EcuNode.cycle`); returns ``n_tx``."""
        n = self._c_cycle(now_ns, stopping)
        if n < 0:
            raise CalibrationRefusedError(CALIBRATION_REFUSED)
        tx, msgs, idx = self.tx, self._msgs, self._tx_idx
        tx[0] = msgs[0]
        for i in range(1, n):
            tx[i] = msgs[idx[i]]
        self.n_tx = n
        return n

    def heartbeat(self) -> TxFrame:
        """``ABS_Status`` outside the cycle (lockstep start-up)."""
        return self._msgs[self._c_heartbeat()]


class CEcuNode(_NodeGlue, _MOD.Node if _MOD is not None else object):  # type: ignore[misc]
    """The board's C node (real_t = double, bit-identical to the Python node) with :class:`EcuNode`'s
    interface (module docstring)."""

    backend: ClassVar[str] = "c"
    _EXT: ClassVar[Any] = _MOD
    _CORE: ClassVar[str] = "c"
    _REAL: ClassVar[str] = "d"
    _VIEWS: ClassVar[dict[str, type[_View]]] = {}


class CEcuNodeF32(_NodeGlue, _MOD32.Node if _MOD32 is not None else object):  # type: ignore[misc]
    """The board's C node in the board's arithmetic (real_t = float: core, monitors and codec), for the
    float32 tests; ``safety`` is a :class:`SupervisorView` (DTCs and mode, not the monitors' state)."""

    backend: ClassVar[str] = "c_f32"
    _EXT: ClassVar[Any] = _MOD32
    _CORE: ClassVar[str] = "c_f32"
    _REAL: ClassVar[str] = "f"
    _VIEWS: ClassVar[dict[str, type[_View]]] = {}
