"""The whole-body occupant as a MuJoCo model, built with ``mujoco.MjSpec`` (no XML templates).

Topology: 15 bodies (:data:`jaxelbow.models.body.anthropometry.SEGMENTS`) under the world, the pelvis the
free root (joint ``root``, 7 qpos / 6 DOF), and 14 joints of 30 hinge DOF (:data:`JOINTS`,
:data:`DOF_NAMES`): nq = 37, nv = 36. A 3-DOF joint is three hinges in the child body, applied in the
order flexion/extension (``flex``), lateral bending/abduction (``lat``), axial rotation (``rot``):
MuJoCo composes the joints of a body in order, each about the frame already rotated by the previous
ones, so the three angles are intrinsic Cardan angles (proximal medio-lateral axis, then the
floating antero-posterior axis, then the distal long axis). Each DOF is an angle on which a PID and
a passive moment–angle curve can act; MuJoCo's own stiffness, damping, limits and contacts are off
(the passive elements and the seat, belt and floor penalties are computed in JAX).

Frame: MuJoCo world z up, x forward (vehicle forward), y left, gravity (0, 0, −9.81) m/s². Outputs are
converted to SAE J211 (x forward, y right, z down) later. Every body frame is parallel to the world
in the reference configuration qpos = qpos0 (standing anatomical posture, arms hanging, feet
forward; the pelvis H-point at the origin); its principal axes of inertia are the body axes (x
sagittal/antero-posterior, y transverse/medio-lateral, z longitudinal; the foot's long axis is x).

Signs (all angles in rad, 0 = standing reference):

| DOF | axis in the child body | positive |
|---|---|---|
| ``abdomen_pelvis``, ``thorax_abdomen``, ``neck_thorax``, ``head_neck`` ``_flex`` | +y | forward bending (flexion) |
| same joints ``_lat`` | −x | bending to the left |
| same joints ``_rot`` | +z | axial rotation to the left |
| ``shoulder_r/l_flex``, ``hip_r/l_flex`` | −y | flexion (limb forward) |
| ``shoulder_r_lat``, ``hip_r_lat`` / ``shoulder_l_lat``, ``hip_l_lat`` | −x / +x | abduction |
| ``shoulder_r_rot``, ``hip_r_rot`` / ``shoulder_l_rot``, ``hip_l_rot`` | +z / −z | internal rotation |
| ``elbow_r/l_flex`` | −y | elbow flexion (forearm forward, hand up) |
| ``knee_r/l_flex`` | +y | knee flexion (heel toward the buttock) |
| ``ankle_r/l_flex`` | −y | dorsiflexion (toes up) |

Inertia: explicit ``mass``/``ipos``/``inertia`` per body (``explicitinertial``, diagonal, ``iquat``
identity; ``compiler.inertiafromgeom`` off) from :func:`~jaxelbow.models.body.anthropometry.segment_properties`.
Joint centres and sites from the :class:`~jaxelbow.models.body.anthropometry.BodyDimensions` of
:func:`~jaxelbow.models.body.anthropometry.segments_and_dimensions`. The trunk joints
(H-point, omphalion, xiphion, suprasternale, mid-gonion levels) lie on one vertical line through the
H-point in the reference posture (a simplification: no spinal curvature, no antero-posterior offset
between the spine and the sternal landmarks). Geoms are capsules for display only (contype =
conaffinity = 0).

Sites (:data:`SITES`): ``head_cg`` (head CoM), ``t1`` (top of the thorax at the neck joint),
``upper_sternum`` (front of the thorax at the T1 level), ``h_point`` (pelvis, mid-point of the hip
joint centres), ``hip_r``/``hip_l`` (hip joint centres), ``clavicle_r``/``clavicle_l`` (shoulder-belt
anchor on the clavicle), ``grip_r``/``grip_l`` (the elbow model's grip point r_h on the forearm_hand), ``wrist_r``/``wrist_l``
(the wrist joint centre, L_f from the elbow),
``heel_r``/``heel_l`` and ``toe_r``/``toe_l`` (heel and toe tip at the sole).

Initial posture: :func:`posture_qpos` reads ``data/body/posture.csv`` (``driver``, ``passenger``);
:func:`build_spec` also stores it as the model's keyframe 0 (named after the posture). The joint
``ref`` stays 0: qpos angles are measured from the standing reference.

Batching subjects: :func:`subject_fields` recomputes, in JAX, every field of the compiled model that
the builder derives from stature, mass and sex, so ``device_model.replace(**subject_fields(model, s))``
under ``jax.vmap`` gives the physics of :func:`build_model` (s) without recompiling. Limits: the
compiler-derived constraint weights (``body_invweight0``, ``dof_invweight0``), the diagonal
``dof_M0`` at qpos0 and the C-only ``dof_length`` are left at the compiled subject's values: MJX uses
them only to scale constraint impedances, and this model has no constraints. ``stat`` (mean sizes for
the viewer) is not updated either.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from functools import cache

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from ... import precision
from ...errors import InputError
from ...resources import data_dir
from .anthropometry import DEFAULT_BODY_SUBJECT, SEGMENTS, BodySubject, segments_and_dimensions, validate_body_subject

__all__ = [
    "DOF_NAMES",
    "JOINTS",
    "PARENT",
    "ROOT_JOINT",
    "SITES",
    "TIMESTEP_S",
    "build_model",
    "build_spec",
    "posture_qpos",
    "postures",
    "subject_fields",
]

#: Default integration step [s].
TIMESTEP_S = 1e-3
#: The pelvis's free joint.
ROOT_JOINT = "root"

#: Parent of each segment ("world" for the pelvis).
PARENT = {
    "pelvis": "world", "abdomen": "pelvis", "thorax": "abdomen", "neck": "thorax", "head": "neck",
    "upper_arm_r": "thorax", "forearm_hand_r": "upper_arm_r", "upper_arm_l": "thorax", "forearm_hand_l": "upper_arm_l",
    "thigh_r": "pelvis", "shank_r": "thigh_r", "foot_r": "shank_r",
    "thigh_l": "pelvis", "shank_l": "thigh_l", "foot_l": "shank_l",
}

_SPINE = {"flex": (0, 1, 0), "lat": (-1, 0, 0), "rot": (0, 0, 1)}
_RIGHT = {"flex": (0, -1, 0), "lat": (-1, 0, 0), "rot": (0, 0, 1)}
_LEFT = {"flex": (0, -1, 0), "lat": (1, 0, 0), "rot": (0, 0, -1)}

#: (joint, child segment, {axis name: axis vector in the child body}), in body (= DOF) order.
JOINTS = (
    ("abdomen_pelvis", "abdomen", _SPINE),
    ("thorax_abdomen", "thorax", _SPINE),
    ("neck_thorax", "neck", _SPINE),
    ("head_neck", "head", _SPINE),
    ("shoulder_r", "upper_arm_r", _RIGHT),
    ("elbow_r", "forearm_hand_r", {"flex": (0, -1, 0)}),
    ("shoulder_l", "upper_arm_l", _LEFT),
    ("elbow_l", "forearm_hand_l", {"flex": (0, -1, 0)}),
    ("hip_r", "thigh_r", _RIGHT),
    ("knee_r", "shank_r", {"flex": (0, 1, 0)}),
    ("ankle_r", "foot_r", {"flex": (0, -1, 0)}),
    ("hip_l", "thigh_l", _LEFT),
    ("knee_l", "shank_l", {"flex": (0, 1, 0)}),
    ("ankle_l", "foot_l", {"flex": (0, -1, 0)}),
)
_JOINT_OF = {child: (name, axes) for name, child, axes in JOINTS}

#: The 30 hinge DOF, ``<joint>_<axis>``, in qpos order after the 7 root coordinates.
DOF_NAMES = tuple(f"{name}_{axis}" for name, _, axes in JOINTS for axis in axes)

#: Site name -> the segment it belongs to.
SITES = {
    "head_cg": "head", "t1": "thorax", "upper_sternum": "thorax", "clavicle_r": "thorax", "clavicle_l": "thorax",
    "h_point": "pelvis", "hip_r": "pelvis", "hip_l": "pelvis", "grip_r": "forearm_hand_r", "grip_l": "forearm_hand_l",
    "wrist_r": "forearm_hand_r", "wrist_l": "forearm_hand_l", "heel_r": "foot_r", "heel_l": "foot_l", "toe_r": "foot_r", "toe_l": "foot_l",
}

# display capsule radius / stature (the foot: half the ankle height)
_RADIUS = {"pelvis": 0.08, "abdomen": 0.075, "thorax": 0.085, "neck": 0.03, "head": 0.05,
           "upper_arm": 0.025, "forearm_hand": 0.02, "thigh": 0.04, "shank": 0.03}
_UP = ("pelvis", "abdomen", "thorax", "neck", "head")
_FOOT_QUAT = (math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0)  # capsule z axis -> body x


def _kind(seg: str) -> str:
    return seg[:-2] if seg.endswith(("_r", "_l")) else seg


def _layout(subject: BodySubject) -> dict:
    """Every subject-dependent number of the model, as jnp arrays (batched like the subject)."""
    p, d = segments_and_dimensions(subject)
    H = jnp.broadcast_to(jnp.asarray(subject.height_m, dtype=p.mass.dtype), p.mass.shape[:-1])
    idx = {s: i for i, s in enumerate(SEGMENTS)}
    L = {s: p.length[..., i] for s, i in idx.items()}
    z = jnp.zeros_like(H)

    def v(x, y, zz):
        return jnp.stack([x + z, y + z, zz + z], axis=-1)

    pos = {"pelvis": v(0.0, 0.0, 0.0), "abdomen": v(0.0, 0.0, L["pelvis"]), "thorax": v(0.0, 0.0, L["abdomen"]),
           "neck": v(0.0, 0.0, L["thorax"]), "head": v(0.0, 0.0, L["neck"])}
    sites = {"head_cg": p.com_pos[..., idx["head"], :], "t1": v(0.0, 0.0, L["thorax"]),
             "upper_sternum": v(d.sternum_depth, 0.0, L["thorax"]), "h_point": v(0.0, 0.0, 0.0)}
    for side, sgn in (("r", -1.0), ("l", 1.0)):
        pos[f"upper_arm_{side}"] = v(0.0, sgn * d.shoulder_half_width, L["thorax"] - d.shoulder_drop)
        pos[f"forearm_hand_{side}"] = v(0.0, 0.0, -L[f"upper_arm_{side}"])
        pos[f"thigh_{side}"] = v(0.0, sgn * d.hip_half_width, 0.0)
        pos[f"shank_{side}"] = v(0.0, 0.0, -L[f"thigh_{side}"])
        pos[f"foot_{side}"] = v(0.0, 0.0, -L[f"shank_{side}"])
        sites[f"clavicle_{side}"] = v(d.clavicle_forward, sgn * d.clavicle_lateral, L["thorax"])
        sites[f"hip_{side}"] = v(0.0, sgn * d.hip_half_width, 0.0)
        sites[f"grip_{side}"] = v(0.0, 0.0, -d.grip)
        sites[f"wrist_{side}"] = v(0.0, 0.0, -d.wrist)
        sites[f"heel_{side}"] = v(-d.heel_offset, 0.0, -d.ankle_height)
        sites[f"toe_{side}"] = v(L[f"foot_{side}"] - d.heel_offset, 0.0, -d.ankle_height)

    geom_pos, geom_size = {}, {}
    for s in SEGMENTS:
        k = _kind(s)
        half = 0.5 * L[s]
        if k == "foot":
            r = 0.5 * d.ankle_height
            geom_pos[s] = v(half - d.heel_offset, 0.0, -0.5 * d.ankle_height)
        else:
            r = _RADIUS[k] * H
            geom_pos[s] = v(0.0, 0.0, half if k in _UP else -half)
        geom_size[s] = v(r, half, 0.0)
    return {"mass": p.mass, "inertia": p.inertia, "ipos": p.com_pos, "pos": pos, "sites": sites,
            "geom_pos": geom_pos, "geom_size": geom_size}


@cache
def _jit_layout():
    return jax.jit(_layout)


def _numeric_layout(subject: BodySubject) -> dict:
    # concrete numbers even when a plant is first built inside a jit trace
    # (one compiled program instead of a few hundred operations dispatched one by one: 1 s less
    # in every command that builds a body model)
    with precision.analysis(), jax.ensure_compile_time_eval():
        lay = _jit_layout()(BodySubject(*(jnp.asarray(float(x), jnp.float64) for x in subject)))
        return jax.tree_util.tree_map(lambda a: np.asarray(a, dtype=np.float64), lay)


# ---------------------------------------------------------------- postures

@cache
def _posture_table() -> dict[str, dict[str, float]]:
    path = data_dir() / "body" / "posture.csv"
    if not path.is_file():
        raise InputError(f"posture table not found: {path}")
    valid = set(DOF_NAMES) | {"root_pitch"}
    out: dict[str, dict[str, float]] = {}
    with open(path, newline="") as fh:
        lines = [(n, row) for n, row in enumerate(fh, start=1) if not row.startswith("#")]
    reader = csv.DictReader(row for _, row in lines)
    for (lineno, _), row in zip(lines[1:], reader):
        name, dof = (row.get("posture") or "").strip(), (row.get("dof") or "").strip()
        if dof not in valid:
            raise InputError(f"{path}:{lineno}: unknown dof {dof!r}; valid: root_pitch, {', '.join(DOF_NAMES)}")
        try:
            angle = float(row["angle_deg"])
        except (TypeError, ValueError, KeyError):
            raise InputError(f"{path}:{lineno}: angle_deg={row.get('angle_deg')!r} is not a number") from None
        if not math.isfinite(angle):
            raise InputError(f"{path}:{lineno}: angle_deg={angle!r} is not finite")
        if not (row.get("source") or "").strip():
            raise InputError(f"{path}:{lineno}: no source")
        table = out.setdefault(name, {})
        if dof in table:
            raise InputError(f"{path}:{lineno}: duplicate dof {dof!r} in posture {name!r}")
        table[dof] = angle
    return out


def postures() -> tuple[str, ...]:
    """The posture names of ``data/body/posture.csv`` (``driver``, ``passenger``)."""
    return tuple(_posture_table())


def _posture_angles(posture) -> dict[str, float]:
    """A posture's angles [deg] by DOF name: a name of ``data/body/posture.csv`` or a mapping."""
    if isinstance(posture, Mapping):
        valid = set(DOF_NAMES) | {"root_pitch"}
        for dof, deg in posture.items():
            if dof not in valid:
                raise InputError(f"unknown dof {dof!r} in posture; valid: root_pitch, {', '.join(DOF_NAMES)}")
            if not isinstance(deg, (int, float)) or not math.isfinite(deg):
                raise InputError(f"posture angle {dof}={deg!r} deg is not a finite number")
        return {k: float(v) for k, v in posture.items()}
    table = _posture_table()
    if posture not in table:
        raise InputError(f"unknown posture {posture!r}; valid: {', '.join(table)}")
    return table[posture]


