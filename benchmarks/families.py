"""Synthetic elbow-like hand responses for validating the CORA surrogate before simulator outputs
exist: a dip of -A at t_peak (width w, skewed rise/decay) on top of a first-order settling to
-rec: y(t) = -A·g(t) - rec·(1 - exp(-t/tau1)) [mm], 0-1 s at 1 kHz. One source for the test and the
benchmark (``benchmarks/surrogate_agreement.py``)."""

from __future__ import annotations

import numpy as np

__all__ = ["elbow_response", "random_family", "REFERENCE_PARAMS"]

#: Parameters of the reference response: (A [mm], t_peak [s], tau1 [s], rec [mm], w [s], skew).
REFERENCE_PARAMS = (120.0, 0.42, 0.15, 30.0, 0.09, 1.0)


def elbow_response(t, A, t_peak, tau1, rec, w, skew=1.0):
    """y(t) [mm]: skewed Gaussian dip (rise width w, decay width w·skew) plus settling to -rec."""
    t = np.asarray(t, dtype=float)
    width = np.where(t < t_peak, w, w * skew)
    dip = np.exp(-0.5 * ((t - t_peak) / width) ** 2)
    return -(A * dip + rec * (1.0 - np.exp(-t / tau1)))


def random_family(n: int, seed: int = 0, t=None):
    """(t, reference, responses (n, len(t))) with amplitude, timing and shape drawn broadly:
    A 50-200 mm, t_peak 0.30-0.56 s, tau1 0.05-0.4 s, rec 20-40 mm, w 0.05-0.14 s, skew 0.6-1.8."""
    t = np.arange(1000) * 1e-3 if t is None else np.asarray(t, dtype=float)
    rng = np.random.default_rng(seed)
    p = np.stack([rng.uniform(50, 200, n), rng.uniform(0.30, 0.56, n), rng.uniform(0.05, 0.4, n),
                  rng.uniform(20, 40, n), rng.uniform(0.05, 0.14, n), rng.uniform(0.6, 1.8, n)], axis=1)
    # a quarter near the reference, so the high-score end (exact > 0.8) is well populated
    near = rng.random(n) < 0.25
    ref = np.array(REFERENCE_PARAMS)
    p[near] = ref * (1 + rng.normal(0, 0.06, (near.sum(), 6)))
    ys = np.stack([elbow_response(t, *row) for row in p])
    return t, elbow_response(t, *REFERENCE_PARAMS), ys
