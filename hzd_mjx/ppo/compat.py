"""What brax 0.14.2 needs from JAX that JAX 0.10 removed.

brax's PPO replicates its training state with ``jax.device_put_replicated``, which the
pmap migration removed from JAX 0.10 (brax's own tests pin an older JAX). The replacement
below is the one the migration guide gives: a leading axis over the devices, one slice
per device. It is installed only where JAX lacks the function.
"""

import jax
import jax.numpy as jnp
import numpy as np


def device_put_replicated(x, devices):
    """``x`` stacked once per device along a new leading axis, sharded one slice each."""
    mesh = jax.sharding.Mesh(np.array(devices), ("devices",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("devices"))
    return jax.tree.map(lambda a: jax.device_put(jnp.stack([a] * len(devices)), sharding), x)


def ensure_brax_compat() -> bool:
    """Install the replacement if JAX lacks it; True if it was installed."""
    if hasattr(jax, "device_put_replicated"):
        return False
    jax.device_put_replicated = device_put_replicated
    return True
