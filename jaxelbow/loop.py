"""The time loop every model runs: fixed steps grouped by output sample, with what is saved and how
reverse mode stores the run stated once, in a :class:`SaveAt` (in the spirit of diffrax's).

A model supplies its step, ``step(carry, n) -> (carry, out)`` for the run's step index ``n`` (the
sense → delay → control → plant-integration of one Δt), and the initial carry; :func:`run_loop`
does the bookkeeping the elbow, the whole body, the elbow test on the whole body and the C MuJoCo
cross-check share:

* **output sampling**: ``substeps`` steps per output sample; a sample is the step's ``out`` at the
  first step of its group (the state at the sample's time);
* **warm-up**: ``skip`` groups run before the first kept sample (the body's settling phase), their
  samples dropped;
* **checkpointing for reverse mode**: ``"none"``; ``"sample"``, one stored carry per output sample
  (the steps between recomputed); ``"blocks"``, one per block of about √n samples
  (:func:`block_length`; the samples of a block and their steps recomputed);
* ``unroll``: a group's steps written out at trace time instead of an inner ``scan`` (the elbow's
  few, cheap Heun substeps).

The step index is int32: steps, samples and the delay line's ring position are counted in it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import jax
import jax.numpy as jnp

from .errors import InputError

__all__ = ["SaveAt", "run_loop", "block_length", "CHECKPOINTS"]

#: how reverse mode stores the run (module docstring)
CHECKPOINTS = ("none", "sample", "blocks")


@dataclass(frozen=True)
class SaveAt:
    """What :func:`run_loop` keeps, and how (module docstring); hashable, a static configuration."""

    n_outputs: int  #: output samples kept
    substeps: int = 1  #: steps per output sample
    skip: int = 0  #: groups run before the first kept sample, their samples dropped
    checkpoint: str = "none"
    unroll: bool = False

    def __post_init__(self):
        for name in ("n_outputs", "substeps"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise InputError(f"SaveAt {name}={v!r} must be an integer >= 1")
        if not (isinstance(self.skip, int) and self.skip >= 0):
            raise InputError(f"SaveAt skip={self.skip!r} must be an integer >= 0")
        if self.checkpoint not in CHECKPOINTS:
            raise InputError(f"SaveAt checkpoint={self.checkpoint!r}; valid: {', '.join(CHECKPOINTS)}")
        if self.checkpoint == "blocks" and self.skip:
            raise InputError("SaveAt: checkpoint='blocks' takes no skipped groups")

    @property
    def steps(self) -> int:
        """Steps the loop runs."""
        return (self.skip + self.n_outputs) * self.substeps


def block_length(n: int) -> int:
    """A divisor of n near √n (checkpoint blocks without padding); n itself if n has none but 1."""
    best = n
    for d in range(1, math.isqrt(n) + 1):
        if n % d == 0 and d + n // d < best + n // best:
            best = d
    return best if best > 1 else n


def run_loop(step: Callable[[Any, Any], tuple[Any, Any]], carry, save: SaveAt):
    """``(final carry, samples)``: ``samples`` is the pytree of ``out`` with a leading axis of
    ``save.n_outputs`` (module docstring)."""
    S = save.substeps
    if save.unroll:
        def group(c, j):
            c, out = step(c, j * S)
            for s in range(1, S):
                c, _ = step(c, j * S + s)
            return c, out
    else:
        def group(c, j):
            c, outs = jax.lax.scan(step, c, j * S + jnp.arange(S, dtype=jnp.int32))
            return c, jax.tree.map(lambda o: o[0], outs)

    n = save.n_outputs
    if save.checkpoint == "blocks":
        nb = block_length(n)

        @jax.checkpoint
        def block(c, b):
            return jax.lax.scan(group, c, b * nb + jnp.arange(nb, dtype=jnp.int32))

        carry, outs = jax.lax.scan(block, carry, jnp.arange(n // nb, dtype=jnp.int32))
        return carry, jax.tree.map(lambda o: o.reshape((n,) + o.shape[2:]), outs)
    if save.checkpoint == "sample":
        group = jax.checkpoint(group)
    carry, outs = jax.lax.scan(group, carry, jnp.arange(save.skip + n, dtype=jnp.int32))
    if save.skip:
        outs = jax.tree.map(lambda o: o[save.skip:], outs)
    return carry, outs
