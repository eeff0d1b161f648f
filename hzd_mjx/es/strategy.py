"""Evolution Strategies on a flat float32 parameter vector (ask/tell interface).

The interface follows the evosax style so that other strategies can be dropped in:

    strategy = OpenES(ESConfig(population_size=64, sigma=0.1, learning_rate=0.05))
    state = strategy.init(key, theta0)                 # theta0: [D] float32
    population, noise = strategy.ask(k_ask, state)     # [P, D], [P/2, D]
    fitness = evaluate(population)                     # [P], returns to MAXIMISE
    state, metrics = strategy.tell(state, noise, fitness)

Population layout (antithetic sampling, ``H = P // 2`` pairs)::

    population[j]     = mean + sigma * noise[j]      for j in [0, H)   ("positive" half)
    population[H + j] = mean - sigma * noise[j]      for j in [0, H)   ("negative" half)

so member ``j`` and member ``H + j`` form the antithetic pair ``j``. The noise of pair ``j`` is
``normal(fold_in(key, j), [D])`` (see :func:`noise_for_pairs`): it depends only on the ask key and
the *global* pair index, so a sharded implementation can generate any subset of pairs on any device
and obtain bit-identical noise regardless of the device count.

``ask`` and ``tell`` are pure and jittable (the strategy object carries only static settings and can
be closed over or passed as a static argument). Inside ``shard_map`` over a mesh axis of ``n``
devices, pass that axis as ``axis_name``: device ``d`` then owns the pairs ``[d K, (d + 1) K)``,
``K = H / n``; ``ask`` returns its ``2 K`` members (its ``+`` members, then its ``-`` ones) and
their noise ``[K, D]``, and ``tell`` takes that noise with the fitness of the *whole* population
(gathered, ask layout) and ``psum``s the per-device gradient sums, so every device applies the
same update. The pieces of ``tell`` stay public: :meth:`OpenES.apply_gradient` here, the
gradient estimate's in `hzd_mjx.es.estimate` (:func:`shape_fitness`, :func:`pair_weights`,
:func:`gradient_from_noise`; also importable from this module).

Reference: Salimans, Ho, Chen, Sidor, Sutskever (2017), "Evolution Strategies as a Scalable
Alternative to Reinforcement Learning".
"""

from __future__ import annotations

import dataclasses
from typing import Any, Protocol, runtime_checkable

import jax
import jax.numpy as jnp
import optax
from flax import struct

from hzd_mjx.es.estimate import (
    centered_ranks,
    fitness_stats,
    gradient_from_noise,
    noise_for_pairs,
    pair_weights,
    shape_fitness,
)
from hzd_mjx.es.step_size import check_decay, step_size

__all__ = [  # the estimate's pieces stay importable from here
    "ESConfig",
    "ESState",
    "OpenES",
    "Strategy",
    "centered_ranks",
    "fitness_stats",
    "gradient_from_noise",
    "noise_for_pairs",
    "pair_weights",
    "shape_fitness",
]

Array = jax.Array
Metrics = dict[str, Array]

_OPTIMIZERS = ("adam", "sgd")


# --------------------------------------------------------------------------------------
# Static configuration and state
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ESConfig:
    """Static (hashable, non-pytree) OpenAI-ES settings.

    Attributes:
      population_size: number of members P per generation; must be even (antithetic pairs).
      sigma: standard deviation of the parameter perturbation (parameter units).
      learning_rate: optimizer step size (parameter units per generation for SGD; Adam's
        per-coordinate step scale).
      weight_decay: L2 coefficient ``wd`` added to the (minimisation) gradient estimate,
        ``g += wd * mean`` (Salimans et al. style; applied before the optimizer, not decoupled).
      optimizer: ``'adam'`` (default) or ``'sgd'``.
      centered_rank: if True (default), fitness is replaced by centred ranks in [-0.5, 0.5];
        otherwise it is standardised to zero mean / unit std over the population.
      adam_b1, adam_b2, adam_eps: Adam hyper-parameters (ignored for SGD).
      momentum: optional SGD momentum (``None``/0 = plain SGD; ignored for Adam).
      learning_rate_final, learning_rate_decay_from, learning_rate_decay_generations: a
        linear decay of the step size (`hzd_mjx.es.step_size`; None: a constant step).
    """

    population_size: int = 64
    sigma: float = 0.02
    learning_rate: float = 0.01
    weight_decay: float = 0.0
    optimizer: str = "adam"
    centered_rank: bool = True
    adam_b1: float = 0.9
    adam_b2: float = 0.999
    adam_eps: float = 1e-8
    momentum: float | None = None
    learning_rate_final: float | None = None
    learning_rate_decay_from: int = 0
    learning_rate_decay_generations: int = 1

    def __post_init__(self) -> None:
        p = self.population_size
        if not isinstance(p, int) or isinstance(p, bool) or p < 2 or p % 2 != 0:
            raise ValueError(
                f"population_size must be an even integer >= 2 (antithetic pairs), got {p!r}"
            )
        if not self.sigma > 0.0:
            raise ValueError(f"sigma must be > 0, got {self.sigma!r}")
        if not self.learning_rate > 0.0:
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate!r}")
        if self.weight_decay < 0.0:
            raise ValueError(f"weight_decay must be >= 0, got {self.weight_decay!r}")
        if self.optimizer not in _OPTIMIZERS:
            raise ValueError(f"optimizer must be one of {_OPTIMIZERS}, got {self.optimizer!r}")
        check_decay(self)

    @property
    def num_pairs(self) -> int:
        """Number of antithetic pairs H = P // 2."""
        return self.population_size // 2


