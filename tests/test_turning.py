"""Turning: the yaw-rate command (sampled, fitted, validated, shaped), the heading target,
the policy's turning variant and the turning preset; the shipped policy turning in both
simulators; and, with the yaw rate off, the shipped policy's numbers as before it existed."""

import dataclasses
import os
from pathlib import Path
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
import turning_off_reference
from turning_off_reference import lateral_obs

from hzd_mjx import policy as pol
from hzd_mjx import walking_controller as wc
from hzd_mjx.cassie import commands, physics, sensors
from hzd_mjx.cassie.env import CassieWalk
from hzd_mjx.evaluation import Protocol, load_inputs, make_engine
from hzd_mjx.evaluation.engines import EvalPolicy
from hzd_mjx.evaluation.metrics import tracking_errors
from hzd_mjx.hzd import controller as hzd
from hzd_mjx.hzd import heading

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "experiments" / "paper_h200_tracking_23min"
#: What the code computed before the yaw-rate command existed (commit 0497120, on a 2-core
#: AMD EPYC CPU), for the inputs of `test_yaw_rate_off_reproduces_the_shipped_policy`, under
#: JAX's default build and under the tests' fast-compiling one (conftest): the two round
#: differently, by up to 1e-4 N·m in the torques. `turning_off_reference.py` makes them.
REFERENCE = {
    "default": Path(__file__).parent / "data" / "turning_off_reference.npz",
    "fast_xla": Path(__file__).parent / "data" / "turning_off_reference_fast_xla.npz",
}
TURN_RATE, TURN_VX, TURN_SECONDS = 0.3, 0.5, 10.0


@pytest.fixture(scope="module")
def shipped():
    return load_inputs(SHIPPED).policy


def _xla_build() -> str | None:
    """Which reference this process's XLA settings can reproduce, None for neither."""
    o0 = os.environ.get("JAX_DISABLE_MOST_OPTIMIZATIONS", "0") not in ("", "0")
    flags = os.environ.get("XLA_FLAGS", "").split()
    if o0 and flags == ["--xla_cpu_use_fusion_emitters=false"]:
        return "fast_xla"
    if not o0 and not flags:
        return "default"
    return None


def _close(got, ref):
    # Equal bit for bit where the reference was made; other CPUs may round differently.
    np.testing.assert_allclose(np.asarray(got), ref, rtol=1e-6, atol=1e-6)


@pytest.mark.timeout(400)
def test_yaw_rate_off_reproduces_the_shipped_policy(env, jit_env, shipped):
    """At the default yaw-rate range (0, 0) the shipped policy's controller torques, env
    ticks and full-model tracking numbers are those of the code before turning existed,
    compiled the same way."""
    build = _xla_build()
    if build is None:
        pytest.skip("no reference for these XLA settings (JAX's defaults or the tests' only)")
    ref = np.load(REFERENCE[build])
    assert tuple(shipped.env.config.command.yaw_rate_range_radps) == (0.0, 0.0)
    assert shipped.env.command_size == 2 and shipped.env.observation_size == 12
    got, cmds, rows = turning_off_reference.compute(shipped, env, jit_env[1])
    assert cmds == [(0.5, 0.0), (0.5, 0.3)] and "abs_error_yaw_rate_radps" not in rows[0]
    assert sorted(got) == sorted(ref.files)
    for name in ref.files:
        _close(got[name], ref[name])


