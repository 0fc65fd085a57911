"""Multi-start gradient fitting on the differentiable CORA surrogate (optax).

All starts run as one batch: the free quantities of S starts form an (S, n) array in the
unconstrained space of :mod:`.transforms`; one call simulates S × n_conditions responses, scores
them against their :class:`jaxelbow.reference.Reference` with the surrogate
(:func:`jaxelbow.reference.score`, ``"soft"``) and differentiates the sum of the per-start
losses (so each start gets its own gradient). Adam with a warm-up/cosine schedule; the loop stops
when the best start has not improved by ``tol`` for ``patience`` steps. The winner is chosen by the
exact CORA of every start's best iterate, not by the surrogate.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .. import precision
from .._io import progress
from ..errors import InputError
from ..metrics import CoraRating, SoftCoraOptions
from ..model import missing_members
from ..reference import MODES, Reference, iso_score, score
from ..structure import Structure
from .transforms import to_bounded, to_unconstrained

__all__ = ["FitResult", "fit", "check_bounds", "score_exact"]


@dataclass
class FitResult:
    structure: Structure
    values: dict[str, float]  # every quantity (free and fixed)
    params: dict[str, object]  # effective per-condition parameters of the model (SI floats)
    scores: dict[str, dict]  # condition -> {"cora": CoraRating, "iso18571": IsoRating}
    objective: str
    starts: int
    steps: int
    simulations: int
    run_time_s: float
    best_start: int
    history: list[float] = field(default_factory=list)  # best surrogate loss per step
    stopped: str = "converged"
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)


def score_exact(references: Mapping[str, Reference], condition: str, y) -> CoraRating:
    """Exact CORA (float64) of simulated responses ``y`` (B, n_outputs), or ``{channel: (B,
    n_outputs)}``, against the condition's reference."""
    with precision.analysis():
        y = {k: np.asarray(v, np.float64) for k, v in y.items()} if isinstance(y, Mapping) else np.asarray(y, np.float64)
        r = score(references[condition], y, "exact")
        return CoraRating(*(np.asarray(v, dtype=float) for v in r))


def _check(references, structure, objective, protocol):
    if objective is not None and objective not in MODES:
        raise InputError(f"unknown objective {objective!r}; valid: {', '.join(MODES)}")
    missing = [c for c in structure.conditions if c not in references]
    if missing:
        raise InputError(f"the data have no test responses for condition {missing[0]!r} (have {', '.join(references) or 'none'})")
    refs = {c: references[c] if objective is None else references[c].with_mode(objective) for c in structure.conditions}
    for c, ref in refs.items():
        if abs(ref.dt - protocol.output_dt) > 1e-12 or ref.i1 > protocol.n_outputs:
            raise InputError(f"reference {c} was built for another output grid (output_dt={ref.dt!r} s, "
                             f"{ref.i1} samples) than the protocol's ({protocol.output_dt!r} s, {protocol.n_outputs})")
    return refs


def check_bounds(structure: Structure, protocol, bounds: Mapping | None = None) -> dict[str, tuple[float, float]]:
    """The bounds of ``structure``'s free quantities, ``bounds`` (name -> (lo, hi)) overriding them,
    checked against the model's facts on ``protocol``: a time constant's lower bound not below the
    step, a latency's upper bound within the delay line (``max_latency``). A caller (the command
    line) runs it before any output; :func:`fit` runs it again."""
    model = structure.model
    free = structure.free_quantities
    bnds = {q.name: tuple(map(float, q.bounds)) for q in free}
    for name, b in (bounds or {}).items():
        if name not in bnds:
            raise InputError(f"bound given for {name!r}, which is not a free quantity ({', '.join(bnds)})")
        lo, hi = map(float, b)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
            raise InputError(f"bounds for {name}: ({lo!r}, {hi!r}) must be finite with 0 <= lo < hi")
        bnds[name] = (lo, hi)
    for q in free:  # a time constant below the step makes the explicit filter unstable
        if q.param in model.time_constant_params and bnds[q.name][0] < protocol.dt:
            raise InputError(f"the lower bound of {q.name} ({bnds[q.name][0]!r} s) is below the protocol's time step "
                             f"dt={protocol.dt!r} s; raise the bound (on the command line --bound NAME=LO:HI) or lower dt "
                             "(--protocol dt=S)")
    for q in free:  # a latency bound beyond the delay buffer would be read past its end
        if q.param in model.latency_params and bnds[q.name][1] > protocol.max_latency:
            raise InputError(f"the upper bound of {q.name} ({bnds[q.name][1]!r} s) exceeds the protocol's "
                             f"max_latency={protocol.max_latency!r} s; lower the bound (on the command line --bound NAME=LO:HI) "
                             "or raise max_latency (--protocol max_latency=S)")
    return bnds


