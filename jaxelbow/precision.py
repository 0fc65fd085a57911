"""The floating-point width policy, decided here (docs/models.md, "Precision").

jaxelbow runs two kinds of work, at two widths:

* **Analysis, float64** (:func:`analysis`): anything whose number a user reads or compares — a
  single simulation (``jaxelbow simulate``, ``body simulate``'s jerk test), exact CORA and ISO/TS
  18571 ratings, the MAP search, Laplace intervals, profiles, the subject bootstrap, NUTS,
  sensitivity and identifiability, the hierarchical fit, the report's replay, the synthetic data's
  generation and calibration, exported tables. The elbow's output there is reproducible to 1e-12
  and the body's to 1e-9 m.
* **Batch, float32** (:func:`batch`): the many-set work whose throughput is the point — sweeps,
  forward population studies, the CORA fit's gradient steps (the caller's default width; jaxelbow
  never switches the process-wide setting) and the body's batched figures. ``benchmarks/step_accuracy.py``
  measures what float32 costs (at most 0.25 mm on the elbow at Δt = 1 ms).

Both are JAX's own thread-local ``jax.enable_x64`` contexts: they never change the process-wide
setting, so a caller's choice stands outside them.
"""

from __future__ import annotations

__all__ = ["analysis", "batch", "is_float64"]


def analysis():
    """A context in which new arrays and compiled programs are float64 (module docstring)."""
    import jax  # deferred: JAX on first use (the command line answers a bad option before JAX is imported)

    return jax.enable_x64(True)


def batch():
    """A context in which new arrays and compiled programs are float32 (module docstring)."""
    import jax  # deferred: JAX on first use

    return jax.enable_x64(False)


def is_float64() -> bool:
    """Whether the current context computes in float64."""
    import jax  # deferred: JAX on first use

    return bool(jax.config.jax_enable_x64)
