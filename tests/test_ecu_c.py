"""``abs-ecu-c`` on the host (no kernel CAN here: the runs on vcan0 are tests/test_vcan_ecu_c.py).

Checked: the install built the executable from the tree's sources (the SHA-256 of
setup.py's ``ECU_C_SOURCES``, which the wrapper reads, is compiled in), the console
script and the binary give ``--help``, refuse bad arguments and an interface that cannot be opened with one
line and exit status 2, refuse a ``--stats`` path that cannot be written before opening the bus, and the
wrapper says how to build a missing or stale binary.  The calibration headers it is built with
(``abs-ecu``'s default calibration) are current.
"""

from __future__ import annotations

import argparse
import ast
import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from controller import ecu_c
from controller.core.params import Road
from controller.core.types import Mode
from controller.node import CALIBRATION_REFUSED, CalibrationRefusedError, EcuConfig, EcuNode
from dbc import load_database
from dbc.codes import SensingMode
from plant_sim.runtime import Scenario
from sim import codec_loop
from tools.board import node as board_node

ROOT = Path(__file__).resolve().parents[1]
BUILT = ecu_c.BINARY.is_file()
need_binary = pytest.mark.skipif(
    not BUILT and not os.environ.get("CI"),
    reason=f"abs-ecu-c is not built ({ecu_c.BINARY}); {ecu_c.BUILD_HINT}")
SCRIPT = Path(sys.executable).parent / "abs-ecu-c"


def _run(cmd: list[str], **kw: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, check=False, **kw)  # type: ignore[call-overload]


def _one_line_error(r: subprocess.CompletedProcess[str], *words: str) -> None:
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("abs-ecu-c: error: "), r.stderr
    assert "Traceback" not in r.stderr
    for w in words:
        assert w in r.stderr, r.stderr


def test_posix_calibration_headers_are_current() -> None:
    for path, text in board_node.posix_headers().items():
        assert path.read_text() == text, f"{path} is stale: regenerate with python -m tools.board.node"
    p = board_node.posix_calibration()
    assert p.target_mode == "adaptive" and not p.ideal_sensing  # abs-ecu's defaults (EcuConfig())
    # the table abs-ecu-c starts its node with: every --target x road x sensing of abs-ecu, in the C index
    # order [paper][road][ideal], each what abs-ecu's node runs (and the host C node is packed with)
    table = board_node.posix_calibration_table()
    assert [(t, r, i) for t, r, i, _ in table] == [(t, r, i) for t in ("adaptive", "paper")
                                                   for r in (0, 1, 2) for i in (False, True)]
    for target, road, ideal, params in table:
        assert params == EcuConfig(target_mode=target).calibration(Road(road), ideal)
        assert params == EcuConfig(target_mode=target).params_for(road, 0 if ideal else 1)


def _choices(ap: argparse.ArgumentParser) -> dict[str, tuple[object, object]]:
    return {a.dest: (tuple(a.choices), a.default) for a in ap._actions
            if a.dest in ("road", "sensing", "target")}


def test_calibration_options_are_abs_ecus() -> None:
    """--road / --sensing / --target: abs-ecu's names, choices and defaults, in the wrapper and in the C
    program (its choice tables map each name to the node's code: the Road value, SensingMode, paper)."""
    from controller.__main__ import build_parser as abs_ecu_parser

    ours, theirs = _choices(ecu_c.build_parser()), _choices(abs_ecu_parser())
    assert ours == theirs and set(ours) == {"road", "sensing", "target"}
    main_c = (ROOT / "controller" / "c" / "posix" / "abs_ecu_main.c").read_text()
    for dest in ("road", "sensing", "target"):
        table = f"{dest.upper()}_CHOICES"
        body = re.search(rf"{table}\[\] = \{{(.*?)\}};", main_c, re.S)
        assert body, table
        pairs = re.findall(r'\{"(\w+)", ([\w-]+)\}', body.group(1))
        assert tuple(n for n, _ in pairs) == ours[dest][0], (dest, pairs)
        expect = {"road": {r.name.lower(): str(int(r)) for r in Road},
                  "sensing": {s.name.lower(): str(int(s)) for s in SensingMode},
                  "target": {"adaptive": "0", "paper": "1"}}[dest]
        assert all(v == expect.get(n, "ABS_ECU_NODE_AUTO") for n, v in pairs), (dest, pairs)


