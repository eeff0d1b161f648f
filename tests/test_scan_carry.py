"""`scan_carry.batched_like`: the same values, and under `vmap` every leaf batched wherever
a reference is (zero-size leaves included), so a scan it starts is batched in one pass."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hzd_mjx.scan_carry import batched_like

pytestmark = pytest.mark.timeout(60)

TREE = {
    "zero": jnp.zeros(()),
    "flag": jnp.zeros((), bool),
    "empty": jnp.zeros((0, 3)),
    "n": jnp.arange(3),
}


def _batched(fn, *args, in_axes=0) -> bool:
    """Whether fn's output is batched under vmap (a batched output cannot be unmapped)."""
    try:
        jax.vmap(fn, in_axes=in_axes, out_axes=None)(*args)
    except ValueError:
        return True
    return False


def test_values_unchanged_outside_and_under_vmap():
    for ref in (jnp.float32(1.0), jnp.float32(jnp.nan)):
        out = batched_like(TREE, ref)
        for a, b in zip(jax.tree.leaves(out), jax.tree.leaves(TREE), strict=True):
            assert a.dtype == b.dtype and a.shape == b.shape
            np.testing.assert_array_equal(a, b)
    refs = jnp.array([1.0, jnp.nan, -2.0])
    out = jax.vmap(lambda r: batched_like(TREE, r))(refs)
    for a, b in zip(jax.tree.leaves(out), jax.tree.leaves(TREE), strict=True):
        np.testing.assert_array_equal(a, np.broadcast_to(b, (3, *b.shape)))


def test_every_leaf_is_batched_under_vmap_zero_size_included():
    refs = jnp.array([1.0, -1.0, 2.0, 0.5])
    for name in TREE:
        assert not _batched(lambda r, n=name: TREE[n], refs)
        assert _batched(lambda r, n=name: batched_like(TREE, r)[n], refs), name


def test_batched_wherever_any_ref_is():
    params, keys, other = jnp.ones((4, 2)), jnp.zeros((4, 2), jnp.uint32), jnp.ones(4)
    for in_axes in ((0, None, 0), (None, 0, 0), (None, None, 0)):
        got = _batched(
            lambda p, k, _: batched_like(TREE, p, k)["empty"], params, keys, other, in_axes=in_axes
        )
        assert got == (in_axes != (None, None, 0))  # unbatched when neither ref is