def fit(
    references: Mapping[str, Reference],
    structure: Structure,
    *,
    subject=None,
    protocol=None,
    objective: str | None = None,
    starts: int = 64,
    seed: int = 0,
    max_steps: int = 300,
    learning_rate: float = 0.1,
    tol: float = 1e-5,
    patience: int = 40,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    initial: Mapping[str, float] | Sequence[Mapping[str, float]] | None = None,
    soft: SoftCoraOptions = SoftCoraOptions(),
    progress: bool = True,
) -> FitResult:
    """Fit ``structure``'s free quantities to ``references`` ({condition: Reference}) by gradient
    ascent on the surrogate CORA of the structure's model (``structure.model``), for ``subject``
    (default: the model's reference occupant) under ``protocol`` (default: the model's).
    ``objective``: a scoring mode ("mean", "corridors", "trials") applied to every reference;
    None keeps the references' own.

    ``starts``: batch of starting points: first the paper's values (or the point(s) in ``initial``,
    one mapping or a list, each completed with the paper's values), the others
    Latin-hypercube samples over the bounds. ``bounds`` overrides quantity bounds (name -> (lo, hi)).
    Returns a :class:`FitResult` whose scores are exact CORA and ISO/TS 18571.
    """
    t_start = time.perf_counter()
    model = structure.model
    lacking = missing_members(model)
    if lacking:
        raise InputError(f"{type(model).__name__} is not a jaxelbow model (jaxelbow.model.Model): it lacks "
                         f"{', '.join(lacking)}")
    subject = model.default_subject if subject is None else subject
    protocol = model.default_protocol if protocol is None else protocol
    refs = _check(references, structure, objective, protocol)
    if not (isinstance(starts, int) and starts >= 1):
        raise InputError(f"starts={starts!r} must be an integer >= 1")
    if not (isinstance(max_steps, int) and max_steps >= 1):
        raise InputError(f"max_steps={max_steps!r} must be an integer >= 1")
    if not (isinstance(seed, int) and seed >= 0):
        raise InputError(f"seed={seed!r} must be an integer >= 0")
    if not (math.isfinite(learning_rate) and learning_rate > 0):
        raise InputError(f"learning_rate={learning_rate!r} must be finite and > 0")
    conds = structure.conditions
    free = structure.free_quantities
    bnds = check_bounds(structure, protocol, bounds)
    # explicit starts: the paper's values, overridden by ``initial`` (one mapping or a list of them)
    given = [initial] if isinstance(initial, Mapping) or initial is None else list(initial)
    if len(given) > starts:
        raise InputError(f"{len(given)} initial points given but starts={starts}")
    explicit = []
    for point in given:
        vals = {q.name: float(q.paper) for q in free}
        for name, v in (point or {}).items():
            if name not in vals:
                raise InputError(f"start value given for {name!r}, which is not a free quantity")
            vals[name] = float(v)
        for name, v in vals.items():
            lo, hi = bnds[name]
            if not lo < v < hi and not (v == lo == 0):
                raise InputError(f"the bounds of {name} [{lo!r}, {hi!r}] exclude its start value {v!r}")
        explicit.append(vals)

    from scipy.stats import qmc  # deferred: SciPy submodule, slow to import

    n = len(free)
    # Latin hypercube in the transform's [0, 1] coordinate (kept off the walls)
    s = 0.02 + 0.96 * qmc.LatinHypercube(d=n, rng=np.random.default_rng(seed)).random(starts)
    u0 = np.log(s) - np.log1p(-s)
    # a start on a wall (e.g. latency 0 = lower bound) moves in from it by 0.1 % of the range, where the
    # transform still has a usable gradient
    for i, vals in enumerate(explicit):
        u0[i] = [to_unconstrained(np.clip(vals[q.name], *_inset(*bnds[q.name])), *bnds[q.name]) for q in free]
    u0 = jnp.asarray(u0, jnp.float32)

    def values_of(u):
        return {q.name: to_bounded(u[..., i], *bnds[q.name]) for i, q in enumerate(free)}

    def channels(p):  # {channel: (S, C, T)}
        return model.simulate_channels(p, subject, protocol)

    def losses(u):
        y = channels(structure.params(values_of(u)))  # parameter leaves (S, C)
        scores = [score(refs[c], {k: v[:, j, :] for k, v in y.items()}, "soft", soft=soft).total
                  for j, c in enumerate(conds)]
        return -jnp.mean(jnp.stack(scores), axis=0)

    warmup = min(10, max_steps // 4)
    schedule = optax.warmup_cosine_decay_schedule(learning_rate * 0.2, learning_rate, warmup, max(max_steps, warmup + 1),
                                                  learning_rate * 0.02)
    opt = optax.chain(optax.zero_nans(), optax.adam(schedule))  # a NaN gradient entry does not move its start

    @jax.jit
    def step(u, state, alive):
        def total(v):
            per = losses(v)
            return jnp.sum(jnp.where(alive, per, 0.0)), per

        (_, per), g = jax.value_and_grad(total, has_aux=True)(u)
        g = jnp.where(alive[:, None], g, 0.0)  # stopped starts stay where they stopped
        upd, state = opt.update(g, state, u)
        return jnp.where(alive[:, None], optax.apply_updates(u, upd), u), state, per

    u, state = u0, opt.init(u0)
    best_u = np.array(u0)
    best_loss = np.full(starts, np.inf)
    alive = np.ones(starts, dtype=bool)
    history: list[float] = []
    stopped = "max_steps"
    bar = _progress(max_steps, progress)
    steps_done = 0
    for it in range(max_steps):
        u_new, state, per = step(u, state, jnp.asarray(alive))
        per = np.asarray(per)
        steps_done = it + 1
        bad = alive & ~np.isfinite(per)
        for i in np.flatnonzero(bad):
            # a parameter set whose loss is not finite stops here; its best iterate so far is kept
            vals = {q.name: float(to_bounded(np.asarray(u)[i, j], *bnds[q.name])) for j, q in enumerate(free)}
            warnings.warn(f"non-finite loss at step {it} for start {i} with {vals}; that start stops, "
                          "keeping its best iterate so far", RuntimeWarning, stacklevel=2)
        alive &= ~bad
        if not alive.any():
            stopped = f"non-finite loss in every start (step {it})"
            break
        improved = alive & (per < best_loss)
        best_u[improved] = np.asarray(u)[improved]
        best_loss[improved] = per[improved]
        history.append(float(best_loss.min()))
        u = u_new
        bar.update(1)
        bar.set_postfix(surrogate_cora=f"{-history[-1]:.4f}")
        if it >= patience and history[-patience - 1] - history[-1] < tol:
            stopped = "converged"
            break
    bar.close()
    if not np.isfinite(best_loss).any():
        raise InputError(f"no start produced a finite loss ({stopped}); check the bounds and the data")

    # exact CORA of every start's best iterate; the winner by exact mean CORA
    finite = np.isfinite(best_loss)
    with precision.analysis():
        ub = jnp.asarray(best_u, jnp.float64)
        vals = values_of(ub)
        y = {k: np.asarray(v) for k, v in channels(structure.params(vals)).items()}
    # a start whose response is not finite everywhere cannot win; give the scorer a finite placeholder
    ok = np.all([np.isfinite(v).all(axis=tuple(range(1, v.ndim))) for v in y.values()], axis=0)
    finite = finite & ok
    if not finite.any():
        raise InputError(f"no start produced a finite response ({stopped}); check the bounds and the data")
    y = {k: np.where(ok.reshape((-1,) + (1,) * (v.ndim - 1)), v, 0.0) for k, v in y.items()}
    exact = {c: score_exact(refs, c, {k: v[:, j] for k, v in y.items()}) for j, c in enumerate(conds)}
    mean_total = np.mean([exact[c].total for c in conds], axis=0)
    mean_total = np.where(finite, mean_total, -np.inf)
    b = int(np.argmax(mean_total))
    values = structure.values({k: float(np.asarray(v)[b]) for k, v in vals.items()})
    params = {c: model.Params(*(float(x) for x in pc)) for c, pc in structure.condition_params(values).items()}
    scores = {}
    for j, c in enumerate(conds):
        scores[c] = {
            "cora": CoraRating(*(float(getattr(exact[c], f)[b]) for f in CoraRating._fields)),
            "iso18571": iso_score(refs[c], {k: v[b, j] for k, v in y.items()}),
        }
    return FitResult(
        structure=structure,
        values={k: float(v) for k, v in values.items()},
        params=params,
        scores=scores,
        objective=refs[conds[0]].mode,
        starts=starts,
        steps=steps_done,
        simulations=steps_done * starts * len(conds),
        run_time_s=time.perf_counter() - t_start,
        best_start=b,
        history=history,
        stopped=stopped,
        bounds=bnds,
    )


def _inset(lo, hi, frac=1e-3):
    if lo > 0:  # log-logistic: inset in log space
        r = math.log(hi / lo)
        return lo * math.exp(frac * r), hi * math.exp(-frac * r)
    return lo + frac * (hi - lo), hi - frac * (hi - lo)


def _progress(total, enabled):
    return progress(total=total, desc="fit", unit="step", enabled=enabled, leave=False, mininterval=0.5)
