"""A hierarchical inter-subject fit: per-subject parameters drawn from a population (docs/fitting.md).

Model. Every subject s has its own free quantities of the fit's structure; in the fit's
unconstrained coordinate u (log-logistic within the bounds for quantities with a positive lower
bound, logistic otherwise: :mod:`jaxelbow.fit.transforms`) they are drawn from a population
Normal, u_s ~ N(μ, diag(τ²)): log-normal-like for the dampings and factors, logit-normal within the
bounds for the latencies and gains. The subject's raw samples (every trial, every condition, at
the recorded times, simulated with the subject's own anthropometry) carry Gaussian noise with one
SD per condition, shared by the subjects. The structure (shared parameters, the relaxed factor
and so on) is the fit's, applied per subject.

Estimation. The population mean μ, spreads τ and noise SDs maximise the marginal likelihood with
the subject parameters integrated out by a Laplace approximation, found by EM (the Laplace-EM of
nonlinear mixed-effects software): the E-step finds each subject's conditional mode û_s and
covariance C_s (Levenberg–Marquardt from the last step's modes, at most 8 iterations per step;
Gauss–Newton precision JᵀWJ + Ω⁻¹; all subjects one batch);
the M-step sets μ = mean û_s, τ² = mean[(û_s − μ)² + diag C_s] and σ_c² = [RSS_c + tr(J C Jᵀ)_c]/N_c.
Where a spread heads to zero (people do not differ in that quantity, or their data cannot say),
plain EM crawls: τ shrinks by a nearly constant factor per step and μ keeps moving with it. So the
steps are accelerated by SQUAREM (Varadhan & Roland 2008, scheme S3, in μ, log τ and log 1/σ_c²:
two EM steps, an extrapolation along them, an EM step from there). It stops when one EM step
changes μ and τ by less than ``tol`` = 1e-5 (in u). On the 30-subject recovery data of
tests/test_hierarchical.py plain EM stopped at a 1e-3 change after 82 steps with the stiffness and
K_i medians outside their intervals, and at 1e-5 had not stopped after 1 500 steps; accelerated, it
stops at 1e-5 in about 250 (docs/fitting.md).

Intervals (stated approximations). A subject's value: û_s ± z √C_s,jj. The population mean:
μ ± t_{S−1} (Σ 1/(τ² + v_s))^(−1/2), with v_s the variances of the independent per-subject
estimates (the random-effects weights of a meta-analysis: wide where a subject's own data do not
determine the quantity). The spread: from χ²_{S−1} (τ² is the maximum-likelihood estimate, divisor S),
[τ √(S/χ²_{0.975}), τ √(S/χ²_{0.025})],
when the subjects' own data carry at least half of τ² (1 − mean C_s,jj / τ² ≥ 0.5); otherwise τ is
mostly the prior's and the interval is reported as (0, open). A quantity with an open spread, or a
mean interval over half the bound range in the search coordinate, is flagged "not determined".
All values are shown in physical units through the bounds; τ stays in u.

Start: every subject fitted on its own (the fit's flat prior on the bounds) three times, the noise
SDs re-estimated from those fits' residuals after each round (a first guess from the pooled values); μ and τ start at the mean and SD (at least
0.1) of these independent estimates.

Shrinkage. Beside it, every subject is fitted on its own again (the same likelihood with the fit's
flat prior on the bounds and the population fit's noise SDs). For each quantity the table gives the spread
of the independent estimates over subjects and of the hierarchical ones: where a subject's own
data determine a value, the two agree; where they do not, the hierarchical estimates are pulled to
the population mean.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from .. import precision
from .._io import progress as progress_bar, write_csv
from ..errors import InputError, check_nonnegative, check_positive
from ..formats.dataset import ResponseSet, condition_corridors
from ..models.elbow.anthropometry import Subject, load_subjects
from ..models.elbow.model import ELBOW
from ..models.elbow.protocol import Protocol
from ..structure import make_structure
from ..synth.pid import _video
from .optimize import FitResult
from .report import _columns, provenance
from .transforms import to_bounded
from .uncertainty import LEVEL, _lm, _unconstrained, samples_from_responses

__all__ = ["population_fit_record", "format_population_table", "predicted_population", "write_subjects_csv", "Hierarchical", "hierarchical_fit", "hierarchical_fit_samples", "population_volunteers"]


@dataclass
class Hierarchical:
    """The result of :func:`hierarchical_fit` (SI; u = the fit's unconstrained coordinate)."""

    names: list
    units: dict
    bounds: dict
    subjects: list
    mean: dict  # population median in physical units (to_bounded(μ))
    mean_interval: dict
    spread_u: dict  # τ
    spread_interval_u: dict
    range68: dict  # to_bounded(μ ± τ): the middle 68 % of the population
    subject_values: dict  # {subject: {name: value}}
    subject_intervals: dict
    independent_values: dict
    independent_intervals: dict
    independent_spread_u: dict  # SD over subjects of the independent estimates in u
    hierarchical_spread_u: dict  # SD over subjects of the hierarchical estimates in u
    noise_sd: dict
    undetermined: list  # quantities whose population mean or spread the data do not determine
    mean_undetermined: list  # ... whose mean interval spans over half the bound range (search coordinate)
    spread_undetermined: list  # ... whose spread is mostly the prior's (interval open)
    iterations: int
    converged: bool
    level: float
    mu_u: np.ndarray = field(repr=False)
    tau_u: np.ndarray = field(repr=False)
    warnings: list = field(default_factory=list)
    extrapolations_rejected: int = 0  # SQUAREM extrapolations that failed (the fit went on from the second plain step)

    def to_dict(self) -> dict:
        def num(d):
            return {k: ([None if x is None else float(x) for x in v] if isinstance(v, (tuple, list)) else float(v))
                    for k, v in d.items()}

        return {
            "method": "Laplace-EM: per-subject parameters u_s ~ N(mu, diag(tau^2)) in the fit's unconstrained "
                      "coordinates, marginal likelihood by Laplace, EM accelerated by SQUAREM; intervals: subject mode +/- z sqrt(C); mean "
                      "+/- t (sum 1/(tau^2 + v_s))^-1/2 with v_s the independent estimates' variances; spread "
                      "tau sqrt(S/chi2(S-1)) where the data carry >= half of tau^2, else (0, open)",
            "level": self.level, "iterations": self.iterations, "converged": self.converged,
            "extrapolations_rejected": self.extrapolations_rejected,
            "subjects": [int(s) for s in self.subjects], "units": dict(self.units),
            "population_mean": num(self.mean), "population_mean_interval": num(self.mean_interval),
            "population_spread_u": num(self.spread_u), "population_spread_interval_u": num(self.spread_interval_u),
            "population_range68": num(self.range68), "undetermined": list(self.undetermined),
            "mean_undetermined": list(self.mean_undetermined), "spread_undetermined": list(self.spread_undetermined),
            "subject_values": {str(s): num(v) for s, v in self.subject_values.items()},
            "subject_intervals": {str(s): num(v) for s, v in self.subject_intervals.items()},
            "independent_values": {str(s): num(v) for s, v in self.independent_values.items()},
            "independent_intervals": {str(s): num(v) for s, v in self.independent_intervals.items()},
            "independent_spread_u": num(self.independent_spread_u),
            "hierarchical_spread_u": num(self.hierarchical_spread_u),
            # per segment in the SI unit of its channel (the elbow: per condition, m; the body: per condition
            # and channel, "condition/channel": m, rad or N)
            ("noise_sd_m" if all("/" not in k for k in self.noise_sd) else "noise_sd"): num(self.noise_sd),
            "warnings": list(self.warnings),
        }


class _SubjectsProblem:
    """The per-subject likelihood of every subject at once (batch = subjects), duck-typed for
    :func:`jaxelbow.fit.uncertainty._lm`: residuals on padded per-subject samples, a Gaussian
    population prior (or the flat prior on the bounds with ``population=None``)."""

    def __init__(self, result: FitResult, samples, subjects: Mapping, protocol):
        st = result.structure
        self.free = [q.name for q in st.free_quantities]
        self.bounds = [tuple(map(float, result.bounds[n])) for n in self.free]
        fixed = {k: v for k, v in result.values.items() if k not in self.free}
        conds = list(st.conditions)
        if samples.scale:
            raise InputError(f"{samples.source}: a population fit takes the subjects' own tests, not mean ± SD corridors")
        #: the segments (one noise SD each, shared by the subjects): keys and (condition index, channel)
        self.keys = [k for c in conds for k in samples.keys_of(c)]
        where = [(conds.index(samples.condition_of(k)), samples.data[k][0]) for k in self.keys]
        ids = sorted({int(s) for k in self.keys for s in samples.data[k][4]})
        missing = [s for s in ids if s not in subjects]
        if missing:
            raise InputError(f"subject {missing[0]} of the data has no anthropometry")
        self.ids = ids
        per = []
        for s in ids:
            t, y, ci = [], [], []
            for j, k in enumerate(self.keys):
                _, tc, yc, _, sc = samples.data[k]
                keep = sc == s
                t.append(tc[keep])
                y.append(yc[keep])
                ci.append(np.full(int(keep.sum()), j))
            per.append(tuple(np.concatenate(a) for a in (t, y, ci)))
        n_max = max(p[0].size for p in per)
        S = len(ids)
        self.t = np.zeros((S, n_max))
        self.y = np.zeros((S, n_max))
        self.ci = np.zeros((S, n_max), int)
        self.w = np.zeros((S, n_max))
        for k, (t, y, ci) in enumerate(per):
            n = t.size
            self.t[k, :n], self.y[k, :n], self.ci[k, :n], self.w[k, :n] = t, y, ci, 1.0
            self.t[k, n:] = t[-1] if n else 0.0
        self.onehot = np.stack([(self.ci == j) & (self.w > 0) for j in range(len(self.keys))], -1).astype(float)
        self.n_per_condition = self.onehot.sum((0, 1))  # per segment
        first = subjects[ids[0]]
        subj = type(first)(*(jnp.asarray([float(getattr(subjects[s], f)) for s in ids]) for f in first._fields))
        grid = jnp.asarray(np.asarray(st.model.output_times(protocol), float))  # a record may start before 0
        free, bounds, model = self.free, self.bounds, st.model

        def residual(u, sj, t, y, ci):
            vals = dict(fixed, **{k: to_bounded(u[i], *bounds[i]) for i, k in enumerate(free)})
            sim = model.simulate_channels(st.params(vals), sj, protocol)
            rows = jnp.stack([jnp.interp(t, grid, sim[ch][j]) for j, ch in where])
            return jnp.take_along_axis(rows, ci[None, :], axis=0)[0] - y

        def one(u, sj, t, y, ci):
            return residual(u, sj, t, y, ci), jax.jacfwd(residual)(u, sj, t, y, ci)

        data = (subj, jnp.asarray(self.t), jnp.asarray(self.y), jnp.asarray(self.ci))
        batched = jax.jit(jax.vmap(one))
        self.res_jac_batch = lambda u: batched(u, *data)
        self.inv_var = np.ones(len(self.keys))
        self.population = None  # (mu, tau) or None for the flat prior

    def _ws(self):
        return self.w * (self.onehot @ self.inv_var)

    def objective(self, u, r):
        F = 0.5 * np.sum(self._ws() * r * r, axis=-1)
        if self.population is None:
            return F + np.sum(np.logaddexp(0, u) + np.logaddexp(0, -u), axis=-1)
        mu, tau = self.population
        return F + 0.5 * np.sum(((u - mu) / tau) ** 2, axis=-1)

    def normal_equations(self, u, r, J):
        ws = self._ws()
        g = np.einsum("bi,bi,bij->bj", ws, r, J)
        H = np.einsum("bi,bij,bik->bjk", ws, J, J)
        n = u.shape[-1]
        if self.population is None:
            s = 1 / (1 + np.exp(-u))
            return g + (2 * s - 1), H + np.einsum("bj,jk->bjk", 2 * s * (1 - s), np.eye(n))
        mu, tau = self.population
        return g + (u - mu) / tau ** 2, H + np.diag(1 / tau ** 2)[None]


def hierarchical_fit(result: FitResult, responses, references: Mapping, subjects: Mapping | None = None, *,
                     protocol=None, level: float = LEVEL, max_iter: int = 500, tol: float = 1e-5,
                     progress: bool = True) -> Hierarchical:
    """Fit the population model (module docstring) to every subject of the elbow's ``responses``
    (a :class:`jaxelbow.formats.dataset.ResponseSet`), starting from the pooled fit ``result`` (its
    structure, bounds and values). ``subjects``: {id: Subject} (default Table 1). Needs at least 2
    subjects. :func:`hierarchical_fit_samples` is the same fit of any model's samples."""

    samples = samples_from_responses(responses, {c: references[c] for c in result.structure.conditions})
    return hierarchical_fit_samples(result, samples, dict(load_subjects() if subjects is None else subjects),
                                    protocol=protocol, level=level, max_iter=max_iter, tol=tol, progress=progress)


def hierarchical_fit_samples(result: FitResult, samples, subjects: Mapping, *, protocol=None, level: float = LEVEL,
                             max_iter: int = 500, tol: float = 1e-5, progress: bool = True) -> Hierarchical:
    """The population model (module docstring) fitted to raw ``samples`` of several subjects
    (:class:`jaxelbow.fit.uncertainty.Samples`, one noise SD per segment: a condition, or a condition
    and channel), each simulated with its own anthropometry ``subjects`` = {id: the model's
    Subject}, starting from the pooled fit ``result``. Needs at least 2 subjects."""
    from scipy.stats import (  # deferred: SciPy submodule, slow to import
        chi2,
        norm,
        t as student,  # deferred: SciPy submodule, slow to import
    )

    if not (isinstance(level, float) and 0 < level < 1):
        raise InputError(f"level={level!r} must lie between 0 and 1")
    if not (isinstance(max_iter, int) and max_iter >= 1):
        raise InputError(f"max_iter={max_iter!r} must be an integer >= 1")
    if not (isinstance(tol, (int, float)) and not isinstance(tol, bool) and 0 < tol < math.inf):
        raise InputError(f"tol={tol!r} must be a positive number")
    ids = sorted({int(s) for d in samples.data.values() for s in d[4]})
    if len(ids) < 2:
        raise InputError(f"{samples.source}: a population fit needs at least 2 subjects (the data have {len(ids)})")
    subjects = dict(subjects)
    model = result.structure.model
    protocol = model.default_protocol if protocol is None else protocol
    with precision.analysis():
        prob = _SubjectsProblem(result, samples, subjects, protocol)
        names, bnds = prob.free, prob.bounds
        S = len(prob.ids)
        u_pool = _unconstrained(result.values, names, bnds)
        u = np.tile(u_pool, (S, 1))
        # independent per-subject fits (flat prior); the noise SDs re-estimated from their residuals
        # (the pooled fit's residuals hold the differences between people, far above the noise)
        def noise_from(r):
            rss = np.einsum("si,sic->c", prob.w * r * r, prob.onehot)
            prob.inv_var = prob.n_per_condition / np.maximum(rss, 1e-300)

        u_ind = u
        # residuals and Jacobians at the current points (they do not depend on μ, τ or σ_c), carried
        # from one LM run to the next
        rj = tuple(np.asarray(a) for a in prob.res_jac_batch(jnp.asarray(u_ind)))
        noise_from(rj[0])  # a first guess from the pooled values
        for _ in range(3):
            u_ind, _, _, conv_ind, r, J = _lm(prob, u_ind, batch=True, max_iter=60, at_u0=rj)
            rj = (r, J)
            noise_from(r)
        mu = u_ind.mean(0)
        tau = np.maximum(np.std(u_ind, axis=0), 0.1)
        uh = u_ind.copy()  # rj is at uh
        it = 0
        delta = math.inf
        bar = progress_bar(total=max_iter, desc="population fit", unit="EM step", enabled=progress, leave=False)
        n_mu = len(names)

        def em_step(x):
            """One EM step from x = (μ, log τ, log 1/σ_c²); the conditional modes start where the last
            step left them."""
            nonlocal uh, rj, it
            m, t, iv = x[:n_mu], np.exp(x[n_mu:2 * n_mu]), np.exp(x[2 * n_mu:])
            prob.population, prob.inv_var = (m, t), iv
            # a partial E-step (generalised EM): at most 8 Levenberg–Marquardt iterations from the last
            # modes (on the recovery data of tests/test_hierarchical.py: 72 s instead of 101 s, medians
            # within 0.2 % of 30 iterations'); the modes after the loop get 30
            uh, _, _, _, r, J = _lm(prob, uh, batch=True, max_iter=8, at_u0=rj)
            rj = (r, J)
            _, H = prob.normal_equations(uh, r, J)
            C = _inverse_batch(H)
            m_new = uh.mean(0)
            t_new = np.sqrt(np.maximum(np.mean((uh - m_new) ** 2 + np.diagonal(C, axis1=1, axis2=2), 0), 1e-8))
            tr = np.einsum("sij,sjk,sik->si", J, C, J)  # per sample: J_i C J_iᵀ
            rss = np.einsum("si,sic->c", prob.w * (r * r + tr), prob.onehot)
            iv_new = prob.n_per_condition / np.maximum(rss, 1e-300)
            it += 1
            bar.update(1)
            step = max(np.max(np.abs(m_new - m)), np.max(np.abs(t_new - t)))
            return np.concatenate([m_new, np.log(t_new), np.log(iv_new)]), step

        # EM accelerated by SQUAREM (Varadhan & Roland 2008, scheme S3): two EM steps, an extrapolation
        # along them, one EM step from there; a plain EM step where the extrapolation fails
        x = np.concatenate([mu, np.log(tau), np.log(prob.inv_var)])
        # the extrapolated spreads kept within [1e-4 (the M-step's floor), 10] in u
        lo_x = np.concatenate([np.full(n_mu, -np.inf), np.full(n_mu, math.log(1e-4)), np.full(len(prob.keys), -np.inf)])
        hi_x = np.concatenate([np.full(n_mu, np.inf), np.full(n_mu, math.log(10.0)), np.full(len(prob.keys), np.inf)])
        # no coordinate extrapolated further than 5 beyond the second step (in u and log 1/σ²), a spread
        # no further than a factor e² (a spread that is not zero, extrapolated to the floor, would stay
        # there: EM does not move a spread of zero)
        step_max = np.concatenate([np.full(n_mu, 5.0), np.full(n_mu, 2.0), np.full(len(prob.keys), 5.0)])
        rejected = 0
        try:
            while it < max_iter:
                x1, delta = em_step(x)
                if delta < tol or it >= max_iter or not np.all(np.isfinite(x1)):
                    x = x1
                    break
                x2, delta = em_step(x1)
                if delta < tol or it >= max_iter or not np.all(np.isfinite(x2)):
                    x = x2
                    break
                r_, v_ = x1 - x, x2 - 2 * x1 + x
                nv = float(np.linalg.norm(v_))
                alpha = min(-float(np.linalg.norm(r_)) / nv, -1.0) if nv > 0 else -1.0
                x_ext = np.clip(np.clip(x - 2 * alpha * r_ + alpha ** 2 * v_, x2 - step_max, x2 + step_max), lo_x, hi_x)
                keep = uh.copy(), rj, x2, delta
                try:
                    x_new, delta = em_step(x_ext)
                    ok = bool(np.all(np.isfinite(x_new)) and np.isfinite(delta))
                except np.linalg.LinAlgError:
                    ok = False
                if not ok:  # the extrapolation failed: go on from the second plain step
                    uh, rj, x_new, delta = keep
                    rejected += 1
                x = x_new
                if delta < tol:
                    break
        except np.linalg.LinAlgError:
            raise InputError("the population fit's EM step failed (a singular or non-finite precision); "
                             "check the data and the bounds") from None
        finally:
            bar.close()
        if not np.all(np.isfinite(x)):
            raise InputError("the population fit's EM step gave non-finite values; check the data and the bounds")
        converged = bool(delta < tol)
        mu, tau, prob.inv_var = x[:n_mu], np.exp(x[n_mu:2 * n_mu]), np.exp(x[2 * n_mu:])
        prob.population = (mu, tau)
        try:
            uh, _, _, conv_h, r, J = _lm(prob, uh, batch=True, max_iter=30, at_u0=rj)
            _, H = prob.normal_equations(uh, r, J)
            C = _inverse_batch(H)
            # the independent fits again at the population fit's noise SDs, for the comparison and the
            # intervals of the population mean and spread
            prob.population = None
            u_ind, _, _, conv_ind, r_ind, J_ind = _lm(prob, u_ind, batch=True, max_iter=60)
            _, H_ind = prob.normal_equations(u_ind, r_ind, J_ind)
            C_ind = _inverse_batch(H_ind)
        except np.linalg.LinAlgError:
            raise InputError("the population fit's posterior precision is singular at its end point; "
                             "check the data and the bounds") from None

    z = float(norm.ppf((1 + level) / 2))
    tq = float(student.ppf((1 + level) / 2, S - 1))
    lo_c, hi_c = float(chi2.ppf((1 - level) / 2, S - 1)), float(chi2.ppf((1 + level) / 2, S - 1))
    v_ind = np.diagonal(C_ind, axis1=1, axis2=2)
    # the share of tau^2 that the subjects' own data carry (1 - mean posterior variance / tau^2)
    info = 1 - np.mean(np.diagonal(C, axis1=1, axis2=2), 0) / tau ** 2
    mean_u, spread_u = [], []
    for j in range(len(names)):
        w = 1 / (tau[j] ** 2 + v_ind[:, j])
        se = 1 / math.sqrt(w.sum())
        mean_u.append((mu[j] - tq * se, mu[j] + tq * se))
        if info[j] >= 0.5:
            # tau^2 is the ML (divisor S) estimate: S tau^2 / tau_true^2 ~ chi2(S - 1)
            spread_u.append((float(tau[j] * math.sqrt(S / hi_c)), float(tau[j] * math.sqrt(S / lo_c))))
        else:  # the spread is mostly the prior's: the data cannot say how much people differ
            spread_u.append((0.0, None))
    def phys(x, j):  # to_bounded in float64 (outside the x64 block jnp would round to float32)
        lo, hi = bnds[j]
        sg = _sig(float(x))
        return math.exp(math.log(lo) + (math.log(hi) - math.log(lo)) * sg) if lo > 0 else lo + (hi - lo) * sg

    units = {q.name: q.unit for q in result.structure.free_quantities}
    out = Hierarchical(
        names=names, units=units, bounds={k: b for k, b in zip(names, bnds)}, subjects=prob.ids,
        mean={k: phys(mu[j], j) for j, k in enumerate(names)},
        mean_interval={k: (phys(mean_u[j][0], j), phys(mean_u[j][1], j)) for j, k in enumerate(names)},
        spread_u={k: float(tau[j]) for j, k in enumerate(names)},
        spread_interval_u={k: spread_u[j] for j, k in enumerate(names)},
        undetermined=[k for j, k in enumerate(names)
                      if _sig(mean_u[j][1]) - _sig(mean_u[j][0]) > 0.5 or spread_u[j][1] is None],
        mean_undetermined=[k for j, k in enumerate(names) if _sig(mean_u[j][1]) - _sig(mean_u[j][0]) > 0.5],
        spread_undetermined=[k for j, k in enumerate(names) if spread_u[j][1] is None],
        range68={k: (phys(mu[j] - tau[j], j), phys(mu[j] + tau[j], j)) for j, k in enumerate(names)},
        subject_values={s: {k: phys(uh[i, j], j) for j, k in enumerate(names)} for i, s in enumerate(prob.ids)},
        subject_intervals={s: {k: (phys(uh[i, j] - z * math.sqrt(C[i, j, j]), j),
                                   phys(uh[i, j] + z * math.sqrt(C[i, j, j]), j)) for j, k in enumerate(names)}
                           for i, s in enumerate(prob.ids)},
        independent_values={s: {k: phys(u_ind[i, j], j) for j, k in enumerate(names)} for i, s in enumerate(prob.ids)},
        independent_intervals={s: {k: (phys(u_ind[i, j] - z * math.sqrt(C_ind[i, j, j]), j),
                                       phys(u_ind[i, j] + z * math.sqrt(C_ind[i, j, j]), j)) for j, k in enumerate(names)}
                               for i, s in enumerate(prob.ids)},
        independent_spread_u={k: float(np.std(u_ind[:, j], ddof=1)) for j, k in enumerate(names)},
        hierarchical_spread_u={k: float(np.std(uh[:, j], ddof=1)) for j, k in enumerate(names)},
        noise_sd={c: float(1 / math.sqrt(v)) for c, v in zip(prob.keys, prob.inv_var)},
        iterations=it, converged=converged, level=level, mu_u=mu, tau_u=tau, extrapolations_rejected=rejected,
    )
    if not converged:
        out.warnings.append(f"the population fit did not converge in {max_iter} EM steps (last change {delta:.2g})")
    bad = [s for s, ok in zip(prob.ids, conv_h) if not ok]
    if bad:
        out.warnings.append(f"the conditional modes of subject(s) {', '.join(map(str, bad))} did not converge")
    bad = [s for s, ok in zip(prob.ids, conv_ind) if not ok]
    if bad:
        out.warnings.append(f"the independent fits of subject(s) {', '.join(map(str, bad))} did not converge")
    return out


def _inverse_batch(H):
    """Inverse of each symmetric precision in a (B, n, n) batch, eigenvalues floored (as
    :func:`jaxelbow.fit.uncertainty._inverse`): a flat direction gets a large, finite variance."""
    w, V = np.linalg.eigh((H + np.swapaxes(H, -1, -2)) / 2)
    w = np.maximum(w, 1e-12 * np.maximum(w.max(-1, keepdims=True), 1e-300))
    return (V / w[..., None, :]) @ np.swapaxes(V, -1, -2)


def _sig(u: float) -> float:
    return 1 / (1 + math.exp(-u))


def population_volunteers(mean: Mapping[str, float], spread_u: Mapping[str, float], *, structure: str = "paper",
                          n_subjects: int = 30, n_trials: int = 2, noise_sd: float = 0.0015, seed: int = 0,
                          conditions=None, frame_rate: float = 30.0, sim_dt: float = 0.001):
    """SYNTHETIC responses from the hierarchical model itself: per subject u_s = u(mean) + spread_u · z
    (z standard normal, in the structure's unconstrained coordinates and default bounds), the
    structure's PID model, the average subject, 30 frames/s video with noise. The recovery case
    for :func:`hierarchical_fit` (pass it ``subjects={s: AVERAGE_SUBJECT for s in values}``: these
    subjects are not Table 1's). Returns (ResponseSet, {subject: values})."""

    for name, n in (("n_subjects", n_subjects), ("n_trials", n_trials)):
        if not (isinstance(n, int) and n >= 1):
            raise InputError(f"{name}={n!r} must be an integer >= 1")
    check_nonnegative("noise_sd", noise_sd)
    check_positive("frame_rate", frame_rate)

    st = make_structure(ELBOW, structure)
    conds = list(st.conditions if conditions is None else conditions)
    free = [q for q in st.free_quantities]
    names = [q.name for q in free]
    unknown = [k for k in (*mean, *spread_u) if k not in names]
    if unknown:
        raise InputError(f"{unknown[0]!r} is not a free quantity of the {structure!r} structure")
    orphan = [k for k in spread_u if k not in mean]
    if orphan:
        raise InputError(f"spread_u[{orphan[0]!r}] has no mean value")
    bad = [c for c in conds if c not in st.conditions]
    if bad:
        raise InputError(f"unknown condition {bad[0]!r}; valid: {', '.join(st.conditions)}")
    bounds = {q.name: tuple(map(float, q.bounds)) for q in free}
    rng = np.random.default_rng(seed)
    duration = round(math.ceil((1.0 + 2.0 / frame_rate) * 10) / 10, 6)
    protocol = Protocol(duration=duration, dt=sim_dt, output_dt=sim_dt)
    values = {}
    traces = {}
    with precision.analysis():
        for s in range(1, n_subjects + 1):
            v = {}
            for k in mean:
                u0 = _unconstrained({k: mean[k]}, [k], [bounds[k]])[0]
                v[k] = float(to_bounded(jnp.asarray(u0 + spread_u.get(k, 0.0) * rng.standard_normal()), *bounds[k]))
            values[s] = v
            y = np.asarray(ELBOW.simulate_channels(st.params(v), ELBOW.default_subject, protocol)["hand_y"], float)
            t_sim = np.arange(y.shape[-1]) * sim_dt
            for j, c in enumerate(st.conditions):
                if c not in conds:
                    continue
                for tr in range(1, n_trials + 1):
                    phase = rng.uniform(0, 1 / frame_rate)
                    noise = noise_sd * rng.standard_normal(int(frame_rate * 1.2) + 3)
                    traces[(s, c, tr)] = _video(t_sim, y[j], phase, frame_rate, noise)
    return ResponseSet.from_traces(traces, f"<SYNTHETIC: the {structure} structure's PID model, population>"), values


def write_subjects_csv(path, h, comments, generating=None) -> None:
    """population_fit_subjects.csv: per subject and quantity the hierarchical and the independent
    estimates with their intervals (and, where ``generating`` = {subject: {quantity: value}} is
    given, a ``generating`` column: empty for data that were not generated), atomically."""

    rows = []
    for s in h.subjects:
        for k in h.names:
            lo, hi = h.subject_intervals[s][k]
            ilo, ihi = h.independent_intervals[s][k]
            row = [s, k, f"{h.subject_values[s][k]:.6g}", f"{lo:.6g}", f"{hi:.6g}",
                   f"{h.independent_values[s][k]:.6g}", f"{ilo:.6g}", f"{ihi:.6g}"]
            if generating is not None:
                row.append(f"{generating[s][k]:.6g}" if s in generating else "")
            rows.append(row + [h.units[k]])
    write_csv(path, ["subject", "quantity", "hierarchical", "hierarchical_lo", "hierarchical_hi", "independent",
                     "independent_lo", "independent_hi"] + (["generating"] if generating is not None else []) + ["unit"],
              rows, comments=comments)


def predicted_population(h, pooled, seed, n: int = 200) -> dict:
    """The elbow's predicted population: corridors of ``n`` virtual subjects drawn from the fitted
    population (u ~ N(mu, tau^2); the data subjects' Table 1 anthropometry in turn), {condition:
    {"predicted": Corridor, "subtitle": ...}} (``jaxelbow population --fit``'s figure)."""

    rng = np.random.default_rng(seed)
    st = pooled.structure
    u = h.mu_u + h.tau_u * rng.standard_normal((n, len(h.names)))
    vals = dict(pooled.values)
    for j, k in enumerate(h.names):
        vals[k] = to_bounded(jnp.asarray(u[:, j]), *h.bounds[k])
    subjects = load_subjects()
    ids = [s for s in h.subjects if s in subjects] or sorted(subjects)
    subj = Subject(jnp.asarray([float(subjects[ids[i % len(ids)]].height_m) for i in range(n)])[:, None],
                   jnp.asarray([float(subjects[ids[i % len(ids)]].forearm_hand_kg) for i in range(n)])[:, None])
    protocol = ELBOW.default_protocol
    with precision.analysis():
        y = np.asarray(ELBOW.simulate_channels(st.params(vals), subj, protocol)["hand_y"], float)  # (n, C, T)
    t = np.arange(y.shape[-1]) * protocol.output_dt
    traces = {(i + 1, c, 1): (t, y[i, j]) for i in range(n) for j, c in enumerate(st.conditions)}
    cor = condition_corridors(ResponseSet.from_traces(traces, "<predicted population>"))
    return {c: {"predicted": cor[c][0], "subtitle": "predicted: u ~ N(mu, tau^2) of the population fit"}
            for c in st.conditions}


def format_population_table(h, synthetic: bool, truth=None) -> str:
    """The population fit's text table; ``truth``: the SYNTHETIC demonstration's generating values (the
    population's centre, the drawn subjects' median and each subject's), printed beside the fit."""

    pct = f"{h.level:.0%}"
    lines = ([("fitted to SYNTHETIC virtual volunteers (jaxelbow synth), not measured data" if truth is None else
               "fitted to SYNTHETIC occupants made by the body model, not measured data")] if synthetic else [])
    lines.append(f"population fit: {len(h.subjects)} subjects, {h.iterations} EM steps"
                 + ("" if h.converged else " (NOT converged)"))
    rows = [["quantity", "median", f"{pct} interval", "spread tau (u)", f"{pct} interval", "middle 68 %",
             "indep. SD (u)", "hier. SD (u)", "unit"]]
    for k in h.names:
        lo, hi = h.mean_interval[k]
        slo, shi = h.spread_interval_u[k]
        r0, r1 = h.range68[k]
        rows.append([k, f"{h.mean[k]:.4g}", f"[{lo:.4g}, {hi:.4g}]", f"{h.spread_u[k]:.3g}",
                     f"[{slo:.3g}, {'open' if shi is None else f'{shi:.3g}'}]",
                     f"{r0:.4g}-{r1:.4g}", f"{h.independent_spread_u[k]:.3g}", f"{h.hierarchical_spread_u[k]:.3g}",
                     h.units[k] + ("  (not determined)" if k in h.undetermined else "")])
    if truth is not None:
        rows[0].insert(3, "generating median")
        for r, k in zip(rows[1:], h.names):
            r.insert(3, f"{truth['median'][k]:.4g}")
    lines += _columns(rows, "lrrrrrrr" + ("r" if truth is not None else "") + "l")
    lines.append("  u: the fit's unconstrained coordinate (logit of the position within the bounds, in log scale for "
                 "positive lower bounds); indep./hier. SD: spread over subjects of the independent and the "
                 "hierarchical per-subject estimates (shrinkage where hier. < indep.)")
    lines.append("")
    rows = [["subject", *h.names]]
    for s in h.subjects:
        rows.append([str(s), *(f"{h.subject_values[s][k]:.4g}" for k in h.names)])
        rows.append(["  indep.", *(f"{h.independent_values[s][k]:.4g}" for k in h.names)])
        if truth is not None:
            rows.append(["  generating", *(f"{truth['subjects'][s][k]:.4g}" for k in h.names)])
    lines += _columns(rows, "l" + "r" * len(h.names))
    if truth is not None:
        inside = [k for k in h.names if h.mean_interval[k][0] <= truth["median"][k] <= h.mean_interval[k][1]]
        lines.append(f"generating median over the {len(h.subjects)} occupants inside the population median's interval: "
                     f"{len(inside)} of {len(h.names)}" + ("" if len(inside) == len(h.names) else " (outside: " + ", ".join(
                         k for k in h.names if k not in inside) + ")"))
    return "\n".join(lines)


def population_fit_record(h: "Hierarchical", pooled: FitResult, *, data: Mapping, model_record: Mapping | None = None,
                          truth: Mapping | None = None, argv=None, run_time_s: float | None = None) -> dict:
    """population_fit.json, one layout for every model: the model and structure, the data, the model's
    own record (``Model.fit_record``), the pooled fit that seeded the population fit, the population
    fit itself (:meth:`Hierarchical.to_dict`), the SYNTHETIC demonstration's generating values where
    there are any, and provenance."""
    st = pooled.structure
    return {"model": st.model.name, "structure": st.name, "data": dict(data), **dict(model_record or {}),
            "pooled_fit": {k: float(v) for k, v in pooled.values.items() if k in st.free}, **h.to_dict(),
            "truth": None if truth is None else dict(truth), "provenance": provenance(argv), "run_time_s": run_time_s}
