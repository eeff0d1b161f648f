"""Evolution Strategies training of a flat-parameter policy on any Brax `Env`.

    trainer = make_trainer(env, cfg.train, randomization_fn=..., make_eval_fn=...)
    ts = trainer.init()
    for _ in range(n):
        ts, metrics = trainer.generation(ts)        # jitted; donates ts
    eval_metrics = trainer.evaluate(ts.es_state.mean, int(ts.generation))

or, without files, :func:`train` (the loop above with timing, evaluation and a wall-time
budget). One generation (:mod:`hzd_mjx.es.generation`): ES `ask` draws the population
θ ± σε (flat vectors), every member runs its episodes in one batched rollout
(:mod:`hzd_mjx.es.rollout`, done-masked), the returns go to ES `tell` (centred ranks,
weight decay, optax update). The population is spread over a device mesh, one device or
many. Checkpoints, run directories and Ctrl-C belong to the run loop of `hzd_mjx.runs`.

The policy is a spec from ``make_policy_spec(env, key) -> (spec, flat [D])`` with
``spec.apply(flat, obs) -> action`` and ``spec.num_params``; the default is the HZD policy
(`hzd_mjx.policy.make_policy_spec`). The policy's output is the action, unchanged.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import ml_collections
import numpy as np
from brax.envs.base import Env
from flax import struct
from jax.sharding import Mesh

from hzd_mjx import policy as pol
from hzd_mjx.es import evosax_adapter
from hzd_mjx.es.compile_ahead import compile_first_call, compile_in_background
from hzd_mjx.es.distributed import is_local, make_mesh, replicate, replicated
from hzd_mjx.es.generation import EPISODE_KEY_MODES, make_generation_fn
from hzd_mjx.es.pace import Pace, evaluations_left, should_evaluate, timing_metrics, to_host
from hzd_mjx.es.strategy import ESConfig, OpenES, Strategy

Metrics = dict[str, jax.Array]

#: ``train.strategy`` values: OpenAI-ES (`hzd_mjx.es.strategy`) or an evosax strategy
#: (`hzd_mjx.es.evosax_adapter`, optional extra).
STRATEGIES = ("open_es", *evosax_adapter.EVOSAX_STRATEGIES)


def default_config() -> ml_collections.ConfigDict:
    """ES settings (the `train` section of a run config)."""
    cfg = ml_collections.ConfigDict()
    cfg.seed = 0
    # "open_es" (OpenAI-ES, every shipped run) or an evosax strategy of STRATEGIES: see
    # hzd_mjx.es.evosax_adapter for what each one reads (sigma, population, learning rate).
    cfg.strategy = "open_es"
    cfg.num_generations = 10
    cfg.population_size = 16
    cfg.sigma = 0.02
    cfg.learning_rate = 0.01
    cfg.learning_rate_final = 0.0  # > 0: the step decays to this (es.step_size); 0: constant
    cfg.learning_rate_decay_from = 0
    cfg.learning_rate_decay_generations = 1
    cfg.weight_decay = 0.005
    cfg.optimizer = "adam"
    cfg.episode_length_ticks = 100
    cfg.episodes_per_member = 1
    cfg.eval_every = 5
    cfg.eval_episode_length_ticks = 250
    cfg.eval_commands = ((0.0, 0.0), (0.5, 0.0), (1.0, 0.0), (-0.5, 0.0), (0.3, 0.3), (0.3, -0.3))
    cfg.tracking_tolerance_mps = 0.1  # eval/meets_tracking: worst steady-state error allowed
    cfg.tracking_tolerance_radps = 0.05  # the same of the yaw rate, for a task that turns
    cfg.checkpoint_every = 5
    cfg.keep_checkpoints = 3
    cfg.chunk_size = 0  # 0: one vmap; >0: lax.map over chunks of this many members
    cfg.max_wall_time_s = 0.0  # >0: stop (checkpoint, outputs) once this process trained so long
    cfg.num_devices = 0  # 0: shard the population over every device; n: the first n
    # Who shares episodes (command sequence, domain randomisation, initial noise):
    # "generation": every member runs the same `episodes_per_member` episodes (one task
    # sample per generation); "pair": each antithetic pair runs its own episodes, shared by
    # its two members (P/2 task samples per generation). See `member_episode_keys`.
    cfg.episode_keys = "generation"
    # A params.npz (save_params_portable) to start the ES mean from instead of the nominal
    # gait, e.g. a shipped policy to fine-tune; "" starts from the nominal gait. The run
    # loop reads the file and passes its vector to `make_trainer(init_params=...)`.
    cfg.init_params = ""
    # True: compile the in-training evaluation in a background thread from the start
    # (`hzd_mjx.es.compile_ahead`) instead of at its first call; the same program and
    # results, its compilation hidden behind the first generations'.
    cfg.compile_ahead = False
    cfg.lock()
    return cfg


def validate_config(cfg) -> None:
    """Raise ValueError naming the first bad `train` setting."""
    if int(cfg.population_size) < 2 or int(cfg.population_size) % 2:
        raise ValueError(
            f"train.population_size must be an even number >= 2, got {cfg.population_size}"
        )
    for name in (
        "num_generations",
        "episode_length_ticks",
        "episodes_per_member",
        "checkpoint_every",
    ):
        if int(cfg[name]) < 1:
            raise ValueError(f"train.{name} must be >= 1, got {cfg[name]}")
    if not float(cfg.sigma) > 0:
        raise ValueError(f"train.sigma must be positive, got {cfg.sigma}")
    if int(cfg.chunk_size) < 0:
        raise ValueError(f"train.chunk_size must be >= 0, got {cfg.chunk_size}")
    if str(cfg.init_params) and not Path(str(cfg.init_params)).is_file():
        raise ValueError(f"train.init_params: no parameter file at {cfg.init_params}")
    if str(cfg.episode_keys) not in EPISODE_KEY_MODES:
        raise ValueError(
            f"train.episode_keys must be one of {EPISODE_KEY_MODES}, got {cfg.episode_keys!r}"
        )
    if str(cfg.strategy) not in STRATEGIES:
        raise ValueError(f"train.strategy must be one of {STRATEGIES}, got {cfg.strategy!r}")
    if str(cfg.strategy) != "open_es":
        if float(cfg.learning_rate_final) != 0:
            raise ValueError(
                "train.learning_rate_final: the step-size decay is implemented for "
                f"train.strategy='open_es', not {cfg.strategy!r}: set it to 0"
            )
        evosax_adapter.require_evosax(str(cfg.strategy))
        check_strategy_devices(cfg, int(cfg.num_devices) or jax.device_count())


def check_strategy_devices(cfg, num_devices: int) -> None:
    """Raise ValueError if the strategy cannot spread its population over `num_devices`."""
    if str(cfg.strategy) != "open_es" and num_devices > 1:
        raise ValueError(
            f"train.strategy={cfg.strategy!r} runs on one device ({num_devices} asked; the "
            "sharded population is implemented for 'open_es'): set train.num_devices=1"
        )


@struct.dataclass
class TrainState:
    """Everything a resumed run needs (checkpointed whole). `es_state` is the strategy's
    (`ESState` or `EvosaxState`; both have the policy parameters as ``mean``)."""

    es_state: Any
    key: jax.Array
    generation: jax.Array


def es_config(cfg: ml_collections.ConfigDict) -> ESConfig:
    """The strategy's settings from the `train` section (ESConfig checks them)."""
    return ESConfig(
        population_size=int(cfg.population_size),
        sigma=float(cfg.sigma),
        learning_rate=float(cfg.learning_rate),
        weight_decay=float(cfg.weight_decay),
        optimizer=str(cfg.optimizer),
        learning_rate_final=float(cfg.learning_rate_final) or None,  # 0: a constant step
        learning_rate_decay_from=int(cfg.learning_rate_decay_from),
        learning_rate_decay_generations=int(cfg.learning_rate_decay_generations),
    )


