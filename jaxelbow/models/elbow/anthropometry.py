"""Forearm and hand geometry and inertia from anthropometry (docs/model.md §3, de Leva 1996 ratios).

Stage 1 of the pipeline: a :class:`Subject` (stature, forearm+hand mass) becomes an
:class:`ArmSegments` (lengths, masses, centres of mass, inertia about the elbow). Both are
NamedTuples of scalars or arrays, so a population of subjects is the same type with a leading
batch axis, and the conversion is traceable by JAX (population studies vary anthropometry).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import NamedTuple

import jax.numpy as jnp

from ...errors import InputError
from ...resources import subjects_csv

__all__ = [
    "Subject",
    "ArmSegments",
    "arm_segments",
    "AVERAGE_SUBJECT",
    "load_subjects",
    "subject_from_body_mass",
    "DE_LEVA",
    "FOREARM_HAND_PER_BODY_MASS",
]

#: de Leva (1996) male ratios used by docs/model.md §3 (the one place they are written down).
DE_LEVA = {
    "forearm_length_per_stature": 0.1545,
    "hand_length_per_stature": 0.1079,
    "forearm_mass_per_body_mass": 0.0162,
    "hand_mass_per_body_mass": 0.0061,
    "forearm_com_per_length": 0.4574,
    "hand_com_per_length": 0.3624,
    "forearm_gyration_per_length": 0.265,
    "hand_gyration_per_length": 0.235,
}
#: forearm + hand mass per body mass (docs/model.md §3: m_fh = 0.0223 · body mass when m_fh is unknown)
FOREARM_HAND_PER_BODY_MASS = DE_LEVA["forearm_mass_per_body_mass"] + DE_LEVA["hand_mass_per_body_mass"]
_FH = FOREARM_HAND_PER_BODY_MASS


class Subject(NamedTuple):
    """A test subject as the model sees them.

    height_m: stature H [m].
    forearm_hand_kg: forearm + hand mass m_fh [kg] (Table 1, computed by the authors with GEBOD).
    """

    height_m: float | jnp.ndarray
    forearm_hand_kg: float | jnp.ndarray


#: The average subject of Table 1 (the reference values of docs/model.md §6 use it).
AVERAGE_SUBJECT = Subject(height_m=1.72, forearm_hand_kg=1.714)


def subject_from_body_mass(height_m: float, body_mass_kg: float) -> Subject:
    """A subject whose forearm+hand mass is unknown: m_fh = 0.0223 · body mass (docs/model.md §3)."""
    return Subject(height_m=height_m, forearm_hand_kg=_FH * body_mass_kg)


class ArmSegments(NamedTuple):
    """Forearm + hand as rigid segments about the elbow axis (SI units)."""

    forearm_length: jnp.ndarray  # L_f [m], elbow -> wrist joint centre (jerk load point)
    hand_length: jnp.ndarray  # L_h [m], wrist -> fingertip
    forearm_mass: jnp.ndarray  # m_f [kg]
    hand_mass: jnp.ndarray  # m_h [kg]
    forearm_com: jnp.ndarray  # r_f [m] from the elbow
    grip: jnp.ndarray  # r_h [m] from the elbow: hand COM, grip point, static load, hand marker
    inertia: jnp.ndarray  # forearm + hand about the elbow axis [kg m^2] (no loads)
    gravity_moment: jnp.ndarray  # m_f r_f + m_h r_h [kg m] (no loads)


def arm_segments(subject: Subject) -> ArmSegments:
    """docs/model.md §3: lengths, masses, COMs and elbow-axis inertia from stature and m_fh."""
    H = jnp.asarray(subject.height_m)
    m_fh = jnp.asarray(subject.forearm_hand_kg)
    r = DE_LEVA
    L_f = r["forearm_length_per_stature"] * H
    L_h = r["hand_length_per_stature"] * H
    m_f = m_fh * (r["forearm_mass_per_body_mass"] / _FH)
    m_h = m_fh * (r["hand_mass_per_body_mass"] / _FH)
    r_f = r["forearm_com_per_length"] * L_f
    r_h = L_f + r["hand_com_per_length"] * L_h
    k_f = r["forearm_gyration_per_length"] * L_f
    k_h = r["hand_gyration_per_length"] * L_h
    inertia = m_f * (r_f**2 + k_f**2) + m_h * (r_h**2 + k_h**2)
    return ArmSegments(L_f, L_h, m_f, m_h, r_f, r_h, inertia, m_f * r_f + m_h * r_h)


def validate_subject(subject: Subject) -> None:
    """Raise InputError for a non-finite or non-positive stature or mass (concrete values only)."""
    import numpy as np  # deferred: NumPy on first use

    for name, value, lo, hi in (
        ("height_m", subject.height_m, 0.5, 2.5),
        ("forearm_hand_kg", subject.forearm_hand_kg, 0.1, 10.0),
    ):
        a = np.asarray(value, dtype=float)
        bad = ~np.isfinite(a) | (a <= 0)
        if bad.any():
            raise InputError(f"subject {name}={float(a[bad].ravel()[0])!r} must be finite and > 0")
        out = (a < lo) | (a > hi)
        if out.any():
            raise InputError(f"subject {name}={float(a[out].ravel()[0])!r} is outside the plausible range [{lo}, {hi}]")


def load_subjects(path: str | Path | None = None) -> dict[int, Subject]:
    """Read a subjects table (default: the shipped Table 1, :func:`jaxelbow.resources.subjects_csv`) (columns ``subject, height_cm, forearm_hand_kg``; others kept out).

    Errors name the file and line. Returns ``{subject id: Subject}``.
    """
    if path is None:
        path = subjects_csv()
    path = Path(path)
    if not path.is_file():
        raise InputError(f"subjects file not found: {path}")
    required = ("subject", "height_cm", "forearm_hand_kg")
    out: dict[int, Subject] = {}
    with open(path, newline="") as fh:
        reader = csv.DictReader(row for row in fh if not row.startswith("#"))
        missing = [c for c in required if c not in (reader.fieldnames or [])]
        if missing:
            raise InputError(f"{path}: missing column(s) {', '.join(missing)} (have {reader.fieldnames})")
        for lineno, row in enumerate(reader, start=2):
            try:
                sid = int(row["subject"])
                h = float(row["height_cm"]) / 100.0
                m = float(row["forearm_hand_kg"])
            except (TypeError, ValueError):
                raise InputError(f"{path}:{lineno}: malformed row {dict(row)}") from None
            if not (math.isfinite(h) and math.isfinite(m)) or h <= 0 or m <= 0:
                raise InputError(f"{path}:{lineno}: height_cm and forearm_hand_kg must be finite and > 0, got {row}")
            if sid in out:
                raise InputError(f"{path}:{lineno}: duplicate subject {sid}")
            out[sid] = Subject(height_m=h, forearm_hand_kg=m)
    if not out:
        raise InputError(f"{path}: no subjects")
    return out
