"""Tests for hzd_mjx.es.strategy (CPU, small)."""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from hzd_mjx.es import ESConfig, ESState, OpenES, Strategy, noise_for_pairs
from hzd_mjx.es.estimate import centered_ranks, shape_fitness

DIM = 200


def _sphere_run(es: OpenES, center: jax.Array, key: jax.Array, generations: int):
    """Runs `generations` ES steps on f(x) = -||x - c||^2 under one jitted lax.scan."""

    def step(state, k):
        pop, noise = es.ask(k, state)
        fitness = -jnp.sum((pop - center) ** 2, axis=1)
        state, metrics = es.tell(state, noise, fitness)
        return state, (jnp.mean((state.mean - center) ** 2), metrics["num_nonfinite"])

    @jax.jit
    def run(state, key):
        return jax.lax.scan(step, state, jax.random.split(key, generations))

    state0 = es.init(jax.random.PRNGKey(0), jnp.zeros(DIM, jnp.float32))
    return run(state0, key)


@pytest.mark.timeout(120)
def test_openes_solves_shifted_sphere():
    center = jax.random.normal(jax.random.PRNGKey(123), (DIM,))
    initial_msd = float(jnp.mean(center**2))
    assert initial_msd > 0.5  # the problem is not trivially solved at x0 = 0
    es = OpenES(ESConfig(population_size=64, sigma=0.1, learning_rate=0.05))
    state, (msd, nonfinite) = _sphere_run(es, center, jax.random.PRNGKey(7), generations=400)
    # Measured final MSD ~0.002-0.005 over seeds; tolerance 0.01 leaves >2x margin.
    assert float(msd[-1]) < 0.01, float(msd[-1])
    assert float(msd[-1]) < initial_msd / 50
    assert int(state.generation) == 400
    assert int(jnp.sum(nonfinite)) == 0
    # best member fitness is tracked and close to the optimum value 0 (from below).
    assert -5.0 < float(state.best_fitness) <= 0.0


def test_antithetic_layout_and_shapes():
    es = OpenES(ESConfig(population_size=8, sigma=0.3))
    state = es.init(jax.random.PRNGKey(0), jnp.linspace(-1.0, 1.0, 5))
    pop, noise = jax.jit(es.ask)(jax.random.PRNGKey(1), state)
    assert pop.shape == (8, 5) and noise.shape == (4, 5)
    assert pop.dtype == jnp.float32
    plus, minus = pop[:4] - state.mean, pop[4:] - state.mean
    np.testing.assert_allclose(plus, -minus, rtol=0, atol=1e-6)
    np.testing.assert_allclose(plus, 0.3 * noise, rtol=1e-6, atol=1e-6)
    # different pairs get different noise
    assert not np.allclose(noise[0], noise[1])


def test_nan_fitness_ranks_last_and_is_counted():
    fitness = jnp.array([1.0, jnp.nan, 3.0, -2.0, jnp.inf, 0.5])
    shaped, finite = shape_fitness(fitness, centered_rank=True)
    assert shaped.shape == (6,)
    np.testing.assert_array_equal(finite, [True, False, True, True, False, True])
    # the two non-finite members (NaN, +inf) take the two lowest ranks
    assert set(np.argsort(np.asarray(shaped))[:2].tolist()) == {1, 4}
    np.testing.assert_allclose(float(jnp.min(shaped)), -0.5)
    np.testing.assert_allclose(float(jnp.max(shaped)), 0.5)
    assert int(jnp.argmax(shaped)) == 2

    es = OpenES(ESConfig(population_size=6, sigma=0.1, learning_rate=0.01))
    state = es.init(jax.random.PRNGKey(0), jnp.zeros(3))
    _, noise = es.ask(jax.random.PRNGKey(2), state)
    new_state, m = jax.jit(es.tell)(state, noise, fitness)
    assert int(m["num_nonfinite"]) == 2
    assert bool(jnp.all(jnp.isfinite(new_state.mean)))
    assert bool(jnp.isfinite(m["grad_norm"])) and float(m["grad_norm"]) > 0
    np.testing.assert_allclose(float(m["fitness_max"]), 3.0)
    np.testing.assert_allclose(float(m["fitness_min"]), -2.0)
    np.testing.assert_allclose(float(m["fitness_mean"]), (1.0 + 3.0 - 2.0 + 0.5) / 4)
    np.testing.assert_allclose(float(new_state.best_fitness), 3.0)
    assert int(new_state.generation) == 1


