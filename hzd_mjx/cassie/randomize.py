"""Domain randomisation of the MJX Cassie model, returning ``(model, in_axes)``.

    model_batch, in_axes = randomize_model(mjx_model, jax.random.split(key, batch))
    jax.vmap(env.step_with_model, in_axes=(in_axes, 0, 0))(model_batch, states, actions)

Ranges (defaults after osudrl apex and MuJoCo Playground, see HZD_NOTES): foot friction
U(0.5, 1.2); every link mass ×U(0.9, 1.1); joint damping ×U(0.8, 1.2); shin and heel
spring stiffness ×U(0.9, 1.1). Inertias scale with their link's mass.
"""

import jax
import ml_collections
import numpy as np
from mujoco import mjx

from hzd_mjx.cassie import constants as c


def default_config() -> ml_collections.ConfigDict:
    cfg = ml_collections.ConfigDict()
    cfg.friction_range = (0.5, 1.2)
    cfg.mass_scale_range = (0.9, 1.1)
    cfg.damping_scale_range = (0.8, 1.2)
    cfg.spring_scale_range = (0.9, 1.1)
    cfg.lock()
    return cfg


RANDOMIZED_FIELDS = ("geom_friction", "body_mass", "body_inertia", "dof_damping", "jnt_stiffness")


def _check(cfg) -> None:
    for name in ("friction_range", "mass_scale_range", "damping_scale_range", "spring_scale_range"):
        lo, hi = getattr(cfg, name)
        if not 0 <= lo <= hi:
            raise ValueError(f"{name} must satisfy 0 <= low <= high, got {(lo, hi)}")


def randomized_fields(
    model: mjx.Model,
    key: jax.Array,
    config: ml_collections.ConfigDict | None = None,
    foot_geom_ids: np.ndarray | None = None,
) -> dict:
    """One random draw of the randomised model fields, {name: array} (`RANDOMIZED_FIELDS`);
    apply with ``model.tree_replace(fields)``. Pure and jittable in ``key``."""
    cfg = default_config() if config is None else config
    _check(cfg)
    if foot_geom_ids is None:
        foot_geom_ids = np.arange(model.ngeom)[np.asarray(model.geom_contype) > 0]
    # jnt_stiffness is per joint: find the spring joints by their qpos addresses.
    jnt_qposadr = np.asarray(model.jnt_qposadr)
    spring_joints = np.array([int(np.where(jnt_qposadr == a)[0][0]) for a in c.SPRING_QPOS_IDX])
    k_f, k_m, k_d, k_s = jax.random.split(key, 4)
    friction = model.geom_friction.at[foot_geom_ids, 0].set(
        jax.random.uniform(k_f, (), minval=cfg.friction_range[0], maxval=cfg.friction_range[1])
    )
    mass_scale = jax.random.uniform(
        k_m, model.body_mass.shape, minval=cfg.mass_scale_range[0], maxval=cfg.mass_scale_range[1]
    )
    damping = model.dof_damping * jax.random.uniform(
        k_d,
        model.dof_damping.shape,
        minval=cfg.damping_scale_range[0],
        maxval=cfg.damping_scale_range[1],
    )
    scale = jax.random.uniform(
        k_s,
        (len(spring_joints),),
        minval=cfg.spring_scale_range[0],
        maxval=cfg.spring_scale_range[1],
    )
    return {
        "geom_friction": friction,
        "body_mass": model.body_mass * mass_scale,
        "body_inertia": model.body_inertia * mass_scale[:, None],  # same density change
        "dof_damping": damping,
        "jnt_stiffness": model.jnt_stiffness.at[spring_joints].multiply(scale),
    }


def randomize_model(
    model: mjx.Model,
    rng: jax.Array,
    config: ml_collections.ConfigDict | None = None,
    foot_geom_ids: np.ndarray | None = None,
) -> tuple[mjx.Model, mjx.Model]:
    """Randomise ``model`` once per key of ``rng`` [B, 2].

    Returns the batched model (randomised leaves get a leading axis B) and a pytree of
    the same structure whose leaves are 0 for batched leaves and None otherwise.
    """
    fields = jax.vmap(lambda k: randomized_fields(model, k, config, foot_geom_ids))(rng)
    batched = model.tree_replace(fields)
    in_axes = jax.tree.map(lambda _: None, model)
    in_axes = in_axes.tree_replace({name: 0 for name in RANDOMIZED_FIELDS})
    return batched, in_axes
