"""Tests for hzd_mjx.hzd.bezier (pure JAX, no MuJoCo)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hzd_mjx.hzd.bezier import (
    bernstein_basis,
    bezier,
    bezier_and_derivative,
    bezier_derivative,
)

DEGREES = [1, 2, 3, 4, 5, 6]


def _np_bezier(alpha, s):
    """NumPy float64 reference: alpha [..., M+1], s scalar -> [...]."""
    m = alpha.shape[-1] - 1
    basis = np.array([math.comb(m, k) * s**k * (1 - s) ** (m - k) for k in range(m + 1)])
    return np.sum(alpha * basis, axis=-1)


@pytest.mark.parametrize("degree", DEGREES)
def test_endpoints(degree):
    rng = np.random.default_rng(degree)
    alpha = jnp.asarray(rng.normal(size=(10, degree + 1)), jnp.float32)
    np.testing.assert_allclose(bezier(alpha, 0.0), alpha[:, 0], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(bezier(alpha, 1.0), alpha[:, -1], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(
        bezier_derivative(alpha, 0.0), degree * (alpha[:, 1] - alpha[:, 0]), rtol=1e-5, atol=1e-5
    )
    np.testing.assert_allclose(
        bezier_derivative(alpha, 1.0), degree * (alpha[:, -1] - alpha[:, -2]), rtol=1e-5, atol=1e-5
    )


@pytest.mark.parametrize("degree", DEGREES)
def test_matches_numpy_reference_and_finite_differences(degree):
    rng = np.random.default_rng(100 + degree)
    alpha = rng.normal(size=(10, degree + 1))
    ss = rng.uniform(0.01, 0.99, size=7)
    eps = 1e-6
    with jax.enable_x64(True):
        a64 = jnp.asarray(alpha, jnp.float64)
        for s in ss:
            val = np.asarray(bezier(a64, jnp.float64(s)))
            der = np.asarray(bezier_derivative(a64, jnp.float64(s)))
            np.testing.assert_allclose(val, _np_bezier(alpha, s), rtol=1e-12, atol=1e-12)
            fd = (_np_bezier(alpha, s + eps) - _np_bezier(alpha, s - eps)) / (2 * eps)
            np.testing.assert_allclose(der, fd, rtol=1e-7, atol=1e-7)
            # Autodiff wrt s agrees with the closed form.
            ad = jax.jacfwd(lambda s_: bezier(a64, s_))(jnp.float64(s))
            np.testing.assert_allclose(np.asarray(ad), der, rtol=1e-12, atol=1e-12)


def test_float32_stays_float32():
    alpha = jnp.ones((10, 4), jnp.float32)
    assert bezier(alpha, 0.3).dtype == jnp.float32
    assert bezier_derivative(alpha, jnp.float32(0.3)).dtype == jnp.float32
    assert bezier(alpha, 0).dtype == jnp.float32  # integer phase is promoted


@pytest.mark.parametrize("degree", [1, 3, 6])
def test_constant_alpha(degree):
    alpha = jnp.full((5, degree + 1), 0.7, jnp.float32)
    s = jnp.linspace(0.0, 1.0, 11)[:, None]  # [11, 1] broadcast against [5]
    val, der = bezier_and_derivative(alpha, s)
    assert val.shape == (11, 5) and der.shape == (11, 5)
    np.testing.assert_allclose(val, 0.7, rtol=1e-6)
    np.testing.assert_allclose(der, 0.0, atol=1e-6)


def test_partition_of_unity_and_clipping():
    s = jnp.linspace(-0.5, 1.5, 21)
    np.testing.assert_allclose(bernstein_basis(jnp.clip(s, 0, 1), 5).sum(-1), 1.0, rtol=1e-6)
    alpha = jnp.array([[0.0, 1.0, 3.0, -2.0]])
    np.testing.assert_allclose(bezier(alpha, -0.3), bezier(alpha, 0.0))
    np.testing.assert_allclose(bezier(alpha, 1.7), bezier(alpha, 1.0))


def test_jit_vmap_grad():
    key = jax.random.PRNGKey(0)
    k1, k2 = jax.random.split(key)
    alphas = jax.random.normal(k1, (8, 10, 4))
    s = jax.random.uniform(k2, (8,))
    f = jax.jit(jax.vmap(bezier_and_derivative))
    val, der = f(alphas, s)
    assert val.shape == (8, 10) and der.shape == (8, 10)
    ref = jnp.stack([bezier(alphas[i], s[i]) for i in range(8)])
    np.testing.assert_allclose(val, ref, rtol=1e-5, atol=1e-5)

    def loss(a):
        v, d = jax.vmap(bezier_and_derivative)(a, s)
        return jnp.sum(v**2) + jnp.sum(d**2)

    g = jax.jit(jax.grad(loss))(alphas)
    assert g.shape == alphas.shape
    assert bool(jnp.all(jnp.isfinite(g)))
    assert float(jnp.abs(g).sum()) > 0.0
    # Gradients at the phase endpoints are finite as well (no 0**0 pow issue).
    g_s = jax.grad(lambda s_: bezier(alphas[0], s_).sum())
    assert bool(jnp.isfinite(g_s(0.0))) and bool(jnp.isfinite(g_s(1.0)))
    np.testing.assert_allclose(g_s(0.0), bezier_derivative(alphas[0], 0.0).sum(), rtol=1e-5)


def test_degree_zero_rejected():
    with pytest.raises(ValueError):
        bezier(jnp.ones((3, 1)), 0.5)
