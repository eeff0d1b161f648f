"""Toy envs for tests of the ES machinery that does not depend on Cassie: a compile of
the toy generation takes about a second on CPU, one of the Cassie generation about a minute."""


def point_mass_env_and_spec():
    """A point mass on a line (obs: position, velocity; action: acceleration clipped to
    [-1, 1]; reward 1 - x² a tick, never done) and a tanh MLP policy spec for it."""
    import flax.linen as nn
    import jax
    import jax.numpy as jnp
    from brax.envs.base import Env, State
    from jax.flatten_util import ravel_pytree

    class PointMass(Env):
        dt = 0.05

        def reset(self, rng):
            q = jax.random.uniform(rng, (2,), minval=-1.0, maxval=1.0)
            zero = jnp.zeros(())
            return State(q, q, zero, zero, {"position_sq": q[0] ** 2}, {})

        def step(self, state, action):
            x, v = state.pipeline_state
            v = v + self.dt * jnp.clip(action[0], -1.0, 1.0)
            x = x + self.dt * v
            q = jnp.stack([x, v])
            return state.replace(
                pipeline_state=q, obs=q, reward=1.0 - x**2, metrics={"position_sq": x**2}
            )

        @property
        def observation_size(self):
            return 2

        @property
        def action_size(self):
            return 1

        @property
        def backend(self):
            return "toy"

    class MLP(nn.Module):
        @nn.compact
        def __call__(self, obs):
            return nn.tanh(nn.Dense(1)(nn.tanh(nn.Dense(8)(obs))))

    class Spec:
        def __init__(self, unravel):
            self.unravel = unravel

        def apply(self, flat, obs):
            return MLP().apply(self.unravel(flat), obs)

    def make_spec(env, key):
        flat, unravel = ravel_pytree(MLP().init(key, jnp.zeros(env.observation_size)))
        return Spec(unravel), flat

    return PointMass(), make_spec
