"""Population studies: sampled subjects x control-parameter distributions -> predicted corridors and
the share of the response variance due to anthropometry vs control (issue item 4).

What is sampled, how it becomes parameters and what is summarised is the model's own
``population`` design (:mod:`jaxelbow.models.elbow.population`, :mod:`jaxelbow.models.body.population`): its
``distribution``, ``subjects``, ``controls`` and ``params``, its scalar ``outputs`` and its
``corridor_channels``. This module runs any design through one pipeline.

Variance shares: first-order Sobol indices of two groups of inputs, anthropometry X (the elbow: H, m_fh)
and control Z, by pick-freeze with three runs of N (so 3 N simulations per condition). Draw two
independent samples A = (X_A, Z_A) and B = (X_B, Z_B); AB = (X_B, Z_A). With f the scalar output
(the elbow's peak hand drop, say) and V the pooled variance of f(A) and f(B):

    S_anthropometry = V[E[f|X]] / V ≈ mean((f(B) − m) · (f(AB) − f(A))) / V    (Saltelli et al. 2010,
                                                            centred by the pooled mean m)
    S_control       = V[E[f|Z]] / V ≈ 1 − mean((f(A) − f(AB))²) / (2 V)        (Jansen: A, AB share Z)

1 − S_a − S_c is the interaction share (clipped estimates may be slightly negative at small N).
Predicted corridors: mean ± 1 and ± 2 SD over the f(A) population, per time sample.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass

import numpy as np

from .. import precision
from .._io import atomic_path, atomic_write, progress as _progress
from ..errors import InputError
from ..metrics import Corridor
from ..model import get_model
from ..models.elbow.presets import CONDITION_LABELS
from ..reference import score

__all__ = ["write_population_summary", "PopulationOptions", "first_order_shares", "run_population", "plot_population", "plot_body_population",
           "write_body_corridors"]


@dataclass(frozen=True)
class PopulationOptions:
    n_subjects: int = 1000  #: N (population size; the study simulates 3 N per condition)
    seed: int = 0
    height_m: tuple[float, float] | None = None  #: (mean, SD) [m]; None = Table 1
    forearm_hand_kg: tuple[float, float] | None = None  #: (mean, SD) [kg]; None = Table 1
    #: (mean, SD) of body mass [kg]: the elbow takes m_fh = 0.0223 · body mass (docs/model.md §3) from
    #: it instead of sampling m_fh; the body samples it directly (default Table 1's weights)
    body_mass_kg: tuple[float, float] | None = None
    female_share: float = 0.0  #: the body's probability of a female subject
    cv: float = 0.2  #: log-SD of the kp, ki, c_ext factors
    latency_sd: float = 0.01  #: SD of the latency offset [s]

    def __post_init__(self):
        if not (isinstance(self.n_subjects, int) and self.n_subjects >= 10):
            raise InputError(f"n_subjects={self.n_subjects!r} must be an integer >= 10")
        for name in ("cv", "latency_sd"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"{name}={v!r} must be finite and >= 0")
        if not (np.isfinite(self.female_share) and 0 <= self.female_share <= 1):
            raise InputError(f"female_share={self.female_share!r} must lie in [0, 1]")
        if self.body_mass_kg is not None and self.forearm_hand_kg is not None:
            raise InputError("give the forearm+hand mass distribution or the body mass distribution, not both")
        for name in ("height_m", "forearm_hand_kg", "body_mass_kg"):
            v = getattr(self, name)
            if v is not None and not (len(v) == 2 and np.isfinite(v).all() and v[0] > 0 and v[1] >= 0):
                raise InputError(f"{name}={v!r} must be (mean > 0, SD >= 0)")


def first_order_shares(fA, fB, fAB) -> tuple[float, float]:
    """First-order indices of anthropometry (X) and control (Z) from three runs (pick-freeze).

    AB = (X from B, Z from A). Saltelli 2010: S_X = mean(fB · (fAB − fA)) / V. For Z, AB shares Z
    with A, so the Jansen-type form S_Z = 1 − mean((fA − fAB)²) / (2 V) (the total effect of X,
    subtracted) estimates V[E[f|Z]]/V. V = Var of fA and fB pooled.
    """
    fA, fB, fAB = (np.asarray(v, float) for v in (fA, fB, fAB))
    v = float(np.var(np.concatenate([fA, fB]), ddof=1))
    if not v > 0:
        return float("nan"), float("nan")
    m = float(np.mean(np.concatenate([fA, fB])))  # centring cuts the estimator's variance (|mean| >> SD here)
    s_x = float(np.mean((fB - m) * (fAB - fA)) / v)
    s_z = float(1.0 - np.mean((fA - fAB) ** 2) / (2 * v))
    return s_x, s_z


def _scalar(y, how, scale):
    return {"min": y.min(1), "max": y.max(1), "final": y[:, -1]}[how] * scale


def run_population(conditions, opts: PopulationOptions = PopulationOptions(), references: dict | None = None,
                   protocol=None, *, model="elbow", progress: bool = False) -> dict:
    """Simulate the population of ``model`` (a :class:`jaxelbow.model.Model` or a registered name:
    "elbow", "body") by its ``population`` design for each condition (float32); returns per
    condition the predicted corridors ({channel: Corridor}, SI; the design's first corridor channel
    also as ``predicted``), the scalar outputs of population A and their variance shares; scores the
    predicted mean against the test ``references`` ({condition: Reference}) with exact CORA when given."""
    import jax  # deferred: JAX on first use

    m = get_model(model) if isinstance(model, str) else model
    design = m.population
    if design is None:
        raise InputError(f"model {m.name!r} has no population design (its population member is None)")
    for cond, ref in (references or {}).items():
        missing = [ch for ch in ref.channel_names if ch not in design.corridor_channels]
        if missing:
            raise InputError(f"the reference of {cond} has channel {missing[0]!r}, which the {m.name} population does "
                             f"not predict ({', '.join(design.corridor_channels)})")
    protocol = protocol or m.default_protocol
    dist = design.distribution(opts)
    n = opts.n_subjects
    t = np.asarray(m.output_times(protocol), float)
    results = {"distribution": {**dist, "cv": opts.cv, "latency_sd_s": opts.latency_sd, "n_subjects": n,
                                "seed": opts.seed},
               "conditions": {}}

    bar = _progress(total=len(conditions) * 3 * n, unit="run", desc=f"{m.name} population", enabled=progress)
    try:
        for ci, cond in enumerate(conditions):
            rng = np.random.default_rng([opts.seed, ci])
            XA, XB = design.subjects(n, rng, dist), design.subjects(n, rng, dist)
            ZA, ZB = (design.controls(n, rng, opts) for _ in range(2))
            X = np.concatenate([XA, XB, XB])  # A, B, AB (anthropometry of B, control of A)
            Z = np.concatenate([ZA, ZB, ZA])
            P, S = design.params(cond, Z, protocol), m.Subject(*(X.T.astype(np.float32)))
            keep = {c for _, c, _, _ in design.outputs} | set(design.corridor_channels)
            # blocks of one size (one compilation, a moving bar), balanced so that little is padding
            block = 3 * n if not design.block else -(-3 * n // -(-3 * n // design.block))
            parts = []
            for i in range(0, 3 * n, block):
                idx = np.minimum(np.arange(i, i + block), 3 * n - 1)  # the last block padded with the last run
                with precision.batch():
                    out = m.simulate_channels(jax.tree.map(lambda a: a[idx], P), jax.tree.map(lambda a: a[idx], S), protocol)
                    parts.append({k: np.asarray(out[k], float)[: min(block, 3 * n - i)] for k in keep})
                bar.update(min(block, 3 * n - i))
            ch = {k: np.concatenate([p[k] for p in parts]) for k in keep}
            finite = np.all([np.isfinite(y).all(axis=1) for y in ch.values()], axis=0)
            if not finite.all():
                raise InputError(f"{cond}: {int((~finite).sum())} simulated subjects diverged; lower cv/latency_sd")
            predicted = {}
            for c in design.corridor_channels:
                yA = ch[c][:n]
                mean, sd = yA.mean(0), yA.std(0, ddof=1)
                predicted[c] = Corridor(t, mean, mean - sd, mean + sd, mean - 2 * sd, mean + 2 * sd, sd)
            shares, values = {}, {}
            for name, c, how, scale in design.outputs:
                y = ch[c]
                fA, fB, fAB = (_scalar(y[k * n:(k + 1) * n], how, scale) for k in range(3))
                s_a, s_c = first_order_shares(fA, fB, fAB)
                shares[name] = {"anthropometry": s_a, "control": s_c, "interaction": 1 - s_a - s_c,
                                "sd": float(np.std(fA, ddof=1))}
                values[name] = fA
            entry = {"corridors": predicted, "shares": shares, **values,
                     "predicted": predicted[design.corridor_channels[0]]}
            if references is not None:
                entry["cora_vs_test"] = _score(references[cond], predicted)
            results["conditions"][cond] = entry
    finally:
        bar.close()
    return results


def _shares(sh: dict) -> tuple[str, str]:
    """The variance shares as a figure says them, in two parts: the first-order shares of
    anthropometry and control, and the interaction (the rest), so that the three add up to 100 %
    (estimates: one may come out slightly negative at small N)."""
    pct = {k: f"{round(sh[k], 2) + 0.0:.0%}" for k in ("anthropometry", "control", "interaction")}  # no "-0%"
    return f"anthropometry {pct['anthropometry']}, control {pct['control']} (first-order)", f"interaction {pct['interaction']}"


def _score(reference, predicted) -> float:
    """Exact CORA (float64) of the predicted means (``{channel: Corridor}``) against the test: its
    corridor bands where every channel has them (the elbow's test corridors), else its mean traces
    (the body's digitised test traces), channels combined with the reference's weights."""

    mode = "corridors" if all(ch.corridor is not None for ch in reference.channels) else "mean"
    response = {ch.name: np.asarray(predicted[ch.name].mean, np.float64)[None] for ch in reference.channels}
    with precision.analysis():
        return float(score(reference.with_mode(mode), response).total[0])


def plot_population(path, results: dict, corridors: dict | None, *, reference_label: str | None = None) -> None:
    """Fig. 3 style: one panel per condition, test corridor (grey bands) and the predicted
    population mean ± 1/± 2 SD (coloured), hand displacement [mm] against time [ms]."""
    import matplotlib  # deferred: matplotlib, figures only

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # deferred: matplotlib, figures only

    conds = list(results["conditions"])
    ncol = 2 if len(conds) > 1 else 1
    nrow = -(-len(conds) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(6 * ncol, 4.2 * nrow), squeeze=False, sharex=True, sharey=True,
                             constrained_layout=True)
    for ax, cond in zip(axes.flat, conds):
        e = results["conditions"][cond]
        p = e["predicted"]
        tm = p.time * 1e3
        if corridors is not None:
            c = corridors[cond]
            ct = np.asarray(c.time) * 1e3
            ax.fill_between(ct, c.outer_lower * 1e3, c.outer_upper * 1e3, color="0.85", label="test mean ± 2 SD")
            ax.fill_between(ct, c.inner_lower * 1e3, c.inner_upper * 1e3, color="0.65", label="test mean ± 1 SD")
            ax.plot(ct, c.mean * 1e3, color="k", lw=1.5, label="test mean")
        ax.plot(tm, p.mean * 1e3, color="C0", lw=1.8, label="predicted mean")
        ax.plot(tm, p.inner_lower * 1e3, color="C0", ls="--", lw=1, label="predicted ± 1 SD")
        ax.plot(tm, p.inner_upper * 1e3, color="C0", ls="--", lw=1)
        ax.plot(tm, p.outer_lower * 1e3, color="C1", ls=":", lw=1.2, label="predicted ± 2 SD")
        ax.plot(tm, p.outer_upper * 1e3, color="C1", ls=":", lw=1.2)
        lines = [CONDITION_LABELS[cond]] + ([e["subtitle"]] if e.get("subtitle") else [])
        if "shares" in e:
            lines.append("peak-drop variance: " + ", ".join(_shares(e["shares"]["peak_mm"])))
        if "cora_vs_test" in e:
            lines.append(f"CORA of the predicted mean {e['cora_vs_test']:.3f}")
        ax.set_title("\n".join(lines), fontsize=9)
        ax.axhline(0, color="0.6", lw=0.6)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time after cut [ms]")
    for ax in axes[:, 0]:
        ax.set_ylabel("hand vertical displacement [mm]")
    for ax in list(axes.flat)[len(conds):]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7, loc="lower right")
    what = "" if corridors is None else " vs test corridors" + (f" ({reference_label})" if reference_label else "")
    if "title" in results:
        fig.suptitle(results["title"] + what)
    else:
        fig.suptitle(f"Population of {results['distribution']['n_subjects']} sampled subjects x control parameters{what}")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


#: how the body population's figure and corridor file show each channel: (label, SI -> unit, unit)
BODY_CHANNEL_DISPLAY = {"head_x": ("head CoG forward", 1e3, "mm"), "t1_x": ("T1 forward", 1e3, "mm"),
                        "head_pitch": ("head forward flexion", 180 / np.pi, "deg")}


def plot_body_population(path, results: dict, *, scenario: str = "", references: dict | None = None) -> None:
    """One row per condition, one column per channel: the predicted population mean ± 1 and ± 2 SD,
    with the test trace of each channel the ``references`` hold (and the CORA against them)."""
    import matplotlib  # deferred: matplotlib, figures only

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # deferred: matplotlib, figures only



    outputs = get_model("body").population.outputs  # the scalar output whose variance each panel states
    conds = list(results["conditions"])
    chans = list(results["conditions"][conds[0]]["corridors"])
    fig, axes = plt.subplots(len(conds), len(chans), figsize=(4.6 * len(chans), 3.3 * len(conds)), squeeze=False,
                             sharex=True, constrained_layout=True)
    for r, cond in enumerate(conds):
        e = results["conditions"][cond]
        for c, ch in enumerate(chans):
            ax = axes[r, c]
            label, scale, unit = BODY_CHANNEL_DISPLAY[ch]
            p = e["corridors"][ch]
            tm = p.time * 1e3
            ax.fill_between(tm, p.outer_lower * scale, p.outer_upper * scale, color="C0", alpha=0.15, lw=0,
                            label="predicted ± 2 SD")
            ax.fill_between(tm, p.inner_lower * scale, p.inner_upper * scale, color="C0", alpha=0.3, lw=0,
                            label="predicted ± 1 SD")
            ax.plot(tm, p.mean * scale, color="C0", lw=1.8, label="predicted mean")
            ref = None if references is None else references.get(cond)
            if ref is not None and ch in ref.channel_names:
                ax.plot(ref.time * 1e3, ref.channel(ch).mean * scale, color="k", lw=1.6, ls="--", label="test")
            sh = e["shares"][next(name for name, channel, _, _ in outputs if channel == ch)]
            extra = f"; CORA vs test {e['cora_vs_test']:.3f}" if ref is not None and c == 0 else ""
            first, rest = _shares(sh)  # the body's panels are narrow: one part a line
            ax.set_title(f"{cond}: {label}\npeak variance: {first}\n{rest}{extra}", fontsize=9)
            ax.set_ylabel(f"{label} [{unit}]")
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time after the pulse onset [ms]")
    axes[0, 0].legend(fontsize=7, loc="upper left")
    n = results["distribution"]["n_subjects"]
    fig.suptitle(f"Whole-body population of {n} sampled occupants x control parameters"
                 + (f", {scenario}" if scenario else "")
                 + (" (model predictions, no test data)" if references is None else " against test traces"))
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def write_body_corridors(path, results: dict) -> None:
    """The body population's predicted corridors as a tidy CSV (docs/formats.md), atomically:
    ``condition, channel, unit, time_s, mean, sd, inner_lower, inner_upper, outer_lower, outer_upper,
    n_traces``, values in the channel's unit (mm, deg)."""

    n = results["distribution"]["n_subjects"]
    with atomic_write(path, newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["condition", "channel", "unit", "time_s", "mean", "sd", "inner_lower", "inner_upper", "outer_lower",
                    "outer_upper", "n_traces"])
        for cond, e in results["conditions"].items():
            for ch, p in e["corridors"].items():
                _, scale, unit = BODY_CHANNEL_DISPLAY[ch]
                curves = [np.asarray(getattr(p, f)) * scale for f in
                          ("mean", "sd", "inner_lower", "inner_upper", "outer_lower", "outer_upper")]
                for i, ti in enumerate(np.asarray(p.time)):
                    w.writerow([cond, ch, unit, f"{ti:.6f}", *(f"{c[i]:.4f}" for c in curves), n])


def write_population_summary(out, res, per_condition: dict, **top) -> None:
    """``population_summary.json`` (atomically): ``top`` keys, the distribution, per condition the
    variance shares (plus ``per_condition``'s entries), and the estimator."""
    summary = {**top, "distribution": res["distribution"],
               "conditions": {c: {"shares": e["shares"], **per_condition.get(c, {})} for c, e in res["conditions"].items()},
               "estimator": "first-order Sobol indices of the groups (anthropometry, control) by pick-freeze, "
                            "3 N simulations per condition (jaxelbow.sweep.population docstring)"}
    with atomic_write(out / "population_summary.json") as fh:
        json.dump(summary, fh, indent=1)
