"""The slip RMS metric (plant_sim.metrics): one definition, in a series form and a streaming form, used by
the plant process and the offline loop."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from plant_sim.metrics import (
    SLIP_RMS_MIN_SPEED_MPS,
    SLIP_RMS_START_S,
    accumulate_slip_error,
    slip_rms,
    slip_rms_from_sums,
    slip_rms_window,
)

ROOT = Path(__file__).resolve().parents[1]


def _series(n: int = 500, seed: int = 4) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3 + 0.1
    v = np.linspace(20.0, 0.5, n)
    slip = rng.uniform(0.0, 0.4, (n, 4))
    peak = rng.uniform(0.1, 0.2, (n, 4))
    return t, v, slip, peak


def test_window_is_after_reaching_and_above_hand_back_speed() -> None:
    onset = 0.05
    t = np.array([onset + SLIP_RMS_START_S - 1e-6, onset + SLIP_RMS_START_S, 1.0, 1.0])
    v = np.array([10.0, 10.0, SLIP_RMS_MIN_SPEED_MPS, SLIP_RMS_MIN_SPEED_MPS - 1e-9])
    assert slip_rms_window(t, v, onset).tolist() == [False, True, True, False]


def test_series_form_is_the_root_mean_square_per_wheel() -> None:
    t, v, slip, peak = _series()
    w = slip_rms_window(t, v, 0.0)
    assert 0 < w.sum() < len(t)
    got = slip_rms(slip, peak, w)
    for i in range(4):
        e = [slip[k, i] - peak[k, i] for k in range(len(t)) if w[k]]
        assert got[i] == pytest.approx(math.sqrt(sum(x * x for x in e) / len(e)), rel=1e-12)


def test_empty_window_is_nan() -> None:
    t, _, slip, peak = _series()
    assert all(math.isnan(x) for x in slip_rms(slip, peak, np.zeros(len(t), dtype=bool)))
    assert np.isnan(slip_rms_from_sums(np.zeros((4, 3)), np.zeros(3))).all()


def test_streaming_form_on_a_batch_equals_the_series_form() -> None:
    """(4, M) vehicles, one period at a time (as sim.batch runs), against each vehicle's recorded series."""
    m = 3
    runs = [_series(seed=s) for s in range(m)]
    sq, count = np.zeros((4, m)), np.zeros(m)
    for k in range(len(runs[0][0])):
        t = np.array([r[0][k] for r in runs])
        v = np.array([r[1][k] for r in runs])
        slip = np.array([r[2][k] for r in runs]).T  # (4, M)
        peak = np.array([r[3][k] for r in runs]).T
        accumulate_slip_error(sq, count, slip, peak, slip_rms_window(t, v, 0.0))
    streamed = slip_rms_from_sums(sq, count)
    for j, (t, v, slip, peak) in enumerate(runs):
        assert streamed[:, j] == pytest.approx(slip_rms(slip, peak, slip_rms_window(t, v, 0.0)), rel=1e-12)


@pytest.mark.parametrize("path", ["plant_sim/runtime.py", "sim/offline.py"])
def test_runners_use_the_one_definition(path: str) -> None:
    """The plant process and the offline loop call plant_sim.metrics and compute no RMS of their own."""
    tree = ast.parse((ROOT / path).read_text())
    imported = {a.name for n in ast.walk(tree)
                if isinstance(n, ast.ImportFrom) and n.module == "plant_sim.metrics" for a in n.names}
    assert {"slip_rms", "slip_rms_window"} <= imported
    calls = {n.func.attr for n in ast.walk(tree)
             if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)}
    assert "sqrt" not in calls, f"{path} computes a root of its own"
