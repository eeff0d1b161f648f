"""One policy episode in any Brax `Env`, summarised per episode (jittable, vmappable).

    rollout = make_rollout_fn(env, spec.apply, episode_length=100)
    summary = jax.vmap(rollout)(flat_params [M, D], keys [M, 2])

The episode is a `lax.scan` over `episode_length` env steps (control ticks) with
done-masking: the env keeps stepping after `state.done`, but a fallen episode stops
collecting reward and metrics (so every episode has the same, static length and a batch
of them vectorises). The policy's output is the action, unchanged.

The summary holds per-episode sums, not trajectories (a generation of 16k members
gathers a few floats each): the return, the ticks alive, whether it fell, and for every
key of `state.metrics` its alive-masked sum, its value at the last tick, its mean over all
ticks (alive or not) and, optionally, its alive-masked sum over a late window of ticks
(e.g. the steady-state part of a tracking episode).

On CPU a vmapped MJX step at batch >= 64 deadlocks on a 2-core machine (jax 0.10.2): the
Newton solver's batched Cholesky is a LAPACK custom call (`lapack_spotrf_ffi`) whose
`ParallelBatchMap` splits the batch into tasks on XLA's intra-op thread pool and blocks on
a counter; when the thunk executor runs two such calls at once, both pool threads block
inside them and the tasks they wait for never run (seen in gdb: both `tf_XLAEigen` threads
in `BlockingCounter::Wait`, the main thread in `BlockUntilReady`). Batches of 48 and less
are not split and run. :func:`chunked_vmap` therefore evaluates a batch as a `lax.map`
over chunks of that many episodes (the CLI picks 32 on CPU; 0 = one vmap, the GPU default).
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State, Wrapper
from flax import struct

from hzd_mjx.scan_carry import batched_like

Metrics = dict[str, jax.Array]


@struct.dataclass
class EpisodeSummary:
    """What one episode leaves behind (scalars, or [...] under vmap).

    Attributes:
      episode_return: sum of `state.reward` over the ticks alive.
      length: ticks alive (float), `episode_length` if it never fell.
      fell: True if `state.done` was set at some tick.
      sums: {metric: alive-masked sum over the ticks}.
      last: {metric: value after the last tick}.
      tick_means: {metric: mean over all `episode_length` ticks, alive or not}.
      window: {metric: alive-masked sum over the ticks that end at or after
        `window_from_tick`}; empty without a window.
    """

    episode_return: jax.Array
    length: jax.Array
    fell: jax.Array
    sums: Metrics
    last: Metrics
    tick_means: Metrics
    window: Metrics


@struct.dataclass
class RolloutCarry:
    """The `lax.scan` carry of :func:`make_rollout_fn` (one episode)."""

    state: State
    alive: jax.Array  # bool: no `done` yet
    episode_return: jax.Array
    length: jax.Array
    sums: Metrics
    tick_sums: Metrics
    window: Metrics


def with_sys(env: Env, sys) -> Env:
    """A shallow copy of `env` (through its Brax wrappers) that steps `sys` instead.

    The Brax convention (`DomainRandomizationVmapWrapper`) sets ``env.unwrapped.sys`` on
    the shared env inside the traced function, which leaves a tracer behind on it; a copy
    leaves the caller's env untouched.
    """
    new = copy.copy(env)
    if isinstance(env, Wrapper):
        new.env = with_sys(env.env, sys)
    else:
        new.sys = sys
    return new


def default_reset(env: Env, key: jax.Array) -> State:
    return env.reset(key)


def make_rollout_fn(
    env: Env,
    policy: Callable[[jax.Array, jax.Array], jax.Array],
    episode_length: int,
    *,
    randomization_fn: Callable | None = None,
    reset_fn: Callable[..., State] = default_reset,
    window_from_tick: int | None = None,
) -> Callable[..., EpisodeSummary]:
    """rollout(flat_params [D], key, *reset_args) -> EpisodeSummary of one episode.

    Args:
      env: a Brax `Env` (`reset`, `step`, `sys`).
      policy: policy(flat_params [D], obs [O]) -> action [A], passed to `env.step` as is.
      episode_length: env steps per episode (static).
      randomization_fn: fn(sys, key) -> sys, one random model; the episode steps the model
        drawn from ``fold_in(key, 1)``, so episodes that share a key (common random
        numbers) also share the model. None: ``env.sys``.
      reset_fn: reset_fn(env, key, *reset_args) -> State, called on the env that steps
        the episode's model (e.g. ``lambda env, key, cmd: env.reset_with_command(key,
        cmd)``); default ``env.reset(key)``.
      window_from_tick: if given, `EpisodeSummary.window` sums the metrics of the ticks
        t (0-based) with ``t + 1 >= window_from_tick``.
    """
    windowed = window_from_tick is not None

    def tick(carry: RolloutCarry, t: jax.Array, episode_env: Env, flat_params):
        state = episode_env.step(carry.state, policy(flat_params, carry.state.obs))
        alive = carry.alive

        def masked_add(acc, mask):
            return {k: acc[k] + jnp.where(mask, state.metrics[k], 0.0) for k in acc}

        in_window = alive & (t + 1 >= window_from_tick) if windowed else alive
        carry = carry.replace(
            state=state,
            alive=alive & (state.done < 0.5),
            episode_return=carry.episode_return + jnp.where(alive, state.reward, 0.0),
            length=carry.length + alive.astype(jnp.float32),
            sums=masked_add(carry.sums, alive),
            tick_sums={k: v + state.metrics[k] for k, v in carry.tick_sums.items()},
            window=masked_add(carry.window, in_window) if windowed else carry.window,
        )
        return carry, None

    def rollout(flat_params, key, *reset_args) -> EpisodeSummary:
        episode_env = env
        if randomization_fn is not None:
            episode_env = with_sys(env, randomization_fn(env.sys, jax.random.fold_in(key, 1)))
        state = reset_fn(episode_env, key, *reset_args)
        zeros = {k: jnp.zeros_like(v, jnp.float32) for k, v in state.metrics.items()}
        init = RolloutCarry(
            state=state,
            alive=jnp.ones((), bool),
            episode_return=jnp.zeros(()),
            length=jnp.zeros(()),
            sums=zeros,
            tick_sums=zeros,
            window=zeros if windowed else {},
        )
        init = batched_like(init, flat_params, jax.random.key_data(key))
        final, _ = jax.lax.scan(
            lambda c, t: tick(c, t, episode_env, flat_params), init, jnp.arange(episode_length)
        )
        return EpisodeSummary(
            episode_return=final.episode_return,
            length=final.length,
            fell=~final.alive,
            sums=final.sums,
            last=dict(final.state.metrics),
            tick_means={k: v / episode_length for k, v in final.tick_sums.items()},
            window=final.window,
        )

    return rollout


#: Episodes per chunk of a vmapped MJX batch on CPU (see the module docstring).
CPU_CHUNK = 32


def cpu_chunk_size(batch: int) -> int:
    """Episodes per chunk for a batch of `batch` episodes on this backend: `CPU_CHUNK` on
    CPU when the batch is larger, else 0 (one vmap)."""
    return CPU_CHUNK if jax.default_backend() == "cpu" and batch > CPU_CHUNK else 0


def chunked_vmap(fn: Callable, chunk_size: int, num: int) -> Callable:
    """`jax.vmap(fn)` over a leading axis of size `num`; with `chunk_size` (0 < chunk_size <
    num) a `lax.map` over chunks of that many (see the module docstring: CPU)."""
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
