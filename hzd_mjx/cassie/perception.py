"""What the controller and the policy perceive: the state delayed and noisy
(the ``env.observation`` section).

A real robot's state estimator hands over its estimate some milliseconds late and not
exactly. Per episode a delay is drawn uniformly in ``delay_range_s`` (s) and quantised to
whole physics timesteps; every substep the true `HZDObservation` enters a delay line
(`hzd_mjx.cassie.delay`) and the one that many substeps old is read back, then Gaussian
noise of ``noise_std.<field>`` (the field's own unit: rad, rad/s, m/s, m) is added to each
field. The command is what the user sends, so it is neither delayed nor noisy. Both
controller and policy see the perceived observation; rewards and termination the truth.
All zero by default: `enabled` is False and the env keeps today's code path.
"""

import math

import jax
import jax.numpy as jnp
import ml_collections

from hzd_mjx.cassie import delay
from hzd_mjx.hzd.controller import HZDObservation

#: The noisy fields of `HZDObservation` (all but the command).
NOISY_FIELDS = ("joint_pos", "joint_vel", "rpy", "rpy_rate", "velocity", "foot_height")
#: Tags folded into the episode key (apart from the command and push draws).
_DELAY_TAG, _NOISE_TAG = 0xDE1A, 0x2015E


def default_config() -> ml_collections.ConfigDict:
    """The ``env.observation`` section: delay range (s) and per-field noise std."""
    cfg = ml_collections.ConfigDict()
    cfg.delay_range_s = (0.0, 0.0)
    cfg.noise_std = ml_collections.ConfigDict({name: 0.0 for name in NOISY_FIELDS})
    return cfg


def validate_config(cfg: ml_collections.ConfigDict) -> None:
    """Raise ValueError naming the first bad ``env.observation`` setting."""
    lo, hi = (float(v) for v in cfg.delay_range_s)
    if not 0.0 <= lo <= hi:
        raise ValueError(
            f"observation.delay_range_s must satisfy 0 <= low <= high (s), got {(lo, hi)}"
        )
    for name in NOISY_FIELDS:
        if not float(cfg.noise_std[name]) >= 0.0:
            raise ValueError(
                f"observation.noise_std.{name} must be >= 0, got {cfg.noise_std[name]}"
            )


def delayed(cfg: ml_collections.ConfigDict) -> bool:
    return float(cfg.delay_range_s[1]) > 0.0


def noisy(cfg: ml_collections.ConfigDict) -> bool:
    return any(float(cfg.noise_std[name]) > 0.0 for name in NOISY_FIELDS)


def enabled(cfg: ml_collections.ConfigDict) -> bool:
    """Whether the perceived observation differs from the truth (static, host side)."""
    return delayed(cfg) or noisy(cfg)


def max_delay_steps(cfg: ml_collections.ConfigDict, dt_s: float) -> int:
    """The longest delay of the range in physics steps of ``dt_s`` (s): the line's size."""
    return int(math.floor(float(cfg.delay_range_s[1]) / dt_s + 0.5))


def sample_delay_steps(rng: jax.Array, cfg: ml_collections.ConfigDict, dt_s: float):
    """One episode's delay, int32 [] physics steps: U(delay_range_s) rounded to steps."""
    lo, hi = (float(v) for v in cfg.delay_range_s)
    key = jax.random.fold_in(rng, _DELAY_TAG)
    seconds = jax.random.uniform(key, (), minval=lo, maxval=hi)
    return jnp.round(seconds / dt_s).astype(jnp.int32)


def perception_init(hobs: HZDObservation, cfg, dt_s: float) -> delay.DelayLine | None:
    """The delay line of an episode starting in ``hobs`` (None when there is no delay)."""
    return delay.delay_init(hobs, max_delay_steps(cfg, dt_s)) if delayed(cfg) else None


def perceive(
    rng: jax.Array,
    substep: jax.Array,
    line: delay.DelayLine | None,
    delay_steps: jax.Array,
    hobs: HZDObservation,
    cfg: ml_collections.ConfigDict,
) -> tuple[HZDObservation, delay.DelayLine | None]:
    """(what is perceived at physics step ``substep`` (int32 []) of the episode of key
    ``rng``, the line with the truth ``hobs`` pushed). ``delay_steps`` int32 []."""
    seen = hobs
    if line is not None:
        line = delay.delay_push(line, hobs)
        seen = delay.delay_read(line, delay_steps).replace(command=hobs.command)
    if noisy(cfg):
        keys = jax.random.split(
            jax.random.fold_in(jax.random.fold_in(rng, _NOISE_TAG), substep), len(NOISY_FIELDS)
        )
        seen = seen.replace(
            **{
                name: getattr(seen, name)
                + float(cfg.noise_std[name]) * jax.random.normal(k, getattr(seen, name).shape)
                for name, k in zip(NOISY_FIELDS, keys, strict=True)
            }
        )
    return seen, line
