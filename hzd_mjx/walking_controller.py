"""Policy + HZD controller composed into one jittable controller, ``(init_fn, step_fn)``.

    init_fn, step_fn = make_walking_controller(dt_s=0.002, tick_substeps=10)
    state = init_fn(obs)                                   # obs: HZDObservation
    torque, state = step_fn(policy_params, state, obs)     # every physics substep

The policy (the paper's 12 -> 4x32 -> 45 network, flat parameters [5069]) is queried once
per walking step: at the first control tick (every ``tick_substeps`` substeps) after a
stance switch, from the step-averaged reduced state. Its decoded output (HZDParams) is
held for the step while the HZD controller runs every substep.

The holding is :class:`Latch` (:func:`latch_init`, :func:`latch_take`, :func:`latch_rearm`),
the one implementation of it: `CassieWalk.step` steps through the same functions, one
control tick at a time, so with the environment's ``control_dt_s / timestep`` as
``tick_substeps`` this controller reproduces the environment exactly, and the same
function drives MJX, C MuJoCo (sim-to-sim) or a real robot's loop.

Command shaping (``max_accel_mps2``, per command axis; 0 on an axis: that axis unshaped) is
the same kind of shared piece: at every control tick the command the policy and the HZD
controller read moves toward the one asked for by at most ``max_accel × control tick`` per
axis (:func:`command_step_limit`, :func:`shape_command`), a slew-rate limit as joystick
pipelines apply. The shaped command is controller state (`WalkingState.command`), advanced
once per tick; `CassieWalk` keeps it in ``state.info["command_shaped"]`` and steps it with
the same function. All zero (the default) means no shaping and the unshaped code path.

A command with a yaw rate (``obs.command`` [3]) makes the HZD controller turn
(`hzd.heading`); the policy then sees the heading error as its yaw, and with
``turning_inputs`` the yaw-rate command and its step-averaged error besides.
"""

from collections.abc import Callable, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hzd_mjx import policy as pol
from hzd_mjx.hzd import controller as hzd


@struct.dataclass
class Latch:
    """The parameters held for the current walking step.

    params: the held HZDParams; pending: [] bool, take fresh parameters at the next tick
    (set at init and by a stance switch).
    """

    params: hzd.HZDParams
    pending: jax.Array


def latch_init(params: hzd.HZDParams) -> Latch:
    """A latch holding ``params`` that takes fresh parameters at the first tick."""
    return Latch(params=params, pending=jnp.ones((), bool))


def latch_take(latch: Latch, fresh: hzd.HZDParams, at_tick=True) -> Latch:
    """At a control tick (``at_tick``, [] bool) with a switch pending, hold ``fresh``;
    otherwise keep the held parameters."""
    take = jnp.asarray(at_tick) & latch.pending
    params = jax.tree.map(lambda n, o: jnp.where(take, n, o), fresh, latch.params)
    return Latch(params=params, pending=latch.pending & ~take)


def latch_rearm(latch: Latch, switched) -> Latch:
    """After a stance switch (``switched``, [] bool) the next tick takes fresh parameters."""
    return latch.replace(pending=latch.pending | switched)


def command_step_limit(
    max_accel_mps2: Sequence[float] | None, tick_s: float, size: int | None = None
) -> np.ndarray | None:
    """The largest change per control tick of each command axis, [A] (m/s, rad/s for a yaw
    rate; 0: that axis unshaped), from per-axis rates ``max_accel_mps2`` [A] (m/s², rad/s²)
    and a tick of ``tick_s`` (s), fitted to a command of ``size`` axes when given (an axis
    without a rate is unshaped, a rate without an axis unused); None when every rate is 0
    (no shaping: the caller keeps the unshaped path, so its numbers stay what they were
    before shaping existed)."""
    if max_accel_mps2 is None:
        return None
    rates = np.asarray(max_accel_mps2, np.float64).reshape(-1)
    if not np.all(np.isfinite(rates)) or np.any(rates < 0):
        raise ValueError(f"max_accel_mps2 must be finite and >= 0 per axis, got {max_accel_mps2}")
    if size is not None:
        rates = np.pad(rates, (0, max(0, size - len(rates))))[:size]
    if not np.any(rates > 0):
        return None
    return (rates * float(tick_s)).astype(np.float32)


def shape_command(shaped: jax.Array, target: jax.Array, max_step) -> jax.Array:
    """One control tick of the slew limit: ``shaped`` [A] (m/s) moved toward ``target`` [A]
    by at most ``max_step`` [A] (m/s) per axis; an axis with ``max_step`` 0 takes its
    target at once, and an axis within reach lands exactly on it."""
    max_step = jnp.asarray(max_step, jnp.float32)
    gap = target - shaped
    stepped = shaped + jnp.sign(gap) * max_step
    return jnp.where((max_step <= 0) | (jnp.abs(gap) <= max_step), target, stepped)


