"""Domain randomisation of the MJX Cassie model (the ``env.randomize`` config section).

    randomize = make_randomization_fn(env.config.randomize)
    sys = randomize(env.sys, key)                       # one draw, usable inside vmap
    sys_v, in_axes = brax_randomization_fn(env.sys, jax.random.split(key, batch))

Ranges (defaults after osudrl apex and MuJoCo Playground):
foot friction U(0.5, 1.2); every link mass ×U(0.9, 1.1); joint damping ×U(0.8, 1.2); shin
and heel spring stiffness ×U(0.9, 1.1); actuator strength (each motor's gear, so its
torque and torque limit) ×U(1, 1), i.e. off. Inertias scale with their link's mass. ``enabled``
tells a trainer whether to randomise; the functions here randomise whenever called.
"""

from collections.abc import Callable

import jax
import ml_collections
import numpy as np
from mujoco import mjx

from hzd_mjx.cassie import constants as c

RANGE_KEYS = (
    "friction_range",
    "mass_scale_range",
    "damping_scale_range",
    "spring_scale_range",
    "actuator_strength_range",
)
RANDOMIZED_FIELDS = ("geom_friction", "body_mass", "body_inertia", "dof_damping", "jnt_stiffness")
#: Drawn only when ``actuator_strength_range`` is not (1, 1): at the default the draws, the
#: fields and Brax's in_axes stay exactly those of before the key existed.
ACTUATOR_FIELD = "actuator_gear"


def randomized_field_names(cfg: ml_collections.ConfigDict) -> tuple[str, ...]:
    """The model fields a draw under ``cfg`` replaces."""
    extra = (ACTUATOR_FIELD,) if tuple(cfg.actuator_strength_range) != (1.0, 1.0) else ()
    return RANDOMIZED_FIELDS + extra


def default_config() -> ml_collections.ConfigDict:
    """The ``env.randomize`` section: off by default; ranges of the draws."""
    cfg = ml_collections.ConfigDict()
    cfg.enabled = False
    cfg.friction_range = (0.5, 1.2)
    cfg.mass_scale_range = (0.9, 1.1)
    cfg.damping_scale_range = (0.8, 1.2)
    cfg.spring_scale_range = (0.9, 1.1)
    cfg.actuator_strength_range = (1.0, 1.0)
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
    """One random draw of the randomised model fields, {name: array} (`randomized_field_names`);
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
    fields = {
        "geom_friction": friction,
        "body_mass": model.body_mass * mass_scale,
        "body_inertia": model.body_inertia * mass_scale[:, None],  # same density change
        "dof_damping": damping,
        "jnt_stiffness": model.jnt_stiffness.at[spring_joints].multiply(scale),
    }
    if ACTUATOR_FIELD in randomized_field_names(cfg):
        # One scale per motor on its gear: the torque for a given ctrl and, as ctrlrange is
        # in ctrl units, the torque limit too (a weaker or stronger motor). Its own key
        # folded in, so the draws above are unchanged.
        strength = jax.random.uniform(
            jax.random.fold_in(key, 4),
            (model.nu,),
            minval=cfg.actuator_strength_range[0],
            maxval=cfg.actuator_strength_range[1],
        )
        fields[ACTUATOR_FIELD] = model.actuator_gear.at[:, 0].multiply(strength)
    return fields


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
    in_axes = in_axes.tree_replace({name: 0 for name in randomized_field_names(cfg)})
    return batched, in_axes