def test_the_refusal_message_is_abs_ecus() -> None:
    header = (ROOT / "controller" / "c" / "posix" / "abs_ecu_node.h").read_text()
    macro = re.search(r"#define ABS_ECU_NODE_CALIBRATION_REFUSED(.*?)\n\n", header, re.S)
    assert macro
    assert "".join(re.findall(r'"([^"]*)"', macro.group(1))) == CALIBRATION_REFUSED


@need_binary
def test_binary_is_built_from_the_tree() -> None:
    assert ecu_c.binary_problem() == ""
    r = _run([str(ecu_c.BINARY), "--version"])
    assert r.returncode == 0 and r.stdout.split() == ["abs-ecu-c", "source", ecu_c.current_hash()], r.stdout


@need_binary
@pytest.mark.parametrize("prog", ["binary", "script"])
def test_help_and_bad_arguments(prog: str) -> None:
    cmd = [str(ecu_c.BINARY)] if prog == "binary" else [str(SCRIPT)]
    if prog == "script" and not SCRIPT.exists():
        cmd = [sys.executable, "-m", "controller.ecu_c"]
    r = _run([*cmd, "--help"])
    assert r.returncode == 0 and "--mode" in r.stdout and "lockstep" in r.stdout and not r.stderr
    _one_line_error(_run([*cmd, "--mode", "fast"]), "--mode", "fast")
    _one_line_error(_run([*cmd, "--duration", "-1"]), "--duration")
    _one_line_error(_run([*cmd, "--rt-priority", "100"]), "--rt-priority")
    _one_line_error(_run([*cmd, "-i", "virtual"]), "-i/--interface")
    _one_line_error(_run([*cmd, "--no-such-option"]), "--no-such-option")
    _one_line_error(_run([*cmd, "-c", "x" * 20]), "-c/--channel")
    _one_line_error(_run([*cmd, "--road", "ice"]), "--road", "ice", "wet_jennite")
    _one_line_error(_run([*cmd, "--sensing", "perfect"]), "--sensing", "perfect")
    _one_line_error(_run([*cmd, "--target", "optimal"]), "--target", "optimal")
    help_text = _run([*cmd, "--help"]).stdout
    assert all(w in help_text for w in ("--road", "wet_asphalt", "--sensing", "--target", "paper"))


@need_binary
def test_missing_interface_and_unwritable_stats(tmp_path: Path) -> None:
    # no such interface (or, as here, no PF_CAN at all): one line naming the interface and the reason
    r = _run([str(ecu_c.BINARY), "-c", "nosuchcan0", "--mode", "lockstep"])
    _one_line_error(r, "cannot open CAN interface 'nosuchcan0'")
    # the statistics file is opened before the bus: a bad path is refused, nothing is started
    r = _run([str(ecu_c.BINARY), "-c", "nosuchcan0", "--stats", str(tmp_path / "no" / "s.json")])
    _one_line_error(r, "--stats")
    r = _run([str(SCRIPT) if SCRIPT.exists() else sys.executable, *([] if SCRIPT.exists() else
              ["-m", "controller.ecu_c"]), "-c", "nosuchcan0"])
    _one_line_error(r, "nosuchcan0")


def test_wrapper_explains_a_missing_or_stale_build(tmp_path: Path) -> None:
    missing = tmp_path / "abs-ecu-c"
    assert "is not built" in ecu_c.binary_problem(missing)
    assert "pip install -e ." in ecu_c.binary_problem(missing)
    missing.write_bytes(b"\x7fELF not the tree's sources")
    missing.chmod(0o755)
    assert "is stale" in ecu_c.binary_problem(missing)


def test_the_source_list_is_read_from_setup_and_complete() -> None:
    """The wrapper hashes setup.py's ECU_C_SOURCES (parsed, not run): every file exists, and every C file
    the executable's translation units include from the tree is listed (an unlisted header edit would
    not make the build stale)."""
    import re

    listed = ecu_c.c_sources()
    assert listed[0] == "controller/c/posix/abs_ecu_main.c" and all((ROOT / s).is_file() for s in listed)
    names = {Path(s).name for s in listed}
    todo, seen = [s for s in listed if s.endswith(".c")], set()
    while todo:
        text = (ROOT / todo.pop()).read_text()
        for inc in re.findall(r'^#include "([^"]+)"', text, re.MULTILINE):
            if inc not in seen:
                seen.add(inc)
                assert inc in names, f"{inc} is included but not in setup.py's ECU_C_SOURCES"
                todo.append(next(s for s in listed if Path(s).name == inc))