def make_strategy(cfg: ml_collections.ConfigDict) -> Strategy:
    """The `train.strategy` of the `train` section (OpenES unless it names another)."""
    name = str(cfg.strategy)
    if name == "open_es":
        return OpenES(es_config(cfg))
    return evosax_adapter.EvosaxStrategy(
        evosax_adapter.EvosaxConfig(
            name,
            population_size=int(cfg.population_size),
            sigma=float(cfg.sigma),
            learning_rate=float(cfg.learning_rate),
        )
    )


def init_train_state(key, spec_params: jax.Array, strategy: Strategy) -> TrainState:
    k_es, k_run = jax.random.split(key)
    return TrainState(
        es_state=strategy.init(k_es, spec_params),
        key=k_run,
        generation=jnp.zeros((), jnp.int32),
    )


class ESTrainer(NamedTuple):
    """The pieces of one ES run (what :func:`make_trainer` builds).

    Attributes:
      init: init() -> TrainState at generation 0, replicated on `mesh`.
      generation: generation(ts) -> (ts, metrics), jitted; donates `ts` (replicated).
      evaluate: evaluate(flat_params [D], generation) -> metrics, jitted inside, on the key
        ``fold_in(k_eval, generation)``; None without `make_eval_fn`. With
        ``compile_ahead`` its program compiles in a background thread from the first
        generation's lowering on, and the generation is compiled ahead of time at its
        first call (`compile_ahead.compile_first_call`).
      spec: the policy spec (``spec.apply(flat, obs) -> action``, ``spec.num_params``).
      strategy: the ES strategy (`make_strategy`).
      mesh: the 1-D device mesh the population is spread over.
      steps_per_generation: physics steps one generation simulates (env steps x
        ``env.n_substeps`` where the env has it).
      replicate: replicate(tree) -> the tree replicated on `mesh` (e.g. a restored state).
    """

    init: Callable[[], TrainState]
    generation: Callable[[TrainState], tuple[TrainState, Metrics]]
    evaluate: Callable[[jax.Array, int], Metrics] | None
    spec: Any
    strategy: Strategy
    mesh: Mesh
    steps_per_generation: int
    replicate: Callable[[Any], Any]