@struct.dataclass
class ESState:
    """Dynamic ES state (a pytree).

    Attributes:
      mean: [D] float32, current search-distribution mean (the policy parameters).
      opt_state: optax optimizer state for ``mean``.
      generation: int32 scalar, number of completed ``tell`` calls.
      best_fitness: float32 scalar, best finite member fitness seen so far (-inf initially).
    """

    mean: Array
    opt_state: optax.OptState
    generation: Array
    best_fitness: Array


@runtime_checkable
class Strategy(Protocol):
    """Minimal ask/tell interface shared by all strategies (all methods pure and jittable;
    ``config.population_size`` is P)."""

    def init(self, key: Array, initial_params_flat: Array) -> Any:
        """Builds the initial state from a [D] parameter vector."""
        ...

    def own_pairs(self, axis_name: str | None = None) -> Array:
        """Global indices [K] of the member pairs ``(j, P/2 + j)`` this device evaluates."""
        ...

    def ask(self, key: Array, state: Any, axis_name: str | None = None) -> tuple[Array, Any]:
        """Returns (population [P, D] or this device's share, sample info for ``tell``)."""
        ...

    def tell(
        self, state: Any, aux: Any, fitness: Array, axis_name: str | None = None
    ) -> tuple[Any, Metrics]:
        """Consumes fitness [P] (to maximise) and returns (new_state, metrics)."""
        ...


