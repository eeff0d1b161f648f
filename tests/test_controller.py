"""The HZD controller: mirroring, switching, continuity, limits, jit/vmap/grad, and walking."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from hzd_mjx.cassie import constants as c
from hzd_mjx.hzd import controller as hzd
from hzd_mjx.hzd.bezier import bezier

INIT, STEP = hzd.make_hzd_controller()
STEP_JIT = jax.jit(STEP)


def _random_obs(key, command=(0.3, -0.1)):
    ks = jax.random.split(key, 6)
    lo, hi = (jnp.asarray(x) for x in hzd.joint_limits())
    return hzd.HZDObservation(
        joint_pos=jax.random.uniform(ks[0], (10,), minval=lo, maxval=hi),
        joint_vel=jax.random.normal(ks[1], (10,)),
        rpy=0.2 * jax.random.normal(ks[2], (3,)),
        rpy_rate=jax.random.normal(ks[3], (3,)),
        velocity=0.5 * jax.random.normal(ks[4], (2,)),
        foot_height=jax.random.uniform(ks[5], (2,), maxval=0.1),
        command=jnp.asarray(command, jnp.float32),
    )


def _random_params(key):
    k1, k2, k3 = jax.random.split(key, 3)
    nominal = hzd.nominal_params()
    return nominal.replace(
        alpha=nominal.alpha + 0.1 * jax.random.normal(k1, nominal.alpha.shape),
        kfp=nominal.kfp * jax.random.uniform(k2, (2,), minval=0.5, maxval=1.5),
        kt=nominal.kt * jax.random.uniform(k3, (2,), minval=0.5, maxval=1.5),
    )


def test_roles_and_legs_are_inverse():
    q = jnp.arange(10.0)
    for stance in (0, 1):
        np.testing.assert_array_equal(
            hzd.legs_from_roles(hzd.roles_from_legs(q, stance), stance), q
        )
    roles = hzd.roles_from_legs(q, 1)  # right stance: stance row is the mirrored right leg
    np.testing.assert_array_equal(roles[:5], q[5:] * c.MIRROR_SIGN)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_left_stance_step_mirrors_onto_right_stance_step(seed):
    """A left-stance step reflected through the sagittal plane is a right-stance step."""
    key = jax.random.PRNGKey(seed)
    obs, params = _random_obs(key), _random_params(jax.random.fold_in(key, 1))
    state = INIT(obs, stance=0).replace(
        time_in_step_s=jnp.float32(0.1), velocity_filtered=jnp.array([0.2, 0.15])
    )
    tau, new = STEP_JIT(params, state, obs)
    tau_m, new_m = STEP_JIT(params, hzd.mirror_state(state), hzd.mirror_observation(obs))
    assert int(new.stance) == 0 and int(new_m.stance) == 1
    np.testing.assert_allclose(np.asarray(tau_m), np.asarray(hzd.mirror_legs(tau)), atol=1e-4)


def test_torques_respect_limits():
    params = _random_params(jax.random.PRNGKey(3)).replace(kd_scale=jnp.float32(5.0))
    obs = _random_obs(jax.random.PRNGKey(4))
    obs = obs.replace(joint_vel=100.0 * obs.joint_vel, joint_pos=-obs.joint_pos)
    tau, _ = STEP_JIT(params, INIT(obs), obs)
    assert np.all(np.abs(np.asarray(tau)) <= c.JOINT_TORQUE_LIMIT_NM + 1e-4)
    assert np.any(np.isclose(np.abs(np.asarray(tau)), c.JOINT_TORQUE_LIMIT_NM))


def test_step_switches_on_timeout_and_on_touchdown_after_lift():
    params = hzd.nominal_params()
    obs = _random_obs(jax.random.PRNGKey(5)).replace(foot_height=jnp.array([0.0, 0.05]))
    state = INIT(obs, stance=0)
    period_ticks = int(round(hzd.default_config().step_duration_s / hzd.default_config().dt_s))
    for _ in range(period_ticks - 1):  # swing foot stays up: only the timeout ends the step
        _, state = STEP_JIT(params, state, obs)
    assert int(state.stance) == 0 and bool(state.swing_lifted)
    _, state = STEP_JIT(params, state, obs)
    assert int(state.stance) == 1 and int(state.num_steps) == 1
    # Touchdown of the (now left) swing foot after mid-step ends the step early.
    lifted = obs.replace(foot_height=jnp.array([0.05, 0.0]))
    for _ in range(period_ticks // 2 + 1):
        _, state = STEP_JIT(params, state, lifted)
    assert int(state.stance) == 1
    _, state = STEP_JIT(params, state, obs.replace(foot_height=jnp.array([0.0, 0.0])))
    assert int(state.stance) == 0 and int(state.num_steps) == 2
    np.testing.assert_allclose(float(state.phase), 0.0)


def test_desired_joints_start_at_measured_joints():
    """Continuity: at s = 0 the (unregulated) target equals the measured joints."""
    params = _random_params(jax.random.PRNGKey(6)).replace(kfp=jnp.zeros(2), kt=jnp.zeros(2))
    obs = _random_obs(jax.random.PRNGKey(7)).replace(
        rpy=jnp.zeros(3), rpy_rate=jnp.zeros(3), velocity=jnp.zeros(2), command=jnp.zeros(2)
    )
    for stance in (0, 1):
        state = INIT(obs, stance=stance)
        q_target, _ = hzd.desired_joints(params, state, obs, hzd.default_config())
        np.testing.assert_allclose(np.asarray(q_target), np.asarray(obs.joint_pos), atol=1e-5)
        late = state.replace(phase=jnp.float32(0.8))
        q_late, _ = hzd.desired_joints(params, late, obs, hzd.default_config())
        expected = hzd.legs_from_roles(bezier(params.alpha, 0.8), stance)
        lo, hi = hzd.joint_limits()
        np.testing.assert_allclose(
            np.asarray(q_late), np.clip(np.asarray(expected), lo, hi), atol=1e-5
        )


def test_jit_vmap_and_grad():
    keys = jax.random.split(jax.random.PRNGKey(8), 8)
    obs = jax.vmap(_random_obs)(keys)
    params = jax.vmap(_random_params)(keys)
    states = jax.vmap(INIT)(obs)
    tau, new = jax.jit(jax.vmap(STEP))(params, states, obs)
    assert tau.shape == (8, 10) and new.phase.shape == (8,)

    def loss(p):
        t, _ = STEP(p, INIT(obs_one), obs_one)
        return jnp.sum(t**2)

    obs_one = _random_obs(jax.random.PRNGKey(9))
    obs_one = obs_one.replace(joint_pos=0.5 * obs_one.joint_pos)
    grads = jax.grad(loss)(hzd.nominal_params().replace(alpha=hzd.nominal_params().alpha * 0.9))
    leaves = jax.tree.leaves(grads)
    assert all(np.all(np.isfinite(np.asarray(g))) for g in leaves)
    assert float(jnp.abs(grads.alpha).sum()) > 0


def test_joint_pd_hold_alone_lets_cassie_fall():
    """Why the controller exists: a stiff PD hold of the home pose, pelvis free, falls."""
    from hzd_mjx.cassie.model import load_mj_model

    model = load_mj_model("mjx")
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.qvel[0] = 0.2  # a small nudge
    target = data.qpos[c.MOTOR_QPOS_IDX].copy()
    for _ in range(int(3.0 / model.opt.timestep)):
        tau = 800 * (target - data.qpos[c.MOTOR_QPOS_IDX]) - 20 * data.qvel[c.MOTOR_QVEL_IDX]
        data.ctrl[:] = np.clip(tau / c.MOTOR_GEAR, -c.MOTOR_CTRL_LIMIT, c.MOTOR_CTRL_LIMIT)
        mujoco.mj_step(model, data)
    assert data.qpos[2] < 0.6


def test_nominal_gait_keeps_cassie_up_and_stepping_in_mjx(env, jit_env):
    """The hand-set nominal parameters (action 0.5 = mid-range) step in place for 2 s."""
    _, step = jit_env
    reset = jax.jit(lambda k: env.reset_with_command(k, jnp.zeros(2)))
    state = reset(jax.random.PRNGKey(0))
    action = jnp.full(45, 0.5)
    np.testing.assert_allclose(
        np.asarray(env.params_from_action(action).alpha), hzd.NOMINAL_ALPHA, atol=1e-5
    )
    min_height = 10.0
    for _ in range(int(2.0 / env.dt)):
        state = step(state, action)
        min_height = min(min_height, float(state.pipeline_state.qpos[2]))
        assert float(state.done) == 0.0
    assert min_height > 0.6
    assert int(state.info["ctrl_state"].num_steps) >= 4
