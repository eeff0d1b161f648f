"""The HZD task as a semi-Markov decision process: one env step is one walking step.

`CassieWalk` uses its action once per walking step (the latch takes it at the first tick
after a stance switch and ignores the others), so a learner that samples, scores and adds
entropy on every tick learns mostly from actions that did nothing. `SemiMDPWrapper` makes
one `step` one decision: it steps the per-tick env with the action until the next decision
point (the latch armed again by a stance switch), the end of the episode (a fall) or the
episode's tick limit, and returns

* ``reward`` R = Σ_{j<k} γ^j r_j, the k ticks' rewards discounted per tick (γ =
  ``discount_per_tick``), so that with the outer discount γ^k (``info["discount"]``) the
  semi-MDP return Σ_n γ^{K_n} R_n (K_n: ticks before decision n) equals the per-tick
  discounted return Σ_t γ^t r_t exactly;
* ``info["ticks"]`` = k [] int32 (≥ 1) and ``info["discount"]`` = γ^k [] float32, which the
  training stack turns into the transition's discount (`wrappers.SemiMDPDiscountWrapper`);
* ``info["episode_ticks"]`` [] int32, the ticks since reset, which the episode wrapper
  counts against the episode length (`wrappers.TickEpisodeWrapper`);
* the obs, done and metrics of the last tick, and ``metrics["tick_reward_sum"]`` = Σ_{j<k}
  r_j (undiscounted: summed over an episode by Brax's episode wrapper, the per-tick return).

A step that ends in a fall ends there (its k counts the ticks up to the fall). The loop is a
`lax.while_loop`: under `vmap` every env runs as many ticks as the slowest of the batch,
the finished ones selected unchanged, so the wall cost of a decision is the longest step
of the batch (about ``controller.step_duration_s / control_dt_s`` + 1 ticks).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from brax.envs.base import Env, State, Wrapper

from hzd_mjx.scan_carry import batched_like


def decision_pending(state: State) -> jax.Array:
    """[] bool: the next tick of `CassieWalk` takes a fresh action (its latch is armed)."""
    return state.info["latch"].pending


class SemiMDPWrapper(Wrapper):
    """One `step` per walking step of an unbatched `CassieWalk` (see the module docstring).

    Args:
      env: the per-tick env (``info["latch"]`` as `CassieWalk` keeps it).
      discount_per_tick: γ in (0, 1].
      episode_ticks: the episode's tick limit (a step stops there).
      max_ticks_per_step: a step stops after this many ticks even without a switch (a
        guard; the HZD step clock switches at its timeout, so it is never reached by
        `CassieWalk`). Default: 2 × ``controller.step_duration_s / control_dt_s``.
    """

    def __init__(
        self,
        env: Env,
        discount_per_tick: float,
        episode_ticks: int,
        max_ticks_per_step: int | None = None,
    ):
        super().__init__(env)
        if not 0.0 < float(discount_per_tick) <= 1.0:
            raise ValueError(f"discount_per_tick must be in (0, 1], got {discount_per_tick}")
        if int(episode_ticks) < 1:
            raise ValueError(f"episode_ticks must be >= 1, got {episode_ticks}")
        self.gamma = float(discount_per_tick)
        self.episode_ticks = int(episode_ticks)
        if max_ticks_per_step is None:
            period = float(env.config.controller.step_duration_s)
            max_ticks_per_step = 2 * math.ceil(period / float(env.dt))
        self.max_ticks_per_step = int(max_ticks_per_step)

    def reset(self, rng: jax.Array) -> State:
        return self.with_semi_info(self.env.reset(rng))

    def reset_from_home(self, data, rng: jax.Array) -> State:
        """`reset` from the env's kept home state (`CassieTask.reset_from_home`)."""
        return self.with_semi_info(self.env.reset_from_home(data, rng))

    @staticmethod
    def with_semi_info(state: State) -> State:
        """A freshly reset per-tick state with the semi-MDP's ``info`` entries at reset."""
        info = dict(state.info)
        info["ticks"] = jnp.zeros((), jnp.int32)
        info["episode_ticks"] = jnp.zeros((), jnp.int32)
        info["discount"] = jnp.ones((), jnp.float32)
        metrics = dict(state.metrics, tick_reward_sum=jnp.zeros((), jnp.float32))
        return state.replace(info=info, metrics=metrics)

    def step(self, state: State, action: jax.Array) -> State:
        gamma = jnp.float32(self.gamma)
        start = state.info["episode_ticks"]

        def more(carry):
            s, _, _, k = carry
            over = (s.done > 0) | decision_pending(s) | (start + k >= self.episode_ticks)
            return (k == 0) | ~(over | (k >= self.max_ticks_per_step))

        def tick(carry):
            s, ret, total, k = carry
            s = self.env.step(s, action)
            ret = ret + gamma ** k.astype(jnp.float32) * s.reward
            return s, ret, total + s.reward, k + 1

        zero = jnp.zeros((), jnp.float32)
        init = batched_like((state, zero, zero, jnp.zeros((), jnp.int32)), action, state.obs)
        out, ret, total, k = jax.lax.while_loop(more, tick, init)
        info = dict(out.info)
        info["ticks"] = k
        info["episode_ticks"] = start + k
        info["discount"] = gamma ** k.astype(jnp.float32)
        metrics = dict(out.metrics, tick_reward_sum=total)
        return out.replace(reward=ret, info=info, metrics=metrics)
