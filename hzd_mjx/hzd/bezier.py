"""Bernstein-form Bézier polynomials for HZD virtual-constraint trajectories.

A degree-``M`` Bézier polynomial with coefficients ``alpha_0 .. alpha_M`` is

    B(s) = sum_k alpha_k * C(M, k) * s**k * (1 - s)**(M - k),      s in [0, 1],

with derivative

    dB/ds(s) = M * sum_k (alpha_{k+1} - alpha_k) * C(M-1, k) * s**k * (1 - s)**(M-1-k).

Useful properties: ``B(0) = alpha_0``, ``B(1) = alpha_M``, ``dB/ds(0) = M (alpha_1 - alpha_0)``,
``dB/ds(1) = M (alpha_M - alpha_{M-1})`` and ``B`` stays inside the convex hull of the
coefficients. The degree is static (``alpha.shape[-1] - 1``); binomial coefficients and the
power loop are built in Python, so every function is jittable, vmappable and differentiable with
respect to both ``alpha`` and ``s`` (the phase is clipped to ``[0, 1]``, so the gradient with
respect to ``s`` is zero outside that interval).

Units: ``alpha`` carries the units of the trajectory (rad for joint angles); ``s`` is a
dimensionless phase; the derivative is per unit phase (multiply by ``ds/dt`` for a rate).
"""

import math

import jax.numpy as jnp

__all__ = ["bernstein_basis", "bezier", "bezier_derivative", "bezier_and_derivative"]


def _prepare(alpha, s):
    """Casts ``alpha`` and ``s`` to a common floating dtype and clips ``s`` to ``[0, 1]``."""
    alpha = jnp.asarray(alpha)
    s = jnp.asarray(s)
    dtype = jnp.result_type(alpha, s, float)
    alpha = alpha.astype(dtype)
    s = s.astype(dtype)
    # Clip with `where` (not jnp.clip) so d/ds passes through unhalved at s = 0 and s = 1.
    s = jnp.where(s < 0.0, jnp.zeros_like(s), jnp.where(s > 1.0, jnp.ones_like(s), s))
    if alpha.ndim < 1 or alpha.shape[-1] < 2:
        raise ValueError(
            f"alpha must have shape [..., M+1] with degree M >= 1, got shape {alpha.shape}"
        )
    return alpha, s


def bernstein_basis(s, degree):
    """Bernstein basis polynomials of a static degree.

    Args:
      s: phase, any shape ``[...]`` (not clipped here; callers clip).
      degree: static Python int ``M >= 0``.

    Returns:
      ``[..., M+1]``: ``b_k(s) = C(M, k) s**k (1 - s)**(M - k)`` for ``k = 0..M``, in the dtype
      of ``s`` (floating).
    """
    degree = int(degree)
    if degree < 0:
        raise ValueError(f"degree must be >= 0, got {degree}")
    s = jnp.asarray(s)
    if not jnp.issubdtype(s.dtype, jnp.floating):
        s = s.astype(jnp.result_type(float))
    t = 1.0 - s
    # Powers by repeated multiplication: exact at s in {0, 1} and NaN-free gradients
    # (unlike s**0 through pow, whose derivative 0 * s**-1 is NaN at s = 0).
    s_pows = [jnp.ones_like(s)]
    t_pows = [jnp.ones_like(s)]
    for _ in range(degree):
        s_pows.append(s_pows[-1] * s)
        t_pows.append(t_pows[-1] * t)
    terms = [
        float(math.comb(degree, k)) * s_pows[k] * t_pows[degree - k] for k in range(degree + 1)
    ]
    return jnp.stack(terms, axis=-1)


def bezier(alpha, s):
    """Evaluates Bézier polynomials.

    Args:
      alpha: coefficients ``[..., M+1]`` (e.g. ``[10, M+1]`` for 10 joints), ``M >= 1``.
      s: phase, scalar or any shape broadcastable against ``alpha.shape[:-1]``; clipped to
        ``[0, 1]``.

    Returns:
      ``B(s)`` with shape ``broadcast(alpha.shape[:-1], s.shape)``, units of ``alpha``.
    """
    alpha, s = _prepare(alpha, s)
    degree = alpha.shape[-1] - 1
    return jnp.sum(alpha * bernstein_basis(s, degree), axis=-1)


def bezier_derivative(alpha, s):
    """Derivative ``dB/ds`` of Bézier polynomials with respect to the phase.

    Args:
      alpha: coefficients ``[..., M+1]``, ``M >= 1``.
      s: phase, scalar or broadcastable against ``alpha.shape[:-1]``; clipped to ``[0, 1]``.

    Returns:
      ``dB/ds`` with shape ``broadcast(alpha.shape[:-1], s.shape)``, units of ``alpha`` per
      unit phase.
    """
    alpha, s = _prepare(alpha, s)
    degree = alpha.shape[-1] - 1
    diff = alpha[..., 1:] - alpha[..., :-1]
    return degree * jnp.sum(diff * bernstein_basis(s, degree - 1), axis=-1)


def bezier_and_derivative(alpha, s):
    """Returns ``(B(s), dB/ds(s))``; see :func:`bezier` and :func:`bezier_derivative`."""
    return bezier(alpha, s), bezier_derivative(alpha, s)
