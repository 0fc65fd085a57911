"""The paper's four conditions, their parameters and the fitting bounds: the one source of truth.

Unit reading (docs/model.md §5). Han & Choi's Table 3 prints K_p = 80 "kN·m/rad", K_i = 15
"kN·m/(rad·s)" and damping 1.5 "kN·m·s/rad". Read literally, K_p = 80 kN·m/rad would let the 3 kg
jerk load move the hand by a few hundredths of a millimetre, while the tests show 50–200 mm. The
numbers fit LS-DYNA's kN–mm–ms unit system, where 1 kN·mm = 1 N·m: K_p = 80 N·m/rad,
K_i = 15 N·m/(rad·s), c = 1.5 N·m·s/rad, k = 0.1 N·m/rad. That reading gives peak hand drops of
about 55–205 mm, which is what the test figures show, so it is the default everywhere.
``PAPER_TABLE3_PRINTED`` keeps the numbers as printed, with their printed units.
"""

from __future__ import annotations

from typing import Mapping

from ...errors import InputError
from .params import ElbowParams

__all__ = [
    "CONDITIONS",
    "CONDITION_LABELS",
    "PRESETS",
    "preset",
    "BOUNDS",
    "RELAXED_GAIN_FACTOR",
    "CLOSED_EYE_LATENCY",
    "PAPER_CORA",
    "PAPER_INTRA_SUBJECT_CORA_MEAN",
    "PAPER_TABLE3_PRINTED",
    "check_condition",
]

#: Condition keys (docs/model.md §1), in the paper's column order.
CONDITIONS: tuple[str, ...] = ("open_eye_tensed", "closed_eye_tensed", "open_eye_relaxed", "closed_eye_relaxed")

CONDITION_LABELS: Mapping[str, str] = {
    "open_eye_tensed": "Open eye, tensed (co-contraction, recognised)",
    "closed_eye_tensed": "Closed eye, tensed (co-contraction, unrecognised)",
    "open_eye_relaxed": "Open eye, relaxed (single contraction, recognised)",
    "closed_eye_relaxed": "Closed eye, relaxed (single contraction, unrecognised)",
}

#: Paper hypothesis (3): relaxed gains are the tensed gains times this factor.
RELAXED_GAIN_FACTOR = 0.35
#: Paper hypothesis (4): closed eyes add this reflex latency [s].
CLOSED_EYE_LATENCY = 0.030

_KP = {"open": 80.0, "closed": 50.0}
_KI = 15.0


def _make(eyes: str, state: str) -> ElbowParams:
    factor = 1.0 if state == "tensed" else RELAXED_GAIN_FACTOR
    return ElbowParams(
        k=0.1,
        c_ext=1.5 if state == "tensed" else 0.5,
        c_flex=1.5,
        kp=_KP[eyes] * factor,
        ki=_KI * factor,
        kd=0.0,
        latency=CLOSED_EYE_LATENCY if eyes == "closed" else 0.0,
    )


#: docs/model.md §5 (the paper's Table 3 in the SI reading above).
PRESETS: Mapping[str, ElbowParams] = {
    f"{eyes}_eye_{state}": _make(eyes, state) for state in ("tensed", "relaxed") for eyes in ("open", "closed")
}
PRESETS = {c: PRESETS[c] for c in CONDITIONS}

#: Table 3 as printed (values with the printed units), for reports that show both readings.
PAPER_TABLE3_PRINTED = {
    "k": (0.1, "kN*m/rad"),
    "c_ext": ({"tensed": 1.5, "relaxed": 0.5}, "kN*m*s/rad"),
    "c_flex": (1.5, "kN*m*s/rad"),
    "kp": ({"open": 80.0, "closed": 50.0}, "kN*m/rad"),
    "ki": (15.0, "kN*m/(rad*s)"),
    "kd": (0.0, "kN*m*s/rad"),
    "relaxed_gain_factor": (RELAXED_GAIN_FACTOR, "-"),
    "latency": ({"open": 0.0, "closed": 30.0}, "ms"),
}

#: The paper's CORA of its simulation against the test (Table 3).
PAPER_CORA: Mapping[str, float] = dict(zip(CONDITIONS, (0.916, 0.897, 0.950, 0.892)))
#: Means of the paper's intra-subject CORA (trial 2 vs trial 1, Table 2).
PAPER_INTRA_SUBJECT_CORA_MEAN: Mapping[str, float] = dict(zip(CONDITIONS, (0.693, 0.787, 0.875, 0.785)))

#: Physical bounds for fitting and sweeping (SI): (lower, upper). The default integration step is
#: shown accurate to 0.25 mm over this box for responses whose hand stays within 250 mm
#: (tests/test_simulate.py::test_step_halving_convergence, benchmarks/step_accuracy.py).
BOUNDS: Mapping[str, tuple[float, float]] = {
    "k": (0.0, 50.0),
    "c_ext": (0.01, 10.0),
    "c_flex": (0.01, 10.0),
    "kp": (0.0, 300.0),
    "ki": (0.0, 200.0),
    "kd": (0.0, 5.0),
    "latency": (0.0, 0.15),
    "activation_tau": (0.0, 0.1),
}


def check_condition(condition: str) -> str:
    if condition not in PRESETS:
        raise InputError(f"unknown condition {condition!r}; valid: {', '.join(CONDITIONS)}")
    return condition


def preset(condition: str) -> ElbowParams:
    """The paper's parameters for ``condition`` (docs/model.md §5)."""
    return PRESETS[check_condition(condition)]
