"""The elbow model for other tools: an LS-DYNA keyword fragment and a MuJoCo MJCF plant.

**LS-DYNA** (:func:`lsdyna_fragment`): in the kN–mm–ms system of the paper's LS-DYNA model
(``jaxelbow.formats.lsdyna.CONVERSIONS``, written into the file's header), the passive element
``τ_p = −k θ − c(ω) ω`` of ``docs/model.md`` §2 as two ``*DEFINE_CURVE`` cards, the moment–angle
curve (k θ over ±π) and the damping moment against rotation rate (c_ext ω for ω < 0, c_flex ω for
ω > 0, over ±100 rad/s), referenced from a ``*CONSTRAINED_JOINT_STIFFNESS_GENERALIZED`` card on the
φ axis, whose part and coordinate-system ids are ``*PARAMETER`` references the user sets; and the
controller's gains, latency and holding torque as ``*PARAMETER`` cards, with comments saying what in
the user's model must consume them (LS-DYNA's joint stiffness cards have no delayed PID).

**MJCF** (:func:`mjcf_plant`): the forearm + hand as one body on a hinge at the elbow (de Leva
anthropometry of the subject, ``docs/model.md`` §3), the 5 kg static load welded at the grip and
the 3 kg jerk mass at the wrist (attached from t = 0, as jaxelbow's ``jerk_mode = "attached"`` with
``cut_time = 0``), MuJoCo's linear joint stiffness k and one symmetric damping, and a motor on the
hinge for the holding torque (``ctrl = τ₀``, written in a comment). A comment lists what it leaves
out: the delayed PID, the direction-dependent damping (the file uses c_ext, the damping of the
perturbation's direction).
"""

from __future__ import annotations

import math
import re

import numpy as np

from ..._io import atomic_write
from ...errors import InputError
from ...formats.lsdyna import (
    CONVERSIONS,
    conversion_comments,
    damping_curve,
    define_curve,
    joint_stiffness_generalized,
    parameter,
    wrap_comments,
)
from .anthropometry import AVERAGE_SUBJECT, arm_segments
from .dynamics import build_plant
from .protocol import Protocol

__all__ = ["write_trajectory_csv", "TRAJECTORY_CSV_COLUMNS", "lsdyna_fragment", "mjcf_plant", "LSDYNA_PARAMETERS"]

#: *PARAMETER name -> (ElbowParams field or "hold_torque", SI unit, what it is)
LSDYNA_PARAMETERS = {
    "jxkp": ("kp", "N*m/rad", "proportional gain K_p"),
    "jxki": ("ki", "N*m/(rad*s)", "integral gain K_i"),
    "jxkd": ("kd", "N*m*s/rad", "derivative gain K_d"),
    "jxdelay": ("latency", "s", "reflex latency: the controller sees the angle this long ago"),
    "jxtau0": ("hold_torque", "N*m", "holding torque tau_0 (5 kg held, forearm horizontal)"),
    "jxk": ("k", "N*m/rad", "passive stiffness (also in curve 9001)"),
    "jxcext": ("c_ext", "N*m*s/rad", "passive damping in extension (also in curve 9002)"),
    "jxcflex": ("c_flex", "N*m*s/rad", "passive damping in flexion (also in curve 9002)"),
}


def _conv(value: float, unit: str) -> float:
    return value * CONVERSIONS[unit][1]