def test_commands_gain_a_yaw_rate_only_when_the_task_turns():
    planar = commands.default_command_config()
    turning = commands.default_command_config()
    turning.yaw_rate_range_radps = (-0.5, 0.5)
    assert commands.command_size(planar) == 2 and commands.command_size(turning) == 3
    keys = jax.random.split(jax.random.PRNGKey(0), 64)
    a = np.asarray(jax.vmap(lambda k: commands.sample_command(k, planar))(keys))
    b = np.asarray(jax.vmap(lambda k: commands.sample_command(k, turning))(keys))
    np.testing.assert_array_equal(b[:, :2], a)  # the yaw rate has its own draw
    assert np.all(np.abs(b[:, 2]) <= 0.5) and np.std(b[:, 2]) > 0.2
    np.testing.assert_array_equal(b[np.all(a == 0, axis=1), 2], 0.0)  # a zero command
    # a (vx, vy) means yaw rate 0; a yaw rate for a task that does not turn must be 0
    np.testing.assert_array_equal(commands.fit_command((0.5, 0.1), 3), np.float32([0.5, 0.1, 0]))
    np.testing.assert_array_equal(commands.fit_command(np.zeros((4, 5, 3)), 2), np.zeros((4, 5, 2)))
    with pytest.raises(ValueError, match="does not turn"):
        commands.fit_command(np.float32([0.5, 0.0, 0.2]), 2)
    with pytest.raises(ValueError, match="does not turn"):
        jax.jit(lambda c: commands.fit_command(c, 2))(jnp.zeros(3))
    got = commands.validate_command((0.5, 0.1), turning)
    np.testing.assert_array_equal(got, np.float32([0.5, 0.1, 0]))
    with pytest.raises(ValueError, match="yaw_rate=0.7 rad/s is outside.*yaw_rate_range_radps"):
        commands.validate_command((0.5, 0.0, 0.7), turning)
    with pytest.raises(ValueError, match="yaw_rate=0.1 rad/s is outside"):
        commands.validate_command((0.5, 0.0, 0.1), planar)
    turning.yaw_rate_range_radps = (0.5, -0.5)
    with pytest.raises(ValueError, match="command.yaw_rate_range_radps"):
        commands.validate_config(turning, commands.default_push_config())
    # the slew limit covers the yaw rate as a third axis (rad/s² ); a pair leaves it unshaped
    assert commands.check_max_accel((1.0, 1.0, 2.0)) == (1.0, 1.0, 2.0)
    with pytest.raises(ValueError, match="max_accel_mps2"):
        commands.check_max_accel((1.0,))
    np.testing.assert_allclose(wc.command_step_limit((1.0, 1.0), 0.02, 3), [0.02, 0.02, 0])
    step = wc.command_step_limit((1.0, 1.0, 2.0), 0.02, 3)
    got = wc.shape_command(jnp.zeros(3), jnp.array([1.0, -0.3, 0.5]), step)
    np.testing.assert_allclose(np.asarray(got), [0.02, -0.02, 0.04], atol=1e-7)
    assert wc.command_step_limit((0.0, 0.0, 1.0), 0.02, 2) is None  # no yaw axis to shape


def test_heading_target_stays_within_reach_and_never_turns_the_wrong_way():
    """Commanded 3 rad/s for 2 s while the robot's yaw is stuck near π: the target runs
    ahead by the reach and stops there, across the ±π seam, so the heading error keeps
    asking for a left turn; it follows the commanded rate where the robot keeps up."""
    reach, dt = 0.5, 0.002
    for yaw in (0.0, 3.0, -3.1):
        target = jnp.float32(yaw)
        for _ in range(1000):
            target = heading.advance_target(target, jnp.float32(yaw), 3.0, dt, reach)
            err = float(heading.heading_error(jnp.float32(yaw), target))
            assert -reach - 1e-5 <= err <= 0.0  # behind the target, never past ±π
        assert err == pytest.approx(-reach, abs=1e-5)
    target = heading.advance_target(jnp.float32(0.1), jnp.float32(0.0), -0.4, 0.5, reach)
    assert float(target) == pytest.approx(-0.1, abs=1e-6)  # within reach: the rate alone
    assert float(heading.yaw_rate(jnp.zeros(3), jnp.array([0.0, 0.0, 0.7]))) == pytest.approx(0.7)


