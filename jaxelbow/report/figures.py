"""Figures in the style of the paper (Han & Choi 2016): Fig. 2 trials, Fig. 3 corridors, Fig. 5 fit.

Each function draws four panels (2 x 2, one per condition, in the paper's order, titled with the
condition in words), writes the file through :func:`jaxelbow._io.atomic_path` with the Agg
backend, closes the figure and returns it (its ``axes`` stay inspectable). Data come in SI
(seconds, metres) and are plotted in ms and mm. ``label`` is appended to the figure title: pass
``"(synthetic virtual volunteers)"`` for the shipped dataset.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .._io import atomic_path, pyplot, save_figure
from ..errors import InputError
from ..metrics import Corridor
from ..models.elbow.presets import CONDITION_LABELS, CONDITIONS

__all__ = ["plot_trajectory", "plot_trials", "plot_corridors", "plot_simulation_vs_test"]

_X_LABEL = "time after cut [ms]"
_Y_LABEL = "hand vertical displacement [mm]"


def _figure(title: str):
    import matplotlib  # deferred: matplotlib, figures only

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # deferred: matplotlib, figures only

    fig, axes = plt.subplots(2, 2, figsize=(11, 8), sharex=True, constrained_layout=True)
    fig.suptitle(title)
    return fig, axes.ravel()


def _legend_below(fig, axes) -> None:
    """One legend below the panels (from the first panel that has curves), off every curve."""
    for ax in axes:
        handles, labels = ax.get_legend_handles_labels()
        if handles:
            fig.legend(handles, labels, loc="outside lower center", ncol=min(len(handles), 6), fontsize=9)
            return


def _finish(fig, axes, path) -> None:
    import matplotlib.pyplot as plt  # deferred: matplotlib, figures only

    for i, ax in enumerate(axes):
        ax.axhline(0, color="0.75", lw=0.8, zorder=0)
        ax.set_axisbelow(True)
        ax.grid(True, color="0.92", zorder=0)
        if i >= 2:
            ax.set_xlabel(_X_LABEL)
        if i % 2 == 0:
            ax.set_ylabel(_Y_LABEL)
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format=fmt)
    plt.close(fig)


def _title(base: str, label: str | None) -> str:
    return f"{base} {label}" if label else base


def _corridor(value):
    return value if isinstance(value, Corridor) else value[0]



def _bands(ax, c, color, alphas, labels):
    """Outer then inner corridor band of ``c`` in mm; returns the time axis in ms."""
    t = np.asarray(c.time) * 1e3
    for (lo, hi), alpha, label in zip((("outer_lower", "outer_upper"), ("inner_lower", "inner_upper")), alphas, labels):
        ax.fill_between(t, np.asarray(getattr(c, lo)) * 1e3, np.asarray(getattr(c, hi)) * 1e3, color=color,
                        alpha=alpha, lw=0, label=label)
    return t


def plot_trials(path, responses, subject: int, *, label: str | None = None, conditions=CONDITIONS):
    """Fig. 2 style: one subject's trials (trial 1 vs trial 2, or all present), four panels.

    ``responses``: a :class:`jaxelbow.formats.dataset.ResponseSet`. Samples are drawn as markers joined by
    lines (video frames), so the sampling is visible.
    """
    if subject not in responses.subjects():
        raise InputError(f"subject {subject!r} is not in the responses (have {responses.subjects()})")
    fig, axes = _figure(_title(f"Subject {subject}: trial-to-trial variation", label))
    styles = ("-o", "--s", ":^", "-.v")
    for ax, cond in zip(axes, conditions):
        ax.set_title(CONDITION_LABELS[cond], fontsize=10)
        trials = responses.trials(subject, cond)
        for j, tr in enumerate(trials):
            t, y = responses[(subject, cond, tr)]
            ax.plot(np.asarray(t) * 1e3, np.asarray(y) * 1e3, styles[j % len(styles)], ms=3, lw=1.2,
                    label=f"trial {tr}")
        if not trials:
            ax.text(0.5, 0.5, "no trials", transform=ax.transAxes, ha="center")
    _legend_below(fig, axes)
    _finish(fig, axes, path)
    return fig


def plot_corridors(path, corridors: Mapping, *, label: str | None = None, responses=None, conditions=CONDITIONS):
    """Fig. 3 style: per condition the mean, the ±1 SD (inner) and ±2 SD (outer) bands.

    ``corridors``: ``{condition: Corridor}`` or ``{condition: (Corridor, n)}`` (curves in metres).
    With ``responses``, each subject's trials are drawn thinly underneath.
    """
    fig, axes = _figure(_title("Inter-subject corridors: mean, ±1 SD and ±2 SD", label))
    for ax, cond in zip(axes, conditions):
        ax.set_title(CONDITION_LABELS[cond], fontsize=10)
        if cond not in corridors:
            ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center")
            continue
        c = _corridor(corridors[cond])
        t = _bands(ax, c, "C0", (0.15, 0.35), ("outer corridor (±2 SD)", "inner corridor (±1 SD)"))
        if responses is not None:
            for k, (tt, yy) in enumerate(responses.traces(cond)):
                ax.plot(np.asarray(tt) * 1e3, np.asarray(yy) * 1e3, color="0.45", lw=0.5, alpha=0.6,
                        label="trials" if k == 0 else None)
        ax.plot(t, np.asarray(c.mean) * 1e3, color="C0", lw=2, label="mean")
    _legend_below(fig, axes)
    _finish(fig, axes, path)
    return fig


def plot_corridor_kinds(path, corridors: Mapping, arcs: Mapping, *, label: str | None = None, conditions=CONDITIONS):
    """Both corridor kinds per condition: the time-based mean ± 1/± 2 SD bands (what CORA rates
    against) and ARCGen's arc-length average with its 1 SD and 2 SD corridors as lines
    (:mod:`jaxelbow.arclength`)."""
    fig, axes = _figure(_title("Corridors: time-based (bands) and arc-length ARCGen (lines)", label))
    for ax, cond in zip(axes, conditions):
        ax.set_title(CONDITION_LABELS[cond], fontsize=10)
        if cond not in corridors or cond not in arcs:
            ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center")
            continue
        c = _corridor(corridors[cond])
        t = _bands(ax, c, "C0", (0.12, 0.28), ("mean ±2 SD (time-based)", "mean ±1 SD (time-based)"))
        ax.plot(t, np.asarray(c.mean) * 1e3, color="C0", lw=1.8, label="mean (time-based)")
        a = arcs[cond]
        ax.plot(a.average[:, 0] * 1e3, a.average[:, 1] * 1e3, color="C3", lw=1.8, ls="--", label="ARCGen average")
        for k, (band, ls) in enumerate((("inner", "-"), ("outer", ":"))):
            for j, side in enumerate(getattr(a, band)):
                ax.plot(side[:, 0] * 1e3, side[:, 1] * 1e3, color="C3", lw=1.0, ls=ls,
                        label=f"ARCGen {k + 1} SD" if j == 0 else None)
    _legend_below(fig, axes)
    _finish(fig, axes, path)
    return fig


def plot_simulation_vs_test(path, simulations: Mapping, corridors: Mapping, cora: Mapping, *,
                            label: str | None = None, paper_cora: Mapping | None = None,
                            sim_label: str = "simulation", title: str | None = None, conditions=CONDITIONS):
    """Fig. 5 style: simulation against the test mean and corridors, CORA in each panel title.

    ``simulations``: ``{condition: (time [s], hand_y [m])}``; ``corridors``: ``{condition:
    Corridor}`` (or ``(Corridor, n)``); ``cora``: ``{condition: float or CoraRating}`` (its
    ``total`` is shown); ``paper_cora`` (e.g. :data:`jaxelbow.models.elbow.presets.PAPER_CORA`) is shown beside it.
    """
    missing = [c for c in conditions if c not in simulations or c not in corridors]
    if missing:
        raise InputError(f"plot_simulation_vs_test: no simulation or corridor for {', '.join(missing)}")
    fig, axes = _figure(_title(title or "Simulation against test corridors", label))
    for ax, cond in zip(axes, conditions):
        c = _corridor(corridors[cond])
        t = _bands(ax, c, "0.5", (0.15, 0.3), ("test ±2 SD", "test ±1 SD"))
        ax.plot(t, np.asarray(c.mean) * 1e3, color="k", lw=1.8, label="test mean")
        ts, ys = simulations[cond]
        ax.plot(np.asarray(ts) * 1e3, np.asarray(ys) * 1e3, color="C3", lw=1.8, ls="--", label=sim_label)
        head = CONDITION_LABELS[cond]
        if cond in cora:
            v = cora[cond]
            v = float(getattr(v, "total", v))
            score = f"CORA = {v:.3f}"
            if paper_cora and cond in paper_cora:
                score += f" (paper, vs its volunteers: {float(paper_cora[cond]):.3f})"  # context, not comparable
            head += "\n" + score
        ax.set_title(head, fontsize=10)
    # one legend below the panels, off every curve (in a panel it covered the late response)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=4, fontsize=9)
    _finish(fig, axes, path)
    return fig


def plot_trajectory(path, traj, title: str) -> None:
    """One simulated trajectory (``jaxelbow simulate --plot``, the elbow jerk test on the body): the hand's
    vertical displacement and the active and passive torques over time."""
    plt = pyplot()
    t_ms = np.asarray(traj.time) * 1e3
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True, constrained_layout=True)
    a1.plot(t_ms, np.asarray(traj.hand_y) * 1e3, color="C0")
    a1.set_ylabel("hand vertical displacement [mm]")
    a1.axhline(0, color="0.7", lw=0.8)
    a1.set_title(title)
    a2.plot(t_ms, np.asarray(traj.active_torque), label="active torque τ_a")
    a2.plot(t_ms, np.asarray(traj.passive_torque), label="passive torque τ_p")
    a2.set_xlabel("time [ms]")
    a2.set_ylabel("torque [N·m]")
    a2.legend()
    save_figure(fig, path, dpi=120)
