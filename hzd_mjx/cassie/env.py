"""The walking task: Cassie in MJX driven by the HZD controller, as a Brax `Env`.

One `step` is one control tick (`config.control_dt_s`): `n_substeps` physics steps under
`lax.scan`, the HZD torque recomputed at every substep from the current joint state.
`reset` and `step` use `self.sys` (the mjx.Model; Brax's domain-randomisation wrapper
swaps it); `reset_with_model` / `step_with_model` are the same with the model passed in.
The model, schedules, perception and tracking metrics are `cassie.task.CassieTask`'s,
shared with the end-to-end task of `hzd_mjx.e2e`.

Action: the policy's 45 sigmoid outputs, in [0, 1] (`action_range="unit"`) or [-1, 1]
(`"symmetric"`, for Brax's tanh policies); decoded by `policy.decode_outputs` into
`HZDParams`. As in the paper, an action is *latched* only at the first tick after a
stance switch (and at reset) and held for the walking step; actions passed at other
ticks are ignored (`walking_controller.Latch`, the same latch the deployed controller uses).
With ``command.max_accel_mps2`` set, the command the controller and the policy read is
slew-limited per axis at every tick (`walking_controller.shape_command`, the deployed
controller's function), kept as ``info["command_shaped"]``; ``info["command"]`` stays the
one asked for. The reward tracks the shaped command (the lag behind a rate-limited command
is not the policy's to remove; rewarding it would push the policy to rush the very
transitions shaping slows), the tracking metrics the one asked for.

Observation [12] (the paper's inputs, `policy.OBS_NAMES`): desired vx, vy; average vx, vy
over the last walking step; average velocity error; pelvis roll, pitch, yaw; pelvis
angular rates. Velocities are in the heading (yaw) frame.

Turning (a non-zero ``command.yaw_rate_range_radps``): the command is (vx, vy, yaw rate),
the controller holds a heading target that integrates the yaw rate (`hzd.heading`), the
yaw the policy sees is the heading error, and ``policy.turning_inputs`` adds the yaw-rate
command and its step-averaged error as inputs 12-13. The reward's orientation term sees the
heading error and its angular-rate term the rates less the commanded yaw rate; the
``yaw_rate`` term (weight ``reward.weights.yaw_rate``) tracks the command.

Reward: `rewards.py`; the weighted terms are logged as `reward/<name>`. Episodes end on a
fall (`termination.fell`) or on a non-finite state; a non-finite state is replaced by the
last finite one so no NaN reaches any output.

Per-tick metrics: `reward/<term>`, `num_steps` (walking steps so far), `velocity_error_mps`
(|filtered velocity - command|), `step_ended` (1.0 when a walking step ended during this
tick) and `step_abs_error_v{x,y}_mps` (|that step's average velocity - command| per axis
when one ended, else 0), from which a rollout gets the steady-state tracking error; a task
that turns adds `step_abs_error_yaw_rate_radps` (rad/s) and, with its weight non-zero,
`reward/yaw_rate` (`CassieWalk.metric_names`).
"""

import math

import jax
import jax.numpy as jnp
import ml_collections
from brax.envs.base import State
from mujoco import mjx

from hzd_mjx import policy as pol
from hzd_mjx import walking_controller as wc
from hzd_mjx.cassie import commands, perception, physics, rewards, termination
from hzd_mjx.cassie import constants as c
from hzd_mjx.cassie import randomize as randomize_lib
from hzd_mjx.cassie.rewards import REWARD_TERMS
from hzd_mjx.cassie.task import TRACKING_METRICS, CassieTask, keep_finite
from hzd_mjx.hzd import controller as hzd
from hzd_mjx.hzd import heading
from hzd_mjx.runs.overrides import apply_overrides
from hzd_mjx.scan_carry import batched_like

__all__ = [
    "METRICS",
    "REWARD_TERMS",
    "CassieWalk",
    "default_config",
    "make_env",
    "undisturbed_config",
]

#: The per-tick `state.metrics` (see the module docstring), zero at reset, of a task that
#: does not turn (`CassieWalk.metric_names`: those of one env).
METRICS = (*(f"reward/{k}" for k in REWARD_TERMS), *TRACKING_METRICS)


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
    if not commands.turns(cfg.command):
        yaw_weight = float(cfg.reward.weights.get("yaw_rate", 0.0))
        for bad, key in (
            (cfg.policy.turning_inputs, "policy.turning_inputs"),
            (yaw_weight != 0.0, "reward.weights.yaw_rate"),
        ):
            if bad:
                raise ValueError(
                    f"{key} needs a yaw-rate command: set command.yaw_rate_range_radps to a "
                    "range other than (0, 0)"
                )
    reach = float(cfg.controller.heading_reach_rad)
    if not 0.0 < reach < math.pi:
        raise ValueError(f"controller.heading_reach_rad must be in (0, π) rad, got {reach}")
    rewards.validate_config(cfg.reward)
    randomize_lib.validate_config(cfg.randomize)
    perception.validate_config(cfg.observation)


def undisturbed_config(cfg: ml_collections.ConfigDict) -> ml_collections.ConfigDict:
    """A copy of ``cfg`` without what a deployment brings: no Poisson command
    switches or ramps, no push, the true observation. For an evaluation that should stay
    comparable with runs trained without them (the in-training tracking check)."""
    out = cfg.copy_and_resolve_references()
    out.command.switch_rate_hz = 0.0
    out.command.ramp_s = 0.0
    out.push.probability = 0.0
    if "observation" in out:  # tasks without a perception model keep the truth anyway
        out.observation = perception.default_config()
    return out


