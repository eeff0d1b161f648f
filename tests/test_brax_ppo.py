"""Brax's own PPO trains `CassieWalk` unchanged (a plain Brax `Env` on `env.sys`): one tiny
iteration on CPU. (Brax's domain-randomisation wrapper with
`cassie.randomize.brax_randomization_fn` is tested in test_env.py; through PPO it passes
too, at the cost of a second three-minute compile.)"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hzd_mjx.cassie import env as env_lib


def _device_put_replicated(x, devices):
    """The drop-in replacement of the JAX pmap migration guide: a leading axis over
    ``devices``, sharded one slice per device."""
    mesh = jax.sharding.Mesh(np.array(devices), ("devices",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("devices"))
    return jax.tree.map(lambda a: jax.device_put(jnp.stack([a] * len(devices)), sharding), x)


@pytest.fixture
def brax_on_this_jax(monkeypatch):
    """brax 0.14.2 still calls jax.device_put_replicated, which jax 0.10 removed."""
    try:
        jax.device_put_replicated  # noqa: B018
    except AttributeError:
        monkeypatch.setattr(jax, "device_put_replicated", _device_put_replicated, raising=False)


@pytest.fixture(scope="module")
def ppo_env():
    # Brax's PPO samples tanh-squashed actions in [-1, 1].
    return env_lib.make_env({"action_range": "symmetric"})


@pytest.mark.timeout(900)
def test_brax_ppo_trains_cassie_walk_for_one_iteration(ppo_env, brax_on_this_jax):
    from brax.training.agents.ppo import train as ppo

    progress = []
    make_policy, params, _ = ppo.train(
        environment=ppo_env,
        num_timesteps=20,  # one training step: batch 2 x unroll 5 x 2 minibatches
        num_envs=4,
        episode_length=10,
        unroll_length=5,
        batch_size=2,
        num_minibatches=2,
        num_updates_per_batch=1,
        num_evals=1,
        run_evals=False,
        seed=0,
        progress_fn=lambda step, metrics: progress.append((step, metrics)),
    )
    assert [step for step, _ in progress] == [20]
    normalizer, policy, value = params
    leaves = jax.tree.leaves((policy, value))
    assert leaves and all(np.all(np.isfinite(np.asarray(x))) for x in leaves)
    # The policy maps the 12 observations to a mean and a scale per action (2 x 45).
    kernels = [x for x in jax.tree.leaves(policy) if np.ndim(x) == 2]
    assert kernels[0].shape[0] == ppo_env.observation_size == 12
    assert kernels[-1].shape[1] == 2 * ppo_env.action_size == 90
    assert [x for x in jax.tree.leaves(value) if np.ndim(x) == 2][-1].shape[1] == 1
    # The trained policy acts on a fresh state of the env.
    state = jax.jit(ppo_env.reset)(jax.random.PRNGKey(0))
    action, _ = make_policy(params, deterministic=True)(state.obs, jax.random.PRNGKey(1))
    assert action.shape == (45,) and np.all(np.abs(np.asarray(action)) <= 1.0)
