"""Model selection: which hypotheses do the data support? (docs/fitting.md#model-selection)

Each candidate structure is fitted twice:

* to all trials: exact CORA and ISO/TS 18571 of the CORA fit, and at the MAP of the likelihood of
  :mod:`.uncertainty` the Gaussian log-likelihood, AIC = 2k − 2 log L and BIC = k log N − 2 log L,
  with k the free quantities plus one noise SD per condition and N the raw samples;
* to trial 1 only, then scored on trial 2, which it has not seen: exact CORA and ISO/TS 18571 of
  the CORA fit against trial 2's mean, and the mean negative log predictive density per trial-2
  sample at the trial-1 MAP (with trial 1's noise SDs).

The information criteria assume independent samples; within a trace they are not (see the
residual autocorrelation), which makes them favour extra parameters. The held-out scores do not
lean on that assumption, so read them first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from .. import precision
from .._io import write_csv
from ..errors import InputError
from ..reference import iso_score, references_from_responses, references_from_traces
from ..structure import make_structure
from .optimize import fit, score_exact
from .report import _columns, provenance
from .uncertainty import AUTOCORRELATED, Samples, laplace, predictive_nll, samples_from_responses, samples_from_traces

__all__ = ["SELECTION_SCHEMA_VERSION", "selection_record", "write_selection_csv", "SELECTION_COLUMNS", "compare", "heldout_by_subject", "compare_references", "HeldOut", "CANDIDATES", "format_selection"]

#: default candidates: (label, structure name)
CANDIDATES = ("paper", "paper+kd", "paper+activation", "free")


def _trials(responses, trial: int):
    if not any(k[2] == trial for k in responses):
        raise InputError(f"{responses.source}: no trial {trial} (held-out scoring fits trial 1 and scores trial 2)")
    return responses.subset(trials=[trial])


def _scores(result, references, subject, protocol):
    """Exact CORA and ISO/TS 18571 of ``result``'s fitted response against other ``references``."""

    model = result.structure.model
    conds = result.structure.conditions
    y = model.simulate_channels(result.structure.params({k: result.values[k] for k in result.structure.free}),
                                subject, protocol)
    y = {k: np.asarray(v, np.float64) for k, v in y.items()}
    cora = {c: float(score_exact(references, c, {k: v[None, j] for k, v in y.items()}).total[0])
            for j, c in enumerate(conds)}
    iso = {c: float(iso_score(references[c], {k: v[j] for k, v in y.items()}).overall) for j, c in enumerate(conds)}
    return cora, iso


@dataclass
class HeldOut:
    """A held-out split: fit to ``fit_refs`` (likelihood ``fit_samples``), score on ``test_refs``
    (``test_samples``), which the fit has not seen; ``what`` says what is held out."""

    fit_refs: Mapping
    fit_samples: Samples
    test_refs: Mapping
    test_samples: Samples
    what: str
    key: str = "heldout_fit"  #: the row's ``converged`` entries: ``key`` and ``"map_" + key``


def heldout_by_subject(traces, *, conditions: Sequence[str], channels: Sequence[str], protocol,
                       weights: Mapping[str, float] | None = None, source: str = "<memory>") -> HeldOut | None:
    """A held-out split of test traces formed from several subjects' tests
    (:class:`jaxelbow.testdata.TestTraces` with ``trials``): every second subject (in sorted order,
    starting with the second) is held out, the fit sees the mean of the others and is scored on the
    mean of the held-out ones. None where a condition holds the tests of fewer than 2 subjects
    (nothing to hold out)."""
    subjects = traces.subjects() if hasattr(traces, "subjects") else []
    if len(subjects) < 2 or any(len(traces.subjects(c)) < 2 for c in conditions):
        return None
    test = subjects[1::2]
    train = [s for s in subjects if s not in test]
    if any(not set(traces.subjects(c)) & set(train) or not set(traces.subjects(c)) & set(test) for c in conditions):
        return None  # a condition would lose all its tests on one side
    parts = []
    for who in (train, test):
        tr = traces.subset(who)
        refs = references_from_traces(tr, conditions=conditions, channels=channels, protocol=protocol, weights=weights,
                                      source=source)
        parts += [refs, samples_from_traces(tr, refs, source=source)]
    return HeldOut(*parts, f"fitted to subjects {', '.join(map(str, train))}, scored on subjects "
                   f"{', '.join(map(str, test))}", key="subjects")


