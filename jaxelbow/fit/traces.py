"""A model fitted to test traces, ``{condition: {channel: (time [s], value [SI])}}`` (the whole
body's test data: one trace per condition and channel): the references, the free structure, the
CORA fit and its Laplace intervals in one call, for the command line and the benchmarks alike."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

from ..reference import Reference, references_from_traces as trace_references
from ..structure import Structure, free_structure
from .optimize import FitResult, fit
from .uncertainty import LEVEL, Samples, Uncertainty, laplace, samples_from_traces

__all__ = ["TraceFit", "fit_traces", "trace_references"]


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
