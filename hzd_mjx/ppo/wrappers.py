"""Brax training wrappers whose auto-reset starts a genuinely new episode.

Brax's `AutoResetWrapper` puts a finished episode back to the *first* reset's physics
state and observation but keeps the finished episode's ``info``. Our tasks keep their
controller memory, command, clock and schedules in ``info`` (`CassieWalk`, `CassieJoystick`),
so after Brax's reset an episode would start from home with the fallen episode's step
clock, held gait and command, and every episode of an env would replay one initial
command. `FreshResetWrapper` instead replaces a finished env's whole state (physics, obs,
``info``) by a fresh `reset` under a new key: a new command, push and clock. It costs one
reset (an `mjx.forward`) per env and step, computed for all envs and selected where done
(about a tenth of a 10-substep control tick).

The episode bookkeeping of `EpisodeWrapper` (``steps``, ``truncation``, ``episode_done``,
``episode_metrics``) is kept from the stepped state, so Brax's PPO logs episodes as
before.
"""

from collections.abc import Callable

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State, Wrapper
from brax.envs.wrappers import training as brax_training

#: ``info`` keys owned by the wrappers, carried over a reset rather than renewed.
EPISODE_KEYS = ("steps", "truncation", "episode_done", "episode_metrics", "reset_rng")


class FreshResetWrapper(Wrapper):
    """Auto-reset of a batched env (on top of Brax's Vmap/Episode wrappers) by a new
    ``reset`` of every env whose episode ended."""

    def reset(self, rng: jax.Array) -> State:
        state = self.env.reset(rng)
        # One key per env, split at every step (rng: [B, 2] keys from the vmap wrapper).
        state.info["reset_rng"] = jax.vmap(lambda k: jax.random.fold_in(k, 1))(rng)
        return state

    def step(self, state: State, action: jax.Array) -> State:
        if "steps" in state.info:
            steps = jnp.where(state.done, jnp.zeros_like(state.info["steps"]), state.info["steps"])
            state.info.update(steps=steps)
        state = state.replace(done=jnp.zeros_like(state.done))
        state = self.env.step(state, action)
        keys = jax.vmap(jax.random.split)(state.info["reset_rng"])
        fresh = self.env.reset(keys[:, 0])
        done = state.done

        def where_done(new, old):
            d = jnp.reshape(done, done.shape + (1,) * (new.ndim - done.ndim))
            return jnp.where(d, new, old)

        info = {k: v for k, v in state.info.items() if k not in EPISODE_KEYS}
        fresh_info = {k: v for k, v in fresh.info.items() if k in info}
        info = jax.tree.map(where_done, fresh_info, info)
        info.update({k: state.info[k] for k in EPISODE_KEYS if k in state.info})
        info["reset_rng"] = keys[:, 1]
        return state.replace(
            pipeline_state=jax.tree.map(where_done, fresh.pipeline_state, state.pipeline_state),
            obs=jax.tree.map(where_done, fresh.obs, state.obs),
            info=info,
        )


def wrap_for_training(
    env: Env,
    episode_length: int = 1000,
    action_repeat: int = 1,
    randomization_fn: Callable | None = None,
) -> Wrapper:
    """Brax's `envs.training.wrap` with `FreshResetWrapper` for its auto-reset; pass it to
    `ppo.train(wrap_env_fn=...)`."""
    if randomization_fn is None:
        env = brax_training.VmapWrapper(env)
    else:
        env = brax_training.DomainRandomizationVmapWrapper(env, randomization_fn)
    env = brax_training.EpisodeWrapper(env, episode_length, action_repeat)
    return FreshResetWrapper(env)
