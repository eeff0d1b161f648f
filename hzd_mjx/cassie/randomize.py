"""Domain randomisation of the MJX Cassie model (the ``env.randomize`` config section).

    randomize = make_randomization_fn(env.config.randomize)
    sys = randomize(env.sys, key)                       # one draw, usable inside vmap
    sys_v, in_axes = brax_randomization_fn(env.sys, jax.random.split(key, batch))

Ranges (defaults after osudrl apex and MuJoCo Playground):
foot friction U(0.5, 1.2); every link mass ×U(0.9, 1.1); joint damping ×U(0.8, 1.2); shin
and heel spring stiffness ×U(0.9, 1.1). Inertias scale with their link's mass. ``enabled``
tells a trainer whether to randomise; the functions here randomise whenever called.
"""

from collections.abc import Callable

import jax
import ml_collections
import numpy as np
from mujoco import mjx

from hzd_mjx.cassie import constants as c

RANGE_KEYS = ("friction_range", "mass_scale_range", "damping_scale_range", "spring_scale_range")
RANDOMIZED_FIELDS = ("geom_friction", "body_mass", "body_inertia", "dof_damping", "jnt_stiffness")


def default_config() -> ml_collections.ConfigDict:
    """The ``env.randomize`` section: off by default; ranges of the draws."""
    cfg = ml_collections.ConfigDict()
    cfg.enabled = False
    cfg.friction_range = (0.5, 1.2)
    cfg.mass_scale_range = (0.9, 1.1)
    cfg.damping_scale_range = (0.8, 1.2)
    cfg.spring_scale_range = (0.9, 1.1)
    return cfg


def validate_config(cfg: ml_collections.ConfigDict) -> None:
    """Raise ValueError naming the first bad ``env.randomize`` setting."""
    if not isinstance(cfg.enabled, bool | np.bool_):
        raise ValueError(f"randomize.enabled must be true or false, got {cfg.enabled!r}")
    for name in RANGE_KEYS:
        value = cfg[name]
        try:
            lo, hi = (float(v) for v in value)
        except (TypeError, ValueError):
            raise ValueError(
                f"randomize.{name} must be two numbers (low, high), got {value!r}"
            ) from None
        if not 0 <= lo <= hi:
            raise ValueError(f"randomize.{name} must satisfy 0 <= low <= high, got {(lo, hi)}")


def randomized_fields(
    model: mjx.Model,
    key: jax.Array,
    config: ml_collections.ConfigDict | None = None,
    foot_geom_ids: np.ndarray | None = None,
) -> dict:
    """One random draw of the randomised model fields, {name: array} (`RANDOMIZED_FIELDS`);
    apply with ``model.tree_replace(fields)``. Pure and jittable in ``key``; ``model``'s
    index fields (geom_contype, jnt_qposadr) must be concrete."""
    cfg = default_config() if config is None else config
    validate_config(cfg)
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


def make_randomization_fn(
    config: ml_collections.ConfigDict | None = None,
) -> Callable[[mjx.Model, jax.Array], mjx.Model]:
    """``randomize(sys, key) -> sys``: one draw of the ranges in ``config`` (the
    ``env.randomize`` section; defaults if None), checked here. Usable inside vmap/jit over
    ``key``."""
    cfg = default_config() if config is None else config
    validate_config(cfg)

    def randomize(sys: mjx.Model, key: jax.Array) -> mjx.Model:
        return sys.tree_replace(randomized_fields(sys, key, cfg))

    return randomize


def brax_randomization_fn(
    sys: mjx.Model, rng: jax.Array, config: ml_collections.ConfigDict | None = None
) -> tuple[mjx.Model, mjx.Model]:
    """Brax's ``randomization_fn(sys, rng)``: one draw per key of ``rng`` [B, 2].

    Returns the batched model (randomised leaves get a leading axis B) and a pytree of
    the same structure whose leaves are 0 for batched leaves and None otherwise (the
    ``in_axes`` of `brax.envs.wrappers.training.DomainRandomizationVmapWrapper`). Bind
    ``config`` with functools.partial for other ranges.
    """
    cfg = default_config() if config is None else config
    validate_config(cfg)
    # Only the randomised fields get the batch axis (vmapping the whole model would copy
    # every other leaf B times).
    batched = sys.tree_replace(jax.vmap(lambda k: randomized_fields(sys, k, cfg))(rng))
    in_axes = jax.tree.map(lambda _: None, sys)
    in_axes = in_axes.tree_replace({name: 0 for name in RANDOMIZED_FIELDS})
    return batched, in_axes
