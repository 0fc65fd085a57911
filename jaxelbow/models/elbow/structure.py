"""The elbow's ``paper`` fit structure: the hypotheses of Han & Choi as shared quantities
(docs/model.md §5).

    k shared by all conditions (stiffness carries inter-subject variation, not condition);
    tensed damping c_tensed in both directions; relaxed c_ext_relaxed in extension and c_tensed in
    flexion (tensing changes the damping); K_p set by recognition (kp_open, kp_closed) with one
    ki; relaxed gains = tensed gains × relaxed_gain_factor (paper: 0.35); latency_closed for closed
    eyes only (paper: 30 ms), open eyes none; K_d shared (paper: 0, fixed unless freed).
"""

from __future__ import annotations

from typing import Sequence

from ...structure import Quantity, Structure, check_free
from .params import PARAM_UNITS, ElbowParams
from .presets import BOUNDS, CLOSED_EYE_LATENCY, CONDITIONS, PRESETS, RELAXED_GAIN_FACTOR

__all__ = ["paper_structure", "paper_activation_structure", "paper_kd_structure"]

#: start value and bounds of the activation time constants of the ``paper+activation`` extension [s]
ACTIVATION_START = 0.02
ACTIVATION_BOUNDS = (0.002, 0.1)


def _paper_quantities(conditions):
    relaxed = tuple(c for c in conditions if c.endswith("relaxed"))
    open_ = tuple(c for c in conditions if c.startswith("open"))
    closed = tuple(c for c in conditions if c.startswith("closed"))
    ot, ct = PRESETS["open_eye_tensed"], PRESETS["closed_eye_tensed"]
    qs = [
        Quantity("k", BOUNDS["k"], ot.k, PARAM_UNITS["k"], tuple(conditions), "passive stiffness, all conditions",
                 param="k"),
        Quantity("c_tensed", BOUNDS["c_ext"], ot.c_ext, PARAM_UNITS["c_ext"], tuple(conditions),
                 "damping when tensed (both directions) and in flexion when relaxed"),
        Quantity("c_ext_relaxed", BOUNDS["c_ext"], PRESETS["open_eye_relaxed"].c_ext, PARAM_UNITS["c_ext"], relaxed,
                 "extension damping when relaxed", param="c_ext"),
        Quantity("kp_open", BOUNDS["kp"], ot.kp, PARAM_UNITS["kp"], open_, "proportional gain, eyes open (tensed)", param="kp"),
        Quantity("kp_closed", BOUNDS["kp"], ct.kp, PARAM_UNITS["kp"], closed, "proportional gain, eyes closed (tensed)", param="kp"),
        Quantity("ki", BOUNDS["ki"], ot.ki, PARAM_UNITS["ki"], tuple(conditions), "integral gain (tensed)", param="ki"),
        Quantity("kd", BOUNDS["kd"], ot.kd, PARAM_UNITS["kd"], tuple(conditions), "derivative gain (tensed)", param="kd"),
        Quantity("relaxed_gain_factor", (0.02, 2.0), RELAXED_GAIN_FACTOR, "-", relaxed,
                 "relaxed gains / tensed gains"),
        Quantity("latency_closed", BOUNDS["latency"], CLOSED_EYE_LATENCY, "s", closed, "reflex latency, eyes closed", param="latency"),
    ]
    return tuple(q for q in qs if q.conditions)


def _activation_quantities(conditions):
    tensed = tuple(c for c in conditions if c.endswith("tensed"))
    relaxed = tuple(c for c in conditions if c.endswith("relaxed"))
    qs = [Quantity("tau_tensed", ACTIVATION_BOUNDS, ACTIVATION_START, "s", tensed,
                   "activation time constant of the active torque, tensed (not in the paper)", published=False,
                   param="activation_tau"),
          Quantity("tau_relaxed", ACTIVATION_BOUNDS, ACTIVATION_START, "s", relaxed,
                   "activation time constant of the active torque, relaxed (not in the paper)", published=False,
                   param="activation_tau")]
    return tuple(q for q in qs if q.conditions)


def _paper_build(v):
    out = {}
    for c in CONDITIONS:
        eyes, state = c.split("_eye_")
        factor = 1.0 if state == "tensed" else v["relaxed_gain_factor"]
        out[c] = ElbowParams(
            k=v["k"],
            c_ext=v["c_tensed"] if state == "tensed" else v["c_ext_relaxed"],
            c_flex=v["c_tensed"],
            kp=(v["kp_open"] if eyes == "open" else v["kp_closed"]) * factor,
            ki=v["ki"] * factor,
            kd=v["kd"] * factor,
            latency=v["latency_closed"] if eyes == "closed" else 0.0 * v["k"],
            # activation dynamics only in the extension (0 = off)
            activation_tau=v.get(f"tau_{state}", 0.0 * v["k"]),
        )
    return out


def paper_structure(model, conditions: Sequence[str] = CONDITIONS, free: Sequence[str] | None = None, *,
                    name: str = "paper", activation: bool = False, kd: bool = False) -> Structure:
    """The paper's structure on ``conditions`` (a subset keeps only the quantities acting on it).
    Extensions (model selection, docs/fitting.md): ``activation`` adds first-order activation
    dynamics on the active torque with one time constant for tensed and one for relaxed
    (``tau_tensed``, ``tau_relaxed``; not in the paper); ``kd`` frees the derivative gain, which
    the paper dropped."""

    conditions = tuple(conditions)
    quantities = _paper_quantities(conditions) + (_activation_quantities(conditions) if activation else ())
    names = tuple(q.name for q in quantities)
    if free is None:
        free = tuple(n for n in names if n != "kd" or kd)  # the paper dropped K_d as insensitive
    check_free(free, names, name)
    # quantities that act on none of the chosen conditions are absent; the build still needs a value
    every = {q.name: q.paper for q in _paper_quantities(CONDITIONS) + (_activation_quantities(CONDITIONS)
                                                                        if activation else ())}
    return Structure(name, conditions, quantities, tuple(free),
                     lambda v: {c: _paper_build({**every, **v})[c] for c in conditions}, model)


def paper_activation_structure(model, conditions: Sequence[str] = CONDITIONS,
                               free: Sequence[str] | None = None) -> Structure:
    """``paper+activation``: the paper's structure plus activation dynamics (tau_tensed, tau_relaxed)."""
    return paper_structure(model, conditions, free, name="paper+activation", activation=True)


def paper_kd_structure(model, conditions: Sequence[str] = CONDITIONS, free: Sequence[str] | None = None) -> Structure:
    """``paper+kd``: the paper's structure with the derivative gain K_d fitted."""
    return paper_structure(model, conditions, free, name="paper+kd", kd=True)
