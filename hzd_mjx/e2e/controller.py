"""The end-to-end joystick controller: an MLP's joint position targets through a PD loop.

    ctrl = make_joystick_controller(dt_s=0.002, tick_substeps=10, config=default_config(),
                                    policy_fn=lambda params, x: mlp(params, x))
    state = ctrl.init(obs)                                  # obs: HZDObservation
    torque, state = ctrl.step(policy_params, state, obs)    # every physics substep

Every ``tick_substeps``-th substep (a control tick, 50 Hz with the defaults) the policy maps
the observation [OBS_SIZE] to an action [10] in [-1, 1]; the PD targets
``default_pose() + action_scale * action`` (rad, clipped into the joint ranges) are held for
the tick while the PD torque ``kp (q* - q) - kd q̇`` (N·m, joint side, saturated at
`constants.JOINT_TORQUE_LIMIT_NM`) is recomputed every substep. This is the actuation of
MuJoCo Playground's joystick tasks (position actuators at the 0.002 s physics step under a
0.02 s control tick, berkeley_humanoid/joystick.py and g1/joystick.py), with gains, default
pose and action scale under which Cassie stands at action 0 (Playground's default poses
stand; Cassie's ``home`` under the HZD controller's gains tips over in about 1.1 s): the
default pose is ``home`` with the legs splayed, the knees straightened and the feet turned
back a little, the gains stiffer than Playground's, the action scale 0.25 rad (Playground:
0.5).

Two clocks run every substep:
  * the walking-step clock `hzd.controller.make_step_clock` (phase, stance, touchdown
    switches, step-averaged velocity, velocity filter), kept as ``JoystickState.hzd``: it
    outputs nothing here but gives the evaluation the same walking steps and step-averaged
    velocities it measures on the HZD controller;
  * the gait clock ``clock_phase`` (rad, in [-π, π)), the left foot's phase of Playground's
    biped gait clock (the right foot runs π behind); it advances 2π f dt per substep with
    f = ``gait_frequency_hz`` (default 1 / (2 × 0.35 s) ≈ 1.43 Hz, our nominal step of
    0.35 s, inside Playground's per-episode draw U(1.25, 1.5) Hz of the G1 and Berkeley
    Humanoid joystick tasks), and the policy sees its (sin, cos).

Observation [OBS_SIZE = 42] (`OBS_LAYOUT`), everything from the `HZDObservation`, so delay
and noise applied to it (`cassie.perception`) reach the policy:
   0: 3  pelvis angular rate (rad/s, pelvis frame; Playground's gyro)
   3: 6  gravity direction in the pelvis frame (unit, from roll and pitch)
   6:16  joint positions - default pose (rad)
  16:26  joint velocities (rad/s, unscaled: Playground feeds them raw and its PPO
         normalises observations)
  26:36  last action (the one held for the previous tick, in [-1, 1])
  36:38  command vx, vy (m/s, heading frame; a task that turns adds its yaw rate, rad/s,
         and every block after it moves up by one)
  38:40  pelvis velocity vx, vy (m/s, heading frame; Playground's local linear velocity)
  40:42  sin, cos of the gait-clock phase
"""

from collections.abc import Callable
from functools import lru_cache
from typing import NamedTuple

import jax
import jax.numpy as jnp
import ml_collections
import numpy as np
from flax import struct

from hzd_mjx.cassie import constants as c
from hzd_mjx.hzd import controller as hzd
from hzd_mjx.hzd import regulators as reg
from hzd_mjx.walking_controller import command_step_limit, command_this_substep

__all__ = [
    "NUM_ACTIONS",
    "OBS_LAYOUT",
    "OBS_SIZE",
    "JoystickController",
    "JoystickState",
    "clock_features",
    "default_config",
    "default_pose",
    "gravity_in_pelvis",
    "home_pose",
    "joint_limits",
    "joint_targets",
    "joystick_observation",
    "make_joystick_controller",
    "validate_config",
]

NUM_ACTIONS = c.NU
#: (name, size) of the observation blocks, in order (see the module docstring).
OBS_LAYOUT = (
    ("angular_rate", 3),
    ("gravity", 3),
    ("joint_pos", c.NU),
    ("joint_vel", c.NU),
    ("last_action", NUM_ACTIONS),
    ("command", 2),
    ("velocity", 2),
    ("clock", 2),
)
OBS_SIZE = sum(n for _, n in OBS_LAYOUT)


