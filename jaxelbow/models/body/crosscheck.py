"""jaxelbow's physics step against C MuJoCo on the occupant's exported model, with the same loads
(the engine check).

Both engines run the same ``mujoco.MjModel`` (:func:`jaxelbow.models.body.rollout.plant_for`, which is
what ``jaxelbow export --model body --format mjcf`` writes, with ``dof_damping`` set to the implicit
part of the passive damping as the rollout sets it), the same Δt and ``implicitfast`` integrator,
from the seated posture at rest, under a scenario's vehicle pulse for ``duration`` seconds.

* ``controllers=False``: the joint torques are the gravity torques of the posture (held constant)
  plus the passive elements, and the seat, belt and inertial loads are
  :func:`jaxelbow.models.body.rollout.external_loads`; in C MuJoCo the same jitted functions are evaluated
  on the host each step from ``MjData``'s arrays.
* ``engine``: the JAX step under test, ``"tree"`` (the rollout's default) or ``"mjx"``
  (``mjx.step``), :mod:`jaxelbow.models.body.physics`.
* ``controllers=True``: the JAX run adds a delayed PID on the joint angles (:mod:`jaxelbow.control`, the
  condition's gains and latency) and records the joint torques it applied each step; C MuJoCo
  replays them, its external loads still evaluated on the host.

:func:`compare` returns the largest distance between the two runs' sites over the run [m].
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ...control import controller, delay_init, delay_lag, delay_length, delay_push, delay_read
from ...loop import SaveAt, run_loop
from .controller import body_preset, dof_group_index
from .passive import load_passive, passive_moment
from .physics import device_model, forward as body_forward, step as body_step
from .restraints import place
from .rollout import BodyProtocol, Loads, _per_dof, external_loads, plant_for
from .scenario import load_scenario, pulse_from_scenario

__all__ = ["compare"]


def _setup(subject, scenario, occupant, duration, dtype):
    import jax.numpy as jnp  # deferred: JAX on first use
    import mujoco  # deferred: MuJoCo, when a model is built

    plant = plant_for(subject, occupant)
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    sc = dataclasses.replace(sc, duration_s=float(duration))
    BodyProtocol(scenario=sc, occupant=occupant)  # validates
    passive = load_passive(order=plant.dofs)
    c_imp = np.minimum(np.asarray(passive.c_ext), np.asarray(passive.c_flex))
    model = plant.model.__copy__()
    model.opt.timestep = sc.dt_s
    model.dof_damping[:] = 0.0
    model.dof_damping[6:] = c_imp
    d = mujoco.MjData(model)
    d.qpos[:] = plant.qpos0
    mujoco.mj_forward(model, d)
    tau_g = np.array(d.qfrc_bias[6:])
    pulse = pulse_from_scenario(sc, sc.dt_s, sc.duration_s, t_start=0.0)
    pulse = type(pulse)(*(None if x is None else jnp.asarray(x, dtype) for x in pulse))
    R = place(plant.restraints, model, jnp.asarray(d.site_xpos, dtype))
    R = type(R)(*(jnp.asarray(x, dtype) if np.issubdtype(np.asarray(x).dtype, np.floating) else x for x in R))
    loads = Loads(R, np.asarray(model.site_bodyid), model.nbody, jnp.asarray(model.body_mass, dtype), pulse, None, 0.0)
    return plant, sc, passive, model, tau_g, loads, c_imp


def compare(*, subject=None, scenario: str = "braking", occupant: str = "driver", duration: float = 1.0,
            controllers: bool = False, condition: str = "relaxed_aware", engine: str = "tree") -> dict:
    """Run the JAX step and C MuJoCo side by side (module docstring), in float64 when x64 is enabled, else float32.

    Returns ``{"max_site_error_m", "steps", "final_head_x_m"}``.
    """
    import jax  # deferred: JAX on first use
    import jax.numpy as jnp  # deferred: JAX on first use
    import mujoco  # deferred: MuJoCo, when a model is built

    dtype = jnp.zeros(()).dtype
    plant, sc, passive, model, tau_g, loads, c_imp = _setup(subject, scenario, occupant, duration, dtype)
    dt = sc.dt_s
    n = int(round(duration / dt))
    pas = type(passive)(*(jnp.asarray(x, dtype) for x in passive))
    c_imp_j = jnp.asarray(c_imp, dtype)
    tau_g_j = jnp.asarray(tau_g, dtype)
    params = body_preset(condition)
    groups = dof_group_index(plant.dofs)
    kp, ki, kd = (_per_dof(params, k, groups).astype(dtype) for k in ("kp", "ki", "kd"))
    lat = _per_dof(params, "latency", groups).astype(dtype)
    length = delay_length(0.2, dt)
    lag = delay_lag(lat, dt, length)
    q_ref = jnp.asarray(plant.qpos0[7:], dtype)

    def joint_torque(q, qd):
        return tau_g_j + passive_moment(q, qd, pas) + c_imp_j * qd  # the implicit part is MuJoCo's

    m = device_model(model, engine)  # what the rollout gives each engine (a TreeModel or an mjx.Model)

    damping = jnp.asarray(model.dof_damping, dtype)

    def step(c, k):
        qpos, qvel, kin, integ, line = c
        t = k * dt
        q, qd = qpos[7:], qvel[6:]
        tau = joint_torque(q, qd)
        if controllers:
            e = -(q - q_ref)
            line, taps = delay_push(line, lag, k, (e, -qd))
            e_d, edot_d = delay_read(taps, lag, "now")
            tau_a, d_integ, _ = controller(e_d, edot_d, integ, kp, ki, kd)
            tau, integ = tau + tau_a, integ + dt * d_integ
        xfrc, _ = external_loads(loads, kin.site_xpos, kin.cvel, kin.subtree_com, kin.xipos, t, 1.0)
        qfrc = jnp.zeros_like(qvel).at[6:].set(tau)
        # as C's mj_step, the step returns the kinematics of the state it started from
        qpos, qvel, kin = body_step(m, qpos, qvel, qfrc, xfrc, damping, engine=engine)
        return (qpos, qvel, kin, integ, line), (kin.site_xpos, tau)

    qpos0 = jnp.asarray(plant.qpos0, dtype)
    z = jnp.zeros(len(plant.dofs), dtype)
    c0 = (qpos0, jnp.zeros(model.nv, dtype), body_forward(m, qpos0, engine=engine).kin, z, delay_init((z, z), length))
    run = jax.jit(lambda c: run_loop(step, c, SaveAt(n))[1])
    sites_mjx, taus = (np.asarray(x) for x in run(c0))

    host_loads = jax.jit(lambda sx, cv, sc_, xi, t: external_loads(loads, sx, cv, sc_, xi, t, 1.0)[0])
    host_tau = jax.jit(joint_torque)
    d = mujoco.MjData(model)
    d.qpos[:] = plant.qpos0
    mujoco.mj_forward(model, d)
    worst = 0.0
    for k in range(n):
        if controllers:
            tau = taus[k]
        else:
            tau = np.asarray(host_tau(jnp.asarray(d.qpos[7:], dtype), jnp.asarray(d.qvel[6:], dtype)))
        xfrc = host_loads(*(jnp.asarray(a, dtype) for a in (d.site_xpos, d.cvel, d.subtree_com, d.xipos)), k * dt)
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[6:] = tau
        d.xfrc_applied[:] = np.asarray(xfrc)
        mujoco.mj_step(model, d)
        worst = max(worst, float(np.max(np.linalg.norm(d.site_xpos - sites_mjx[k], axis=-1))))
    head = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "head_cg")
    return {"max_site_error_m": worst, "steps": n, "final_head_x_m": float(d.site_xpos[head, 0])}
