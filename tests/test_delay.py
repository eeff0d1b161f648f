"""The observation delay line: pure, jittable, clipped to its buffer."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hzd_mjx.cassie.delay import delay_init, delay_push, delay_read

pytestmark = pytest.mark.timeout(60)


def _pushed(values, max_steps):
    line = delay_init(jnp.float32(values[0]), max_steps)
    for v in values[1:]:
        line = delay_push(line, jnp.float32(v))
    return line


def test_read_returns_the_value_pushed_steps_ago():
    line = _pushed([0.0, 1.0, 2.0, 3.0, 4.0, 5.0], max_steps=3)
    assert [float(delay_read(line, k)) for k in range(4)] == [5.0, 4.0, 3.0, 2.0]


def test_before_enough_pushes_the_initial_value_is_read():
    line = _pushed([7.0, 8.0], max_steps=4)
    assert float(delay_read(line, 1)) == 7.0
    assert float(delay_read(line, 4)) == 7.0


def test_steps_are_clipped_to_the_buffer():
    line = _pushed([0.0, 1.0, 2.0, 3.0, 4.0, 5.0], max_steps=2)
    assert float(delay_read(line, 10)) == 3.0
    assert float(delay_read(line, -3)) == 5.0


def test_zero_max_steps_is_the_identity():
    line = _pushed([1.0, 2.0, 3.0], max_steps=0)
    assert float(delay_read(line, 0)) == 3.0
    assert float(delay_read(line, 5)) == 3.0


def test_pytree_traced_steps_under_jit_and_vmap():
    x0 = {"a": jnp.zeros(3), "b": jnp.zeros((), jnp.int32)}

    @jax.jit
    def run(steps):
        line = delay_init(x0, 5)
        line = jax.lax.fori_loop(
            1, 9, lambda i, ln: delay_push(ln, {"a": jnp.full(3, i * 1.0), "b": i}), line
        )
        return delay_read(line, steps)

    out = jax.vmap(run)(jnp.array([0, 2, 5, 9]))
    np.testing.assert_array_equal(out["b"], [8, 6, 3, 3])
    np.testing.assert_array_equal(out["a"][:, 0], [8.0, 6.0, 3.0, 3.0])
    assert out["a"].shape == (4, 3)


def test_negative_max_steps_is_refused():
    with pytest.raises(ValueError):
        delay_init(jnp.zeros(2), -1)
