"""The enums of :mod:`dbc.codes` are the DBC's value tables, member by member, and the source uses them."""

from __future__ import annotations

import ast
import itertools
import re
from enum import IntEnum
from pathlib import Path

import pytest

from dbc import load_database
from dbc.codes import (
    SIGNAL_CODES,
    AmpFault,
    AmpState,
    E2EStatus,
    EcuMode,
    PedalSwitch,
    RunState,
    SensingMode,
    Surface,
    ValveMode,
    WarnLamp,
)

SIGNALS = {s.name: s for m in load_database().messages for s in m.signals}


def _table(signal: str) -> dict[int, str]:
    return {int(raw): str(label) for raw, label in (SIGNALS[signal].choices or {}).items()}


@pytest.mark.parametrize("signal", sorted(SIGNAL_CODES))
def test_enum_is_the_value_table(signal: str) -> None:
    enum = SIGNAL_CODES[signal]
    assert {int(m): m.name for m in enum} == _table(signal), f"dbc.codes.{enum.__name__} != VAL_ of {signal}"


def test_every_value_table_has_its_enum() -> None:
    """A table with more than SNA is a set of codes the software names; SNA-only tables are the codec's."""
    coded = {name for name in SIGNALS if set(_table(name).values()) - {"SNA"}}
    assert coded == set(SIGNAL_CODES)
    sna_only = {name for name in SIGNALS if set(_table(name).values()) == {"SNA"}}
    assert "BrkPrs_FL" in sna_only and not sna_only & set(SIGNAL_CODES)


def test_e2e_statuses_are_the_boards() -> None:
    """E2EStatus (no value table: a receiver's result) equals abs_e2e_status_t of the board's C."""
    header = (Path(__file__).resolve().parents[1] / "dbc" / "c" / "abs_e2e.h").read_text()
    enum = re.search(r"typedef enum \{(.*?)\} abs_e2e_status_t;", header, re.S)
    assert enum, "abs_e2e_status_t not found in dbc/c/abs_e2e.h"
    members = re.findall(r"ABS_E2E_(\w+) = (0x[0-9A-Fa-f]+)", enum[1])
    c_values = {name: int(value, 0) for name, value in members}
    assert c_values == {m.name: int(m) for m in E2EStatus}


def test_core_enums_equal_the_dbc() -> None:
    """The core (the board's code, importing nothing outside itself) spells out its mode and road
    enums; they must be the DBC's member by member, names and values."""
    from controller.core.params import Road
    from controller.core.types import Mode

    assert [(m.name, m.value) for m in Mode] == [(m.name, m.value) for m in EcuMode]
    assert [(m.name, m.value) for m in Road] == [(m.name, m.value) for m in Surface]
    assert all(issubclass(e, IntEnum) for e in SIGNAL_CODES.values())



# --- every code literal comes from the DBC ---------------------------------------------------------------
# An AST scan of the product's source for integer literals that stand for a value-table code: compared with,
# assigned to or passed as something whose name says it holds one (``amp.fault[i] == 2``, ``self.lamp = 1``,
# ``status in (0x00, 0x20)``, ``{"EcuMode": 1}``), or a constant that copies a member (``AMP_READY = 2``).
SCANNED = ("controller", "plant_sim", "sim", "dbc", "buscheck", "bench")
ENUMS: tuple[type[IntEnum], ...] = (*dict.fromkeys(SIGNAL_CODES.values()), E2EStatus)
# words in a name that say it holds a code, and the enum it then holds
CODE_WORDS: dict[str, tuple[type[IntEnum], ...]] = {
    "fault": (AmpFault,), "lamp": (WarnLamp,), "mode": (EcuMode, ValveMode), "pedal": (PedalSwitch,),
    "surface": (Surface,), "sensing": (SensingMode,), "run_state": (RunState,), "amp_state": (AmpState,),
    "e2e_status": (E2EStatus,),
}
# local variables of these names hold an E2E receiver status (``st = codec.unpack(...)``)
STATUS_NAMES = {"status", "st"}
# words that make a name something else than a code: a flag, a count, an index, a time, a DTC field
NOT_CODE_WORDS = {"active", "cnt", "count", "dtc", "index", "kind", "model", "modulate", "pressed", "since",
                  "slot", "target"}
WHEEL_SUFFIXES = ("_FL", "_FR", "_RL", "_RR")
SIGNAL_PREFIXES = {name[:-2] for name in SIGNAL_CODES if name.endswith(WHEEL_SUFFIXES)}  # "VlvMode_"