def test_turning_controller_and_policy_inputs():
    """A yaw-rate command: the controller holds the heading it starts in and moves it at the
    commanded rate, stays reflection-equivariant, and the policy sees the heading error (and
    in the 14-input variant the yaw-rate command and its step-averaged error)."""
    init, step = hzd.make_hzd_controller()
    obs = lateral_obs([0.5, -0.1, 0.4])
    state = init(obs)
    assert float(state.heading_target) == pytest.approx(0.12)
    tau, new = jax.jit(step)(hzd.nominal_params(), state, obs)
    assert float(new.heading_target) == pytest.approx(0.12 + 0.4 * 0.002, abs=1e-6)
    tau_m, _ = jax.jit(step)(
        hzd.nominal_params(), hzd.mirror_state(state), hzd.mirror_observation(obs)
    )
    np.testing.assert_allclose(np.asarray(tau_m), np.asarray(hzd.mirror_legs(tau)), atol=1e-3)
    planar = init(obs.replace(command=obs.command[:2]))
    assert float(planar.heading_target) == 0.0 and float(planar.step_yaw_rate) == 0.0
    # with the target on the heading the turning placement and hold are the planar ones
    level = obs.replace(rpy=obs.rpy.at[2].set(0.0))
    tau_t, _ = step(hzd.nominal_params(), init(level), level.replace(command=jnp.zeros(3)))
    tau_p, _ = step(hzd.nominal_params(), init(level), level.replace(command=jnp.zeros(2)))
    np.testing.assert_allclose(np.asarray(tau_t), np.asarray(tau_p), atol=1e-4)
    state = state.replace(heading_target=jnp.float32(0.3), step_yaw_rate=jnp.float32(0.1))
    x = np.asarray(pol.policy_observation(obs, state, False, turning_inputs=True))
    assert x.shape == (pol.num_inputs(True),) == (14,)
    np.testing.assert_allclose(x[8], 0.12 - 0.3, atol=1e-6)  # the heading error
    np.testing.assert_allclose(x[12:], [0.4, 0.1 - 0.4], atol=1e-6)
    mirrored = np.asarray(pol.policy_observation(obs, state.replace(stance=1), True, True))
    np.testing.assert_allclose(mirrored[12:], -x[12:], atol=1e-6)
    with pytest.raises(ValueError, match="turning inputs need a yaw-rate command"):
        pol.policy_observation(obs.replace(command=obs.command[:2]), state, True, True)
    assert pol.policy_observation(obs, state).shape == (12,)


@pytest.fixture(scope="module")
def turning(shipped):
    """The shipped policy's env with a yaw-rate range: batched (reset_with_command, step)
    over 2 episodes, jitted once; and its policy."""
    cfg = shipped.env.config.copy_and_resolve_references()
    cfg.command.yaw_rate_range_radps = (-0.5, 0.5)
    env = CassieWalk(cfg)
    spec, _ = pol.make_policy_spec(env, jax.random.PRNGKey(0))
    policy = EvalPolicy(env, np.asarray(shipped.params))
    return (
        env,
        spec,
        policy,
        jax.jit(jax.vmap(env.reset_with_command)),
        jax.jit(jax.vmap(lambda s, theta: env.step(s, spec.apply(theta, s.obs)), (0, None))),
    )


