"""Policy + HZD controller composed into one jittable controller, ``(init_fn, step_fn)``.

    init_fn, step_fn = make_walking_controller(dt_s=0.002, tick_substeps=10)
    state = init_fn(obs)                                   # obs: HZDObservation
    torque, state = step_fn(policy_params, state, obs)     # every physics substep

The policy (the paper's 12 -> 4x32 -> 45 network, flat parameters [5069]) is queried once
per walking step: at the first control tick (every ``tick_substeps`` substeps) after a
stance switch, from the step-averaged reduced state. Its decoded output (HZDParams) is
held for the step while the HZD controller runs every substep. With the environment's
``control_dt_s / timestep`` as ``tick_substeps`` this reproduces `CassieWalk` exactly, so
the same function drives MJX, C MuJoCo (sim-to-sim) or a real robot's loop.
"""

from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hzd_mjx import policy as pol
from hzd_mjx.hzd import controller as hzd

#: Sign of each policy input [12] under reflection through the sagittal plane (y -> -y):
#: lateral velocities, roll, yaw and their rates flip.
OBS_MIRROR_SIGN = np.array([1, -1, 1, -1, 1, -1, -1, 1, -1, -1, 1, -1], np.float32)


def policy_observation(
    obs: hzd.HZDObservation, state: hzd.HZDState, mirror_right_stance: bool = True
) -> jax.Array:
    """The paper's 12 inputs (order `policy.OBS_NAMES`), NaN-free.

    The policy's Bézier coefficients are in stance/swing roles in the left-stance
    convention (the controller mirrors them onto the right leg in right stance). With
    `mirror_right_stance` the inputs are put in the same convention: during a right-stance
    step they are reflected through the sagittal plane (`OBS_MIRROR_SIGN`), so the whole
    policy + controller is reflection-equivariant and a lateral correction learned for one
    stance leg acts the same way, mirrored, for the other. Without it the same coefficients
    push the swing foot to +y on one step and to -y on the next.
    """
    x = jnp.concatenate(
        [obs.command, state.step_velocity, state.step_velocity_error, obs.rpy, obs.rpy_rate]
    )
    if mirror_right_stance:
        x = jnp.where(state.stance == hzd.RIGHT, x * OBS_MIRROR_SIGN, x)
    return jnp.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0)


@struct.dataclass
class WalkingState:
    """hzd: the HZD controller state; params: the held HZDParams; substep: [] int32
    substeps since init; pending: [] bool, query the policy at the next tick."""

    hzd: hzd.HZDState
    params: hzd.HZDParams
    substep: jax.Array
    pending: jax.Array


def make_walking_controller(
    *,
    dt_s: float,
    tick_substeps: int,
    controller_config=None,
    output_scaling: pol.OutputScaling | None = None,
    network: pol.HZDPolicyNetwork | None = None,
    unravel: Callable | None = None,
    normalizer: pol.ObservationNormalizer | None = None,
    mirror_observation: bool = True,
):
    """Build ``(init_fn, step_fn)``; defaults match `CassieWalk`'s default config
    (`mirror_observation`: the env's ``policy.mirror_observation``, see
    :func:`policy_observation`).

    step_fn(policy_params [5069], state, obs) -> (torque [10] N·m, state)
    """
    cfg = (controller_config or hzd.default_config()).copy_and_resolve_references()
    with cfg.unlocked():
        cfg.dt_s = float(dt_s)
    ctrl_init, ctrl_step = hzd.make_hzd_controller(cfg)
    degree = int(cfg.bezier_degree)
    if output_scaling is None:
        from hzd_mjx.cassie.env import default_config, output_scaling_from_config

        output_scaling = output_scaling_from_config(default_config().policy, degree)
    network = network or pol.HZDPolicyNetwork(num_outputs=pol.num_outputs(degree))
    if unravel is None:
        _, unravel = pol.flatten_params(pol.init_params(jax.random.PRNGKey(0), network))
    normalizer = normalizer or pol.default_observation_normalizer()

    def query(policy_params, obs, hstate) -> hzd.HZDParams:
        x = pol.normalize_observation(
            normalizer, policy_observation(obs, hstate, mirror_observation)
        )
        y = network.apply(unravel(policy_params), x)
        out = pol.decode_outputs(y, output_scaling, degree)
        return hzd.HZDParams(alpha=out.alpha, kd_scale=out.kd_scale, kfp=out.kfp, kt=out.kt)

    def init_fn(obs: hzd.HZDObservation, stance=hzd.LEFT) -> WalkingState:
        hstate = ctrl_init(obs, stance)
        return WalkingState(
            hzd=hstate,
            params=hzd.nominal_params(degree),
            substep=jnp.zeros((), jnp.int32),
            pending=jnp.ones((), bool),
        )

    def step_fn(policy_params, state: WalkingState, obs: hzd.HZDObservation):
        at_tick = state.substep % tick_substeps == 0
        latch = at_tick & state.pending
        fresh = query(policy_params, obs, state.hzd)
        params = jax.tree.map(lambda n, o: jnp.where(latch, n, o), fresh, state.params)
        torque, hstate = ctrl_step(params, state.hzd, obs)
        # A switch inside a tick asks for the policy at the next tick (as the env does).
        pending = (state.pending & ~latch) | hstate.switched
        return torque, WalkingState(hstate, params, state.substep + 1, pending)

    return init_fn, step_fn
