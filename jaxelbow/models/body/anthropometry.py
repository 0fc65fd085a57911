"""Segment masses, lengths, centres of mass and inertia of the whole-body occupant from stature and mass.

A :class:`BodySubject` (stature H, body mass M, sex) becomes a :class:`SegmentProperties` (one entry per
segment of :data:`SEGMENTS`, the 15-segment ATB/GEBOD set) and a :class:`BodyDimensions` (the few
lengths that place joints and sites that are not segment lengths). Both are NamedTuples of arrays and
the conversion is written in ``jax.numpy``: it runs under ``jit`` and ``vmap``, so a population of
subjects (leading batch axes on every field of the subject) gives batched properties.

Source and scaling
------------------
de Leva (1996), Table 4 (shipped as ``data/body/segments_de_leva.csv``, read once). For a segment
with reference length L_ref, mass fraction p, CoM fraction c (from the origin landmark) and radii of
gyration r_sag, r_trans, r_long (fractions of the length) of the subject's sex:

    L = L_ref · H / H_ref        H_ref = 1.741 m (male), 1.735 m (female)
    m = p · M
    I_axis = m (r_axis L)²       about the segment CoM, principal axes along the segment

Both sexes are computed and blended, ``(1 − female) · male + female · female``; with ``female`` in
{0, 1} (:func:`validate_body_subject`) the blend is a selection, written arithmetically so that a
batch may mix sexes.

Segments (body-frame axes in the standing reference posture: x forward, y left, z up; inertia
``[I_x, I_y, I_z]``; de Leva's sagittal radius is about x, transverse about y, longitudinal about z;
for the foot, whose long axis is x, longitudinal is about x, transverse about y, sagittal about z):

| segment | de Leva row(s) | from its joint (body origin) |
|---|---|---|
| ``pelvis`` | lower trunk OMPH–MIDH | up from the H-point (mid-hip) |
| ``abdomen`` | middle trunk XYPH–OMPH | up from the omphalion level |
| ``thorax`` | upper trunk SUPR–XYPH | up from the xiphion level |
| ``neck`` | split from head + neck (below) | up from the suprasternale level |
| ``head`` | head VERT–MIDG and head + neck VERT–CERV | up from the mid-gonion level |
| ``upper_arm_*`` | upper arm SJC–EJC | down from the shoulder joint centre |
| ``forearm_hand_*`` | forearm EJC–WJC + hand WJC–DAC3 (as ``docs/model.md`` §3) | down from the elbow |
| ``thigh_*`` | thigh HJC–KJC | down from the hip joint centre |
| ``shank_*`` | shank KJC–AJC | down from the knee |
| ``foot_*`` | foot HEEL–TTIP | forward of the ankle, below it |

Neck. de Leva has no neck: its head (VERT–MIDG) and head + neck (VERT–CERV) rows are the same mass
with two pairs of endpoints, and the trunk rows start at the suprasternale (SUPR) or at the cervicale
(CERV, 71 mm higher for the male). jaxelbow's neck spans from the SUPR level to the mid-gonion level,
L_neck = (L_CERV–MIDH − L_SUPR–MIDH) + (L_VERT–CERV − L_VERT–MIDG) (111 mm for the male reference), so
that vertex–H-point = L_VERT–CERV + L_CERV–MIDH as in de Leva. Its mass is a fraction f = 0.10 of head
+ neck (a choice, the ``neck`` row of the CSV: it leaves the head about 6.2 % of body mass and a head
inertia near published head-only values), its CoM at mid-length, its radii of gyration 40/40/38 % of
its length (a cylinder of radius ≈ 0.54 L). The head takes the rest, m_h = (1 − f) m_hn, with its CoM
at c_h = (C − f c_n)/(1 − f) below the vertex (C: de Leva's head + neck CoM, c_n: the neck's) and

    I_h = I_hn − (I_n + m_n (c_n − C)²) − m_h (c_h − C)²      (about x and y; about z: I_hn − I_n)

so that head and neck together keep de Leva's mass, CoM and inertia in the standing posture.

Forearm + hand. One rigid body per side. For a male it is exactly the elbow model's forearm and hand
(:func:`jaxelbow.models.elbow.anthropometry.arm_segments` on ``Subject(H, 0.0223 M)``, ``docs/model.md`` §3):
mass m_f + m_h, CoM (m_f r_f + m_h r_h)/(m_f + m_h) from the elbow, and inertia about the elbow
flexion axis (y) equal to the elbow's I_arm without loads, m_f (r_f² + (0.265 L_f)²) + m_h (r_h² +
(0.235 L_h)²). For a female the same structure uses de Leva's female forearm and hand (WJC–DAC3) rows:
L_f = 264.3/1735 · H, L_h = 170.1/1735 · H, m_f = 1.38 % M, m_h = 0.56 % M, r_f = 0.4559 L_f,
r_h = L_f + 0.3427 L_h, radii of gyration about y 0.257 L_f and 0.208 L_h. The other two axes use the
sagittal (x) and longitudinal (z) radii of the same rows, with the parallel-axis term about x. The
male ratios are the elbow's rounded ones (0.1545 H, 0.1079 H), not the CSV's 268.9/1741 and
187.9/1741 (they differ in the fourth digit), so that the whole body's elbow reproduces the 1-DOF
elbow.

Limits
------
de Leva's sample is young, lean, athletic adults (100 men, 15 women): mass fractions do not follow
adiposity or age. Every length scales with stature alone and every mass with body mass alone (no
shape or body-mass-index effect). CoMs lie on the segment's line (de Leva gives the longitudinal
position only). Products of inertia are zero (principal axes along the segment). De Leva's segment
masses add to 100.00 % (male) and 99.99 % (female) of body mass; they are not renormalised.
"""

