"""A muscle-driven elbow on MuJoCo: the truth behind the SYNTHETIC virtual volunteers (docs/muscle.md).

Not the model a fit uses. The forearm of each virtual volunteer is moved by six Hill-type MuJoCo
muscles (``dyntype``/``gaintype``/``biastype`` muscle: activation dynamics, force–length–velocity,
passive fibre force) whose paths (spatial tendons through the OpenSim arm26 via points, the triceps
and brachialis wrapping an elbow cylinder) give moment arms that change with the elbow angle. The
muscles are driven by a neural controller, not a PID:

* feed-forward activation that holds the arm and the 5 kg static load still before the cut, on top
  of a co-contraction level (both flexors and extensors; tensed high, relaxed near zero);
* a stretch reflex on each muscle's normalised fibre length and lengthening velocity (spindle-like),
  with a short-latency (spinal, ``latency_short``) and a long-latency (``latency_long``) component
  whose gains scale with the muscle's background activation (automatic gain scaling);
* a voluntary correction on the elbow angle after a reaction time (low-pass filtered, flexors);
* with open eyes, an anticipatory flexor activation timed to the cut (with a per-trial timing error).

Muscle parameters and path points come from ``data/muscles/`` (arm26, Holzbaur et al. 2005; the data
files cite the source per row). The arm's inertia is the subject's (docs/model.md §3, de Leva): the
same anthropometry as the PID model, so the two models differ in the actuator, not in the plant.

All arms of a batch (subjects × conditions × trials × seeds) live side by side in **one** MuJoCo
model built with :class:`mujoco.MjSpec`, each copy with its own geometry, strength and inertia, so one
``mj_step`` advances all of them and the controller is vectorised over arms × muscles in NumPy.
C MuJoCo, not MJX: the batch is cheap (tens of µs per arm-step) and the generator needs no gradient.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ...errors import InputError
from ...resources import data_dir
from .anthropometry import Subject, arm_segments

__all__ = ["Muscle", "load_muscles", "NeuralControl", "ArmBatch", "build_arms", "simulate_arms",
           "REFERENCE_STATURE", "ELBOW_RANGE"]

#: Stature [m] the arm26 geometry is taken to belong to: Table 1's average subject (jaxelbow's choice;
#: each subject's muscle geometry, fibre and tendon lengths are scaled by height / this).
REFERENCE_STATURE = 1.72
#: Elbow flexion range of arm26 [rad] (0 = straight arm); the experiment holds it at pi/2.
ELBOW_RANGE = (0.0, 2.26892803)
_ELBOW_CENTRE = (0.0061, -0.2904, -0.0123)  # arm26 r_elbow location in the humerus frame [m]
_WRAP_CENTRE = (0.0028, -0.2919, -0.0069)  # arm26 wrap cylinder 'TRI' on the humerus [m]
_WRAP_RADIUS = 0.016
_GRAVITY = 9.81
#: MuJoCo muscle curve parameters (lmin, lmax, vmax [l_opt/s], fpmax, fvmax), chosen so that MuJoCo's
#: piecewise-quadratic curves come close to the Thelen (2003) curves of arm26 (KshapeActive 0.5,
#: KshapePassive 4, FmaxMuscleStrain 0.6) at the elbow's working lengths: active force-length within
#: 0.01 at normalised lengths 0.74 and 0.84, passive force 0.088 against 0.087 at 1.26
#: (tests/test_muscle.py); vmax and the eccentric plateau fvmax are arm26's max_contraction_velocity
#: and Flen. MuJoCo's defaults (0.5, 1.6, 1.5, 1.3, 1.2) are narrower and far stiffer in stretch.
_CURVES = (0.0, 2.0, 10.0, 0.65, 1.8)


@dataclass(frozen=True)
class Muscle:
    name: str
    role: str  # "flexor" | "extensor"
    f_max: float  # [N]
    l_opt: float  # optimal fibre length [m]
    l_ts: float  # tendon slack length [m]
    pennation: float  # at optimal length [rad]
    tau_act: float  # [s]
    tau_deact: float  # [s]
    wrap: str  # "none" | "anterior" | "posterior"
    points: tuple  # ((body, (x, y, z)), ...) in arm26 frames [m]


def _rows(path: Path):
    with open(path, newline="") as f:
        yield from csv.DictReader(line for line in f if not line.startswith("#"))


def load_muscles(folder: str | Path | None = None) -> list[Muscle]:
    """The six arm26 elbow muscles of ``data/muscles/`` (or ``folder``)."""
    if folder is None:
        folder = data_dir() / "muscles"
    folder = Path(folder)
    points: dict[str, list] = {}
    for r in _rows(folder / "arm26_elbow_paths.csv"):
        points.setdefault(r["muscle"], []).append((int(r["point"]), r["body"],
                                                   (float(r["x_m"]), float(r["y_m"]), float(r["z_m"]))))
    out = []
    for r in _rows(folder / "arm26_elbow_muscles.csv"):
        name = r["muscle"]
        pts = tuple((b, xyz) for _, b, xyz in sorted(points.get(name, [])))
        if len(pts) < 2 or pts[-1][0] != "forearm" or pts[0][0] != "humerus":
            raise InputError(f"{folder}: muscle {name!r} needs a path from the humerus to the forearm")
        if r["role"] not in ("flexor", "extensor") or r["wrap"] not in ("none", "anterior", "posterior"):
            raise InputError(f"{folder}: muscle {name!r}: bad role {r['role']!r} or wrap {r['wrap']!r}")
        out.append(Muscle(name, r["role"], float(r["max_isometric_force_N"]), float(r["optimal_fiber_length_m"]),
                          float(r["tendon_slack_length_m"]), float(r["pennation_at_optimal_rad"]),
                          float(r["activation_time_constant_s"]), float(r["deactivation_time_constant_s"]),
                          r["wrap"], pts))
    if not out:
        raise InputError(f"{folder}: no muscles")
    return out


@dataclass(frozen=True)
class NeuralControl:
    """Neural control of one arm (one trial). Arrays of these are passed as fields of shape (N,)."""

    cocontraction: float  # background activation of every muscle on top of the holding activation [0-1]
    reflex_gain: float  # stretch-reflex gain [activation per unit normalised stretch, per unit background]
    latency_short: float  # [s] spinal component
    latency_long: float  # [s] long-latency component
    long_to_short: float  # gain of the long-latency component relative to the short one
    velocity_weight: float  # spindle velocity weight [s] (normalised stretch + w * normalised lengthening rate)
    voluntary_gain: float  # flexor activation per rad of elbow drop
    voluntary_latency: float  # [s]
    voluntary_tau: float  # [s] low-pass of the voluntary command
    anticipation: float  # peak anticipatory flexor activation (0: closed eyes)
    anticipation_time: float  # [s] onset relative to the cut
    anticipation_rise: float  # [s]
    anticipation_decay: float  # [s]


@dataclass
class ArmBatch:
    """One compiled MuJoCo model with N arms side by side, and what the controller needs of it."""

    model: object  # mujoco.MjModel
    n_arms: int
    muscles: list
    q0: float  # initial elbow flexion [rad]
    qpos_adr: np.ndarray  # (N,)
    dof_adr: np.ndarray  # (N,)
    act_ids: np.ndarray  # (N, M) actuator ids
    grip_site: np.ndarray  # (N,) site ids of the hand marker (grip point)
    jerk_body: np.ndarray  # (N,) body ids of the jerk load
    jerk_mass: float
    l_opt: np.ndarray  # (N, M) scaled optimal fibre lengths [m]
    l_ts: np.ndarray  # (N, M)
    flexor: np.ndarray  # (M,) bool


def build_arms(heights: Sequence[float], forearm_hand_kg: Sequence[float], strength: np.ndarray | None = None, *,
               muscles: list | None = None, dt: float = 0.0005, static_load_kg: float = 5.0,
               jerk_load_kg: float = 3.0, joint_damping: float = 0.05) -> ArmBatch:
    """Build N arms (``heights``, ``forearm_hand_kg`` per arm; ``strength`` (N,) factors on F_max).

    Geometry (via points, elbow centre, wrap cylinder, fibre and tendon lengths) scales with
    height / :data:`REFERENCE_STATURE`; the maximum isometric force with its square and ``strength``.
    The elbow axis is the z axis (arm26's is within 4° of it); the upper arm hangs vertical and is
    fixed; gravity is −y (arm26's frames). Contacts are off (the arms never touch).
    """
    import mujoco  # deferred: MuJoCo, when a model is built

    muscles = load_muscles() if muscles is None else muscles
    H = np.asarray(heights, float)
    M_fh = np.asarray(forearm_hand_kg, float)
    N = H.size
    if M_fh.shape != H.shape:
        raise InputError("heights and forearm_hand_kg differ in length")
    strength = np.ones(N) if strength is None else np.asarray(strength, float)
    spec = mujoco.MjSpec()
    spec.option.timestep = dt
    spec.option.gravity = [0.0, -_GRAVITY, 0.0]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # no contacts (the arms never touch); no automatic reset: a diverging arm must stay visible as
    # NaN instead of MuJoCo silently restarting every arm of the batch
    spec.option.disableflags = int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    spec.compiler.LRopt.mode = mujoco.mjtLRMode.mjLRMODE_NONE
    q0 = math.pi / 2
    l_opt = np.zeros((N, len(muscles)))
    l_ts = np.zeros((N, len(muscles)))
    for k in range(N):
        s = H[k] / REFERENCE_STATURE
        seg = arm_segments(Subject(float(H[k]), float(M_fh[k])))
        L_f, m_f, m_h, r_f, r_h = (float(getattr(seg, a)) for a in ("forearm_length", "forearm_mass", "hand_mass",
                                                                     "forearm_com", "grip"))
        k_f = 0.265 * L_f
        k_h = 0.235 * float(seg.hand_length)
        hum = spec.worldbody.add_body(name=f"humerus{k}", pos=[1.0 * k, 0.0, 0.0])
        hum.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, name=f"wrap{k}", size=[_WRAP_RADIUS * s, 0.03 * s, 0],
                     pos=[c * s for c in _WRAP_CENTRE], contype=0, conaffinity=0, group=3)
        # side sites of the wrap cylinder: anterior (+x) and posterior (-x) of the elbow
        for side, sign in (("anterior", 1.0), ("posterior", -1.0)):
            p = [c * s for c in _WRAP_CENTRE]
            p[0] += sign * 2.0 * _WRAP_RADIUS * s
            hum.add_site(name=f"wrap{k}_{side}", pos=p)
        fa = hum.add_body(name=f"forearm{k}", pos=[c * s for c in _ELBOW_CENTRE])
        # forearm + hand + static load as one body along the forearm's -y axis (the arm hangs at q = 0)
        masses = [(m_f, r_f, k_f), (m_h, r_h, k_h), (static_load_kg, r_h, 0.0)]
        M = sum(m for m, _, _ in masses)
        c = sum(m * r for m, r, _ in masses) / M
        I_c = sum(m * (r * r + g * g) for m, r, g in masses) - M * c * c
        fa.mass = M
        fa.ipos = [0.0, -c, 0.0]
        fa.inertia = [I_c, 1e-3 * I_c + 1e-6, I_c]
        fa.explicitinertial = True
        fa.add_joint(name=f"elbow{k}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], damping=joint_damping,
                     range=list(ELBOW_RANGE), limited=mujoco.mjtLimited.mjLIMITED_FALSE)
        fa.add_site(name=f"grip{k}", pos=[0.0, -r_h, 0.0])
        jb = fa.add_body(name=f"jerk{k}", pos=[0.0, -L_f, 0.0])
        jb.mass = 1e-9
        jb.inertia = [1e-12, 1e-12, 1e-12]
        jb.explicitinertial = True
        for i, mu in enumerate(muscles):
            l_opt[k, i] = mu.l_opt * s
            l_ts[k, i] = mu.l_ts * s
            t = spec.add_tendon(name=f"{mu.name}{k}")
            names = []
            for j, (body, xyz) in enumerate(mu.points):
                sname = f"{mu.name}{k}_p{j + 1}"
                if body == "humerus":
                    hum.add_site(name=sname, pos=[v * s for v in xyz])
                else:
                    fa.add_site(name=sname, pos=[v * s for v in xyz])
                names.append((body, sname))
            for j, (body, sname) in enumerate(names):
                if mu.wrap != "none" and body == "forearm" and j > 0 and names[j - 1][0] == "humerus":
                    t.wrap_geom(f"wrap{k}", f"wrap{k}_{mu.wrap}")
                t.wrap_site(sname)
            f = mu.f_max * math.cos(mu.pennation) * s * s * strength[k]
            spec.add_actuator(name=f"{mu.name}{k}", trntype=mujoco.mjtTrn.mjTRN_TENDON, target=f"{mu.name}{k}",
                              dyntype=mujoco.mjtDyn.mjDYN_MUSCLE, gaintype=mujoco.mjtGain.mjGAIN_MUSCLE,
                              biastype=mujoco.mjtBias.mjBIAS_MUSCLE,
                              dynprm=[mu.tau_act, mu.tau_deact] + [0.0] * 8,
                              gainprm=[0.75, 1.05, f, 200.0, *_CURVES, 0.0],
                              biasprm=[0.75, 1.05, f, 200.0, *_CURVES, 0.0],
                              ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE, ctrlrange=[0.0, 1.0])
    model = spec.compile()
    qpos_adr = np.array([model.jnt_qposadr[model.joint(f"elbow{k}").id] for k in range(N)])
    dof_adr = np.array([model.jnt_dofadr[model.joint(f"elbow{k}").id] for k in range(N)])
    act_ids = np.array([[model.actuator(f"{mu.name}{k}").id for mu in muscles] for k in range(N)])
    batch = ArmBatch(model, N, muscles, q0, qpos_adr, dof_adr, act_ids,
                     np.array([model.site(f"grip{k}").id for k in range(N)]),
                     np.array([model.body(f"jerk{k}").id for k in range(N)]), float(jerk_load_kg), l_opt, l_ts,
                     np.array([mu.role == "flexor" for mu in muscles]))
    _set_length_ranges(batch)
    return batch


def _set_length_ranges(b: ArmBatch) -> None:
    """Musculotendon length range over the elbow range, and MuJoCo's muscle ``range`` chosen so that
    MuJoCo's normalised length is the fibre length over the optimal fibre length of a rigid tendon:
    (L − l_ts) / l_opt (MuJoCo: range0 + (L − lr0) / L0 with L0 = (lr1 − lr0) / (range1 − range0))."""
    import mujoco  # deferred: MuJoCo, when a model is built

    m = b.model
    d = mujoco.MjData(m)
    grid = np.linspace(*ELBOW_RANGE, 61)
    lengths = []
    for q in grid:
        d.qpos[b.qpos_adr] = q
        mujoco.mj_fwdPosition(m, d)
        lengths.append(d.actuator_length[b.act_ids].copy())
    L = np.array(lengths)  # (G, N, M)
    lr0, lr1 = L.min(0), L.max(0)
    ids = b.act_ids
    r0 = (lr0 - b.l_ts) / b.l_opt
    r1 = r0 + (lr1 - lr0) / b.l_opt
    m.actuator_lengthrange[ids, 0] = lr0
    m.actuator_lengthrange[ids, 1] = lr1
    for prm in (m.actuator_gainprm, m.actuator_biasprm):
        prm[ids, 0] = r0
        prm[ids, 1] = r1


def fibre_length(b: ArmBatch, actuator_length: np.ndarray) -> np.ndarray:
    """Normalised fibre length (L − l_ts) / l_opt, (N, M)."""
    return (actuator_length - b.l_ts) / b.l_opt


def passive_joint_moment(q, qdot, *, k_lo=1.5, b_lo=8.0, k_hi=1.5, b_hi=8.0):
    """Elbow joint moment of the non-muscle tissues [N·m]: zero in mid-range, stiffening exponentially
    towards full extension (q = 0) and full flexion (arm26's limit), double-exponential form."""
    lo, hi = ELBOW_RANGE
    return k_lo * np.exp(-b_lo * (q - lo)) - k_hi * np.exp(-b_hi * (hi - q))


def _holding(b: ArmBatch, d, cocontraction: np.ndarray) -> np.ndarray:
    """Activations (N, M) that hold every arm still at q0 with the static load: extensors at the
    co-contraction level, flexors at the level that balances gravity, the passive moments and the
    extensors (all flexors the same activation). Raises InputError if the flexors cannot hold."""
    import mujoco  # deferred: MuJoCo, when a model is built

    m = b.model
    N, M = b.act_ids.shape
    d.qpos[b.qpos_adr] = b.q0
    d.qvel[:] = 0
    d.act[:] = 0
    d.qfrc_applied[:] = 0
    d.qfrc_applied[b.dof_adr] = passive_joint_moment(b.q0, 0.0)
    actadr = m.actuator_actadr[b.act_ids]
    mujoco.mj_forward(m, d)
    qa0 = d.qfrc_actuator[b.dof_adr].copy()
    base = qa0 + d.qfrc_passive[b.dof_adr] + d.qfrc_applied[b.dof_adr] - d.qfrc_bias[b.dof_adr]
    unit = np.zeros((N, M))
    for i in range(M):
        d.act[:] = 0
        d.act[actadr[:, i]] = 1.0
        mujoco.mj_forward(m, d)
        unit[:, i] = d.qfrc_actuator[b.dof_adr] - qa0
    act = np.where(b.flexor, 0.0, cocontraction[:, None])
    flex_unit = (unit * b.flexor).sum(1)
    need = -(base + (unit * act).sum(1))
    a_f = need / flex_unit
    if not (np.all(np.isfinite(a_f)) and np.all(a_f > 0) and np.all(a_f < 1)):
        raise InputError(f"the flexors cannot hold the static load (activation {a_f.min():.3g}–{a_f.max():.3g})")
    act = np.where(b.flexor, a_f[:, None], act)
    return act


def simulate_arms(b: ArmBatch, control: Mapping[str, np.ndarray], *, t_start: float = -0.1, t_end: float = 1.1,
                  output_dt: float = 0.001, progress=None) -> dict:
    """Run every arm of ``b`` from static equilibrium at ``t_start`` through the cut at t = 0 to ``t_end``.

    ``control``: the :class:`NeuralControl` fields, each an array of shape (N,). Returns ``time`` (T,),
    ``hand_y`` (N, T) vertical grip-point displacement [m] (up positive), ``angle`` (N, T) elbow
    flexion change [rad], ``activation`` (N, T, M). The reflexes and the voluntary loop start from
    the state at ``t_start`` (so the static hold has no reflex drive).
    """
    import mujoco  # deferred: MuJoCo, when a model is built

    m = b.model
    dt = float(m.opt.timestep)
    N, M = b.act_ids.shape
    c = {k: np.broadcast_to(np.asarray(v, float), (N,)).copy() for k, v in control.items()}
    fields = NeuralControl.__dataclass_fields__
    missing = [f for f in fields if f not in c]
    unknown = [f for f in c if f not in fields]
    if missing or unknown:
        raise InputError(f"control: missing {', '.join(missing) or '-'}; unknown {', '.join(unknown) or '-'} "
                         "(strength is a property of the built arms: build_arms(strength=...))")
    d = mujoco.MjData(m)
    hold = _holding(b, d, c["cocontraction"])
    # initial state: at rest, activations at the holding level
    d.qpos[b.qpos_adr] = b.q0
    d.qvel[:] = 0
    actadr = m.actuator_actadr[b.act_ids]
    d.act[actadr] = hold
    d.time = t_start
    mujoco.mj_forward(m, d)
    n_steps = int(round((t_end - t_start) / dt))
    every = int(round(output_dt / dt))
    if abs(every * dt - output_dt) > 1e-12:
        raise InputError(f"output_dt={output_dt} is not a multiple of the step {dt}")
    lmax_delay = int(math.ceil(max(c["latency_long"].max(), c["latency_short"].max(), c["voluntary_latency"].max())
                               / dt)) + 2
    hist_len = lmax_delay + 1
    l0 = fibre_length(b, d.actuator_length[b.act_ids])
    y0 = d.site_xpos[b.grip_site, 1].copy()
    d_short = np.rint(c["latency_short"] / dt).astype(int)
    d_long = np.rint(c["latency_long"] / dt).astype(int)
    d_vol = np.rint(c["voluntary_latency"] / dt).astype(int)
    flex = b.flexor[None, :].astype(float)
    gain_scale = c["reflex_gain"][:, None] * (0.05 + hold)  # automatic gain scaling on the background level
    n_out = n_steps // every + 1
    out_t = np.zeros(n_out)
    out_y = np.zeros((N, n_out))
    out_q = np.zeros((N, n_out))
    out_a = np.zeros((N, n_out, M))
    try:
        _loop(b, m, d, c, hold, actadr, n_steps, every, t_start, dt, hist_len, d_short, d_long, d_vol,
              gain_scale, flex, l0, y0, out_t, out_y, out_q, out_a, progress)
    finally:
        m.body_mass[b.jerk_body] = 1e-9  # the model can be run again, also after an interruption
    bad = [w for w in ("mjWARN_BADQACC", "mjWARN_BADQVEL", "mjWARN_BADQPOS")
           if d.warning[int(getattr(mujoco.mjtWarning, w))].number > 0]
    if bad or not np.all(np.isfinite(out_y)):
        raise InputError(f"the muscle-driven arm diverged ({', '.join(bad) or 'non-finite output'})")
    return {"time": np.round(out_t, 9), "hand_y": out_y, "angle": out_q, "activation": out_a, "holding": hold}


def _loop(b, m, d, c, hold, actadr, n_steps, every, t_start, dt, hist_len, d_short, d_long, d_vol, gain_scale, flex,
          l0, y0, out_t, out_y, out_q, out_a, progress) -> None:
    """The time loop of :func:`simulate_arms`. Each step: ``mj_step1`` (positions and velocities of
    the current state: kinematics, tendon lengths and velocities), record and sense that state,
    set the excitations and the passive joint moment from it, ``mj_step2`` (forces, integration)."""
    import mujoco  # deferred: MuJoCo, when a model is built

    N, M = b.act_ids.shape
    ar = np.arange(N)
    spindle_hist = np.zeros((hist_len, N, M))
    angle_hist = np.zeros((hist_len, N))
    vol = np.zeros(N)
    for step in range(n_steps + 1):
        t = t_start + step * dt
        mujoco.mj_step1(m, d)
        if step % every == 0:
            j = step // every
            out_t[j] = t
            out_y[:, j] = d.site_xpos[b.grip_site, 1] - y0
            out_q[:, j] = d.qpos[b.qpos_adr] - b.q0
            out_a[:, j] = d.act[actadr]
        if step == n_steps:
            break
        if t >= -1e-12:  # the jerk load hangs on the wrist from the cut on (mj_step1 has already used the old
            # mass for this step, so it acts from the next step: 1 step after the cut, docs/muscle.md)
            m.body_mass[b.jerk_body] = b.jerk_mass
        lf = fibre_length(b, d.actuator_length[b.act_ids])
        vf = d.actuator_velocity[b.act_ids] / b.l_opt
        slot = step % hist_len
        spindle_hist[slot] = np.maximum(0.0, (lf - l0) + c["velocity_weight"][:, None] * np.maximum(vf, 0.0))
        angle_hist[slot] = b.q0 - d.qpos[b.qpos_adr]  # elbow drop [rad], positive down
        # delayed signals (before t_start the history holds the rest state: zeros)
        s_short = spindle_hist[(step - np.minimum(d_short, step)) % hist_len, ar] * (step >= d_short)[:, None]
        s_long = spindle_hist[(step - np.minimum(d_long, step)) % hist_len, ar] * (step >= d_long)[:, None]
        e_vol = angle_hist[(step - np.minimum(d_vol, step)) % hist_len, ar] * (step >= d_vol)
        vol += dt / c["voluntary_tau"] * (c["voluntary_gain"] * e_vol - vol)
        ta = t - c["anticipation_time"]
        ant = c["anticipation"] * np.where(ta < 0, 0.0, np.where(
            ta < c["anticipation_rise"], ta / c["anticipation_rise"],
            np.exp(-(ta - c["anticipation_rise"]) / c["anticipation_decay"])))
        u = hold + gain_scale * (s_short + c["long_to_short"][:, None] * s_long) + flex * (vol + ant)[:, None]
        d.ctrl[b.act_ids] = np.clip(u, 0.0, 1.0)
        d.qfrc_applied[b.dof_adr] = passive_joint_moment(d.qpos[b.qpos_adr], d.qvel[b.dof_adr])
        mujoco.mj_step2(m, d)
        if progress is not None and step % 200 == 0:
            progress(step / n_steps)
