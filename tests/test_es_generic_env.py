"""Our ES trains a Brax env that is not Cassie (inverted pendulum, CPU, tiny)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.flatten_util import ravel_pytree

from hzd_mjx.es import train as es_train
from hzd_mjx.es.rollout import make_rollout_fn, with_sys

EPISODE_TICKS = 30


class _MLP(nn.Module):
    num_actions: int

    @nn.compact
    def __call__(self, obs):
        x = nn.tanh(nn.Dense(8)(obs))
        return nn.tanh(nn.Dense(self.num_actions)(x))


@dataclasses.dataclass(frozen=True)
class MLPSpec:
    """A policy spec for any env: obs [O] -> tanh MLP -> action [A]."""

    network: _MLP
    unravel: Callable
    num_params: int

    def apply(self, flat_params, obs):
        return self.network.apply(self.unravel(flat_params), obs)


def make_mlp_spec(env, key):
    network = _MLP(env.action_size)
    variables = network.init(key, jnp.zeros(env.observation_size))
    flat, unravel = ravel_pytree(variables)
    return MLPSpec(network, unravel, int(flat.shape[0])), flat


def heavy_gravity(sys, key):
    """A randomisation: gravity x U(5, 10) (the pendulum falls sooner)."""
    return sys.replace(gravity=sys.gravity * jax.random.uniform(key, minval=5.0, maxval=10.0))


@pytest.fixture(scope="module")
def env():
    from brax import envs

    return envs.get_environment("inverted_pendulum", backend="generalized")


def _cfg(**kw):
    cfg = es_train.default_config()
    cfg.population_size = 8
    cfg.num_generations = 2
    cfg.episode_length_ticks = EPISODE_TICKS
    cfg.sigma = 0.5
    cfg.learning_rate = 0.05
    cfg.eval_every = 0
    for k, v in kw.items():
        cfg[k] = v
    return cfg


@pytest.mark.timeout(600)
def test_es_trains_inverted_pendulum(env):
    cfg = _cfg()
    make_policy, params, history = es_train.train(env, cfg, make_policy_spec=make_mlp_spec)
    _, theta0 = make_mlp_spec(env, jax.random.split(jax.random.PRNGKey(0), 3)[0])
    assert params.shape == theta0.shape
    assert not np.allclose(np.asarray(params), np.asarray(theta0))
    assert [h["generation"] for h in history] == [1, 2]
    for h in history:
        # Reward 1 per tick alive: the done-masked return is the episode length.
        assert h["es/fitness_mean"] == pytest.approx(h["training/episode_length_ticks"])
        assert 0 < h["training/episode_length_ticks"] <= EPISODE_TICKS
        assert 0.0 <= h["training/fall_rate"] <= 1.0
        assert h["es/num_nonfinite"] == 0
        # The env has no Cassie metrics, so the trainer reports none.
        assert not any(k.startswith("reward/") for k in h)
        assert "training/num_walking_steps" not in h
    assert history[0]["es/fitness_min"] < history[0]["es/fitness_max"]
    action = make_policy(params)(jnp.zeros(env.observation_size))
    assert action.shape == (env.action_size,)


@pytest.mark.timeout(600)
def test_randomization_fn_changes_the_episode_model(env):
    spec, flat = make_mlp_spec(env, jax.random.PRNGKey(0))
    zero = jnp.zeros_like(flat)  # action 0: the pendulum falls under gravity alone
    key = jax.random.PRNGKey(3)
    lengths = {}
    for name, fn in (("nominal", None), ("heavy", heavy_gravity)):
        rollout = jax.jit(make_rollout_fn(env, spec.apply, 60, randomization_fn=fn))
        out = rollout(zero, key)
        lengths[name] = float(out.length)
        assert float(out.episode_return) == lengths[name]
    assert lengths["heavy"] < lengths["nominal"]
    assert env.sys.gravity[2] == pytest.approx(-9.81)  # the shared env is left untouched


def test_with_sys_swaps_the_model_through_wrappers_and_copies(env):
    from brax.envs.wrappers.training import EpisodeWrapper

    heavy = env.sys.replace(gravity=env.sys.gravity * 2.0)
    wrapped = EpisodeWrapper(env, 10, 1)
    swapped = with_sys(wrapped, heavy)
    assert swapped.env.sys is heavy and swapped.unwrapped.sys is heavy
    assert wrapped.env.sys is env.sys and swapped is not wrapped  # the original untouched
    assert with_sys(env, heavy).sys is heavy and env.sys is not heavy
