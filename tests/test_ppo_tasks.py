"""The PPO methods' tasks on CPU: `ppo_hzd`'s semi-MDP walks at action 0 and its returns are
the per-tick discounted sums; the cheap fresh reset is a full reset; the privileged critic's
foot velocities are C MuJoCo's; both methods see the ES preset's observation delay, noise and
termination under every preset.

The per-tick CassieWalk functions are the session's compiled ones (tests/conftest.py); the
semi-MDP step (a while loop over that step) compiles once here.
"""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from hzd_mjx.cassie import constants as c
from hzd_mjx.cassie import physics
from hzd_mjx.ppo import methods, privileged, semi_mdp
from hzd_mjx.ppo import train as ppo_train
from hzd_mjx.runs import config as run_config
from hzd_mjx.runs.presets import PRESETS

TICKS = 150  # 3 s
GAMMA = 0.99


@pytest.fixture(scope="module")
def walks(env, jit_env):
    """The nominal gait (action 0.5: the unit action range of the session env) for TICKS
    ticks, per tick and as the semi-MDP, from one reset."""
    reset, step = jit_env
    nominal = jnp.full(env.action_size, 0.5, jnp.float32)
    start = reset(jax.random.PRNGKey(0))  # command (0.37, -0.25), switched at 2.5 s
    ticks, state = [], start
    for _ in range(TICKS):
        state = step(state, nominal)
        ticks.append(state)
    semi = semi_mdp.SemiMDPWrapper(env, GAMMA, episode_ticks=TICKS)
    semi_step = jax.jit(semi.step)
    decisions, state = [], semi.with_semi_info(start)
    while int(state.info["episode_ticks"]) < TICKS:
        state = semi_step(state, nominal)
        decisions.append(state)
    return start, ticks, decisions