def _qpos_vector(posture) -> np.ndarray:
    """qpos in this builder's order: root (pos 3, quat 4) then :data:`DOF_NAMES` [m, -, rad]."""
    ang = _posture_angles(posture)
    pitch = math.radians(ang.get("root_pitch", 0.0))
    root = [0.0, 0.0, 0.0, math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0]
    return np.array(root + [math.radians(ang.get(n, 0.0)) for n in DOF_NAMES])


def _axis_quat(axis, angle: float) -> np.ndarray:
    a = np.asarray(axis, float)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * a / np.linalg.norm(a)])


def _quat_mul(a, b) -> np.ndarray:
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, float), np.asarray(b, float))
    return out


def posture_qpos(model: mujoco.MjModel, posture: str = "driver") -> np.ndarray:
    """The seated initial configuration ``posture`` as a qpos vector of ``model`` (nq,).

    The root keeps the H-point at the world origin and is pitched by ``root_pitch`` about the world
    y axis; each listed DOF is set by joint name; everything else is qpos0.
    """
    ang = _posture_angles(posture)
    q = np.array(model.qpos0, dtype=float)
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, ROOT_JOINT)
    if jid < 0:
        raise InputError(f"model has no joint {ROOT_JOINT!r}: not a jaxelbow body model")
    a = model.jnt_qposadr[jid]
    pitch = math.radians(ang.get("root_pitch", 0.0))
    q[a:a + 3] = 0.0
    q[a + 3:a + 7] = (math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0)
    for dof, deg in ang.items():
        if dof == "root_pitch":
            continue
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, dof)
        if j < 0:
            raise InputError(f"model has no joint {dof!r} (posture {posture!r})")
        q[model.jnt_qposadr[j]] = math.radians(deg)
    return q


