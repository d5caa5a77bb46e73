"""Summary of a sweep table: percentiles per surface, the worst stops, a sensitivity ranking.

Sensitivity is Spearman's rank correlation between each varied parameter and the spec's ``rank_by``
outcome, computed within each surface (the surface alone moves every outcome; ranking across surfaces
would mostly rank the surface).  ``|rho|`` near 1: the outcome follows the parameter monotonically; near
0: no monotone influence (it may still act non-monotonically; the scatter plots show it).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim.sweep.results import Table
from sim.sweep.spec import OUTCOMES, PARAMETERS, SweepSpec

PERCENTILES = (1, 5, 50, 95, 99)


def ranks(x: np.ndarray) -> np.ndarray:
    """Ranks 0..n-1 with ties averaged (Spearman's convention)."""
    order = np.argsort(x, kind="stable")
    r = np.empty(x.shape[0])
    r[order] = np.arange(x.shape[0], dtype=float)
    _, inv, counts = np.unique(x, return_inverse=True, return_counts=True)
    if counts.max() > 1:
        sums = np.bincount(inv, weights=r)
        r = (sums / counts)[inv]
    return r


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman rank correlation of finite pairs (NaN for fewer than 3 or a constant column)."""
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3:
        return math.nan
    rx, ry = ranks(x[ok]), ranks(y[ok])
    sx, sy = rx.std(), ry.std()
    if sx == 0.0 or sy == 0.0:
        return math.nan
    return float(np.mean((rx - rx.mean()) * (ry - ry.mean())) / (sx * sy))


def varied_columns(spec: SweepSpec) -> list[str]:
    """The table columns of the varied numeric parameters."""
    out = []
    for name in spec.varied():
        p = PARAMETERS[name]
        if p.quantity != "name":
            out.extend(p.columns())
    return out


def _pct(x: np.ndarray) -> dict[str, float]:
    x = x[np.isfinite(x)]
    d = {f"p{q}": float(np.percentile(x, q)) if x.size else math.nan for q in PERCENTILES}
    d["min"] = float(x.min()) if x.size else math.nan
    d["max"] = float(x.max()) if x.size else math.nan
    d["mean"] = float(x.mean()) if x.size else math.nan
    return d


def _row(table: Table, i: int, keys: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k in keys:
        v = table[k][i]
        out[k] = v.item() if hasattr(v, "item") else v
    return out


def summarise(spec: SweepSpec, table: Table) -> dict[str, Any]:
    """The summary as a JSON-ready dict (see the module docstring)."""
    metric = spec.rank_by
    worse_high = OUTCOMES[metric]
    params = varied_columns(spec)
    all_params = [c for p in PARAMETERS.values() for c in p.columns()]
    surfaces = table["surface"]
    per_surface: dict[str, Any] = {}
    keep = ["stop", "surface", *all_params, *OUTCOMES]
    for s in dict.fromkeys(surfaces.tolist()):
        m = surfaces == s
        sub = {k: v[m] for k, v in table.items()}
        sens = [{"parameter": c, "spearman_rho": spearman(sub[c], sub[metric])} for c in params]
        sens.sort(key=lambda e: -abs(e["spearman_rho"]) if math.isfinite(e["spearman_rho"]) else 0.0)
        y = sub[metric].astype(float)
        key = np.where(np.isfinite(y), y, -np.inf if worse_high else np.inf)
        order = np.argsort(-key if worse_high else key, kind="stable")[: spec.worst]
        margin = sub["robust_margin_per_s2"]
        checked = np.isfinite(margin)
        per_surface[str(s)] = {
            "stops": int(m.sum()),
            "stopped_percent": 100.0 * float(sub["stopped"].mean()),
            "robustness_held_percent": 100.0 * float((margin[checked] > 0.0).sum())
            / max(1, int(checked.sum())),
            "metrics": {k: _pct(sub[k].astype(float)) for k in spec.metrics},
            "sensitivity": sens,
            "worst": [_row(sub, int(i), keep) for i in order],
        }
    return {
        "name": spec.name,
        "stops": int(table["stop"].shape[0]),
        "cases": len(spec.cases()),
        "rank_by": metric,
        "rank_by_worse": "higher" if worse_high else "lower",
        "varied": params,
        "per_surface": per_surface,
    }


def format_summary(s: dict[str, Any], top: int = 5) -> str:
    """Readable text of :func:`summarise`'s result."""
    lines = [f"sweep {s['name']}: {s['stops']} stops in {s['cases']} case(s); worst by {s['rank_by']} "
             f"({s['rank_by_worse']} is worse)"]
    for surf, d in s["per_surface"].items():
        lines.append(f"{surf}: {d['stops']} stops, {d['stopped_percent']:.1f} % stopped, eq. 33 held in "
                     f"{d['robustness_held_percent']:.1f} %")
        lines.append(f"  {'metric':22s} {'p1':>10s} {'p5':>10s} {'p50':>10s} {'p95':>10s} {'p99':>10s}")
        for k, p in d["metrics"].items():
            lines.append(f"  {k:22s} " + " ".join(f"{p[f'p{q}']:10.4g}" for q in PERCENTILES))
        sens = [e for e in d["sensitivity"][:top] if math.isfinite(e["spearman_rho"])]
        if sens:
            lines.append(f"  sensitivity of {s['rank_by']} (Spearman rho): "
                         + ", ".join(f"{e['parameter']} {e['spearman_rho']:+.2f}" for e in sens))
        for w in d["worst"][:top]:
            pars = ", ".join(f"{c} {w[c]:.3g}" for c in s["varied"])
            lines.append(f"  worst: stop {w['stop']}, {s['rank_by']} {w[s['rank_by']]:.4g}, "
                         f"distance {w['distance_m']:.2f} m; {pars}")
    return "\n".join(lines)
