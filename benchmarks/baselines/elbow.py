"""The same elbow model three other ways, for comparison only (benchmarks and parity tests).

Each baseline takes the same :class:`ElbowParams` batch (flat leaves of shape (B,)), the same
:class:`Subject` and :class:`Protocol`, and builds its constants from the same
``jaxelbow.models.elbow.dynamics.build_plant`` (docs/model.md §3–§4). They return the hand displacement y(t) = r_h sin θ
[m] at the protocol's output times, shape (B, n_outputs), or its summary (peak, time of peak, final).

* :func:`mjx_hand` — MuJoCo MJX: a hinge with a forearm body whose mass, centre of mass and inertia
  reproduce I = I_arm + m_j L_f² and the gravity moment Σ m r of the loaded arm, with gravity on in
  MuJoCo (so MuJoCo computes τ_g = −g cos θ Σ m r itself). The passive K-joint torque (its
  direction-dependent damping is not a MuJoCo joint property) and the PID torque from its own latency
  ring buffer (linear interpolation, as in the core) are computed in JAX outside ``mjx.step`` and
  written into ``qfrc_applied`` each step; ``vmap`` over parameter sets, ``lax.scan`` over steps.
  MJX ignores MJCF actuator delay, hence the buffer. Limits: the jerk mass is built into the model, so
  only the default protocol shape is supported (cut at t = 0, attached mode); the applied torque is
  held over a step (zero-order hold), so the scheme is first order whatever MuJoCo integrator is
  chosen — compare with the core at a small step.
* :func:`numba_summary` / :func:`numba_hand` — a hand-written compiled loop (numba, ``prange`` over the
  batch), each set a scalar loop with its own ring buffer and the core's Heun scheme and
  interpolation, float32 or float64 (the dtype of the inputs).
* :func:`python_hand` — the same scalar loop in plain Python (``math``): what a plain Python user
  would write, the slow reference.
* :func:`scipy_hand` — a plain SciPy loop: ``scipy.integrate.RK45`` (adaptive, rtol 1e-8) one set
  at a time, the delay by the method of steps (the step is capped below the latency, so u(t − δ)
  is always read from accepted history, interpolated linearly between accepted points at most 1 ms
  apart). Independent of the core's fixed-step scheme: a check of its accuracy as well as a speed
  reference.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from jaxelbow.models.elbow.anthropometry import AVERAGE_SUBJECT, Subject
from jaxelbow.models.elbow.dynamics import build_plant
from jaxelbow.models.elbow.params import ElbowParams
from jaxelbow.models.elbow.protocol import Protocol

__all__ = ["mjx_model_xml", "mjx_hand", "numba_hand", "numba_summary", "python_hand", "scipy_hand", "plant_constants"]


def plant_constants(subject: Subject, protocol: Protocol) -> dict[str, float]:
    """The plant as Python floats (the scalar baselines do not take JAX arrays)."""
    return {k: float(v) for k, v in build_plant(subject, protocol)._asdict().items()}


def _flat_params(p: ElbowParams, dtype) -> np.ndarray:
    """(9, B) array of the parameter leaves, broadcast to one batch shape."""
    leaves = [np.asarray(x, dtype=np.float64) for x in p]
    shape = np.broadcast_shapes(*(x.shape for x in leaves))
    return np.stack([np.broadcast_to(x, shape).reshape(-1) for x in leaves]).astype(dtype)


# ---------------------------------------------------------------------------------------------
# The scalar loop (shared by numba and plain Python): the core's scheme, one set at a time.
# ---------------------------------------------------------------------------------------------


def _heun_one(q, c, buf_t, buf_o, y_out, n_out, S, L, store):
    """One parameter set. ``q``: the 9 parameters; ``c``: constants (see :func:`_constants`).

    Heun (explicit trapezoid) on (θ, ω, ∫e_δ, a) with the delayed (θ, ω) read from a ring buffer at
    lag δ/Δt by linear interpolation; lag < 1 step reads between x_n and the predictor, exactly as
    ``jaxelbow.simulate``. Writes y at the output samples into ``y_out`` when ``store``; returns
    (peak y, index of the peak, final y).
    """
    k, c_ext, c_flex, kp, ki, kd, latency, act_tau, tau_max = q[0], q[1], q[2], q[3], q[4], q[5], q[6], q[7], q[8]
    dt, half_dt, g, blend, cut, zero, one = c[0], c[1], c[2], c[3], c[4], c[5], c[6]
    inertia, jerk_inertia, moment0, jerk_moment, hold, grip = c[7], c[8], c[9], c[10], c[11], c[12]
    lag = latency / dt
    i0 = int(math.floor(lag))
    if i0 > L - 2:
        i0 = L - 2
    if i0 < 0:
        i0 = 0
    frac = lag - i0
    has_act = act_tau > zero
    inv_tau = one / act_tau if has_act else zero
    for r in range(L):
        buf_t[r] = zero
        buf_o[r] = zero
    theta = zero
    omega = zero
    integral = zero
    act = hold
    peak = zero
    peak_i = 0
    y = zero
    for j in range(n_out):
        for s in range(S):
            n = j * S + s
            t0 = n * dt
            pos = n % L
            buf_t[pos] = theta
            buf_o[pos] = omega
            if s == 0:
                y = grip * math.sin(theta)
                if store:
                    y_out[j] = y
                if y < peak:
                    peak = y
                    peak_i = j
            r1 = (pos - i0) % L
            r2 = (pos - i0 - 1) % L
            # stage 1 at t_n
            on = one if t0 >= cut - half_dt else zero
            h_t = (one - frac) * buf_t[r1] + frac * buf_t[r2]
            h_o = (one - frac) * buf_o[r1] + frac * buf_o[r2]
            e_d = -h_t
            cmd = hold + kp * e_d + ki * integral + kd * (-h_o)
            a = act if has_act else cmd
            tau_a = min(max(a, -tau_max), tau_max)
            z = omega / blend  # σ(z), written so that exp never overflows
            if z >= zero:
                sg = one / (one + math.exp(-z))
            else:
                ez = math.exp(z)
                sg = ez / (one + ez)
            damp = c_ext + (c_flex - c_ext) * sg
            tau_p = -k * theta - damp * omega
            alpha1 = (-g * math.cos(theta) * (moment0 + on * jerk_moment) + tau_p + tau_a) / (inertia + on * jerk_inertia)
            d_th1, d_om1, d_in1, d_ac1 = omega, alpha1, e_d, (cmd - act) * inv_tau
            # predictor
            thp = theta + dt * d_th1
            omp = omega + dt * d_om1
            inp = integral + dt * d_in1
            acp = act + dt * d_ac1
            # stage 2 at t_{n+1}
            on = one if t0 + dt >= cut - half_dt else zero
            if i0 == 0:
                nt, no = thp, omp
            else:
                r0 = (pos - i0 + 1) % L
                nt, no = buf_t[r0], buf_o[r0]
            h_t = (one - frac) * nt + frac * buf_t[r1]
            h_o = (one - frac) * no + frac * buf_o[r1]
            e_d2 = -h_t
            cmd2 = hold + kp * e_d2 + ki * inp + kd * (-h_o)
            a2 = acp if has_act else cmd2
            tau_a2 = min(max(a2, -tau_max), tau_max)
            z = omp / blend  # σ(z), written so that exp never overflows
            if z >= zero:
                sg = one / (one + math.exp(-z))
            else:
                ez = math.exp(z)
                sg = ez / (one + ez)
            damp2 = c_ext + (c_flex - c_ext) * sg
            tau_p2 = -k * thp - damp2 * omp
            alpha2 = (-g * math.cos(thp) * (moment0 + on * jerk_moment) + tau_p2 + tau_a2) / (inertia + on * jerk_inertia)
            theta = theta + half_dt * (d_th1 + omp)
            omega = omega + half_dt * (d_om1 + alpha2)
            integral = integral + half_dt * (d_in1 + e_d2)
            act = act + half_dt * (d_ac1 + (cmd2 - acp) * inv_tau)
    return peak, peak_i, y


def _constants(subject: Subject, protocol: Protocol, dtype) -> np.ndarray:
    pl = plant_constants(subject, protocol)
    blend = protocol.damping_blend
    if blend == 0:
        raise NotImplementedError("the scalar baselines use the smooth damping switch (damping_blend > 0)")
    vals = [protocol.dt, 0.5 * protocol.dt, protocol.gravity, blend, protocol.cut_time, 0.0, 1.0]
    vals += [pl["inertia"], pl["jerk_inertia"], pl["gravity_moment"], pl["jerk_moment"], pl["hold_torque"], pl["grip"]]
    return np.asarray(vals, dtype=dtype)


def python_hand(params: ElbowParams, subject: Subject = AVERAGE_SUBJECT, protocol: Protocol = Protocol()) -> np.ndarray:
    """Plain Python: one set at a time, one step at a time. Returns y [m], shape (B, n_outputs)."""
    q = _flat_params(params, np.float64).T.tolist()
    c = _constants(subject, protocol, np.float64).tolist()
    L, n_out, S = protocol.buffer_length, protocol.n_outputs, protocol.substeps
    out = np.empty((len(q), n_out))
    for b, qb in enumerate(q):
        row = [0.0] * n_out
        _heun_one(qb, c, [0.0] * L, [0.0] * L, row, n_out, S, L, True)
        out[b] = row
    return out


def scipy_hand(params: ElbowParams, subject: Subject = AVERAGE_SUBJECT, protocol: Protocol = Protocol(),
               rtol: float = 1e-8) -> np.ndarray:
    """Plain SciPy (module docstring). Returns y [m] at the output times, shape (B, n_outputs)."""
    from scipy.integrate import RK45

    pl = plant_constants(subject, protocol)
    g, blend, cut = protocol.gravity, protocol.damping_blend, protocol.cut_time
    t_out = np.arange(protocol.n_outputs) * protocol.output_dt
    q = _flat_params(params, np.float64).T
    out = np.empty((len(q), t_out.size))
    for b, (k, c_ext, c_flex, kp, ki, kd, latency, act_tau, tau_max) in enumerate(q):
        ts, ths, oms = [0.0], [0.0], [0.0]  # accepted history; before t = 0 the equilibrium

        def delayed(t, theta, omega):
            if latency == 0.0:
                return theta, omega
            s = t - latency
            if s <= 0.0:
                return 0.0, 0.0
            return np.interp(s, ts, ths), np.interp(s, ts, oms)

        def rhs(t, x):
            theta, omega, integral, act = x
            on = 1.0 if t >= cut else 0.0
            d_theta, d_omega = delayed(t, theta, omega)
            cmd = pl["hold_torque"] - kp * d_theta + ki * integral - kd * d_omega
            a = act if act_tau > 0 else cmd
            tau_a = min(max(a, -tau_max), tau_max)
            damp = c_ext + (c_flex - c_ext) * (0.5 * (1.0 + math.tanh(0.5 * omega / blend)))  # σ(ω/ω_s)
            tau_p = -k * theta - damp * omega
            tau_g = -g * math.cos(theta) * (pl["gravity_moment"] + on * pl["jerk_moment"])
            alpha = (tau_g + tau_p + tau_a) / (pl["inertia"] + on * pl["jerk_inertia"])
            return [omega, alpha, -d_theta, (cmd - act) / act_tau if act_tau > 0 else 0.0]

        max_step = min(protocol.output_dt, 0.5 * latency) if latency > 0 else protocol.output_dt
        solver = RK45(rhs, 0.0, [0.0, 0.0, 0.0, pl["hold_torque"]], float(t_out[-1]), max_step=max_step,
                      rtol=rtol, atol=1e-12)
        theta_out = np.zeros(t_out.size)
        j = 1
        while solver.status == "running":
            solver.step()
            dense = solver.dense_output()
            while j < t_out.size and t_out[j] <= solver.t + 1e-12:
                theta_out[j] = dense(t_out[j])[0]
                j += 1
            ts.append(solver.t)
            ths.append(solver.y[0])
            oms.append(solver.y[1])
        if solver.status == "failed":
            raise RuntimeError(f"scipy RK45 failed for set {b}")
        out[b] = pl["grip"] * np.sin(theta_out)
    return out


_NUMBA = {}


def _numba_kernels():
    """Compile lazily (numba is a benchmark/test dependency, not needed to simulate)."""
    if not _NUMBA:
        import numba

        one = numba.njit(fastmath=True, cache=False)(_heun_one)

        @numba.njit(parallel=True, fastmath=True)
        def batch(q, c, n_out, S, L, store):
            B = q.shape[1]
            y = np.zeros((B if store else 1, n_out), dtype=q.dtype)
            peak = np.empty(B, dtype=q.dtype)
            peak_i = np.empty(B, dtype=np.int64)
            final = np.empty(B, dtype=q.dtype)
            for b in numba.prange(B):
                buf_t = np.empty(L, dtype=q.dtype)
                buf_o = np.empty(L, dtype=q.dtype)
                row = y[b] if store else y[0]
                pk, pi, fy = one(q[:, b], c, buf_t, buf_o, row, n_out, S, L, store)
                peak[b] = pk
                peak_i[b] = pi
                final[b] = fy
            return y, peak, peak_i, final

        _NUMBA["batch"] = batch
    return _NUMBA["batch"]


def _numba_run(params, subject, protocol, dtype, store):
    q = np.ascontiguousarray(_flat_params(params, dtype))
    c = _constants(subject, protocol, dtype)
    return _numba_kernels()(q, c, protocol.n_outputs, protocol.substeps, protocol.buffer_length, store)


def numba_hand(params: ElbowParams, subject: Subject = AVERAGE_SUBJECT, protocol: Protocol = Protocol(), dtype=np.float64) -> np.ndarray:
    """Compiled loop, parallel over the batch: y [m], shape (B, n_outputs)."""
    return _numba_run(params, subject, protocol, dtype, True)[0]


def numba_summary(params: ElbowParams, subject: Subject = AVERAGE_SUBJECT, protocol: Protocol = Protocol(), dtype=np.float32):
    """Compiled loop returning (peak y [m], time of peak [s], final y [m]), each shape (B,):
    the counterpart of ``jaxelbow.simulate(..., save="summary")`` (no trajectory is stored)."""
    _, peak, peak_i, final = _numba_run(params, subject, protocol, dtype, False)
    return peak, peak_i * protocol.output_dt, final


# ---------------------------------------------------------------------------------------------
# MuJoCo MJX
# ---------------------------------------------------------------------------------------------


def mjx_model_xml(subject: Subject, protocol: Protocol, integrator: str = "Euler") -> str:
    """MJCF of the loaded forearm: hinge about −y at the elbow (q > 0 = flexion, hand up), forearm
    along +x (horizontal at q = 0), gravity −z. One body carries forearm, hand, static load and jerk
    mass: its mass M and centre of mass r_c give M r_c = Σ m r (so MuJoCo's gravity torque is
    −g cos θ Σ m r) and its inertia about the axis is I_arm + m_j L_f²."""
    if protocol.cut_time != 0 or protocol.jerk_mode != "attached":
        raise NotImplementedError("the MJX baseline builds the jerk mass into the model: cut_time=0, jerk_mode='attached' only")
    pl = plant_constants(subject, protocol)
    inertia = pl["inertia"] + pl["jerk_inertia"]
    moment = pl["gravity_moment"] + pl["jerk_moment"]
    r_c = 0.5 * pl["grip"]  # any r_c with I − M r_c² > 0 works; M = moment / r_c
    mass = moment / r_c
    i_com = inertia - mass * r_c**2
    assert i_com > 0
    return f"""