# ---------------------------------------------------------------- the model

def build_spec(subject: BodySubject = DEFAULT_BODY_SUBJECT, posture="driver", *, free_joints=None) -> mujoco.MjSpec:
    """The occupant as a ``mujoco.MjSpec`` for ``subject`` with keyframe 0 = ``posture`` (module docstring).

    ``posture``: a name of ``data/body/posture.csv`` or a mapping {DOF name or ``root_pitch``: deg}.
    ``free_joints``: None (every joint and the free root), or the names of the joints (:data:`JOINTS`)
    that stay free: every other joint is locked at its posture angle (the child body is fixed to its
    parent in that orientation, no DOF) and the pelvis is fixed to the world (the elbow test on the
    whole body locks all but one elbow).
    """
    validate_body_subject(subject)
    qpos = _qpos_vector(posture)
    names = [j for j, _, _ in JOINTS]
    if free_joints is not None:
        free_joints = tuple(free_joints)
        for j in free_joints:
            if j not in names:
                raise InputError(f"unknown joint {j!r}; valid: {', '.join(names)}")
    angle = dict(zip(DOF_NAMES, qpos[7:]))
    lay = _numeric_layout(subject)
    idx = {s: i for i, s in enumerate(SEGMENTS)}

    spec = mujoco.MjSpec()
    spec.modelname = "jaxelbow_body"
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = TIMESTEP_S
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -9.81]
    spec.option.disableflags = int(mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
                                   | mujoco.mjtDisableBit.mjDSBL_EQUALITY | mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
                                   | mujoco.mjtDisableBit.mjDSBL_LIMIT)

    bodies = {"world": spec.worldbody}
    for s in SEGMENTS:  # parents come first in SEGMENTS: depth-first order = body order = DOF order
        i = idx[s]
        locked = free_joints is not None and (s == "pelvis" or _JOINT_OF[s][0] not in free_joints)
        quat = np.array([1.0, 0.0, 0.0, 0.0])
        if locked and s == "pelvis":
            quat = qpos[3:7]
        elif locked:
            jname, axes = _JOINT_OF[s]
            for axis, vec in axes.items():  # intrinsic, in the joint's axis order (module docstring)
                quat = _quat_mul(quat, _axis_quat(vec, angle[f"{jname}_{axis}"]))
        b = bodies[PARENT[s]].add_body(name=s, pos=lay["pos"][s].tolist(), quat=quat.tolist(), explicitinertial=True,
                                       mass=float(lay["mass"][i]), ipos=lay["ipos"][i].tolist(),
                                       inertia=lay["inertia"][i].tolist(), iquat=[1.0, 0.0, 0.0, 0.0])
        bodies[s] = b
        if locked:
            pass
        elif s == "pelvis":
            b.add_freejoint(name=ROOT_JOINT)
        else:
            jname, axes = _JOINT_OF[s]
            for axis, vec in axes.items():
                b.add_joint(name=f"{jname}_{axis}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(vec),
                            pos=[0.0, 0.0, 0.0], stiffness=0.0, damping=0.0, armature=0.0, ref=0.0,
                            limited=mujoco.mjtLimited.mjLIMITED_FALSE)
        b.add_geom(name=f"{s}_geom", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=lay["geom_size"][s].tolist(),
                   pos=lay["geom_pos"][s].tolist(),
                   quat=list(_FOOT_QUAT) if _kind(s) == "foot" else [1.0, 0.0, 0.0, 0.0],
                   contype=0, conaffinity=0, rgba=[0.8, 0.6, 0.5, 0.6])
    for name, seg in SITES.items():
        bodies[seg].add_site(name=name, pos=lay["sites"][name].tolist(), size=[0.01, 0.01, 0.01])
    if free_joints is not None:
        qpos = np.array([angle[f"{j}_{a}"] for j, _, axes in JOINTS if j in free_joints for a in axes])
    spec.add_key(name=posture if isinstance(posture, str) else "posture", qpos=qpos.tolist())
    return spec


