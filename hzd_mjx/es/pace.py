"""The host side of a training loop: metrics to host floats, timing rows, the ETA and
when to evaluate. Shared by the file-less `hzd_mjx.es.train.train` and the run loop of
`hzd_mjx.runs`; nothing here is traced.
"""

from __future__ import annotations

import jax
import numpy as np

Metrics = dict[str, jax.Array]


def to_host(metrics: Metrics) -> dict[str, float]:
    return {k: float(np.asarray(v)) for k, v in metrics.items()}


def timing_metrics(
    generation: int, seconds: float, walltime_s: float, steps_per_generation: int, total: int
) -> dict[str, float]:
    """The ``generation`` and ``training/*`` timing entries of generation `generation`
    (1-based) that took `seconds`, `walltime_s` into the run (s), of `total`. The ETA is
    not among them: it comes from the pace after compilation (`Pace`)."""
    return {
        "generation": generation,
        "training/walltime_s": walltime_s,
        "training/generation_time_s": seconds,
        "training/sps": steps_per_generation / seconds,
        "training/env_steps": float(generation * steps_per_generation),
    }


class Pace:
    """The steady pace of a training loop: mean seconds per generation and per evaluation,
    leaving out a process's first of each, which compiles (seconds to minutes on CPU) and
    would make the first ETA many times too long."""

    def __init__(self):
        self.generation_s: list[float] = []
        self.evaluation_s: list[float] = []
        self._first_generation = self._first_evaluation = True

    def add(self, generation_s: float, evaluation_s: float | None = None) -> None:
        """One generation's time (s) and, if it evaluated, the evaluation's (s)."""
        if not self._first_generation:
            self.generation_s.append(generation_s)
        self._first_generation = False
        if evaluation_s is not None:
            if not self._first_evaluation:
                self.evaluation_s.append(evaluation_s)
            self._first_evaluation = False

    def eta_s(self, generations_left: int, evaluations_left: int = 0) -> float | None:
        """Seconds still to go; None while no generation after the first has been timed.
        Evaluations count once one after the first has been timed."""
        if generations_left <= 0:
            return 0.0
        if not self.generation_s:
            return None
        eta = generations_left * float(np.mean(self.generation_s))
        if self.evaluation_s:
            eta += evaluations_left * float(np.mean(self.evaluation_s))
        return eta


def evaluations_left(cfg, generation: int, total: int) -> int:
    """How many of generations `generation` + 1 .. `total` evaluate (`should_evaluate`)."""
    return sum(should_evaluate(cfg, g, g == total) for g in range(generation + 1, total + 1))


def should_evaluate(cfg, generation: int, last: bool) -> bool:
    """Evaluate after generation `generation` (1-based): every `eval_every`, and the last."""
    return bool(cfg.eval_every) and (generation % int(cfg.eval_every) == 0 or last)