@pytest.mark.timeout(600)
def test_shipped_policy_turns_in_both_simulators(turning):
    """The shipped policy, trained without turning, under the heading target: ±0.3 rad/s at
    vx 0.5 m/s for 10 s gives a step-averaged yaw rate within 0.05 rad/s of the command, no
    fall and a sideways drift (mean |step-averaged vy| over the last 5 s) below 0.13 m/s,
    the drift with foot placement in the pelvis frame, in MJX (the training env) and in the
    full C MuJoCo model."""
    env, _, policy, reset_cmd, step = turning
    cmds = np.float32([[TURN_VX, 0.0, TURN_RATE], [TURN_VX, 0.0, -TURN_RATE]])
    state = reset_cmd(jax.random.split(jax.random.PRNGKey(0), 2), jnp.asarray(cmds))
    ticks, recs = int(TURN_SECONDS / env.dt), []
    for _ in range(ticks):
        state = step(state, policy.params)
        cs = state.info["ctrl_state"]
        recs.append(
            (cs.num_steps, cs.step_yaw_rate, cs.step_velocity, state.pipeline_state.qpos[:, 2])
        )
        assert not np.any(np.asarray(state.done))
    mjx_rec = {
        "num_steps": np.stack([np.asarray(r[0]) for r in recs], 1),
        "step_yaw_rate": np.stack([np.asarray(r[1]) for r in recs], 1),
        "step_velocity": np.stack([np.asarray(r[2]) for r in recs], 1),
        "height": np.stack([np.asarray(r[3]) for r in recs], 1),
        "fallen": np.zeros((2, ticks), bool),
    }
    held = np.repeat(cmds[:, None], ticks, 1)
    full = make_engine("mujoco_full", policy).batch(held, np.zeros((2, ticks, 3), np.float32))
    for name, rec in (("mjx", mjx_rec), ("mujoco_full", full)):
        # the evaluation's numbers: the yaw rate over the 10 s, the drift once turning
        whole = tracking_errors(rec, held, env.dt, 0.0)
        steady = tracking_errors(rec, held, env.dt, TURN_SECONDS / 2)
        for i in range(2):
            assert not whole[i]["fell"] and np.min(rec["height"][i]) > 0.85, name
            assert whole[i]["mean_yaw_rate_error_radps"] < 0.05, (name, whole[i])
            assert steady[i]["abs_error_mps"][1] < 0.13, (name, steady[i])


@pytest.mark.timeout(300)
def test_turning_env_metrics_and_the_deployed_controller_agree(turning):
    """A turning env keeps the command [3] and reports the yaw-rate tracking metric, and
    the deployed walking controller (heading target included) reproduces its physics."""
    env, _, policy, reset_cmd, step = turning
    assert env.command_size == 3 and env.observation_size == 12
    assert "step_abs_error_yaw_rate_radps" in env.metric_names
    assert "reward/yaw_rate" not in env.metric_names  # weight 0: today's terms
    command = jnp.array([TURN_VX, 0.0, TURN_RATE])
    state = reset_cmd(jax.random.split(jax.random.PRNGKey(2), 2), jnp.stack([command] * 2))
    assert state.info["command"].shape == (2, 3)
    data0 = jax.tree.map(lambda x: x[0], state.pipeline_state)
    ends, ticks = 0.0, 3
    for i in range(20):
        state = step(state, policy.params)
        ended = float(state.metrics["step_ended"][0])
        yaw_avg = float(state.info["ctrl_state"].step_yaw_rate[0])
        expected = ended * abs(yaw_avg - TURN_RATE)  # |step-averaged yaw rate - command|
        got = float(state.metrics["step_abs_error_yaw_rate_radps"][0])
        assert got == pytest.approx(expected, abs=1e-6)
        ends += ended
        if i + 1 == ticks:
            after = np.asarray(state.pipeline_state.qpos[0])
            target = float(state.info["ctrl_state"].heading_target[0])
    assert ends >= 1
    init_fn, step_fn = policy.controller(float(env.mj_model.opt.timestep))

    @jax.jit
    def substep(carry):
        data, cs = carry
        obs = sensors.hzd_observation(
            data.qpos, data.qvel, data.site_xpos[env.sole_site_ids, 2], command
        )
        tau, cs = step_fn(policy.params, cs, obs)
        return physics.step(env.sys, data.replace(ctrl=tau / env.motor_gear)), cs

    obs0 = sensors.hzd_observation(
        data0.qpos, data0.qvel, data0.site_xpos[env.sole_site_ids, 2], command
    )
    carry = (data0, init_fn(obs0))
    for _ in range(ticks * env.n_substeps):
        carry = substep(carry)
    np.testing.assert_allclose(np.asarray(carry[0].qpos), after, atol=1e-5)
    assert float(carry[1].hzd.heading_target) == pytest.approx(target, abs=1e-6)
    assert target > 0.0  # it turned left


