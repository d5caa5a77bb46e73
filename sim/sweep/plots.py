"""Figures of a sweep: outcome distributions, the worst stops, distance against the top-ranked parameters."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from common.outputs import atomic_path
from sim.sweep.results import Table
from sim.sweep.spec import SweepSpec
from sim.sweep.summary import varied_columns


def _save(fig: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)


def plot_all(spec: SweepSpec, table: Table, summary: dict[str, Any], folder: Path, top: int = 4
             ) -> list[Path]:
    """Write ``distributions.png``, ``worst.png`` and ``sensitivity.png`` into ``folder``; their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    surfaces = list(summary["per_surface"])
    written = []

    metrics = list(spec.metrics)
    ncol = min(3, len(metrics))
    nrow = math.ceil(len(metrics) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.3 * ncol, 3.2 * nrow), squeeze=False)
    for ax, m in zip(axes.flat, metrics, strict=False):
        for s in surfaces:
            x = table[m][table["surface"] == s].astype(float)
            x = x[np.isfinite(x)]
            if x.size:
                ax.hist(x, bins=40, alpha=0.55, label=s)
        ax.set_xlabel(m)
        ax.set_ylabel("stops")
    for ax in list(axes.flat)[len(metrics):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(f"{spec.name}: outcome distributions ({summary['stops']} stops)")
    _save(fig, folder / "distributions.png")
    written.append(folder / "distributions.png")

    # worst stops: their parameters normalised over the sweep's range (grey: middle 90 % of all stops)
    params = varied_columns(spec)
    fig, ax = plt.subplots(figsize=(max(6.0, 0.8 * len(params) + 2.0), 4.0))
    worst = [w for d in summary["per_surface"].values() for w in d["worst"][:3]]
    if params and worst:
        lo = np.array([np.nanmin(table[c]) for c in params])
        span = np.array([np.nanmax(table[c]) for c in params]) - lo
        span[span == 0.0] = 1.0
        norm = np.array([(table[c] - lo[j]) / span[j] for j, c in enumerate(params)])
        x = np.arange(len(params))
        ax.fill_between(x, np.percentile(norm, 5, axis=1), np.percentile(norm, 95, axis=1), color="0.85",
                        label="all stops, 5-95 %")
        for w in worst:
            y = [(w[c] - lo[j]) / span[j] for j, c in enumerate(params)]
            ax.plot(x, y, marker="o", lw=1, label=f"stop {w['stop']} ({w['surface']}): "
                    f"{summary['rank_by']} {w[summary['rank_by']]:.3g}")
        ax.set_xticks(x, params, rotation=45, ha="right")
        ax.set_ylabel("parameter, normalised to its range")
        ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.set_title(f"worst stops by {summary['rank_by']} (3 per surface)")
    _save(fig, folder / "worst.png")
    written.append(folder / "worst.png")

    # distance against the parameters ranked first (mean |rho| over the surfaces)
    score: dict[str, float] = {}
    for d in summary["per_surface"].values():
        for e in d["sensitivity"]:
            r = e["spearman_rho"]
            score[e["parameter"]] = score.get(e["parameter"], 0.0) + (abs(r) if math.isfinite(r) else 0.0)
    ranked = sorted(score, key=lambda c: -score[c])[:top]
    fig, axes = plt.subplots(1, max(1, len(ranked)), figsize=(4.0 * max(1, len(ranked)), 3.4), squeeze=False)
    for ax, c in zip(axes.flat, ranked, strict=False):
        for s in surfaces:
            m = table["surface"] == s
            ax.scatter(table[c][m], table["distance_m"][m], s=3, alpha=0.4, label=s)
        ax.set_xlabel(c)
        ax.set_ylabel("stopping distance [m]")
    if ranked:
        axes.flat[0].legend(fontsize=8, markerscale=3)
    fig.suptitle(f"distance against the parameters ranked first for {summary['rank_by']}")
    _save(fig, folder / "sensitivity.png")
    written.append(folder / "sensitivity.png")
    return written
