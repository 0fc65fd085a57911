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
            from mujoco import mjx as mod  # deferred: MuJoCo, when a model is built
    return mod
