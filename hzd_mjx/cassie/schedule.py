"""Command schedules with abrupt changes: Poisson switches and ramps (``env.command``).

Beside the fixed ``resample_times_s``, a new command may be drawn at any tick, each tick
with probability ``1 - exp(-switch_rate_hz * dt)`` (a Poisson process of that rate, so a
switch lands at any moment of the gait), and the applied command may ramp linearly to
each new one over ``ramp_s`` seconds (0: a step change, as a joystick flicked end to end).
Both are 0 by default; then `enabled` is False and the env keeps today's code path, so its
draws and numbers are unchanged. Pure functions of keys and a small dict of arrays.
"""

import jax
import jax.numpy as jnp
import ml_collections

#: Tag folded into the episode key for the switch draws (apart from the command draws).
_SWITCH_TAG = 0x5C4ED


def enabled(cfg: ml_collections.ConfigDict) -> bool:
    """Whether ``env.command`` asks for Poisson switches or ramps (static, host side)."""
    return float(cfg.switch_rate_hz) > 0.0 or float(cfg.ramp_s) > 0.0


def schedule_init(command: jax.Array) -> dict:
    """The schedule state held in ``state.info``: the command [2] (m/s) ramped from, the
    one ramped to, and the episode time (s) of the last switch."""
    cmd = jnp.asarray(command, jnp.float32)
    return {
        "command_from": cmd,
        "command_target": cmd,
        "command_switch_s": jnp.zeros((), jnp.float32),
    }


def switch_now(rng: jax.Array, tick: jax.Array, rate_hz: float, dt_s: float) -> jax.Array:
    """Whether a Poisson switch of rate ``rate_hz`` falls in tick ``tick`` (int32 []) of
    length ``dt_s`` (s); a bool []. ``rng`` is the episode key."""
    if rate_hz <= 0.0:
        return jnp.zeros((), bool)
    key = jax.random.fold_in(jax.random.fold_in(rng, _SWITCH_TAG), tick)
    return jax.random.uniform(key) < -jnp.expm1(-rate_hz * dt_s)


def schedule_step(
    sched: dict, current: jax.Array, fresh: jax.Array, switch: jax.Array, t0_s, t1_s, ramp_s: float
) -> tuple[jax.Array, dict]:
    """(command [2] (m/s) applied during the tick [t0_s, t1_s] (s), new schedule state).

    On ``switch`` (bool []) the target becomes ``fresh`` [2] and the ramp restarts at
    ``t0_s`` from the ``current`` command [2] (a switch during a ramp starts from where it
    was); the command moves linearly to the target over ``ramp_s`` (s), or at once when 0.
    """
    sched = {
        "command_from": jnp.where(switch, current, sched["command_from"]),
        "command_target": jnp.where(switch, fresh, sched["command_target"]),
        "command_switch_s": jnp.where(switch, t0_s, sched["command_switch_s"]),
    }
    if ramp_s <= 0.0:
        return sched["command_target"], sched
    frac = jnp.clip((t1_s - sched["command_switch_s"]) / ramp_s, 0.0, 1.0)
    cmd = sched["command_from"] + frac * (sched["command_target"] - sched["command_from"])
    return cmd, sched