def build_model(subject: BodySubject = DEFAULT_BODY_SUBJECT, posture="driver", *, free_joints=None) -> mujoco.MjModel:
    """Compile :func:`build_spec`."""
    return build_spec(subject, posture, free_joints=free_joints).compile()


@cache
def _indices(key: tuple) -> dict:
    # key: (body names, site names, geom names, parent ids) of a compiled model
    bodies, sites, geoms, parents = key
    missing = [s for s in SEGMENTS if s not in bodies]
    if missing:
        raise InputError(f"model lacks bodies {', '.join(missing)}: not a jaxelbow body model")
    nb = len(bodies)
    sub = np.eye(nb)
    for j in range(nb - 1, 0, -1):  # children have larger ids than parents
        sub[parents[j]] += sub[j]
    return {
        # int32: the same index dtype whatever the caller's x64 setting (this dict is cached across calls)
        "body": np.array([bodies.index(s) for s in SEGMENTS], np.int32),
        "site": np.array([sites.index(n) for n in SITES], np.int32),
        "geom": np.array([geoms.index(f"{s}_geom") for s in SEGMENTS], np.int32),
        "subtree": sub,  # sub[i, j] = 1 if body j lies in the subtree of body i
    }


def _names(model, obj, n):
    return tuple(mujoco.mj_id2name(model, obj, i) or "" for i in range(n))


