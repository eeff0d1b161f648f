"""A pure, jittable delay line: what a sensor pipeline with latency hands the controller.

The line is a ring buffer over any pytree: every leaf gets a leading axis of
`max_steps + 1` slots, and `head` names the slot of the newest value. One push per
control/physics step; reading `steps` back gives the value pushed that many pushes ago.
`steps` may be a traced int array (a delay drawn per episode, or swept under vmap); it
is clipped to the buffer, so a delay beyond `max_steps` reads the oldest value held.
"""

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class DelayLine:
    """buffer: pytree, each leaf [max_steps + 1, ...]; head: int32 [] slot of the newest."""

    buffer: object
    head: jax.Array

    @property
    def max_steps(self) -> int:
        """The longest delay (in pushes) the line can hold; static (from the shapes)."""
        return jax.tree.leaves(self.buffer)[0].shape[0] - 1


def delay_init(x, max_steps: int) -> DelayLine:
    """A line of `max_steps + 1` slots all holding `x`: before enough pushes, a delayed
    read returns the first value (the state the episode starts in), not zeros."""
    if max_steps < 0:
        raise ValueError(f"max_steps must be >= 0, got {max_steps}")
    n = max_steps + 1
    buffer = jax.tree.map(lambda leaf: jnp.repeat(jnp.asarray(leaf)[None], n, axis=0), x)
    return DelayLine(buffer=buffer, head=jnp.zeros((), jnp.int32))


def delay_push(line: DelayLine, x) -> DelayLine:
    """The line with `x` as its newest value (the oldest one dropped)."""
    n = line.max_steps + 1
    head = (line.head + 1) % n
    buffer = jax.tree.map(lambda buf, leaf: buf.at[head].set(leaf), line.buffer, x)
    return DelayLine(buffer=buffer, head=head)


def delay_read(line: DelayLine, steps):
    """The value pushed `steps` pushes ago (0 = newest), `steps` clipped to
    [0, max_steps]; an int or a traced int array []."""
    n = line.max_steps + 1
    steps = jnp.clip(jnp.asarray(steps, jnp.int32), 0, n - 1)
    slot = (line.head - steps) % n
    return jax.tree.map(lambda buf: buf[slot], line.buffer)
