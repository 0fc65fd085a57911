"""Passive joint elements of the whole-body occupant: the table of the 30 joint DOF and their moment.

Every joint DOF carries the elbow's passive element (docs/model.md §4: τ_p = −kθ − c(ω)ω with
direction-dependent damping) plus a stiffening towards each end of its range of motion:

    τ = −k_lin q − k_end [E((q − rom_hi)/w) − E((rom_lo − q)/w)] − c(q̇) q̇

- q is the **absolute** joint angle: 0 is the anatomical neutral posture (upright, arms hanging), not the
  seated start posture of a scenario, and the moment acts on that absolute angle. The builder that places
  the occupant in its seated posture therefore starts with non-zero passive moments (e.g. −k_lin q at
  the flexed hips and knees); a posture controller that holds the initial angles balances them.
  For the elbow this differs from the elbow model, whose θ is measured from the 90° test posture: at
  the test posture the body's elbow spring gives −k_lin·π/2 = −0.157 N·m instead of 0 (the holding
  torque absorbs it).
- Sign senses (data/body/passive_joints.csv says the same): ``flex`` > 0 is flexion (ankle: dorsiflexion;
  neck and spine: forward bending); ``lat`` > 0 is bending to the left (neck, spine; the builder's −x axis) or abduction
  (shoulder, hip); ``rot`` > 0 is turning to the left (neck, spine) or internal rotation (shoulder, hip).
  Left and right limbs use the same anatomical senses, so a builder mirrors the axis of the left side.
- w = ``end_width``; E(x) = exp(x) for x ≤ 3 and e³(1 + x − 3) beyond: the double-exponential
  end-range form of the literature (Riener & Edrich 1999; Anderson & Pandy 1999) inside and near the range,
  continued linearly once the joint is three widths past its limit so that the stiffness, and with it
  the stable explicit time step, stays bounded (E is C¹, convex and increasing). ``k_end`` is the
  end-range moment at the limit itself, E(0) = 1.
- At q = 0 the moment is τ₀ = −k_end[E(−rom_hi/w) − E(rom_lo/w)], not exactly 0: |τ₀| ≤ k_end e^(−d/w)
  with d the distance from neutral to the nearer limit. For the shipped table that is below 2e-3 N·m
  for the neck and spine, about 0.1 N·m for the knee (7° from its hyperextension limit), and +k_end
  for the elbow, whose range starts at full extension (q = 0 is its end stop).
- c(q̇) = c_ext for q̇ < 0 and c_flex for q̇ > 0, with the elbow's smooth logistic blend
  (:func:`jaxelbow.models.elbow.dynamics.damping`, ``blend`` = ω_s in rad/s; 0 = the hard switch). For the
  elbow, extension is the negative direction, so c_ext acts while the forearm drops (docs/model.md §4).

:func:`passive_moment` is elementwise over the last axis (30 DOF, in :data:`DOF_NAMES` order or the
order given to :func:`load_passive`), works on (..., 30) arrays, and is jit/vmap/grad safe.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple, Sequence

import jax.numpy as jnp
import numpy as np

from ..._io import finite_number, read_csv_table
from ...errors import InputError
from ...resources import data_dir
from ..elbow.dynamics import damping

__all__ = ["DOF_NAMES", "JOINTS", "PassiveParams", "load_passive", "passive_moment", "end_range", "default_passive_csv",
           "COLUMNS", "END_LINEAR_FROM"]

_THREE = ("head_neck", "neck_thorax", "thorax_abdomen", "abdomen_pelvis", "shoulder_r", "shoulder_l", "hip_r", "hip_l")
_ONE = ("elbow_r", "elbow_l", "knee_r", "knee_l", "ankle_r", "ankle_l")

#: The 14 joints and their axes.
JOINTS: dict[str, tuple[str, ...]] = {**{j: ("flex", "lat", "rot") for j in _THREE}, **{j: ("flex",) for j in _ONE}}

#: The 30 joint DOF ``<joint>_<axis>``, in the default order of the arrays.
DOF_NAMES: tuple[str, ...] = tuple(f"{j}_{a}" for j, axes in JOINTS.items() for a in axes)

#: The CSV columns (besides ``source``) and the :class:`PassiveParams` field each one fills.
COLUMNS: dict[str, str] = {
    "k_lin_N_m_per_rad": "k_lin",
    "rom_lo_rad": "rom_lo",
    "rom_hi_rad": "rom_hi",
    "k_end_N_m": "k_end",
    "end_width_rad": "end_width",
    "c_ext_N_m_s_per_rad": "c_ext",
    "c_flex_N_m_s_per_rad": "c_flex",
}

#: E(x) is exponential up to x = 3 end widths beyond a limit and linear after it.
END_LINEAR_FROM = 3.0

_NONNEGATIVE = ("k_lin_N_m_per_rad", "k_end_N_m", "c_ext_N_m_s_per_rad", "c_flex_N_m_s_per_rad")


class PassiveParams(NamedTuple):
    """Passive-element parameters, each a (30,) array in DOF order (SI: N·m/rad, rad, N·m, rad, N·m·s/rad)."""

    k_lin: jnp.ndarray  # linear stiffness in the mid range
    rom_lo: jnp.ndarray  # lower end of the range of motion (absolute angle)
    rom_hi: jnp.ndarray  # upper end
    k_end: jnp.ndarray  # end-range moment scale: the stiffening moment at the limit itself
    end_width: jnp.ndarray  # how fast it stiffens (e-folding angle)
    c_ext: jnp.ndarray  # damping for motion in the negative direction (q̇ < 0)
    c_flex: jnp.ndarray  # damping for motion in the positive direction (q̇ > 0)


def default_passive_csv() -> Path:
    """The shipped table, ``data/body/passive_joints.csv``."""

    return data_dir() / "body" / "passive_joints.csv"


def load_passive(path: str | Path | None = None, order: Sequence[str] | None = None) -> PassiveParams:
    """Read a passive-joint table (default: :func:`default_passive_csv`) into :class:`PassiveParams`.

    One row per DOF; lines starting with ``#`` are comments; columns :data:`COLUMNS` plus ``dof`` and
    ``source`` (any further column is ignored). The arrays follow ``order`` (default :data:`DOF_NAMES`),
    whatever the order of the rows. Errors are :class:`~jaxelbow.errors.InputError` naming the file, the
    line and the value: an unknown or duplicate DOF, a missing DOF, a non-numeric or non-finite value, a
    negative stiffness or damping, a non-positive width, rom_lo >= rom_hi, an empty source.
    """
    path = default_passive_csv() if path is None else Path(path)
    order = DOF_NAMES if order is None else tuple(order)
    bad = [d for d in order if d not in DOF_NAMES]
    if bad or len(set(order)) != len(order) or len(order) != len(DOF_NAMES):
        raise InputError(f"order must be a permutation of the {len(DOF_NAMES)} DOF names {', '.join(DOF_NAMES)}; "
                         f"got {list(order)!r}")
    if not path.is_file():
        raise InputError(f"passive joint table not found: {path}")
    required = ("dof", *COLUMNS, "source")
    header, rows = read_csv_table(path, required, empty="no header and no rows")
    idx = {c: header.index(c) for c in required}
    values: dict[str, dict[str, float]] = {}
    seen_at: dict[str, int] = {}
    for lineno, cells in rows:
        if len(cells) < len(header):
            raise InputError(f"{path}:{lineno}: {len(cells)} cells, the header has {len(header)}: {','.join(cells)!r}")
        dof = cells[idx["dof"]].strip()
        if dof not in DOF_NAMES:
            raise InputError(f"{path}:{lineno}: unknown DOF {dof!r}; valid: {', '.join(DOF_NAMES)}")
        if dof in seen_at:
            raise InputError(f"{path}:{lineno}: duplicate DOF {dof!r} (first on line {seen_at[dof]})")
        seen_at[dof] = lineno
        row: dict[str, float] = {}
        for col in COLUMNS:
            raw = cells[idx[col]].strip()
            x = finite_number(f"{path}:{lineno}", f"{dof} {col}", raw)
            if col in _NONNEGATIVE and x < 0:
                raise InputError(f"{path}:{lineno}: {dof} {col}={raw!r} must be >= 0")
            row[col] = x
        if row["end_width_rad"] <= 0:
            raise InputError(f"{path}:{lineno}: {dof} end_width_rad={cells[idx['end_width_rad']].strip()!r} must be > 0")
        if row["rom_lo_rad"] >= row["rom_hi_rad"]:
            raise InputError(f"{path}:{lineno}: {dof} rom_lo_rad={row['rom_lo_rad']!r} must be < rom_hi_rad="
                             f"{row['rom_hi_rad']!r}")
        if not cells[idx["source"]].strip():
            raise InputError(f"{path}:{lineno}: {dof} has an empty source (give the literature, or 'choice')")
        values[dof] = row
    absent = [d for d in DOF_NAMES if d not in values]
    if absent:
        raise InputError(f"{path}: missing DOF {', '.join(absent)} (the table needs one row for each of the "
                         f"{len(DOF_NAMES)} DOF)")
    return PassiveParams(**{field: jnp.asarray(np.array([values[d][col] for d in order], dtype=float))
                            for col, field in COLUMNS.items()})


def _end(x):
    """E(x): exp(x) up to END_LINEAR_FROM, then its tangent line (C¹, convex, increasing, no overflow)."""
    x0 = END_LINEAR_FROM
    return jnp.exp(jnp.minimum(x, x0)) * (1.0 + jnp.maximum(x - x0, 0.0))


def end_range(q, p: PassiveParams):
    """The end-range stiffening moment alone: −k_end [E((q − rom_hi)/w) − E((rom_lo − q)/w)]."""
    w = p.end_width
    return -p.k_end * (_end((q - p.rom_hi) / w) - _end((p.rom_lo - q) / w))


def passive_moment(q, qd, p: PassiveParams, blend: float = 1e-3):
    """Passive joint moment [N·m] at absolute angles ``q`` [rad] and rates ``qd`` [rad/s], shape (..., 30).

    τ = −k_lin q + end_range(q) − c(q̇) q̇ with c from :func:`jaxelbow.models.elbow.dynamics.damping`
    (c_ext for q̇ < 0, c_flex for q̇ > 0; ``blend`` = ω_s of the logistic switch, 0 = hard switch).
    """
    return -p.k_lin * q + end_range(q, p) - damping(qd, p.c_ext, p.c_flex, blend) * qd
