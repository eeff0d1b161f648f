"""The end-to-end joystick task: Cassie in MJX driven by joint position targets, a Brax `Env`.

The baseline of issue 19 (`ppo_mlp`): a policy outputs PD targets for the 10 motors at the
50 Hz control rate, the practitioner's recipe of MuJoCo Playground's joystick tasks, and
is compared with the HZD policy (`cassie.env.CassieWalk`) on the same robot, commands,
pushes, randomisation, perception, termination and tracking metrics.

One `step` is one control tick (``control_dt_s`` = 0.02 s): `n_substeps` (10) physics
steps of 0.002 s under `lax.scan`, stepping the deployable `e2e.controller`
(`make_joystick_controller`) with the action as its "policy" output, so the env and the
deployed controller compute the same torques (tests/test_e2e_joystick.py checks it):
the PD targets ``home pose + action_scale × action`` are held for the tick and the PD
torque is recomputed every substep. `reset` and `step` use `self.sys` (Brax's
domain-randomisation wrapper swaps it); `reset_with_model` / `step_with_model` take the
model.

Action [10] in [-1, 1] (NaN -> 0): one per motor, left leg first (hip roll, yaw, pitch,
knee, foot). Observation [`controller.OBS_SIZE` = 42], `controller.OBS_LAYOUT`: pelvis
angular rate, gravity in the pelvis frame, joint positions - home, joint velocities, last
action, command, heading-frame velocity, gait clock (sin, cos); what the controller's next
substep reads (delayed and noisy when ``observation`` asks for it).

Reward (``reward``): r = max(0, dt × Σ_k scale_k × term_k) per tick, the weighted terms
logged as ``reward/<term>`` (scale × term × dt, so they sum to the reward before the
clip). Terms, scales and settings come from MuJoCo Playground's biped joystick tasks
(google-deepmind/mujoco_playground, ``mujoco_playground/_src/locomotion/``:
berkeley_humanoid/joystick.py at 221a3747, g1/joystick.py, t1/joystick.py and
go1/joystick.py at 1cd9da9e); the default scales are berkeley_humanoid's:

  tracking_lin_vel      +1.0    exp(-|cmd - v_xy|² / tracking_sigma); v heading frame
  tracking_ang_vel      +0.5    exp(-ω_z² / tracking_sigma): a zero yaw-rate command (we
                                command no yaw; Playground tracks its yaw command)
  ang_vel_xy            -0.15   |ω_xy (world)|²
  orientation           -1.0    |gravity_xy (pelvis frame)|²
  torques               -2.5e-5 Σ|τ| (N·m, joint side), mean over the tick's substeps
  action_rate           -0.01   |a - a_prev|²
  feet_air_time         +2.0    Σ_feet at touchdown clip(air time - 0.2 s, max 0.3 s), 0
                                for |cmd| <= 0.1 m/s
  feet_slip             -0.25   Σ_feet in contact |v_foot,xy|² (m²/s²): go1's form, the
                                foot's own velocity (berkeley_humanoid and g1 weight the
                                pelvis speed by contact), over the tick
  feet_phase            +1.0    exp(-Σ_feet (h_foot - h*(φ))² / 0.01 m²), h* the gait
                                clock's swing profile (gait.py get_rz at 968123e1)
                                peaking at swing_height_m = 0.1 m; h_foot the lowest
                                sole point
  joint_deviation_hip   -0.25   Σ|q - home| over hip roll and yaw (g1's form: roll free
                                for |cmd_y| > 0.1 m/s)
  joint_deviation_knee  -0.1    Σ|q - home| over the knees
  dof_pos_limits        -1.0    Σ excursion beyond the joint ranges shrunk to 95 %
  pose                  -1.0    Σ w (q - home)², w per leg (1, 1, 0.01, 0.01, 1): the
                                berkeley_humanoid weights of hip yaw, roll, pitch, knee,
                                ankle pitch
  stand_still            0.0    Σ|q - home| for |cmd| < 0.1 m/s (g1: -1.0)
  alive                  0.0    1 (t1: 0.25)
  termination           -1.0    1 on the tick that ends the episode

``tracking_sigma`` 0.25 (g1, t1, go1; berkeley_humanoid 0.5). Contact: a sole within
``contact_height_m`` of the floor (Playground reads contact sensors).

Commands [vx, vy] (m/s, heading frame, ``command``) are drawn at reset and at
``command.resample_times_s``, with the Poisson switches and ramps of `cassie.schedule`
when configured; pushes on the pelvis through ``xfrc_applied`` (``push``); termination on
a fall (`termination.fell`) or a non-finite state, which is replaced by the last finite one.

Per-tick metrics (`METRICS`, zero at reset): ``reward/<term>``, ``num_steps``,
``velocity_error_mps``, ``step_ended``, ``step_abs_error_v{x,y}_mps``, from the walking-step
clock the controller keeps (``info["ctrl_state"].hzd``) exactly as `CassieWalk` computes
them, so the same tracking evaluation reads both tasks.

Left out of Playground's recipe: its reset randomisation (joint angles ×U(0.5, 1.5),
xy, yaw and base velocities: Cassie's closed leg chains start at ``home``, as in
`CassieWalk`), its velocity-kick pushes (the push schedule of `CassieWalk` instead), its
observation noise (``observation`` instead), the per-episode gait-frequency draw (fixed
``controller.gait_frequency_hz``) and its privileged critic observation.
"""

