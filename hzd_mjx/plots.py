"""Matplotlib figures of training runs and evaluations (Agg backend: no display needed)."""

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from hzd_mjx.cassie.constants import MIRROR_SIGN  # noqa: E402


def _save(fig, path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def training_curve(history: list[dict], path: str | Path) -> Path:
    """Fitness (mean / max over the population) and evaluation return per generation."""
    path = Path(path)
    gens = [h["generation"] for h in history]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    ax = axes[0]
    ax.plot(gens, [h["es/fitness_mean"] for h in history], label="population mean")
    ax.plot(gens, [h["es/fitness_max"] for h in history], label="population max", alpha=0.7)
    ev = [
        (h["generation"], h["eval/episode_reward"]) for h in history if "eval/episode_reward" in h
    ]
    if ev:
        ax.plot(*zip(*ev, strict=True), "o-", label="eval (mean params)")
    ax.set_xlabel("generation")
    ax.set_ylabel("episode return")
    ax.legend()
    ax.grid(alpha=0.3)
    ax = axes[1]
    ax.plot(gens, [100 * h["training/fall_rate"] for h in history], label="falls (%)")
    ax.plot(
        gens, [100 * h["training/velocity_error_mps"] for h in history], label="|v - v_d| (cm/s)"
    )
    ax.set_xlabel("generation")
    ax.legend()
    ax.grid(alpha=0.3)
    wall = history[-1].get("training/walltime_s", 0.0) if history else 0.0
    fig.suptitle(f"hzd_mjx ES training ({len(history)} generations, {wall:.0f} s)")
    return _save(fig, path)


def tracking_progress(
    stages: list[tuple[str, list[dict]]], tolerance_mps: float, path: str | Path
) -> Path | None:
    """In-training tracking evaluations over the wall time of all stages (s, cumulative).

    Args:
      stages: ``(label, metrics history)`` oldest first, e.g. a run and its fine-tuning.
      tolerance_mps: the acceptance bar, drawn as a line.

    Returns the path, or None when no stage logged a tracking evaluation. An evaluation
    with a fall has no finite error; it is marked on the top edge.
    """
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    offset, plotted = 0.0, False
    for i, (label, history) in enumerate(stages):
        ev = [h for h in history if "eval/tracking_error_max_mps" in h]
        t = [(offset + h["training/walltime_s"]) / 60 for h in ev]
        err = np.array([h["eval/tracking_error_max_mps"] for h in ev], dtype=float)
        colour = f"C{i}"
        if ev:
            plotted = True
            finite = np.isfinite(err)
            axes[0].plot(np.array(t)[finite], err[finite], "o-", color=colour, label=label)
            top = np.full(int((~finite).sum()), 0.5)
            axes[0].plot(np.array(t)[~finite], top, "x", color=colour)
            within = [h.get("eval/commands_within_tolerance", np.nan) for h in ev]
            axes[1].plot(t, within, "o-", color=colour, label=label)
        if history:
            offset += history[-1]["training/walltime_s"]
            if i < len(stages) - 1:
                for ax in axes:
                    ax.axvline(offset / 60, color="grey", lw=0.8, ls=":")
    if not plotted:
        plt.close(fig)
        return None
    axes[0].axhline(tolerance_mps, color="k", ls="--", lw=1, label=f"bar {tolerance_mps} m/s")
    axes[0].set_ylim(0, 0.5)
    axes[0].set_ylabel("worst steady-state |v - v_d| (m/s)")
    axes[1].set_ylabel("commands within the bar")
    for ax in axes:
        ax.set_xlabel("training wall time (min)")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle("in-training tracking evaluation (x: an evaluation with a fall)")
    return _save(fig, path)


def plot_tracking(t, cmd, vel, path, title):
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for i, name in enumerate(("$v_x$", "$v_y$")):
        axes[i].plot(t, vel[:, i], label=f"actual {name} (filtered)")
        axes[i].plot(t, cmd[:, i], "k--", label=f"desired {name}")
        axes[i].set_ylabel("m/s")
        axes[i].legend(loc="upper right")
        axes[i].grid(alpha=0.3)
    axes[1].set_xlabel("time (s)")
    fig.suptitle(title)
    _save(fig, path)


def plot_limit_cycle(rec, dt, t_from, path, title):
    k = int(t_from / dt)
    joints = [("hip roll", 0), ("hip pitch", 2), ("knee", 3)]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8))
    for ax, (name, j) in zip(axes, joints, strict=True):
        ql, qr = rec["joint_pos"][k:, j], rec["joint_pos"][k:, j + 5] * MIRROR_SIGN[j]
        dl, dr = rec["joint_vel"][k:, j], rec["joint_vel"][k:, j + 5] * MIRROR_SIGN[j]
        ax.plot(ql, dl, label="left")
        ax.plot(qr, dr, label="right (mirrored)", alpha=0.8)
        ax.set_xlabel(f"{name} q (rad)")
        ax.set_ylabel("dq/dt (rad/s)")
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.suptitle(title)
    _save(fig, path)


def plot_push(t, vel, force, path, title):
    fig, ax = plt.subplots(figsize=(9, 3.8))
    ax.plot(t, vel[:, 0], label="$v_x$ (filtered)")
    ax.plot(t, vel[:, 1], label="$v_y$ (filtered)")
    on = np.abs(force[:, 0]) > 0
    if on.any():
        ax.axvspan(t[on][0], t[on][-1], color="red", alpha=0.15, label="push")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("m/s")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title)
    _save(fig, path)


# ---------------------------------------------------------------------------- driver