def test_all_nonfinite_fitness_gives_no_update_signal():
    es = OpenES(ESConfig(population_size=4, sigma=0.1, learning_rate=0.01, optimizer="sgd"))
    state = es.init(jax.random.PRNGKey(0), jnp.ones(3))
    _, noise = es.ask(jax.random.PRNGKey(1), state)
    new_state, m = es.tell(state, noise, jnp.full((4,), jnp.nan))
    assert int(m["num_nonfinite"]) == 4
    np.testing.assert_array_equal(new_state.mean, state.mean)
    assert float(new_state.best_fitness) == -np.inf


def test_centered_ranks_range_and_order():
    r = centered_ranks(jnp.array([10.0, -1.0, 3.0, 7.0]))
    np.testing.assert_allclose(r, [0.5, -0.5, -1 / 6, 1 / 6], atol=1e-6)


def test_gradient_sign_and_weight_decay_match_formula():
    """Hand-computed g = -(1/(P sigma)) sum_i shaped_i eps_i + wd * mean, and an SGD step."""
    cfg = ESConfig(
        population_size=4, sigma=0.5, learning_rate=0.1, weight_decay=0.2, optimizer="sgd"
    )
    es = OpenES(cfg)
    mean0 = jnp.array([1.0, -2.0])
    state = es.init(jax.random.PRNGKey(0), mean0)
    pop, noise = es.ask(jax.random.PRNGKey(3), state)
    fitness = jnp.array([4.0, 1.0, 2.0, 3.0])  # ranks 3,0,1,2 -> shaped 0.5,-0.5,-1/6,1/6
    shaped = np.array([0.5, -0.5, -1 / 6, 1 / 6])
    eps = np.concatenate([np.asarray(noise), -np.asarray(noise)])
    g = -(shaped @ eps) / (4 * 0.5) + 0.2 * np.asarray(mean0)
    grad, _ = es.estimate_gradient(state, noise, fitness)
    np.testing.assert_allclose(grad, g, rtol=1e-5, atol=1e-6)
    new_state, m = es.tell(state, noise, fitness)
    np.testing.assert_allclose(new_state.mean, np.asarray(mean0) - 0.1 * g, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(float(m["grad_norm"]), np.linalg.norm(g), rtol=1e-5)


@pytest.mark.parametrize("bad", [63, 1, 0, -4])
def test_odd_or_tiny_population_raises(bad):
    with pytest.raises(ValueError, match="population_size"):
        ESConfig(population_size=bad)


def test_bad_optimizer_raises():
    with pytest.raises(ValueError, match="optimizer"):
        ESConfig(optimizer="rmsprop")


def test_noise_global_indexing_subset_matches_full():
    key = jax.random.PRNGKey(42)
    full = noise_for_pairs(key, jnp.arange(16), DIM)
    subset_idx = jnp.array([3, 9, 15])
    subset = jax.jit(noise_for_pairs, static_argnums=2)(key, subset_idx, DIM)
    np.testing.assert_array_equal(subset, full[subset_idx])
    # "device shards": two halves concatenated reproduce the full block exactly
    halves = jnp.concatenate(
        [noise_for_pairs(key, jnp.arange(0, 8), DIM), noise_for_pairs(key, jnp.arange(8, 16), DIM)]
    )
    np.testing.assert_array_equal(halves, full)
    # ask uses the same global indexing
    es = OpenES(ESConfig(population_size=32))
    _, noise = es.ask(key, es.init(key, jnp.zeros(DIM)))
    np.testing.assert_array_equal(noise, full)
    assert noise.dtype == jnp.float32
    assert abs(float(jnp.std(full)) - 1.0) < 0.05


def test_strategy_protocol_and_state_is_pytree():
    es = OpenES()
    assert isinstance(es, Strategy)
    state = es.init(jax.random.PRNGKey(0), jnp.zeros(4))
    assert isinstance(state, ESState)
    leaves = jax.tree_util.tree_leaves(state)
    assert all(isinstance(x, jax.Array) for x in leaves)
    assert state.generation.dtype == jnp.int32 and state.best_fitness.dtype == jnp.float32
    # jit with the strategy as a static closure, state as a pytree argument
    pop, _ = jax.jit(lambda k, s: es.ask(k, s))(jax.random.PRNGKey(1), state)
    assert pop.shape == (64, 4)


def test_ask_and_tell_over_an_axis_match_the_whole_population():
    """Split over 4 'devices' (a named vmap axis), ask gives each its own pairs and tell's
    psum gives every device the one-device update."""
    es = OpenES(ESConfig(population_size=16, sigma=0.1, learning_rate=0.05, weight_decay=0.01))
    state = es.init(jax.random.PRNGKey(0), jnp.linspace(-1.0, 1.0, DIM))
    center = jax.random.normal(jax.random.PRNGKey(5), (DIM,))
    key = jax.random.PRNGKey(9)
    pop, noise = es.ask(key, state)
    whole, _ = es.tell(state, noise, -jnp.sum((pop - center) ** 2, axis=1))

    def device(_):
        members, own_noise = es.ask(key, state, "pop")  # [2K, D], [K, D]
        fitness = -jnp.sum((members - center) ** 2, axis=1)
        k = own_noise.shape[0]
        gathered = jnp.concatenate(
            [jax.lax.all_gather(fitness[:k], "pop", tiled=True),
             jax.lax.all_gather(fitness[k:], "pop", tiled=True)]
        )  # fmt: skip
        new, _ = es.tell(state, own_noise, gathered, "pop")
        return members, es.own_pairs("pop"), new.mean

    members, pairs, means = jax.vmap(device, axis_name="pop", axis_size=4)(jnp.arange(4))
    np.testing.assert_array_equal(pairs, np.arange(8).reshape(4, 2))
    np.testing.assert_array_equal(members[1], pop[np.array([2, 3, 10, 11])])
    for d in range(4):
        np.testing.assert_array_equal(means[d], means[0])
    np.testing.assert_allclose(means[0], whole.mean, rtol=0, atol=1e-6)
    assert not np.allclose(whole.mean, state.mean)
    with pytest.raises(ValueError, match="8 antithetic pairs do not split over 3"):
        jax.vmap(lambda _: es.ask(key, state, "pop"), axis_name="pop", axis_size=3)(jnp.arange(3))


def test_step_size_decays_linearly_after_its_start_and_stays():
    """SGD steps of one gradient: the step size is 0.1 for updates 1 and 2, falls to 0.02
    at update 6 and stays; without `learning_rate_final` the optimizer state is the
    constant one (no schedule count), so older checkpoints keep their layout."""
    cfg = ESConfig(
        population_size=4,
        learning_rate=0.1,
        optimizer="sgd",
        learning_rate_final=0.02,
        learning_rate_decay_from=2,
        learning_rate_decay_generations=4,
    )
    es = OpenES(cfg)
    state = es.init(jax.random.PRNGKey(0), jnp.zeros(3, jnp.float32))
    grad = jnp.ones(3, jnp.float32)
    finite = jnp.ones(4, bool)
    steps = []
    for _ in range(8):
        new, _ = es.apply_gradient(state, grad, jnp.zeros(4), finite)
        steps.append(float(state.mean[0] - new.mean[0]))
        state = new
    np.testing.assert_allclose(steps, [0.1, 0.1, 0.08, 0.06, 0.04, 0.02, 0.02, 0.02], atol=1e-6)
    constant = OpenES(ESConfig(population_size=4, learning_rate=0.1, optimizer="sgd"))
    tree = jax.tree.structure(constant.init(jax.random.PRNGKey(0), jnp.zeros(3)).opt_state)
    assert tree == jax.tree.structure(optax.sgd(0.1).init(jnp.zeros(3)))  # a plain float step
    assert jax.tree.structure(state.opt_state) != tree  # the decay counts its updates


@pytest.mark.parametrize(
    "fields, match",
    [
        ({"learning_rate_final": 0.2}, "learning_rate_final"),
        ({"learning_rate_final": 0.0}, "learning_rate_final"),
        ({"learning_rate_final": 0.005, "learning_rate_decay_generations": 0}, "generations"),
        ({"learning_rate_final": 0.005, "learning_rate_decay_from": -1}, "decay_from"),
    ],
)
def test_bad_step_size_decay_raises(fields, match):
    with pytest.raises(ValueError, match=match):
        ESConfig(learning_rate=0.01, **fields)
