"""The steady-state tracking error shared by training and evaluation (pure, CPU)."""

import jax.numpy as jnp
import numpy as np
import pytest

from hzd_mjx.cassie.tracking import steady_state_tracking_error


def test_steady_state_error_is_the_mean_over_counted_steps_or_inf():
    err_sum = jnp.array([[0.3, 0.6], [0.2, 0.1], [0.5, 0.5]])  # m/s summed over the steps
    steps = jnp.array([3.0, 0.0, 2.0])
    fell = jnp.array([False, False, True])
    err = np.asarray(steady_state_tracking_error(err_sum, steps, fell))
    np.testing.assert_allclose(err[0], [0.1, 0.2], rtol=1e-6)
    assert np.all(np.isinf(err[1]))  # no walking step ended in the window
    assert np.all(np.isinf(err[2]))  # fell
    one = steady_state_tracking_error(jnp.array([0.4, 0.2]), jnp.array(2.0), jnp.array(False))
    np.testing.assert_allclose(np.asarray(one), [0.2, 0.1], rtol=1e-6)
    # numpy inputs (evaluation's host arrays) work too
    host = steady_state_tracking_error(np.array([[0.4, 0.2]]), np.array([4.0]), np.array([False]))
    np.testing.assert_allclose(np.asarray(host), [[0.1, 0.05]], rtol=1e-6)


@pytest.mark.timeout(120)
def test_tracking_evaluation_runs_on_the_undisturbed_task(monkeypatch):
    """A run trained with pushes, switches and observation delay is judged without them, so
    its eval/meets_tracking compares with an undisturbed run's; an undisturbed env is used
    as it is."""
    import jax

    from hzd_mjx.cassie import env as env_lib
    from hzd_mjx.cassie import tracking
    from hzd_mjx.es import train as es_train
    from hzd_mjx.policy import make_policy_spec

    seen = []
    monkeypatch.setattr(tracking, "make_rollout_fn", lambda env, *a, **k: seen.append(env))
    plain = env_lib.make_env()
    spec, _ = make_policy_spec(plain, jax.random.PRNGKey(0))
    cfg = es_train.default_config()
    tracking.make_tracking_eval_fn(plain, spec, cfg)
    disturbed = env_lib.make_env(
        {
            "push.probability": 1.0,
            "command.switch_rate_hz": 0.5,
            "observation.delay_range_s": (0.0, 0.01),
        }
    )
    tracking.make_tracking_eval_fn(disturbed, spec, cfg)
    assert seen[0] is plain
    calm = seen[1].config
    assert seen[1] is not disturbed and disturbed.config.push.probability == 1.0
    assert calm.push.probability == 0.0 and calm.command.switch_rate_hz == 0.0
    assert tuple(calm.observation.delay_range_s) == (0.0, 0.0)