#: The standing PD gains (N·m/rad, per leg: hip roll, yaw, pitch, knee, foot): the hip and
#: knee joints 5 × their torque limit per radian, the foot 10 × (kp × 0.5 rad / limit = 2.5
#: and 5), found by benchmarks/ppo_standing_sweep.py: Cassie's passive shin and heel springs
#: let a softer leg sag until its centre of mass passes the toes (docs/ppo_baselines.md has
#: the sweep).
STANDING_KP = (562.5, 562.5, 976.0, 976.0, 450.0)
#: kd = 0.05 s × kp.
STANDING_KD = (28.125, 28.125, 48.8, 48.8, 22.5)
#: Offsets of the default pose from ``home`` (rad, per leg: hip roll outward, yaw, pitch,
#: knee, foot; the right leg mirrored by `constants.MIRROR_SIGN`): legs splayed 0.2 rad
#: (Cassie's line feet give no roll moment, so only an A-frame stands laterally), the knee
#: straightened and the foot turned back by 0.05 rad against the sag.
STANDING_POSE_OFFSET = (0.2, 0.0, 0.0, 0.05, -0.05)


def default_config() -> ml_collections.ConfigDict:
    """The ``env.controller`` section of the joystick task; locked, so a misspelt key raises.

    action_scale: rad of PD target per unit of action (Playground: 0.5).
    kp, kd: per-leg PD gains (N·m/rad, N·m·s/rad) in joint order hip roll, yaw, pitch, knee,
      foot, applied to both legs (`STANDING_KP`, `STANDING_KD`).
    pose_offset: the default pose's offset from ``home`` (rad, per leg, hip roll outward,
      yaw, pitch, knee, foot; `STANDING_POSE_OFFSET`): the PD targets at action 0.
    gait_frequency_hz: gait-clock frequency (1/s); one gait cycle is two walking steps.

    With these defaults Cassie stands at action 0 for 8 s in MJX, and for 4 s under
    actions of spread 0.3 around 0 (benchmarks/ppo_standing_sweep.py).
    """
    hzd_cfg = hzd.default_config()
    cfg = ml_collections.ConfigDict()
    cfg.action_scale = 0.25
    cfg.kp = STANDING_KP
    cfg.kd = STANDING_KD
    cfg.pose_offset = STANDING_POSE_OFFSET
    cfg.gait_frequency_hz = 1.0 / (2.0 * float(hzd_cfg.step_duration_s))
    cfg.lock()
    return cfg


def validate_config(cfg: ml_collections.ConfigDict) -> None:
    """Raise ValueError naming the first bad ``controller`` setting."""
    if not float(cfg.action_scale) > 0.0:
        raise ValueError(f"controller.action_scale must be > 0 (rad), got {cfg.action_scale}")
    for name in ("kp", "kd"):
        gains = np.asarray(cfg[name], np.float64)
        if gains.shape != (c.NUM_LEG_MOTORS,) or not np.all(gains >= 0.0):
            raise ValueError(
                f"controller.{name} must be {c.NUM_LEG_MOTORS} gains >= 0 (hip roll, yaw, "
                f"pitch, knee, foot), got {cfg[name]!r}"
            )
    offset = np.asarray(cfg.pose_offset, np.float64)
    if offset.shape != (c.NUM_LEG_MOTORS,) or not np.all(np.isfinite(offset)):
        raise ValueError(
            f"controller.pose_offset must be {c.NUM_LEG_MOTORS} finite angles (rad), got "
            f"{cfg.pose_offset!r}"
        )
    if not float(cfg.gait_frequency_hz) > 0.0:
        raise ValueError(
            f"controller.gait_frequency_hz must be > 0 (1/s), got {cfg.gait_frequency_hz}"
        )


@lru_cache(maxsize=1)
def _shipped_default_pose() -> np.ndarray:
    from hzd_mjx.cassie.model import load_mj_model  # loading the MJCF is slow: only once

    return load_mj_model("mjx").key(c.HOME_KEYFRAME).qpos[c.MOTOR_QPOS_IDX].astype(np.float32)


def home_pose(mj_model=None) -> np.ndarray:
    """[10] rad: the motor joint angles of the ``home`` keyframe (left leg first); of
    ``mj_model`` when given, else of the shipped MJX model (the full model's keyframe is
    the same)."""
    if mj_model is None:
        return _shipped_default_pose().copy()
    return np.asarray(mj_model.key(c.HOME_KEYFRAME).qpos[c.MOTOR_QPOS_IDX], np.float32)


