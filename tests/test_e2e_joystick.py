"""The end-to-end joystick task (`hzd_mjx.e2e`): config checks, the controller's pieces, the
env on CPU for a few ticks, and the env against the deployable controller.

MJX compiles slowly on CPU: reset, step and one controller substep are jitted once for the
module; every rollout here is a handful of ticks of one env.
"""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from hzd_mjx.cassie import constants as c
from hzd_mjx.cassie import physics, sensors
from hzd_mjx.e2e import controller as jc
from hzd_mjx.e2e import joystick as jt
from hzd_mjx.hzd import controller as hzd

ZERO_CMD = jnp.zeros(2, jnp.float32)


@pytest.fixture(scope="module")
def env():
    return jt.make_joystick_env()


@pytest.fixture(scope="module")
def jit_env(env):
    """(reset_with_command, step) jitted once for the module."""
    return jax.jit(env.reset_with_command), jax.jit(env.step)


@pytest.fixture(scope="module")
def standing(env, jit_env):
    """200 ticks (4 s, an ES episode) at action 0 and command 0: the states after each
    tick."""
    reset, step = jit_env
    state = reset(jax.random.PRNGKey(0), ZERO_CMD)
    states = [state]
    for _ in range(200):
        state = step(state, jnp.zeros(env.action_size))
        states.append(state)
    return states


def _policy(weights, x):
    """A small fixed 'network': tanh of a linear map of the observation [OBS_SIZE]."""
    return jnp.tanh(weights @ x)


# --------------------------------------------------------------------------- config
@pytest.mark.timeout(60)
def test_config_rejects_misspelt_keys_and_bad_values():
    cfg = jt.default_config()
    with pytest.raises(AttributeError):
        cfg.reward.scales.tracking_lin_vell = 1.0
    with pytest.raises(AttributeError):
        cfg.controller.action_scal = 0.3
    with pytest.raises(KeyError, match="reward.scale.pose"):
        jt.make_joystick_env({"reward.scale.pose": -1.0})
    for key, value in (
        ("controller.action_scale", 0.0),
        ("controller.kp", (600.0, 200.0)),
        ("controller.gait_frequency_hz", -1.0),
        ("controller.pose_offset", (0.1, 0.0)),
        ("reward.step_velocity_sigma_mps", 0.0),
        ("reward.tracking_sigma", 0.0),
        ("reward.air_time_range_s", (0.5, 0.2)),
        ("reward.soft_joint_limit_factor", 1.5),
        ("command.vx_range_mps", (1.0, -1.0)),
        ("push.probability", 2.0),
    ):
        bad = jt.default_config()
        *parents, leaf = key.split(".")
        node = bad
        for p in parents:
            node = node[p]
        node[leaf] = value
        with pytest.raises(ValueError, match=key.replace(".", r"\.")):
            jt.validate_config(bad)
    bad = jt.default_config()
    with bad.reward.unlocked():
        bad.reward.scales = dict(bad.reward.scales.to_dict(), feet_clearence=-1.0)
    with pytest.raises(ValueError, match="feet_clearence"):
        jt.validate_config(bad)
    jt.validate_config(jt.default_config())
    assert set(jt.default_config().reward.scales.keys()) == set(jt.REWARD_TERMS)


# ----------------------------------------------------------------------- controller
@pytest.mark.timeout(60)
def test_joint_targets_are_the_default_pose_at_zero_and_clip():
    cfg = jc.default_config()
    pose = jc.default_pose()
    assert pose.shape == (10,)
    # The home keyframe's motor angles (hip pitch about 0.5 rad, knee about -1.3 rad).
    home = jc.home_pose()
    np.testing.assert_allclose(home[[2, 3]], [0.4998, -1.3056], atol=1e-3)
    # The default pose: home with the standing offsets, the right hip roll mirrored (both
    # legs splayed outward), the knees straightened and the feet turned back alike.
    offset = np.asarray(cfg.pose_offset)
    np.testing.assert_allclose(
        pose - home, np.concatenate([offset, offset * c.MIRROR_SIGN]), atol=1e-6
    )
    assert pose[0] - home[0] == pytest.approx(0.2) and pose[5] - home[5] == pytest.approx(-0.2)
    assert pose[3] - home[3] == pose[8] - home[8] == pytest.approx(0.05)
    np.testing.assert_allclose(np.asarray(jc.joint_targets(jnp.zeros(10), cfg)), pose, atol=1e-7)
    np.testing.assert_allclose(
        np.asarray(jc.joint_targets(jnp.full(10, jnp.nan), cfg)), pose, atol=1e-7
    )
    low, high = jc.joint_limits()
    # The right hip roll range is the left's mirrored.
    np.testing.assert_allclose([low[5], high[5]], [-0.3927, 0.2618], atol=1e-4)
    up = np.asarray(jc.joint_targets(jnp.full(10, 5.0), cfg))  # beyond 1: clipped to 1 first
    np.testing.assert_allclose(up, np.minimum(pose + cfg.action_scale, high), atol=1e-6)
    assert np.any(up < pose + cfg.action_scale - 1e-3)  # some joint hits its range
    down = np.asarray(jc.joint_targets(-jnp.ones(10), cfg))
    np.testing.assert_allclose(down, np.maximum(pose - cfg.action_scale, low), atol=1e-6)
    assert np.all(up <= high) and np.all(down >= low)


