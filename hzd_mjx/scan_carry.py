"""Scan carries batched from the first step under `jax.vmap`.

`jax.lax.scan`'s batching rule finds which carries end up batched by a fixpoint: a carry
that starts unbatched (a zero, the home state shared by every episode) but comes out of the
body batched makes JAX batch the whole body again, and a scan nested in that body again
per outer pass. For an MJX rollout (the body holds the physics step) each pass costs seconds
of tracing. Starting such a carry batched gives the batched body of the last pass at once.
"""

import jax
import jax.numpy as jnp
from jax import lax


def batched_like(tree, *refs):
    """`tree` with each leaf batched wherever any of the pytrees `refs` is (under
    `jax.vmap`: pass what makes the scan's outputs differ between episodes), values
    unchanged (each leaf selected with itself); outside `vmap` the same values."""
    same = jnp.ones((), bool)
    for ref in refs:
        x = jnp.ravel(jax.tree.leaves(ref)[0])[0]
        same = same & (x == x)  # batched as x is; both branches below are equal
    # lax.select, not jnp.where, which hands a zero-size leaf back as it is (unbatched)
    return jax.tree.map(lambda x: lax.select(jnp.broadcast_to(same, jnp.shape(x)), x, x), tree)
