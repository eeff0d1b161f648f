"""The walking task: Cassie in MJX driven by the HZD controller, as a Brax `Env`.

One `step` is one control tick (`config.control_dt_s`): `n_substeps` physics steps under
`lax.scan`, the HZD torque recomputed at every substep from the current joint state.
`reset` and `step` use `self.sys` (the mjx.Model; Brax's domain-randomisation wrapper
swaps it); `reset_with_model` / `step_with_model` are the same with the model passed in.

Action: the policy's 45 sigmoid outputs, in [0, 1] (`action_range="unit"`) or [-1, 1]
(`"symmetric"`, for Brax's tanh policies); decoded by `policy.decode_outputs` into
`HZDParams`. As in the paper, an action is *latched* only at the first tick after a
stance switch (and at reset) and held for the walking step; actions passed at other
ticks are ignored (`walking_controller.Latch`, the same latch the deployed controller uses).

Observation [12] (the paper's inputs, `policy.OBS_NAMES`): desired vx, vy; average vx, vy
over the last walking step; average velocity error; pelvis roll, pitch, yaw; pelvis
angular rates. Velocities are in the heading (yaw) frame.

Reward: `rewards.py`; the weighted terms are logged as `reward/<name>`. Episodes end on a
fall (`termination.fell`) or on a non-finite state; a non-finite state is replaced by the
last finite one so no NaN reaches any output.

Per-tick metrics: `reward/<term>`, `num_steps` (walking steps so far), `velocity_error_mps`
(|filtered velocity - command|), `step_ended` (1.0 when a walking step ended during this
tick) and `step_abs_error_v{x,y}_mps` (|that step's average velocity - command| per axis
when one ended, else 0), from which a rollout gets the steady-state tracking error.
"""

import jax
import jax.numpy as jnp
import ml_collections
import numpy as np
from brax.envs.base import Env, State
from mujoco import mjx

from hzd_mjx import policy as pol
from hzd_mjx import walking_controller as wc
from hzd_mjx.cassie import commands, perception, rewards, schedule, sensors, termination
from hzd_mjx.cassie import constants as c
from hzd_mjx.cassie import randomize as randomize_lib
from hzd_mjx.cassie.model import load_mj_model
from hzd_mjx.cassie.rewards import REWARD_TERMS
from hzd_mjx.hzd import controller as hzd
from hzd_mjx.runs.overrides import apply_overrides

__all__ = [
    "METRICS",
    "REWARD_TERMS",
    "CassieWalk",
    "default_config",
    "make_env",
    "undisturbed_config",
]

#: The per-tick `state.metrics` (see the module docstring), zero at reset.
METRICS = (
    *(f"reward/{k}" for k in REWARD_TERMS),
    "num_steps",
    "velocity_error_mps",
    "step_ended",
    "step_abs_error_vx_mps",
    "step_abs_error_vy_mps",
)


def default_config() -> ml_collections.ConfigDict:
    """Task settings; locked, so a misspelt key raises."""
    cfg = ml_collections.ConfigDict()
    cfg.model_variant = "mjx"
    cfg.model_path = ""  # empty: the shipped file of model_variant
    cfg.control_dt_s = 0.02
    cfg.episode_length_s = 10.0
    cfg.action_range = "unit"  # or "symmetric"
    cfg.command = commands.default_command_config()
    cfg.reward = rewards.default_config()
    cfg.termination = termination.default_config()
    cfg.push = commands.default_push_config()
    cfg.policy = pol.default_config()
    cfg.randomize = randomize_lib.default_config()
    cfg.observation = perception.default_config()
    cfg.controller = hzd.default_config()
    cfg.lock()
    return cfg


def validate_config(cfg: ml_collections.ConfigDict) -> None:
    """Raise ValueError naming the first bad setting."""
    if cfg.action_range not in ("unit", "symmetric"):
        raise ValueError(f"action_range must be 'unit' or 'symmetric', got {cfg.action_range!r}")
    if not cfg.control_dt_s > 0:
        raise ValueError(f"control_dt_s must be positive, got {cfg.control_dt_s}")
    commands.validate_config(cfg.command, cfg.push)
    rewards.validate_config(cfg.reward)
    randomize_lib.validate_config(cfg.randomize)
    perception.validate_config(cfg.observation)