def test_turning_preset_grid_and_speed_reach():
    """The turning preset is valid and trains the 14-input variant on the extended ranges;
    the evaluation grid gains the turning commands and vx 1.5 m/s only for such a run; a
    planar run keeps its grid and, like every preset, its fingerprint; the turning outputs'
    ranges allow a 1.5 m/s step with more room than the defaults."""
    from benchmarks.speed_reach import excursion_bound
    from hzd_mjx.evaluation.protocol import tracking_grid
    from hzd_mjx.runs.config import build_config
    from hzd_mjx.runs.fingerprint import config_fingerprint, fingerprinted
    from hzd_mjx.runs.validation import validate_run_config

    cfg = build_config("turning", [])
    validate_run_config(cfg)
    env = CassieWalk(cfg.env)
    assert env.command_size == 3 and env.observation_size == 14 and env.action_size == 45
    assert pol.make_policy_spec(env, jax.random.PRNGKey(0))[1].shape == (5133,)
    assert "reward/yaw_rate" in env.metric_names
    grid = tracking_grid(Protocol(), cfg.env.command)
    for cmd in ((1.5, 0.0, 0.0), (0.0, 0.0, -0.5), (0.0, 0.0, 0.5), (0.5, 0.0, 0.5)):
        assert cmd in grid and cmd in cfg.train.eval_commands
    assert set(cfg.train.eval_commands) == set(grid)
    planar = tracking_grid(Protocol())
    assert len(planar) == 21 and all(len(c) == 2 for c in planar) and max(planar)[0] == 1.0
    # fingerprints of the presets as before turning existed (commit 0497120)
    before = {"small": "54301256fd5d62ee", "fast": "f22a5eaa1d4abf71"}
    for name, fingerprint in before.items():
        assert config_fingerprint(fingerprinted(build_config(name, []).to_dict())) == fingerprint
    wide = excursion_bound(env.output_scaling, 3, 1.5, cfg.env.controller)
    default = CassieWalk()
    narrow = excursion_bound(default.output_scaling, 3, 1.5, default.config.controller)
    assert wide > narrow > 0.6  # rad; 0.6 is what 1.5 m/s needs (docs/turning.md)