# comparisons that test for a code (``lamp < 0`` tests a sentinel, not a code)
EQUALITY = (ast.Eq, ast.NotEq, ast.In, ast.NotIn)


def _words(name: str) -> list[str]:
    snake = re.sub(r"([a-z0-9])([A-Z])", r"\1_\2", name).lower()
    return [w for w in snake.split("_") if w]


def _name_words(node: ast.AST) -> set[str]:
    """Words of what ``node`` is called: a name, an attribute's last name, a subscript's container and
    index (``v[self._i_mode[i]]``: v, i, mode)."""
    if isinstance(node, ast.Subscript):
        return _name_words(node.value) | _name_words(node.slice)
    ws = []
    if isinstance(node, ast.Name):
        ws = _words(node.id)
    elif isinstance(node, ast.Attribute):
        ws = _words(node.attr)
    return set(ws) | {f"{a}_{b}" for a, b in itertools.pairwise(ws)}


def _signal(node: ast.AST) -> str | None:
    """A value-table signal named by a string in ``node`` (``"EcuMode"``, ``f"VlvMode_{w}"``)."""
    for n in ast.walk(node):
        if isinstance(n, ast.Constant) and isinstance(n.value, str) and n.value in SIGNAL_CODES:
            return n.value
        if isinstance(n, ast.JoinedStr) and n.values and isinstance(n.values[0], ast.Constant):
            head = n.values[0].value
            if head in SIGNAL_PREFIXES:
                return head
    return None


def _ints(node: ast.AST) -> list[int]:
    """The integer literals a value is made of: ``2``, ``1.0``, ``(0, 4)``, ``[0] * 4``, ``1 if c else 0``."""
    value = node.value if isinstance(node, ast.Constant) else None
    if isinstance(value, int | float) and not isinstance(value, bool):
        return [int(value)] if float(value).is_integer() else []
    if isinstance(node, ast.Tuple | ast.List | ast.Set):
        return [v for e in node.elts for v in _ints(e)]
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult):
        return _ints(node.left) if isinstance(node.left, ast.List | ast.Tuple) else _ints(node.right)
    if isinstance(node, ast.IfExp):
        return _ints(node.body) + _ints(node.orelse)
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("float", "int")
            and len(node.args) == 1):
        return _ints(node.args[0])
    return []


def _coded(node: ast.AST, alias: dict[str, tuple[type[IntEnum], ...]]) -> tuple[type[IntEnum], ...]:
    """The enums whose codes ``node`` holds, going by its name (``()`` for anything else)."""
    if not isinstance(node, ast.Name | ast.Attribute | ast.Subscript | ast.Constant | ast.JoinedStr):
        return ()
    if sig := _signal(node):
        return (SIGNAL_CODES.get(sig) or SIGNAL_CODES[sig + "FL"],)
    if isinstance(node, ast.Name) and node.id in alias:
        return alias[node.id]
    if isinstance(node, ast.Name) and node.id in STATUS_NAMES:
        return (E2EStatus,)
    ws = _name_words(node)
    if ws & NOT_CODE_WORDS:
        return ()
    return tuple(e for w in sorted(ws & CODE_WORDS.keys()) for e in CODE_WORDS[w])


def _copied_member(name: str, values: list[int]) -> str | None:
    """``"AmpState.READY"`` for ``AMP_READY = 2``: a constant named after a member, with its value."""
    ws = _words(name)
    for enum in ENUMS:
        for member in enum:
            mw = _words(member.name)
            prefixed = len(ws) > len(mw) or name.startswith("_")
            if prefixed and ws[-len(mw):] == mw and values == [int(member)]:
                return f"{enum.__name__}.{member.name}"
    return None


def _copied_table(node: ast.Dict) -> str | None:
    """``"Surface"`` for ``{"dry_asphalt": 0, "wet_asphalt": 1}``: a display that maps members' names to their
    values (two or more of one enum)."""
    pairs = {(k.value.upper(), v.value) for k, v in zip(node.keys, node.values, strict=True)
             if isinstance(k, ast.Constant) and isinstance(k.value, str) and isinstance(v, ast.Constant)
             and isinstance(v.value, int) and not isinstance(v.value, bool)}
    for enum in ENUMS:
        if len(pairs & {(m.name, int(m)) for m in enum}) >= 2:
            return enum.__name__
    return None