def undisturbed_config(cfg: ml_collections.ConfigDict) -> ml_collections.ConfigDict:
    """A copy of ``cfg`` without what a deployment brings (issue 18): no Poisson command
    switches or ramps, no push, the true observation. For an evaluation that should stay
    comparable with runs trained without them (the in-training tracking check)."""
    out = cfg.copy_and_resolve_references()
    out.command.switch_rate_hz = 0.0
    out.command.ramp_s = 0.0
    out.push.probability = 0.0
    out.observation = perception.default_config()
    return out


class CassieWalk(Env):
    """Cassie walking on flat ground under the HZD controller (Brax `Env` interface)."""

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
        ctrl_cfg = cfg.controller.copy_and_resolve_references()
        with ctrl_cfg.unlocked():
            ctrl_cfg.dt_s = dt
        self._ctrl_init, self._ctrl_step = hzd.make_hzd_controller(ctrl_cfg)
        self.bezier_degree = int(ctrl_cfg.bezier_degree)
        self.output_scaling = pol.output_scaling_from_config(cfg.policy, self.bezier_degree)
        self._home_qpos = jnp.asarray(self.mj_model.key(c.HOME_KEYFRAME).qpos, jnp.float32)
        #: Site ids of the toe and heel points (`constants.SOLE_SITES`) and the foot points.
        self.sole_site_ids = np.array([self.mj_model.site(n).id for n in c.SOLE_SITES])
        self.foot_site_ids = np.array([self.mj_model.site(n).id for n in c.FOOT_SITES])
        self.pelvis_body_id = self.mj_model.body(c.PELVIS_BODY).id
        #: Motor gear ratios [10]: ctrl = joint torque / gear.
        self.motor_gear = jnp.asarray(c.MOTOR_GEAR, jnp.float32)
        self._weights = rewards.weights(cfg.reward)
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
        return pol.NUM_OBS

    @property
    def action_size(self) -> int:
        return pol.num_outputs(self.bezier_degree)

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
        episode: `command.resample_times_s` does not apply), a sampled push schedule."""
        rng, k_cmd, k_push = jax.random.split(rng, 3)
        data = mjx.make_data(model)
        data = data.replace(qpos=self._home_qpos, qvel=jnp.zeros(c.NV, jnp.float32))
        data = mjx.forward(model, data)
        cmd = self.sample_command(k_cmd) if command is None else jnp.asarray(command, jnp.float32)
        hobs = self.hzd_observation(data, cmd)
        ctrl_state = self._ctrl_init(hobs)
        info = {
            **self._robust_info(rng, cmd, hobs),
            "rng": rng,
            "command": cmd,
            "command_fixed": jnp.asarray(command is not None),
            "ctrl_state": ctrl_state,
            "latch": wc.latch_init(hzd.nominal_params(self.bezier_degree)),
            "time_s": jnp.zeros((), jnp.float32),
            **self.sample_push(k_push),
        }
        obs = self._observation(
            self._perceived(rng, data, hobs, info.get("obs_line"), info), ctrl_state
        )
        zero = jnp.zeros((), jnp.float32)
        metrics = {name: zero for name in METRICS}
        return State(data, obs, zero, zero, metrics, info)

    def step_with_model(self, model: mjx.Model, state: State, action: jax.Array) -> State:
        """One control tick of ``model``: latch the action if a step just began, simulate,
        then reward, termination and the per-tick metrics (`METRICS`)."""
        info = state.info
        latch = wc.latch_take(info["latch"], self.params_from_action(action))
        cmd, sched = self._next_command(info)
        data, cs, switched, tau_sq, line = self._physics_tick(
            model, state.pipeline_state, info, latch, cmd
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
        terms = rewards.reward_terms(
            self._config.reward,
            velocity_error=cs.velocity_filtered - hobs.command,
            pelvis_height=data.qpos[2],
            rpy=hobs.rpy,
            rpy_rate=hobs.rpy_rate,
            torque_sq_mean=tau_sq / self.n_substeps,
            feet_xy=data.site_xpos[self.foot_site_ids, :2],
            com_xy=data.subtree_com[self.pelvis_body_id, :2],
        )
        weighted = self._weights * terms
        fell = termination.fell(data.qpos, hobs.rpy, self._config.termination)
        done = (fell | ~finite).astype(jnp.float32)
        reward = jnp.where(finite, jnp.sum(weighted), 0.0)

        # Keep keys that wrappers added to the metrics (Brax's EvalWrapper adds 'reward').
        metrics = dict(state.metrics)
        metrics.update({f"reward/{k}": weighted[i] for i, k in enumerate(REWARD_TERMS)})
        metrics.update(self._step_metrics(cs, info["ctrl_state"], cmd))
        new_info = {
            **info,
            **sched,
            "command": cmd,
            "ctrl_state": cs,
            "latch": wc.latch_rearm(latch, switched),
            "time_s": info["time_s"] + self.dt,
        }
        return state.replace(
            pipeline_state=data, obs=obs, reward=reward, done=done, metrics=metrics, info=new_info
        )

    # ---------------------------------------------------------------- helpers
    def params_from_action(self, action: jax.Array) -> hzd.HZDParams:
        """Action [45] (in `action_range`; NaN counts as mid-range) -> HZDParams through the
        configured output ranges."""
        action = jnp.asarray(action, jnp.float32)
        if self._config.action_range == "symmetric":
            action = 0.5 * (action + 1.0)
        action = jnp.clip(jnp.nan_to_num(action, nan=0.5), 0.0, 1.0)
        return pol.decode_outputs(action, self.output_scaling, self.bezier_degree)

    def hzd_observation(self, data: mjx.Data, cmd: jax.Array) -> hzd.HZDObservation:
        """What the HZD controller reads, from MJX data and a command [2] (m/s)."""
        return sensors.hzd_observation(
            data.qpos, data.qvel, data.site_xpos[self.sole_site_ids, 2], cmd
        )

    def _physics_tick(self, model, data, info, latch: wc.Latch, cmd):
        """`n_substeps` physics steps under the held parameters and the push schedule.
        Returns (data, ctrl_state, any switch [] bool, Σ mean((τ / τ_max)²), the observation
        delay line (None without a delay, `perception`))."""
        perceived = perception.enabled(self._config.observation)

        def substep(carry, _):
            data, cs, switched, tau_sq, line = carry
            seen = self.hzd_observation(data, cmd)
            if perceived:
                seen, line = self._perceive(info["rng"], data, seen, line, info)
            tau, cs = self._ctrl_step(latch.params, cs, seen)
            t = data.time
            push_on = (t >= info["push_start_s"]) & (t < info["push_end_s"])
            xfrc = data.xfrc_applied.at[self.pelvis_body_id, :3].set(
                jnp.where(push_on, info["push_force_N"], 0.0)
            )
            data = data.replace(ctrl=tau / self.motor_gear, xfrc_applied=xfrc)
            data = mjx.step(model, data)
            tau_sq = tau_sq + jnp.mean((tau / c.JOINT_TORQUE_LIMIT_NM) ** 2)
            return (data, cs, switched | cs.switched, tau_sq, line), None

        init = (data, info["ctrl_state"], jnp.zeros((), bool), jnp.zeros(()), info.get("obs_line"))
        out, _ = jax.lax.scan(substep, init, None, self.n_substeps)
        return out

    @staticmethod
    def _step_metrics(cs: hzd.HZDState, cs_before: hzd.HZDState, cmd: jax.Array) -> dict:
        ended = cs.num_steps > cs_before.num_steps
        err = jnp.where(ended, jnp.abs(cs.step_velocity - cmd), 0.0)
        return {
            "num_steps": cs.num_steps.astype(jnp.float32),
            "velocity_error_mps": jnp.linalg.norm(cs.velocity_filtered - cmd),
            "step_ended": ended.astype(jnp.float32),
            "step_abs_error_vx_mps": err[0],
            "step_abs_error_vy_mps": err[1],
        }

    def _next_command(self, info) -> tuple[jax.Array, dict]:
        """(command [2] (m/s) of this tick, updated schedule entries of ``info``): a fresh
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

    def _observation(self, hobs: hzd.HZDObservation, cs: hzd.HZDState) -> jax.Array:
        return pol.policy_observation(hobs, cs, bool(self._config.policy.mirror_observation))


def make_env(overrides: dict | None = None) -> CassieWalk:
    """A `CassieWalk` with `default_config()` updated from a flat {'a.b': value} dict (the
    run config's override rules, `runs.overrides.apply_overrides`)."""
    cfg = default_config()
    if overrides:
        apply_overrides(cfg, overrides)
    return CassieWalk(cfg)