def _start_params(init_params, theta0: jax.Array) -> jax.Array:
    if init_params is None:
        return theta0
    start = np.asarray(init_params, np.float32)
    if start.shape != theta0.shape:
        raise ValueError(f"init_params has shape {start.shape}, expected {theta0.shape}")
    if not np.all(np.isfinite(start)):
        raise ValueError("init_params: non-finite parameters")
    return jnp.asarray(start)


def make_trainer(
    env: Env,
    train_cfg: ml_collections.ConfigDict,
    *,
    randomization_fn: Callable | None = None,
    make_eval_fn: Callable | None = None,
    init_params: np.ndarray | jax.Array | None = None,
    devices: Sequence[jax.Device] | None = None,
    make_policy_spec: Callable = pol.make_policy_spec,
) -> ESTrainer:
    """The ES trainer of `env` under the `train` section `train_cfg`.

    Args:
      env: a Brax `Env` (`reset`, `step`, `sys`).
      train_cfg: :func:`default_config`'s section (validated here).
      randomization_fn: fn(sys, key) -> sys, one random model per episode key (domain
        randomisation), or None for ``env.sys``.
      make_eval_fn: make_eval_fn(env, spec, train_cfg) -> evaluate(flat_params, key) ->
        metrics, e.g. `hzd_mjx.cassie.tracking.make_tracking_eval_fn`.
      init_params: [D] start of the ES mean instead of the spec's initial parameters.
      devices: the mesh's devices; default ``train_cfg.num_devices`` (0: all).
      make_policy_spec: make_policy_spec(env, key) -> (spec, flat [D]).

    Keys: ``k_init, k_train, k_eval = split(PRNGKey(seed), 3)``; the spec's parameters come
    from `k_init`, the TrainState from `k_train`.
    """
    cfg = train_cfg
    validate_config(cfg)
    k_init, k_train, k_eval = jax.random.split(jax.random.PRNGKey(int(cfg.seed)), 3)
    spec, theta0 = make_policy_spec(env, k_init)
    theta0 = _start_params(init_params, theta0)
    strategy = make_strategy(cfg)
    if devices is None:
        num = int(cfg.num_devices)
        devices = jax.devices()[:num] if num else jax.devices()
    check_strategy_devices(cfg, len(devices))
    mesh = make_mesh(devices)
    generation = jax.jit(
        make_generation_fn(env, spec.apply, strategy, cfg, mesh, randomization_fn=randomization_fn),
        donate_argnums=0,
    )
    evaluate = None
    if make_eval_fn is not None:
        eval_fn = jax.jit(make_eval_fn(env, spec, cfg))

        def evaluate(flat_params, generation_index):
            return eval_fn(flat_params, jax.random.fold_in(k_eval, generation_index))

        if bool(cfg.compile_ahead) and int(cfg.eval_every) > 0:
            if not is_local(mesh):
                raise ValueError(
                    "train.compile_ahead works in one process: this mesh spans "
                    f"{jax.process_count()} processes (set it to False)"
                )
            # Arguments as the loop passes them: the ES mean replicated on the mesh, and the
            # key placed so too (an uncommitted key would leave its sharding to the compiler).
            on_mesh = replicated(mesh)
            compiled = compile_in_background(
                eval_fn,
                jax.ShapeDtypeStruct(theta0.shape, theta0.dtype, sharding=on_mesh),
                jax.ShapeDtypeStruct(k_eval.shape, k_eval.dtype, sharding=on_mesh),
                start=False,
            )
            # Its tracing starts once the generation is lowered, while XLA compiles that
            # with the GIL released, not beside the main thread's own tracing.
            generation = compile_first_call(generation, compiled.start)

            def evaluate(flat_params, generation_index):
                key = jax.random.fold_in(k_eval, generation_index)
                return compiled(flat_params, replicate(key, mesh))

    steps = int(cfg.population_size) * int(cfg.episodes_per_member)
    steps *= int(cfg.episode_length_ticks) * int(getattr(env, "n_substeps", 1))
    return ESTrainer(
        init=lambda: replicate(init_train_state(k_train, theta0, strategy), mesh),
        generation=generation,
        evaluate=evaluate,
        spec=spec,
        strategy=strategy,
        mesh=mesh,
        steps_per_generation=steps,
        replicate=lambda tree: replicate(tree, mesh),
    )