def default_pose(mj_model=None, config: ml_collections.ConfigDict | None = None) -> np.ndarray:
    """[10] rad: the PD targets at action 0, `home_pose` + ``config.pose_offset``
    (`default_config()` if None) with the right leg's offset mirrored."""
    cfg = default_config() if config is None else config
    leg = np.asarray(cfg.pose_offset, np.float32)
    offset = np.concatenate([leg, leg * c.MIRROR_SIGN.astype(np.float32)])
    return (home_pose(mj_model) + offset).astype(np.float32)


#: (low [10], high [10]) rad, the HZD controller's: both tasks clip their targets alike.
joint_limits = hzd.joint_limits


def _clean_action(action: jax.Array) -> jax.Array:
    """[10] in [-1, 1]; NaN counts as 0 (the default pose), ±inf as ±1."""
    action = jnp.nan_to_num(jnp.asarray(action, jnp.float32), nan=0.0)
    return jnp.clip(action, -1.0, 1.0)


def joint_targets(action: jax.Array, config: ml_collections.ConfigDict, pose=None) -> jax.Array:
    """PD targets [10] (rad) of an action [10]: ``pose`` (default: `default_pose(config=
    config)`) +
    ``config.action_scale`` × action (NaN -> 0, clipped to [-1, 1] first), clipped into
    the joint ranges."""
    pose = default_pose(config=config) if pose is None else pose
    low, high = joint_limits()
    q = jnp.asarray(pose, jnp.float32) + float(config.action_scale) * _clean_action(action)
    return jnp.clip(q, low, high)


def gravity_in_pelvis(rpy: jax.Array) -> jax.Array:
    """[3]: the unit gravity direction (world -z) in the pelvis frame, from roll and pitch
    (rad, ZYX convention; yaw does not change it). Level: (0, 0, -1)."""
    roll, pitch = rpy[0], rpy[1]
    # R = Rz(yaw) Ry(pitch) Rx(roll); R^T (0, 0, -1) written out.
    return jnp.stack(
        [jnp.sin(pitch), -jnp.sin(roll) * jnp.cos(pitch), -jnp.cos(roll) * jnp.cos(pitch)]
    )


def clock_features(phase: jax.Array) -> jax.Array:
    """[2] (sin, cos) of the gait-clock phase [] (rad)."""
    return jnp.stack([jnp.sin(phase), jnp.cos(phase)])


def joystick_observation(
    obs: hzd.HZDObservation, clock: jax.Array, last_action: jax.Array, pose=None
) -> jax.Array:
    """The policy input [OBS_SIZE] (layout `OBS_LAYOUT`) from an `HZDObservation`, the
    clock features [2] (`clock_features`) and the last action [10]; ``pose`` [10] (rad) is
    the default pose subtracted from the joint positions (default: `default_pose()`)."""
    pose = default_pose() if pose is None else pose
    return jnp.concatenate(
        [
            obs.rpy_rate,
            gravity_in_pelvis(obs.rpy),
            obs.joint_pos - jnp.asarray(pose, jnp.float32),
            obs.joint_vel,
            jnp.asarray(last_action, jnp.float32),
            obs.command,
            obs.velocity,
            jnp.asarray(clock, jnp.float32),
        ]
    ).astype(jnp.float32)


@struct.dataclass
class JoystickState:
    """Controller memory.

    hzd: the walking-step clock's state (`hzd.controller.HZDState`; its phase, stance and
      step averages are what the evaluation measures, its gait fields are unused here).
    last_action: [10] the action held for the current tick (in [-1, 1]).
    targets: [10] the PD targets held for the current tick (rad).
    clock_phase: [] the left foot's gait-clock phase (rad, in [-π, π)).
    substep: [] int32 substeps since init.
    command: [A] the command (m/s; a yaw rate in rad/s) the policy read at the last tick,
      shaped as the walking controller shapes it (`hzd_mjx.walking_controller.shape_command`;
      unshaped: the one observed).
    """

    hzd: hzd.HZDState
    last_action: jax.Array
    targets: jax.Array
    clock_phase: jax.Array
    substep: jax.Array
    command: jax.Array