def test_turning_tracking_eval_and_figures(monkeypatch, tmp_path):
    """The in-training evaluation of a turning task reports the yaw-rate error and holds it
    to its own tolerance (on made-up episode sums: no physics here); the evaluation's
    figures draw the yaw rate and the path from above."""
    from figures import assert_axes_contain_data, kept_figures

    from hzd_mjx.cassie import tracking
    from hzd_mjx.es.rollout import EpisodeSummary
    from hzd_mjx.es.train import default_config
    from hzd_mjx.evaluation.plots import commanded_path, plot_path, plot_tracking

    yaw_err_sum = {}

    def fake_rollout(env, apply, length, **_):
        def rollout(params, key, cmd):
            window = {"step_ended": jnp.float32(10.0)}
            window["step_abs_error_vx_mps"] = 10 * 0.02 * jnp.ones(())
            window["step_abs_error_vy_mps"] = 10 * 0.03 * jnp.ones(())
            window["step_abs_error_yaw_rate_radps"] = yaw_err_sum["value"] * (cmd[2] != 0)
            zero = jnp.zeros(())
            sums = {"step_ended": jnp.float32(20.0)}
            return EpisodeSummary(
                zero, zero, jnp.zeros((), bool), sums, {}, {"velocity_error_mps": zero}, window
            )

        return rollout

    monkeypatch.setattr(tracking, "make_rollout_fn", fake_rollout)
    env = CassieWalk(build_turning_env_config())
    cfg = default_config()
    cfg.eval_commands = ((0.5, 0.0), (0.5, 0.0, 0.5))
    spec = SimpleNamespace(apply=None)
    # 0.01, 0.03 and 0.08 rad/s per step: the worst command is the one furthest outside its
    # tolerance (vx, vy 0.02, 0.03 of 0.1 m/s; the yaw rate's of 0.05 rad/s)
    for err_sum, meets, worst in ((0.1, True, 0.0), (0.3, True, 0.5), (0.8, False, 0.5)):
        yaw_err_sum["value"] = err_sum
        m = tracking.make_tracking_eval_fn(env, spec, cfg)(None, jax.random.PRNGKey(0))
        assert float(m["eval/tracking_error_max_yaw_rate_radps"]) == pytest.approx(err_sum / 10)
        assert float(m["eval/meets_tracking"]) == float(meets)
        assert float(m["eval/commands_within_tolerance"]) == 1.0 + meets
        assert float(m["eval/worst_command_yaw_rate_radps"]) == worst
        assert float(m["eval/walking_steps"]) == 20.0
    # figures
    t = np.arange(500) * 0.02
    cmd = np.tile(np.float32([0.5, 0.0, 0.3]), (500, 1))
    path = commanded_path(cmd, 0.02, np.zeros(2), 0.0)
    radius = 0.5 / 0.3
    np.testing.assert_allclose(np.hypot(path[:, 0], path[:, 1] - radius), radius, atol=0.03)
    yaw = 0.3 * t
    rec = {"position": path, "rpy": np.stack([0 * t, 0 * t, np.angle(np.exp(1j * yaw))], 1)}
    with kept_figures(monkeypatch) as figs:
        plot_path(t, cmd, rec, tmp_path / "path.png", "path")
        vel = np.tile([0.5, 0.0], (500, 1))
        plot_tracking(t, cmd, vel, tmp_path / "tr.png", "tr", rec["rpy"][:, 2])
    assert len(figs) == 2 and all(assert_axes_contain_data(fig) > 0 for fig in figs)
    for name in ("path.png", "tr.png"):
        assert (tmp_path / name).stat().st_size > 1000
    from hzd_mjx.evaluation.plots import smoothed_yaw_rate

    np.testing.assert_allclose(smoothed_yaw_rate(rec["rpy"][:, 2], 0.02), 0.3, atol=1e-6)


def build_turning_env_config():
    from hzd_mjx.cassie.env import default_config

    cfg = default_config()
    cfg.command.yaw_rate_range_radps = (-0.5, 0.5)
    return cfg


