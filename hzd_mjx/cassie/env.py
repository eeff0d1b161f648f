"""The walking task: Cassie in MJX driven by the HZD controller, as a Brax `Env`.

One `step` is one control tick (`config.control_dt_s`): `n_substeps` physics steps under
`lax.scan`, the HZD torque recomputed at every substep from the current joint state.

Action: the policy's 45 sigmoid outputs, in [0, 1] (`action_range="unit"`) or [-1, 1]
(`"symmetric"`, for Brax's tanh policies); decoded by `policy.decode_outputs` into
`HZDParams`. As in the paper, an action is *latched* only at the first tick after a
stance switch (and at reset) and held for the walking step; actions passed at other
ticks are ignored.

Observation [12] (the paper's inputs, `policy.OBS_NAMES`): desired vx, vy; average vx, vy
over the last walking step; average velocity error; pelvis roll, pitch, yaw; pelvis
angular rates. Velocities are in the heading (yaw) frame.

Reward r = Σ_k w_k r_k over the 8 terms of `REWARD_TERMS`, each r_k in [0, 1]; the
weighted terms are logged as `reward/<name>`. Episodes end on a fall (pelvis height
outside `[min_height_m, max_height_m]`, |roll| or |pitch| above `max_tilt_rad`) or on a
non-finite state; a non-finite state is replaced by the last finite one so no NaN
reaches any output.
"""

import jax
import jax.numpy as jnp
import ml_collections
import numpy as np
from brax.envs.base import Env, State
from mujoco import mjx

from hzd_mjx import policy as pol
from hzd_mjx.cassie import constants as c
from hzd_mjx.cassie import sensors
from hzd_mjx.cassie.model import load_mj_model
from hzd_mjx.hzd import controller as hzd

REWARD_TERMS = (
    "vx",
    "vy",
    "height",
    "torque",
    "com",
    "orientation",
    "angvel",
    "foot_distance",
)


def default_config() -> ml_collections.ConfigDict:
    """Task settings; locked, so a misspelt key raises."""
    cfg = ml_collections.ConfigDict()
    cfg.model_variant = "mjx"
    cfg.model_path = ""  # empty: the shipped file of model_variant
    cfg.control_dt_s = 0.02
    cfg.episode_length_s = 10.0
    cfg.action_range = "unit"  # or "symmetric"

    cfg.command = ml_collections.ConfigDict()
    cfg.command.vx_range_mps = (-0.5, 1.0)
    cfg.command.vy_range_mps = (-0.3, 0.3)
    cfg.command.resample_times_s = (5.0,)
    cfg.command.zero_probability = 0.1

    cfg.reward = ml_collections.ConfigDict()
    cfg.reward.weights = ml_collections.ConfigDict(
        dict(
            vx=0.30,
            vy=0.30,
            height=0.10,
            torque=0.05,
            com=0.10,
            orientation=0.15,
            angvel=0.05,
            foot_distance=0.10,
        )
    )
    cfg.reward.velocity_sigma_mps = 0.25
    cfg.reward.target_height_m = 0.95
    cfg.reward.height_sigma_m = 0.08
    cfg.reward.torque_sigma = 0.1
    cfg.reward.com_sigma_m = 0.15
    cfg.reward.tilt_sigma_rad = 0.15
    cfg.reward.yaw_sigma_rad = 0.4
    cfg.reward.angvel_sigma_rps = 1.5
    cfg.reward.foot_distance_range_m = (0.15, 0.45)
    cfg.reward.foot_distance_sigma_m = 0.05

    cfg.termination = ml_collections.ConfigDict()
    cfg.termination.min_height_m = 0.6
    cfg.termination.max_height_m = 1.4
    cfg.termination.max_tilt_rad = 0.7

    cfg.push = ml_collections.ConfigDict()
    cfg.push.probability = 0.0
    cfg.push.magnitude_range_N = (0.0, 50.0)
    cfg.push.start_range_s = (2.0, 8.0)
    cfg.push.duration_s = 0.5

    cfg.policy = ml_collections.ConfigDict()
    cfg.policy.alpha_halfwidth_rad = 0.3
    cfg.policy.kd_scale_range = (0.5, 1.5)
    # kfp and kt range over gain_scale_range × the nominal gains (mid-range = nominal).
    cfg.policy.gain_scale_range = (0.0, 2.0)
    # Reflect the policy inputs during right-stance steps (walking_controller.policy_observation).
    cfg.policy.mirror_observation = True

    cfg.controller = hzd.default_config()
    cfg.lock()
    return cfg


