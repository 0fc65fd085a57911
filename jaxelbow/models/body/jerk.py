"""The elbow jerk test on the whole body (scenario ``elbow-jerk``): the 1-DOF study on the 15-segment model.

The occupant model of :func:`jaxelbow.models.body.builder.build_spec` with every joint locked but one elbow
(``free_joints=("elbow_r",)``; the pelvis fixed to the world), the upper arm hanging vertically and
the forearm horizontal (the scenario's ``[elbow_jerk]`` table), a point mass of ``static_mass_kg``
welded at the grip site and, in ``attached`` mode, a point mass of ``jerk_mass_kg`` welded at the
wrist site whose weight a string carries until the cut (an upward force m_j g on it, dropped at
``jerk_time_s``; before the cut the arm is at rest, so the extra inertia does not act yet). In
``force_step`` mode only the weight m_j g acts at the wrist from the cut, as in the elbow model.

The joint is the elbow model's (docs/model.md §3–§4) in every part but the integrator:

* the segments: the whole body's forearm + hand is the elbow model's (jaxelbow.models.body.anthropometry);
* the passive element: :func:`jaxelbow.models.elbow.dynamics.passive_torque` on θ = q − q₀ (the elbow's
  angle from the horizontal forearm) with the elbow parameters (``k``, ``c_ext``, ``c_flex``);
* the control law: :func:`jaxelbow.control.controller` (the elbow's: PID, activation dynamics,
  saturation) on the delayed error e = −θ(t − δ) through the shared delay line, with the holding
  torque τ₀ = the gravity torque of forearm, hand and static load at the test posture (MuJoCo's
  inverse dynamics at rest);
* the step: ``mjx.step`` (MuJoCo's semi-implicit Euler, every torque explicit) instead of the elbow
  model's Heun step; ``tests/test_body_jerk.py`` holds the two within 1 mm and 5 ms.

``simulate_jerk(params, subject, scenario)`` takes :class:`jaxelbow.models.elbow.params.ElbowParams` (one
set or a leading batch axis), so the elbow's presets and conditions apply unchanged.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from ..._mjx import mjx
from ..._io import atomic_write
from ...control import controller, delay_init, delay_lag, delay_length, delay_push, delay_read
from ...errors import InputError
from ...loop import SaveAt, run_loop
from ..elbow.dynamics import activation_rate, passive_torque
from ..elbow.params import ElbowParams, validate_params
from ..elbow.presets import preset
from .anthropometry import DEFAULT_BODY_SUBJECT, validate_body_subject
from .builder import build_spec
from .physics import device_model_cached
from .scenario import Scenario, load_scenario

__all__ = ["write_jerk_csv", "JerkOutputs", "JerkPlant", "jerk_plant", "simulate_jerk", "summarize_jerk"]


class JerkOutputs(NamedTuple):
    """The elbow test on the whole body; fields but ``time`` have shape ``batch + (n_outputs,)`` (SI)."""

    time: np.ndarray  # (n_outputs,) [s] from the record's start (the cut is at the scenario's jerk_time_s, default 0)
    angle: jnp.ndarray  # θ = q − q₀ [rad], flexion positive (the elbow model's angle)
    hand_y: jnp.ndarray  # vertical displacement of the grip site since t = 0 [m], up positive (downward negative)
    active_torque: jnp.ndarray  # τ_a including the holding torque [N m]
    passive_torque: jnp.ndarray  # τ_p [N m]


@dataclass(frozen=True, eq=False)
class JerkPlant:
    """The locked whole-body model of one subject and one test set-up (built once, on the host)."""

    model: object  # mujoco.MjModel, nq = nv = 1
    q0: float  # the test posture's elbow angle [rad]
    hold_torque: float  # τ₀ [N m]
    grip_site: int
    load_body: int  # the jerk load's body (attached) or the forearm (force_step)
    load_point: np.ndarray  # (3,) where the jerk load acts, in the load body's frame [m]
    jerk_weight: float  # m_j g [N]
    attached: bool

    @property
    def mjx_model(self):
        """The MJX model in the current default float width (float64 under ``jax.enable_x64``)."""

        return device_model_cached(self, self.model, "mjx")


def jerk_plant(subject, spec) -> JerkPlant:
    """Build (or fetch) the locked model for ``subject`` and the scenario's ``[elbow_jerk]`` spec."""

    subject = DEFAULT_BODY_SUBJECT if subject is None else subject
    validate_body_subject(subject)
    return _build(type(subject)(*(float(x) for x in subject)), spec)