@pytest.mark.timeout(60)
def test_observation_layout_and_gravity(mj_model):
    assert jc.OBS_SIZE == sum(n for _, n in jc.OBS_LAYOUT) == 42
    # Gravity in the pelvis frame from roll and pitch matches MuJoCo's pelvis rotation.
    data = mujoco.MjData(mj_model)
    data.qpos[:] = mj_model.key(c.HOME_KEYFRAME).qpos
    rpy = np.array([0.2, -0.3, 0.7])
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    for axis, angle in zip(np.eye(3)[::-1], rpy[::-1], strict=True):  # yaw, pitch, roll
        turn = np.zeros(4)
        mujoco.mju_axisAngle2Quat(turn, axis, angle)
        mujoco.mju_mulQuat(quat, quat.copy(), turn)  # R = Rz(yaw) Ry(pitch) Rx(roll)
    data.qpos[3:7] = quat
    mujoco.mj_forward(mj_model, data)
    pelvis = mj_model.body(c.PELVIS_BODY).id
    expected = data.xmat[pelvis].reshape(3, 3).T @ np.array([0.0, 0.0, -1.0])
    seen_rpy = sensors.quat_to_rpy(jnp.asarray(data.qpos[3:7]))
    np.testing.assert_allclose(np.asarray(seen_rpy), rpy, atol=1e-5)
    np.testing.assert_allclose(np.asarray(jc.gravity_in_pelvis(seen_rpy)), expected, atol=1e-5)

    # Every block comes from the HZDObservation, so a perturbed observation shows in it.
    pose = jc.default_pose()
    obs = hzd.HZDObservation(
        joint_pos=jnp.asarray(pose) + 0.1,
        joint_vel=jnp.arange(10.0),
        rpy=jnp.zeros(3),
        rpy_rate=jnp.array([0.1, 0.2, 0.3]),
        velocity=jnp.array([0.4, -0.1]),
        foot_height=jnp.zeros(2),
        command=jnp.array([0.5, 0.2]),
    )
    x = np.asarray(jc.joystick_observation(obs, jc.clock_features(0.5), jnp.full(10, 0.25)))
    blocks = {}
    start = 0
    for name, size in jc.OBS_LAYOUT:
        blocks[name] = x[start : start + size]
        start += size
    np.testing.assert_allclose(blocks["angular_rate"], [0.1, 0.2, 0.3], atol=1e-6)
    np.testing.assert_allclose(blocks["gravity"], [0.0, 0.0, -1.0], atol=1e-6)
    np.testing.assert_allclose(blocks["joint_pos"], 0.1, atol=1e-6)
    np.testing.assert_allclose(blocks["joint_vel"], np.arange(10.0), atol=1e-6)
    np.testing.assert_allclose(blocks["last_action"], 0.25)
    np.testing.assert_allclose(blocks["command"], [0.5, 0.2], atol=1e-6)
    np.testing.assert_allclose(blocks["velocity"], [0.4, -0.1], atol=1e-6)
    np.testing.assert_allclose(blocks["clock"], [np.sin(0.5), np.cos(0.5)], atol=1e-6)


