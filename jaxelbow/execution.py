"""Execution policy: how a flat batch of independent simulations is laid out on the machine.

One module decides it, for :func:`jaxelbow.simulate` and for the sweep runner alike:

* **Sorting** (:func:`sort_batch`): sets sorted by a key (the reflex latency) before chunking, so
  neighbouring sets read neighbouring delay-line entries (cache- and TLB-local gathers: 20% faster
  on one 3 336-set chunk); the results are put back in the caller's order.
* **Chunking and padding** (:func:`map_chunks`): a batch runs as balanced chunks (10 000 sets at a
  limit of 4 096 run as 3 × 3 336, not 3 × 4 096 with 2 288 of padding), ``lax.map`` over the
  chunks with the arithmetic vectorised inside one, so scratch memory is bounded whatever the
  batch. A model may cap the chunk on the CPU backend (:func:`chunk_cap`), where XLA's cost model
  would otherwise split its per-step gather over threads.
* **Placement** (:class:`Execution`), the caller's choice, with one default: a concrete (not
  traced) batch on the CPU is cut into one contiguous slice per core and the slices run at once
  from a thread pool (JAX releases the GIL while XLA runs; measured 1.8e5 sets/s on 2 cores
  against 7e4 for one call). Inside ``jit``/``grad`` the batch runs as one in-graph program on the
  default device. ``devices=N`` instead shards the chunks over N JAX devices with ``shard_map``
  (GPUs, or CPU host devices made with ``XLA_FLAGS=--xla_force_host_platform_device_count``); the
  sets are independent, so every layout gives the same numbers.
"""

from __future__ import annotations

import functools
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, PartitionSpec

from .errors import InputError

__all__ = ["Execution", "DEFAULT_EXECUTION", "sort_batch", "map_chunks", "chunk_cap", "device_mesh", "shard",
           "spread_over_threads", "is_concrete"]

#: Below this many sets per worker, splitting a batch does not pay (2 cores: 1 000 sets ran in
#: 12 ms on two workers, 21 ms on one; 600 sets: 8.5 vs 8.0 ms).
MIN_SETS_PER_WORKER = 400


@dataclass(frozen=True)
class Execution:
    """How to run a batch (a static configuration; hashable).

    chunk_size: at most this many sets per vectorised chunk
    workers: slices run at once from threads when the batch is concrete; ``None``: one per CPU core
        on the CPU backend, 1 elsewhere (accelerators run a batch in one program)
    devices: shard the chunks over this many JAX devices (``shard_map``); 1: the default device
    """

    chunk_size: int = 4096
    workers: int | None = None
    devices: int = 1

    def __post_init__(self):
        if not (isinstance(self.chunk_size, int) and self.chunk_size > 0):
            raise InputError(f"chunk_size={self.chunk_size!r} must be a positive integer")
        if self.workers is not None and not (isinstance(self.workers, int) and self.workers > 0):
            raise InputError(f"workers={self.workers!r} must be a positive integer or None")
        if not (isinstance(self.devices, int) and self.devices > 0):
            raise InputError(f"devices={self.devices!r} must be a positive integer")
        if self.devices > 1 and self.devices > jax.device_count():
            raise InputError(f"devices={self.devices} but JAX sees {jax.device_count()} device(s)")

    def n_workers(self) -> int:
        if self.devices > 1:
            return 1
        if self.workers is not None:
            return self.workers
        if jax.default_backend() != "cpu":
            return 1
        try:
            return len(os.sched_getaffinity(0))  # the cores this process may use (cgroups, taskset)
        except AttributeError:  # pragma: no cover - not Linux
            return os.cpu_count() or 1


DEFAULT_EXECUTION = Execution()


def is_concrete(tree) -> bool:
    """No leaf is a tracer (the call is not inside jit/grad/vmap)."""
    return not any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves(tree))


