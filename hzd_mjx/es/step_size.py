"""The ES optimizer's step size: constant, or a linear decay over the generations.

    optimizer = optax.adam(step_size(es_config))   # an ESConfig, or any object with its
                                                   # four learning_rate* fields

With ``learning_rate_final`` None the step is the float ``learning_rate`` itself, so the
optimizer state is the constant one (older checkpoints keep their layout). Else it is an
optax schedule: the step of update n (n = 1, 2, ...: generation n's) is ``learning_rate``
up to n = ``learning_rate_decay_from``, falls linearly to ``learning_rate_final`` at
n = ``learning_rate_decay_from + learning_rate_decay_generations`` and stays there. The
update count lives in the optimizer state, so a resumed run goes on where it stopped.

Why a decay: near the tracking bar a constant step keeps the ES mean wandering about as
far as the bar is from where it plateaus (benchmarks/RESULTS.md).
"""

from __future__ import annotations

import optax


def check_decay(cfg) -> None:
    """Raise ValueError naming the first bad setting of `cfg`'s decay (none without
    ``learning_rate_final``)."""
    final, lr = cfg.learning_rate_final, cfg.learning_rate
    if final is None:
        return
    if not 0.0 < final <= lr:
        raise ValueError(
            f"learning_rate_final must be in (0, learning_rate={lr}] (or off), got {final!r}"
        )
    if cfg.learning_rate_decay_from < 0:
        raise ValueError(
            f"learning_rate_decay_from must be >= 0, got {cfg.learning_rate_decay_from}"
        )
    if cfg.learning_rate_decay_generations < 1:
        raise ValueError(
            "learning_rate_decay_generations must be >= 1, got "
            f"{cfg.learning_rate_decay_generations}"
        )


def step_size(cfg) -> float | optax.Schedule:
    """`cfg.learning_rate`, or its linear decay as an optax schedule (the count of updates
    done before -> the step of the next)."""
    if cfg.learning_rate_final is None:
        return cfg.learning_rate
    linear = optax.linear_schedule(
        cfg.learning_rate,
        cfg.learning_rate_final,
        transition_steps=cfg.learning_rate_decay_generations,
        transition_begin=cfg.learning_rate_decay_from,
    )
    return lambda count: linear(count + 1)  # optax counts the updates done before, from 0
