"""The device mesh of the ES population, on one host or several.

    mesh = make_mesh(jax.devices())
    ts = replicate(ts, mesh)

:func:`hzd_mjx.es.generation.make_generation_fn` spreads the members over a 1-D device mesh
(axis ``'pop'``, one device is fine). With ``H = P / 2`` antithetic pairs and ``n`` devices,
device ``d`` owns the global pairs ``[d H/n, (d + 1) H/n)`` and evaluates both members of each
(the ``+`` and the ``-`` one), so ``P`` must be a multiple of ``2 n`` (:func:`check_population`).
The state is replicated (:func:`replicate`); only per-member episode summaries are
all-gathered and the partial gradients ``psum``med, so the ES state stays replicated.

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

AXIS = "pop"

ENV_COORDINATOR = "HZD_MJX_COORDINATOR"
ENV_NUM_PROCESSES = "HZD_MJX_NUM_PROCESSES"
ENV_PROCESS_ID = "HZD_MJX_PROCESS_ID"


# --------------------------------------------------------------------------------------
# shard_map across JAX versions
# --------------------------------------------------------------------------------------


def shard_map(fn: Callable, mesh: Mesh, in_specs, out_specs) -> Callable:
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


def replicated(mesh: Mesh) -> NamedSharding:
    """The sharding of a leaf held whole on every device of `mesh` (`replicate`'s)."""
    return NamedSharding(mesh, P())


def is_local(mesh: Mesh) -> bool:
    """Whether every device of `mesh` belongs to this process."""
    return mesh.devices.size == len(mesh.local_devices)


def replicate(tree, mesh: Mesh):
    """Place every leaf of `tree` (e.g. a TrainState) replicated on all devices of `mesh`.

    Works with several processes too: each process passes its own (identical) host copy.
    """
    sharding = replicated(mesh)
    if is_local(mesh):
        return jax.device_put(tree, sharding)

    def one(x):
        x = np.asarray(jax.device_get(x))
        return jax.make_array_from_callback(x.shape, sharding, lambda idx: x[idx])

    return jax.tree.map(one, tree)


def host_copy(tree):
    """Host (numpy) copy of a pytree; a replicated multi-host array gives its local replica."""
    return jax.tree.map(lambda x: np.asarray(x.addressable_data(0)), tree)


def gather_members(x: jax.Array, members_per_half: int, axis_name: str = AXIS) -> jax.Array:
    """[2 m, ...] local rows (own ``+`` then own ``-`` members) -> [n 2 m, ...] over the
    mesh axis, in the global ask layout (every ``+`` member, then every ``-`` one)."""
    pos = jax.lax.all_gather(x[:members_per_half], axis_name, tiled=True)
    neg = jax.lax.all_gather(x[members_per_half:], axis_name, tiled=True)
    return jnp.concatenate([pos, neg], axis=0)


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