@pytest.mark.timeout(120)
def test_joystick_task_reads_the_yaw_rate_command():
    """The end-to-end task: a yaw-rate command adds one observation input and its
    tracking_ang_vel term tracks it; a planar one leaves both as they were. Shaped by a
    pair of rates (the robust preset's), the env and the deployed controller slew vx and
    vy and pass the yaw rate through, as the HZD task does; the privileged critic sees it."""
    from hzd_mjx.e2e import controller as jc
    from hzd_mjx.e2e import joystick as jt
    from hzd_mjx.ppo import privileged

    turning = {"command.yaw_rate_range_radps": (-0.5, 0.5), "command.max_accel_mps2": (1.0, 1.0)}
    env = jt.make_joystick_env(turning)
    assert env.observation_size == jc.OBS_SIZE + 1
    np.testing.assert_allclose(env.command_step, [0.02, 0.02, 0.0])
    critic = privileged.PrivilegedCriticWrapper(env).observation_size["privileged_state"]
    assert critic == (jc.OBS_SIZE + 1 + privileged.PRIVILEGED_SIZE + 1,)
    # one env tick traced (shapes only, no compile): command, observation and reward fit
    cmd = jnp.array([0.5, 0.0, 0.3])
    s0 = jax.eval_shape(env.reset_with_command, jax.random.PRNGKey(0), cmd)
    s1 = jax.eval_shape(env.step, s0, jnp.zeros(env.action_size))
    assert s1.obs.shape == (env.observation_size,) and s1.info["command_shaped"].shape == (3,)
    extra = jax.eval_shape(lambda d: privileged.privileged_features(env, d, cmd), s1.pipeline_state)
    assert extra.shape == (privileged.privileged_size(3),)
    obs = lateral_obs([0.5, 0.0, 0.4])
    assert jc.joystick_observation(obs, jnp.zeros(2), jnp.zeros(10)).shape == (jc.OBS_SIZE + 1,)
    # the deployed controller: 1 m/s² at 0.008 s ticks slews vx and vy, the yaw rate jumps
    ctrl = jc.make_joystick_controller(
        dt_s=0.002, tick_substeps=4, policy_fn=lambda _p, x: 0.0 * x[:10], max_accel_mps2=(1, 1)
    )
    state = ctrl.init(obs.replace(command=jnp.zeros(3)))
    _, state = jax.jit(ctrl.step)(None, state, obs.replace(command=jnp.array([1.0, -1.0, 0.4])))
    np.testing.assert_allclose(np.asarray(state.command), [0.008, -0.008, 0.4], atol=1e-7)
    args = dict(
        velocity=jnp.array([0.5, 0.0]),
        velocity_filtered=jnp.array([0.5, 0.0]),
        angvel_body=jnp.array([0.0, 0.0, 0.4]),
        angvel_world=jnp.zeros(3),
        rpy=jnp.zeros(3),
        torque_abs_sum=jnp.zeros(()),
        action=jnp.zeros(10),
        last_action=jnp.zeros(10),
        air_time_s=jnp.zeros(2),
        first_contact=jnp.zeros(2, bool),
        contact=jnp.ones(2, bool),
        foot_velocity_xy=jnp.zeros((2, 2)),
        foot_height=jnp.zeros(2),
        clock_phase=jnp.zeros(()),
        joint_pos=jnp.zeros(10),
        pose=jnp.zeros(10),
        done=jnp.zeros(()),
    )
    ang, step_vel = (jt.REWARD_TERMS.index(k) for k in ("tracking_ang_vel", "tracking_step_vel"))
    cfg = env.config
    turning = jt.reward_terms(cfg.reward, command=jnp.array([0.5, 0.0, 0.4]), **args)
    planar = jt.reward_terms(cfg.reward, command=jnp.array([0.5, 0.0]), **args)
    assert float(turning[ang]) == pytest.approx(1.0)
    assert float(planar[ang]) == pytest.approx(np.exp(-0.16 / cfg.reward.tracking_sigma))
    assert float(turning[step_vel]) == float(planar[step_vel]) == pytest.approx(1.0)


@pytest.mark.timeout(300)
def test_evaluation_of_a_turning_run(tmp_path):
    """`evaluate_engine` on a run that turns (the nominal gait, full model, a tiny
    protocol): yaw-rate errors in the rows, the summary and the acceptance, the path from
    above; the command-step test takes (vx, vy, yaw_rate) steps."""
    from hzd_mjx import evaluation
    from hzd_mjx.evaluation import robustness

    policy = EvalPolicy(CassieWalk(build_turning_env_config()))
    tiny = Protocol(
        tracking_seconds=1.0,
        steady_state_from_s=0.4,
        tracking_vx=(0.0,),
        tracking_vy=(0.0,),
        turning_vx=(0.0,),
        turning_yaw_rate=(0.5,),
        schedule_segment_s=0.4,
        turning_schedule=((0.0, 0.0, 0.0), (0.2, 0.0, 0.3)),
        limit_cycle_vx=0.0,
        push_walk_vx=0.0,
        push_start_s=0.2,
        push_duration_s=0.3,
        push_episode_s=0.6,
        push_magnitudes_N=(0,),
        response_vx=0.0,
    )
    res = evaluation.evaluate_engine("mujoco_full", policy, tiny, tmp_path, print)
    rows = res["tracking"]
    assert [r["command_mps"] for r in rows] == [[0.0, 0.0, 0.0], [0.0, 0.0, 0.5]]
    assert all(np.isfinite(r["abs_error_yaw_rate_radps"]) for r in rows)
    assert res["tracking_yaw_rate_error_max_radps"] == max(
        r["abs_error_yaw_rate_radps"] for r in rows
    )
    # The drift alone: |mean - command| <= mean |each - command|, row by row.
    assert res["tracking_mean_yaw_rate_error_max_radps"] == max(
        r["mean_yaw_rate_error_radps"] for r in rows
    )
    assert all(r["mean_yaw_rate_error_radps"] <= r["abs_error_yaw_rate_radps"] + 1e-6 for r in rows)
    assert "yaw_rate_error_le_0p05_radps" in evaluation.acceptance(res)
    assert (tmp_path / "path_mujoco_full.png").stat().st_size > 1000
    steps = dataclasses.replace(
        robustness.QUICK_ROBUSTNESS, step_commands=((0.0, 0.0), (0.3, 0.0, 0.3))
    )
    out = robustness.run_command_steps(make_engine("mujoco_full", policy).batch, steps, 0.02)
    assert out["command_step_trials"] == 4 and out["command_step"][0]["to_mps"] == [0.3, 0.0, 0.3]