from __future__ import annotations

import csv
import math
from functools import cache
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from ...errors import InputError
from ...resources import data_dir
from ..elbow.anthropometry import DE_LEVA, FOREARM_HAND_PER_BODY_MASS, Subject, arm_segments

__all__ = [
    "DEFAULT_BODY_SUBJECT",
    "NECK_MASS_FRACTION",
    "REFERENCE_STATURE_M",
    "SEGMENTS",
    "BodyDimensions",
    "BodySubject",
    "SegmentProperties",
    "segments_and_dimensions",
    "de_leva_table",
    "segment_properties",
    "validate_body_subject",
]

#: The 15 segments (ATB / GEBOD set), in the order of every per-segment array.
SEGMENTS = (
    "pelvis", "abdomen", "thorax", "neck", "head",
    "upper_arm_r", "forearm_hand_r", "upper_arm_l", "forearm_hand_l",
    "thigh_r", "shank_r", "foot_r", "thigh_l", "shank_l", "foot_l",
)

#: de Leva (1996) Table 4 reference statures [m] (masses 73.0 kg and 61.9 kg).
REFERENCE_STATURE_M = {"male": 1.741, "female": 1.735}

# Plausible ranges checked by validate_body_subject.
_HEIGHT_RANGE_M = (1.40, 2.10)
_MASS_RANGE_KG = (35.0, 150.0)

_SEXES = ("male", "female")


class BodySubject(NamedTuple):
    """The whole-body occupant's anthropometry (a pytree: batch = leading axes on every field).

    height_m: stature H [m]. body_mass_kg: body mass M [kg]. female: 0.0 (male) or 1.0 (female), a
    float so that a batch may mix sexes.
    """

    height_m: float | jnp.ndarray
    body_mass_kg: float | jnp.ndarray
    female: float | jnp.ndarray = 0.0


#: The reference occupant: 1.75 m, 75 kg, male.
DEFAULT_BODY_SUBJECT = BodySubject(height_m=1.75, body_mass_kg=75.0, female=0.0)


def validate_body_subject(subject: BodySubject) -> None:
    """Raise :class:`~jaxelbow.errors.InputError` naming the first implausible value (concrete input only).

    Stature 1.40–2.10 m, body mass 35–150 kg, ``female`` 0 or 1; every value finite.
    """
    for name, value, rng in (
        ("height_m", subject.height_m, _HEIGHT_RANGE_M),
        ("body_mass_kg", subject.body_mass_kg, _MASS_RANGE_KG),
        ("female", subject.female, None),
    ):
        try:
            a = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"body subject {name}={value!r} is not a number") from None
        bad = ~np.isfinite(a)
        if bad.any():
            raise InputError(f"body subject {name}={float(a[bad].ravel()[0])!r} is not finite")
        if rng is None:
            out = (a != 0.0) & (a != 1.0)
            if out.any():
                raise InputError(f"body subject female={float(a[out].ravel()[0])!r} must be 0 (male) or 1 (female)")
            continue
        lo, hi = rng
        out = (a < lo) | (a > hi)
        if out.any():
            raise InputError(f"body subject {name}={float(a[out].ravel()[0])!r} is outside the plausible range [{lo}, {hi}]")


