"""Policy + controller composition: reproduces the environment substep for substep."""

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from hzd_mjx.cassie import sensors
from hzd_mjx.es import train as es_train
from hzd_mjx.walking_controller import make_walking_controller


def test_walking_controller_matches_env(env, jit_env):
    _, step = jit_env
    spec, theta = es_train.make_policy_spec(env, jax.random.PRNGKey(0))
    theta = theta + 0.05 * jax.random.normal(jax.random.PRNGKey(1), theta.shape)
    command = jnp.array([0.3, 0.0])
    state = jax.jit(lambda k: env.reset_with_model(env.mjx_model, k, command))(
        jax.random.PRNGKey(2)
    )
    data0 = state.pipeline_state
    ticks = 3
    for _ in range(ticks):
        state = step(state, spec.apply(theta, state.obs))

    init_fn, step_fn = make_walking_controller(
        dt_s=env.mj_model.opt.timestep, tick_substeps=env.n_substeps, unravel=spec.unravel
    )
    sole = env._sole_ids

    @jax.jit
    def substep(carry, theta):
        data, cs = carry
        obs = sensors.hzd_observation(data.qpos, data.qvel, data.site_xpos[sole, 2], command)
        tau, cs = step_fn(theta, cs, obs)
        data = mjx.step(env.mjx_model, data.replace(ctrl=tau / env._gear))
        return data, cs

    obs0 = sensors.hzd_observation(data0.qpos, data0.qvel, data0.site_xpos[sole, 2], command)
    carry = (data0, init_fn(obs0))
    for _ in range(ticks * env.n_substeps):
        carry = substep(carry, theta)
    np.testing.assert_allclose(
        np.asarray(carry[0].qpos), np.asarray(state.pipeline_state.qpos), atol=1e-5
    )
    np.testing.assert_allclose(
        np.asarray(carry[1].params.alpha),
        np.asarray(env.params_from_action(state.info["held_action"]).alpha),
        atol=1e-6,
    )