<mujoco model="jaxelbow_forearm">
  <option timestep="{protocol.dt!r}" gravity="0 0 {-protocol.gravity!r}" integrator="{integrator}"/>
  <worldbody>
    <body name="forearm" pos="0 0 0">
      <joint name="elbow" type="hinge" axis="0 -1 0" pos="0 0 0"/>
      <inertial pos="{r_c!r} 0 0" mass="{mass!r}" diaginertia="{i_com!r} {i_com!r} {i_com!r}"/>
    </body>
  </worldbody>
</mujoco>"""


def mjx_hand(
    params: ElbowParams,
    subject: Subject = AVERAGE_SUBJECT,
    protocol: Protocol = Protocol(),
    integrator: str = "Euler",
    summary: bool = False,
):
    """MJX rollout of a batch (vmap over sets, scan over steps). Returns y [m], shape (B, n_outputs),
    or with ``summary`` the tuple (peak y, time of peak, final y). dtype follows ``jax_enable_x64``.
    The compiled rollout is cached per (subject, protocol, integrator, summary)."""
    import jax.numpy as jnp

    run, dtype = _mjx_compiled(Subject(*(float(x) for x in subject)), protocol, integrator, summary)
    return run(ElbowParams(*jnp.asarray(_flat_params(params, np.float64), dtype)))


@functools.lru_cache(maxsize=8)
def _mjx_compiled(subject, protocol, integrator, summary):
    import mujoco
    from mujoco import mjx

    m = mjx.put_model(mujoco.MjModel.from_xml_string(mjx_model_xml(subject, protocol, integrator)))
    pl = plant_constants(subject, protocol)
    return _mjx_run(m, pl, protocol, summary), mjx.make_data(m).qpos.dtype


def _mjx_run(m, pl, protocol, summary):
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    from jaxelbow.control import activation_rate, controller, delay_init, delay_lag, delay_push, delay_read
    from jaxelbow.models.elbow.dynamics import passive_torque
    from jaxelbow.loop import SaveAt, run_loop

    blend = protocol.damping_blend
    hold, grip = pl["hold_torque"], pl["grip"]
    dt, L, S, n_out = protocol.dt, protocol.buffer_length, protocol.substeps, protocol.n_outputs

    def one(pp):
        d0 = mjx.make_data(m)
        filt = activation_rate(pp.activation_tau)

        lag = delay_lag(pp.latency, dt, L, channels=1)

        def step(carry, n):
            # the shared delay line with one channel, read at t_n − δ (a one-stage integrator)
            d, integral, act, line = carry
            theta, omega = d.qpos[:1], d.qvel[:1]
            line, taps = delay_push(line, lag, n, (theta, omega))
            h_theta, h_omega = delay_read(taps, lag, "now")
            tau_a, d_integral, d_act = controller(-h_theta[0], -h_omega[0], integral, pp.kp, pp.ki, pp.kd, hold,
                                                  activation=act, filter_rate=filt, tau_max=pp.tau_max)
            tau = tau_a + passive_torque(theta[0], omega[0], pp, blend)
            d = d.replace(qfrc_applied=d.qfrc_applied.at[0].set(tau))
            d = mjx.step(m, d)
            return (d, integral + dt * d_integral, act + dt * d_act, line), grip * jnp.sin(theta[0])

        dtype = d0.qpos.dtype
        zero = jnp.zeros((1,), dtype)
        carry0 = (d0, jnp.zeros((), dtype), jnp.asarray(hold, dtype), delay_init((zero, zero), L))
        return run_loop(step, carry0, SaveAt(n_out, S, unroll=True))[1]  # jaxelbow's loop, MJX's step

    def run(p):
        y = jax.vmap(one)(p)
        if not summary:
            return y
        return jnp.min(y, axis=1), jnp.argmin(y, axis=1) * protocol.output_dt, y[:, -1]

    return jax.jit(run)