@pytest.mark.timeout(120)
def test_controller_queries_the_policy_once_per_tick_and_holds_the_targets():
    n = 4
    ctrl = jc.make_joystick_controller(
        dt_s=0.002, tick_substeps=n, config=jc.default_config(), policy_fn=_policy
    )
    weights = 0.3 * jax.random.normal(jax.random.PRNGKey(0), (10, jc.OBS_SIZE))
    pose = jnp.asarray(jc.default_pose())
    obs0 = hzd.HZDObservation(
        joint_pos=pose,
        joint_vel=jnp.zeros(10),
        rpy=jnp.zeros(3),
        rpy_rate=jnp.zeros(3),
        velocity=jnp.zeros(2),
        foot_height=jnp.zeros(2),
        command=jnp.array([0.3, 0.0]),
    )
    step = jax.jit(ctrl.step)
    state = ctrl.init(obs0)
    targets, phases = [], []
    for k in range(3 * n):
        # A changing observation: a policy queried every substep would change its targets.
        obs = obs0.replace(joint_vel=jnp.full(10, 0.5 * k), rpy_rate=jnp.full(3, 0.1 * k))
        x = jc.joystick_observation(obs, jc.clock_features(state.clock_phase), state.last_action)
        torque, state = step(weights, state, obs)
        targets.append(np.asarray(state.targets))
        phases.append(float(state.clock_phase))
        if k % n == 0:
            np.testing.assert_allclose(
                np.asarray(state.last_action), np.asarray(_policy(weights, x)), atol=1e-5
            )
        # The PD law on the held targets, saturated.
        expected = np.clip(
            np.tile(np.asarray(jc.default_config().kp), 2) * (targets[-1] - np.asarray(pose))
            - np.tile(np.asarray(jc.default_config().kd), 2) * 0.5 * k,
            -c.JOINT_TORQUE_LIMIT_NM,
            c.JOINT_TORQUE_LIMIT_NM,
        )
        np.testing.assert_allclose(np.asarray(torque), expected, rtol=1e-5, atol=1e-3)
    for k in range(3 * n):
        held = targets[k - k % n]
        np.testing.assert_array_equal(targets[k], held)
    assert not np.allclose(targets[0], targets[n])  # a new query at the next tick
    assert int(state.substep) == 3 * n and int(state.hzd.num_steps) == 0
    # The gait clock advances 2π f dt per substep.
    step_rad = 2 * np.pi * jc.default_config().gait_frequency_hz * 0.002
    np.testing.assert_allclose(np.diff(phases), step_rad, atol=1e-5)
    assert abs(jc.default_config().gait_frequency_hz - 1 / 0.7) < 1e-9


@pytest.mark.timeout(60)
def test_reward_term_pieces():
    h = 0.1
    prof = np.asarray(jt.swing_height_profile(jnp.array([-np.pi, -np.pi / 2, 0.0, 3.1]), h))
    np.testing.assert_allclose(prof, [0.0, h / 2, h, 0.0], atol=2e-4)
    cfg = jt.default_reward_config()
    pose = jnp.asarray(jc.default_pose())

    def terms(**kw):
        args = dict(
            command=jnp.array([0.5, 0.0]),
            velocity=jnp.array([0.5, 0.0]),
            velocity_filtered=jnp.array([0.5, 0.0]),
            angvel_body=jnp.zeros(3),
            angvel_world=jnp.zeros(3),
            rpy=jnp.zeros(3),
            torque_abs_sum=jnp.asarray(100.0),
            action=jnp.zeros(10),
            last_action=jnp.zeros(10),
            air_time_s=jnp.array([0.45, 0.02]),
            first_contact=jnp.array([True, False]),
            contact=jnp.array([True, True]),
            foot_velocity_xy=jnp.zeros((2, 2)),
            foot_height=jnp.zeros(2),
            clock_phase=jnp.asarray(-np.pi),
            joint_pos=pose,
            pose=pose,
            done=jnp.asarray(False),
        )
        args.update(kw)
        return dict(zip(jt.REWARD_TERMS, np.asarray(jt.reward_terms(cfg, **args)), strict=True))

    t = terms()
    assert t["tracking_lin_vel"] == pytest.approx(1.0) == t["tracking_step_vel"]
    # The step-velocity kernel is the HZD task's: at 0.1 m/s under the ES fast preset's
    # 0.15 m/s it costs 36 % (Playground's wide kernel: 4 %).
    with cfg.unlocked():
        cfg.step_velocity_sigma_mps = 0.15
    slow_step = terms(velocity_filtered=jnp.array([0.4, 0.0]), velocity=jnp.array([0.4, 0.0]))
    assert slow_step["tracking_step_vel"] == pytest.approx(np.exp(-((0.1 / 0.15) ** 2)), rel=1e-5)
    assert slow_step["tracking_lin_vel"] == pytest.approx(np.exp(-0.01 / 0.25), rel=1e-5)
    assert t["feet_air_time"] == pytest.approx(0.25)  # 0.45 s - 0.2 s at the touchdown
    assert t["torques"] == pytest.approx(100.0)
    assert t["pose"] == t["dof_pos_limits"] == t["termination"] == 0.0
    assert terms(command=jnp.zeros(2), velocity=jnp.zeros(2))["feet_air_time"] == 0.0
    slow = terms(velocity=jnp.array([0.0, 0.0]))["tracking_lin_vel"]
    assert slow == pytest.approx(np.exp(-0.25 / 0.25), rel=1e-5)
    assert terms(air_time_s=jnp.array([0.9, 0.0]))["feet_air_time"] == pytest.approx(0.3)
    far = terms(joint_pos=pose.at[3].set(-2.86))  # knee at its range limit
    assert far["dof_pos_limits"] > 0.0 and far["joint_deviation_knee"] > 1.0
    assert terms(done=jnp.asarray(True))["termination"] == 1.0