def code_literals(source: str, path: str = "<source>") -> list[str]:
    """Every place in ``source`` where an integer literal stands for a DBC code, as ``path:line: what``."""
    tree = ast.parse(source, filename=path)
    in_enum = {id(n) for c in ast.walk(tree) if isinstance(c, ast.ClassDef)
               and any(isinstance(b, ast.Name) and b.id == "IntEnum" for b in c.bases) for n in ast.walk(c)}
    alias: dict[str, tuple[type[IntEnum], ...]] = {}
    for node in ast.walk(tree):  # x = amp.fault[i]: x holds a fault code too
        target = node.targets[0] if isinstance(node, ast.Assign) and len(node.targets) == 1 else None
        if isinstance(target, ast.Name) and (enums := _coded(node.value, {})):
            alias[target.id] = enums
    hits: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in in_enum:
            continue
        pairs: list[tuple[ast.AST, ast.AST]] = []
        if isinstance(node, ast.Compare) and all(isinstance(op, EQUALITY) for op in node.ops):
            sides = [node.left, *node.comparators]
            pairs = [(a, b) for a in sides for b in sides if a is not b]
        elif isinstance(node, ast.Assign | ast.AnnAssign | ast.AugAssign) and node.value is not None:
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            pairs = [(t, node.value) for t in targets]
            for t in targets:
                if isinstance(t, ast.Name) and (member := _copied_member(t.id, _ints(node.value))):
                    hits.add(f"{path}:{node.lineno}: {t.id} copies {member}")
        elif isinstance(node, ast.keyword) and node.arg:
            pairs = [(ast.Name(id=node.arg), node.value)]
        elif isinstance(node, ast.Dict):
            if table := _copied_table(node):
                hits.add(f"{path}:{node.lineno}: a table of {table} codes")
            pairs = [(k, v) for k, v in zip(node.keys, node.values, strict=True) if k and _signal(k)]
        elif isinstance(node, ast.DictComp) and _signal(node.key):
            pairs = [(node.key, node.value)]
        for target, value in pairs:
            values = _ints(value)
            enums = _coded(target, alias) if values else ()
            if any(v in {int(m) for m in e} for e in enums for v in values):
                names = "/".join(e.__name__ for e in enums)
                hits.add(f"{path}:{value.lineno}: {ast.unparse(target)} ~ {values} (use {names})")
    return sorted(hits)


def _tree_literals() -> list[str]:
    root = Path(__file__).resolve().parents[1]
    return [hit for pkg in SCANNED for f in sorted((root / pkg).rglob("*.py"))
            for hit in code_literals(f.read_text(encoding="utf-8"), str(f.relative_to(root)))]


def test_every_code_literal_comes_from_the_dbc() -> None:
    hits = _tree_literals()
    assert not hits, "DBC codes written as literals (name them with dbc.codes):\n" + "\n".join(hits)


@pytest.mark.parametrize("source", [
    "if amp.fault[i] == 2:\n    pass",
    "f = self.fault[i]\nif f == 1:\n    pass",
    "self.lamp = 1",
    "ok = status in (0x00, 0x20, 0x04)",
    "st = c.unpack(data)\nif st not in (0, 32):\n    pass",
    'frame = {"EcuMode": 1, "WarnLamp": 0}',
    'if sig["BrkPedalSw"] == 1:\n    pass',
    'cmd = {f"VlvMode_{w}": 1 for w in WHEELS}',
    "AMP_READY: Final = 2",
    "_OK_SOME_LOST = 0x20",
    "run(surface=3)",
    'ROAD_CODES = {"dry_asphalt": 0, "wet_asphalt": 1}',
])
def test_a_planted_code_literal_is_found(source: str) -> None:
    assert code_literals(source), source


@pytest.mark.parametrize("source", [
    "if amp.fault[i] == AmpFault.SHORT:\n    pass",
    "_SHORT: Final = int(AmpFault.SHORT)",
    "inp.pedal_pressed = 1 if pressed else 0",  # a flag of the core, not the wire code
    "self.frames_lost = 0",
    "if mode_since_ns == 0:\n    pass",
    "self.fault_count = 2",
    "self.lamp = WarnLamp.ON",
    "ACTIVE = 1",  # a bare name is no copy of a member
    'ROAD_CODES = {r.name.lower(): int(r) for r in Surface}',
    'LIMITS = {"ok": 3, "off": 5}',
    "if lamp < 0:\n    lamp = WarnLamp.ON",
])
def test_names_and_other_numbers_are_not_code_literals(source: str) -> None:
    assert code_literals(source) == [], source