def command_this_substep(held: jax.Array, observed: jax.Array, at_tick, max_step) -> jax.Array:
    """The command [A] a deployed controller reads at one substep: ``held`` [A] (the one read
    last) shaped toward ``observed`` [A] on a control tick and kept between ticks;
    ``observed`` itself when ``max_step`` is None (from :func:`command_step_limit`: no
    shaping, so the unshaped code path and its numbers are untouched)."""
    if max_step is None:  # static
        return observed
    return jnp.where(at_tick, shape_command(held, observed, max_step), held)


@struct.dataclass
class WalkingState:
    """hzd: the HZD controller state; latch: the held HZDParams; substep: [] int32
    substeps since init; command: [A] the command (m/s, rad/s) policy and controller read
    this tick, shaped (see the module docstring; with shaping off, the one observed)."""

    hzd: hzd.HZDState
    latch: Latch
    substep: jax.Array
    command: jax.Array

    @property
    def params(self) -> hzd.HZDParams:
        """The HZDParams held for this walking step."""
        return self.latch.params


class WalkingController(NamedTuple):
    """Policy + controller as a pair of pure functions; unpacks as ``init_fn, step_fn``.

    init(obs: HZDObservation, stance=0) -> WalkingState
    step(policy_params [P], state, obs) -> (torque [10] N·m, WalkingState)
    """

    init: Callable[..., WalkingState]
    step: Callable[..., tuple[jax.Array, WalkingState]]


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
    policy_fn: Callable | None = None,
    max_accel_mps2: Sequence[float] | None = None,
    turning_inputs: bool = False,
):
    """Build the :class:`WalkingController` ``(init, step)``; defaults match `CassieWalk`'s
    default config (`mirror_observation`: the env's ``policy.mirror_observation``, see
    `policy.policy_observation`; `max_accel_mps2`: the env's ``command.max_accel_mps2``,
    per command axis in m/s² (rad/s²), None or all 0: no shaping; `turning_inputs`: the
    env's ``policy.turning_inputs``, the 14-input variant).

    step_fn(policy_params [5069], state, obs) -> (torque [10] N·m, state)

    ``policy_fn(policy_params, x [12 or 14]) -> HZDParams`` replaces the paper's network
    (then ``network``, ``unravel`` and ``normalizer`` are unused): any policy with the
    paper's inputs and outputs, e.g. one trained by Brax's PPO (`hzd_mjx.ppo`).
    """
    cfg = (controller_config or hzd.default_config()).copy_and_resolve_references()
    with cfg.unlocked():
        cfg.dt_s = float(dt_s)
    ctrl_init, ctrl_step = hzd.make_hzd_controller(cfg)
    degree = int(cfg.bezier_degree)
    if output_scaling is None:
        output_scaling = pol.output_scaling_from_config(pol.default_config(), degree)
    if policy_fn is None:
        network = network or pol.HZDPolicyNetwork(num_outputs=pol.num_outputs(degree))
        num_obs = pol.num_inputs(turning_inputs)
        if unravel is None:
            variables = pol.init_params(jax.random.PRNGKey(0), network, num_obs)
            _, unravel = pol.flatten_params(variables)
        normalizer = normalizer or pol.default_observation_normalizer(num_obs=num_obs)
        policy = pol.make_policy_fn(network, output_scaling, normalizer)

        def policy_fn(policy_params, x):
            return policy(unravel(policy_params), x)

    tick_s = float(dt_s) * tick_substeps

    def init_fn(obs: hzd.HZDObservation, stance=hzd.LEFT) -> WalkingState:
        # The shaped command starts at the first one observed: shaping acts on changes.
        return WalkingState(
            hzd=ctrl_init(obs, stance),
            latch=latch_init(hzd.nominal_params(degree)),
            substep=jnp.zeros((), jnp.int32),
            command=jnp.asarray(obs.command, jnp.float32),
        )

    def step_fn(policy_params, state: WalkingState, obs: hzd.HZDObservation):
        at_tick = state.substep % tick_substeps == 0
        max_step = command_step_limit(max_accel_mps2, tick_s, obs.command.shape[-1])
        command = command_this_substep(state.command, obs.command, at_tick, max_step)
        obs = obs.replace(command=command)
        x = pol.policy_observation(obs, state.hzd, mirror_observation, turning_inputs)
        fresh = policy_fn(policy_params, x)
        latch = latch_take(state.latch, fresh, at_tick)
        torque, hstate = ctrl_step(latch.params, state.hzd, obs)
        latch = latch_rearm(latch, hstate.switched)
        return torque, WalkingState(hstate, latch, state.substep + 1, command)

    return WalkingController(init=init_fn, step=step_fn)
