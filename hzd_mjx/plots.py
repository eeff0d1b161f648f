"""Matplotlib figures of training runs (Agg backend: works without a display)."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
