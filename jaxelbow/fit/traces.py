"""A model fitted to test traces, ``{condition: {channel: (time [s], value [SI])}}`` (the whole
body's test data: one trace per condition and channel): the references, the free structure, the
CORA fit and its Laplace intervals in one call, for the command line and the benchmarks alike."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

from ..errors import InputError
from ..reference import Reference, references_from_traces as trace_references
from ..structure import Structure, free_structure
from .hierarchical import hierarchical_fit_samples
from .optimize import FitResult, fit
from .uncertainty import LEVEL, Samples, Uncertainty, laplace, samples_from_traces

__all__ = ["TraceFit", "fit_traces", "trace_references", "PopulationTraceFit", "fit_population_traces"]


@dataclass
class TraceFit:
    references: dict[str, Reference]
    structure: Structure
    result: FitResult
    uncertainty: Uncertainty
    samples: Samples  #: the raw samples of the likelihood (for the posterior sampler)


def fit_traces(model, traces: Mapping, *, conditions: Sequence[str], channels: Sequence[str], free: Sequence[str],
               protocol, subject=None, weights: Mapping[str, float] | None = None, starts: int = 2, seed: int = 0,
               max_steps: int = 30, learning_rate: float = 0.1, level: float = LEVEL, source: str = "<memory>",
               progress: bool = False, bootstrap: int = 0) -> TraceFit:
    """Fit the ``free`` fields of ``model``'s parameters (one value per condition, the free
    structure) to ``traces`` of ``channels`` (weighted by ``weights``) by :func:`jaxelbow.fit.fit`,
    then the MAP and Laplace intervals of the raw samples (:func:`jaxelbow.fit.uncertainty.laplace`,
    one noise SD per condition and channel). ``weights`` weigh the channels in the CORA fit; the
    likelihood weighs each sample by its segment's estimated noise instead. ``bootstrap``: subject-
    bootstrap refits of the MAP (traces formed from the tests of at least 2 subjects). One-line
    errors name ``source`` where a condition or a channel has no trace."""
    refs = trace_references(traces, conditions=conditions, channels=channels, protocol=protocol, weights=weights,
                            source=source)
    structure = free_structure(model, conditions, free)
    result = fit(refs, structure, subject=subject, protocol=protocol, starts=starts, seed=seed, max_steps=max_steps,
                 learning_rate=learning_rate, progress=progress)
    samples = samples_from_traces(traces, refs, source=source)
    unc = laplace(result, samples, subject=subject, protocol=protocol, level=level, bootstrap=bootstrap, seed=seed)
    return TraceFit(refs, structure, result, unc, samples)


@dataclass
class PopulationTraceFit:
    references: dict[str, Reference]
    pooled: FitResult
    population: object  #: :class:`jaxelbow.fit.hierarchical.Hierarchical`


def fit_population_traces(model, traces: Mapping, subjects: Mapping, *, conditions: Sequence[str],
                          channels: Sequence[str], free: Sequence[str], protocol, weights: Mapping[str, float] | None = None,
                          starts: int = 2, seed: int = 0, max_steps: int = 30, learning_rate: float = 0.1,
                          level: float = LEVEL, source: str = "<memory>", progress: bool = False,
                          max_iter: int = 500) -> PopulationTraceFit:
    """The hierarchical inter-subject fit (:func:`jaxelbow.fit.hierarchical.hierarchical_fit_samples`)
    of test traces formed from the tests of several subjects (:class:`jaxelbow.testdata.TestTraces`
    with ``trials``; ``subjects`` = {id: the model's Subject}, each simulated with its own): a pooled
    CORA fit of the ``free`` fields to the mean traces seeds it, then per-subject values drawn from
    population distributions are fitted jointly to every test."""

    refs = trace_references(traces, conditions=conditions, channels=channels, protocol=protocol, weights=weights,
                            source=source)
    samples = samples_from_traces(traces, refs, source=source)
    ids = sorted({int(s) for d in samples.data.values() for s in d[4]})
    if len(ids) < 2:
        raise InputError(f"{source}: a population fit needs the tests of at least 2 subjects (the data have "
                         f"{len(ids)})")
    missing = [s for s in ids if s not in subjects]
    if missing:
        raise InputError(f"{source}: subject {missing[0]} has no anthropometry (stature, mass, sex)")
    structure = free_structure(model, conditions, free)
    pooled = fit(refs, structure, protocol=protocol, starts=starts, seed=seed, max_steps=max_steps,
                 learning_rate=learning_rate, progress=progress)
    h = hierarchical_fit_samples(pooled, samples, {s: subjects[s] for s in ids}, protocol=protocol, level=level,
                                 max_iter=max_iter, progress=progress)
    return PopulationTraceFit(refs, pooled, h)
