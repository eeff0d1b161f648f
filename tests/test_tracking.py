"""The steady-state tracking error shared by training and evaluation (pure, CPU)."""

import jax.numpy as jnp
import numpy as np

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
