"""Boundary checks and resampling shared by the metrics (numpy only; never inside a jitted core)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InputError

__all__ = ["as_signal", "as_signals", "common_grid", "is_traced"]


def is_traced(x: Any) -> bool:
    """True for a JAX tracer (inside jit/vmap/grad): such values cannot be checked here."""
    try:
        import jax  # deferred: JAX on first use

        return isinstance(x, jax.core.Tracer)
    except Exception:  # pragma: no cover - jax always present in this project
        return False


def as_signal(name: str, value: Any, *, min_len: int = 2) -> np.ndarray:
    """Return ``value`` as a finite 1-D float array of at least ``min_len`` samples."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} is not an array of numbers: {value!r:.80}") from None
    if arr.ndim != 1:
        raise InputError(f"{name} must be 1-D, got shape {arr.shape}")
    if arr.size < min_len:
        raise InputError(f"{name} has {arr.size} samples, need at least {min_len}")
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{name} has a non-finite value {arr[i]!r} at index {i}")
    return arr


def as_signals(name: str, value: Any, *, min_len: int = 2) -> np.ndarray:
    """Return ``value`` as a finite 2-D float array (rows are signals)."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} is not an array of numbers") from None
    if arr.ndim != 2:
        raise InputError(f"{name} must be 2-D (batch, samples), got shape {arr.shape}")
    if arr.shape[1] < min_len:
        raise InputError(f"{name} has {arr.shape[1]} samples per signal, need at least {min_len}")
    if not np.isfinite(arr).all():
        b, i = np.argwhere(~np.isfinite(arr))[0]
        raise InputError(f"{name} has a non-finite value {arr[b, i]!r} at [{b}, {i}]")
    return arr


def common_grid(times: list[np.ndarray], step: float) -> np.ndarray:
    """Uniform grid of spacing ``step`` over the common range of ``times`` (never extrapolates)."""
    t0 = max(float(t[0]) for t in times)
    t1 = min(float(t[-1]) for t in times)
    if not t1 > t0:
        raise InputError(f"time ranges do not overlap (common range [{t0!r}, {t1!r}])")
    n = int(np.floor((t1 - t0) / step * (1 + 1e-12) + 1e-9)) + 1
    return t0 + step * np.arange(n)