import jax
import jax.numpy as jnp
import ml_collections
import numpy as np
from brax.envs.base import Env, State
from mujoco import mjx

from hzd_mjx.cassie import commands, perception, schedule, sensors, termination
from hzd_mjx.cassie import constants as c
from hzd_mjx.cassie import env as walk_env
from hzd_mjx.cassie import randomize as randomize_lib
from hzd_mjx.cassie.model import load_mj_model
from hzd_mjx.e2e import controller as jc
from hzd_mjx.hzd import controller as hzd
from hzd_mjx.hzd import regulators as reg
from hzd_mjx.runs.overrides import apply_overrides

__all__ = [
    "METRICS",
    "REWARD_TERMS",
    "CassieJoystick",
    "default_config",
    "default_reward_config",
    "make_joystick_env",
    "reward_terms",
    "swing_height_profile",
    "validate_config",
]

#: The reward terms, in the order of :func:`reward_terms` (see the module docstring).
REWARD_TERMS = (
    "tracking_lin_vel",
    "tracking_ang_vel",
    "ang_vel_xy",
    "orientation",
    "torques",
    "action_rate",
    "feet_air_time",
    "feet_slip",
    "feet_phase",
    "joint_deviation_hip",
    "joint_deviation_knee",
    "dof_pos_limits",
    "pose",
    "stand_still",
    "alive",
    "termination",
)

#: The per-tick `state.metrics`, zero at reset (the tracking keys as in `cassie.env.METRICS`).
METRICS = (
    *(f"reward/{k}" for k in REWARD_TERMS),
    "num_steps",
    "velocity_error_mps",
    "step_ended",
    "step_abs_error_vx_mps",
    "step_abs_error_vy_mps",
)

_HIP_ROLL, _HIP_YAW, _KNEE = (0, 5), (1, 6), (3, 8)


