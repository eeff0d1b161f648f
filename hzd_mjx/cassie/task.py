"""What every Cassie task in MJX shares, as a Brax `Env` base class: the model and its
control tick, the command and push schedules, the perceived observation, the tracking
metrics of the walking-step clock.

`cassie.env.CassieWalk` (the HZD controller under the paper's policy) and
`e2e.joystick.CassieJoystick` (joint PD targets from an end-to-end policy) subclass it and
add their action, observation, controller, reward and the two methods with a model:
``reset_from_home(data, rng, command=None)`` (a reset from the model's home state, which
``reset_with_model(model, rng, command=None)`` computes) and ``step_with_model(model, state,
action)``.
`reset` and `step` use `self.sys` (the mjx.Model; Brax's domain-randomisation wrapper swaps
it).

The subclass keeps in ``state.info``: ``rng`` (the episode key), ``command``
[`command_size`] (m/s; the yaw rate in rad/s, for a task that turns), ``command_fixed``,
``time_s``, the push schedule (`commands.sample_push`), and with the command schedule or a
delayed observation on, the entries of :meth:`_robust_info`.
"""

import jax
import jax.numpy as jnp
import ml_collections
import numpy as np
from brax.envs.base import Env
from mujoco import mjx

from hzd_mjx import walking_controller as wc
from hzd_mjx.cassie import commands, perception, physics, schedule, sensors
from hzd_mjx.cassie import constants as c
from hzd_mjx.cassie.model import load_mj_model
from hzd_mjx.hzd import controller as hzd

#: The tracking metrics every task reports per tick (`CassieTask._step_metrics`), after its
#: ``reward/<term>`` keys.
TRACKING_METRICS = (
    "num_steps",
    "velocity_error_mps",
    "step_ended",
    "step_abs_error_vx_mps",
    "step_abs_error_vy_mps",
)
#: The tracking metric a task that turns reports besides (`CassieTask.tracking_metrics`).
TURNING_METRICS = ("step_abs_error_yaw_rate_radps",)