def compare(responses, model, candidates: Sequence[str] = CANDIDATES, *, conditions: Sequence[str] | None = None,
            protocol=None, **kw) -> list[dict]:
    """One row per candidate structure (module docstring) on test responses of several trials (the
    elbow's :class:`jaxelbow.formats.dataset.ResponseSet`): every trial for the fit, and trial 1 against
    trial 2 held out. :func:`compare_references` is the same for any references and samples."""

    protocol = model.default_protocol if protocol is None else protocol
    for name in candidates:
        make_structure(model, name)  # an unknown name: one line listing the valid ones, before any work
    refs = references_from_responses(responses, protocol, conditions=conditions)
    conds = tuple(refs)
    first, second = _trials(responses, 1), _trials(responses, 2)
    refs1 = references_from_responses(first, protocol, conditions=conds)
    refs2 = references_from_responses(second, protocol, conditions=conds)
    held = HeldOut(refs1, samples_from_responses(first, refs1), refs2, samples_from_responses(second, refs2),
                   "fitted to trial 1, scored on trial 2", key="trial1")
    return compare_references(refs, samples_from_responses(responses, refs), model, candidates, heldout=held,
                              protocol=protocol, stage="all trials", **kw)


def compare_references(refs: Mapping, samples: Samples, model, candidates: Sequence[str], *,
                       heldout: HeldOut | None = None, subject=None, protocol=None, starts: int = 32,
                       max_steps: int = 300, seed: int = 0, learning_rate: float = 0.1, progress: bool = True,
                       report=None, stage: str = "all data") -> list[dict]:
    """One row per candidate structure of ``model`` (module docstring), fitted to ``refs`` with the
    likelihood of ``samples`` (k = the free quantities + one noise SD per segment), and where
    ``heldout`` is given fitted to its part and scored on the rest (else the held-out entries are
    None). ``report(label, stage)`` is called before each fit (a progress line; ``stage`` names the
    fit to all the data)."""

    subject = model.default_subject if subject is None else subject
    protocol = model.default_protocol if protocol is None else protocol
    if not candidates:
        raise InputError("no candidate structures to compare")
    for name in candidates:
        make_structure(model, name)  # an unknown name: one line listing the valid ones
    conds = tuple(refs)
    kw = dict(subject=subject, protocol=protocol, starts=starts, max_steps=max_steps, seed=seed,
              learning_rate=learning_rate, progress=progress)
    rows = []
    for name in candidates:
        st = make_structure(model, name, conds)
        if report:
            report(name, stage)
        r = fit(refs, st, **kw)
        u = laplace(r, samples, subject=subject, protocol=protocol, profile_points=0)
        n = sum(u.n_samples.values())
        k = len(st.free) + len(u.noise_sd)
        loglik = u.log_likelihood()
        row = {
            "structure": name, "free": len(st.free), "parameters": k, "samples": n,
            "cora": float(np.mean([r.scores[c]["cora"].total for c in conds])),
            "iso18571": float(np.mean([r.scores[c]["iso18571"].overall for c in conds])),
            "log_likelihood": loglik, "aic": 2 * k - 2 * loglik, "bic": k * math.log(n) - 2 * loglik,
            "heldout": None if heldout is None else heldout.what,
            "heldout_cora": None, "heldout_iso18571": None, "heldout_nlpd": None, "heldout_per_condition": None,
            "converged": {"all": r.stopped == "converged", "map_all": u.map_converged},
            "undetermined": list(u.undetermined),
            "residual_lag1_autocorrelation": u.max_lag1,
            "values": r.values, "map": u.map_values,
        }
        if heldout is not None:
            if report:
                report(name, heldout.what)
            r1 = fit(heldout.fit_refs, st, **kw)
            u1 = laplace(r1, heldout.fit_samples, subject=subject, protocol=protocol, profile_points=0)
            with precision.analysis():
                cora2, iso2 = _scores(r1, heldout.test_refs, subject, protocol)
            nlpd = predictive_nll(r1, u1.map_values, heldout.test_samples, u1.noise_sd, subject=subject,
                                  protocol=protocol)
            nl = {c: float(np.mean([nlpd[key] for key in heldout.test_samples.keys_of(c)])) for c in conds}
            row.update({
                "heldout_cora": float(np.mean(list(cora2.values()))),
                "heldout_iso18571": float(np.mean(list(iso2.values()))),
                "heldout_nlpd": float(np.mean(list(nl.values()))),
                "heldout_per_condition": {c: {"cora": cora2[c], "iso18571": iso2[c], "nlpd": nl[c]} for c in conds},
            })
            row["converged"].update({heldout.key: r1.stopped == "converged", f"map_{heldout.key}": u1.map_converged})
        rows.append(row)
    best_aic = min(row["aic"] for row in rows)
    best_bic = min(row["bic"] for row in rows)
    for row in rows:
        row["delta_aic"] = row["aic"] - best_aic
        row["delta_bic"] = row["bic"] - best_bic
    return rows


