"""The pieces of the OpenAI-ES gradient estimate, public for sharded implementations.

Pair ``j``'s noise depends only on the ask key and ``j`` (:func:`noise_for_pairs`), raw
fitness is sanitised and shaped (:func:`shape_fitness`, :func:`centered_ranks`), each
antithetic pair gets one weight (:func:`pair_weights`), and the gradient is linear in the
pairs (:func:`gradient_from_noise`), so devices holding different pairs add their partial
sums. `hzd_mjx.es.strategy.OpenES` puts them together; :func:`fitness_stats` is the
fitness summary every strategy reports.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

Array = jax.Array
Metrics = dict[str, Array]


def noise_for_pairs(key: Array, pair_indices: Array, dim: int) -> Array:
    """Standard-normal noise for the given *global* antithetic pair indices.

    Pair ``j``'s noise is ``jax.random.normal(jax.random.fold_in(key, j), (dim,))``, so it depends
    only on ``(key, j)``: computing all pairs at once or any subset gives identical rows.

    Args:
      key: PRNG key of the generation (the ``ask`` key).
      pair_indices: [K] integer global pair indices in ``[0, P/2)``.
      dim: parameter dimension D.

    Returns:
      [K, D] float32 noise.
    """
    pair_indices = jnp.asarray(pair_indices, dtype=jnp.uint32)

    def one(j: Array) -> Array:
        return jax.random.normal(jax.random.fold_in(key, j), (dim,), dtype=jnp.float32)

    return jax.vmap(one)(pair_indices)


def centered_ranks(fitness: Array) -> Array:
    """Maps fitness [P] to centred ranks in [-0.5, 0.5] (lowest -> -0.5, highest -> +0.5).

    Ties are broken by index (stable sort). Requires P >= 2.

    Args:
      fitness: [P] float.

    Returns:
      [P] float32.
    """
    n = fitness.shape[0]
    ranks = jnp.argsort(jnp.argsort(fitness, stable=True), stable=True)
    return ranks.astype(jnp.float32) / jnp.float32(n - 1) - 0.5


def shape_fitness(fitness: Array, centered_rank: bool = True) -> tuple[Array, Array]:
    """Sanitises and shapes raw fitness (to maximise).

    Non-finite entries (NaN, +-inf) are treated as the worst possible outcome: with centred ranks
    they are replaced by -inf before ranking (so they take the lowest ranks); without, they are
    replaced by the minimum finite fitness before standardisation. If no entry is finite, all
    shaped values are 0 (no update signal).

    Args:
      fitness: [P] float fitness, larger is better.
      centered_rank: centred ranks (True) or z-score standardisation (False).

    Returns:
      (shaped [P] float32, finite_mask [P] bool).
    """
    fitness = jnp.asarray(fitness, dtype=jnp.float32)
    finite = jnp.isfinite(fitness)
    any_finite = jnp.any(finite)
    if centered_rank:
        shaped = centered_ranks(jnp.where(finite, fitness, -jnp.inf))
    else:
        fmin = jnp.min(jnp.where(finite, fitness, jnp.inf))
        f = jnp.where(finite, fitness, fmin)
        shaped = (f - jnp.mean(f)) / (jnp.std(f) + 1e-8)
    return jnp.where(any_finite, shaped, 0.0), finite


def pair_weights(shaped: Array) -> Array:
    """Per-pair weights ``w_j = shaped[j] - shaped[H + j]`` for the antithetic layout.

    Args:
      shaped: [P] shaped fitness in the ask layout (positive half first).

    Returns:
      [P/2] float32.
    """
    h = shaped.shape[0] // 2
    return shaped[:h] - shaped[h:]


def gradient_from_noise(noise: Array, weights: Array, sigma: float, population_size: int) -> Array:
    """Minimisation-gradient estimate contributed by a set of pairs.

    ``g = -(1 / (P * sigma)) * sum_j w_j * noise_j``, which equals
    ``-(1 / (P * sigma)) * sum_i shaped_i * eps_i`` over all members (``eps`` = ``-noise`` for the
    negative half). The sum is linear in the pairs, so per-device partial results can be added.

    Args:
      noise: [K, D] noise of K pairs.
      weights: [K] pair weights from :func:`pair_weights`.
      sigma: perturbation std.
      population_size: the full population size P (not K).

    Returns:
      [D] float32 gradient of the *negated* objective (ready for an optax minimiser).
    """
    scale = -1.0 / (population_size * sigma)
    return scale * (weights.astype(jnp.float32) @ noise.astype(jnp.float32))


def fitness_stats(fitness: Array, finite: Array) -> Metrics:
    """Scalar fitness_mean, fitness_max, fitness_min over the finite members of fitness [P],
    and num_nonfinite (int32)."""
    fitness = jnp.asarray(fitness, dtype=jnp.float32)
    count = jnp.sum(finite)
    total = jnp.sum(jnp.where(finite, fitness, 0.0))
    return {
        "fitness_mean": jnp.where(count > 0, total / jnp.maximum(count, 1), jnp.nan),
        "fitness_max": jnp.max(jnp.where(finite, fitness, -jnp.inf)),
        "fitness_min": jnp.min(jnp.where(finite, fitness, jnp.inf)),
        "num_nonfinite": (fitness.shape[0] - count).astype(jnp.int32),
    }