def default_reward_config() -> ml_collections.ConfigDict:
    """The ``reward`` section: ``scales`` per term (berkeley_humanoid's defaults), then the
    term settings (units in the names)."""
    cfg = ml_collections.ConfigDict()
    cfg.scales = ml_collections.ConfigDict(
        dict(
            tracking_lin_vel=1.0,
            tracking_ang_vel=0.5,
            ang_vel_xy=-0.15,
            orientation=-1.0,
            torques=-2.5e-5,
            action_rate=-0.01,
            feet_air_time=2.0,
            feet_slip=-0.25,
            feet_phase=1.0,
            joint_deviation_hip=-0.25,
            joint_deviation_knee=-0.1,
            dof_pos_limits=-1.0,
            pose=-1.0,
            stand_still=0.0,
            alive=0.0,
            termination=-1.0,
        )
    )
    cfg.tracking_sigma = 0.25  # (m/s)² for the velocity, (rad/s)² for the yaw rate
    cfg.swing_height_m = 0.1  # Playground's max_foot_height (berkeley_humanoid)
    cfg.feet_phase_sigma_m2 = 0.01
    cfg.air_time_range_s = (0.2, 0.5)  # Playground's threshold_min, threshold_max
    cfg.command_threshold_mps = 0.1  # air time and stand still gate (berkeley_humanoid)
    cfg.contact_height_m = 0.005  # the stance sole sits at about -0.5 mm
    cfg.soft_joint_limit_factor = 0.95
    cfg.pose_weights = (1.0, 1.0, 0.01, 0.01, 1.0)  # hip roll, yaw, pitch, knee, foot
    cfg.clip_at_zero = True  # berkeley_humanoid and t1 clip the tick reward at 0
    return cfg


def default_config() -> ml_collections.ConfigDict:
    """Task settings; locked, so a misspelt key raises."""
    cfg = ml_collections.ConfigDict()
    cfg.model_variant = "mjx"
    cfg.model_path = ""  # empty: the shipped file of model_variant
    cfg.control_dt_s = 0.02
    cfg.episode_length_s = 10.0  # as CassieWalk (Playground: 1000 ticks = 20 s)
    cfg.command = commands.default_command_config()
    cfg.push = commands.default_push_config()
    cfg.randomize = randomize_lib.default_config()
    cfg.termination = termination.default_config()
    cfg.observation = perception.default_config()
    cfg.controller = jc.default_config()
    cfg.reward = default_reward_config()
    cfg.lock()
    return cfg


def _positive(name: str, value) -> None:
    if not float(value) > 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")


def validate_config(cfg: ml_collections.ConfigDict) -> None:
    """Raise ValueError naming the first bad setting."""
    _positive("control_dt_s", cfg.control_dt_s)
    _positive("episode_length_s", cfg.episode_length_s)
    commands.validate_config(cfg.command, cfg.push)
    randomize_lib.validate_config(cfg.randomize)
    perception.validate_config(cfg.observation)
    jc.validate_config(cfg.controller)
    t = cfg.termination
    if not float(t.min_height_m) < float(t.max_height_m):
        raise ValueError(
            "termination.min_height_m must be below termination.max_height_m, got "
            f"{t.min_height_m} and {t.max_height_m}"
        )
    _positive("termination.max_tilt_rad", t.max_tilt_rad)
    r = cfg.reward
    keys = set(r.scales.keys())
    if keys != set(REWARD_TERMS):
        raise ValueError(
            f"reward.scales must have exactly the terms {list(REWARD_TERMS)}; unknown "
            f"{sorted(keys - set(REWARD_TERMS))}, missing {sorted(set(REWARD_TERMS) - keys)}"
        )
    for k in REWARD_TERMS:
        if not np.isfinite(float(r.scales[k])):
            raise ValueError(f"reward.scales.{k} must be finite, got {r.scales[k]!r}")
    for name in ("tracking_sigma", "swing_height_m", "feet_phase_sigma_m2", "contact_height_m"):
        _positive(f"reward.{name}", r[name])
    lo, hi = commands.check_range("reward.air_time_range_s", r.air_time_range_s)
    if lo < 0.0:
        raise ValueError(f"reward.air_time_range_s must have low >= 0 s, got {(lo, hi)}")
    if not float(r.command_threshold_mps) >= 0.0:
        raise ValueError(
            f"reward.command_threshold_mps must be >= 0, got {r.command_threshold_mps!r}"
        )
    if not 0.0 < float(r.soft_joint_limit_factor) <= 1.0:
        raise ValueError(
            f"reward.soft_joint_limit_factor must be in (0, 1], got {r.soft_joint_limit_factor}"
        )
    w = np.asarray(r.pose_weights, np.float64)
    if w.shape != (c.NUM_LEG_MOTORS,) or not np.all(w >= 0.0):
        raise ValueError(
            f"reward.pose_weights must be {c.NUM_LEG_MOTORS} weights >= 0, got {r.pose_weights!r}"
        )
    if not isinstance(r.clip_at_zero, bool | np.bool_):
        raise ValueError(f"reward.clip_at_zero must be true or false, got {r.clip_at_zero!r}")


