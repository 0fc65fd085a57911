"""Sensitivity and identifiability at a fitted optimum.

Sensitivity: for each condition, the derivatives of surrogate CORA (the smooth stand-in for exact
CORA at the optimum) and of the peak hand drop with respect to each joint parameter, normalised to
elasticities e = (∂f/∂p) · Δp / f with Δp = |p| (a relative change), or, for a parameter that sits
at 0 (K_d, an open-eye latency), Δp = 1 % of its bound range (flagged ``at_zero``). Forward mode
(``jax.jacfwd``): seven parameters. Because the CORA gradient vanishes at an optimum, the exact CORA
change for p → p ± 0.1 Δp (the worse of the two) is reported as well.

Identifiability: the Jacobian J of the residual r = y_sim − y_test (all conditions stacked, metres)
with respect to the free quantities in relative units (∂/∂log p, or per 1 % of range at 0); its
condition number s_max/s_min, and the parameter correlations of (JᵀJ)⁻¹. Pairs with |ρ| > 0.95 are
reported as not separable by these data: on one perturbation, passive stiffness and a delayed
proportional gain act almost alike.

Both work on the fitted structure's model (:mod:`jaxelbow.model`): its ``fit_params`` and
``bounds``, its channels scored against the fit's references; the "peak" is the signed extremum of
the reference's first channel (the elbow: the peak hand drop).
"""

from __future__ import annotations

from typing import Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import InputError
from ..metrics import SoftCoraOptions
from ..reference import Reference, score
from .optimize import FitResult, score_exact
from .. import precision

__all__ = ["sensitivity", "identifiability", "COLLINEAR"]

COLLINEAR = 0.95


def _scales(values: Mapping[str, float], bounds: Mapping[str, tuple[float, float]]):
    out, zero = {}, {}
    for k, v in values.items():
        lo, hi = bounds[k]
        zero[k] = abs(v) < 1e-12
        out[k] = 0.01 * (hi - lo) if zero[k] else abs(v)
    return out, zero


def _check_params(model, params) -> tuple:
    if params is None:
        return tuple(model.fit_params)
    params = tuple(params)
    bad = [n for n in params if n not in model.fit_params]
    if bad or not params:
        raise InputError(f"params={bad[0] if bad else params!r}: not a fit parameter of the {model.name} model")
    return params


def _signed_extremum(y):
    return y[jnp.argmax(jnp.abs(y))]


def sensitivity(result: FitResult, references: Mapping[str, Reference], *, subject=None, protocol=None,
                soft: SoftCoraOptions = SoftCoraOptions(), params: Sequence[str] | None = None) -> dict:
    """{condition: {param: {"cora_elasticity", "peak_elasticity", "d_cora", "d_peak", "at_zero"}}} for
    ``params`` (default: every fit parameter of the model; one forward-mode tangent each)."""
    model = result.structure.model
    subject = model.default_subject if subject is None else subject
    protocol = model.default_protocol if protocol is None else protocol
    FIT_PARAMS = _check_params(model, params)
    out = {}
    with precision.analysis():
        for c, p in result.params.items():
            ref = references[c].with_mode("mean")
            first = ref.channels[0].name
            base = {n: getattr(p, n) for n in FIT_PARAMS}
            scale, zero = _scales(base, model.bounds)

            def sim(q):
                return model.simulate_channels(q, subject, protocol)

            def features(v):
                y = sim(p._replace(**{n: v[i] for i, n in enumerate(FIT_PARAMS)}))
                s = score(ref, {k: v[None, :] for k, v in y.items()}, "soft", soft=soft).total[0]
                return jnp.stack([s, _signed_extremum(y[first])])

            v0 = jnp.asarray([base[n] for n in FIT_PARAMS], jnp.float64)
            f0 = np.asarray(features(v0))
            jac = np.asarray(jax.jacfwd(features)(v0))
            # At an optimum the gradient of CORA is ~0 by construction, so also report what a ±10 %
            # change (of Δp) costs in exact CORA: the curvature, in the units people read.
            steps = np.array([[1.0], [-1.0]]) * 0.1
            batch = {n: np.full((2, len(FIT_PARAMS)), base[n], dtype=float) for n in FIT_PARAMS}
            for i, n in enumerate(FIT_PARAMS):
                batch[n][:, i] = np.maximum(base[n] + steps[:, 0] * scale[n], 0.0)
            q = p._replace(**{n: jnp.asarray(np.append(batch[n].ravel(), base[n])) for n in FIT_PARAMS})
            exact = score_exact({c: ref}, c, {k: np.asarray(v) for k, v in sim(q).items()}).total  # last: the optimum
            drop = (exact[:-1] - exact[-1]).reshape(2, len(FIT_PARAMS)).min(axis=0)
            out[c] = {
                n: {
                    "d_cora": float(jac[0, i]),
                    "d_peak_m": float(jac[1, i]),
                    "cora_elasticity": float(jac[0, i] * scale[n] / f0[0]),
                    "peak_elasticity": float(jac[1, i] * scale[n] / f0[1]),
                    "exact_cora_change_10pct": float(drop[i]),
                    "at_zero": bool(zero[n]),
                }
                for i, n in enumerate(FIT_PARAMS)
            }
    return out