def lsdyna_fragment(params, *, subject=AVERAGE_SUBJECT, protocol: Protocol = Protocol(), label: str = "",
                    lcid_moment: int = 9001, lcid_damping: int = 9002, jsid: int = 9001) -> str:
    """The keyword text (module docstring) for ``params`` (:class:`~jaxelbow.models.elbow.params.ElbowParams`)."""
    p = {f: float(getattr(params, f)) for f in ("k", "c_ext", "c_flex", "kp", "ki", "kd", "latency")}
    for name, v in p.items():
        if not math.isfinite(v):
            raise InputError(f"parameter {name}={v!r} is not finite")
    _check_exportable(params)
    plant = build_plant(subject, protocol)
    p["hold_torque"] = float(plant.hold_torque)
    lines = [
        "$ jaxelbow active elbow: LS-DYNA keyword fragment (fixed format, kN-mm-ms-kg)",
        f"$ {label}" if label else "$",
        f"$ subject H = {float(subject.height_m):.3f} m, forearm+hand {float(subject.forearm_hand_kg):.3f} kg; "
        f"{protocol.static_mass:g} kg held",
        *conversion_comments(),
    ]
    lines += [
        # one sentence a line: wrap_comments folds them to 80 columns
        "$ sign: phi > 0 is flexion (hand up); CIDA/CIDB's phi axis is the flexion axis.",
        "$ Curve 9001: resisting moment vs rotation [rad]; curve 9002: damping moment vs rotation rate [rad/ms] "
        "(extension < 0 < flexion).",
        "*KEYWORD",
        "*PARAMETER",
        "$ part and coordinate-system ids of YOUR model (upper arm = A, forearm = B):",
        parameter("I", "jxpida", 0), parameter("I", "jxpidb", 0), parameter("I", "jxcida", 0),
        parameter("I", "jxcidb", 0),
        "$ the active controller (consume these in your model: LS-DYNA's joint stiffness",
        "$ cards have no delayed PID; e.g. a *DEFINE_CURVE_FUNCTION with DELAY() on the",
        "$ joint angle driving a joint moment, or your user subroutine):",
        "$ tau_a = jxtau0 + jxkp e(t-d) + jxki int e(t-d) + jxkd de/dt(t-d), e = -phi,",
        "$ d = jxdelay; active torque adds to the passive joint below",
    ]
    for name, (field, unit, what) in LSDYNA_PARAMETERS.items():
        lines.append(f"$ {name}: {what} [{CONVERSIONS[unit][0]}]")
        lines.append(parameter("R", name, _conv(p[field], unit)))
    ang = np.linspace(-math.pi, math.pi, 5)
    lines += define_curve(lcid_moment, zip(ang, _conv(p["k"], "N*m/rad") * ang),
                          title="jaxelbow elbow passive moment [kN*mm] vs rotation [rad]")
    lines += damping_curve(lcid_damping, p["c_ext"], p["c_flex"],
                           title="jaxelbow elbow damping moment [kN*mm] vs rate [rad/ms]")
    lines += joint_stiffness_generalized(jsid, "&jxpida", "&jxpidb", "&jxcida", "&jxcidb",
                                         lcid=(lcid_moment, 0, 0), dlcid=(lcid_damping, 0, 0))
    lines.append("*END")
    return "\n".join(wrap_comments(lines)) + "\n"


def _check_exportable(params) -> None:
    """Refuse parameters the exported files cannot carry (one line)."""
    if float(getattr(params, "activation_tau", 0.0)) > 0:
        raise InputError("activation_tau > 0 has no counterpart in the exported files; export a fit without "
                         "activation dynamics")
    if math.isfinite(float(getattr(params, "tau_max", math.inf))):
        raise InputError(f"tau_max={float(params.tau_max):g} N*m (a saturated active torque) has no counterpart in "
                         "the exported files; export parameters without saturation")


