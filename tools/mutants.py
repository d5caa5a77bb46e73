"""Planted bugs: ``python -m tools.mutants [--only ID ...] [--list] [--write-doc] [--json PATH]``.

Each :class:`Mutant` is one small, deliberate bug (a text replacement in one file). The tool copies the source
tree to a temporary folder, plants one mutant there, runs only the test files that should catch it and records
whether they did (pytest exit status 1) and which test failed first; the copy is deleted. The Python backends
run (``ABS_CODEC_BACKEND=python``, ``ABS_CORE_BACKEND=python``; the copy holds no compiled extension either),
so a mutant in Python code that also has a C port is what executes. ``--write-doc`` regenerates the table of
planted bugs in docs/testing.md; tests/test_mutants.py checks that table against :data:`MUTANTS` and runs one
cheap mutant. Exit status: 0 if every mutant run was caught, 1 otherwise.

A mutant whose text is not found exactly once is an error (the code moved: update the mutant), as is a test
run that neither passes nor fails (collection error, crash), and so is a "catch" by a test that fails on
the copy without the mutant too (the first failing test is re-run on the unmutated copy): such a mutant
proves nothing. The copy is imported alone: an editable install of this tree (``pip install -e``) puts a
finder on ``sys.meta_path`` that would hand the copy this tree's compiled extensions (the C node, the C
safety), so the test processes start with a ``sitecustomize`` that removes it.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Final

ROOT: Final = Path(__file__).resolve().parents[1]
DOC: Final = ROOT / "docs" / "testing.md"
IGNORE: Final = shutil.ignore_patterns(".git", ".venv", "build", "dist", "out", "*.egg-info", "__pycache__",
                                       "*.so", ".hypothesis", ".pytest_cache", ".ruff_cache")
ENV: Final = {"ABS_CODEC_BACKEND": "python", "ABS_CORE_BACKEND": "python"}
# Imported first by every Python process of a mutant's test run (PYTHONPATH): drops setuptools' editable
# finder (a class on sys.meta_path), which would resolve the copy's missing extensions to this tree's builds.
ISOLATE: Final = (
    "import sys\n"
    "sys.meta_path[:] = [f for f in sys.meta_path if getattr(f, '__name__', '') != '_EditableFinder']\n"
)


@dataclass(frozen=True)
class Mutant:
    """One planted bug: ``old`` replaced by ``new`` (found exactly once) in ``path``; ``tests`` must fail."""

    id: str
    area: str  # core | codec | E2E | supervision | plant | docs
    bug: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]


MUTANTS: Final[tuple[Mutant, ...]] = (
    # --- the ones issue 18 found missed
    Mutant("com-slots-no-ampfault", "supervision",
           "PIEZO_AmpFault removed from COM_SLOTS (its loss is no fault)",
           "controller/safety/rx.py",
           "COM_SLOTS: Final = (SLOT_PRESSURE, SLOT_WSS_FRONT, SLOT_WSS_REAR, SLOT_VEH, SLOT_AMP_STATUS, "
           "SLOT_AMP_FAULT)",
           "COM_SLOTS: Final = (SLOT_PRESSURE, SLOT_WSS_FRONT, SLOT_WSS_REAR, SLOT_VEH, SLOT_AMP_STATUS)",
           ("tests/test_supervision_spec.py",)),
    Mutant("no-wss-dropout", "supervision", "WSS_DROPOUT monitor never fails",
           "controller/safety/monitors.py",
           "raw[b_dropout + i] = 1 if now_ns - zero_since[i] >= WSS_DROPOUT_S * 1e9 else -1",
           "raw[b_dropout + i] = -1",
           ("tests/test_fault_kinds.py",)),
    Mutant("no-prs-plausibility", "supervision", "PRS_PLAUSIBILITY monitor never fails",
           "controller/safety/monitors.py",
           "raw[b_prs + i] = 1 if now_ns - bad_since[i] >= PRS_RESIDUAL_S * 1e9 else -1",
           "raw[b_prs + i] = -1",
           ("tests/test_fault_kinds.py",)),
    Mutant("flood-500k", "plant", "bus-flood model at 500 kbit/s instead of the DBC's 1 Mbit/s",
           "plant_sim/faults.py", "self.bitrate_bps = bitrate_bps(db)", "self.bitrate_bps = 500_000",
           ("tests/test_fault_table.py",)),
    Mutant("fault-table-stale", "docs", "a row of the fault table in docs/reliability.md goes stale",
           "docs/reliability.md", "| none (reference) | - | - | - | ACTIVE |",
           "| none (reference) | - | - | - | DEGRADED |",
           ("tests/test_fault_table.py::test_docs_reliability_fault_table_is_current",)),
    Mutant("mu-lock-dry", "plant", "dry-asphalt locked-wheel friction 1.5 % low (0.7988 -> 0.7870), "
           "inside the old tolerances (4 %, 2 points)", "plant_sim/surfaces/dry_asphalt.toml",
           "mu_lock = 0.7988", "mu_lock = 0.7870", ("tests/test_paper_table2.py",)),
    Mutant("arm-at-abs-off", "core", "ABS arms above abs_off_speed_mps instead of abs_on_speed_mps",
           "controller/core/step.py", "if pedal and s.braking == 0 and speed_mps > p.abs_on_speed_mps:",
           "if pedal and s.braking == 0 and speed_mps > p.abs_off_speed_mps:", ("tests/test_activation.py",)),
    # --- core
    Mutant("arm-without-edge", "core", "ABS arms whenever braking above abs_on, not only on the braking edge",
           "controller/core/step.py", "if pedal and s.braking == 0 and speed_mps > p.abs_on_speed_mps:",
           "if pedal and speed_mps > p.abs_on_speed_mps:", ("tests/test_activation.py",)),
    Mutant("handback-at-abs-on", "core", "hand-back below abs_on_speed_mps instead of abs_off_speed_mps",
           "controller/core/step.py", "if not pedal or speed_mps < p.abs_off_speed_mps:",
           "if not pedal or speed_mps < p.abs_on_speed_mps:", ("tests/test_activation.py",)),
    Mutant("underbrake-no-reset", "core", "under-braking timer not restarted when the condition breaks",
           "controller/core/step.py",
           "    else:\n        s.underbrake_ticks[i] = 0\n    return True",
           "    else:\n        pass\n    return True",
           ("tests/test_activation.py",)),
    Mutant("smc-surface-sign", "core", "sliding surface s = C e1 - e2 (sign of the slip-rate term)",
           "controller/core/smc.py", "return p.c_lambda_per_s * (slip - target_slip) + slip_rate",
           "return p.c_lambda_per_s * (slip - target_slip) - slip_rate",
           ("tests/test_smc.py", "tests/test_paper_table2.py")),
    # --- codec
    Mutant("codec-nan-not-sna", "codec", "NaN packs the initial value instead of the SNA code",
           "dbc/codec.py", "return self.sna_raw if self.sna_raw is not None else self.initial_raw",
           "return self.initial_raw", ("tests/test_codec.py", "tests/test_fault_kinds.py")),
    Mutant("codec-sna-not-decoded", "codec", "an SNA raw value decodes as a number (no SNA flag)",
           "dbc/codec.py", 'f"    if r == {spec.sna_raw}:",', 'f"    if r == {spec.sna_raw} + 1:",',
           ("tests/test_codec.py", "tests/test_fault_kinds.py")),
    # --- E2E
    Mutant("e2e-counter-wraps-at-15", "E2E", "sender counter runs 0..15 (0xF sent)", "dbc/e2e.py",
           "    if counter >= COUNTER_MAX:\n        return 0\n    return counter + 1",
           "    if counter >= COUNTER_MAX + 1:\n        return 0\n    return counter + 1",
           ("tests/test_e2e.py", "tests/test_oracles.py")),
    Mutant("e2e-crc-both-bytes", "E2E", "CRC starts over both Data-ID bytes (P11 mode BOTH, not NIBBLE)",
           "dbc/e2e.py", "return table[table[data_id & 0xFF]]",
           "return table[table[data_id & 0xFF] ^ (data_id >> 8)]",
           ("tests/test_oracles.py",)),
    Mutant("e2e-repeated-is-ok", "E2E", "a repeated counter is accepted as OK (frozen sender unseen)",
           "dbc/e2e.py", "        if delta == 0:\n            status = _REPEATED",
           "        if delta == 0:\n            status = _OK",
           ("tests/test_e2e.py", "tests/test_supervision_spec.py")),
    # --- supervision
    Mutant("timeout-5-cycles", "supervision", "reception timeout 5 instead of 4 cycles",
           "controller/safety/rx.py", "TIMEOUT_CYCLES: Final = 4", "TIMEOUT_CYCLES: Final = 5",
           ("tests/test_supervision_spec.py",)),
    Mutant("e2e-window-tolerates-2", "supervision", "E2E_SM stays VALID with 2 errors in the window",
           "controller/safety/rx.py", "MAX_ERR_VALID: Final = 1", "MAX_ERR_VALID: Final = 2",
           ("tests/test_supervision_spec.py",)),
    Mutant("amp-short-passive", "supervision", "amplifier short is PASSIVE (recoverable) instead of FAILSAFE",
           "controller/safety/dtc.py",
           "FaultKind.AMP_SHORT: FaultClass(Reaction.FAILSAFE, True,",
           "FaultKind.AMP_SHORT: FaultClass(Reaction.PASSIVE, True,",
           ("tests/test_fault_kinds.py",)),
    Mutant("acc-dtc-code", "supervision", "accelerometer DTC C0191-29 instead of C0190-29",
           "controller/safety/dtc.py", '"C", (0x0190,), 0x29)', '"C", (0x0191,), 0x29)',
           ("tests/test_fault_kinds.py",)),
    Mutant("spread-not-latched", "supervision", "WSS_SPREAD not latched (a stuck sensor trusted again)",
           "controller/safety/dtc.py",
           "FaultKind.WSS_SPREAD: FaultClass(Reaction.WHEEL, True,",
           "FaultKind.WSS_SPREAD: FaultClass(Reaction.WHEEL, False,",
           ("tests/test_fault_kinds.py",)),
    Mutant("heal-twice-as-fast", "supervision",
           "DTC healing -4 per period instead of -2 (passes after 64 ms)",
           "controller/safety/dtc.py", "FDC_STEP_DOWN: Final = 2", "FDC_STEP_DOWN: Final = 4",
           ("tests/test_supervision_spec.py",)),
    Mutant("no-prs-stuck", "supervision", "PRS_STUCK monitor never fails (a frozen pressure reading trusted)",
           "controller/safety/monitors.py",
           "raw[b_stk + i] = 1 if now_ns - stk_since[i] >= PRS_STUCK_S * 1e9 else -1",
           "raw[b_stk + i] = -1",
           ("tests/test_fault_kinds.py",)),
    Mutant("no-bus-off-dtc", "supervision", "CAN_BUS_OFF monitor never fails (no U0001-88 while off the bus)",
           "controller/safety/monitors.py",
           "self.raw[self._b_bus_off] = 1 if can_state >= _CAN_BUS_OFF_STATE else -1",
           "self.raw[self._b_bus_off] = -1",
           ("tests/test_fault_kinds.py",)),
    Mutant("bus-off-degraded", "supervision",
           "bus-off DTC U0001-88 reacts as a sensor fault (DEGRADED) instead of PASSIVE",
           "controller/safety/dtc.py",
           "FaultKind.CAN_BUS_OFF: FaultClass(Reaction.PASSIVE, False,",
           "FaultKind.CAN_BUS_OFF: FaultClass(Reaction.SENSOR, False,",
           ("tests/test_fault_kinds.py",)),
    Mutant("bus-off-dtc-code", "supervision", "bus-off reported as U0001-87 (missing message) instead of -88",
           "controller/safety/dtc.py",
           '"U", (0x0001,), 0x88)',
           '"U", (0x0001,), 0x87)',
           ("tests/test_fault_kinds.py",)),
    Mutant("error-passive-only-when-off", "supervision",
           "CAN_ERROR_PASSIVE (U0001-8F) only from bus-off on, not while error passive",
           "controller/safety/monitors.py",
           "self.raw[self._b_can_passive] = 1 if can_state >= _CAN_PASSIVE else -1",
           "self.raw[self._b_can_passive] = 1 if can_state > _CAN_PASSIVE else -1",
           ("tests/test_fault_kinds.py",)),
    Mutant("error-passive-latched", "supervision",
           "error-passive DTC U0001-8F latched (never heals after the controller is error active again)",
           "controller/safety/dtc.py",
           "FaultKind.CAN_ERROR_PASSIVE: FaultClass(Reaction.WARNING, False,",
           "FaultKind.CAN_ERROR_PASSIVE: FaultClass(Reaction.WARNING, True,",
           ("tests/test_fault_kinds.py",)),
    # --- plant
    Mutant("frame-loss-ignores-rate", "plant", "frame_loss drops every frame whatever its rate",
           "plant_sim/faults.py", 'if s.kind == "frame_loss" and self.rng.random() < s.rate:',
           'if s.kind == "frame_loss":', ("tests/test_fault_table.py",)),
    Mutant("amp-short-reports-open", "plant", "an injected amplifier short reports OPEN_LOAD",
           "plant_sim/faults.py", "self.amp_fault[s.wheel] = AmpFault.SHORT",
           "self.amp_fault[s.wheel] = AmpFault.OPEN_LOAD", ("tests/test_fault_table.py",)),
    Mutant("load-transfer-sign", "plant", "load transfer to the rear axle when braking (sign of a_x h_cg)",
           "plant_sim/dynamics.py", "front = k * (vp.g_mps2 * vp.l_rear_m - ax_mps2 * vp.h_cg_m)",
           "front = k * (vp.g_mps2 * vp.l_rear_m + ax_mps2 * vp.h_cg_m)", ("tests/test_dynamics.py",)),
)


def plant(mutant: Mutant, tree: Path) -> None:
    """Apply ``mutant`` to the copy ``tree`` (``ValueError`` unless its text occurs exactly once)."""
    path = tree / mutant.path
    text = path.read_text()
    n = text.count(mutant.old)
    if n != 1:
        raise ValueError(f"mutant {mutant.id}: its text occurs {n} times in {mutant.path} (expected once)")
    path.write_text(text.replace(mutant.old, mutant.new))


def run_one(mutant: Mutant, timeout_s: float = 900.0) -> dict[str, object]:
    """Plant ``mutant`` in a temporary copy of the tree and run its tests; returns the result row."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"mutant-{mutant.id}-") as tmp:
        tree = Path(tmp) / "tree"
        shutil.copytree(ROOT, tree, ignore=IGNORE)
        try:
            plant(mutant, tree)
        except ValueError as exc:
            return {"id": mutant.id, "result": "error", "caught_by": "", "detail": str(exc), "wall_s": 0.0}
        boot = Path(tmp) / "isolate"
        boot.mkdir()
        (boot / "sitecustomize.py").write_text(ISOLATE)
        env = {**os.environ, **ENV, "PYTHONPATH": f"{boot}{os.pathsep}{tree}", "PYTHONDONTWRITEBYTECODE": "1"}

        def pytest(*tests: str) -> subprocess.CompletedProcess[str]:
            cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-p", "no:randomly",
                   "--no-header", "-rf", "-o", "addopts=", *tests]
            return subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, timeout=timeout_s,
                                  check=False)

        proc = pytest(*mutant.tests)
        out = proc.stdout + proc.stderr
        failed = re.findall(r"^FAILED (\S+)", out, flags=re.M)
        if proc.returncode == 1 and failed:
            result, caught_by = "caught", failed[0].split(" ")[0]
            (tree / mutant.path).write_text((ROOT / mutant.path).read_text())  # the mutant taken out again
            again = pytest(caught_by)
            if again.returncode != 0:  # it fails without the mutant: the catch proves nothing
                result, caught_by = "error", ""
                out += f"\n{failed[0]} fails without the mutant too (exit {again.returncode})"
        elif proc.returncode == 0:
            result, caught_by = "survived", ""
        else:
            result, caught_by = "error", ""
    tail = "\n".join(out.strip().splitlines()[-3:])
    return {"id": mutant.id, "result": result, "caught_by": caught_by, "detail": tail,
            "wall_s": round(time.perf_counter() - t0, 1)}