def format_selection(rows: list[dict], *, synthetic: bool = False, no_heldout: str | None = None,
                     synthetic_label: str = "scored on SYNTHETIC virtual volunteers (jaxelbow synth), not measured data") -> str:
    """The selection table; ``no_heldout``: why there are no held-out scores (rows without them)."""

    def f3(v):
        return "-" if v is None else f"{v:.3f}"

    head = ["structure", "free", "CORA", "ISO18571", "log L", "ΔAIC", "ΔBIC", "held-out CORA", "held-out ISO",
            "held-out NLPD"]
    body = [[r["structure"], str(r["free"]), f"{r['cora']:.3f}", f"{r['iso18571']:.3f}", f"{r['log_likelihood']:.1f}",
             f"{r['delta_aic']:.1f}", f"{r['delta_bic']:.1f}", f3(r["heldout_cora"]),
             f3(r["heldout_iso18571"]), f3(r["heldout_nlpd"])] for r in rows]
    lines = ([synthetic_label] if synthetic else []) + _columns([head, *body], "lrrrrrrrrr")
    lines.append("")
    lines.append("CORA, ISO18571: mean over conditions of the CORA fit to all the data; log L, AIC, BIC at the MAP "
                 "(independent Gaussian samples, one noise SD per condition and channel)")
    what = next((r["heldout"] for r in rows if r.get("heldout")), None)
    if what:
        lines.append(f"held-out: {what} (CORA and ISO/TS 18571 against the held-out mean; "
                     "NLPD: mean negative log predictive density per held-out sample [nats], lower is better)")
    else:
        lines.append(f"held-out: none ({no_heldout or 'no held-out split given'}): judge by AIC and BIC, with the "
                     "caution below")
    worst = max(r["residual_lag1_autocorrelation"] for r in rows)
    if worst > AUTOCORRELATED:
        lines.append(f"residual lag-1 autocorrelation up to {worst:.2f}: the samples are not independent, so AIC and "
                     "BIC favour extra parameters" + ("; read the held-out columns first" if what else ""))
    unconverged = [r["structure"] for r in rows if not all(r["converged"].values())]
    if unconverged:
        lines.append("a CORA fit or MAP search did not converge (read as unconverged): " + ", ".join(unconverged))
    return "\n".join(lines)


#: The version of selection.json's layout (:func:`selection_record`).
SELECTION_SCHEMA_VERSION = 2


def selection_record(model, rows: list[dict], *, data: Mapping, settings: Mapping, heldout: HeldOut | None = None,
                     no_heldout: str | None = None, model_record: Mapping | None = None, argv=None,
                     run_time_s: float | None = None) -> dict:
    """selection.json: the rows of :func:`compare_references` (or :func:`compare`) with what was held out
    (the split's description, or why there is none), the data, the settings, the model's own record
    (``Model.fit_record``: what a replay rebuilds) and provenance; one layout for every model."""
    what = heldout.what if heldout is not None else next((r["heldout"] for r in rows if r.get("heldout")), None)
    return {"schema_version": SELECTION_SCHEMA_VERSION, "model": model.name, "candidates": rows, "heldout": what,
            "no_heldout": None if what is not None else no_heldout, "data": dict(data), **dict(model_record or {}),
            "settings": dict(settings), "provenance": provenance(argv), "run_time_s": run_time_s}


#: The columns of selection.csv: (row key of :func:`compare`, column name).
SELECTION_COLUMNS = (("structure", "structure"), ("free", "free_quantities"), ("parameters", "parameters"),
                     ("samples", "samples"), ("cora", "cora"), ("iso18571", "iso18571"),
                     ("log_likelihood", "log_likelihood"), ("aic", "aic"), ("bic", "bic"), ("delta_aic", "delta_aic"),
                     ("delta_bic", "delta_bic"), ("heldout_cora", "heldout_cora"),
                     ("heldout_iso18571", "heldout_iso18571"), ("heldout_nlpd", "heldout_nlpd_nats_per_sample"))


def write_selection_csv(path, rows, synthetic, label="scored on SYNTHETIC virtual volunteers (jaxelbow synth), not "
                        "measured data"):
    """selection.csv: a row per candidate of :func:`compare` (columns :data:`SELECTION_COLUMNS`; an empty
    cell where a candidate has no held-out score), atomically; ``label`` heads synthetic data."""

    def cell(v):
        return "" if v is None else v if isinstance(v, (str, int)) else f"{v:.6g}"

    write_csv(path, [c for _, c in SELECTION_COLUMNS], [[cell(r[k]) for k, _ in SELECTION_COLUMNS] for r in rows],
              comments=[label] if synthetic else [])
