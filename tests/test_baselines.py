"""Parity of the core simulator with its peers (benchmarks/baselines/elbow.py): MuJoCo MJX, the numba loop,
the plain Python loop and an adaptive SciPy solver implement the same model (docs/model.md §3–§4) independently."""

import numpy as np
import pytest

import jaxelbow as je
from benchmarks.baselines import elbow as baselines
from jaxelbow.models.elbow.presets import BOUNDS, CONDITIONS

from jaxelbow.models.elbow.model import FIT_PARAMS as FIT_NAMES  # noqa: E402


def presets_batch():
    return je.ElbowParams(*(np.asarray([getattr(je.PRESETS[c], f) for c in CONDITIONS], float) for f in je.PARAM_NAMES))


def random_box(n, seed):
    rng = np.random.default_rng(seed)
    return je.ElbowParams(**{k: rng.uniform(*BOUNDS[k], n) for k in FIT_NAMES}, activation_tau=rng.uniform(0.0, 0.05, n))


def test_mjx_matches_core_on_the_four_presets():
    """MJX (semi-implicit Euler, torque held over each step: first order) against the core at the
    same small step, Δt = 0.1 ms, over 0–0.6 s (all four peaks). Tolerance 0.1 mm: MJX's own
    discretisation error at 0.1 ms, measured by step halving, is at most 0.04 mm on these presets
    (0.038 mm at 0.1 ms, 0.019 mm at 0.05 ms: first order); the core's is < 0.001 mm at 0.1 ms
    (Heun, < 0.06 mm at 1 ms, error ∝ Δt²). So 0.1 mm leaves a 2.5x margin for MJX's error and
    still catches any modelling difference (a one-step latency change moves the hand by > 0.1 mm)."""
    pr = je.Protocol(dt=1e-4, duration=0.6)
    p = presets_batch()
    core = np.asarray(je.simulate(p, protocol=pr, save="hand"))
    mjx = np.asarray(baselines.mjx_hand(p, protocol=pr))
    diff_mm = np.abs(mjx - core).max(axis=1) * 1e3
    assert diff_mm.max() <= 0.1, dict(zip(CONDITIONS, diff_mm))
    # not vacuous: the responses are 50-200 mm deep and a different latency is seen
    assert np.abs(core).max(axis=1).min() > 0.04
    shifted = np.asarray(je.simulate(p._replace(latency=p.latency + 1e-3), protocol=pr, save="hand"))
    assert (np.abs(shifted - core).max(axis=1) * 1e3 > 0.1).all()


def test_numba_loop_matches_core_float64():
    """The same Heun scheme and delay interpolation written as a scalar compiled loop: equal to
    rounding (fastmath reorders a few operations)."""
    p = random_box(16, seed=3)
    core = np.asarray(je.simulate(p, save="hand"))
    nb = baselines.numba_hand(p)
    assert np.abs(nb - core).max() <= 1e-9
    peak, t_peak, final = baselines.numba_summary(p, dtype=np.float64)
    s = je.simulate(p, save="summary")
    np.testing.assert_allclose(peak, s.peak_y, atol=1e-9)
    np.testing.assert_allclose(t_peak, s.peak_time, atol=1e-12)
    np.testing.assert_allclose(final, s.final_y, atol=1e-9)


def test_numba_loop_float32_close_to_core():
    p = presets_batch()
    core = np.asarray(je.simulate(p, save="hand"))
    assert np.abs(baselines.numba_hand(p, dtype=np.float32) - core).max() <= 0.05e-3


def test_python_loop_matches_core():
    p = random_box(3, seed=4)
    assert np.abs(baselines.python_hand(p) - np.asarray(je.simulate(p, save="hand"))).max() <= 1e-12


def test_mjx_rejects_protocols_it_cannot_represent():
    with pytest.raises(NotImplementedError, match="cut_time=0"):
        baselines.mjx_model_xml(je.AVERAGE_SUBJECT, je.Protocol(cut_time=0.1))


def test_scipy_adaptive_solution_agrees_with_the_core():
    """An independent adaptive RK45 (rtol 1e-8, method of steps for the delay) against the core's
    fixed 1 ms Heun step: within the step-accuracy bound (0.25 mm), and far inside it on the presets."""
    p = presets_batch()
    assert np.abs(baselines.scipy_hand(p) - np.asarray(je.simulate(p, save="hand"))).max() <= 0.01e-3
    q = random_box(2, seed=5)
    assert np.abs(baselines.scipy_hand(q) - np.asarray(je.simulate(q, save="hand"))).max() <= 0.25e-3
