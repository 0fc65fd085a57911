"""The Fig. 5 style figure of a fit: the fitted simulation against the test mean and corridors."""

from __future__ import annotations

import numpy as np

from .. import precision
from ..fit.optimize import FitResult
from .figures import plot_simulation_vs_test

__all__ = ["plot_fit"]


def plot_fit(path, result: FitResult, references, *, subject=None, protocol=None, synthetic: bool = False,
             paper_cora=None) -> None:
    """The fitted simulation of each condition (the references' first channel) over the test
    corridors; ``paper_cora`` ({condition: CORA}) adds the published scores as context."""

    model = result.structure.model
    subject = model.default_subject if subject is None else subject
    protocol = model.default_protocol if protocol is None else protocol
    sims = {}
    t = np.asarray(model.output_times(protocol), float)
    with precision.analysis():
        for c, p in result.params.items():
            first = references[c].channels[0].name
            sims[c] = (t, np.asarray(model.simulate_channels(p, subject, protocol)[first]))
    corridors = {c: references[c].channels[0].corridor for c in result.params
                 if references[c].channels[0].corridor is not None}
    cora = {c: s["cora"] for c, s in result.scores.items()}
    plot_simulation_vs_test(
        path, sims, corridors, cora,
        label="(synthetic virtual volunteers)" if synthetic else None,
        paper_cora=paper_cora,
        sim_label=f"fitted model ({result.structure.name} structure)",
        conditions=tuple(result.params),
    )
