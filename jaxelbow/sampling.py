"""Random draws that population studies share (numpy, on the host)."""

from __future__ import annotations

import numpy as np

__all__ = ["truncated_normal"]


def truncated_normal(rng, mean: float, sd: float, lo: float, hi: float, n: int) -> np.ndarray:
    """``n`` draws of Normal(mean, sd) truncated to [lo, hi] (sd = 0: the mean itself)."""
    from scipy.stats import truncnorm  # deferred: scipy.stats costs about a second to import, and only sampling needs it

    if sd == 0:
        return np.full(n, float(mean))
    return truncnorm.rvs((lo - mean) / sd, (hi - mean) / sd, loc=mean, scale=sd, size=n, random_state=rng)