@functools.cache  # one plant per subject (its values) and test set-up
def _build(subject, spec) -> JerkPlant:
    side = spec.arm[0]
    posture = {f"shoulder_{side}_flex": float(np.degrees(spec.shoulder_flex_rad)),
               f"elbow_{side}_flex": float(np.degrees(spec.elbow_flex_rad))}
    ms = build_spec(subject, posture, free_joints=(f"elbow_{side}",))
    ms.modelname = "jaxelbow_body_elbow_jerk"
    forearm = ms.body(f"forearm_hand_{side}")
    grip = np.array(ms.site(f"grip_{side}").pos)
    wrist = np.array(ms.site(f"wrist_{side}").pos)
    tiny = [1e-9] * 3  # a point mass (MuJoCo wants a positive inertia)
    if spec.static_mass_kg > 0:
        forearm.add_body(name="static_load", pos=grip.tolist(), explicitinertial=True, mass=spec.static_mass_kg,
                         ipos=[0.0, 0.0, 0.0], inertia=tiny)
    attached = spec.jerk_mode == "attached" and spec.jerk_mass_kg > 0
    if attached:
        forearm.add_body(name="jerk_load", pos=wrist.tolist(), explicitinertial=True, mass=spec.jerk_mass_kg,
                         ipos=[0.0, 0.0, 0.0], inertia=tiny)
    model = ms.compile()
    g = -float(model.opt.gravity[2])
    weight = spec.jerk_mass_kg * g
    if attached:
        load_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "jerk_load")
        point = np.zeros(3)
    else:
        load_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"forearm_hand_{side}")
        point = wrist
    d = mujoco.MjData(model)
    d.qpos[:] = model.key_qpos[0]
    mujoco.mj_inverse(model, d)  # at rest: the torque that holds the posture against gravity
    hold = float(d.qfrc_inverse[0])
    if attached:  # ... less the moment of the string, which carries the jerk mass before the cut
        qfrc = np.zeros(model.nv)
        mujoco.mj_applyFT(model, d, np.array([0.0, 0.0, weight]), np.zeros(3), d.xipos[load_body], load_body, qfrc)
        hold -= float(qfrc[0])
    grip_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"grip_{side}")
    return JerkPlant(model, float(model.key_qpos[0, 0]), hold, grip_site, load_body, point, weight, attached)


def _run_one(p, plant: JerkPlant, scenario, output_dt: float, max_latency: float, blend: float, m):
    mj = mjx()

    spec = scenario.elbow_jerk
    dtype = m.opt.timestep.dtype
    dt = scenario.dt_s
    m = m.replace(opt=m.opt.replace(timestep=jnp.asarray(dt, dtype)))  # the scenario's step, not the built model's
    S = int(round(output_dt / dt))
    n_out = int(round(scenario.duration_s / output_dt)) + 1
    length = delay_length(max_latency, dt)
    lag = delay_lag(p.latency, dt, length, channels=1)  # one channel: the elbow angle
    filt = activation_rate(p)
    tau0 = jnp.asarray(plant.hold_torque, dtype)
    nbody = plant.model.nbody
    point = jnp.asarray(plant.load_point, dtype)

    d = mj.make_data(m).replace(qpos=jnp.asarray([plant.q0], dtype))
    d = mj.forward(m, d)
    y0 = d.site_xpos[plant.grip_site, 2]

    def load_force(d, on):
        """xfrc of the jerk load: the string's upward pull before the cut (attached), or its weight after (force_step)."""
        if plant.attached:
            f = jnp.array([0.0, 0.0, plant.jerk_weight], dtype) * (1.0 - on)
        else:
            f = jnp.array([0.0, 0.0, -plant.jerk_weight], dtype) * on
        R = d.xmat[plant.load_body]
        arm = R @ point + d.xpos[plant.load_body] - d.xipos[plant.load_body]
        return jnp.zeros((nbody, 6), dtype).at[plant.load_body].set(jnp.concatenate([jnp.cross(arm, f), f]))

    def step(c, n):
        d, integ, act, line = c
        theta, omega = d.qpos - plant.q0, d.qvel  # (1,)
        line, taps = delay_push(line, lag, n, (theta, omega))
        th_d, om_d = delay_read(taps, lag, "now")
        tau_a, d_integ, d_act = controller(-th_d, -om_d, integ, p.kp, p.ki, p.kd, tau0, activation=act,
                                           filter_rate=filt, tau_max=p.tau_max)
        tau_p = passive_torque(theta, omega, p, blend)
        on = (n * dt >= spec.jerk_time_s - 0.5 * dt).astype(dtype)
        d = d.replace(qfrc_applied=(tau_a + tau_p).astype(dtype), xfrc_applied=load_force(d, on))
        d = mj.step(m, d)  # its kinematics are those of the state at step n (it integrates after them)
        out = (theta[0], d.site_xpos[plant.grip_site, 2] - y0, tau_a[0], tau_p[0])
        return (d, integ + dt * d_integ, act + dt * d_act, line), out  # explicit Euler for the controller's states

    z = jnp.zeros(1, dtype)
    c0 = (d, z, tau0 + z, delay_init((z, z), length))
    return run_loop(step, c0, SaveAt(n_out, S))[1]


