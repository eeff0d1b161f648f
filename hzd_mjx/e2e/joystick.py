"""The end-to-end joystick task: Cassie in MJX driven by joint position targets, a Brax `Env`.

The end-to-end baseline (`ppo_mlp`): a policy outputs PD targets for the 10 motors at the
50 Hz control rate, the practitioner's recipe of MuJoCo Playground's joystick tasks, and
is compared with the HZD policy (`cassie.env.CassieWalk`) on the same robot, commands,
pushes, randomisation, perception, termination and tracking metrics.

One `step` is one control tick (``control_dt_s`` = 0.02 s): `n_substeps` (10) physics
steps of 0.002 s under `lax.scan`, stepping the deployable `e2e.controller`
(`make_joystick_controller`) with the action as its "policy" output, so the env and the
deployed controller compute the same torques (tests/test_e2e_joystick.py checks it):
the PD targets ``default pose + action_scale × action`` are held for the tick and the PD
torque is recomputed every substep. `reset` and `step` use `self.sys` (Brax's
domain-randomisation wrapper swaps it); `reset_with_model` / `step_with_model` take the
model.

Action [10] in [-1, 1] (NaN -> 0): one per motor, left leg first (hip roll, yaw, pitch,
knee, foot). Observation [`controller.OBS_SIZE` = 42], `controller.OBS_LAYOUT`: pelvis
angular rate, gravity in the pelvis frame, joint positions - default pose, joint velocities, last
action, command, heading-frame velocity, gait clock (sin, cos); what the controller's next
substep reads (delayed and noisy when ``observation`` asks for it).

Reward (``reward``): r = max(0, dt × Σ_k scale_k × term_k) per tick, the weighted terms
logged as ``reward/<term>`` (scale × term × dt, so they sum to the reward before the
clip). Terms, scales and settings come from MuJoCo Playground's biped joystick tasks
(google-deepmind/mujoco_playground, ``mujoco_playground/_src/locomotion/``:
berkeley_humanoid/joystick.py at 221a3747, g1/joystick.py, t1/joystick.py and
go1/joystick.py at 1cd9da9e); the default scales are berkeley_humanoid's:

  tracking_lin_vel      +1.0    exp(-|cmd - v_xy|² / tracking_sigma); v heading frame
  tracking_step_vel     +1.0    exp(-|(cmd - v_f) / step_velocity_sigma_mps|²), v_f the
                                step clock's filtered velocity: the HZD task's velocity
                                kernel (not Playground's), as sharp as the ES preset's
  tracking_ang_vel      +0.5    exp(-(ω_z - ω_z*)² / tracking_sigma): the commanded yaw
                                rate ω_z*, 0 unless the task turns (as Playground's)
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

``tracking_sigma`` 0.25 (g1, t1, go1; berkeley_humanoid 0.5): at a 0.1 m/s error it
costs 4 % of its term, the HZD kernel at the ES ``fast`` preset's 0.15 m/s 36 %, so the
second term is the one that tells the pass bar (0.1 m/s) apart, the first the slope far
from the command. Contact: a sole within
``contact_height_m`` of the floor (Playground reads contact sensors).

Commands [vx, vy] (m/s, heading frame, ``command``; [vx, vy, yaw rate] for a task that
turns, ``command.yaw_rate_range_radps``, the observation's command block then 3 long) are
drawn at reset and at
``command.resample_times_s``, with the Poisson switches and ramps of `cassie.schedule`
when configured, and slew-limited by ``command.max_accel_mps2`` exactly as the walking
controller shapes them for the HZD policy: as in `CassieWalk`, the policy and the reward see
the shaped command (``info["command_shaped"]``), the tracking metrics the one asked for;
pushes on the pelvis through ``xfrc_applied`` (``push``); termination on a fall
(`termination.fell`) or a non-finite state, which is replaced by the last finite one.

Per-tick metrics (`METRICS`, zero at reset): ``reward/<term>``, ``num_steps``,
``velocity_error_mps``, ``step_ended``, ``step_abs_error_v{x,y}_mps``, from the walking-step
clock the controller keeps (``info["ctrl_state"].hzd``) exactly as `CassieWalk` computes
them, so the same tracking evaluation reads both tasks.

Left out of Playground's recipe: its reset randomisation (joint angles ×U(0.5, 1.5),
xy, yaw and base velocities: Cassie's closed leg chains start at ``home``, as in
`CassieWalk`), its velocity-kick pushes (the push schedule of `CassieWalk` instead), its
observation noise (``observation`` instead) and the per-episode gait-frequency draw (fixed
``controller.gait_frequency_hz``); the privileged critic observation is the PPO trainer's
(`hzd_mjx.ppo.privileged`).
"""

import jax
import jax.numpy as jnp
import ml_collections
from brax.envs.base import State
from mujoco import mjx

import hzd_mjx.e2e.controller as jc
import hzd_mjx.e2e.rewards as rewards
from hzd_mjx.cassie import commands, perception, physics, termination
from hzd_mjx.cassie import randomize as randomize_lib
from hzd_mjx.cassie.task import TRACKING_METRICS, CassieTask, keep_finite
from hzd_mjx.e2e.rewards import (
    REWARD_TERMS,
    default_reward_config,
    reward_terms,
    swing_height_profile,
)
from hzd_mjx.hzd import controller as hzd
from hzd_mjx.runs.overrides import apply_overrides
from hzd_mjx.scan_carry import batched_like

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

