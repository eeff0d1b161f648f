"""Policy + controller composition: reproduces the environment substep for substep, and is
reflection-equivariant."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from turning_off_reference import lateral_obs

from hzd_mjx import policy as pol
from hzd_mjx.cassie import physics, sensors
from hzd_mjx.cassie.env import default_config
from hzd_mjx.hzd import controller as hzd
from hzd_mjx.walking_controller import make_walking_controller


def test_walking_controller_matches_env(env, jit_env):
    _, step = jit_env
    spec, theta = pol.make_policy_spec(env, jax.random.PRNGKey(0))
    theta = theta + 0.05 * jax.random.normal(jax.random.PRNGKey(1), theta.shape)
    command = jnp.array([0.3, 0.0])
    state = jax.jit(env.reset_with_command)(jax.random.PRNGKey(2), command)
    data0 = state.pipeline_state
    ticks = 3
    for _ in range(ticks):
        state = step(state, spec.apply(theta, state.obs))

    init_fn, step_fn = make_walking_controller(
        dt_s=env.mj_model.opt.timestep, tick_substeps=env.n_substeps, unravel=spec.unravel
    )
    sole = env.sole_site_ids

    @jax.jit
    def substep(carry, theta):
        data, cs = carry
        obs = sensors.hzd_observation(data.qpos, data.qvel, data.site_xpos[sole, 2], command)
        tau, cs = step_fn(theta, cs, obs)
        data = physics.step(env.sys, data.replace(ctrl=tau / env.motor_gear))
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
        np.asarray(state.info["latch"].params.alpha),
        atol=1e-6,
    )


@pytest.mark.parametrize("mirror", [True, False])
def test_policy_is_reflection_equivariant_only_with_mirrored_inputs(mirror):
    """A left-stance tick reflected through the sagittal plane is a right-stance tick of the
    whole policy + controller when the inputs are mirrored in right stance; without the
    mirroring the same network gives a different (non-mirrored) torque."""
    env_cfg = default_config()
    network = pol.HZDPolicyNetwork(num_outputs=pol.num_outputs(3))
    theta, unravel = pol.flatten_params(pol.init_params(jax.random.PRNGKey(0), network))
    theta = theta + 0.3 * jax.random.normal(jax.random.PRNGKey(1), theta.shape)
    init_fn, step_fn = make_walking_controller(
        dt_s=0.002,
        tick_substeps=10,
        network=network,
        unravel=unravel,
        output_scaling=pol.output_scaling_from_config(env_cfg.policy, 3),
        mirror_observation=mirror,
    )
    obs = lateral_obs([0.5, -0.2])
    state = init_fn(obs)
    state = state.replace(
        hzd=state.hzd.replace(
            step_velocity=jnp.array([0.35, 0.2]), step_velocity_error=jnp.array([-0.1, 0.3])
        )
    )
    mirrored = state.replace(hzd=hzd.mirror_state(state.hzd))
    step = jax.jit(step_fn)
    tau, _ = step(theta, state, obs)
    tau_m, _ = step(theta, mirrored, hzd.mirror_observation(obs))
    expected = np.asarray(hzd.mirror_legs(tau))
    if mirror:
        np.testing.assert_allclose(np.asarray(tau_m), expected, atol=1e-3)
    else:
        assert np.max(np.abs(np.asarray(tau_m) - expected)) > 1.0  # N·m


def test_latch_takes_fresh_params_only_at_a_pending_tick():
    """The one latch: fresh parameters are held at the first tick after init or a switch."""
    from hzd_mjx import walking_controller as wc

    nominal = hzd.nominal_params()
    fresh = nominal.replace(kfp=jnp.array([0.1, 0.2]))
    later = nominal.replace(kfp=jnp.array([0.5, 0.5]))
    latch = wc.latch_init(nominal)
    assert bool(latch.pending)
    not_a_tick = wc.latch_take(latch, fresh, at_tick=False)
    np.testing.assert_array_equal(np.asarray(not_a_tick.params.kfp), np.asarray(nominal.kfp))
    assert bool(not_a_tick.pending)
    latch = wc.latch_take(latch, fresh)
    np.testing.assert_array_equal(np.asarray(latch.params.kfp), np.float32([0.1, 0.2]))
    assert not bool(latch.pending)
    latch = wc.latch_take(wc.latch_rearm(latch, jnp.asarray(False)), later)
    np.testing.assert_array_equal(
        np.asarray(latch.params.kfp), np.float32([0.1, 0.2])
    )  # no switch: held
    latch = wc.latch_take(wc.latch_rearm(latch, jnp.asarray(True)), later)
    np.testing.assert_array_equal(np.asarray(latch.params.kfp), np.float32([0.5, 0.5]))


@pytest.mark.timeout(180)
def test_command_shaping_off_is_bit_for_bit_and_on_slews_per_tick():
    """The shipped policy's controller (its config.json predates the key) gives the same
    torques with shaping absent and at 0; at 1 m/s² the command it reads moves 0.02 m/s per
    20 ms tick on each axis toward a step of the command, held between ticks."""
    from pathlib import Path

    from hzd_mjx import walking_controller as wc
    from hzd_mjx.evaluation import load_inputs

    shipped = load_inputs(Path(__file__).parents[1] / "experiments/paper_h200_tracking_23min")
    policy = shipped.policy
    assert tuple(policy.env.config.command.max_accel_mps2) == (0.0, 0.0)
    assert policy.env.command_step is None
    kwargs = dict(
        dt_s=0.002,
        tick_substeps=10,
        controller_config=policy.env.config.controller,
        output_scaling=policy.env.output_scaling,
        unravel=policy.spec.unravel,
    )
    obs = lateral_obs(jnp.zeros(2))
    switch, n = 15, 60  # the command steps to (1, -0.3) mid-tick, at substep 15
    runs = {}
    for name, rates in (("absent", None), ("zero", (0.0, 0.0)), ("shaped", (1.0, 1.0))):
        init_fn, step_fn = make_walking_controller(**kwargs, max_accel_mps2=rates)
        step = jax.jit(step_fn)
        state, taus, cmds = init_fn(obs), [], []
        for i in range(n):
            cmd = jnp.array([1.0, -0.3]) if i >= switch else obs.command
            tau, state = step(policy.params, state, obs.replace(command=cmd))
            taus.append(np.asarray(tau))
            cmds.append(np.asarray(state.command))
        runs[name] = np.stack(taus), np.stack(cmds)
    np.testing.assert_array_equal(runs["absent"][0], runs["zero"][0])
    np.testing.assert_array_equal(runs["absent"][1], runs["zero"][1])
    taus, cmds = runs["shaped"]
    np.testing.assert_array_equal(taus[:switch], runs["zero"][0][:switch])
    assert not np.allclose(taus[switch:], runs["zero"][0][switch:])
    ticks_since = np.arange(switch, n) // 10 - 1  # ticks begun since the switch
    np.testing.assert_allclose(cmds[switch:, 0], 0.02 * ticks_since, atol=1e-6)
    np.testing.assert_allclose(cmds[switch:, 1], -0.02 * ticks_since, atol=1e-6)
    # an axis within reach lands exactly on its target; a 0 rate is no limit on that axis
    got = wc.shape_command(jnp.array([0.99, 0.0]), jnp.array([1.0, -0.3]), np.float32([0.02, 0]))
    np.testing.assert_array_equal(np.asarray(got), np.float32([1.0, -0.3]))
    assert wc.command_step_limit((0.0, 0.0), 0.02) is None
    np.testing.assert_allclose(wc.command_step_limit((0.5, 2.0), 0.02), [0.01, 0.04])