def table(rows: dict[str, dict[str, object]]) -> str:
    """The markdown table of :data:`MUTANTS` with the results in ``rows`` (id -> run_one result)."""
    out = ["| id | area | planted bug | where | tests run | caught by (first failing test) |",
           "|---|---|---|---|---|---|"]
    for m in MUTANTS:
        r = rows.get(m.id, {})
        caught = f"`{r['caught_by']}`" if r.get("result") == "caught" else str(r.get("result", "not run"))
        tests = ", ".join(f"`{t}`" for t in m.tests)
        out.append(f"| {m.id} | {m.area} | {m.bug} | `{m.path}` | {tests} | {caught} |")
    return "\n".join(out)


def doc_rows(path: Path = DOC) -> dict[str, dict[str, str]]:
    """The table of planted bugs in ``path`` as id -> columns (for the consistency test and --only runs)."""
    block = _block(path.read_text())
    rows: dict[str, dict[str, str]] = {}
    for line in block.splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 6:
            caught = cells[5].strip("`")
            rows[cells[0]] = {"area": cells[1], "bug": cells[2], "path": cells[3].strip("`"),
                              "tests": cells[4], "caught_by": caught,
                              "result": "caught" if cells[5].startswith("`") else caught}
    return rows


_BEGIN, _END = "<!-- BEGIN tools.mutants -->", "<!-- END tools.mutants -->"