# --------------------------------------------------------------------------------------
# OpenAI-ES
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class OpenES:
    """OpenAI-ES with antithetic sampling, fitness shaping and an optax optimizer.

    The object is immutable and hashable (safe as a ``jax.jit`` static argument or closure).
    """

    config: ESConfig = dataclasses.field(default_factory=ESConfig)

    @property
    def optimizer(self) -> optax.GradientTransformation:
        """The optax transformation applied to the gradient estimate."""
        c = self.config
        lr = step_size(c)
        if c.optimizer == "adam":
            return optax.adam(lr, b1=c.adam_b1, b2=c.adam_b2, eps=c.adam_eps)
        return optax.sgd(lr, momentum=c.momentum or None)

    def init(self, key: Array, initial_params_flat: Array) -> ESState:
        """Initial state.

        Args:
          key: PRNG key (unused by OpenES; kept for interface uniformity).
          initial_params_flat: [D] initial parameters (cast to float32).

        Returns:
          ESState with ``generation = 0`` and ``best_fitness = -inf``.
        """
        del key
        mean = jnp.asarray(initial_params_flat, dtype=jnp.float32)
        if mean.ndim != 1:
            raise ValueError(f"initial_params_flat must be 1-D [D], got shape {mean.shape}")
        return ESState(
            mean=mean,
            opt_state=self.optimizer.init(mean),
            generation=jnp.zeros((), jnp.int32),
            best_fitness=jnp.full((), -jnp.inf, jnp.float32),
        )

    def own_pairs(self, axis_name: str | None = None) -> Array:
        """Global indices [K] of the pairs this device owns (all H without an axis)."""
        h = self.config.num_pairs
        if axis_name is None:
            return jnp.arange(h)
        n = jax.lax.axis_size(axis_name)
        if h % n:
            raise ValueError(f"{h} antithetic pairs do not split over {n} devices")
        k = h // n
        return jax.lax.axis_index(axis_name) * k + jnp.arange(k)

    def ask(self, key: Array, state: ESState, axis_name: str | None = None) -> tuple[Array, Array]:
        """Samples an antithetic population.

        Args:
          key: PRNG key of this generation (the same on every device).
          state: current ESState.
          axis_name: the mesh axis the pairs are split over (inside ``shard_map``), or None.

        Returns:
          (population [2K, D] float32, noise [K, D] float32) with
          ``population = concat([mean + sigma * noise, mean - sigma * noise])`` over the
          pairs of :meth:`own_pairs` (K = P/2 without an axis).
        """
        noise = noise_for_pairs(key, self.own_pairs(axis_name), state.mean.shape[0])
        delta = self.config.sigma * noise
        population = jnp.concatenate([state.mean + delta, state.mean - delta], axis=0)
        return population, noise

    def estimate_gradient(
        self, state: ESState, noise: Array, fitness: Array, axis_name: str | None = None
    ) -> tuple[Array, Array]:
        """Minimisation gradient (incl. weight decay) for one generation.

        Args:
          state: the ESState passed to ``ask``.
          noise: [K, D] noise returned by ``ask`` (this device's pairs).
          fitness: [P] returns to maximise of the whole population (ask layout).
          axis_name: as passed to ``ask``; the pair sums are ``psum``med over it.

        Returns:
          (grad [D] float32, finite_mask [P] bool), the same on every device.
        """
        c = self.config
        fitness = jnp.asarray(fitness, dtype=jnp.float32)
        if fitness.shape != (c.population_size,):
            raise ValueError(f"fitness must have shape ({c.population_size},), got {fitness.shape}")
        pairs = self.own_pairs(axis_name)
        if noise.shape != (pairs.shape[0], state.mean.shape[0]):
            raise ValueError(
                f"noise must have shape ({pairs.shape[0]}, {state.mean.shape[0]}), "
                f"got {noise.shape}"
            )
        shaped, finite = shape_fitness(fitness, c.centered_rank)
        weights = pair_weights(shaped)
        if axis_name is None:
            grad = gradient_from_noise(noise, weights, c.sigma, c.population_size)
        else:
            own = jax.lax.dynamic_slice_in_dim(weights, pairs[0], pairs.shape[0])
            grad = gradient_from_noise(noise, own, c.sigma, c.population_size)
            grad = jax.lax.psum(grad, axis_name)
        return grad + c.weight_decay * state.mean, finite

    def apply_gradient(
        self, state: ESState, grad: Array, fitness: Array, finite: Array
    ) -> tuple[ESState, Metrics]:
        """Optimizer step on ``state.mean`` with a precomputed (minimisation) gradient [D].

        Args:
          state: current ESState.
          grad: [D] gradient (already including weight decay).
          fitness: [P] raw fitness (for metrics / best tracking).
          finite: [P] bool mask of finite fitness entries.

        Returns:
          (new_state, metrics).
        """
        updates, opt_state = self.optimizer.update(grad, state.opt_state, state.mean)
        mean = optax.apply_updates(state.mean, updates)
        stats = fitness_stats(fitness, finite)
        metrics = {
            **stats,
            "grad_norm": jnp.linalg.norm(grad),
            "update_norm": jnp.linalg.norm(updates),
            "mean_norm": jnp.linalg.norm(mean),
        }
        new_state = ESState(
            mean=mean,
            opt_state=opt_state,
            generation=state.generation + 1,
            best_fitness=jnp.maximum(state.best_fitness, stats["fitness_max"]),
        )
        return new_state, metrics

    def tell(
        self, state: ESState, noise: Array, fitness: Array, axis_name: str | None = None
    ) -> tuple[ESState, Metrics]:
        """Updates the mean from the population's fitness.

        Args:
          state: the ESState passed to ``ask``.
          noise: [K, D] noise returned by ``ask`` (K = P/2 without an axis).
          fitness: [P] returns to maximise of the whole population, in the ask layout;
            NaN/inf rank last.
          axis_name: as passed to ``ask`` (the gradient is ``psum``med over it).

        Returns:
          (new_state, metrics) where metrics has scalar ``fitness_mean``, ``fitness_max``,
          ``fitness_min`` (over finite members; NaN / -inf / +inf if none is finite),
          ``num_nonfinite`` (int32), ``grad_norm``, ``update_norm`` and ``mean_norm``.
        """
        grad, finite = self.estimate_gradient(state, noise, fitness, axis_name)
        return self.apply_gradient(state, grad, fitness, finite)