# ------------------------------------------------------------------------------ env
@pytest.mark.timeout(300)
def test_env_shapes_and_reset(env, jit_env):
    assert env.observation_size == jc.OBS_SIZE and env.action_size == 10
    assert env.backend == "mjx" and env.n_substeps == 10
    assert env.physics_dt == pytest.approx(0.002) and env.dt == pytest.approx(0.02)
    assert env.motor_gear.shape == (10,) and len(env.sole_site_ids) == 4
    np.testing.assert_allclose(env.default_pose, jc.default_pose())
    sys0 = env.sys
    env.sys = sys0.replace(opt=sys0.opt)
    assert env.sys is not sys0
    env.sys = sys0
    reset, _ = jit_env
    state = reset(jax.random.PRNGKey(0), jnp.array([0.4, 0.1]))
    assert state.obs.shape == (jc.OBS_SIZE,) and np.all(np.isfinite(np.asarray(state.obs)))
    assert sorted(state.metrics) == sorted(jt.METRICS)
    assert all(float(v) == 0.0 for v in state.metrics.values())
    assert {"num_steps", "velocity_error_mps", "step_ended"} <= set(state.metrics)
    assert float(state.reward) == 0.0 and float(state.done) == 0.0
    ctrl = state.info["ctrl_state"]
    assert isinstance(ctrl, jc.JoystickState) and int(ctrl.substep) == 0
    np.testing.assert_allclose(np.asarray(state.info["command"]), [0.4, 0.1], atol=1e-7)
    np.testing.assert_allclose(np.asarray(state.obs[36:38]), [0.4, 0.1], atol=1e-7)
    # at home: the joint block is home - default pose
    home_minus_pose = jc.home_pose() - env.default_pose
    np.testing.assert_allclose(np.asarray(state.obs[6:16]), home_minus_pose, atol=1e-5)


@pytest.mark.timeout(300)
def test_action_zero_stands_for_an_episode(env, standing):
    """At action 0 the default gains and pose hold Cassie up for a whole ES episode (4 s,
    command 0): level and at standing height (under the HZD controller's gains at ``home``
    it tipped forward after about 1.1 s, benchmarks/ppo_standing_sweep.py)."""
    for state in standing[1:]:
        assert float(state.done) == 0.0
        assert float(state.pipeline_state.qpos[2]) > 0.85
        rpy = sensors.quat_to_rpy(state.pipeline_state.qpos[3:7])
        assert np.max(np.abs(np.asarray(rpy[:2]))) < 0.15
        assert np.isfinite(float(state.reward)) and float(state.reward) >= 0.0
        assert np.all(np.isfinite(np.asarray(state.obs)))
        assert sorted(state.metrics) == sorted(jt.METRICS)
        assert all(np.isfinite(float(v)) for v in state.metrics.values())
    last = standing[-1]
    q = np.asarray(last.pipeline_state.qpos[c.MOTOR_QPOS_IDX])
    assert np.max(np.abs(q - env.default_pose)) < 0.1
    weighted = sum(float(last.metrics[f"reward/{k}"]) for k in jt.REWARD_TERMS)
    assert float(last.reward) == pytest.approx(max(weighted, 0.0), abs=1e-6)
    # The walking-step clock runs: its 0.35 s timeout ends steps while it stands.
    assert float(last.metrics["num_steps"]) == int(last.info["ctrl_state"].hzd.num_steps) >= 10
    assert sum(float(s.metrics["step_ended"]) for s in standing) == float(last.metrics["num_steps"])
    assert int(last.info["ctrl_state"].substep) == 200 * env.n_substeps


