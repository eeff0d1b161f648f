"""The walking reward: r = Σ_k w_k r_k over the 8 terms of `REWARD_TERMS`, each r_k in [0, 1].

Every term is a Gaussian kernel exp(-(x / σ)²) of one error, so a perfect tick earns
Σ_k w_k (1.0 with the default weights). The weights and kernel widths are the ``env.reward``
section (:func:`default_config`); weights are keyed by term name.
"""

import jax
import jax.numpy as jnp
import ml_collections

#: The reward terms, in the order of :func:`reward_terms`.
REWARD_TERMS = (
    "vx",
    "vy",
    "height",
    "torque",
    "com",
    "orientation",
    "angvel",
    "foot_distance",
)


def default_config() -> ml_collections.ConfigDict:
    """The ``env.reward`` section: a weight per term, then the kernel widths."""
    cfg = ml_collections.ConfigDict()
    cfg.weights = ml_collections.ConfigDict(
        dict(
            vx=0.30,
            vy=0.30,
            height=0.10,
            torque=0.05,
            com=0.10,
            orientation=0.15,
            angvel=0.05,
            foot_distance=0.10,
        )
    )
    cfg.velocity_sigma_mps = 0.25
    cfg.target_height_m = 0.95
    cfg.height_sigma_m = 0.08
    cfg.torque_sigma = 0.1
    cfg.com_sigma_m = 0.15
    cfg.tilt_sigma_rad = 0.15
    cfg.yaw_sigma_rad = 0.4
    cfg.angvel_sigma_rps = 1.5
    cfg.foot_distance_range_m = (0.15, 0.45)
    cfg.foot_distance_sigma_m = 0.05
    return cfg


def validate_config(cfg: ml_collections.ConfigDict) -> None:
    """Raise ValueError naming the first bad ``env.reward`` setting."""
    unknown = set(cfg.weights.keys()) - set(REWARD_TERMS)
    if unknown:
        raise ValueError(f"unknown reward terms {sorted(unknown)}; valid: {list(REWARD_TERMS)}")
    lo, hi = (float(v) for v in cfg.foot_distance_range_m)
    if not lo <= hi:
        raise ValueError(
            "reward.foot_distance_range_m must be (low, high) with low <= high, "
            f"got {tuple(cfg.foot_distance_range_m)}"
        )


def weights(cfg: ml_collections.ConfigDict) -> jax.Array:
    """The weights [8] in `REWARD_TERMS` order."""
    return jnp.array([cfg.weights[k] for k in REWARD_TERMS], jnp.float32)


def reward_terms(
    cfg: ml_collections.ConfigDict,
    *,
    velocity_error: jax.Array,
    pelvis_height: jax.Array,
    rpy: jax.Array,
    rpy_rate: jax.Array,
    torque_sq_mean: jax.Array,
    feet_xy: jax.Array,
    com_xy: jax.Array,
) -> jax.Array:
    """The 8 terms [8], each in [0, 1] (NaN -> 0), order `REWARD_TERMS`.

    Args:
      cfg: the ``env.reward`` section.
      velocity_error: [2] filtered velocity - command, heading frame (m/s).
      pelvis_height: [] pelvis z (m).
      rpy, rpy_rate: [3] pelvis roll, pitch, yaw (rad) and their rates (rad/s).
      torque_sq_mean: [] mean over the tick of mean((τ / τ_max)²) (dimensionless).
      feet_xy: [2, 2] left, right foot site positions in the world (m).
      com_xy: [2] whole-body centre of mass in the world (m).
    """
    yaw = rpy[2]
    rot = jnp.array([[jnp.cos(yaw), jnp.sin(yaw)], [-jnp.sin(yaw), jnp.cos(yaw)]])
    com_offset = rot @ (com_xy - jnp.mean(feet_xy, axis=0))
    feet_lateral = (rot @ (feet_xy[0] - feet_xy[1]))[1]
    lo, hi = cfg.foot_distance_range_m
    fd_violation = jnp.maximum(0.0, lo - feet_lateral) + jnp.maximum(0.0, feet_lateral - hi)
    tilt_sq = rpy[0] ** 2 + rpy[1] ** 2
    terms = jnp.stack(
        [
            jnp.exp(-((velocity_error[0] / cfg.velocity_sigma_mps) ** 2)),
            jnp.exp(-((velocity_error[1] / cfg.velocity_sigma_mps) ** 2)),
            jnp.exp(-(((pelvis_height - cfg.target_height_m) / cfg.height_sigma_m) ** 2)),
            jnp.exp(-torque_sq_mean / cfg.torque_sigma),
            jnp.exp(-jnp.sum((com_offset / cfg.com_sigma_m) ** 2)),
            jnp.exp(-tilt_sq / cfg.tilt_sigma_rad**2 - (yaw / cfg.yaw_sigma_rad) ** 2),
            jnp.exp(-jnp.sum(rpy_rate**2) / cfg.angvel_sigma_rps**2),
            jnp.exp(-((fd_violation / cfg.foot_distance_sigma_m) ** 2)),
        ]
    )
    return jnp.nan_to_num(terms, nan=0.0)