def swing_height_profile(phase: jax.Array, swing_height_m) -> jax.Array:
    """Desired sole height (m) at gait phase ``phase`` (rad, [-π, π)), Playground's
    profile (gait.get_rz): a smoothstep rise from 0 at -π to ``swing_height_m`` at 0, and
    back down to 0 at π."""
    x = (phase + jnp.pi) / (2.0 * jnp.pi)
    up = reg.smoothstep(2.0 * x)
    down = 1.0 - reg.smoothstep(2.0 * x - 1.0)
    return swing_height_m * jnp.where(x <= 0.5, up, down)


def reward_terms(
    cfg: ml_collections.ConfigDict,
    *,
    command: jax.Array,
    velocity: jax.Array,
    angvel_body: jax.Array,
    angvel_world: jax.Array,
    rpy: jax.Array,
    torque_abs_sum: jax.Array,
    action: jax.Array,
    last_action: jax.Array,
    air_time_s: jax.Array,
    first_contact: jax.Array,
    contact: jax.Array,
    foot_velocity_xy: jax.Array,
    foot_height: jax.Array,
    clock_phase: jax.Array,
    joint_pos: jax.Array,
    pose: jax.Array,
    done: jax.Array,
) -> jax.Array:
    """The unweighted terms [len(REWARD_TERMS)] (order `REWARD_TERMS`; NaN -> 0).

    Args:
      cfg: the ``reward`` section.
      command: [2] (m/s, heading frame); velocity: [2] pelvis velocity, same frame.
      angvel_body, angvel_world: [3] pelvis angular velocity (rad/s), pelvis / world frame.
      rpy: [3] pelvis roll, pitch, yaw (rad).
      torque_abs_sum: [] mean over the tick of Σ|τ| (N·m, joint side).
      action, last_action: [10] this tick's and the previous tick's action.
      air_time_s: [2] time in the air including this tick (s); first_contact, contact: [2]
        bool, touchdown this tick / sole on the floor.
      foot_velocity_xy: [2, 2] horizontal foot velocities (m/s, world).
      foot_height: [2] lowest sole points above the floor (m).
      clock_phase: [] the left foot's gait phase (rad); the right runs π behind.
      joint_pos: [10] (rad); pose: [10] the home pose (rad).
      done: [] the episode ends on this tick.
    """
    sigma = float(cfg.tracking_sigma)
    cmd_norm = jnp.linalg.norm(command)
    moving = cmd_norm > float(cfg.command_threshold_mps)
    gravity = jc.gravity_in_pelvis(rpy)
    t_min, t_max = (float(v) for v in cfg.air_time_range_s)
    air = jnp.minimum((air_time_s - t_min) * first_contact, t_max - t_min)
    phases = jnp.stack([clock_phase, clock_phase + jnp.pi])
    phases = jnp.mod(phases + jnp.pi, 2.0 * jnp.pi) - jnp.pi
    target_h = swing_height_profile(phases, float(cfg.swing_height_m))
    dev = joint_pos - pose
    roll_weight = jnp.where(jnp.abs(command[1]) > float(cfg.command_threshold_mps), 0.0, 1.0)
    hip_dev = roll_weight * jnp.sum(jnp.abs(dev[jnp.array(_HIP_ROLL)])) + jnp.sum(
        jnp.abs(dev[jnp.array(_HIP_YAW)])
    )
    low, high = jc.joint_limits()
    mid, half = 0.5 * (low + high), 0.5 * (high - low) * float(cfg.soft_joint_limit_factor)
    over = jnp.maximum(mid - half - joint_pos, 0.0) + jnp.maximum(joint_pos - mid - half, 0.0)
    pose_w = jnp.asarray(np.tile(np.asarray(cfg.pose_weights, np.float32), 2))
    terms = jnp.stack(
        [
            jnp.exp(-jnp.sum((command - velocity) ** 2) / sigma),
            jnp.exp(-(angvel_body[2] ** 2) / sigma),
            jnp.sum(angvel_world[:2] ** 2),
            jnp.sum(gravity[:2] ** 2),
            torque_abs_sum,
            jnp.sum((action - last_action) ** 2),
            jnp.sum(air) * moving,
            jnp.sum(jnp.sum(foot_velocity_xy**2, axis=-1) * contact),
            jnp.exp(-jnp.sum((foot_height - target_h) ** 2) / float(cfg.feet_phase_sigma_m2)),
            hip_dev,
            jnp.sum(jnp.abs(dev[jnp.array(_KNEE)])),
            jnp.sum(over),
            jnp.sum(pose_w * dev**2),
            jnp.sum(jnp.abs(dev)) * ~moving,
            jnp.ones(()),
            jnp.asarray(done, jnp.float32),
        ]
    )
    return jnp.nan_to_num(terms.astype(jnp.float32), nan=0.0)