@functools.cache  # one program per plant (built once each), scenario and numerics
def _compiled(plant: JerkPlant, sc, output_dt: float, max_latency: float, damping_blend: float, batched: bool):
    def one(q, m):
        return _run_one(q, plant, sc, output_dt, max_latency, damping_blend, m)

    return jax.jit(jax.vmap(one, in_axes=(0, None)) if batched else one)


def simulate_jerk(params=None, subject=None, scenario="elbow-jerk", *, condition: str = "open_eye_tensed",
                  output_dt: float | None = None, max_latency: float = 0.2, damping_blend: float = 1e-3) -> JerkOutputs:
    """The elbow jerk test on the whole body for one :class:`~jaxelbow.models.elbow.params.ElbowParams` or a batch.

    ``params`` default: the elbow preset of ``condition``. ``subject``: a
    :class:`~jaxelbow.models.body.anthropometry.BodySubject`. ``scenario``: a scenario of kind ``elbow-jerk``
    (name, path or :class:`~jaxelbow.models.body.scenario.Scenario`). ``output_dt`` defaults to the step;
    ``max_latency`` sizes the delay line; ``damping_blend`` as the elbow's ``Protocol``.
    """

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if sc.kind != "elbow-jerk" or sc.elbow_jerk is None:
        raise InputError(f"scenario {sc.name!r} is not an elbow jerk test (kind {sc.kind!r})")
    output_dt = sc.dt_s if output_dt is None else float(output_dt)
    ratio = output_dt / sc.dt_s
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
        raise InputError(f"output_dt={output_dt!r} s must be a multiple of the step {sc.dt_s!r} s")
    n = sc.duration_s / output_dt
    if abs(n - round(n)) > 1e-6 * max(1.0, n):
        raise InputError(f"output_dt={output_dt!r} s does not divide the scenario's duration_s={sc.duration_s!r} s")
    if not 0 <= max_latency < sc.duration_s:
        raise InputError(f"max_latency={max_latency!r} s must be in [0, duration {sc.duration_s} s)")
    params = preset(condition) if params is None else params
    if not isinstance(params, ElbowParams):
        raise InputError(f"params must be ElbowParams, got {type(params).__name__}")
    validate_params(params, max_latency=max_latency, dt=sc.dt_s)
    lat = np.asarray(params.latency, float)
    if (lat > max_latency + 1e-12).any():
        raise InputError(f"latency={float(lat.max())!r} s exceeds the delay line (max_latency={max_latency!r} s)")
    plant = jerk_plant(subject, sc.elbow_jerk)
    leaves = [jnp.asarray(x, float) for x in params]
    shape = jnp.broadcast_shapes(*(x.shape for x in leaves))
    if len(shape) > 1:
        raise InputError(f"params take at most one batch axis, got shape {shape}")
    p = ElbowParams(*(jnp.broadcast_to(x, shape) for x in leaves))
    run = _compiled(plant, sc, output_dt, float(max_latency), float(damping_blend), bool(shape))
    theta, y, tau_a, tau_p = run(p, plant.mjx_model)
    n_out = int(round(sc.duration_s / output_dt)) + 1
    return JerkOutputs(np.arange(n_out) * output_dt, theta, y, tau_a, tau_p)


def summarize_jerk(out: JerkOutputs) -> dict:
    """``jaxelbow simulate``'s summary of one run: peak (most negative) hand drop, its time, the final value (mm, ms)."""
    y = np.asarray(out.hand_y)
    if y.ndim != 1:
        raise InputError("summarize_jerk takes the outputs of one parameter set")
    k = int(np.argmin(y))
    return {"peak_mm": float(y[k] * 1e3), "peak_time_ms": round(float(out.time[k] * 1e3), 6),
            "final_mm": float(y[-1] * 1e3)}


def write_jerk_csv(path, out) -> None:
    """The :class:`JerkOutputs` of the elbow jerk test on the body as CSV (mm, deg, N·m), atomically."""
    cols = {"time_ms": out.time * 1e3, "hand_y_mm": out.hand_y * 1e3, "angle_deg": np.degrees(out.angle),
            "active_torque_n_m": out.active_torque, "passive_torque_n_m": out.passive_torque}
    with atomic_write(path, newline="") as fh:
        fh.write("# jaxelbow body simulate --scenario elbow-jerk: grip point vertical displacement (up positive), "
                 "elbow angle from the horizontal forearm (flexion positive), torques incl. the holding torque\n")
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, np.column_stack(list(cols.values())), delimiter=",", fmt="%.10g")