@pytest.mark.timeout(300)
def test_onnx_export_of_a_turning_controller(tmp_path):
    """The ONNX export of the shipped policy under the heading target: a command input of
    3, the heading target in its state, and the exported controller turning as the jitted
    one does over 1 s in the full model (torques within the export's own 1e-3 N·m)."""
    import json
    import shutil

    pytest.importorskip("onnxruntime")
    from hzd_mjx import deploy
    from hzd_mjx.export.bundle import export_run

    run = tmp_path / "run"
    run.mkdir()
    for name in ("params.npz", "summary.json"):
        shutil.copy(SHIPPED / name, run / name)
    config = json.loads((SHIPPED / "config.json").read_text())
    config["env"]["command"]["yaw_rate_range_radps"] = [-0.5, 0.5]
    (run / "config.json").write_text(json.dumps(config))
    spec = export_run(run, out_dir=tmp_path / "onnx", log=lambda m: None)
    rows = {r["name"]: r for r in spec["observation"] + spec["state"]}
    assert rows["obs.command"]["shape"] == [3] and "state.hzd.heading_target" in rows
    assert spec["commands"]["yaw_rate_range_radps"] == [-0.5, 0.5]
    assert {r["name"]: r["shape"] for r in spec["observe"]["inputs"]}["command"] == [3]
    engine = make_engine("mujoco_full", load_inputs(run).policy)
    init_fn, step_fn = engine.policy.controller(engine.timestep_s)
    onnx_ctrl = deploy.OnnxController(tmp_path / "onnx", spec)
    names = [r["name"] for r in spec["observation"]]
    cmd = np.float32([TURN_VX, 0.0, TURN_RATE])

    @jax.jit
    def control(cs, qpos, qvel, z):
        obs = sensors.hzd_observation(qpos, qvel, z, cmd)
        tau, cs = step_fn(engine.policy.params, cs, obs)
        return tau, cs, jax.tree.leaves(obs)

    m, d = engine.model, mujoco.MjData(engine.model)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    obs0 = sensors.hzd_observation(d.qpos, d.qvel, d.site_xpos[engine.sole, 2], cmd)
    cs = jax.jit(init_fn)(obs0)
    for name, x in zip(names, jax.tree.leaves(obs0), strict=True):
        np.copyto(onnx_ctrl.obs[name], np.asarray(x, np.float32))
    onnx_ctrl.reset()
    worst = 0.0
    for _ in range(int(round(1.0 / engine.timestep_s))):
        tau, cs, obs = control(cs, d.qpos, d.qvel, d.site_xpos[engine.sole, 2])
        for name, x in zip(names, obs, strict=True):
            np.copyto(onnx_ctrl.obs[name], x)
        worst = max(worst, float(np.max(np.abs(onnx_ctrl.step() - np.asarray(tau)))))
        d.ctrl[:] = np.asarray(tau) / np.asarray(spec["motor_gear"])
        mujoco.mj_step(m, d)
    assert worst <= 1e-3, worst
    target = float(onnx_ctrl.state("state.hzd.heading_target"))
    assert target == pytest.approx(float(cs.hzd.heading_target), abs=1e-5) and target > 0.2
