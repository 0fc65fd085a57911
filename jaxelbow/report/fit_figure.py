"""The Fig. 5 style figure of a fit: the fitted simulation against the test mean and corridors."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from .. import precision
from .._io import pyplot, save_figure
from ..model import display_unit
from ..fit.optimize import FitResult
from .figures import plot_simulation_vs_test

__all__ = ["plot_fit", "plot_trace_fit", "plot_population_trace_fit"]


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


def plot_trace_fit(path, result: FitResult, references, channels, *, subject=None, protocol=None,
                   synthetic: bool = False) -> None:
    """A fit to test traces, any model: a panel per condition (row) and channel (column) with the test
    (dots) and the fitted model's response (line), in mm or deg where the channel is m or rad."""
    model = result.structure.model
    subject = model.default_subject if subject is None else subject
    protocol = model.default_protocol if protocol is None else protocol
    conds = list(references)
    P = model.Params(*(jnp.asarray([float(getattr(result.params[c], f)) for c in conds]) for f in model.Params._fields))
    with precision.batch():
        y = {k: np.asarray(v) for k, v in model.simulate_channels(P, subject, protocol).items()}
    t = np.asarray(model.output_times(protocol)) * 1e3
    plt = pyplot()
    fig, axes = plt.subplots(len(conds), len(channels), figsize=(4.2 * len(channels), 3.2 * len(conds)),
                             squeeze=False, constrained_layout=True)
    for i, c in enumerate(conds):
        ref = references[c]
        for j, ch in enumerate(channels):
            ax = axes[i, j]
            scale, unit = display_unit(model.channel_units[ch])
            ax.plot(ref.time * 1e3, ref.channel(ch).mean * scale, "k.", ms=3,
                    label="test (SYNTHETIC)" if synthetic else "test")
            ax.plot(t, y[ch][i] * scale, "C0", label="fitted model")
            ax.set_title(f"{c}: {ch}")
            ax.set_xlabel("time [ms]")
            ax.set_ylabel(f"{ch} [{unit}]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
    fig.suptitle(f"jaxelbow {model.name} fit" + (" on SYNTHETIC data made by the model (not people)" if synthetic
                                                 else ""))
    save_figure(fig, path)


def plot_population_trace_fit(path, res, traces, subjects, protocol, channels, condition: str,
                              synthetic: bool = False) -> None:
    """A hierarchical population fit to test traces (:func:`jaxelbow.fit.traces.fit_population_traces`),
    any model, for ``condition``: per channel (a column) each subject's first test of ``condition``
    (dots; a subject without one is left out and the title says how many are drawn) and the response
    of its own fitted values on its own anthropometry ``subjects[s]`` (a line of the same colour),
    and the response of the population medians on the model's default subject (black, dashed)."""
    h, st = res.population, res.pooled.structure
    model = st.model
    j = list(st.conditions).index(condition)
    fixed = {k: v for k, v in res.pooled.values.items() if k not in st.free}

    def response(values, subject):
        with precision.batch():
            y = model.simulate_channels(st.params(dict(fixed, **values)), subject, protocol)
        return {ch: np.asarray(y[ch])[j] for ch in channels}

    tests = {}
    for s in h.subjects:
        first = {ch: next(((tt, yy) for s_, _, tt, yy in traces.trials.get(condition, {}).get(ch, []) if s_ == s), None)
                 for ch in channels}
        if all(v is not None for v in first.values()):
            tests[s] = first
    fitted = {s: response(h.subject_values[s], subjects[s]) for s in tests}
    median = response(h.mean, model.default_subject)
    t = np.asarray(model.output_times(protocol))
    title = (f"population fit, {condition}: {len(tests)}" + ("" if len(tests) == len(h.subjects) else
             f" of {len(h.subjects)}") + " subjects" + (" (SYNTHETIC, made by the model: not people)" if synthetic else ""))
    plt = pyplot()
    fig, axes = plt.subplots(1, len(channels), figsize=(max(4.6 * len(channels), 8.0), 3.9), constrained_layout=True,
                             squeeze=False)
    for ax, ch in zip(axes[0], channels):
        scale, unit = display_unit(model.channel_units[ch])
        for i, s in enumerate(sorted(tests)):
            tt, yy = tests[s][ch]
            ax.plot(np.asarray(tt) * 1e3, np.asarray(yy) * scale, ".", ms=3, color=f"C{i % 10}")
            ax.plot(t * 1e3, np.asarray(fitted[s][ch]) * scale, "-", lw=1.0, color=f"C{i % 10}", label=f"subject {s}")
        ax.plot(t * 1e3, np.asarray(median[ch]) * scale, "k--", lw=1.6, label="population medians")
        ax.set_title(ch, fontsize=10)
        ax.set_xlabel("time after the onset [ms]")
        ax.set_ylabel(f"{ch} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="best")
    fig.suptitle(title, fontsize=10)
    save_figure(fig, path)
