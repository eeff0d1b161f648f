"""The ES generation with its population sharded over devices (one host or several).

    gen = jax.jit(make_sharded_generation_fn(env, spec, strategy, cfg), donate_argnums=0)
    ts, metrics = gen(replicate(ts, gen.mesh))

:func:`make_sharded_generation_fn` computes what :func:`hzd_mjx.es.train.make_generation_fn`
computes, for the same :class:`~hzd_mjx.es.train.TrainState`, but spreads the members over a
1-D device mesh (axis ``'pop'``). With ``H = P / 2`` antithetic pairs and ``n`` devices, device
``d`` owns the global pairs ``[d H/n, (d + 1) H/n)`` and evaluates both members of each (the
``+`` and the ``-`` one), so ``P`` must be a multiple of ``2 n``. Per generation, on every device:

1. split the (replicated) key exactly as the single-device trainer does
   (``key, k_ask, k_env = split(ts.key, 3)``) and draw the noise of the *own* pairs only,
   ``noise_for_pairs(k_ask, own_pair_indices, D)`` -- row ``j`` depends on ``(k_ask, j)`` alone,
   so these rows are bit-identical to the rows ``ask`` draws for the whole population;
2. roll out the own ``2 H/n`` members with the same episode keys as every other member
   (common random numbers, as in the single-device trainer);
3. all-gather the per-member episode summaries (return, length, fall flag, walking steps,
   velocity error, the reward terms: 15 floats a member; no trajectories, no noise) in the
   global ask layout, shape the fitness and take the pair weights of the own pairs;
4. ``psum`` the partial gradients ``gradient_from_noise(own_noise, own_weights, sigma, P)`` and
   apply the identical optax step (:meth:`OpenES.apply_gradient`) everywhere: the ES state
   stays replicated, and so do the metrics (computed from the gathered values).

Results agree with the single-device trainer up to float rounding, not bit for bit: (a) the
gradient is one ``[H] @ [H, D]`` product there and ``n`` partial products added by the
``psum`` here; (b) XLA fuses ``mean +- sigma * noise`` differently in the two programs (an FMA
or not: last-bit differences in some members' parameters); (c) the vmapped rollout is
compiled for ``P`` members there and ``P / n`` here, and XLA's kernels for other batch sizes
round differently. Measured on CPU (P = 8, 3 ticks, 4 devices): returns ~1e-7 relative,
means 3e-8 absolute after 2 generations. The ranks, and so the update direction, change
only where two members' returns lie within that rounding of each other.

Several hosts (multi-controller JAX; every process runs the same script)::

    # host A (10.0.0.1), 8 GPUs                    # host B, 8 GPUs
    export HZD_MJX_COORDINATOR=10.0.0.1:8476       export HZD_MJX_COORDINATOR=10.0.0.1:8476
    export HZD_MJX_NUM_PROCESSES=2                 export HZD_MJX_NUM_PROCESSES=2
    export HZD_MJX_PROCESS_ID=0                    export HZD_MJX_PROCESS_ID=1
    python my_train.py                             python my_train.py

where ``my_train.py`` calls :func:`initialize_distributed` before anything else touches JAX,
builds the same TrainState on every process (same seed), then ``jax.devices()`` lists all 16
GPUs, the mesh spans both hosts, :func:`replicate` turns the host-local state into a global
replicated array, and the all-gather / psum travel over NCCL between the hosts. Only
:func:`is_primary_process` should write checkpoints, logs and ``params.npz``. The coordinator
port must be reachable from every host; all processes must start within JAX's
initialisation timeout (300 s by default).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from hzd_mjx.es.strategy import (
    OpenES,
    gradient_from_noise,
    noise_for_pairs,
    pair_weights,
    shape_fitness,
)
from hzd_mjx.es.train import (
    PolicySpec,
    TrainState,
    _batched,
    generation_metrics,
    make_rollout_fn,
    member_episode_keys,
)

AXIS = "pop"

ENV_COORDINATOR = "HZD_MJX_COORDINATOR"
ENV_NUM_PROCESSES = "HZD_MJX_NUM_PROCESSES"
ENV_PROCESS_ID = "HZD_MJX_PROCESS_ID"


# --------------------------------------------------------------------------------------
# shard_map across JAX versions
# --------------------------------------------------------------------------------------


def _shard_map(fn: Callable, mesh: Mesh, in_specs, out_specs) -> Callable:
    """`jax.shard_map` (jax >= 0.6) or the older `jax.experimental.shard_map.shard_map`.

    Replication (vma) checking is off: MJX's constraint solver has a `lax.cond` whose branches
    disagree on varying-ness under the check (TypeError "cond branches must have equal output
    types", mujoco 3.x), and the outputs here are replicated by construction (all-gather /
    psum results and values computed only from them and from the replicated input).
    """
    if hasattr(jax, "shard_map"):
        return jax.shard_map(fn, mesh=mesh, in_specs=in_specs, out_specs=out_specs, check_vma=False)
    from jax.experimental.shard_map import shard_map  # pragma: no cover - old jax

    return shard_map(fn, mesh=mesh, in_specs=in_specs, out_specs=out_specs, check_rep=False)


# --------------------------------------------------------------------------------------
# Layout
# --------------------------------------------------------------------------------------


def check_population(population_size: int, num_devices: int) -> int:
    """Pairs per device ``P / (2 n)``; ValueError unless P is a positive multiple of 2 n."""
    if num_devices < 1:
        raise ValueError(f"need at least one device, got {num_devices}")
    if population_size < 2 or population_size % (2 * num_devices):
        raise ValueError(
            f"population_size {population_size} must be a multiple of 2 x the device count "
            f"({num_devices} devices -> a multiple of {2 * num_devices}): every device "
            "evaluates whole antithetic pairs"
        )
    return population_size // (2 * num_devices)


def device_pair_indices(device_index, pairs_per_device: int) -> jax.Array:
    """Global pair indices [K] owned by device ``device_index`` (K = pairs_per_device)."""
    return device_index * pairs_per_device + jnp.arange(pairs_per_device)


def device_member_indices(device_index: int, population_size: int, num_devices: int) -> np.ndarray:
    """Global member indices [2K] that device ``device_index`` evaluates, in its local order.

    The ``+`` members of its pairs (``j``) then the ``-`` members (``H + j``).
    """
    k = check_population(population_size, num_devices)
    pairs = np.arange(device_index * k, (device_index + 1) * k)
    return np.concatenate([pairs, population_size // 2 + pairs])


def make_mesh(devices: Sequence[jax.Device] | None = None) -> Mesh:
    """A 1-D mesh with axis ``'pop'`` over `devices` (default: all, of every process)."""
    devices = list(jax.devices() if devices is None else devices)
    if not devices:
        raise ValueError("make_mesh: no devices given")
    return Mesh(np.asarray(devices, dtype=object), (AXIS,))


def replicate(tree, mesh: Mesh):
    """Place every leaf of `tree` (e.g. a TrainState) replicated on all devices of `mesh`.

    Works with several processes too: each process passes its own (identical) host copy.
    """
    sharding = NamedSharding(mesh, P())
    if mesh.devices.size == len(mesh.local_devices):
        return jax.device_put(tree, sharding)

    def one(x):
        x = np.asarray(jax.device_get(x))
        return jax.make_array_from_callback(x.shape, sharding, lambda idx: x[idx])

    return jax.tree.map(one, tree)


# --------------------------------------------------------------------------------------
# The generation
# --------------------------------------------------------------------------------------


def _gather_global(x: jax.Array, members_per_half: int) -> jax.Array:
    """[2 m, ...] local (own + then own -) -> [n 2 m, ...] in the global ask layout."""
    pos = jax.lax.all_gather(x[:members_per_half], AXIS, tiled=True)
    neg = jax.lax.all_gather(x[members_per_half:], AXIS, tiled=True)
    return jnp.concatenate([pos, neg], axis=0)


def make_sharded_generation_fn(
    env,
    spec: PolicySpec,
    strategy: OpenES,
    cfg,
    devices: Sequence[jax.Device] | None = None,
) -> Callable:
    """generation(train_state) -> (train_state, metrics), the population sharded; jit it once.

    Same semantics, metric names and (up to float rounding, see the module docstring) results
    as :func:`hzd_mjx.es.train.make_generation_fn`. `devices` defaults to ``jax.devices()``.
    Raises ValueError unless ``cfg.population_size`` is a multiple of ``2 * len(devices)``
    (and, with ``cfg.chunk_size``, unless the members per device are a multiple of it).
    The returned function carries the mesh as ``generation.mesh``.
    """
    mesh = make_mesh(devices)
    n = int(mesh.devices.size)
    pop = int(cfg.population_size)
    if pop != strategy.config.population_size:
        raise ValueError(
            f"cfg.population_size {pop} != strategy population {strategy.config.population_size}"
        )
    k = check_population(pop, n)
    episodes = int(cfg.episodes_per_member)
    local_runs = 2 * k * episodes
    chunk = int(cfg.chunk_size)
    if chunk and chunk < local_runs and local_runs % chunk:
        raise ValueError(
            f"chunk_size {chunk} must divide the {local_runs} episodes per device "
            f"(population {pop} x {episodes} episodes / {n} devices)"
        )
    es_cfg = strategy.config
    rollout = make_rollout_fn(
        env, spec, int(cfg.episode_length_ticks), bool(cfg.domain_randomization)
    )
    batched = _batched(rollout, chunk, local_runs)

    def local_generation(ts: TrainState):
        key, k_ask, k_env = jax.random.split(ts.key, 3)
        mean = ts.es_state.mean
        own_pairs = device_pair_indices(jax.lax.axis_index(AXIS), k)
        noise = noise_for_pairs(k_ask, own_pairs, mean.shape[0])  # [K, D]
        delta = es_cfg.sigma * noise
        members = jnp.concatenate([mean + delta, mean - delta], axis=0)  # [2K, D]
        members = jnp.repeat(members, episodes, axis=0)
        keys = member_episode_keys(
            k_env, jnp.concatenate([own_pairs, own_pairs]), episodes, str(cfg.episode_keys)
        )
        out = batched(members, keys)  # dict of [2K E, ...]
        out = jax.tree.map(lambda x: _gather_global(x, k * episodes), out)  # [P E, ...]

        fitness = out["return"].reshape(pop, episodes).mean(axis=1)
        shaped, finite = shape_fitness(fitness, es_cfg.centered_rank)
        own_weights = jax.lax.dynamic_slice_in_dim(pair_weights(shaped), own_pairs[0], k)
        grad = jax.lax.psum(gradient_from_noise(noise, own_weights, es_cfg.sigma, pop), AXIS)
        grad = grad + es_cfg.weight_decay * mean
        es_state, es_metrics = strategy.apply_gradient(ts.es_state, grad, fitness, finite)

        metrics = generation_metrics(es_metrics, out)
        new = ts.replace(es_state=es_state, key=key, generation=ts.generation + 1)
        return new, metrics

    sharded = _shard_map(local_generation, mesh, in_specs=(P(),), out_specs=P())

    def generation(ts: TrainState):
        return sharded(ts)

    generation.mesh = mesh
    generation.num_devices = n
    return generation


# --------------------------------------------------------------------------------------
# Several processes
# --------------------------------------------------------------------------------------


def initialize_distributed(
    coordinator_address: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
) -> bool:
    """`jax.distributed.initialize` from arguments or ``HZD_MJX_*`` env vars; else a no-op.

    Arguments win over ``HZD_MJX_COORDINATOR`` (host:port of process 0),
    ``HZD_MJX_NUM_PROCESSES`` and ``HZD_MJX_PROCESS_ID``. Call it before any other JAX use.
    Returns True if this call (or an earlier one) initialised the distributed runtime,
    False when nothing was given (one process).
    """
    if coordinator_address is None:
        coordinator_address = os.environ.get(ENV_COORDINATOR) or None
    if num_processes is None and os.environ.get(ENV_NUM_PROCESSES):
        num_processes = int(os.environ[ENV_NUM_PROCESSES])
    if process_id is None and os.environ.get(ENV_PROCESS_ID):
        process_id = int(os.environ[ENV_PROCESS_ID])
    if coordinator_address is None and num_processes is None and process_id is None:
        return False
    is_initialized = getattr(jax.distributed, "is_initialized", None)
    if is_initialized is not None and is_initialized():
        return True
    jax.distributed.initialize(
        coordinator_address=coordinator_address,
        num_processes=num_processes,
        process_id=process_id,
    )
    return True


def is_primary_process() -> bool:
    """True on the process that writes checkpoints and logs (``jax.process_index() == 0``)."""
    return jax.process_index() == 0