class _Row(NamedTuple):
    length: float  # m (nan where the CSV leaves it empty)
    mass: float  # fraction of body mass
    com: float  # fraction of the length from the origin landmark
    rg: tuple[float, float, float]  # sagittal, transverse, longitudinal (fractions of the length)


@cache
def de_leva_table() -> dict[str, dict[str, _Row]]:
    """``{sex: {row name: (length [m], mass fraction, CoM fraction, (rg_sag, rg_trans, rg_long))}}`` from
    ``data/body/segments_de_leva.csv`` (fractions, not percent). Errors name the file and line."""

    path = data_dir() / "body" / "segments_de_leva.csv"
    if not path.is_file():
        raise InputError(f"de Leva table not found: {path}")
    out: dict[str, dict[str, _Row]] = {s: {} for s in _SEXES}
    with open(path, newline="") as fh:
        reader = csv.DictReader(row for row in fh if not row.startswith("#"))
        for lineno, row in enumerate(reader, start=2):
            try:
                sex = row["sex"]
                if sex not in out:
                    raise ValueError
                length = float(row["length_mm"]) / 1000.0 if row["length_mm"].strip() else math.nan
                r = _Row(length, float(row["mass_pct"]) / 100.0, float(row["com_pct"]) / 100.0,
                         tuple(float(row[f"rg_{a}_pct"]) / 100.0 for a in ("sagittal", "transverse", "longitudinal")))
            except (KeyError, TypeError, ValueError):
                raise InputError(f"{path}: malformed row near line {lineno}: {dict(row)}") from None
            if not row.get("source", "").strip():
                raise InputError(f"{path}: row {sex},{row['segment']} has no source")
            out[sex][row["segment"]] = r
    need = {"head_neck", "head", "upper_trunk", "middle_trunk", "lower_trunk", "trunk_supr", "trunk_cerv",
            "trunk_mids", "upper_arm", "forearm", "hand_dac3", "thigh", "shank", "foot", "neck"}
    for sex in _SEXES:
        missing = need - set(out[sex])
        if missing:
            raise InputError(f"{path}: {sex} rows missing: {', '.join(sorted(missing))}")
    return out


#: Neck mass as a fraction of de Leva's head + neck mass (a choice; the CSV's ``neck`` row).
NECK_MASS_FRACTION = 0.10


class SegmentProperties(NamedTuple):
    """Per-segment inertial properties, the last axis (or the one before ``3``) in :data:`SEGMENTS` order.

    mass: (..., 15) [kg]. length: (..., 15) [m], joint to distal end (head: to the vertex; foot: heel
    to toe tip). com: (..., 15) [m], CoM distance from the segment's joint along its long axis (up for
    pelvis, abdomen, thorax, neck, head; down for the limbs; forward for the foot). com_pos: (..., 15,
    3) [m], the CoM in the body frame (x forward, y left, z up in the standing reference posture).
    inertia: (..., 15, 3) [kg m²], principal moments about the CoM, about the body axes x, y, z.
    """

    mass: jnp.ndarray
    length: jnp.ndarray
    com: jnp.ndarray
    com_pos: jnp.ndarray
    inertia: jnp.ndarray