class CassieJoystick(Env):
    """Cassie on flat ground under joint PD targets from a policy (Brax `Env` interface)."""

    def __init__(self, config: ml_collections.ConfigDict | None = None):
        cfg = default_config() if config is None else config
        validate_config(cfg)
        self._config = cfg
        self.mj_model = load_mj_model(cfg.model_variant, path=cfg.model_path or None)
        self._sys = mjx.put_model(self.mj_model)
        dt = float(self.mj_model.opt.timestep)
        n_sub = cfg.control_dt_s / dt
        if abs(n_sub - round(n_sub)) > 1e-6 or round(n_sub) < 1:
            raise ValueError(
                f"control_dt_s={cfg.control_dt_s} is not a whole number of model timesteps ({dt})"
            )
        self.n_substeps = int(round(n_sub))
        self.physics_dt = dt
        self._home_qpos = jnp.asarray(self.mj_model.key(c.HOME_KEYFRAME).qpos, jnp.float32)
        #: The home pose of the motors [10] (rad): the PD targets at action 0.
        self.default_pose = jc.default_pose(self.mj_model)
        # The action enters as the controller's "policy parameters": the env and a deployed
        # controller run the same step function.
        self.controller = jc.make_joystick_controller(
            dt_s=dt,
            tick_substeps=self.n_substeps,
            config=cfg.controller,
            policy_fn=lambda action, _x: action,
            pose=self.default_pose,
        )
        #: Site ids of the toe and heel points (`constants.SOLE_SITES`) and the foot points.
        self.sole_site_ids = np.array([self.mj_model.site(n).id for n in c.SOLE_SITES])
        self.foot_site_ids = np.array([self.mj_model.site(n).id for n in c.FOOT_SITES])
        self.pelvis_body_id = self.mj_model.body(c.PELVIS_BODY).id
        #: Motor gear ratios [10]: ctrl = joint torque / gear.
        self.motor_gear = jnp.asarray(c.MOTOR_GEAR, jnp.float32)
        self._scales = jnp.array([cfg.reward.scales[k] for k in REWARD_TERMS], jnp.float32)
        self._resample_times = jnp.asarray(
            sorted(cfg.command.resample_times_s) or [1e9], jnp.float32
        )

    # ----------------------------------------------------------------- Brax API
    @property
    def sys(self) -> mjx.Model:
        """The MJX model that `reset` and `step` simulate (settable, as Brax wrappers do)."""
        return self._sys

    @sys.setter
    def sys(self, model: mjx.Model) -> None:
        self._sys = model

    @property
    def config(self) -> ml_collections.ConfigDict:
        return self._config

    @property
    def dt(self) -> float:
        """Control tick (s)."""
        return float(self._config.control_dt_s)

    @property
    def observation_size(self) -> int:
        return jc.OBS_SIZE

    @property
    def action_size(self) -> int:
        return jc.NUM_ACTIONS

    @property
    def backend(self) -> str:
        return "mjx"

    def reset(self, rng: jax.Array) -> State:
        return self.reset_with_model(self.sys, rng)

    def reset_with_command(self, rng: jax.Array, command: jax.Array) -> State:
        """`reset` with a fixed command [2] (m/s) held for the whole episode."""
        return self.reset_with_model(self.sys, rng, command)

    def step(self, state: State, action: jax.Array) -> State:
        return self.step_with_model(self.sys, state, action)

    # ------------------------------------------------------------ with a model
    def sample_command(self, rng: jax.Array) -> jax.Array:
        """Uniform command [2] (m/s) in the configured ranges; zero with zero_probability."""
        return commands.sample_command(rng, self._config.command)

    def validate_command(self, command) -> np.ndarray:
        """Host-side check of a fixed command [2] (m/s); raises ValueError outside the ranges."""
        return commands.validate_command(command, self._config.command)

    def sample_push(self, rng: jax.Array) -> dict:
        """Push schedule: force [3] (N, horizontal, random direction), start and end (s)."""
        return commands.sample_push(rng, self._config.push)

    def reset_with_model(
        self, model: mjx.Model, rng: jax.Array, command: jax.Array | None = None
    ) -> State:
        """Standing at `home`, a sampled command (or a given one, then held for the whole
        episode: `command.resample_times_s` does not apply), a sampled push schedule; the
        gait clock at 0, the last action 0."""
        rng, k_cmd, k_push = jax.random.split(rng, 3)
        data = mjx.make_data(model)
        data = data.replace(qpos=self._home_qpos, qvel=jnp.zeros(c.NV, jnp.float32))
        data = mjx.forward(model, data)
        cmd = self.sample_command(k_cmd) if command is None else jnp.asarray(command, jnp.float32)
        hobs = self.hzd_observation(data, cmd)
        ctrl_state = self.controller.init(hobs)
        info = {
            **self._robust_info(rng, cmd, hobs),
            "rng": rng,
            "command": cmd,
            "command_fixed": jnp.asarray(command is not None),
            "ctrl_state": ctrl_state,
            "time_s": jnp.zeros((), jnp.float32),
            "feet_air_time_s": jnp.zeros(2, jnp.float32),
            "last_contact": jnp.ones(2, bool),  # both soles on the floor at home
            **self.sample_push(k_push),
        }
        obs = self._observation(
            self._perceived(rng, data, hobs, info.get("obs_line"), info), ctrl_state
        )
        zero = jnp.zeros((), jnp.float32)
        metrics = {name: zero for name in METRICS}
        return State(data, obs, zero, zero, metrics, info)

    def step_with_model(self, model: mjx.Model, state: State, action: jax.Array) -> State:
        """One control tick of ``model`` under ``action`` [10]: simulate, then reward,
        termination and the per-tick metrics (`METRICS`)."""
        info = state.info
        cmd, sched = self._next_command(info)
        data, cs, tau_abs, line = self._physics_tick(
            model, state.pipeline_state, info, jnp.asarray(action, jnp.float32), cmd
        )

        finite = jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel))
        data = jax.tree.map(
            lambda new, old: jnp.where(finite, new, old), data, state.pipeline_state
        )
        cs = jax.tree.map(lambda new, old: jnp.where(finite, new, old), cs, info["ctrl_state"])
        hobs = self.hzd_observation(data, cmd)
        if line is not None:
            line = jax.tree.map(
                lambda new, old: jnp.where(finite, new, old), line, info["obs_line"]
            )
            sched["obs_line"] = line
        # The policy sees what the controller will see at the next substep (delayed, noisy);
        # the reward and the termination the truth.
        obs = self._observation(self._perceived(info["rng"], data, hobs, line, info), cs)

        contact = hobs.foot_height < float(self._config.reward.contact_height_m)
        # Playground's touchdown: in the air before (air time > 0), on the floor now or at
        # the last tick (the filter against one-tick contact flicker).
        first_contact = (info["feet_air_time_s"] > 0.0) & (contact | info["last_contact"])
        air_time = info["feet_air_time_s"] + self.dt
        feet_before = state.pipeline_state.site_xpos[self.foot_site_ids, :2]
        foot_vel = (data.site_xpos[self.foot_site_ids, :2] - feet_before) / self.dt
        fell = termination.fell(data.qpos, hobs.rpy, self._config.termination)
        done = fell | ~finite
        pelvis_rot = data.xmat[self.pelvis_body_id]
        terms = reward_terms(
            self._config.reward,
            command=cmd,
            velocity=hobs.velocity,
            angvel_body=hobs.rpy_rate,
            angvel_world=pelvis_rot @ hobs.rpy_rate,
            rpy=hobs.rpy,
            torque_abs_sum=tau_abs / self.n_substeps,
            action=cs.last_action,
            last_action=info["ctrl_state"].last_action,
            air_time_s=air_time,
            first_contact=first_contact,
            contact=contact,
            foot_velocity_xy=foot_vel,
            foot_height=hobs.foot_height,
            clock_phase=cs.clock_phase,
            joint_pos=hobs.joint_pos,
            pose=jnp.asarray(self.default_pose),
            done=done,
        )
        weighted = self._scales * terms * self.dt
        reward = jnp.sum(weighted)
        if self._config.reward.clip_at_zero:
            reward = jnp.maximum(reward, 0.0)
        reward = jnp.where(finite, reward, 0.0)

        # Keep keys that wrappers added to the metrics (Brax's EvalWrapper adds 'reward').
        metrics = dict(state.metrics)
        metrics.update({f"reward/{k}": weighted[i] for i, k in enumerate(REWARD_TERMS)})
        # The same tracking metrics as the HZD task, from the same step clock.
        metrics.update(walk_env.CassieWalk._step_metrics(cs.hzd, info["ctrl_state"].hzd, cmd))
        new_info = {
            **info,
            **sched,
            "command": cmd,
            "ctrl_state": cs,
            "time_s": info["time_s"] + self.dt,
            "feet_air_time_s": air_time * ~contact,
            "last_contact": contact,
        }
        return state.replace(
            pipeline_state=data,
            obs=obs,
            reward=reward,
            done=done.astype(jnp.float32),
            metrics=metrics,
            info=new_info,
        )

    # ---------------------------------------------------------------- helpers
    def hzd_observation(self, data: mjx.Data, cmd: jax.Array) -> hzd.HZDObservation:
        """What the controller reads, from MJX data and a command [2] (m/s)."""
        return sensors.hzd_observation(
            data.qpos, data.qvel, data.site_xpos[self.sole_site_ids, 2], cmd
        )

    def _physics_tick(self, model, data, info, action, cmd):
        """`n_substeps` physics steps of the controller under ``action`` and the push
        schedule. Returns (data, controller state, Σ_substeps Σ|τ| (N·m), the observation
        delay line (None without a delay, `perception`))."""
        perceived = perception.enabled(self._config.observation)

        def substep(carry, _):
            data, cs, tau_abs, line = carry
            seen = self.hzd_observation(data, cmd)
            if perceived:
                seen, line = self._perceive(info["rng"], data, seen, line, info)
            tau, cs = self.controller.step(action, cs, seen)
            t = data.time
            push_on = (t >= info["push_start_s"]) & (t < info["push_end_s"])
            xfrc = data.xfrc_applied.at[self.pelvis_body_id, :3].set(
                jnp.where(push_on, info["push_force_N"], 0.0)
            )
            data = data.replace(ctrl=tau / self.motor_gear, xfrc_applied=xfrc)
            data = mjx.step(model, data)
            return (data, cs, tau_abs + jnp.sum(jnp.abs(tau)), line), None

        init = (data, info["ctrl_state"], jnp.zeros(()), info.get("obs_line"))
        out, _ = jax.lax.scan(substep, init, None, self.n_substeps)
        return out

    def _next_command(self, info) -> tuple[jax.Array, dict]:
        """(command [2] (m/s) of this tick, updated schedule entries of ``info``): a fresh
        draw at the resample times, and with `schedule` on at Poisson switches, ramped
        (the draws of `CassieWalk._next_command`)."""
        t0, t1 = info["time_s"], info["time_s"] + self.dt
        crossed = jnp.any((self._resample_times > t0) & (self._resample_times <= t1))
        fresh = self.sample_command(jax.random.fold_in(info["rng"], jnp.int32(t1 * 1000)))
        cfg = self._config.command
        if not schedule.enabled(cfg):
            crossed = crossed & ~info["command_fixed"]
            return jnp.where(crossed, fresh, info["command"]), {}
        tick = jnp.round(t1 / self.dt).astype(jnp.int32)
        poisson = schedule.switch_now(info["rng"], tick, float(cfg.switch_rate_hz), self.dt)
        switch = (crossed | poisson) & ~info["command_fixed"]
        sched = {k: info[k] for k in schedule.schedule_init(info["command"])}
        return schedule.schedule_step(
            sched, info["command"], fresh, switch, t0, t1, float(cfg.ramp_s)
        )

    def _perceive(self, rng, data, hobs, line, info):
        """(perceived HZDObservation, line with the truth ``hobs`` pushed) at ``data.time``."""
        step_i = jnp.round(data.time / self.physics_dt).astype(jnp.int32)
        delay_steps = info.get("obs_delay_steps", 0)
        return perception.perceive(rng, step_i, line, delay_steps, hobs, self._config.observation)

    def _perceived(self, rng, data, hobs, line, info) -> hzd.HZDObservation:
        """What the controller's next substep will read (the truth when perception is off):
        the same delay and the same noise draw, without keeping the push."""
        if not perception.enabled(self._config.observation):
            return hobs
        return self._perceive(rng, data, hobs, line, info)[0]

    def _robust_info(self, rng: jax.Array, cmd: jax.Array, hobs: hzd.HZDObservation) -> dict:
        """The ``info`` entries of the command schedule and the perception, when on."""
        info = schedule.schedule_init(cmd) if schedule.enabled(self._config.command) else {}
        obs_cfg = self._config.observation
        if perception.delayed(obs_cfg):
            info["obs_line"] = perception.perception_init(hobs, obs_cfg, self.physics_dt)
            info["obs_delay_steps"] = perception.sample_delay_steps(rng, obs_cfg, self.physics_dt)
        return info

    def _observation(self, hobs: hzd.HZDObservation, cs: jc.JoystickState) -> jax.Array:
        """The policy input [OBS_SIZE] the controller would build at its next query."""
        return jc.joystick_observation(
            hobs, jc.clock_features(cs.clock_phase), cs.last_action, self.default_pose
        )


def make_joystick_env(overrides: dict | None = None) -> CassieJoystick:
    """A `CassieJoystick` with `default_config()` updated from a flat {'a.b': value} dict
    (`runs.overrides.apply_overrides`)."""
    cfg = default_config()
    if overrides:
        apply_overrides(cfg, overrides)
    return CassieJoystick(cfg)