def mjcf_plant(params, *, subject=AVERAGE_SUBJECT, protocol: Protocol = Protocol(), label: str = "") -> str:
    """The MJCF text of the elbow plant (module docstring)."""
    import mujoco  # deferred: MuJoCo, when a model is built

    _check_exportable(params)
    seg = arm_segments(subject)
    plant = build_plant(subject, protocol)
    m = float(seg.forearm_mass + seg.hand_mass)
    com = float(seg.gravity_moment) / m
    i_axis = float(seg.inertia) - m * com ** 2  # about the COM, about the hinge axis
    grip, wrist = float(seg.grip), float(seg.forearm_length)
    spec = mujoco.MjSpec()
    spec.modelname = "jaxelbow_elbow"
    spec.option.timestep = protocol.dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.gravity = [0.0, 0.0, -protocol.gravity]
    upper = spec.worldbody.add_body(name="upper_arm", pos=[0, 0, 0])
    fore = upper.add_body(name="forearm_hand", pos=[0, 0, 0])
    fore.mass = m
    fore.ipos = [com, 0, 0]
    fore.inertia = [i_axis, i_axis, i_axis]
    fore.explicitinertial = True
    j = fore.add_joint(name="elbow", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, -1, 0])  # + = flexion, hand up
    j.stiffness = [float(params.k), 0.0, 0.0]  # MuJoCo 4: [linear, higher-order terms]
    j.damping = [float(params.c_ext), 0.0, 0.0]
    fore.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, wrist, 0, 0], size=[0.03, 0, 0],
                  contype=0, conaffinity=0, mass=0)
    for name, x, mass in (("static_load", grip, protocol.static_mass), ("jerk_mass", wrist, protocol.jerk_mass)):
        b = fore.add_body(name=name, pos=[x, 0, 0])
        b.mass = mass
        b.ipos = [0, 0, 0]
        b.inertia = [1e-6, 1e-6, 1e-6]  # a point mass (MuJoCo needs some inertia; 1e-6 kg m^2 beside ~0.6)
        b.explicitinertial = True
        b.add_site(name=f"{name}_mark", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.02, 0, 0])  # no geom: MuJoCo's
        # XML writer drops an explicit inertial from a body with geoms
    fore.add_site(name="hand_grip", pos=[grip, 0, 0])
    a = spec.add_actuator(name="elbow_torque", target="elbow", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    a.gainprm[0] = 1.0
    a.ctrllimited = False
    spec.compile()
    xml = spec.to_xml()

    label = re.sub("-(?=-)", "- ", label)  # "--" may not appear inside an XML comment
    header = f"""<!--
  jaxelbow active elbow: the plant only{(' (' + label + ')') if label else ''}. Written by jaxelbow export
  (model elbow, format mjcf). Subject H = {float(subject.height_m):.3f} m, forearm+hand
  {float(subject.forearm_hand_kg):.3f} kg (de Leva; docs/model.md §3); qpos = elbow angle from the horizontal
  forearm, flexion positive; hand_grip site = the hand point jaxelbow reports (z = r_h sin theta).
  Holding torque: set ctrl[elbow_torque] = tau_0 = {float(plant.hold_torque):.6g} N*m (5 kg held, forearm level).
  The 3 kg jerk mass hangs at the wrist from t = 0 (jaxelbow: jerk_mode "attached", cut_time 0);
  before a cut, set body_mass[jerk_mass] = 0. MuJoCo joint stiffness k = {float(params.k):g} N*m/rad, damping
  {float(params.c_ext):g} N*m*s/rad. NOT in this file (jaxelbow adds them at run time):
  - the delayed PID (K_p {float(params.kp):g}, K_i {float(params.ki):g}, K_d {float(params.kd):g}, latency
    {float(params.latency) * 1e3:g} ms): MJCF has no delay line;
  - direction-dependent damping: c_flex = {float(params.c_flex):g} N*m*s/rad for flexion (this file uses c_ext,
    the perturbation's direction, for both).
  jaxelbow integrates with Heun's method at dt = {protocol.dt:g} s; this file uses RK4 at the same step.
-->
"""
    head, sep, rest = xml.partition("\n")
    return head + sep + header + rest if head.startswith("<?xml") else header + xml


#: CSV columns of a trajectory (``jaxelbow simulate --out``, read back by ``jaxelbow score``):
#: name -> (Trajectory field, scale).
TRAJECTORY_CSV_COLUMNS = {
    "time_s": ("time", 1.0),
    "angle_rad": ("angle", 1.0),
    "angular_velocity_rad_per_s": ("angular_velocity", 1.0),
    "hand_y_mm": ("hand_y", 1e3),
    "active_torque_N_m": ("active_torque", 1.0),
    "passive_torque_N_m": ("passive_torque", 1.0),
}


def write_trajectory_csv(path, traj) -> None:
    """A :class:`~jaxelbow.models.elbow.rollout.Trajectory` as CSV (:data:`TRAJECTORY_CSV_COLUMNS`), atomically."""
    cols = [np.asarray(getattr(traj, field), dtype=float) * scale for field, scale in TRAJECTORY_CSV_COLUMNS.values()]
    with atomic_write(path, newline="") as fh:
        fh.write(",".join(TRAJECTORY_CSV_COLUMNS) + "\n")
        np.savetxt(fh, np.column_stack(cols), delimiter=",", fmt="%.10g")