# ------------------------------------------------------------------ the executable's node, without a bus
# abs-ecu-c needs kernel CAN (the vcan guest, tests/test_vcan_ecu_c.py); its node and calibration choice are
# checked here: tests/c/test_ecu_c_node.c links what the executable links but the POSIX board and main
# (abs_ecu_node.c's table on abs_node_board.c) over a fake HAL and drives it as the lockstep loop does.
GCC = shutil.which("gcc")
needs_gcc = pytest.mark.skipif(GCC is None, reason="gcc not found on PATH")
DB = load_database()
CMD_ID = DB.get_message_by_name("ABS_PiezoCmd").frame_id
STATUS = DB.get_message_by_name("ABS_Status")
TRIGGER_ID = DB.get_message_by_name("PIEZO_BrakePressure").frame_id
AUTO = -1


def _setup_value(name: str) -> object:
    for node in ast.parse((ROOT / "setup.py").read_text()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == name for t in node.targets):
            return ast.literal_eval(node.value)
    raise KeyError(name)


@pytest.fixture(scope="module")
def node_program(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """tests/c/test_ecu_c_node.c with the executable's sources but abs_ecu_main.c and the POSIX board, its
    include path and its flags (setup.py's ECU_C_*: C99, -pedantic -Werror)."""
    exe = tmp_path_factory.mktemp("ecu-c-node") / "test_ecu_c_node"
    srcs = [s for s in ecu_c.c_sources() if s.endswith(".c") and not s.endswith(("abs_ecu_main.c",
                                                                                 "abs_hal_posix.c"))]
    includes = [f"-I{ROOT / d}" for d in _setup_value("ECU_C_INCLUDES")]  # type: ignore[attr-defined]
    flags = list(_setup_value("ECU_C_FLAGS"))  # type: ignore[call-overload]
    r = subprocess.run([GCC or "gcc", *flags, *includes, str(ROOT / "tests" / "c" / "test_ecu_c_node.c"),
                        *(str(ROOT / s) for s in srcs), "-lm", "-o", str(exe)],
                       capture_output=True, text=True, check=False)  # fmt: skip
    assert r.returncode == 0, r.stderr
    return exe


@dataclass
class Tick:
    refused: int
    kicks: int
    zero: int
    sent: list[tuple[int, bytes]]


def _drive(exe: Path, args: tuple[int, int, int], frames: list[tuple[int, bytes, int]],
           stop_ticks: int = 0) -> list[Tick]:
    lines = [f"F {fid:X} {dlc} {bytes(data)[:dlc].hex()}" for fid, data, dlc in frames] + ["S"] * stop_ticks
    out = subprocess.run([str(exe), *map(str, args)], input="\n".join(lines) + "\n", capture_output=True,
                         text=True, check=True, timeout=120).stdout  # fmt: skip
    ticks: list[Tick] = []
    sent: list[tuple[int, bytes]] = []
    for line in out.splitlines():
        w = line.split()
        if w[0] == "X":
            sent.append((int(w[1], 16), bytes.fromhex(w[2]) if len(w) > 2 else b""))
        elif w[0] == "T":
            ticks.append(Tick(int(w[2]), int(w[3]), int(w[4]), sent))
            sent = []
    return ticks


def _reference(scenario: Scenario, cfg: EcuConfig) -> tuple[list[tuple[int, bytes, int]],
                                                           list[list[tuple[int, bytes]]]]:
    """The stop closed over abs-ecu's node (the Python reference, ``cfg``): the plant's frames in order and,
    per sensor set, the frames the node sent."""
    frames: list[tuple[int, bytes, int]] = []
    sent: list[list[tuple[int, bytes]]] = []

    def keep(_k: int, node: EcuNode, plant_run: object) -> None:
        period = [(fid, bytes(data), dlc) for fid, data, dlc in plant_run.outgoing()]  # type: ignore[attr-defined]
        frames.extend(period)
        if any(fid == TRIGGER_ID for fid, _, _ in period):
            sent.append([(node.tx[j].frame_id, bytes(node.tx[j].buf)[:node.tx[j].length])
                         for j in range(node.n_tx)])

    codec_loop.run(scenario, ecu=cfg, observer=keep)
    return frames, sent


CASES = {
    # SIM_Control's road and sensing followed (--road auto --sensing auto, both targets)
    "auto-follows-wet-asphalt": ("wet_asphalt", "realistic", {}, (AUTO, AUTO, 0)),
    "auto-follows-jennite-ideal-paper": ("wet_jennite", "ideal", {"target_mode": "paper"}, (AUTO, AUTO, 1)),
    # a fixed road / sensing wins over SIM_Control's
    "fixed-jennite-ideal-on-dry": ("dry_asphalt", "realistic", {"road": Road.WET_JENNITE, "sensing": "ideal"},
                                   (int(Road.WET_JENNITE), int(SensingMode.IDEAL), 0)),
    # a custom road (split-mu) is braked in adaptive mode
    "custom-road-adaptive": ("dry_asphalt|wet_jennite", "realistic", {}, (AUTO, AUTO, 0)),
}


@needs_gcc
@pytest.mark.parametrize("case", list(CASES))
def test_the_executables_node_follows_the_calibration_like_abs_ecu(node_program: Path, case: str) -> None:
    """Every frame the executable's node sends, every period of a stop, equals abs-ecu's node's (the Python
    reference with the same --road / --sensing / --target), byte for byte: the table, the switch on
    SIM_Control before the start and the fixed choices are abs-ecu's."""
    road, sensing, cfg, args = CASES[case]
    frames, ref = _reference(Scenario(road=road, initial_speed_mps=8.0, sensing=sensing, seed=1),
                             EcuConfig(ecu_backend="python", **cfg))  # type: ignore[arg-type]
    ticks = _drive(node_program, args, frames)
    assert len(ticks) == len(ref) > 500
    assert [t.sent for t in ticks] == ref
    assert all(t.refused == 0 for t in ticks) and ticks[-1].kicks == len(ticks)
    # the stop really modulated (a calibration mix-up shows as different commands above, not as a no-op)
    assert sum(1 for t in ticks for fid, data in t.sent if fid == CMD_ID and
               any(DB.decode_message(fid, data)[f"VlvMode_{w}"] != "PASS_THROUGH"
                   for w in ("FL", "FR", "RL", "RR"))) > 100


@needs_gcc
def test_paper_target_refuses_a_custom_road_like_abs_ecu(node_program: Path) -> None:
    """--target paper with SIM_Control reporting a custom road: abs-ecu's node raises
    CalibrationRefusedError; the executable's node refuses the same tick (no watchdog kick, the safe command
    only), and its stopping ticks end in FAILSAFE (the internal error latched) at 0 V, PASS_THROUGH, with
    the discharge request, as abs-ecu's send_safe after the refusal."""
    frames, _ = _reference(Scenario(road="dry_asphalt|wet_jennite", initial_speed_mps=8.0), EcuConfig())
    first_set = frames[: next(i for i, f in enumerate(frames) if f[0] == TRIGGER_ID) + 1]
    py = EcuNode(EcuConfig(target_mode="paper", ecu_backend="python"))
    for fid, data, dlc in first_set:
        py.on_frame(fid, data, dlc, 0)
    with pytest.raises(CalibrationRefusedError, match="custom road"):
        py.cycle(0)
    ticks = _drive(node_program, (AUTO, AUTO, 1), first_set, stop_ticks=3)
    assert [(t.refused, t.kicks) for t in ticks] == [(1, 0), (1, 0), (1, 0), (1, 0)]
    assert [fid for fid, _ in ticks[0].sent] == [CMD_ID]
    for t in ticks:
        cmd = DB.decode_message(CMD_ID, dict(t.sent)[CMD_ID], decode_choices=False)
        assert [cmd[f"VlvMode_{w}"] for w in ("FL", "FR", "RL", "RR")] == [0] * 4
        assert [cmd[f"PzCmdVolt_{w}"] for w in ("FL", "FR", "RL", "RR")] == [0.0] * 4
    status = DB.decode_message(STATUS.frame_id, dict(ticks[-1].sent)[STATUS.frame_id], decode_choices=False)
    assert status["EcuMode"] == Mode.FAILSAFE and status["PzDischReq"] == 1 and ticks[-1].zero == 1
    # abs-ecu's reaction to the same refusal (EcuRuntime._cycle: internal error, send_safe)
    py.safety.internal_error = 1
    py.cycle(0, stopping=True)
    py_status = DB.decode_message(STATUS.frame_id, bytes(py.tx[1].buf), decode_choices=False)
    assert py_status["EcuMode"] == status["EcuMode"] and py_status["PzDischReq"] == 1