def subject_fields(model: mujoco.MjModel, subject: BodySubject) -> dict[str, jnp.ndarray]:
    """The device-model fields (TreeModel or mjx.Model) of ``model`` that depend on the subject, recomputed in JAX for ``subject``.

    Returns ``body_mass``, ``body_subtreemass`` (..., nbody), ``body_inertia``, ``body_ipos``, ``body_pos``
    (..., nbody, 3), ``site_pos`` (..., nsite, 3), ``geom_pos``, ``geom_size`` (..., ngeom, 3),
    ``geom_rbound`` (..., ngeom) and ``geom_aabb`` (..., ngeom, 6), with leading batch axes when the
    subject is batched; entries that belong to no segment (the world) keep ``model``'s values.
    ``device_model.replace(**subject_fields(model, s))`` (a TreeModel or an mjx.Model, jaxelbow.models.body.physics) equals the device model of ``build_model(s)`` in these
    fields. jnp-traceable; assumes a valid subject.
    """
    key = (_names(model, mujoco.mjtObj.mjOBJ_BODY, model.nbody), _names(model, mujoco.mjtObj.mjOBJ_SITE, model.nsite),
           _names(model, mujoco.mjtObj.mjOBJ_GEOM, model.ngeom), tuple(int(x) for x in model.body_parentid))
    ix = _indices(key)
    lay = _layout(subject)
    batch = lay["mass"].shape[:-1]
    dt = lay["mass"].dtype

    def base(a):
        a = jnp.asarray(a, dtype=dt)
        return jnp.broadcast_to(a, batch + a.shape)

    b, s, g = ix["body"], ix["site"], ix["geom"]
    body_mass = base(model.body_mass).at[..., b].set(lay["mass"])
    subtree = jnp.asarray(ix["subtree"], dtype=dt)
    gsize = jnp.stack([lay["geom_size"][n] for n in SEGMENTS], axis=-2)
    r, h = gsize[..., 0], gsize[..., 1]
    aabb = jnp.concatenate([jnp.zeros_like(gsize), jnp.stack([r, r, r + h], axis=-1)], axis=-1)
    return {
        "body_mass": body_mass,
        "body_subtreemass": body_mass @ subtree.T,
        "body_inertia": base(model.body_inertia).at[..., b, :].set(lay["inertia"]),
        "body_ipos": base(model.body_ipos).at[..., b, :].set(lay["ipos"]),
        "body_pos": base(model.body_pos).at[..., b, :].set(jnp.stack([lay["pos"][n] for n in SEGMENTS], axis=-2)),
        "site_pos": base(model.site_pos).at[..., s, :].set(jnp.stack([lay["sites"][n] for n in SITES], axis=-2)),
        "geom_pos": base(model.geom_pos).at[..., g, :].set(jnp.stack([lay["geom_pos"][n] for n in SEGMENTS], axis=-2)),
        "geom_size": base(model.geom_size).at[..., g, :].set(gsize),
        "geom_rbound": base(model.geom_rbound).at[..., g].set(r + h),
        "geom_aabb": base(model.geom_aabb).at[..., g, :].set(aabb),
    }
