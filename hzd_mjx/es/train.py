"""Evolution Strategies training of the HZD policy, every member in one batched rollout.

    make_policy, params, metrics = train(env, config, progress_fn=print_progress)

One generation is one jitted function (:func:`make_generation_fn`): ES `ask` draws the
population θ ± σε (flattened 5069-vectors), `vmap` over members runs `lax.scan` over
control ticks of the environment with done-masking (a fallen member stops collecting
reward), the returns go to ES `tell` (centred ranks, weight decay, optax update). Host
work (logging, timing, checkpoints, evaluation scheduling) stays in :func:`train`'s loop.

On CPU a vmapped MJX step at batch >= 64 deadlocks on a 2-core machine (jax 0.10.2): the
Newton solver's batched Cholesky is a LAPACK custom call (`lapack_spotrf_ffi`) whose
`ParallelBatchMap` splits the batch into tasks on XLA's intra-op thread pool and blocks on
a counter; when the thunk executor runs two such calls at once, both pool threads block
inside them and the tasks they wait for never run (seen in gdb: both `tf_XLAEigen` threads
in `BlockingCounter::Wait`, the main thread in `BlockUntilReady`). Batches of 48 and less
are not split and run. `chunk_size` therefore evaluates the population as a `lax.map` over
chunks of that many members (the CLI picks 32 on CPU; 0 = one vmap, the GPU default).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable
from pathlib import Path

import jax
import jax.numpy as jnp
import ml_collections
import numpy as np
from flax import struct

from hzd_mjx import policy as pol
from hzd_mjx.cassie.env import REWARD_TERMS
from hzd_mjx.cassie.randomize import randomized_fields
from hzd_mjx.checkpoint import (
    CheckpointError,
    CheckpointManager,
    config_fingerprint,
    load_params_portable,
    save_params_portable,
)
from hzd_mjx.es.strategy import ESConfig, ESState, OpenES
from hzd_mjx.run_logging import meets_tracking


def default_config() -> ml_collections.ConfigDict:
    """ES settings (the `train` section of a run config)."""
    cfg = ml_collections.ConfigDict()
    cfg.seed = 0
    cfg.num_generations = 10
    cfg.population_size = 16
    cfg.sigma = 0.02
    cfg.learning_rate = 0.01
    cfg.weight_decay = 0.005
    cfg.optimizer = "adam"
    cfg.episode_length_ticks = 100
    cfg.episodes_per_member = 1
    cfg.eval_every = 5
    cfg.eval_episode_length_ticks = 250
    cfg.eval_commands = ((0.0, 0.0), (0.5, 0.0), (1.0, 0.0), (-0.5, 0.0), (0.3, 0.3), (0.3, -0.3))
    cfg.tracking_tolerance_mps = 0.1  # eval/meets_tracking: worst steady-state error allowed
    cfg.checkpoint_every = 5
    cfg.keep_checkpoints = 3
    cfg.chunk_size = 0  # 0: one vmap; >0: lax.map over chunks of this many members
    cfg.max_wall_time_s = 0.0  # >0: stop (checkpoint, outputs) once this process trained so long
    cfg.num_devices = 0  # 0: shard the population over every device; n: the first n
    cfg.domain_randomization = False  # draw friction/masses/damping/springs per episode
    # Who shares episodes (command sequence, domain randomisation, initial noise):
    # "generation": every member runs the same `episodes_per_member` episodes (one task
    # sample per generation); "pair": each antithetic pair runs its own episodes, shared by
    # its two members (P/2 task samples per generation). See `member_episode_keys`.
    cfg.episode_keys = "generation"
    # A params.npz (save_params_portable) to start the ES mean from instead of the nominal
    # gait, e.g. a shipped policy to fine-tune; "" starts from the nominal gait.
    cfg.init_params = ""
    cfg.lock()
    return cfg


@struct.dataclass
class TrainState:
    """Everything a resumed run needs (checkpointed whole)."""

    es_state: ESState
    key: jax.Array
    generation: jax.Array


@dataclasses.dataclass(frozen=True)
class PolicySpec:
    """Static pieces that turn a flat parameter vector into actions."""

    network: pol.HZDPolicyNetwork
    normalizer: pol.ObservationNormalizer
    unravel: Callable
    num_params: int

    def apply(self, flat_params: jax.Array, obs: jax.Array) -> jax.Array:
        """Sigmoid outputs in (0, 1), [..., 45], for observations [..., 12]."""
        variables = self.unravel(flat_params)
        return self.network.apply(variables, pol.normalize_observation(self.normalizer, obs))


def make_policy_spec(env, key: jax.Array) -> tuple[PolicySpec, jax.Array]:
    network = pol.HZDPolicyNetwork(num_outputs=env.action_size)
    variables = pol.init_params(key, network)
    flat, unravel = pol.flatten_params(variables)
    spec = PolicySpec(network, pol.default_observation_normalizer(), unravel, int(flat.shape[0]))
    return spec, flat


def make_rollout_fn(
    env,
    spec: PolicySpec,
    episode_length: int,
    domain_randomization: bool = False,
    steady_from_tick: int | None = None,
) -> Callable:
    """rollout(flat_params [D], key) -> dict of per-episode sums (return, length, terms).

    With `domain_randomization` the episode's model (friction, masses, damping, springs;
    `cassie.randomize`) is drawn from the episode key, so members that share episode keys
    (common random numbers) also share the randomised model.

    With `steady_from_tick` the result also holds ``tracking_abs_error_mps`` [2]: the mean
    |step-averaged velocity - command| over the walking steps that end at or after that
    tick (the steady-state error of `hzd_mjx.evaluate`); inf if the episode fell or no
    step ended in that window.
    """
    track = steady_from_tick is not None

    def rollout(flat_params, key, command=None):
        model = env.mjx_model
        if domain_randomization:
            model = model.tree_replace(randomized_fields(model, jax.random.fold_in(key, 1)))
        state = env.reset_with_model(model, key, command)

        def tick(carry, t):
            state, alive, ret, length, terms, err_sum, err_count = carry
            steps_before = state.info["ctrl_state"].num_steps
            action = spec.apply(flat_params, state.obs)
            if env.config.action_range == "symmetric":
                action = 2.0 * action - 1.0
            state = env.step_with_model(model, state, action)
            reward = jnp.where(alive, state.reward, 0.0)
            step_terms = jnp.stack([state.metrics[f"reward/{k}"] for k in REWARD_TERMS])
            terms = terms + jnp.where(alive, step_terms, 0.0)
            length = length + alive.astype(jnp.float32)
            alive = alive & (state.done < 0.5)
            if track:
                cs = state.info["ctrl_state"]
                counted = (cs.num_steps > steps_before) & (t + 1 >= steady_from_tick)
                err = jnp.abs(cs.step_velocity - state.info["command"])
                err_sum = err_sum + jnp.where(counted, err, 0.0)
                err_count = err_count + counted.astype(jnp.float32)
            carry = (state, alive, ret + reward, length, terms, err_sum, err_count)
            return carry, state.metrics["velocity_error_mps"]

        init = (
            state,
            jnp.ones((), bool),
            jnp.zeros(()),
            jnp.zeros(()),
            jnp.zeros(len(REWARD_TERMS)),
            jnp.zeros(2),
            jnp.zeros(()),
        )
        final, vel_err = jax.lax.scan(tick, init, jnp.arange(episode_length))
        state, alive, ret, length, terms, err_sum, err_count = final
        out = {
            "return": ret,
            "length": length,
            "terms": terms,
            "fell": ~alive,
            "num_steps": state.info["ctrl_state"].num_steps.astype(jnp.float32),
            "velocity_error_mps": jnp.mean(vel_err),
        }
        if track:
            valid = alive & (err_count > 0)
            out["tracking_abs_error_mps"] = jnp.where(
                valid, err_sum / jnp.maximum(err_count, 1.0), jnp.inf
            )
        return out

    return rollout


def _batched(fn, chunk_size: int, num: int):
    """vmap `fn` over a leading axis, optionally as lax.map over chunks (CPU)."""
    vfn = jax.vmap(fn)
    if not chunk_size or chunk_size >= num:
        return vfn
    if num % chunk_size:
        raise ValueError(f"population {num} is not a multiple of chunk_size {chunk_size}")

    def chunked(*args):
        shaped = jax.tree.map(
            lambda x: x.reshape((num // chunk_size, chunk_size) + x.shape[1:]), args
        )
        out = jax.lax.map(lambda a: vfn(*a), shaped)
        return jax.tree.map(lambda x: x.reshape((num,) + x.shape[2:]), out)

    return chunked


def make_strategy(cfg: ml_collections.ConfigDict) -> OpenES:
    return OpenES(
        ESConfig(
            population_size=int(cfg.population_size),
            sigma=float(cfg.sigma),
            learning_rate=float(cfg.learning_rate),
            weight_decay=float(cfg.weight_decay),
            optimizer=str(cfg.optimizer),
        )
    )


EPISODE_KEY_MODES = ("generation", "pair")


def member_episode_keys(
    key: jax.Array, pair_of_member: jax.Array, episodes: int, mode: str
) -> jax.Array:
    """Episode keys [M * episodes, 2] for members [M] whose antithetic pairs are given.

    Member ``m`` runs rows ``m * episodes ..`` (the layout of ``jnp.repeat(members,
    episodes, 0)``). Both modes are common random numbers within a pair, so the two members
    of a pair are compared on the same episodes: with ``mode="generation"`` every member gets
    ``split(key, episodes)``; with ``mode="pair"`` pair ``j`` gets ``split(fold_in(key, j),
    episodes)``, which depends on the global pair index only (the same keys on any number
    of devices).
    """
    if mode == "generation":
        return jnp.tile(jax.random.split(key, episodes), (pair_of_member.shape[0], 1))
    if mode == "pair":
        per_member = jax.vmap(lambda j: jax.random.split(jax.random.fold_in(key, j), episodes))(
            pair_of_member
        )
        return per_member.reshape(-1, per_member.shape[-1])
    raise ValueError(f"train.episode_keys must be one of {EPISODE_KEY_MODES}, got {mode!r}")


def make_generation_fn(env, spec: PolicySpec, strategy: OpenES, cfg) -> Callable:
    """generation(train_state) -> (train_state, metrics); jit it once."""
    pop = int(cfg.population_size)
    episodes = int(cfg.episodes_per_member)
    rollout = make_rollout_fn(
        env, spec, int(cfg.episode_length_ticks), bool(cfg.domain_randomization)
    )
    batched = _batched(rollout, int(cfg.chunk_size), pop * episodes)
    key_mode = str(cfg.episode_keys)

    def generation(ts: TrainState):
        key, k_ask, k_env = jax.random.split(ts.key, 3)
        population, noise = strategy.ask(k_ask, ts.es_state)
        members = jnp.repeat(population, episodes, axis=0)
        # Member j and H + j form pair j (strategy layout).
        pair_of_member = jnp.arange(pop) % (pop // 2)
        keys = member_episode_keys(k_env, pair_of_member, episodes, key_mode)
        out = batched(members, keys)
        fitness = out["return"].reshape(pop, episodes).mean(axis=1)
        es_state, es_metrics = strategy.tell(ts.es_state, noise, fitness)
        metrics = generation_metrics(es_metrics, out)
        new = ts.replace(
            es_state=es_state,
            key=key,
            generation=ts.generation + 1,
        )
        return new, metrics

    return generation


def generation_metrics(es_metrics: dict, out: dict) -> dict:
    """Per-generation metrics from ES `tell` and the rollout summaries of every member."""
    metrics = {f"es/{k}": v for k, v in es_metrics.items()}
    metrics["training/episode_length_ticks"] = jnp.mean(out["length"])
    metrics["training/fall_rate"] = jnp.mean(out["fell"].astype(jnp.float32))
    metrics["training/num_walking_steps"] = jnp.mean(out["num_steps"])
    metrics["training/velocity_error_mps"] = jnp.mean(out["velocity_error_mps"])
    term_means = jnp.mean(out["terms"], axis=0) / jnp.maximum(jnp.mean(out["length"]), 1.0)
    for i, k in enumerate(REWARD_TERMS):
        metrics[f"reward/{k}"] = term_means[i]
    return metrics


def make_eval_fn(env, spec: PolicySpec, cfg) -> Callable:
    """evaluate(flat_params, key) -> metrics over the fixed `eval_commands`.

    Each command is held for `eval_episode_length_ticks` on the nominal model. Besides the
    mean reward, falls and velocity error, the steady-state tracking error of every command
    over the second half of the episode (`make_rollout_fn`'s ``tracking_abs_error_mps``)
    gives ``eval/tracking_error_max_mps`` (worst command and axis; per axis
    ``eval/tracking_error_max_v{x,y}_mps``; the worst command
    ``eval/worst_command_v{x,y}_mps``; ``eval/commands_within_tolerance``) and
    ``eval/meets_tracking`` (1 when no episode fell and that worst error is at most
    `tracking_tolerance_mps`: the issue's tracking acceptance, on the training model).
    """
    commands = jnp.asarray(np.array(cfg.eval_commands, np.float32))
    length = int(cfg.eval_episode_length_ticks)
    rollout = make_rollout_fn(env, spec, length, steady_from_tick=length // 2)
    tolerance = float(cfg.tracking_tolerance_mps)

    def evaluate(flat_params, key):
        keys = jax.random.split(key, commands.shape[0])
        out = jax.vmap(lambda k, cmd: rollout(flat_params, k, cmd))(keys, commands)
        falls = jnp.sum(out["fell"].astype(jnp.float32))
        err = out["tracking_abs_error_mps"]  # [C, 2]
        worst = jnp.max(err)
        per_command = jnp.max(err, axis=1)  # [C]
        worst_command = commands[jnp.argmax(per_command)]
        return {
            "eval/tracking_error_max_vx_mps": jnp.max(err[:, 0]),
            "eval/tracking_error_max_vy_mps": jnp.max(err[:, 1]),
            "eval/commands_within_tolerance": jnp.sum(per_command <= tolerance),
            "eval/worst_command_vx_mps": worst_command[0],
            "eval/worst_command_vy_mps": worst_command[1],
            "eval/episode_reward": jnp.mean(out["return"]),
            "eval/episode_length_ticks": jnp.mean(out["length"]),
            "eval/fall_rate": jnp.mean(out["fell"].astype(jnp.float32)),
            "eval/falls": falls,
            "eval/velocity_error_mps": jnp.mean(out["velocity_error_mps"]),
            "eval/tracking_error_max_mps": worst,
            "eval/meets_tracking": ((falls == 0) & (worst <= tolerance)).astype(jnp.float32),
        }

    return evaluate


def init_train_state(key, spec_params: jax.Array, strategy: OpenES) -> TrainState:
    k_es, k_run = jax.random.split(key)
    return TrainState(
        es_state=strategy.init(k_es, spec_params),
        key=k_run,
        generation=jnp.zeros((), jnp.int32),
    )


def _to_host(metrics: dict) -> dict[str, float]:
    return {k: float(np.asarray(v)) for k, v in metrics.items()}


def train(
    environment,
    config: ml_collections.ConfigDict,
    *,
    run_dir: str | Path | None = None,
    resume: bool = False,
    progress_fn: Callable[[int, dict[str, float]], None] | None = None,
    full_config: dict | None = None,
) -> tuple[Callable, jax.Array, list[dict[str, float]]]:
    """Train with OpenAI-ES. Returns (make_policy, flat_params, metrics per generation).

    make_policy(flat_params) -> policy(obs [..., 12]) -> action [..., 45] in (0, 1).
    With `run_dir`, checkpoints go to `run_dir/checkpoints` every `checkpoint_every`
    generations (and at the end); `resume=True` continues from the latest one exactly.
    `full_config` (a dict) is stored with every checkpoint and must match on resume.
    """
    cfg = config
    validate_config(cfg)
    key = jax.random.PRNGKey(int(cfg.seed))
    k_init, k_train, k_eval = jax.random.split(key, 3)
    spec, theta0 = make_policy_spec(environment, k_init)
    if str(cfg.init_params):
        start, _ = load_params_portable(cfg.init_params, expected_dim=int(theta0.shape[0]))
        if not np.all(np.isfinite(start)):
            raise CheckpointError(f"train.init_params {cfg.init_params}: non-finite parameters")
        theta0 = jnp.asarray(start, jnp.float32)
    strategy = make_strategy(cfg)
    ts = init_train_state(k_train, theta0, strategy)
    stored_config = full_config if full_config is not None else cfg.to_dict()
    fingerprint = config_fingerprint(stored_config)
    history: list[dict[str, float]] = []

    manager = None
    if run_dir is not None:
        manager = CheckpointManager(
            Path(run_dir) / "checkpoints", max_to_keep=int(cfg.keep_checkpoints)
        )
        if resume:
            if manager.latest_step() is None:
                raise CheckpointError(
                    f"--resume: no checkpoint found in {Path(run_dir) / 'checkpoints'}"
                )
            ts, meta = manager.restore(
                target=ts, expected_fingerprint=fingerprint, expected_config=stored_config
            )
            history = list(meta.get("history", []))

    devices = jax.devices()[: int(cfg.num_devices)] if int(cfg.num_devices) else jax.devices()
    if len(devices) > 1:
        from hzd_mjx.es.distributed import make_sharded_generation_fn, replicate

        sharded = make_sharded_generation_fn(environment, spec, strategy, cfg, devices)
        generation_fn = jax.jit(sharded, donate_argnums=0)
        ts = replicate(ts, sharded.mesh)
    else:
        generation_fn = jax.jit(
            make_generation_fn(environment, spec, strategy, cfg), donate_argnums=0
        )
    eval_fn = jax.jit(make_eval_fn(environment, spec, cfg))
    start_gen = int(ts.generation)
    total = int(cfg.num_generations)
    steps_per_gen = (
        int(cfg.population_size)
        * int(cfg.episodes_per_member)
        * int(cfg.episode_length_ticks)
        * environment.n_substeps
    )
    t_start = time.perf_counter()
    # Wall time carries over a resume (max_wall_time_s counts this process only).
    walltime_before = float(history[-1].get("training/walltime_s", 0.0)) if history else 0.0

    def _meta(generation: int) -> dict:
        return {
            "config": stored_config,
            "config_fingerprint": fingerprint,
            "history": [h for h in history if h["generation"] <= generation],
        }

    try:
        for gen in range(start_gen, total):
            t0 = time.perf_counter()
            ts, metrics = generation_fn(ts)
            metrics = _to_host(metrics)
            dt = time.perf_counter() - t0
            metrics["generation"] = gen + 1
            metrics["training/walltime_s"] = walltime_before + time.perf_counter() - t_start
            metrics["training/generation_time_s"] = dt
            metrics["training/sps"] = steps_per_gen / dt
            metrics["training/env_steps"] = float((gen + 1) * steps_per_gen)
            metrics["training/eta_s"] = (total - gen - 1) * dt
            last = gen + 1 == total or (
                0 < float(cfg.max_wall_time_s) <= time.perf_counter() - t_start
            )
            if cfg.eval_every and ((gen + 1) % int(cfg.eval_every) == 0 or last):
                metrics.update(
                    _to_host(eval_fn(ts.es_state.mean, jax.random.fold_in(k_eval, gen + 1)))
                )
            history.append(metrics)
            if run_dir is not None and meets_tracking(metrics):
                _save_first_tracking_params(Path(run_dir), ts.es_state.mean, metrics)
            if progress_fn is not None:
                progress_fn(gen + 1, metrics)
            out_of_time = 0 < float(cfg.max_wall_time_s) <= time.perf_counter() - t_start
            if manager is not None and (
                (gen + 1) % int(cfg.checkpoint_every) == 0 or gen + 1 == total or out_of_time
            ):
                _save_checkpoint(manager, gen + 1, ts, _meta(gen + 1))
            if out_of_time:
                break
    except KeyboardInterrupt:
        # A generation interrupted mid-call has consumed (donated) `ts`; only a state that
        # is still alive is saved. Either way the previous checkpoint stays intact.
        if manager is not None and not ts.key.is_deleted() and int(ts.generation) > start_gen:
            _save_checkpoint(manager, int(ts.generation), ts, _meta(int(ts.generation)))
            manager.wait()
        raise
    if manager is not None:
        manager.wait()

    def make_policy(flat_params):
        def policy(obs):
            return spec.apply(flat_params, obs)

        return policy

    return make_policy, ts.es_state.mean, history


def _host_copy(tree):
    """Host (numpy) copy of a pytree; a replicated multi-host array gives its local replica."""
    return jax.tree.map(lambda x: np.asarray(x.addressable_data(0)), tree)


FIRST_TRACKING_PARAMS = "params_first_tracking.npz"


def _save_first_tracking_params(run_dir: Path, mean, metrics: dict) -> None:
    """Keep the parameters of the first evaluation that met the tracking acceptance
    (`FIRST_TRACKING_PARAMS`, portable), so time-to-walk can be checked with the full
    protocol later; later successes do not overwrite it."""
    path = run_dir / FIRST_TRACKING_PARAMS
    if jax.process_index() != 0 or path.exists():
        return
    save_params_portable(
        path, np.asarray(_host_copy(mean)), _params_meta(metrics, int(mean.shape[0]))
    )


_TIMING_KEYS = ("generation", "training/walltime_s", "training/env_steps")


def _params_meta(metrics: dict, num_params: int) -> dict:
    """The metadata of a parameter snapshot: generation, walltime_s (s), env_steps."""
    return {k.split("/")[-1]: metrics.get(k) for k in _TIMING_KEYS} | {"num_params": num_params}


def export_generation_params(run_dir: str | Path, generation: int) -> Path:
    """Writes the ES mean of the checkpoint at `generation` as a portable parameter file,
    ``RUN_DIR/params_gen<generation>.npz``, with that generation's wall time and samples (so
    `hzd_mjx.evaluate` and `hzd_mjx.lineage` can judge and time any kept generation).

    Raises:
      CheckpointError: no checkpoint at that generation (the error lists the kept ones), or
        an unreadable one.
    """
    run_dir = Path(run_dir)
    with CheckpointManager(run_dir / "checkpoints", max_to_keep=None) as manager:
        state, meta = manager.restore(int(generation))
    try:
        mean = np.asarray(state["es_state"]["mean"])
    except (KeyError, TypeError) as err:
        raise CheckpointError(
            f"checkpoint {generation} in {run_dir} holds no ES state (es_state.mean)"
        ) from err
    row = next(
        (h for h in meta.get("history", []) if h.get("generation") == int(generation)),
        {"generation": int(generation)},
    )
    path = run_dir / f"params_gen{int(generation)}.npz"
    return save_params_portable(path, mean, _params_meta(row, int(mean.shape[0])))


def _save_checkpoint(manager, generation, ts, meta) -> None:
    """Save (primary process only), but never let a failing write (full disk, storage error)
    kill the training: the previous checkpoints stay valid and the error goes to stderr."""
    if jax.process_index() != 0:
        return
    try:
        manager.save(generation, _host_copy(ts), meta, overwrite=True)
    except Exception as err:  # noqa: BLE001 - reported, training goes on
        print(f"warning: checkpoint at generation {generation} failed: {err}", file=sys.stderr)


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