def train(
    env: Env,
    config: ml_collections.ConfigDict,
    *,
    progress_fn: Callable[[int, dict[str, float]], None] | None = None,
    **trainer_kwargs,
) -> tuple[Callable, jax.Array, list[dict[str, float]]]:
    """Train without files. Returns (make_policy, flat_params, metrics per generation).

    `config` is the `train` section; `trainer_kwargs` go to :func:`make_trainer`
    (randomization_fn, make_eval_fn, init_params, devices, make_policy_spec).
    make_policy(flat_params) -> policy(obs) -> action. Stops after `num_generations` or
    once `max_wall_time_s` (> 0) has passed.
    """
    trainer = make_trainer(env, config, **trainer_kwargs)
    ts = trainer.init()
    total = int(config.num_generations)
    budget = float(config.max_wall_time_s)
    history: list[dict[str, float]] = []
    pace = Pace()
    t_start = time.perf_counter()
    for gen in range(1, total + 1):
        t0 = time.perf_counter()
        ts, metrics = trainer.generation(ts)
        metrics = to_host(metrics)
        now = time.perf_counter()
        metrics |= timing_metrics(gen, now - t0, now - t_start, trainer.steps_per_generation, total)
        out_of_time = 0 < budget <= now - t_start
        eval_s = None
        if trainer.evaluate is not None and should_evaluate(
            config, gen, gen == total or out_of_time
        ):
            metrics |= to_host(trainer.evaluate(ts.es_state.mean, gen))
            eval_s = time.perf_counter() - now
        pace.add(now - t0, eval_s)
        eta = pace.eta_s(total - gen, evaluations_left(config, gen, total))
        if eta is not None:
            metrics["training/eta_s"] = eta
        history.append(metrics)
        if progress_fn is not None:
            progress_fn(gen, metrics)
        if out_of_time:
            break
    spec = trainer.spec

    def make_policy(flat_params):
        return lambda obs: spec.apply(flat_params, obs)

    return make_policy, ts.es_state.mean, history