class CassieWalk(CassieTask):
    """Cassie walking on flat ground under the HZD controller (Brax `Env` interface)."""

    def __init__(self, config: ml_collections.ConfigDict | None = None):
        cfg = default_config() if config is None else config
        validate_config(cfg)
        super().__init__(cfg)
        ctrl_cfg = cfg.controller.copy_and_resolve_references()
        with ctrl_cfg.unlocked():
            ctrl_cfg.dt_s = self.physics_dt
        self._ctrl_init, self._ctrl_step = hzd.make_hzd_controller(ctrl_cfg)
        self.bezier_degree = int(ctrl_cfg.bezier_degree)
        self.output_scaling = pol.output_scaling_from_config(cfg.policy, self.bezier_degree)
        self._weights = rewards.weights(cfg.reward)
        self._terms = rewards.active_terms(cfg.reward)
        #: The per-tick `state.metrics` of this env (`METRICS` unless it turns).
        self.metric_names = (*(f"reward/{k}" for k in self._terms), *self.tracking_metrics)
        self.turning_inputs = bool(cfg.policy.turning_inputs)

    # ----------------------------------------------------------------- Brax API
    @property
    def observation_size(self) -> int:
        return pol.num_inputs(self.turning_inputs)

    @property
    def action_size(self) -> int:
        return pol.num_outputs(self.bezier_degree)

    def reset_from_home(
        self, data: mjx.Data, rng: jax.Array, command: jax.Array | None = None
    ) -> State:
        """From ``data``, the model's `home` state at rest (`CassieTask.reset_from_home`): a
        sampled command (or a given one, then held for the whole
        episode: `command.resample_times_s` does not apply), a sampled push schedule."""
        rng, k_cmd, k_push = jax.random.split(rng, 3)
        cmd = self.sample_command(k_cmd) if command is None else self._given_command(command)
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
            **self._shaping_info(cmd),
        }
        obs = self._observation(
            self._perceived(rng, data, hobs, info.get("obs_line"), info), ctrl_state
        )
        zero = jnp.zeros((), jnp.float32)
        metrics = {name: zero for name in self.metric_names}
        return State(data, obs, zero, zero, metrics, info)

    def step_with_model(self, model: mjx.Model, state: State, action: jax.Array) -> State:
        """One control tick of ``model``: latch the action if a step just began, simulate,
        then reward, termination and the per-tick metrics (`METRICS`)."""
        info = state.info
        latch = wc.latch_take(info["latch"], self.params_from_action(action))
        cmd, sched = self._next_command(info)
        read = self._read_command(info, cmd, sched)  # what controller and policy read
        data, cs, switched, tau_sq, line = self._physics_tick(
            model, state.pipeline_state, info, latch, read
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
        terms = self._reward_terms(data, hobs, cs, tau_sq)
        weighted = self._weights * terms
        fell = termination.fell(data.qpos, hobs.rpy, self._config.termination)
        done = (fell | ~finite).astype(jnp.float32)
        reward = jnp.where(finite, jnp.sum(weighted), 0.0)

        # Keep keys that wrappers added to the metrics (Brax's EvalWrapper adds 'reward').
        metrics = dict(state.metrics)
        metrics.update({f"reward/{k}": weighted[i] for i, k in enumerate(self._terms)})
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
            data = self._push_force(data, info).replace(ctrl=tau / self.motor_gear)
            data = physics.step(model, data)
            tau_sq = tau_sq + jnp.mean((tau / c.JOINT_TORQUE_LIMIT_NM) ** 2)
            return (data, cs, switched | cs.switched, tau_sq, line), None

        init = (data, info["ctrl_state"], jnp.zeros((), bool), jnp.zeros(()), info.get("obs_line"))
        init = batched_like(init, jax.random.key_data(info["rng"]), latch.params)
        out, _ = jax.lax.scan(substep, init, None, self.n_substeps)
        return out

    def _reward_terms(self, data, hobs: hzd.HZDObservation, cs: hzd.HZDState, tau_sq):
        """The unweighted terms [len(active_terms)] of one tick (`rewards`): turning, the
        orientation term sees the heading error and the rate term the rates less the
        commanded yaw rate."""
        rpy, rpy_rate = hobs.rpy, hobs.rpy_rate
        if self.command_size == 3:
            rpy = rpy.at[2].set(heading.heading_error(rpy[2], cs.heading_target))
            rpy_rate = rpy_rate.at[2].add(-hobs.command[2])
        terms = rewards.reward_terms(
            self._config.reward,
            velocity_error=cs.velocity_filtered - hobs.command[:2],
            pelvis_height=data.qpos[2],
            rpy=rpy,
            rpy_rate=rpy_rate,
            torque_sq_mean=tau_sq / self.n_substeps,
            feet_xy=data.site_xpos[self.foot_site_ids, :2],
            com_xy=data.subtree_com[self.pelvis_body_id, :2],
            heading_yaw=hobs.rpy[2] if self.command_size == 3 else None,
        )
        if "yaw_rate" in self._terms:  # a task that turns (validate_config)
            yaw = rewards.yaw_rate_term(self._config.reward, cs.step_yaw_rate, hobs.command[2])
            terms = jnp.concatenate([terms, yaw[None]])
        return terms

    def _observation(self, hobs: hzd.HZDObservation, cs: hzd.HZDState) -> jax.Array:
        mirror = bool(self._config.policy.mirror_observation)
        return pol.policy_observation(hobs, cs, mirror, self.turning_inputs)


def make_env(overrides: dict | None = None) -> CassieWalk:
    """A `CassieWalk` with `default_config()` updated from a flat {'a.b': value} dict (the
    run config's override rules, `runs.overrides.apply_overrides`)."""
    cfg = default_config()
    if overrides:
        apply_overrides(cfg, overrides)
    return CassieWalk(cfg)