@pytest.mark.timeout(300)
def test_nan_action_is_action_zero_and_a_blow_up_is_caught(env, jit_env, standing):
    _, step = jit_env
    state = standing[3]
    zero = step(state, jnp.zeros(10))
    nan = step(state, jnp.full(10, jnp.nan, jnp.float32))  # not weak-typed: no recompile
    np.testing.assert_array_equal(
        np.asarray(nan.pipeline_state.qpos), np.asarray(zero.pipeline_state.qpos)
    )
    # A state that blows up: the episode ends, the last finite state is kept, no NaN out.
    data = state.pipeline_state
    wild = state.replace(pipeline_state=data.replace(qvel=data.qvel.at[:6].set(1e30)))
    out = step(wild, jnp.zeros(10))
    assert float(out.done) == 1.0 and float(out.reward) == 0.0
    np.testing.assert_array_equal(np.asarray(out.pipeline_state.qpos), np.asarray(data.qpos))
    assert np.all(np.isfinite(np.asarray(out.obs)))
    assert all(np.isfinite(float(v)) for v in out.metrics.values())


@pytest.mark.timeout(300)
def test_env_matches_the_deployed_controller(env, jit_env):
    """The env under the actions of a fixed policy on its observations and the controller
    querying the same policy itself every `n_substeps` give the same trajectory."""
    reset, step = jit_env
    command = jnp.array([0.3, 0.0])
    weights = 0.2 * jax.random.normal(jax.random.PRNGKey(1), (10, jc.OBS_SIZE))
    state = reset(jax.random.PRNGKey(2), command)
    data0 = state.pipeline_state
    ticks = 3
    for _ in range(ticks):
        state = step(state, _policy(weights, state.obs))

    ctrl = jc.make_joystick_controller(
        dt_s=env.physics_dt,
        tick_substeps=env.n_substeps,
        config=env.config.controller,
        policy_fn=_policy,
    )
    sole = env.sole_site_ids

    @jax.jit
    def substep(carry, weights):
        data, cs = carry
        obs = sensors.hzd_observation(data.qpos, data.qvel, data.site_xpos[sole, 2], command)
        tau, cs = ctrl.step(weights, cs, obs)
        data = physics.step(env.sys, data.replace(ctrl=tau / env.motor_gear))
        return data, cs

    obs0 = sensors.hzd_observation(data0.qpos, data0.qvel, data0.site_xpos[sole, 2], command)
    carry = (data0, ctrl.init(obs0))
    for _ in range(ticks * env.n_substeps):
        carry = substep(carry, weights)
    # Float32 round-off differs between the scanned tick and single jitted substeps (about
    # 5e-7 m after the first tick under equal actions) and grows through the contacts and
    # the stiff standing gains (to about 2e-4 rad after 3 ticks); a wrong observation,
    # clock or hold would move the actions by O(0.1), the joints by O(0.01) rad.
    np.testing.assert_allclose(
        np.asarray(carry[0].qpos), np.asarray(state.pipeline_state.qpos), atol=5e-4
    )
    env_cs = state.info["ctrl_state"]
    # The test policy reads the raw joint velocities, which the round-off above moves by a
    # few 1e-2 rad/s: its actions agree to about 2e-3.
    np.testing.assert_allclose(
        np.asarray(carry[1].last_action), np.asarray(env_cs.last_action), atol=1e-2
    )
    assert float(carry[1].clock_phase) == pytest.approx(float(env_cs.clock_phase), abs=1e-5)
    assert int(carry[1].substep) == int(env_cs.substep) == ticks * env.n_substeps
    # The policy's actions are far from 0, so the check above compared real actuation.
    assert not np.allclose(np.asarray(env_cs.last_action), 0.0, atol=1e-2)


