"""Differentiable CORA surrogate (docs/scoring.md §4): agreement with the exact rating, the
zero-temperature limit, and finite non-zero gradients where the exact rating is flat."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.stats import spearmanr

from jaxelbow.metrics import (
    CoraOptions,
    SoftCoraOptions,
    cora,
    cora_batch,
    soft_cora,
    soft_cora_batch,
    soft_cora_ratings,
)
from benchmarks.families import REFERENCE_PARAMS, random_family

T, REF, FAMILY = random_family(300, seed=3)
DT = 1e-3
WHOLE = CoraOptions(T_MIN=0.0, T_MAX=float(T[-1]))
D = T[-1] - T[0]


def response(shift=0.0, amp=1.0, offset=0.0):
    """The reference response shifted in time by ``shift`` [s] (smoothly), scaled and offset, in jnp."""
    A, tp, tau1, rec, w, skew = REFERENCE_PARAMS
    t = jnp.asarray(T)
    tp = tp + shift
    width = jnp.where(t < tp, w, w * skew)
    y = -(A * jnp.exp(-0.5 * ((t - tp) / width) ** 2) + rec * (1.0 - jnp.exp(-t / tau1)))
    return amp * y + offset


def sub(name, **kw):
    """A soft sub-rating as a function of one parameter of ``response``."""
    (param,) = kw

    def f(v):
        return getattr(soft_cora_ratings(REF, response(**{param: v})[None], dt=DT, options=WHOLE), name)[0]

    return f


def exact(**kw):
    return cora(REF, np.asarray(response(**kw)), dt=DT, options=WHOLE)


def test_agreement_with_exact_on_synthetic_family():
    ex = np.asarray(cora_batch(REF, FAMILY, dt=DT, options=WHOLE).total)
    sf = np.asarray(soft_cora_batch(REF, FAMILY, dt=DT, options=WHOLE))
    assert spearmanr(ex, sf).statistic >= 0.98
    high = ex > 0.8
    assert high.sum() >= 30
    assert np.max(np.abs(sf - ex)[high]) <= 0.02


def test_zero_temperature_limit_is_exact():
    cold = SoftCoraOptions(tau_corridor=1e-5, tau_phase=1e-5, tau_lag=1e-7, tau_shift=1e-5, tau_size=1e-6)
    for kw in ({"shift": 0.006, "amp": 1.1}, {"shift": -0.02, "amp": 0.8}, {"offset": 15.0}):
        y = np.asarray(response(**kw))
        soft = soft_cora_ratings(REF, y[None], dt=DT, options=WHOLE, soft=cold)
        np.testing.assert_allclose(np.array(soft)[:, 0], np.array(exact(**kw)), atol=1e-3)


def test_single_equals_batch():
    ys = FAMILY[:3]
    batch = soft_cora_batch(REF, ys, dt=DT, options=WHOLE)
    assert float(soft_cora(REF, ys[1], dt=DT, options=WHOLE)) == pytest.approx(float(batch[1]), abs=1e-12)


@pytest.mark.parametrize(
    "name, kw, exact_value",
    [
        ("phase", {"shift": 0.004}, 1.0),  # |δ| < D_MIN·D = 10 ms
        ("phase", {"shift": 0.15}, 0.0),  # |δ| > D_MAX·D = 120 ms
        ("corridor", {"amp": 1.01}, 1.0),  # everywhere inside the inner band
        ("corridor", {"offset": 150.0}, 0.0),  # everywhere outside the outer band
    ],
)
def test_gradient_is_finite_and_nonzero_where_exact_is_flat(name, kw, exact_value):
    assert getattr(exact(**kw), name) == exact_value
    (param, value), = kw.items()
    g = jax.grad(sub(name, **{param: None}))(value)
    assert np.isfinite(g) and g != 0
    # and the total moves too (a fit started there does not stall)
    g_total = jax.grad(lambda v: soft_cora(REF, response(**{param: v}), dt=DT, options=WHOLE))(value)
    assert np.isfinite(g_total) and g_total != 0


def test_gradient_matches_finite_differences():
    f = lambda s, a: soft_cora(REF, response(shift=s, amp=a), dt=DT, options=WHOLE)  # noqa: E731
    s0, a0, h = 0.013, 0.9, 1e-6
    gs, ga = jax.grad(f, argnums=(0, 1))(s0, a0)
    fd_s = (f(s0 + h, a0) - f(s0 - h, a0)) / (2 * h)
    fd_a = (f(s0, a0 + h) - f(s0, a0 - h)) / (2 * h)
    assert float(gs) == pytest.approx(float(fd_s), rel=1e-4)
    assert float(ga) == pytest.approx(float(fd_a), rel=1e-4)


def test_surrogate_is_smooth_in_time_shift():
    # exact CORA steps at whole samples; the surrogate changes continuously within one sample
    vals = [float(soft_cora(REF, response(shift=s), dt=DT, options=WHOLE)) for s in (0.0152, 0.0154, 0.0156)]
    assert vals[0] != vals[1] != vals[2]
    assert exact(shift=0.0152).phase == exact(shift=0.0154).phase


# --- simulated elbow responses (issue 3, item 5, against the simulator rather than the synthetic family)

def _simulated_sweep(condition="open_eye_relaxed", n=64, seed=5):
    """Preset response (reference) and ``n`` responses of random parameter sets around the preset,
    half broad (log-uniform factors 0.3-3 on kp, ki, c_ext, c_flex, k; latency U(0, 0.1) s) and
    half near (factors 0.9-1.1), in mm, float64."""
    import jaxelbow as je

    rng = np.random.default_rng(seed)
    base, half = je.preset(condition), n // 2
    draws = {}
    for name in ("kp", "ki", "c_ext", "c_flex", "k"):
        f = np.concatenate([np.exp(rng.uniform(np.log(0.3), np.log(3.0), n - half)), rng.uniform(0.9, 1.1, half)])
        draws[name] = np.clip(getattr(base, name) * f, *je.BOUNDS[name])
    draws["latency"] = np.concatenate([rng.uniform(0.0, 0.1, n - half), np.full(half, base.latency)])
    ref = 1e3 * np.asarray(je.simulate(condition, save="hand"), dtype=np.float64)
    ys = 1e3 * np.asarray(je.simulate(base._replace(**draws), save="hand"), dtype=np.float64)
    return ref, ys


def test_agreement_with_exact_on_simulated_responses():
    ref, ys = _simulated_sweep()
    assert ys.dtype == np.float64 and ys.shape == (64, 1001)
    whole = CoraOptions(T_MIN=0.0, T_MAX=1.0)
    ex = np.asarray(cora_batch(ref, ys, dt=DT, options=whole).total)
    sf = np.asarray(soft_cora_batch(ref, ys, dt=DT, options=whole))
    assert ex.min() < 0.6  # the sweep is broad enough to test the ranking
    high = ex > 0.8
    assert high.sum() >= 20
    assert spearmanr(ex, sf).statistic >= 0.98
    assert np.max(np.abs(sf - ex)[high]) <= 0.02


def test_gradient_through_simulator_is_finite_and_nonzero():
    import jaxelbow as je

    condition = "open_eye_tensed"
    base = je.preset(condition)
    ref = 1e3 * np.asarray(je.simulate(condition, save="hand"), dtype=np.float64)
    whole = CoraOptions(T_MIN=0.0, T_MAX=1.0)

    def score(kp):
        return soft_cora(ref, 1e3 * je.simulate(base._replace(kp=kp), save="hand"), dt=DT, options=whole)

    kp = 0.6 * base.kp  # off the optimum, where the score should rise with kp
    g = jax.grad(score)(kp)
    assert np.isfinite(g) and g > 0
    h = 1e-4
    fd = (score(kp + h) - score(kp - h)) / (2 * h)
    assert float(g) == pytest.approx(float(fd), rel=1e-3)
