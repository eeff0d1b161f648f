"""MJX's `step` and `forward`, each under its own `jax.jit`: traced once per process.

Every compiled program that moves Cassie (the env's tick, the ES generation, the
evaluation episodes, PPO's training step) calls these. Called bare, MJX's Python is traced
again inside each new outer `jit`, about 7 s a time on a CPU core; a jitted function's trace
is kept per argument structure and shape, so only the first caller in a process pays it,
and under `vmap` the kept trace is batched rather than traced again. XLA inlines the call,
so the compiled program is the same: the env's batched tick agrees bit for bit with the
bare call at JAX's default build on CPU.

Both take and return what MJX's do: ``(model: mjx.Model, data: mjx.Data) -> mjx.Data``.
"""

import jax
from mujoco import mjx

step = jax.jit(mjx.step)
forward = jax.jit(mjx.forward)