@pytest.mark.timeout(900)
def test_semi_mdp_walks_one_step_per_decision_with_the_per_tick_return(walks):
    _, ticks, decisions = walks
    assert all(float(s.done) == 0.0 for s in ticks)  # the nominal gait walks 3 s
    k = np.array([int(s.info["ticks"]) for s in decisions])
    assert k.sum() == TICKS  # the last decision stops at the episode's tick limit
    # Every decision but the cut last one is one walking step: it ends where the latch is
    # armed again (the per-tick run's stance switches), about 0.35 s / 0.02 s ticks.
    ends = np.cumsum(k)
    armed = [t + 1 for t, s in enumerate(ticks) if bool(s.info["latch"].pending)]
    np.testing.assert_array_equal(ends[:-1], [t for t in armed if t < TICKS])
    assert np.all((k[:-1] >= 9) & (k[:-1] <= 19)) and len(k) >= 8
    steps = [int(s.info["ctrl_state"].num_steps) for s in decisions[:-1]]
    assert steps == list(range(1, len(k)))
    # The semi-MDP return with the discount γ^k it reports is the per-tick return.
    r = np.array([float(s.reward) for s in ticks])
    per_tick = np.sum(GAMMA ** np.arange(TICKS) * r)
    big_r = np.array([float(s.reward) for s in decisions])
    discount = np.array([float(s.info["discount"]) for s in decisions])
    np.testing.assert_allclose(discount, GAMMA**k, rtol=1e-6)
    before = np.concatenate([[1.0], np.cumprod(discount)[:-1]])  # γ^(ticks before n)
    assert np.sum(before * big_r) == pytest.approx(per_tick, rel=1e-4)
    assert big_r[0] == pytest.approx(np.sum(GAMMA ** np.arange(k[0]) * r[: k[0]]), rel=1e-5)
    # ... and its undiscounted per-tick sums (the episode return Brax logs) add up to Σ_t r_t.
    sums = np.array([float(s.metrics["tick_reward_sum"]) for s in decisions])
    assert sums.sum() == pytest.approx(r.sum(), rel=1e-4)
    # The decision's end state is the per-tick run's state at that tick.
    for n in (0, len(k) // 2):
        np.testing.assert_allclose(
            np.asarray(decisions[n].pipeline_state.qpos),
            np.asarray(ticks[ends[n] - 1].pipeline_state.qpos),
            atol=1e-4,
        )


@pytest.mark.timeout(600)
def test_reset_from_home_is_a_full_reset(env, jit_env, walks):
    start, _, _ = walks
    reset, _ = jit_env
    key = jax.random.PRNGKey(9)
    full = reset(key)
    cheap = jax.jit(env.reset_from_home)(start.pipeline_state, key)
    for a, b in zip(jax.tree.leaves(full), jax.tree.leaves(cheap), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.timeout(600)
def test_privileged_features_are_the_true_state(env, mj_model, walks):
    _, ticks, _ = walks
    # Mid-walk, one foot swinging; forward kinematics of this very state (a stepped state's
    # body velocities are those of its last substep's start, 2 ms earlier).
    data = jax.jit(physics.forward)(env.sys, ticks[100].pipeline_state)
    x = np.asarray(jax.jit(lambda d: privileged.privileged_features(env, d, jnp.ones(2)))(data))
    assert x.shape == (privileged.PRIVILEGED_SIZE,) and np.all(np.isfinite(x))
    parts, start = {}, 0
    for name, size in privileged.PRIVILEGED_LAYOUT:
        parts[name] = x[start : start + size]
        start += size
    assert parts["pelvis_height"][0] == pytest.approx(float(data.qpos[2]), abs=1e-6)
    np.testing.assert_allclose(parts["joint_vel"], np.asarray(data.qvel[6:]), atol=1e-6)
    np.testing.assert_allclose(parts["command"], [1.0, 1.0])
    # The foot-point velocities against C MuJoCo's at the same state.
    d = mujoco.MjData(mj_model)
    d.qpos[:], d.qvel[:] = np.asarray(data.qpos), np.asarray(data.qvel)
    mujoco.mj_forward(mj_model, d)
    expected = []
    for site in env.foot_site_ids:
        res = np.zeros(6)
        mujoco.mj_objectVelocity(mj_model, d, mujoco.mjtObj.mjOBJ_SITE, int(site), res, 0)
        expected.append(res[3:])
    np.testing.assert_allclose(parts["feet_velocity"].reshape(2, 3), expected, atol=2e-3)
    assert np.max(np.abs(expected)) > 0.3  # a foot moves: the comparison has content
    assert set(parts["sole_contacts"]) <= {0.0, 1.0} and parts["sole_contacts"].sum() >= 1
    assert (
        parts["actuator_torque"].shape == (c.NU,) and np.max(np.abs(parts["actuator_torque"])) <= 1
    )


@pytest.mark.timeout(120)
@pytest.mark.parametrize("preset", ["", *sorted(PRESETS)])
def test_both_methods_see_the_es_task_delay_noise_and_termination(preset):
    es = run_config.default_config()
    if preset:
        run_config.override(es, {k: v for k, v in PRESETS[preset].items() if k.startswith("env.")})
    for method in methods.METHODS:
        cfg = ppo_train.build_config(method, preset)
        task = cfg.env if method == "ppo_hzd" else methods.joystick_config(cfg.env)
        for section in ("observation", "termination", "command", "push", "randomize"):
            assert task[section].to_dict() == es.env[section].to_dict(), (method, section)
        if method == "ppo_mlp":  # the ES velocity kernel's width carries over
            assert task.reward.step_velocity_sigma_mps == es.env.reward.velocity_sigma_mps
        length = PRESETS.get(preset, {}).get("train.episode_length_ticks", 200)
        assert cfg.ppo.episode_length == length
    robust = methods.joystick_config(ppo_train.build_config("ppo_mlp", "robust").env)
    # the cases that once differed: per-source delay and the command shaping
    assert tuple(robust.observation.pelvis_delay_range_s) == (0.0, 0.015)
    assert tuple(robust.observation.joint_delay_range_s) == (0.0, 0.002)
    assert tuple(robust.command.max_accel_mps2) == (1.0, 1.0)