class JoystickController(NamedTuple):
    """The controller as a pair of pure functions; unpacks as ``init_fn, step_fn``.

    init(obs: HZDObservation) -> JoystickState
    step(policy_params, state, obs) -> (torque [10] N·m joint side, JoystickState)
    """

    init: Callable[..., JoystickState]
    step: Callable[..., tuple[jax.Array, JoystickState]]


def _wrap_angle(x):
    return jnp.mod(x + jnp.pi, 2.0 * jnp.pi) - jnp.pi


def make_joystick_controller(
    *,
    dt_s: float,
    tick_substeps: int,
    config: ml_collections.ConfigDict | None = None,
    policy_fn: Callable,
    pose=None,
    max_accel_mps2=None,
) -> JoystickController:
    """Build the :class:`JoystickController` for physics step ``dt_s`` (s) and a control
    tick of ``tick_substeps`` substeps.

    ``policy_fn(policy_params, x [OBS_SIZE]) -> action [10]`` in [-1, 1] (any pytree of
    params, e.g. Brax PPO's deterministic inference function); it is queried at substeps
    with ``substep % tick_substeps == 0``. ``config``: `default_config()` if None.
    ``pose`` [10] (rad): the default pose (`default_pose(config=config)` if None).
    ``max_accel_mps2``: the env's ``command.max_accel_mps2`` (per axis, m/s², rad/s² for a
    yaw rate; a pair leaves a yaw rate unshaped; None or all 0: no shaping): the command
    the policy sees slews as the walking controller's does, so both methods face the same
    shaped joystick.
    """
    cfg = default_config() if config is None else config
    validate_config(cfg)
    if int(tick_substeps) < 1:
        raise ValueError(f"tick_substeps must be >= 1, got {tick_substeps}")
    tick_substeps = int(tick_substeps)
    clock_cfg = hzd.default_config()
    with clock_cfg.unlocked():
        clock_cfg.dt_s = float(dt_s)
    clock = hzd.make_step_clock(clock_cfg)
    pose = jnp.asarray(default_pose(config=cfg) if pose is None else pose, jnp.float32)
    kp = jnp.asarray(np.tile(np.asarray(cfg.kp, np.float32), 2))
    kd = jnp.asarray(np.tile(np.asarray(cfg.kd, np.float32), 2))
    torque_limit = jnp.asarray(c.JOINT_TORQUE_LIMIT_NM, jnp.float32)
    phase_step = 2.0 * np.pi * float(cfg.gait_frequency_hz) * float(dt_s)
    tick_s = float(dt_s) * tick_substeps

    def init_fn(obs: hzd.HZDObservation) -> JoystickState:
        return JoystickState(
            hzd=clock.init(obs),
            last_action=jnp.zeros(NUM_ACTIONS, jnp.float32),
            targets=pose,
            # Playground starts the left foot at phase 0 and the right at π.
            clock_phase=jnp.zeros((), jnp.float32),
            substep=jnp.zeros((), jnp.int32),
            command=jnp.asarray(obs.command, jnp.float32),
        )

    def step_fn(policy_params, state: JoystickState, obs: hzd.HZDObservation):
        at_tick = state.substep % tick_substeps == 0
        # Fitted to the command's static size, as the walking controller's: a pair of rates
        # leaves a yaw rate unshaped.
        max_step = command_step_limit(max_accel_mps2, tick_s, obs.command.shape[-1])
        command = command_this_substep(state.command, obs.command, at_tick, max_step)
        obs = obs.replace(command=command)

        def query(_):
            x = joystick_observation(
                obs, clock_features(state.clock_phase), state.last_action, pose
            )
            action = _clean_action(policy_fn(policy_params, x))
            return action, joint_targets(action, cfg, pose)

        def hold(_):
            return state.last_action, state.targets

        # cond, not where: a deployed (unbatched) loop evaluates the network once per tick.
        action, targets = jax.lax.cond(at_tick, query, hold, None)
        torque = reg.pd_torque(kp, kd, targets, 0.0, obs.joint_pos, obs.joint_vel, torque_limit)
        new_state = JoystickState(
            hzd=clock.advance(state.hzd, obs),
            last_action=action,
            targets=targets,
            clock_phase=_wrap_angle(state.clock_phase + phase_step).astype(jnp.float32),
            substep=state.substep + 1,
            command=jnp.asarray(command, jnp.float32),
        )
        return torque, new_state

    return JoystickController(init=init_fn, step=step_fn)