class BodyDimensions(NamedTuple):
    """Stature-scaled lengths that place joints and sites [m] (all (...,) arrays).

    hip_half_width: lateral distance of each hip joint centre from the H-point (choice: 0.05 H, an
    inter-hip-joint-centre distance of 0.175 m at 1.75 m). shoulder_half_width: lateral distance of
    each shoulder joint centre from the trunk axis (choice: 0.095 H). shoulder_drop: the shoulder
    joint centres below the suprasternale level, L_SUPR–MIDH − L_MIDS–MIDH (de Leva 1996; 16 mm male,
    31 mm female reference). ankle_height: ankle joint centre above the sole, 0.039 H (Drillis &
    Contini 1966, as tabulated by Winter, *Biomechanics and Motor Control of Human Movement*).
    heel_offset: heel (pternion) behind the ankle joint centre (choice: 0.2 × foot length).
    sternum_depth: upper sternum ahead of the trunk axis at the T1 level (choice: 0.04 H).
    clavicle_forward, clavicle_lateral: the belt's mid-clavicle point ahead of and beside the trunk
    axis at the suprasternale level (choice: 0.03 H, 0.045 H). grip: hand grip point from the elbow
    (r_h of ``docs/model.md`` §3). wrist: wrist joint centre from the elbow (the forearm length L_f,
    where the elbow test hangs its jerk load).
    """

    hip_half_width: jnp.ndarray
    shoulder_half_width: jnp.ndarray
    shoulder_drop: jnp.ndarray
    ankle_height: jnp.ndarray
    heel_offset: jnp.ndarray
    sternum_depth: jnp.ndarray
    clavicle_forward: jnp.ndarray
    clavicle_lateral: jnp.ndarray
    grip: jnp.ndarray
    wrist: jnp.ndarray


def _inertia(m, L, rg):
    return jnp.stack([m * (rg[0] * L) ** 2, m * (rg[1] * L) ** 2, m * (rg[2] * L) ** 2], axis=-1)


def _forearm_hand(H, M, sex: str, t):
    """(mass, length, com from the elbow, inertia [I_x, I_y, I_z], grip r_h, wrist L_f) of one forearm + hand."""
    fa, hd = t["forearm"], t["hand_dac3"]
    if sex == "male":  # exactly the elbow model (docs/model.md §3)
        arm = arm_segments(Subject(height_m=H, forearm_hand_kg=FOREARM_HAND_PER_BODY_MASS * M))
        L_f, L_h, m_f, m_h, r_f, r_h = (arm.forearm_length, arm.hand_length, arm.forearm_mass, arm.hand_mass,
                                        arm.forearm_com, arm.grip)
        k_f = DE_LEVA["forearm_gyration_per_length"] * L_f
        k_h = DE_LEVA["hand_gyration_per_length"] * L_h
        I_elbow = arm.inertia
    else:
        H_ref = REFERENCE_STATURE_M[sex]
        L_f, L_h = fa.length * H / H_ref, hd.length * H / H_ref
        m_f, m_h = fa.mass * M, hd.mass * M
        r_f, r_h = fa.com * L_f, L_f + hd.com * L_h
        k_f, k_h = fa.rg[1] * L_f, hd.rg[1] * L_h
        I_elbow = m_f * (r_f**2 + k_f**2) + m_h * (r_h**2 + k_h**2)
    m = m_f + m_h
    c = (m_f * r_f + m_h * r_h) / m
    I_y = I_elbow - m * c**2
    I_x = m_f * ((fa.rg[0] * L_f) ** 2 + r_f**2) + m_h * ((hd.rg[0] * L_h) ** 2 + r_h**2) - m * c**2
    I_z = m_f * (fa.rg[2] * L_f) ** 2 + m_h * (hd.rg[2] * L_h) ** 2
    return m, L_f + L_h, c, jnp.stack([I_x, I_y, I_z], axis=-1), r_h, L_f


