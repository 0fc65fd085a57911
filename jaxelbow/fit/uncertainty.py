"""How sure a fitted number is: Laplace intervals, profile likelihoods and a subject bootstrap
(docs/fitting.md).

The CORA fit (:mod:`.optimize`) finds the parameters that score best; CORA is not a likelihood,
so the intervals come from a stated statistical model of the raw test samples:

* **Likelihood.** Every recorded sample of every trial inside a condition's scoring window
  (the video frames as digitised, not the 1 ms grid, which would count each frame ~33 times)
  is the simulated response, linearly interpolated at the sample's time, plus independent
  Gaussian noise with one standard deviation σ_c per condition and channel (a *segment* of the
  samples: the elbow has one channel, so one per condition; the body one per condition and
  channel, whose units differ). σ_c is estimated (profiled: σ_c² = RSS_c / N_c), so
  −log L = Σ_c N_c/2 · log(RSS_c / N_c) + const over the segments.
* **Prior.** Uniform on each free quantity's bound box in the coordinates the fit searches
  (log scale for a positive lower bound, linear for a lower bound of 0): in the unconstrained
  coordinate u of :mod:`.transforms` that is the logistic density σ(u)(1 − σ(u)).
* **MAP.** Levenberg–Marquardt on −log posterior from the CORA optimum, in u.
* **Laplace.** The posterior in u is approximated by a Normal at the MAP with precision
  H = Σ_c JᵀJ / σ_c² + 2σ(u)(1 − σ(u)) (Gauss–Newton/Fisher for the likelihood: first
  derivatives only, positive semi-definite; exact for the prior). The 2.5/97.5 % points of that
  Normal in u, mapped back through the bounds, are the intervals: asymmetric in physical units,
  always inside the bounds. A quantity whose interval spans more than half its bound range (in
  the search coordinate) is reported as not determined by the data.
* **Correlated pairs** (|posterior correlation| > 0.95, the threshold of :mod:`.analysis`): each
  member gets a profile likelihood (the others re-optimised on a grid; interval where
  2Δ(−log posterior) ≤ χ²₁(level)), and a pair with one unit gets the interval of its sum (e.g.
  passive stiffness + proportional gain, which a perturbation without latency cannot tell apart).

The samples of one trace are not independent when the data come from several people: a trace
departs from the mean response as a whole (the subject's own parameters), not frame by frame.
The lag-1 autocorrelation of the residuals within traces is reported, and a high one is a
warning that the Laplace intervals are too narrow. The **subject bootstrap** (``bootstrap=B``)
answers it with what the data can say: B resamples of the subjects with replacement (each
subject's trials in every condition kept together), the MAP refitted on each, percentile
intervals. With few subjects (the paper had 5) it is coarse, but it measures the spread that
comes from the choice of people, which the sample-level likelihood cannot.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from .. import precision
from ..errors import InputError
from ..testdata import trace_sd, trace_trials
from .optimize import FitResult, _inset
from .transforms import to_bounded, to_unconstrained

__all__ = ["Samples", "samples_from_responses", "samples_from_traces", "laplace", "predictive_nll", "Uncertainty", "LEVEL",
           "CORRELATED"]

LEVEL = 0.95
#: |posterior correlation| above which a pair is treated as one combination
CORRELATED = 0.95
#: an interval wider than this share of its bound range (search coordinate): not determined
UNDETERMINED_SHARE = 0.5
#: lag-1 residual autocorrelation above which the Laplace intervals are flagged as too narrow
AUTOCORRELATED = 0.5
#: a published SD weighs a sample by at most 1/(this share of the trace's largest SD) (choice: an SD of 0,
#: as at a corridor's onset, would give one sample all the weight)
SD_FLOOR_SHARE = 0.1
#: most bootstrap resamples in one call (all refits are one batch, held in memory)
MAX_BOOTSTRAP = 2000


@dataclass(frozen=True)
class Samples:
    """Raw test samples by segment: {segment: (channel, time [s], value [SI], trace, subject)}.

    A segment is the samples of one channel in one condition (one noise SD each, module docstring).
    :func:`samples_from_responses` (the elbow's one channel) keys them by the condition;
    :func:`samples_from_traces` by ``"condition/channel"``, with ``conditions`` mapping such keys to
    their condition (a key absent from it is the condition itself)."""

    data: Mapping[str, tuple[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
    source: str = "<memory>"
    conditions: Mapping[str, str] = field(default_factory=dict)
    #: per-sample relative noise of a segment (a published SD): its residuals are divided by it, so the
    #: segment's noise SD is estimated as a multiple of this curve (a segment absent here: constant)
    scale: Mapping[str, np.ndarray] = field(default_factory=dict)

    def condition_of(self, key: str) -> str:
        return self.conditions.get(key, key)

    def keys_of(self, condition: str) -> list[str]:
        """The segments of ``condition``, in their order."""
        return [k for k in self.data if self.condition_of(k) == condition]


def _in_window(t, t0: float, t1: float):
    """The samples of ``t`` inside a reference's scoring window [t0, t1] (with a 1e-12 s margin)."""
    return (t >= t0 - 1e-12) & (t <= t1 + 1e-12)


def samples_from_responses(responses, references: Mapping, *, channel: str = "hand_y") -> Samples:
    """The samples of ``responses`` (a :class:`jaxelbow.formats.dataset.ResponseSet`) inside each
    reference's scoring window, as recorded (no resampling)."""
    out = {}
    for c, ref in references.items():
        t0, t1 = float(ref.time[0]), float(ref.time[-1])
        parts = []
        for i, ((s, cc, _), (t, y)) in enumerate((k, v) for k, v in responses.items() if k[1] == c):
            keep = _in_window(t, t0, t1)
            n = int(keep.sum())
            parts.append((t[keep], y[keep], np.full(n, i), np.full(n, s)))
        t, y, trace, subj = (np.concatenate([p[k] for p in parts]) if parts else np.zeros(0) for k in range(4))
        if t.size < 3:
            raise InputError(f"{responses.source}: condition {c} has {t.size} samples inside its scoring window "
                             f"[{t0:.4g}, {t1:.4g}] s; intervals need at least 3")
        out[c] = (channel, t, y, trace.astype(int), subj.astype(int))
    return Samples(out, str(responses.source))


def samples_from_traces(traces: Mapping, references: Mapping, *, source: str = "<memory>") -> Samples:
    """The samples of test traces ``{condition: {channel: (time [s], value [SI])}}`` (the whole
    body's test data: one trace per channel, one subject) inside each reference's scoring window,
    for the reference's channels: one segment per condition and channel (``"condition/channel"``).
    A trace formed from individual tests (:class:`jaxelbow.testdata.TestTraces` ``trials``, e.g. a
    folder of ISO-MME tests) contributes those tests' samples with their subjects (as the elbow's
    trials do: a subject bootstrap resamples them). A trace with a published SD weighs each sample by it:
    the likelihood is y_i ~ N(f(t_i), (σ·SD_i)²) with σ estimated per segment (σ near 1 where the
    model is as far from the mean as the SD says), SD_i floored at :data:`SD_FLOOR_SHARE` of the
    trace's largest SD."""

    out, conds, scale = {}, {}, {}
    for c, ref in references.items():
        t0, t1 = float(ref.time[0]), float(ref.time[-1])
        if c not in traces:
            raise InputError(f"{source}: no traces for condition {c!r}")
        for j, ch in enumerate(ref.channel_names):
            if ch not in traces[c]:
                raise InputError(f"{source}: {c} has no {ch} trace")
            key = f"{c}/{ch}"
            conds[key] = c
            runs = trace_trials(traces, c, ch)
            if runs:  # the individual tests behind the trace: their samples, with their subjects
                parts = []
                for i, (subj, _, t, y) in enumerate(runs):
                    t, y = np.asarray(t, float), np.asarray(y, float)
                    keep = _in_window(t, t0, t1)
                    parts.append((t[keep], y[keep], np.full(int(keep.sum()), i), np.full(int(keep.sum()), subj)))
                t, y, tr, sj = (np.concatenate([p_[k] for p_ in parts]) for k in range(4))
                if t.size < 3:
                    raise InputError(f"{source}: {c} {ch} has {t.size} samples inside its scoring window "
                                     f"[{t0:.4g}, {t1:.4g}] s; intervals need at least 3")
                out[key] = (ch, t, y, tr.astype(int), sj.astype(int))
                continue
            t, y = (np.asarray(a, float) for a in traces[c][ch])
            keep = _in_window(t, t0, t1)
            n = int(keep.sum())
            if n < 3:
                raise InputError(f"{source}: {c} {ch} has {n} samples inside its scoring window "
                                 f"[{t0:.4g}, {t1:.4g}] s; intervals need at least 3")
            out[key] = (ch, t[keep], y[keep], np.full(n, j), np.zeros(n, int))
            sd = trace_sd(traces, c, ch)
            if sd is not None:  # floored (a published SD is often 0 at the onset, where every trace starts at 0)
                sd = np.asarray(sd, float)
                scale[key] = np.maximum(sd[keep], SD_FLOOR_SHARE * float(np.max(sd)))
    return Samples(out, source, conds, scale)


@dataclass
class Uncertainty:
    level: float
    map_values: dict[str, float]
    intervals: dict[str, tuple[float, float]]
    sd_unconstrained: dict[str, float]
    undetermined: list[str]
    correlated: list[dict]  # {"a", "b", "correlation"}
    combinations: dict[str, dict]  # "a+b" -> {"value", "interval", "unit"}
    profiles: dict[str, dict]  # name -> {"grid", "delta_2nll", "interval", "open"}
    #: per segment (Samples: the condition, or "condition/channel") [SI of the channel]; for a segment
    #: weighed by a published SD (``relative_noise``) the factor σ on that SD [-]
    noise_sd: dict[str, float]
    n_samples: dict[str, int]
    residual_lag1_autocorrelation: dict[str, float]
    map_iterations: int
    map_converged: bool
    log_posterior_gain: float  # −log posterior at the CORA optimum minus at the MAP (>= 0)
    bootstrap: dict | None = None  # {"resamples", "subjects", "intervals", "failed"}
    posterior: dict | None = None  # jaxelbow.fit.posterior.nuts, when sampled
    # the MAP in u and the Laplace covariance there (not written out; the posterior starts from them)
    u_map: np.ndarray | None = field(default=None, repr=False)
    covariance: np.ndarray | None = field(default=None, repr=False)
    warnings: list[str] = field(default_factory=list)
    #: segment -> Σ log SD_i of a segment weighed by a published SD (its noise_sd is then a factor on
    #: the SD); the log-likelihood of the data in SI adds −this
    relative_noise: dict[str, float] = field(default_factory=dict)

    def log_likelihood(self) -> float:
        """The Gaussian log-likelihood of the samples at the MAP, each segment's noise at its estimate."""
        return -sum(self.n_samples[k] / 2 * (math.log(2 * math.pi * self.noise_sd[k] ** 2) + 1)
                    + self.relative_noise.get(k, 0.0) for k in self.noise_sd)

    @property
    def max_lag1(self) -> float:
        """The largest finite residual lag-1 autocorrelation over conditions (0 if none: a NaN means
        no trace had two samples)."""
        return _max_finite(self.residual_lag1_autocorrelation.values())

    def to_dict(self) -> dict:
        return {
            "method": "laplace",
            "level": self.level,
            "likelihood": "Gaussian, independent samples as recorded, one noise SD per "
                          + ("condition and channel" if any("/" in k for k in self.noise_sd) else "condition")
                          + " (estimated)",
            "prior": "uniform on the bounds in the fit's search coordinates (log scale for positive lower bounds)",
            "map": self.map_values,
            "intervals": {k: list(v) for k, v in self.intervals.items()},
            "sd_unconstrained": self.sd_unconstrained,
            "undetermined": self.undetermined,
            "correlated": self.correlated,
            "combinations": {k: {**v, "interval": list(v["interval"])} for k, v in self.combinations.items()},
            "profiles": self.profiles,
            "noise_sd": self.noise_sd,
            "noise_relative_to_published_sd": sorted(self.relative_noise),
            "n_samples": self.n_samples,
            "residual_lag1_autocorrelation": {k: (v if math.isfinite(v) else None)
                                              for k, v in self.residual_lag1_autocorrelation.items()},
            "map_iterations": self.map_iterations,
            "map_converged": self.map_converged,
            "log_posterior_gain_over_cora_optimum": self.log_posterior_gain,
            "subject_bootstrap": self.bootstrap,
            "posterior": self.posterior,
            "warnings": self.warnings,
        }


def _max_finite(values) -> float:
    return max((v for v in values if math.isfinite(v)), default=0.0)


def _lag1(r: np.ndarray, trace: np.ndarray, t: np.ndarray) -> float:
    """Lag-1 autocorrelation of residuals about each trace's own mean, pooled over traces."""
    num = den = 0.0
    for i in np.unique(trace):
        sel = trace == i
        x = r[sel][np.argsort(t[sel])]
        x = x - x.mean()
        num += float(np.sum(x[1:] * x[:-1]))
        den += float(np.sum(x * x))
    return num / den if den > 0 else float("nan")


class _Problem:
    """−log posterior of the free quantities in the unconstrained coordinate u (module docstring),
    with optional per-sample weights (the bootstrap's subject counts)."""

    def __init__(self, result: FitResult, samples: Samples, subject, protocol):
        st = result.structure
        self.free = [q.name for q in st.free_quantities]
        self.bounds = [tuple(map(float, result.bounds[n])) for n in self.free]
        fixed = {k: v for k, v in result.values.items() if k not in self.free}
        self.conds = st.conditions
        missing = [c for c in self.conds if not samples.keys_of(c)]
        if missing:
            raise InputError(f"{samples.source}: no raw samples for condition {missing[0]!r}")
        #: the segments (one noise SD each) in order: keys, their (condition index, channel), sample ranges
        self.keys = [k for c in self.conds for k in samples.keys_of(c)]
        where = [(self.conds.index(samples.condition_of(k)), samples.data[k][0]) for k in self.keys]
        self.segments, ts, ys, subj, scales = [], [], [], [], []
        start = 0
        for k in self.keys:
            _, t, y, _, s = samples.data[k]
            self.segments.append((start, start + t.size))
            start += t.size
            ts.append(t)
            ys.append(y)
            subj.append(s)
            scales.append(np.asarray(samples.scale[k], float) if k in samples.scale else np.ones(t.size))
        self.subject_of = np.concatenate(subj)
        self.weights = np.ones(start)
        grid = np.asarray(st.model.output_times(protocol), float)  # the record's own times (a body record may start before 0)
        seg, free, bounds, model = self.segments, self.free, self.bounds, st.model
        t_all, y_all = np.concatenate(ts), np.concatenate(ys)
        #: each sample's relative noise (1, or a published SD): residuals are in its units
        self.scale = np.concatenate(scales)
        inv_scale = jnp.asarray(1.0 / self.scale)

        def residual(u):
            vals = dict(fixed, **{k: to_bounded(u[..., i], *bounds[i]) for i, k in enumerate(free)})
            y = model.simulate_channels(st.params(vals), subject, protocol)
            parts = [jnp.interp(jnp.asarray(t_all[a:b]), jnp.asarray(grid), y[ch][..., j, :])
                     for (j, ch), (a, b) in zip(where, seg)]
            return (jnp.concatenate(parts, axis=-1) - jnp.asarray(y_all)) * inv_scale

        self.residual = jax.jit(residual)
        self.res_jac = jax.jit(lambda u: (residual(u), jax.jacfwd(residual)(u)))
        self.res_jac_batch = jax.jit(jax.vmap(lambda u: (residual(u), jax.jacfwd(residual)(u))))

    def _per_segment(self, x):  # (..., N) -> (..., n_segments)
        return np.stack([np.sum(x[..., a:b], axis=-1) for a, b in self.segments], axis=-1)

    def objective(self, u, r):
        """−log posterior (up to a constant) at u (..., n) with residuals r (..., N)."""
        n = self._per_segment(np.broadcast_to(self.weights, r.shape))
        rss = np.maximum(self._per_segment(self.weights * r * r), 1e-300)
        nll = np.sum(n / 2 * np.log(rss / n), axis=-1)
        prior = np.sum(np.logaddexp(0, u) + np.logaddexp(0, -u), axis=-1)  # −log σ(u) − log(1−σ(u))
        return nll + prior

    def normal_equations(self, u, r, J):
        """Gradient and Gauss–Newton precision of the objective at u (single point or batch)."""
        w = np.broadcast_to(self.weights, r.shape)
        n = self._per_segment(w)
        rss = np.maximum(self._per_segment(w * r * r), 1e-300)
        inv_var = n / rss  # 1/σ_c²
        ws = w * np.concatenate([np.repeat(inv_var[..., k:k + 1], b - a, axis=-1)
                                 for k, (a, b) in enumerate(self.segments)], axis=-1)
        s = 1 / (1 + np.exp(-u))
        g = np.einsum("...i,...ij->...j", ws * r, J) + (2 * s - 1)
        H = np.einsum("...i,...ij,...ik->...jk", ws, J, J)
        H = H + np.einsum("...j,jk->...jk", 2 * s * (1 - s), np.eye(u.shape[-1]))
        return g, H


def _lm(prob: _Problem, u0: np.ndarray, *, mask: np.ndarray | None = None, max_iter: int = 60, batch: bool = False,
        at_u0: tuple | None = None):
    """Levenberg–Marquardt on the objective from u0 ((n,), or (B, n) with ``batch``); coordinates
    where ``mask`` is False stay fixed; ``at_u0`` = (r, J) already computed at u0 (batch only) saves
    the first simulation; ``mask`` may be (B, n), a mask per row (profiles of several coordinates in
    one batch). Returns u, objective, iterations, converged, r, J."""
    u = np.array(u0, dtype=float)
    if not batch:
        u = u[None]
    B, n = u.shape
    mask = np.ones(n, bool) if mask is None else np.asarray(mask, bool)
    mask = np.broadcast_to(mask, (B, n))
    f = prob.res_jac_batch if batch else (lambda x: tuple(a[None] for a in prob.res_jac(x[0])))

    def evaluate(x):
        r, J = (np.array(a) for a in f(jnp.asarray(x)))
        return r, J, prob.objective(x, r)

    def masked_normal_equations(u, r, J):  # fixed coordinates: no gradient, identity rows and columns
        g, H = prob.normal_equations(u, r, J)
        return np.where(mask, g, 0.0), np.where(mask[:, :, None] & mask[:, None, :], H, np.eye(n))

    if at_u0 is not None and batch:
        r, J = (np.array(a, dtype=float) for a in at_u0)
        F = prob.objective(u, r)
    else:
        r, J, F = evaluate(u)
    lam = np.full(B, 1e-3)
    done = np.zeros(B, bool)
    it = 0
    for it in range(1, max_iter + 1):
        g, H = masked_normal_equations(u, r, J)
        step = np.zeros_like(u)
        for b in np.flatnonzero(~done):
            # converged when the Newton decrement (the predicted gain) is below 1e-6 in log posterior
            if g[b] @ np.linalg.solve(H[b], g[b]) < 2e-6:
                done[b] = True
                continue
            step[b] = -np.linalg.solve(H[b] + lam[b] * np.diag(np.diag(H[b])), g[b])
        if done.all():
            break
        step = np.clip(step, -2.0, 2.0)  # u is a logit: 2 units move a value a long way
        cand = u + step
        rc, Jc, Fc = evaluate(cand)
        better = (Fc < F) & ~done & np.isfinite(Fc)
        u[better], r[better], J[better], F[better] = cand[better], rc[better], Jc[better], Fc[better]
        lam = np.where(better, np.maximum(lam / 3, 1e-9), np.minimum(lam * 4, 1e9))
        stuck = lam >= 1e9  # no step along the gradient lowers the objective: a kink or noise floor
        done |= stuck
    g, H = masked_normal_equations(u, r, J)
    converged = np.array([g[b] @ np.linalg.solve(H[b], g[b]) < 2e-4 for b in range(B)])
    if batch:
        return u, F, it, converged, r, J
    return u[0], float(F[0]), it, bool(converged[0]), r[0], J[0]


def laplace(result: FitResult, samples: Samples, *, subject=None, protocol=None, level: float = LEVEL,
            profile_points: int = 17, bootstrap: int = 0, seed: int = 0) -> Uncertainty:
    """Intervals for the free quantities of ``result`` from the raw ``samples`` its references were
    built from (module docstring): Laplace at the MAP of the stated likelihood and prior, profile
    likelihoods for each member of a correlated pair (``profile_points`` re-fits each; 0 skips the
    profiles, for callers that use only the MAP, the noise level and the Laplace intervals), and with
    ``bootstrap`` > 0 that many subject resamples (``seed``)."""
    if not (isinstance(level, float) and 0 < level < 1):
        raise InputError(f"level={level!r} must lie between 0 and 1")
    if not (isinstance(profile_points, numbers.Integral) and not isinstance(profile_points, bool)
            and (profile_points == 0 or profile_points >= 3)):
        raise InputError(f"profile_points={profile_points!r} must be 0 (no profiles) or an integer >= 3")
    if not (isinstance(bootstrap, int) and 0 <= bootstrap <= MAX_BOOTSTRAP):
        raise InputError(f"bootstrap={bootstrap!r} must be an integer from 0 to {MAX_BOOTSTRAP}")
    if bootstrap:
        subjects = {int(x) for d in samples.data.values() for x in np.unique(d[4])}
        if len(subjects) < 2:
            raise InputError(f"a subject bootstrap needs at least 2 subjects (the data have {len(subjects)})")
    model = result.structure.model
    subject = model.default_subject if subject is None else subject
    protocol = model.default_protocol if protocol is None else protocol
    from scipy.stats import chi2 as _chi2, norm  # deferred: SciPy submodule, slow to import

    z = float(norm.ppf((1 + level) / 2))
    chi2 = float(_chi2.ppf(level, 1))
    with precision.analysis():
        prob = _Problem(result, samples, subject, protocol)
        free, bounds = prob.free, prob.bounds
        u0 = _unconstrained(result.values, free, bounds)
        F0 = float(prob.objective(u0, np.asarray(prob.residual(jnp.asarray(u0)))))
        u, F, iters, converged, r, J = _lm(prob, u0)
        if not (np.isfinite(r).all() and np.isfinite(J).all() and np.isfinite(F)):
            raise InputError("the simulated response or its derivatives are not finite at the MAP; "
                             "check the bounds and the data")
        _, H = prob.normal_equations(u, r, J)
        cov = _inverse(H)
        sd = np.sqrt(np.clip(np.diag(cov), 0, None))

        def value(x, i):
            return float(to_bounded(jnp.asarray(x, jnp.float64), *bounds[i]))

        map_values = {k: value(u[i], i) for i, k in enumerate(free)}
        intervals = {k: (value(u[i] - z * sd[i], i), value(u[i] + z * sd[i], i)) for i, k in enumerate(free)}
        undetermined = [k for i, k in enumerate(free) if _share(intervals[k], bounds[i]) > UNDETERMINED_SHARE]
        d = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
        corr = cov / np.outer(d, d)
        pairs = [{"a": free[i], "b": free[j], "correlation": float(corr[i, j])}
                 for i in range(len(free)) for j in range(i + 1, len(free)) if abs(corr[i, j]) > CORRELATED]
        units = {q.name: q.unit for q in result.structure.quantities}
        combos = {}
        for p in pairs:
            if units[p["a"]] != units[p["b"]]:
                continue
            grad = np.zeros(len(free))  # delta method for the sum of the two physical values
            for name in (p["a"], p["b"]):
                i = free.index(name)
                grad[i] = float(jax.grad(lambda x, i=i: to_bounded(x, *bounds[i]))(jnp.asarray(u[i], jnp.float64)))
            val = map_values[p["a"]] + map_values[p["b"]]
            s = math.sqrt(max(float(grad @ cov @ grad), 0.0))
            lo = max(val - z * s, sum(bounds[free.index(n)][0] for n in (p["a"], p["b"])))
            hi = min(val + z * s, sum(bounds[free.index(n)][1] for n in (p["a"], p["b"])))
            combos[f"{p['a']}+{p['b']}"] = {"value": val, "interval": (lo, hi), "unit": units[p["a"]]}
        names = sorted({p[k] for p in pairs for k in ("a", "b")}, key=free.index)
        profiles = {}
        if profile_points and names:
            by_coord = _profiles(prob, u, F, [free.index(n) for n in names], sd, profile_points, chi2, bounds)
            profiles = {n: by_coord[free.index(n)] for n in names}
        noise_sd = {k: float(math.sqrt(np.mean(r[a:b] ** 2))) for k, (a, b) in zip(prob.keys, prob.segments)}
        lag1 = {k: _lag1(r[a:b], samples.data[k][3], samples.data[k][1]) for k, (a, b) in zip(prob.keys, prob.segments)}
        boot = _bootstrap(prob, u, bootstrap, seed, level, value) if bootstrap else None
    warns = []
    if not converged:
        warns.append(f"the MAP search stopped after {iters} iterations without converging; the intervals are approximate")
    if undetermined:
        warns.append(f"not determined by the data ({level:.0%} interval over half the bound range): " + ", ".join(undetermined))
    worst = _max_finite(lag1.values())
    if worst > AUTOCORRELATED:
        warns.append(f"residuals are autocorrelated within traces (lag-1 up to {worst:.2f}): the samples are not "
                     "independent, so the Laplace intervals are too narrow"
                     + ("; see the subject bootstrap" if boot else "; a subject bootstrap (--bootstrap N) measures "
                        "the spread from the choice of people"))
    shaky = [k for k, pr in profiles.items() if pr["unconverged"]]
    if shaky:
        warns.append("profile points whose re-fit did not converge (their intervals may be too narrow): "
                     + ", ".join(f"{k} ({len(profiles[k]['unconverged'])})" for k in shaky))
    if boot and boot["failed"]:
        warns.append(f"{boot['failed']} of {boot['resamples']} bootstrap refits did not converge (kept)")
    return Uncertainty(
        level=level, map_values=map_values, intervals=intervals,
        sd_unconstrained={k: float(sd[i]) for i, k in enumerate(free)}, undetermined=undetermined,
        correlated=pairs, combinations=combos, profiles=profiles, noise_sd=noise_sd,
        n_samples={k: int(b - a) for k, (a, b) in zip(prob.keys, prob.segments)},
        residual_lag1_autocorrelation=lag1, map_iterations=iters, map_converged=converged,
        log_posterior_gain=float(F0 - F), bootstrap=boot, warnings=warns, u_map=u, covariance=cov,
        relative_noise={k: float(np.sum(np.log(prob.scale[a:b]))) for k, (a, b) in zip(prob.keys, prob.segments)
                        if k in samples.scale})


def _bootstrap(prob: _Problem, u_map, n, seed, level, value):
    """Percentile intervals of the MAP over ``n`` resamples of the subjects (with replacement)."""
    subjects = np.unique(prob.subject_of)  # >= 2, checked by laplace()
    rng = np.random.default_rng(seed)
    counts = np.stack([np.bincount(rng.integers(0, subjects.size, subjects.size), minlength=subjects.size)
                       for _ in range(n)])  # (n, n_subjects)
    index = np.searchsorted(subjects, prob.subject_of)
    weights = counts[:, index].astype(float)  # (n, N)
    # a resample that drops every sample of a condition cannot happen (each subject has all of them),
    # but a condition some subjects lack could be emptied: keep such resamples out
    ok = np.all(prob._per_segment(weights) > 0, axis=1)
    weights = weights[ok]
    base = prob.weights
    prob.weights = weights
    try:
        ub, _, _, conv, _, _ = _lm(prob, np.repeat(u_map[None], len(weights), axis=0), batch=True, max_iter=100)
    finally:
        prob.weights = base
    q = [(1 - level) / 2 * 100, (1 + level) / 2 * 100]
    return {
        "resamples": int(len(weights)), "subjects": int(subjects.size), "seed": int(seed),
        "intervals": {k: [value(x, i) for x in np.percentile(ub[:, i], q)] for i, k in enumerate(prob.free)},
        "failed": int((~conv).sum()),
    }


def _profiles(prob: _Problem, u_map, F_map, coords, sd, points, chi2, bounds) -> dict[int, dict]:
    """Profiles of −log posterior along each coordinate in ``coords`` (the others re-optimised), and
    their intervals: every coordinate's grid points in one batched Levenberg–Marquardt run."""
    grids, starts, masks = {}, [], []
    for i in coords:
        span = 4.0 * max(sd[i], 0.05)
        grids[i] = u_map[i] + np.linspace(-span, span, points)
        start = np.repeat(u_map[None], points, axis=0)
        start[:, i] = grids[i]
        mask = np.ones((points, u_map.size), bool)
        mask[:, i] = False
        starts.append(start)
        masks.append(mask)
    _, F, _, conv, *_ = _lm(prob, np.concatenate(starts), mask=np.concatenate(masks), batch=True, max_iter=60)
    out = {}
    for k, i in enumerate(coords):
        rows = slice(k * points, (k + 1) * points)
        grid = grids[i]
        delta = 2 * (np.asarray(F[rows]) - F_map)
        lo = _crossing(grid, delta, chi2, side=-1, centre=points // 2)
        hi = _crossing(grid, delta, chi2, side=+1, centre=points // 2)

        def val(x, i=i):
            return float(to_bounded(jnp.asarray(x, jnp.float64), *bounds[i]))

        out[i] = {"grid": [val(x) for x in grid], "delta_2nll": [float(x) for x in delta],
                  "interval": [val(lo[0]), val(hi[0])], "open": [lo[1], hi[1]],
                  "unconverged": [int(j) for j in np.flatnonzero(~np.asarray(conv[rows]))]}  # grid indices
    return out


def _crossing(grid, delta, level, side, centre):
    """The grid coordinate where delta first rises through ``level`` going from the centre to one
    side (linear interpolation); (end of grid, True) when it never does."""
    idx = range(centre, len(grid)) if side > 0 else range(centre, -1, -1)
    prev = None
    for k in idx:
        if prev is not None and delta[k] >= level > delta[prev]:
            f = (level - delta[prev]) / (delta[k] - delta[prev])
            return float(grid[prev] + f * (grid[k] - grid[prev])), False
        prev = k
    return float(grid[prev]), True


def _share(interval, b):
    lo, hi = b
    a, c = interval
    if lo > 0:
        return (math.log(c) - math.log(a)) / (math.log(hi) - math.log(lo))
    return (c - a) / (hi - lo)


def _unconstrained(values: Mapping[str, float], names, bounds) -> np.ndarray:
    """u of the named ``values``, a value on a bound moved in by 1e-6 of its range (where u is finite)."""
    return np.array([to_unconstrained(np.clip(values[k], *_inset(*b, frac=1e-6)), *b) for k, b in zip(names, bounds)])


def _inverse(H):
    w, V = np.linalg.eigh((H + H.T) / 2)
    w = np.maximum(w, 1e-12 * max(w.max(), 1e-300))
    return (V / w) @ V.T


def predictive_nll(result: FitResult, values: Mapping[str, float], samples: Samples, noise_sd: Mapping[str, float], *,
                   subject=None, protocol=None) -> dict[str, float]:
    """Mean negative log predictive density per sample, {segment: nats}, of ``samples`` (e.g.
    held-out trials) under the likelihood of the module docstring at the free ``values`` of
    ``result``'s structure with the given noise SDs per segment (e.g. from the fit on the other trials)."""
    model = result.structure.model
    subject = model.default_subject if subject is None else subject
    protocol = model.default_protocol if protocol is None else protocol
    with precision.analysis():
        prob = _Problem(result, samples, subject, protocol)
        u = _unconstrained(values, prob.free, prob.bounds)
        r = np.asarray(prob.residual(jnp.asarray(u)))
    out = {}
    for k, (a, b) in zip(prob.keys, prob.segments):
        s2 = float(noise_sd[k]) ** 2  # r is in units of each sample's relative noise (prob.scale)
        out[k] = float(np.mean(0.5 * math.log(2 * math.pi * s2) + np.log(prob.scale[a:b]) + r[a:b] ** 2 / (2 * s2)))
    return out
