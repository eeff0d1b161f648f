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
    cfg = default_config() if config is None else config
    for name in ("friction_range", "mass_scale_range", "damping_scale_range", "spring_scale_range"):
        lo, hi = getattr(cfg, name)
        if not 0 <= lo <= hi:
            raise ValueError(f"{name} must satisfy 0 <= low <= high, got {(lo, hi)}")
    if foot_geom_ids is None:
        foot_geom_ids = np.arange(model.ngeom)[np.asarray(model.geom_contype) > 0]
    # jnt_stiffness is per joint: find the spring joints by their qpos addresses.
    jnt_qposadr = np.asarray(model.jnt_qposadr)
    spring_joints = np.array([int(np.where(jnt_qposadr == a)[0][0]) for a in c.SPRING_QPOS_IDX])

    def one(key):
        k_f, k_m, k_d, k_s = jax.random.split(key, 4)
        friction = model.geom_friction.at[foot_geom_ids, 0].set(
            jax.random.uniform(k_f, (), minval=cfg.friction_range[0], maxval=cfg.friction_range[1])
        )
        mass_scale = jax.random.uniform(
            k_m,
            model.body_mass.shape,
            minval=cfg.mass_scale_range[0],
            maxval=cfg.mass_scale_range[1],
        )
        mass = model.body_mass * mass_scale
        inertia = model.body_inertia * mass_scale[:, None]  # same density change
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
        stiffness = model.jnt_stiffness.at[spring_joints].multiply(scale)
        return friction, mass, inertia, damping, stiffness

    friction, mass, inertia, damping, stiffness = jax.vmap(one)(rng)
    batched = model.tree_replace(
        {
            "geom_friction": friction,
            "body_mass": mass,
            "body_inertia": inertia,
            "dof_damping": damping,
            "jnt_stiffness": stiffness,
        }
    )
    in_axes = jax.tree.map(lambda _: None, model)
    in_axes = in_axes.tree_replace(
        {
            "geom_friction": 0,
            "body_mass": 0,
            "body_inertia": 0,
            "dof_damping": 0,
            "jnt_stiffness": 0,
        }
    )
    return batched, in_axes