def output_scaling_from_config(policy_cfg, bezier_degree: int) -> pol.OutputScaling:
    """Output ranges centred on the nominal gait: α ± `alpha_halfwidth_rad`, gains over
    `gain_scale_range` × the nominal gains, K_d scale over `kd_scale_range`."""
    scale = np.asarray(policy_cfg.gain_scale_range, np.float64)
    return pol.default_output_scaling(
        hzd.nominal_alpha(bezier_degree),
        policy_cfg.alpha_halfwidth_rad,
        kd_scale_range=tuple(policy_cfg.kd_scale_range),
        kfp_range=tuple(tuple(g * scale) for g in hzd.NOMINAL_KFP),
        kt_range=tuple(tuple(g * scale) for g in hzd.NOMINAL_KT),
        clip_to_joint_range=False,
    )


def _check_range(name, lo_hi):
    lo, hi = (float(v) for v in lo_hi)
    if not lo <= hi:
        raise ValueError(f"{name} must be (low, high) with low <= high, got {tuple(lo_hi)}")
    return lo, hi


def validate_config(cfg: ml_collections.ConfigDict) -> None:
    """Raise ValueError naming the first bad setting."""
    if cfg.action_range not in ("unit", "symmetric"):
        raise ValueError(f"action_range must be 'unit' or 'symmetric', got {cfg.action_range!r}")
    if not cfg.control_dt_s > 0:
        raise ValueError(f"control_dt_s must be positive, got {cfg.control_dt_s}")
    _check_range("command.vx_range_mps", cfg.command.vx_range_mps)
    _check_range("command.vy_range_mps", cfg.command.vy_range_mps)
    _check_range("push.magnitude_range_N", cfg.push.magnitude_range_N)
    _check_range("push.start_range_s", cfg.push.start_range_s)
    _check_range("reward.foot_distance_range_m", cfg.reward.foot_distance_range_m)
    unknown = set(cfg.reward.weights.keys()) - set(REWARD_TERMS)
    if unknown:
        raise ValueError(f"unknown reward terms {sorted(unknown)}; valid: {list(REWARD_TERMS)}")
    if not 0.0 <= cfg.push.probability <= 1.0:
        raise ValueError(f"push.probability must be in [0, 1], got {cfg.push.probability}")


