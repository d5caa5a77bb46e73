"""Figures in the style of the paper's Figures 8-13 (headless, matplotlib Agg).

* :func:`plot_run`: (a) wheel slip front/rear with the target, (b) slip error, (c) vehicle and
  wheel speeds, (d) brake pressures, (e)/(f) piezo voltages front/rear (paper Figs. 8, 10, 12).
* :func:`plot_distance_bars`: stopping distance with and without the controller per initial
  speed (paper Figs. 9, 11, 13).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from common.outputs import atomic_path
from sim.offline import RunResult

WHEEL_LABELS = ("FL", "FR", "RL", "RR")


def plot_run(result: RunResult, path: Path, uncontrolled: RunResult | None = None) -> Path:
    """Write the six-panel time-series figure of one controlled run to ``path`` (PNG)."""
    s = result.series
    t = s["time_s"]
    cfg = result.config
    target = s["surface_slip_peak"]  # peak slip of the road under each wheel, per period
    r = cfg.plant.vehicle.wheel_radius_m
    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    title = f"{result.road_name}, v0 = {cfg.initial_speed_mps:g} m/s, {cfg.sensing} sensing - "
    title += result.outcome()
    if uncontrolled is not None and not uncontrolled.stopped:
        title += "\nno controller: " + uncontrolled.outcome()
    fig.suptitle(title, color="k" if result.stopped else "firebrick")
    ax = axes[0, 0]
    ax.plot(t, s["slip"][:, 0], label="front (FL)")
    ax.plot(t, s["slip"][:, 2], label="rear (RL)")
    ax.plot(t, target[:, 0], color="k", ls="--", lw=0.8, label="peak slip of the road (FL)")
    ax.set_ylabel("wheel slip [-]")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title("(a) wheel slip")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[0, 1]
    for i in (0, 2):
        ax.plot(t, s["slip"][:, i] - target[:, i], label=WHEEL_LABELS[i])
    ax.set_ylabel("slip - peak slip [-]")
    ax.set_ylim(-0.1, 0.1)
    ax.set_title("(b) slip error")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[1, 0]
    ax.plot(t, s["speed_mps"], "k", label="vehicle")
    ax.plot(t, r * s["wheel_speed_radps"][:, 0], label="front wheel")
    ax.plot(t, r * s["wheel_speed_radps"][:, 2], label="rear wheel")
    if uncontrolled is not None:
        u = uncontrolled.series
        ax.plot(u["time_s"], u["speed_mps"], "k:", label="vehicle, no controller")
    ax.set_ylabel("speed [m/s]")
    ax.set_title("(c) vehicle and wheel speed")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[1, 1]
    ax.plot(t, s["pressure_pa"][:, 0] / 1e5, label="front")
    ax.plot(t, s["pressure_pa"][:, 2] / 1e5, label="rear")
    ax.set_ylabel("brake pressure [bar]")
    ax.set_title("(d) brake pressure")
    ax.legend(loc="upper right", fontsize=8)
    for col, (i, name) in enumerate(((0, "front"), (2, "rear"))):
        ax = axes[2, col]
        ax.plot(t, s["voltage_cmd_v"][:, i], lw=0.8, label="command")
        ax.plot(t, s["stack_voltage_v"][:, i], lw=0.8, label="stack")
        ax.axhline(cfg.plant.amplifier.voltage_max_v, color="r", ls=":", lw=0.8)
        ax.axhline(cfg.plant.amplifier.voltage_min_v, color="r", ls=":", lw=0.8)
        ax.set_ylabel("voltage [V]")
        ax.set_xlabel("time [s]")
        ax.set_title(f"({'ef'[col]}) piezo voltage, {name}")
        ax.legend(loc="upper right", fontsize=8)
    for a in axes.flat:
        a.grid(True, lw=0.3)
    fig.tight_layout()
    _save(fig, path)
    return path


def _save(fig: plt.Figure, path: Path) -> None:
    """Save atomically (a failed save leaves no partial PNG) and close the figure."""
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, format=path.suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)


def plot_distance_bars(
    road: str,
    speeds_mps: Sequence[float],
    without_m: Sequence[float],
    with_m: Sequence[float],
    path: Path,
    paper: Sequence[tuple[float, float]] | None = None,
    *,
    without_stopped: Sequence[bool] | None = None,
    with_stopped: Sequence[bool] | None = None,
) -> Path:
    """Bar chart of stopping distances with and without the controller (paper Figs. 9, 11, 13).

    ``without_stopped`` / ``with_stopped``: per bar, False when that run did not stop (its bar is the
    distance at the cut-off, drawn hatched and labelled "did not stop"); default: all stopped.
    """
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    x = list(range(len(speeds_mps)))
    w = 0.38
    bars_u = ax.bar([i - w / 2 for i in x], without_m, w, label="without controller")
    bars_c = ax.bar([i + w / 2 for i in x], with_m, w, label="with SMC")
    for bars, stopped in ((bars_u, without_stopped), (bars_c, with_stopped)):
        for j, b in enumerate(bars):
            done = True if stopped is None else bool(stopped[j])
            if not done:
                b.set_hatch("//")
                b.set_edgecolor("firebrick")
            ax.annotate(
                f"{b.get_height():.1f}" + ("" if done else "\ndid not stop"),
                (b.get_x() + b.get_width() / 2, b.get_height()),
                ha="center",
                va="bottom",
                fontsize=8,
                color="k" if done else "firebrick",
            )
    if paper is not None:
        ax.plot([i - w / 2 for i in x], [p[0] for p in paper], "kx", label="paper")
        ax.plot([i + w / 2 for i in x], [p[1] for p in paper], "kx")
    ax.set_xticks(x, [f"{v:g} m/s" for v in speeds_mps])
    ax.set_ylabel("stopping distance [m]")
    ax.set_title(f"Stopping distance, {road}")
    ax.legend(fontsize=8)
    ax.grid(True, axis="y", lw=0.3)
    if (without_stopped is not None and not all(without_stopped)) or (
            with_stopped is not None and not all(with_stopped)):
        ax.set_title(f"Stopping distance, {road} (hatched: did not stop, distance at the cut-off)",
                     fontsize=9)
    fig.tight_layout()
    _save(fig, path)
    return path
