"""evosax strategies (SNES, PGPE, Sep-CMA-ES) behind the `Strategy` protocol of `strategy`.

    strategy = EvosaxStrategy(EvosaxConfig("snes", population_size=64, sigma=0.02))
    state = strategy.init(key, theta0)                   # EvosaxState; theta0: [D] float32
    population, aux = strategy.ask(k_ask, state)         # [P, D], what `tell` needs
    state, metrics = strategy.tell(state, aux, fitness)  # fitness [P], to MAXIMISE

The training config selects one with ``train.strategy`` (`hzd_mjx.es.train.make_strategy`);
evosax is an optional extra (``pip install 'hzd_mjx[evosax]'``, evosax 0.3.2), imported only
when a strategy is built. Nothing is downloaded at run time: these three strategies carry no
learned weights.

What the adapter does around evosax (which minimises a fitness over a pytree solution):

* the sign: ``tell`` hands evosax ``-fitness``; a non-finite fitness (NaN, +-inf) becomes
  ``+inf`` there, so it ranks last (every strategy here shapes fitness by rank); when no
  member is finite the distribution is left as it was (no signal);
* the state: :class:`EvosaxState`, a pytree of strongly typed arrays (evosax's own state
  has weakly typed scalars, which a checkpoint restores as strong ones: canonicalised here,
  so a resumed run compiles the same program and continues bit for bit), with ``mean`` at
  the top like `ESState` (what the run loop saves as the policy) and only there: evosax's
  copy in ``inner`` is None (one buffer twice in a donated state is an error);
* the layout: the population ``[P, D]`` in evosax's order. For PGPE that is antithetic,
  member ``j`` and ``P/2 + j`` mirror each other, as in OpenES. SNES and Sep-CMA-ES draw
  independent members; the generation still pairs ``j`` with ``P/2 + j`` for the episode
  keys (``train.episode_keys="pair"`` gives such two members the same episodes), which
  costs nothing and needs no antithetic sampling;
* one device only: the sharded population of `hzd_mjx.es.generation` splits OpenES's noise
  by pair index; an evosax state is not split, so ``ask`` inside a mesh of more than one
  device raises (`hzd_mjx.es.train` refuses ``train.num_devices`` > 1 first).

Hyper-parameters (``D`` = 5069 for the paper's network):

* all: the initial per-coordinate standard deviation is ``train.sigma`` (OpenES's
  perturbation scale, 0.02 in the presets), the population ``train.population_size``;
  ``train.optimizer`` and ``train.weight_decay`` are OpenES settings, not read here.
* ``snes`` (Wierstra et al. 2014, "Natural Evolution Strategies", JMLR 15, Table 1 / evosax
  defaults): NES utilities ``max(0, log(P/2 + 1) - log k)`` normalised, minus ``1/P``; mean
  learning rate 1 (plain SGD on the natural gradient, so a step is about sigma times the
  selection differential); spread learning rate ``(3 + ln D) / (5 sqrt D)`` = 0.032.
* ``pgpe`` (Sehnke et al. 2010, "Parameter-exploring policy gradients", Neural Networks 23;
  evosax defaults): antithetic pairs, centred ranks, spread learning rate 0.1 with each
  coordinate's spread changing by at most 20 % a generation; the mean follows ClipUp
  (Toklu et al. 2020, arXiv:2008.02387): normalised gradient, momentum 0.9, step size
  ``train.learning_rate`` and maximum speed twice that (the paper's rule, step = max speed
  / 2; at 0.01 this is evosax's default 0.01 / 0.02). ClipUp moves the mean by at most the
  maximum speed (in norm) a generation.
* ``sep_cma_es`` (Ros & Hansen 2008, "A simple modification in CMA-ES achieving linear time
  and space complexity", PPSN X): CMA-ES with a diagonal covariance, O(P D) time and O(D)
  memory a generation; weights and step-size control (CSA) are the CMA-ES defaults of
  Hansen 2016 (arXiv:1604.00772) as evosax sets them, parents ``P/2``, no negative weights;
  the rank-mu learning rate is raised by ``(D + 2) / 3`` (Ros & Hansen; the `cmaes`
  library's SepCMA does the same), which evosax's Sep_CMA_ES leaves at the full-matrix
  value (8.0e-5 at D = 5069, P = 4096, raised 0.135: the diagonal would hardly adapt in a
  few dozen generations otherwise). Full CMA-ES
  is out: its [D, D] covariance is 103 MB, an eigendecomposition of it costs O(D^3) a
  generation, and its learning rates scale with 1 / D^2, so it learns nothing in the few
  hundred generations of a time-to-walk run.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.metadata
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from hzd_mjx.es.estimate import Metrics, fitness_stats

Array = jax.Array

#: The evosax release the adapter was written and tested against (the optional extra's pin).
EVOSAX_VERSION = "0.3.2"
#: ``train.strategy`` values this module serves.
EVOSAX_STRATEGIES = ("snes", "pgpe", "sep_cma_es")


def require_evosax(name: str) -> None:
    """Raises ValueError unless the evosax release the adapter needs is installed."""
    hint = f"pip install 'hzd_mjx[evosax]' (evosax=={EVOSAX_VERSION})"
    try:
        found = importlib.metadata.version("evosax")
    except importlib.metadata.PackageNotFoundError:
        raise ValueError(
            f"train.strategy={name!r} needs evosax, which is not installed: {hint}; "
            "or train.strategy='open_es'"
        ) from None
    if found != EVOSAX_VERSION:
        raise ValueError(
            f"train.strategy={name!r} needs evosax {EVOSAX_VERSION}, found {found}: {hint}"
        )


@dataclasses.dataclass(frozen=True)
class EvosaxConfig:
    """Static (hashable) settings of an evosax strategy.

    Attributes:
      name: one of `EVOSAX_STRATEGIES`.
      population_size: members P per generation; even (the episode keys pair ``j`` with
        ``P/2 + j``; PGPE samples antithetic pairs).
      sigma: initial per-coordinate standard deviation (parameter units).
      learning_rate: PGPE's ClipUp step size (maximum speed twice it); SNES and Sep-CMA-ES
        do not read it.
    """

    name: str
    population_size: int
    sigma: float = 0.02
    learning_rate: float = 0.01

    def __post_init__(self) -> None:
        if self.name not in EVOSAX_STRATEGIES:
            raise ValueError(f"strategy must be one of {EVOSAX_STRATEGIES}, got {self.name!r}")
        p = self.population_size
        if not isinstance(p, int) or isinstance(p, bool) or p < 2 or p % 2:
            raise ValueError(f"population_size must be an even integer >= 2, got {p!r}")
        if not self.sigma > 0.0:
            raise ValueError(f"sigma must be > 0, got {self.sigma!r}")
        if not self.learning_rate > 0.0:
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate!r}")


@struct.dataclass
class EvosaxState:
    """Dynamic state (a pytree of strongly typed arrays).

    Attributes:
      mean: [D] float32, the distribution mean (the policy parameters).
      inner: the evosax strategy's state (per-coordinate spread or step size and paths,
        optimizer state, evosax's own best-so-far of ``-fitness``) with ``mean=None``:
        the mean is the field above.
      generation: int32 scalar, completed ``tell`` calls.
      best_fitness: float32 scalar, best finite member fitness seen so far (-inf initially).
    """

    mean: Array
    inner: Any
    generation: Array
    best_fitness: Array


def _strong(tree):
    """Every leaf as a strongly typed array of its own dtype (see the module docstring)."""
    return jax.tree.map(lambda x: jnp.asarray(x, dtype=jnp.result_type(x)), tree)


@functools.cache
def _build(config: EvosaxConfig, dim: int):
    """(evosax algorithm, its params) for ``dim`` parameters. Built eagerly even when first
    called under a trace (cached constants must not be tracers)."""
    from evosax.algorithms import PGPE, SNES, Sep_CMA_ES
    from evosax.core.optimizer import clipup

    with jax.ensure_compile_time_eval():
        solution = jnp.zeros((dim,), jnp.float32)
        p, sigma = config.population_size, jnp.asarray(config.sigma, jnp.float32)
        if config.name == "snes":
            algorithm = SNES(p, solution)
            params = algorithm.default_params.replace(std_init=sigma)
        elif config.name == "pgpe":
            lr = config.learning_rate
            algorithm = PGPE(p, solution, optimizer=clipup(lr, max_velocity=2.0 * lr))
            params = algorithm.default_params.replace(std_init=sigma)
        else:
            algorithm = Sep_CMA_ES(p, solution)
            params = algorithm.default_params
            c_mu = jnp.minimum(1.0 - params.c_1 - 1e-8, params.c_mu * (dim + 2) / 3)
            params = params.replace(std_init=sigma, c_mu=c_mu)
        params = _strong(params)
    return algorithm, params


def _without_mean(inner):
    return inner.replace(mean=None)


def _with_mean(state: EvosaxState):
    return state.inner.replace(mean=state.mean)


def coordinate_std(name: str, inner) -> Array:
    """[D] per-coordinate standard deviation of the search distribution of `inner`."""
    if name == "sep_cma_es":
        return inner.std * jnp.sqrt(jnp.maximum(inner.C, 0.0))
    return inner.std


@dataclasses.dataclass(frozen=True)
class EvosaxStrategy:
    """An evosax strategy as a `Strategy` (pure, jittable; the object holds settings only)."""

    config: EvosaxConfig

    def _algorithm(self, dim: int):
        return _build(self.config, int(dim))

    def _one_device(self, axis_name: str | None) -> None:
        if axis_name is not None and jax.lax.axis_size(axis_name) != 1:
            raise ValueError(
                f"train.strategy={self.config.name!r} runs on one device (the sharded "
                "population is implemented for 'open_es'): set train.num_devices=1"
            )

    def own_pairs(self, axis_name: str | None = None) -> Array:
        """Indices [P/2] of the member pairs ``(j, P/2 + j)`` (all of them: one device)."""
        self._one_device(axis_name)
        return jnp.arange(self.config.population_size // 2)

    def init(self, key: Array, initial_params_flat: Array) -> EvosaxState:
        """Initial state around the [D] parameters (cast to float32)."""
        mean = jnp.asarray(initial_params_flat, dtype=jnp.float32)
        if mean.ndim != 1:
            raise ValueError(f"initial_params_flat must be 1-D [D], got shape {mean.shape}")
        algorithm, params = self._algorithm(mean.shape[0])
        inner = _strong(algorithm.init(key, mean, params))
        return EvosaxState(
            mean=inner.mean,
            inner=_without_mean(inner),
            generation=jnp.zeros((), jnp.int32),
            best_fitness=jnp.full((), -jnp.inf, jnp.float32),
        )

    def ask(
        self, key: Array, state: EvosaxState, axis_name: str | None = None
    ) -> tuple[Array, tuple]:
        """Samples the population.

        Returns:
          (population [P, D] float32, aux): aux = (key, population, the evosax state after
          its ask), all that ``tell`` needs.
        """
        self._one_device(axis_name)
        algorithm, params = self._algorithm(state.mean.shape[0])
        population, inner = algorithm.ask(key, _with_mean(state), params)
        population = population.astype(jnp.float32)
        return population, (key, population, _strong(inner))

    def tell(
        self, state: EvosaxState, aux: tuple, fitness: Array, axis_name: str | None = None
    ) -> tuple[EvosaxState, Metrics]:
        """Updates the distribution from the population's fitness.

        Args:
          state: the state passed to ``ask``.
          aux: what ``ask`` returned beside the population.
          fitness: [P] returns to maximise, in the ask layout; NaN/inf rank last.
          axis_name: as passed to ``ask``.

        Returns:
          (new_state, metrics): scalar ``fitness_mean``, ``fitness_max``, ``fitness_min``,
          ``num_nonfinite`` (as OpenES), ``update_norm`` (of the mean's change),
          ``mean_norm`` and ``sigma_mean`` (the mean per-coordinate standard deviation).
        """
        self._one_device(axis_name)
        key, population, asked = aux
        p = self.config.population_size
        fitness = jnp.asarray(fitness, dtype=jnp.float32)
        if fitness.shape != (p,):
            raise ValueError(f"fitness must have shape ({p},), got {fitness.shape}")
        algorithm, params = self._algorithm(state.mean.shape[0])
        finite = jnp.isfinite(fitness)
        loss = jnp.where(finite, -fitness, jnp.inf)  # evosax minimises
        told, _ = algorithm.tell(key, population, loss, asked, params)
        signal = jnp.any(finite)  # else keep the distribution as it was
        inner = jax.tree.map(lambda a, b: jnp.where(signal, a, b), _strong(told), asked)
        stats = fitness_stats(fitness, finite)
        metrics = {
            **stats,
            "update_norm": jnp.linalg.norm(inner.mean - state.mean),
            "mean_norm": jnp.linalg.norm(inner.mean),
            "sigma_mean": jnp.mean(coordinate_std(self.config.name, inner)),
        }
        new_state = EvosaxState(
            mean=inner.mean,
            inner=_without_mean(inner),
            generation=state.generation + 1,
            best_fitness=jnp.maximum(state.best_fitness, stats["fitness_max"]),
        )
        return new_state, metrics