class CassieWalk(Env):
    """Cassie walking on flat ground under the HZD controller (Brax `Env` interface)."""

    def __init__(self, config: ml_collections.ConfigDict | None = None):
        cfg = default_config() if config is None else config
        validate_config(cfg)
        self._config = cfg
        self.mj_model = load_mj_model(cfg.model_variant, path=cfg.model_path or None)
        self.mjx_model = mjx.put_model(self.mj_model)
        dt = float(self.mj_model.opt.timestep)
        n_sub = cfg.control_dt_s / dt
        if abs(n_sub - round(n_sub)) > 1e-6 or round(n_sub) < 1:
            raise ValueError(
                f"control_dt_s={cfg.control_dt_s} is not a whole number of model timesteps ({dt})"
            )
        self.n_substeps = int(round(n_sub))
        ctrl_cfg = cfg.controller.copy_and_resolve_references()
        with ctrl_cfg.unlocked():
            ctrl_cfg.dt_s = dt
        self._ctrl_init, self._ctrl_step = hzd.make_hzd_controller(ctrl_cfg)
        self.bezier_degree = int(ctrl_cfg.bezier_degree)
        self.output_scaling = output_scaling_from_config(cfg.policy, self.bezier_degree)
        self._home_qpos = jnp.asarray(self.mj_model.key(c.HOME_KEYFRAME).qpos, jnp.float32)
        self._sole_ids = np.array([self.mj_model.site(n).id for n in c.SOLE_SITES])
        self._foot_ids = np.array([self.mj_model.site(n).id for n in c.FOOT_SITES])
        self._pelvis_id = self.mj_model.body(c.PELVIS_BODY).id
        self._gear = jnp.asarray(c.MOTOR_GEAR, jnp.float32)
        self._weights = jnp.array([cfg.reward.weights[k] for k in REWARD_TERMS], jnp.float32)
        self._resample_times = jnp.asarray(
            sorted(cfg.command.resample_times_s) or [1e9], jnp.float32
        )

    # ----------------------------------------------------------------- Brax API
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
        return self.reset_with_model(self.mjx_model, rng)

    def step(self, state: State, action: jax.Array) -> State:
        return self.step_with_model(self.mjx_model, state, action)

    # ------------------------------------------------------------ with a model
    def sample_command(self, rng: jax.Array) -> jax.Array:
        """Uniform command [2] (m/s) in the configured ranges; zero with zero_probability."""
        cfg = self._config.command
        k1, k2, k3 = jax.random.split(rng, 3)
        vx = jax.random.uniform(k1, (), minval=cfg.vx_range_mps[0], maxval=cfg.vx_range_mps[1])
        vy = jax.random.uniform(k2, (), minval=cfg.vy_range_mps[0], maxval=cfg.vy_range_mps[1])
        zero = jax.random.uniform(k3) < cfg.zero_probability
        return jnp.where(zero, 0.0, jnp.stack([vx, vy]))

    def validate_command(self, command) -> np.ndarray:
        """Host-side check of a fixed command [2] (m/s); raises ValueError outside the ranges."""
        cmd = np.asarray(command, dtype=np.float64).reshape(-1)
        cfg = self._config.command
        if cmd.shape != (2,) or not np.all(np.isfinite(cmd)):
            raise ValueError(f"command must be two finite numbers (vx, vy) in m/s, got {command!r}")
        for value, (lo, hi), name in (
            (cmd[0], cfg.vx_range_mps, "vx"),
            (cmd[1], cfg.vy_range_mps, "vy"),
        ):
            if not lo - 1e-9 <= value <= hi + 1e-9:
                raise ValueError(f"command {name}={value:g} m/s is outside [{lo:g}, {hi:g}] m/s")
        return cmd.astype(np.float32)

    def sample_push(self, rng: jax.Array) -> dict:
        """Push schedule: force [3] (N, horizontal, random direction), start and end (s)."""
        cfg = self._config.push
        k1, k2, k3, k4 = jax.random.split(rng, 4)
        mag = jax.random.uniform(
            k1, (), minval=cfg.magnitude_range_N[0], maxval=cfg.magnitude_range_N[1]
        )
        angle = jax.random.uniform(k2, (), minval=-jnp.pi, maxval=jnp.pi)
        start = jax.random.uniform(k3, (), minval=cfg.start_range_s[0], maxval=cfg.start_range_s[1])
        on = jax.random.uniform(k4) < cfg.probability
        force = jnp.where(on, mag, 0.0) * jnp.stack([jnp.cos(angle), jnp.sin(angle), 0.0])
        return {"push_force_N": force, "push_start_s": start, "push_end_s": start + cfg.duration_s}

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
        hobs = self._hzd_obs(data, cmd)
        ctrl_state = self._ctrl_init(hobs)
        action0 = jnp.full(self.action_size, 0.5, jnp.float32)
        info = {
            "rng": rng,
            "command": cmd,
            "command_fixed": jnp.asarray(command is not None),
            "ctrl_state": ctrl_state,
            "held_action": action0,
            "latch_pending": jnp.ones((), bool),
            "time_s": jnp.zeros((), jnp.float32),
            **self.sample_push(k_push),
        }
        obs = self._observation(hobs, ctrl_state)
        zero = jnp.zeros((), jnp.float32)
        metrics = {f"reward/{k}": zero for k in REWARD_TERMS}
        metrics.update({"num_steps": zero, "velocity_error_mps": zero})
        return State(data, obs, zero, zero, metrics, info)

    def step_with_model(self, model: mjx.Model, state: State, action: jax.Array) -> State:
        info = state.info
        action = jnp.asarray(action, jnp.float32)
        if self._config.action_range == "symmetric":
            action = 0.5 * (action + 1.0)
        action = jnp.clip(jnp.nan_to_num(action, nan=0.5), 0.0, 1.0)
        held = jnp.where(info["latch_pending"], action, info["held_action"])
        params = self.params_from_action(held)
        cmd = self._maybe_resample_command(info)

        def substep(carry, _):
            data, cs, switched, tau_sq = carry
            hobs = self._hzd_obs(data, cmd)
            tau, cs = self._ctrl_step(params, cs, hobs)
            t = data.time
            push_on = (t >= info["push_start_s"]) & (t < info["push_end_s"])
            xfrc = data.xfrc_applied.at[self._pelvis_id, :3].set(
                jnp.where(push_on, info["push_force_N"], 0.0)
            )
            data = data.replace(ctrl=tau / self._gear, xfrc_applied=xfrc)
            data = mjx.step(model, data)
            tau_sq = tau_sq + jnp.mean((tau / c.JOINT_TORQUE_LIMIT_NM) ** 2)
            return (data, cs, switched | cs.switched, tau_sq), None

        init = (state.pipeline_state, info["ctrl_state"], jnp.zeros((), bool), jnp.zeros(()))
        (data, cs, switched, tau_sq), _ = jax.lax.scan(substep, init, None, self.n_substeps)

        finite = jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel))
        data = jax.tree.map(
            lambda new, old: jnp.where(finite, new, old), data, state.pipeline_state
        )
        cs = jax.tree.map(lambda new, old: jnp.where(finite, new, old), cs, info["ctrl_state"])
        hobs = self._hzd_obs(data, cmd)
        obs = self._observation(hobs, cs)
        terms = self._reward_terms(data, hobs, cs, tau_sq / self.n_substeps)
        weighted = self._weights * terms
        fell = self._fell(data, hobs)
        done = (fell | ~finite).astype(jnp.float32)
        reward = jnp.where(finite, jnp.sum(weighted), 0.0)

        # Keep keys that wrappers added to the metrics (Brax's EvalWrapper adds 'reward').
        metrics = dict(state.metrics)
        metrics.update({f"reward/{k}": weighted[i] for i, k in enumerate(REWARD_TERMS)})
        metrics["num_steps"] = cs.num_steps.astype(jnp.float32)
        metrics["velocity_error_mps"] = jnp.linalg.norm(cs.velocity_filtered - cmd)
        new_info = {
            **info,
            "command": cmd,
            "ctrl_state": cs,
            "held_action": held,
            "latch_pending": switched,
            "time_s": info["time_s"] + self.dt,
        }
        return state.replace(
            pipeline_state=data, obs=obs, reward=reward, done=done, metrics=metrics, info=new_info
        )

    # ---------------------------------------------------------------- helpers
    def params_from_action(self, action: jax.Array) -> hzd.HZDParams:
        """Sigmoid-unit action [45] -> HZDParams through the configured output ranges."""
        out = pol.decode_outputs(action, self.output_scaling, self.bezier_degree)
        return hzd.HZDParams(alpha=out.alpha, kd_scale=out.kd_scale, kfp=out.kfp, kt=out.kt)

    def _maybe_resample_command(self, info) -> jax.Array:
        t0, t1 = info["time_s"], info["time_s"] + self.dt
        crossed = jnp.any((self._resample_times > t0) & (self._resample_times <= t1))
        crossed = crossed & ~info["command_fixed"]
        fresh = self.sample_command(jax.random.fold_in(info["rng"], jnp.int32(t1 * 1000)))
        return jnp.where(crossed, fresh, info["command"])

    def _hzd_obs(self, data: mjx.Data, cmd: jax.Array) -> hzd.HZDObservation:
        return sensors.hzd_observation(data.qpos, data.qvel, data.site_xpos[self._sole_ids, 2], cmd)

    def _observation(self, hobs: hzd.HZDObservation, cs: hzd.HZDState) -> jax.Array:
        from hzd_mjx.walking_controller import policy_observation

        return policy_observation(hobs, cs, bool(self._config.policy.mirror_observation))

    def _fell(self, data: mjx.Data, hobs: hzd.HZDObservation) -> jax.Array:
        t = self._config.termination
        z = data.qpos[2]
        tilt = jnp.maximum(jnp.abs(hobs.rpy[0]), jnp.abs(hobs.rpy[1]))
        return (z < t.min_height_m) | (z > t.max_height_m) | (tilt > t.max_tilt_rad)

    def _reward_terms(self, data, hobs, cs, torque_sq_mean) -> jax.Array:
        """The 8 terms [8], each in [0, 1], order `REWARD_TERMS`."""
        r = self._config.reward
        err = cs.velocity_filtered - hobs.command
        yaw = hobs.rpy[2]
        rot = jnp.array([[jnp.cos(yaw), jnp.sin(yaw)], [-jnp.sin(yaw), jnp.cos(yaw)]])
        feet = data.site_xpos[self._foot_ids, :2]
        com = data.subtree_com[self._pelvis_id, :2]
        com_offset = rot @ (com - jnp.mean(feet, axis=0))
        feet_lateral = (rot @ (feet[0] - feet[1]))[1]
        lo, hi = r.foot_distance_range_m
        fd_violation = jnp.maximum(0.0, lo - feet_lateral) + jnp.maximum(0.0, feet_lateral - hi)
        tilt_sq = hobs.rpy[0] ** 2 + hobs.rpy[1] ** 2
        terms = jnp.stack(
            [
                jnp.exp(-((err[0] / r.velocity_sigma_mps) ** 2)),
                jnp.exp(-((err[1] / r.velocity_sigma_mps) ** 2)),
                jnp.exp(-(((data.qpos[2] - r.target_height_m) / r.height_sigma_m) ** 2)),
                jnp.exp(-torque_sq_mean / r.torque_sigma),
                jnp.exp(-jnp.sum((com_offset / r.com_sigma_m) ** 2)),
                jnp.exp(-tilt_sq / r.tilt_sigma_rad**2 - (yaw / r.yaw_sigma_rad) ** 2),
                jnp.exp(-jnp.sum(hobs.rpy_rate**2) / r.angvel_sigma_rps**2),
                jnp.exp(-((fd_violation / r.foot_distance_sigma_m) ** 2)),
            ]
        )
        return jnp.nan_to_num(terms, nan=0.0)


def make_env(overrides: dict | None = None) -> CassieWalk:
    """A `CassieWalk` with `default_config()` updated from a flat {'a.b': value} dict."""
    cfg = default_config()
    if overrides:
        apply_overrides(cfg, overrides)
    return CassieWalk(cfg)


def apply_overrides(cfg: ml_collections.ConfigDict, overrides: dict) -> None:
    """Set dotted keys; an unknown key raises KeyError listing the valid ones nearby."""
    for dotted, value in overrides.items():
        node = cfg
        parts = dotted.split(".")
        for p in parts[:-1]:
            if p not in node or not isinstance(node[p], ml_collections.ConfigDict):
                raise KeyError(
                    f"unknown config key {dotted!r}: no section {p!r}; valid: {sorted(node.keys())}"
                )
            node = node[p]
        if parts[-1] not in node:
            raise KeyError(f"unknown config key {dotted!r}; valid keys here: {sorted(node.keys())}")
        node[parts[-1]] = value