#: The per-tick `state.metrics`, zero at reset (the tracking keys as in `cassie.env.METRICS`).
METRICS = (*(f"reward/{k}" for k in REWARD_TERMS), *TRACKING_METRICS)


def default_config() -> ml_collections.ConfigDict:
    """Task settings; locked, so a misspelt key raises."""
    cfg = ml_collections.ConfigDict()
    cfg.model_variant = "mjx"
    cfg.model_path = ""  # empty: the shipped file of model_variant
    cfg.control_dt_s = 0.02
    cfg.command = commands.default_command_config()
    cfg.push = commands.default_push_config()
    cfg.randomize = randomize_lib.default_config()
    cfg.termination = termination.default_config()
    cfg.observation = perception.default_config()
    cfg.controller = jc.default_config()
    cfg.reward = default_reward_config()
    cfg.lock()
    return cfg


def validate_config(cfg: ml_collections.ConfigDict) -> None:
    """Raise ValueError naming the first bad setting."""
    rewards.check_positive("control_dt_s", cfg.control_dt_s)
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
    rewards.check_positive("termination.max_tilt_rad", t.max_tilt_rad)
    rewards.validate_config(cfg.reward)


class CassieJoystick(CassieTask):
    """Cassie on flat ground under joint PD targets from a policy (Brax `Env` interface)."""

    def __init__(self, config: ml_collections.ConfigDict | None = None):
        cfg = default_config() if config is None else config
        validate_config(cfg)
        super().__init__(cfg)
        #: The default pose of the motors [10] (rad): the PD targets at action 0 (``home``
        #: + ``controller.pose_offset``).
        self.default_pose = jc.default_pose(self.mj_model, cfg.controller)
        # The action enters as the controller's "policy parameters": the env and a deployed
        # controller run the same step function.
        self.controller = jc.make_joystick_controller(
            dt_s=self.physics_dt,
            tick_substeps=self.n_substeps,
            config=cfg.controller,
            policy_fn=lambda action, _x: action,
            pose=self.default_pose,
        )
        self._scales = jnp.array([cfg.reward.scales[k] for k in REWARD_TERMS], jnp.float32)

    # ----------------------------------------------------------------- Brax API
    @property
    def observation_size(self) -> int:
        return jc.OBS_SIZE + self.command_size - 2  # a yaw-rate command adds one

    @property
    def action_size(self) -> int:
        return jc.NUM_ACTIONS

    def reset_from_home(
        self, data: mjx.Data, rng: jax.Array, command: jax.Array | None = None
    ) -> State:
        """From ``data``, the model's `home` state at rest (`CassieTask.reset_from_home`): a
        sampled command (or a given one, then held for the whole
        episode: `command.resample_times_s` does not apply), a sampled push schedule; the
        gait clock at 0, the last action 0."""
        rng, k_cmd, k_push = jax.random.split(rng, 3)
        cmd = self.sample_command(k_cmd) if command is None else self._given_command(command)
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
            **self._shaping_info(cmd),
        }
        obs = self._observation(
            self._perceived(rng, data, hobs, info.get("obs_line"), info), ctrl_state
        )
        zero = jnp.zeros((), jnp.float32)
        names = (*(f"reward/{k}" for k in REWARD_TERMS), *self.tracking_metrics)
        metrics = {name: zero for name in names}
        return State(data, obs, zero, zero, metrics, info)

    def step_with_model(self, model: mjx.Model, state: State, action: jax.Array) -> State:
        """One control tick of ``model`` under ``action`` [10]: simulate, then reward,
        termination and the per-tick metrics (`METRICS`)."""
        info = state.info
        cmd, sched = self._next_command(info)
        read = self._read_command(info, cmd, sched)  # what the controller and the policy read
        data, cs, tau_abs, line = self._physics_tick(
            model, state.pipeline_state, info, jnp.asarray(action, jnp.float32), read
        )

        finite = jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel))
        data = keep_finite(finite, data, state.pipeline_state)
        cs = keep_finite(finite, cs, info["ctrl_state"])
        hobs = self.hzd_observation(data, read)
        if line is not None:
            line = keep_finite(finite, line, info["obs_line"])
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
            command=read,
            velocity=hobs.velocity,
            velocity_filtered=cs.hzd.velocity_filtered,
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
        metrics.update(self._step_metrics(cs.hzd, info["ctrl_state"].hzd, cmd))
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
            data = self._push_force(data, info).replace(ctrl=tau / self.motor_gear)
            data = physics.step(model, data)
            return (data, cs, tau_abs + jnp.sum(jnp.abs(tau)), line), None

        init = (data, info["ctrl_state"], jnp.zeros(()), info.get("obs_line"))
        init = batched_like(init, jax.random.key_data(info["rng"]), action)
        out, _ = jax.lax.scan(substep, init, None, self.n_substeps)
        return out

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