def _one_sex(H, M, sex: str):
    t = de_leva_table()[sex]
    k = H / REFERENCE_STATURE_M[sex]
    L = {name: r.length * k for name, r in t.items()}
    zero = jnp.zeros_like(H * M)
    seg = {}  # name -> (mass, length, com along axis, com_pos (3,), inertia (3,))

    def axial(m, length, c, inertia, sign=1.0):
        return (m, length + zero, c + zero, jnp.stack([zero, zero, sign * c + zero], axis=-1), inertia)

    # trunk: de Leva's CoM is measured from the cranial landmark; the body origin is the caudal one
    for name, row in (("pelvis", "lower_trunk"), ("abdomen", "middle_trunk"), ("thorax", "upper_trunk")):
        r = t[row]
        m = r.mass * M
        seg[name] = axial(m, L[row], (1.0 - r.com) * L[row], _inertia(m, L[row], r.rg))

    # head + neck split (module docstring)
    hn, nk = t["head_neck"], t["neck"]
    f = nk.mass / hn.mass
    m_hn = hn.mass * M
    L_hn, L_head = L["head_neck"], L["head"]
    L_neck = (L["trunk_cerv"] - L["trunk_supr"]) + (L_hn - L_head)
    m_n, m_h = f * m_hn, (1.0 - f) * m_hn
    C = hn.com * L_hn  # combined CoM below the vertex
    c_n = L_head + nk.com * L_neck  # neck CoM below the vertex
    c_h = (C - f * c_n) / (1.0 - f)
    I_hn = _inertia(m_hn, L_hn, hn.rg)
    I_n = _inertia(m_n, L_neck, nk.rg)
    shift = jnp.stack([m_n * (c_n - C) ** 2 + m_h * (c_h - C) ** 2] * 2 + [zero], axis=-1)
    seg["neck"] = axial(m_n, L_neck, (1.0 - nk.com) * L_neck, I_n)
    seg["head"] = axial(m_h, L_head, L_head - c_h, I_hn - I_n - shift)

    # limbs: de Leva's origin is the proximal joint; the segment points down (-z)
    limbs = {}
    for name in ("upper_arm", "thigh", "shank"):
        r = t[name]
        m = r.mass * M
        limbs[name] = axial(m, L[name], r.com * L[name], _inertia(m, L[name], r.rg), sign=-1.0)
    m_fh, L_fh, c_fh, I_fh, r_h, L_f = _forearm_hand(H, M, sex, t)
    limbs["forearm_hand"] = axial(m_fh, L_fh, c_fh, I_fh, sign=-1.0)

    # foot: long axis x (heel -> toe) at half the ankle height below the ankle
    r = t["foot"]
    L_ft = L["foot"]
    ankle_h = 0.039 * H
    heel = 0.2 * L_ft
    m = r.mass * M
    c = r.com * L_ft - heel
    I_ft = jnp.stack([m * (r.rg[2] * L_ft) ** 2, m * (r.rg[1] * L_ft) ** 2, m * (r.rg[0] * L_ft) ** 2], axis=-1)
    limbs["foot"] = (m, L_ft + zero, c + zero, jnp.stack([c + zero, zero, -0.5 * ankle_h + zero], axis=-1), I_ft)

    for side in ("r", "l"):
        for name, v in limbs.items():
            seg[f"{name}_{side}"] = v

    dims = BodyDimensions(
        hip_half_width=0.05 * H + zero,
        shoulder_half_width=0.095 * H + zero,
        shoulder_drop=(L["trunk_supr"] - L["trunk_mids"]) + zero,
        ankle_height=ankle_h + zero,
        heel_offset=heel + zero,
        sternum_depth=0.04 * H + zero,
        clavicle_forward=0.03 * H + zero,
        clavicle_lateral=0.045 * H + zero,
        grip=r_h + zero,
        wrist=L_f + zero,
    )
    props = SegmentProperties(*(jnp.stack([seg[s][i] for s in SEGMENTS], axis=-1 if i in (0, 1, 2) else -2)
                                for i in range(5)))
    return props, dims


def _blend(male, female, w):
    def mix(a, b):
        ww = jnp.reshape(w, jnp.shape(w) + (1,) * (jnp.ndim(a) - jnp.ndim(w)))
        return (1.0 - ww) * a + ww * b

    return type(male)(*(mix(a, b) for a, b in zip(male, female)))


def segments_and_dimensions(subject: BodySubject) -> tuple[SegmentProperties, BodyDimensions]:
    """:class:`SegmentProperties` and :class:`BodyDimensions` of a subject, computed together (the
    sexes' values blended by ``female``); jnp-traceable, batched like the subject."""
    H = jnp.asarray(subject.height_m, dtype=float)
    M = jnp.asarray(subject.body_mass_kg, dtype=float)
    w = jnp.asarray(subject.female, dtype=float)
    H, M, w = jnp.broadcast_arrays(H, M, w)
    pm, dm = _one_sex(H, M, "male")
    pf, df = _one_sex(H, M, "female")
    return _blend(pm, pf, w), _blend(dm, df, w)


def segment_properties(subject: BodySubject) -> SegmentProperties:
    """Mass, length, CoM and principal inertia of every segment of :data:`SEGMENTS` (module docstring).

    jnp-traceable: works under ``jit`` and ``vmap``; a batched subject gives leading batch axes.
    Assumes a valid subject (:func:`validate_body_subject`).
    """
    return segments_and_dimensions(subject)[0]
