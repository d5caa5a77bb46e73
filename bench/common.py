"""Helpers shared by the benchmarks: percentiles, goal verdicts, JSON output, machine description.

Benchmarks report figures, they never assert on them (tests check behaviour only).  On the shared
2-core machines absolute times are noisy, so every benchmark also measures its baseline in the same
run and reports the ratio.
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from common.outputs import atomic_write_text


def percentile(samples: Sequence[float], q: float) -> float:
    """The ``q``-th percentile (0..100) of ``samples`` by the nearest-rank method (no interpolation)."""
    if not samples:
        return float("nan")
    s = sorted(samples)
    k = min(len(s) - 1, max(0, math.ceil(q / 100.0 * len(s)) - 1))
    return float(s[k])


def verdict(value: float, goal: float, higher_is_better: bool) -> str:
    """``met`` or ``MISSED by x%`` for a figure against its goal."""
    ok = value >= goal if higher_is_better else value <= goal
    if ok:
        return "met"
    if goal == 0.0:
        return "MISSED"
    if higher_is_better:
        return f"MISSED ({100.0 * value / goal:.0f} % of the goal)"
    return f"MISSED by {100.0 * (value / goal - 1.0):.0f} %"


def goal_row(name: str, value: float, goal: float, unit: str, higher_is_better: bool) -> dict[str, Any]:
    """One entry of a benchmark's ``goals`` list (rendered into bench/README.md by bench.all)."""
    op = ">=" if higher_is_better else "<="
    return {
        "name": name,
        "value": value,
        "goal": goal,
        "unit": unit,
        "op": op,
        "verdict": verdict(value, goal, higher_is_better),
    }


def format_goals(goals: list[dict[str, Any]]) -> str:
    """Readable lines ``name: value unit (goal op g unit): verdict``."""
    lines = []
    for g in goals:
        lines.append(
            f"  {g['name']:34s} {g['value']:12.3f} {g['unit']:6s} "
            f"(goal {g['op']} {g['goal']:g} {g['unit']}): {g['verdict']}"
        )
    return "\n".join(lines)


def write_json(path: Path | None, result: Any) -> None:
    """Write ``result`` as JSON, atomically (parent folders created); no-op without a path."""
    if path is None:
        return
    atomic_write_text(path, json.dumps(result, indent=2, default=float) + "\n")


def machine() -> dict[str, Any]:
    """CPU model, core count, OS, Python and numpy versions of this machine."""
    import numpy as np

    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count() or 0
    return {
        "cpu": cpu,
        "cores": cores,
        "os": f"{platform.system()} {platform.release()}",
        "python": sys.version.split()[0],
        "implementation": platform.python_implementation(),
        "numpy": np.__version__,
    }