class CassieTask(Env):
    """The shared part of the Cassie tasks; ``config`` needs ``model_variant``,
    ``model_path``, ``control_dt_s``, ``command``, ``push`` and ``observation``."""

    def __init__(self, cfg: ml_collections.ConfigDict):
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
        #: Site ids of the toe and heel points (`constants.SOLE_SITES`) and the foot points.
        self.sole_site_ids = np.array([self.mj_model.site(n).id for n in c.SOLE_SITES])
        self.foot_site_ids = np.array([self.mj_model.site(n).id for n in c.FOOT_SITES])
        self.pelvis_body_id = self.mj_model.body(c.PELVIS_BODY).id
        #: Motor gear ratios [10]: ctrl = joint torque / gear.
        self.motor_gear = jnp.asarray(c.MOTOR_GEAR, jnp.float32)
        self._resample_times = jnp.asarray(
            sorted(cfg.command.resample_times_s) or [1e9], jnp.float32
        )
        #: Components of the command: 2 (vx, vy), 3 with a yaw rate (`commands.turns`).
        self.command_size = commands.command_size(cfg.command)
        #: The tracking metrics of `_step_metrics` (with the yaw rate's when it turns).
        self.tracking_metrics = TRACKING_METRICS + (
            TURNING_METRICS if self.command_size == 3 else ()
        )
        #: Per-axis command change per tick [`command_size`] (m/s, rad/s), None without
        #: shaping (``command.max_accel_mps2``; a pair of rates leaves a yaw rate unshaped).
        self.command_step = wc.command_step_limit(
            cfg.command.max_accel_mps2, self.dt, self.command_size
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
    def backend(self) -> str:
        return "mjx"

    def reset(self, rng: jax.Array):
        return self.reset_with_model(self.sys, rng)

    def reset_with_command(self, rng: jax.Array, command: jax.Array):
        """`reset` with a fixed command (vx, vy[, yaw_rate]) (m/s, rad/s) held for the whole
        episode (`commands.fit_command`: a planar command to a turning task is yaw rate 0)."""
        return self.reset_with_model(self.sys, rng, command)

    def step(self, state, action: jax.Array):
        return self.step_with_model(self.sys, state, action)

    def reset_with_model(self, model: mjx.Model, rng: jax.Array, command=None):
        """A new episode on ``model``: `reset_from_home` from its ``home`` standing state."""
        return self.reset_from_home(self._home_data(model), rng, command)

    def reset_from_home(self, data: mjx.Data, rng: jax.Array, command=None):
        """A new episode from ``data``, the model's ``home`` state (`_home_data`): the part
        of a reset that draws the command, push and clocks, without physics. A batched
        trainer that keeps each env's home state resets through it without an
        `mjx.forward` (`ppo.wrappers.FreshResetWrapper`)."""
        raise NotImplementedError

    def step_with_model(self, model: mjx.Model, state, action: jax.Array):
        raise NotImplementedError

    # ------------------------------------------------------ commands and pushes
    def sample_command(self, rng: jax.Array) -> jax.Array:
        """Uniform command [`command_size`] in the configured ranges; zero with
        zero_probability."""
        return commands.sample_command(rng, self._config.command)

    def validate_command(self, command) -> np.ndarray:
        """Host-side check of a fixed command (vx, vy[, yaw_rate]); raises ValueError outside
        the ranges; returns it as [`command_size`]."""
        return commands.validate_command(command, self._config.command)

    def _given_command(self, command) -> jax.Array:
        """A command passed to a reset as [`command_size`] float32 (`commands.fit_command`)."""
        return jnp.asarray(commands.fit_command(command, self.command_size), jnp.float32)

    def sample_push(self, rng: jax.Array) -> dict:
        """Push schedule: force [3] (N, horizontal, random direction), start and end (s)."""
        return commands.sample_push(rng, self._config.push)

    def _home_data(self, model: mjx.Model) -> mjx.Data:
        """Standing at the ``home`` keyframe, at rest, kinematics computed."""
        data = mjx.make_data(model)
        data = data.replace(qpos=self._home_qpos, qvel=jnp.zeros(c.NV, jnp.float32))
        return physics.forward(model, data)

    def _push_force(self, data: mjx.Data, info) -> mjx.Data:
        """``data`` with the push schedule's force on the pelvis at ``data.time``."""
        t = data.time
        push_on = (t >= info["push_start_s"]) & (t < info["push_end_s"])
        xfrc = data.xfrc_applied.at[self.pelvis_body_id, :3].set(
            jnp.where(push_on, info["push_force_N"], 0.0)
        )
        return data.replace(xfrc_applied=xfrc)

    def _next_command(self, info) -> tuple[jax.Array, dict]:
        """(command [`command_size`] of this tick, updated schedule entries of ``info``): a fresh
        draw at the resample times, and with `schedule` on at Poisson switches, ramped."""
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

    def _shaping_info(self, cmd: jax.Array) -> dict:
        """The ``info`` entry of command shaping at a reset: the shaped command starts at the
        first one (shaping acts on changes); empty without shaping."""
        return {} if self.command_step is None else {"command_shaped": cmd}

    def _read_command(self, info, cmd: jax.Array, sched: dict) -> jax.Array:
        """The command this tick's controller, policy and reward read: ``cmd`` slew-limited
        per axis from ``info["command_shaped"]`` (the new value put in ``sched``), the deployed
        controller's `walking_controller.shape_command`; ``cmd`` itself without shaping."""
        if self.command_step is None:
            return cmd
        sched["command_shaped"] = wc.shape_command(info["command_shaped"], cmd, self.command_step)
        return sched["command_shaped"]

    # ---------------------------------------------------------------- sensing
    def hzd_observation(self, data: mjx.Data, cmd: jax.Array) -> hzd.HZDObservation:
        """What the controller reads, from MJX data and a command [`command_size`]."""
        return sensors.hzd_observation(
            data.qpos, data.qvel, data.site_xpos[self.sole_site_ids, 2], cmd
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

    # ---------------------------------------------------------------- metrics
    @staticmethod
    def _step_metrics(cs: hzd.HZDState, cs_before: hzd.HZDState, cmd: jax.Array) -> dict:
        """The tracking metrics of one tick from the walking-step clock (before, after);
        with a yaw-rate command also |that step's average yaw rate - command| (rad/s)."""
        ended = cs.num_steps > cs_before.num_steps
        err = jnp.where(ended, jnp.abs(cs.step_velocity - cmd[:2]), 0.0)
        out = {
            "num_steps": cs.num_steps.astype(jnp.float32),
            "velocity_error_mps": jnp.linalg.norm(cs.velocity_filtered - cmd[:2]),
            "step_ended": ended.astype(jnp.float32),
            "step_abs_error_vx_mps": err[0],
            "step_abs_error_vy_mps": err[1],
        }
        if cmd.shape[-1] == 3:
            yaw_err = jnp.where(ended, jnp.abs(cs.step_yaw_rate - cmd[2]), 0.0)
            out["step_abs_error_yaw_rate_radps"] = yaw_err
        return out


def keep_finite(finite: jax.Array, new, old):
    """``new`` where ``finite`` ([] bool), else ``old`` (a pytree): a non-finite physics
    state is replaced by the last finite one, so no NaN reaches any output."""
    return jax.tree.map(lambda n, o: jnp.where(finite, n, o), new, old)
