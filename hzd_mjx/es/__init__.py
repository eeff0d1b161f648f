"""Evolution-Strategies optimisers (ask/tell interface)."""

from hzd_mjx.es.strategy import (
    ESConfig,
    ESState,
    OpenES,
    Strategy,
    centered_ranks,
    gradient_from_noise,
    noise_for_pairs,
    pair_weights,
    shape_fitness,
)

__all__ = [
    "ESConfig",
    "ESState",
    "OpenES",
    "Strategy",
    "centered_ranks",
    "gradient_from_noise",
    "noise_for_pairs",
    "pair_weights",
    "shape_fitness",
]
