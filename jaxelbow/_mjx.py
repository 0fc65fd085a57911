"""``mujoco.mjx``, imported once with its start-up notes on stderr.

On machines without NVIDIA Warp, importing MJX prints "Failed to import warp ..." lines on stdout
(harmless: the Warp backend is optional and not differentiable). They would corrupt output that is
meant to be parsed (``--json``), so the first import sends them to stderr.
"""

from __future__ import annotations

import contextlib
import sys

__all__ = ["mjx"]


def mjx():
    """The ``mujoco.mjx`` module."""
    mod = sys.modules.get("mujoco.mjx")
    if mod is None:
        with contextlib.redirect_stdout(sys.stderr):
            from mujoco import mjx as mod
    return mod


def put_model_cached(owner, model):
    """``mjx.put_model(model)`` in the current default float width (float64 under ``jax.enable_x64``),
    built once per width and kept in ``owner.__dict__`` (a frozen dataclass may hold it); concrete
    arrays even when first asked for inside a trace."""
    import jax

    key = bool(jax.config.jax_enable_x64)
    cache = owner.__dict__.setdefault("_mjx_models", {})
    if key not in cache:
        with jax.ensure_compile_time_eval():
            cache[key] = mjx().put_model(model)
    return cache[key]
