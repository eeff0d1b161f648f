"""When an episode ends: the fall test shared by training and evaluation (the ``env.termination``
section)."""

import jax
import jax.numpy as jnp
import ml_collections


def default_config() -> ml_collections.ConfigDict:
    """The ``env.termination`` section: pelvis height window (m) and largest tilt (rad)."""
    cfg = ml_collections.ConfigDict()
    cfg.min_height_m = 0.6
    cfg.max_height_m = 1.4
    cfg.max_tilt_rad = 0.7
    return cfg


def fell(qpos: jax.Array, rpy: jax.Array, cfg: ml_collections.ConfigDict) -> jax.Array:
    """[] bool: the pelvis height ``qpos[2]`` is outside ``[min_height_m, max_height_m]`` or
    |roll| or |pitch| of ``rpy`` [3] (rad) is above ``max_tilt_rad``. Pure jnp (MJX data,
    C MuJoCo data or recorded arrays)."""
    z = qpos[2]
    tilt = jnp.maximum(jnp.abs(rpy[0]), jnp.abs(rpy[1]))
    return (z < cfg.min_height_m) | (z > cfg.max_height_m) | (tilt > cfg.max_tilt_rad)