def _block(text: str) -> str:
    m = re.search(re.escape(_BEGIN) + r"\n(.*?)" + re.escape(_END), text, flags=re.S)
    if m is None:
        raise ValueError(f"{DOC} has no tools.mutants markers")
    return m.group(1).rstrip("\n")


def write_doc(md: str, path: Path = DOC) -> None:
    text = path.read_text()
    _block(text)
    new = re.sub(re.escape(_BEGIN) + r"\n.*?" + re.escape(_END), lambda _: f"{_BEGIN}\n{md}\n{_END}", text,
                 flags=re.S)
    path.write_text(new)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.mutants", description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="+", metavar="ID", help="run these mutants only")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--write-doc", action="store_true", help="rewrite the table in docs/testing.md")
    ap.add_argument("--json", type=Path, help="write the results as JSON")
    ns = ap.parse_args(argv)
    ids = {m.id for m in MUTANTS}
    if ns.list:
        for m in MUTANTS:
            print(f"{m.id:26s} {m.area:12s} {m.bug}")
        return 0
    unknown = sorted(set(ns.only or ()) - ids)
    if unknown:
        print(f"python -m tools.mutants: unknown mutant(s): {', '.join(unknown)} (see --list)",
              file=sys.stderr)
        return 2
    chosen = [m for m in MUTANTS if not ns.only or m.id in ns.only]
    results: dict[str, dict[str, object]] = {}
    for j, m in enumerate(chosen, 1):
        r = run_one(m)
        results[m.id] = r
        what = r["caught_by"] or r["detail"]
        print(f"[{j}/{len(chosen)}] {m.id:26s} {r['result']:8s} {what}  ({r['wall_s']} s)", flush=True)
    if ns.json is not None:
        ns.json.write_text(json.dumps(results, indent=2) + "\n")
    if ns.write_doc:
        merged: dict[str, dict[str, object]] = {k: dict(v) for k, v in doc_rows().items()} if ns.only else {}
        merged.update(results)
        write_doc(table(merged))
    bad = [k for k, r in results.items() if r["result"] != "caught"]
    if bad:
        print(f"not caught: {', '.join(bad)}", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
