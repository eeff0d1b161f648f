"""Matplotlib figures of training runs: the training curve and the tracking progress over
all stages (Agg backend: no display needed)."""

from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def save_figure(fig, path) -> Path:
    """Lay out, write (110 dpi) and close `fig`; returns the path (also for evaluation)."""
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
    return save_figure(fig, path)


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
    return save_figure(fig, path)
