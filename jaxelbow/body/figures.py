"""Figures of whole-body runs: stick figures at keyframes and the channels' time histories.

:func:`plot_body_run` draws a sagittal (x forward, up) and a frontal (y right, up) stick figure at
0, 100, 200, … ms up to 800 ms (colour from early to late), and the time histories of the forward displacement of
head CoG, T1, upper sternum and pelvis, the head and torso flexion, and the belt force. Positions are
relative to the vehicle (the J211 frame, shown with up = −z so the occupant stands upright). Where
``literature`` is set (the shipped braking scenario), the peak head and chest forward displacement of
Carlsson & Davidsson (2011) in real-traffic braking are drawn as mean ± SD bars beside the curves:
context, not a corridor (their load was milder and longer than the 1.1 g pulse).
Files are written through :func:`jaxelbow._io.atomic_path` with the Agg backend.
"""

from __future__ import annotations

import numpy as np

from .._io import atomic_path
from ..errors import InputError

__all__ = ["plot_body_run", "STICK_CHAINS", "KEYFRAME_STEP_S", "KEYFRAME_END_S"]

#: Keyframe spacing of the stick figures [s], and the last keyframe's latest time (the motion's first
#: swing; later frames would hide it).
KEYFRAME_STEP_S = 0.1
KEYFRAME_END_S = 0.8

# indices into BodyOutputs.stick: 0..14 segment origins (SEGMENTS order), then STICK_SITES
_SEG = {s: i for i, s in enumerate(("pelvis", "abdomen", "thorax", "neck", "head", "upper_arm_r", "forearm_hand_r",
                                    "upper_arm_l", "forearm_hand_l", "thigh_r", "shank_r", "foot_r", "thigh_l",
                                    "shank_l", "foot_l"))}
_SITE = {s: 15 + i for i, s in enumerate(("grip_r", "grip_l", "toe_r", "toe_l", "head_cg"))}
_P = {**_SEG, **_SITE}
#: Polylines of the stick figure (names of segment origins and sites).
STICK_CHAINS = (
    ("pelvis", "abdomen", "thorax", "neck", "head", "head_cg"),
    ("neck", "upper_arm_r", "forearm_hand_r", "grip_r"),
    ("neck", "upper_arm_l", "forearm_hand_l", "grip_l"),
    ("thigh_r", "shank_r", "foot_r", "toe_r"),
    ("thigh_l", "shank_l", "foot_l", "toe_l"),
    ("thigh_r", "pelvis", "thigh_l"),
)

# literature context for 1.1 g-class braking: (mean, SD) peak forward displacement [mm]
_CARLSSON_2011 = {"head": (97.0, 47.0), "chest": (55.0, 26.0)}


def _check_order():
    from .anthropometry import SEGMENTS
    from .rollout import STICK_SITES

    if tuple(_SEG) != tuple(SEGMENTS) or tuple(_SITE) != tuple(STICK_SITES):
        raise InputError("stick-figure point order differs from the rollout's (jaxelbow.body.figures)")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path):
    plt = _plt()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format=str(path).rsplit(".", 1)[-1] if "." in str(path) else "png")
    plt.close(fig)


def plot_body_run(path, out, title: str, *, literature: bool = False):
    """Stick figures and channel histories of one run (:class:`jaxelbow.body.rollout.BodyOutputs`
    with ``save="trajectory"``); returns the figure (closed, axes inspectable)."""
    _check_order()
    if out.stick is None:
        raise InputError("the figure needs the stick-figure points: simulate with save='trajectory'")
    stick = np.asarray(out.stick)
    if stick.ndim != 3:
        raise InputError("plot_body_run takes the outputs of one parameter set")
    plt = _plt()
    from matplotlib import cm

    t = np.asarray(out.time)
    keys = [int(np.argmin(np.abs(t - tk))) for tk in np.arange(0.0, min(t[-1], KEYFRAME_END_S) + 1e-9, KEYFRAME_STEP_S)]
    colours = cm.viridis(np.linspace(0, 1, len(keys)))
    fig = plt.figure(figsize=(13, 8), constrained_layout=True)
    grid = fig.add_gridspec(3, 3, height_ratios=(1.4, 1, 1))
    ax_s, ax_f = fig.add_subplot(grid[:, 0]), fig.add_subplot(grid[:, 1])
    ax_x, ax_a, ax_b = (fig.add_subplot(grid[i, 2]) for i in range(3))
    fig.suptitle(title)
    for k, col in zip(keys, colours):
        p = stick[k] * 1e3  # J211 [mm]
        for chain in STICK_CHAINS:
            idx = [_P[n] for n in chain]
            ax_s.plot(p[idx, 0], -p[idx, 2], color=col, lw=1.2)
            ax_f.plot(p[idx, 1], -p[idx, 2], color=col, lw=1.2)
        ax_s.plot([], [], color=col, label=f"{t[k] * 1e3:.0f} ms")
    for ax, xl, name in ((ax_s, "x forward [mm]", "sagittal"), (ax_f, "y right [mm]", "frontal (seen from behind)")):
        ax.set_aspect("equal")
        ax.set_xlabel(xl)
        ax.set_ylabel("up (−z) [mm]")
        ax.set_title(f"{name}, relative to the vehicle")
        ax.grid(alpha=0.3)
    ax_s.legend(fontsize=7, loc="lower left", ncol=2)
    t_ms = t * 1e3
    pts = np.asarray(out.points) * 1e3
    for i, (name, lab) in enumerate((("head", "head CoG"), ("t1", "T1"), ("chest", "upper sternum"),
                                     ("pelvis", "pelvis (H-point)"))):
        ax_x.plot(t_ms, pts[:, i, 0], label=lab, color=f"C{i}")
        if name in ("head", "pelvis"):  # lateral (J211 y, to the right): dashed
            ax_x.plot(t_ms, pts[:, i, 1], color=f"C{i}", ls="--", lw=1.0)  # said by the axis label
        if literature and name in _CARLSSON_2011:
            m, sd = _CARLSSON_2011[name]
            ax_x.errorbar([t_ms[-1] * (1.04 + 0.03 * i)], [m], yerr=[sd], fmt="s", color=f"C{i}", capsize=3,
                          label=f"{lab}: real-traffic braking peak ± SD (Carlsson & Davidsson 2011; milder load)")
    ax_x.set_ylabel("forward, right (--) [mm]")
    ax_x.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2, frameon=False)
    ax_a.plot(t_ms, -np.degrees(np.asarray(out.head_angle)[:, 1]), label="head", color="C0")
    ax_a.plot(t_ms, -np.degrees(np.asarray(out.torso_angle)[:, 1]), label="torso (thorax)", color="C1")
    # J211 roll (about x forward, y right, z down): positive lowers the right side
    ax_a.plot(t_ms, np.degrees(np.asarray(out.head_angle)[:, 0]), color="C0", ls="--", lw=1.0, label="head, lean right")
    ax_a.plot(t_ms, np.degrees(np.asarray(out.torso_angle)[:, 0]), color="C1", ls="--", lw=1.0,
              label="torso, lean right")
    ax_a.set_ylabel("flexion, lean right (--) [deg]")
    ax_a.legend(fontsize=7)
    ax_b.plot(t_ms, np.asarray(out.belt_force), color="k")
    ax_b.set_ylabel("belt force [N]")
    ax_b.set_xlabel("time [ms]")
    for ax in (ax_x, ax_a, ax_b):
        ax.grid(alpha=0.3)
        ax.axvline(0, color="0.6", lw=0.8)
    _save(fig, path)
    return fig