def _collinearity(jac: np.ndarray, names: list[str]) -> dict:
    s = np.linalg.svd(jac, compute_uv=False)
    cond = float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
    cov = np.linalg.pinv(jac.T @ jac)
    d = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
    corr = cov / np.outer(d, d)
    pairs = [
        {"a": names[i], "b": names[j], "correlation": float(corr[i, j])}
        for i in range(len(names))
        for j in range(i + 1, len(names))
    ]
    pairs.sort(key=lambda r: -abs(r["correlation"]))
    return {
        "condition_number": cond,
        "singular_values": [float(x) for x in s],
        "most_collinear": pairs[:5],
        "not_separable": [pr for pr in pairs if abs(pr["correlation"]) > COLLINEAR],
    }


def identifiability(result: FitResult, references: Mapping[str, Reference], *, subject=None, protocol=None,
                    params: Sequence[str] | None = None) -> dict:
    """Condition number and collinear pairs: for the fitted structure's free quantities (all conditions
    jointly), and for ``params`` (default: every fit parameter of the model) of each condition on its own."""
    st = result.structure
    model = st.model
    subject = model.default_subject if subject is None else subject
    protocol = model.default_protocol if protocol is None else protocol
    FIT_PARAMS = _check_params(model, params)
    free = [q.name for q in st.free_quantities]
    conds = st.conditions
    with precision.analysis():
        refs = {c: references[c] for c in conds}

        def misfit(y, c, j=None):  # simulated minus test mean on the reference grid, channels stacked
            ref = refs[c]
            return jnp.concatenate([(y[ch.name] if j is None else y[ch.name][j])[ref.i0:ref.i1] - ch.mean
                                    for ch in ref.channels])
        fixed = {k: v for k, v in result.values.items() if k not in free}
        scale, _ = _scales({k: result.values[k] for k in free}, result.bounds)
        x0 = {k: result.values[k] for k in free}

        def residual(z):  # z: relative changes of the free quantities
            vals = dict(fixed, **{k: x0[k] + z[i] * scale[k] for i, k in enumerate(free)})
            y = model.simulate_channels(st.params(vals), subject, protocol)
            return jnp.concatenate([misfit(y, c, j) for j, c in enumerate(conds)])

        joint = _collinearity(np.asarray(jax.jacfwd(residual)(jnp.zeros(len(free)))), free)
        per = {}
        for c, p in result.params.items():
            base = {n: getattr(p, n) for n in FIT_PARAMS}
            sc, _ = _scales(base, model.bounds)

            def res_c(z, p=p, c=c, base=base, sc=sc):
                q = p._replace(**{n: base[n] + z[i] * sc[n] for i, n in enumerate(FIT_PARAMS)})
                return misfit(model.simulate_channels(q, subject, protocol), c)

            per[c] = dict(_collinearity(np.asarray(jax.jacfwd(res_c)(jnp.zeros(len(FIT_PARAMS)))), list(FIT_PARAMS)),
                          parameters=list(FIT_PARAMS))
    return {"joint": joint, "per_condition": per, "threshold": COLLINEAR}