def chunk_cap(bytes_per_set: int, split_bytes: int = 512 * 1024) -> int | None:
    """The largest chunk (a multiple of 8 sets) whose per-step gather stays under XLA:CPU's thread
    split size, on the CPU backend; ``None`` elsewhere.

    XLA:CPU splits an operation over two threads when its cost model says it touches ≥ 512 KiB
    (2 × a nominal 256 KiB L2) and it charges a gather for the whole array it reads from. Split, the
    gather hands half its work to another thread and waits for it at every step (≈45% of the step at
    3 336 elbow sets). A future XLA may move the threshold; only speed depends on it.
    """
    if jax.default_backend() != "cpu":
        return None
    return max(8, split_bytes // bytes_per_set // 8 * 8)


def sort_batch(args, key) -> tuple[Any, Callable]:
    """``args`` (leaves of shape (B,)) sorted by ``key`` (B,), and the function that puts a result
    pytree (leaves (B, ...)) back in the original order."""
    order = jnp.argsort(jax.lax.stop_gradient(key))
    unsort = jnp.zeros_like(order).at[order].set(jnp.arange(order.shape[0], dtype=order.dtype))
    return jax.tree.map(lambda x: x[order], args), lambda out: jax.tree.map(lambda o: o[unsort], out)


def device_mesh(n: int):
    """A one-axis mesh ("sets") over the first ``n`` devices."""

    return Mesh(np.array(jax.devices()[:n]), ("sets",))


def shard(fn: Callable, n_devices: int, in_specs=None, out_specs=None) -> Callable:
    """``fn`` run by ``shard_map`` over ``n_devices`` devices, each on its own slice of the leading
    axis (the default specs), or as ``in_specs``/``out_specs`` say (axis name "sets")."""

    spec = PartitionSpec("sets")
    return jax.shard_map(fn, mesh=device_mesh(n_devices), in_specs=spec if in_specs is None else in_specs,
                         out_specs=spec if out_specs is None else out_specs, check_vma=False)


def map_chunks(kernel: Callable, args, *, chunk_size: int, cap: int | None = None, devices: int = 1):
    """``kernel`` over a flat batch (``args`` leaves of shape (B,)) in balanced chunks; traceable.

    ``kernel`` maps a chunk (leaves (size,)) to outputs with leading axis size. Chunks are at most
    ``min(chunk_size, cap)`` sets, padded by repeating the first set (padding is dropped).
    """
    B = jax.tree.leaves(args)[0].shape[0]
    if cap is not None:
        chunk_size = min(chunk_size, cap)
    if devices == 1 and B <= chunk_size:
        return kernel(args)
    per_dev = -(-B // devices)
    n_chunks = -(-per_dev // chunk_size)
    size = min(chunk_size, -(-(-(-per_dev // n_chunks)) // 8) * 8)  # balanced, rounded up to 8 lanes
    total = devices * n_chunks * size
    pad = total - B

    def chunked(x):
        x = jnp.concatenate([x, jnp.broadcast_to(x[:1], (pad,) + x.shape[1:])]) if pad else x
        return x.reshape((devices * n_chunks, size) + x.shape[1:])

    def local(a):  # the chunks of one device, one after another
        return jax.lax.map(kernel, a)

    run = shard(local, devices) if devices > 1 else local
    out = run(jax.tree.map(chunked, args))
    return jax.tree.map(lambda o: o.reshape((total,) + o.shape[2:])[:B], out)


@functools.cache
def _pool(workers: int) -> ThreadPoolExecutor:
    """One thread pool per worker count, made on first use and kept for the process."""
    return ThreadPoolExecutor(workers, thread_name_prefix="jaxelbow")


def spread_over_threads(run: Callable, args, workers: int):
    """``run`` (a jitted function of a flat batch) on ``workers`` equal contiguous slices of
    ``args`` at once, from threads; results concatenated in order. Slices are padded to one size
    (one compiled shape). Falls back to one call when the batch is too small to share."""
    B = jax.tree.leaves(args)[0].shape[0]
    workers = min(workers, B // MIN_SETS_PER_WORKER)
    if workers <= 1:
        return run(args)
    size = -(-B // workers)
    pad = workers * size - B
    if pad:
        args = jax.tree.map(lambda x: jnp.concatenate([x, jnp.broadcast_to(x[:1], (pad,) + x.shape[1:])]), args)
    slices = [jax.tree.map(lambda x, i=i: x[i * size:(i + 1) * size], args) for i in range(workers)]
    pool = _pool(workers)
    # jax.enable_x64(...) is a per-thread setting: the workers run under the caller's
    x64 = bool(jax.config.jax_enable_x64)

    def work(a):
        with jax.enable_x64(x64):
            return jax.block_until_ready(run(a))

    outs = list(pool.map(work, slices))
    return jax.tree.map(lambda *o: jnp.concatenate(o)[:B], *outs)
