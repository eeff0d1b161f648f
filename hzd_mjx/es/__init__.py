"""Evolution Strategies for any Brax `Env` (nothing here knows Cassie).

- `strategy`: OpenAI-ES ask/tell on a flat vector (antithetic pairs, centred ranks), split
  over a mesh axis by ``axis_name``; `estimate`: the pieces of its gradient estimate;
  `step_size`: its optimizer's step, constant or decaying;
- `pace`: the host side of a training loop (timing rows, ETA, when to evaluate);
- `evosax_adapter`: evosax's SNES, PGPE and Sep-CMA-ES as a `Strategy` (optional extra;
  ``train.strategy``);
- `rollout`: one done-masked policy episode, summarised (sums, last values, windows);
- `distributed`: the device mesh, replication, multi-host initialisation;
- `generation`: one generation over the mesh (ask -> rollouts -> gather -> tell);
- `train`: the `train` config section, `make_trainer` -> `ESTrainer`, a file-less `train`.
"""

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