@pytest.mark.timeout(300)
def test_disturbances_reach_the_joystick_task():
    """Observation delay and noise, command switches with ramps and a push: the code paths
    shared with `CassieWalk` run here too (one more compile of this env)."""
    env = jt.make_joystick_env(
        {
            "observation.delay_range_s": (0.004, 0.004),
            "observation.noise_std.joint_pos": 0.01,
            "command.switch_rate_hz": 2.0,
            "command.ramp_s": 0.5,
            "push.probability": 1.0,
            "push.start_range_s": (0.0, 0.0),
            "push.magnitude_range_N": (30.0, 30.0),
        }
    )
    state = jax.jit(env.reset)(jax.random.PRNGKey(3))
    assert {"obs_line", "obs_delay_steps", "command_target"} <= set(state.info)
    assert int(state.info["obs_delay_steps"]) == 2
    step = jax.jit(env.step)
    for _ in range(3):
        state = step(state, jnp.zeros(10))
        assert float(state.done) == 0.0 and np.isfinite(float(state.reward))
        assert np.all(np.isfinite(np.asarray(state.obs)))
    truth = env.hzd_observation(state.pipeline_state, state.info["command"])
    clean = np.asarray(env._observation(truth, state.info["ctrl_state"]))
    seen = np.asarray(state.obs)
    joint_gap = np.abs(seen[6:16] - clean[6:16])
    assert 0.0 < np.max(joint_gap) < 0.1  # noisy and delayed, yet close
    np.testing.assert_allclose(seen[26:38], clean[26:38], atol=1e-6)  # action, command exact
    pelvis_force = np.asarray(state.pipeline_state.xfrc_applied[env.pelvis_body_id, :3])
    assert np.linalg.norm(pelvis_force) == pytest.approx(30.0, rel=1e-4)


@pytest.mark.timeout(120)
def test_controller_shapes_the_command_the_policy_reads():
    """With ``max_accel_mps2`` the policy reads the command slewed per tick, as the walking
    controller shapes it; a step from 0 to 1 m/s at 1 m/s² and 0.008 s ticks moves it by
    0.008 m/s a tick, and without shaping it jumps."""
    n = 4

    def policy(_p, x):
        return jnp.zeros(10) + 0.0 * x[0]

    obs0 = hzd.HZDObservation(
        joint_pos=jnp.asarray(jc.default_pose()),
        joint_vel=jnp.zeros(10),
        rpy=jnp.zeros(3),
        rpy_rate=jnp.zeros(3),
        velocity=jnp.zeros(2),
        foot_height=jnp.zeros(2),
        command=jnp.zeros(2),
    )
    target = obs0.replace(command=jnp.array([1.0, -1.0]))
    for rates, per_tick in (((1.0, 0.5), (0.008, -0.004)), (None, (1.0, -1.0))):
        ctrl = jc.make_joystick_controller(
            dt_s=0.002, tick_substeps=n, policy_fn=policy, max_accel_mps2=rates
        )
        state = ctrl.init(obs0)
        step = jax.jit(ctrl.step)
        seen = []
        for _ in range(3 * n):
            _, state = step(None, state, target)
            seen.append(np.asarray(state.command))
        ticks = np.asarray(seen)[::n]  # after the first, second and third query
        reach = np.arange(1, 4)[:, None] * np.abs(per_tick)
        expected = np.minimum(reach, 1.0) * np.sign(per_tick)
        np.testing.assert_allclose(ticks, expected, atol=1e-6)
        # the command is held between queries
        np.testing.assert_array_equal(np.asarray(seen)[1:n], np.repeat(ticks[:1], n - 1, 0))


@pytest.mark.timeout(300)
def test_env_shapes_the_command_as_the_hzd_task_does():
    """The joystick env with shaping: the policy's command block and the reward's command
    slew toward the one asked for; the tracking metrics score the one asked for."""
    env = jt.make_joystick_env({"command.max_accel_mps2": (1.0, 1.0)})
    state = jax.jit(env.reset_with_command)(jax.random.PRNGKey(0), ZERO_CMD)
    state = state.replace(info={**state.info, "command": jnp.array([0.5, 0.0])})
    step = jax.jit(env.step)
    names = [name for name, _ in jc.OBS_LAYOUT]
    start = sum(size for _, size in jc.OBS_LAYOUT[: names.index("command")])
    blocks = []
    for _ in range(2):
        state = step(state, jnp.zeros(env.action_size))
        blocks.append(np.asarray(state.obs[start : start + 2]))
    np.testing.assert_allclose(blocks, [[0.02, 0.0], [0.04, 0.0]], atol=1e-6)
    np.testing.assert_allclose(np.asarray(state.info["command"]), [0.5, 0.0])
