"""The simulator against docs/model.md §6–§7: reference values, convergence, an analytic case, batching,
gradients, latency semantics and input validation."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxelbow as je
from jaxelbow import Execution

from jaxelbow.models.elbow.dynamics import build_plant
from jaxelbow.models.elbow.presets import BOUNDS, CONDITIONS

# docs/model.md §6: independent RK4 solution at 10 µs, average subject.
REFERENCE = {
    "open_eye_tensed": (-54.85, 315.0, -40.27),
    "closed_eye_tensed": (-95.34, 391.0, -38.65),
    "open_eye_relaxed": (-142.96, 487.0, -22.32),
    "closed_eye_relaxed": (-202.79, 557.0, -24.44),
}
from jaxelbow.models.elbow.model import FIT_PARAMS as FIT_NAMES  # noqa: E402


def presets_batch(dtype=jnp.float64):
    """The four presets as one batch (one compile for all four)."""
    return je.ElbowParams(*(jnp.asarray([getattr(je.PRESETS[c], f) for c in CONDITIONS], dtype) for f in je.PARAM_NAMES))


@pytest.mark.parametrize("dtype", [jnp.float64, jnp.float32])
def test_reference_values(dtype):
    s = je.simulate(presets_batch(dtype), save="summary")
    for i, c in enumerate(CONDITIONS):
        peak_mm, t_ms, final_mm = REFERENCE[c]
        assert abs(float(s.peak_y[i]) * 1e3 - peak_mm) <= 0.25, c
        assert abs(float(s.peak_time[i]) * 1e3 - t_ms) <= 2.0, c
        # not a requirement of §6, but the end value should agree as well (to 0.25 mm)
        assert abs(float(s.final_y[i]) * 1e3 - final_mm) <= 0.25, c


def random_box(n, seed):
    rng = np.random.default_rng(seed)
    return je.ElbowParams(**{k: jnp.asarray(rng.uniform(*BOUNDS[k], n)) for k in FIT_NAMES})


def test_step_halving_convergence():
    """Default step within 0.25 mm of the converged solution over the fitting box; second order."""
    p = random_box(48, seed=1)
    base = je.Protocol()
    ys = [np.asarray(je.simulate(p, protocol=base.replace(dt=base.dt / m), save="hand")) for m in (1, 2, 4, 16)]
    converged = ys[-1]
    physiological = np.abs(converged).max(axis=1) < 0.25  # hand stays within 250 mm (not spinning round)
    assert physiological.sum() >= 30
    err = [np.abs(y - converged).max(axis=1)[physiological] for y in ys[:3]]
    assert err[0].max() <= 0.25e-3, err[0].max()
    # halving the step divides the error by ~4 (Heun is second order)
    ratio = err[0].max() / err[1].max()
    assert 3.0 < ratio < 5.0, ratio


def test_small_angle_linear_case_matches_closed_form():
    """No latency, K_i = 0, a tiny jerk load: I θ'' + c θ' + (k + K_p) θ = −m_j g L_f."""
    m_j = 1e-4  # θ ~ 1e-5 rad: cos θ − 1 (the static load's gravity nonlinearity) is 1e-6 relative
    pr = je.Protocol(jerk_mass=m_j, dt=1e-4)
    k, c, kp = 0.5, 1.5, 40.0
    p = je.ElbowParams(k=k, c_ext=c, c_flex=c, kp=kp, ki=0.0, kd=0.0, latency=0.0)
    traj = je.simulate(p, protocol=pr)
    plant = build_plant(je.AVERAGE_SUBJECT, pr)
    I = float(plant.inertia + plant.jerk_inertia)
    K = k + kp
    theta_inf = -float(plant.jerk_moment) * pr.gravity / K
    wn, zeta = math.sqrt(K / I), c / (2 * math.sqrt(K * I))
    wd = wn * math.sqrt(1 - zeta**2)
    t = np.asarray(traj.time)
    exact = theta_inf * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t)))
    assert np.abs(np.asarray(traj.angle) - exact).max() <= 1e-4 * abs(theta_inf)


def test_force_step_mode_adds_no_inertia():
    """Force-step mode: the same weight but a lighter system, so it moves faster to the same first swing."""
    p = je.preset("open_eye_relaxed")
    a = je.simulate(p, protocol=je.Protocol(jerk_mode="attached"), save="summary")
    f = je.simulate(p, protocol=je.Protocol(jerk_mode="force_step"), save="summary")
    assert float(f.peak_time) < float(a.peak_time)


def test_batch_equals_one_at_a_time_and_chunking():
    p = random_box(7, seed=2)
    batched = np.asarray(je.simulate(p, save="hand"))
    chunked = np.asarray(je.simulate(p, execution=Execution(chunk_size=3), save="hand"))
    np.testing.assert_array_equal(batched, chunked)
    for i in range(7):
        single = np.asarray(je.simulate(jax.tree.map(lambda x: x[i] if jnp.ndim(x) else x, p), save="hand"))
        np.testing.assert_allclose(single, batched[i], rtol=0, atol=1e-14)


def test_batched_subjects_broadcast():
    subjects = je.load_subjects()
    s = je.Subject(*(jnp.asarray([getattr(v, f) for v in subjects.values()]) for f in je.Subject._fields))
    y = je.simulate(je.preset("open_eye_tensed"), subject=s, save="hand")
    assert y.shape == (5, je.Protocol().n_outputs)
    for i, subj in enumerate(subjects.values()):
        np.testing.assert_allclose(je.simulate("open_eye_tensed", subject=subj, save="hand"), y[i], atol=1e-14)


def test_jit_and_vmap_compatible():
    kps = jnp.array([30.0, 60.0, 90.0])
    f = lambda kp: je.simulate(je.preset("closed_eye_tensed")._replace(kp=kp), save="summary").peak_y
    via_vmap = jax.jit(jax.vmap(f))(kps)
    direct = je.simulate(je.preset("closed_eye_tensed")._replace(kp=kps), save="summary").peak_y
    np.testing.assert_allclose(via_vmap, direct, rtol=1e-12)


GRAD_POINT = je.ElbowParams(k=0.8, c_ext=0.9, c_flex=1.4, kp=45.0, ki=10.0, kd=0.2, latency=0.0304, activation_tau=0.015)


GRAD_CASES = [(n, "peak_y") for n in FIT_NAMES + ("activation_tau",) if n != "c_flex"] + [
    ("c_flex", "final_y"),
    ("latency", "final_y"),
    ("kp", "final_y"),
]


@pytest.mark.parametrize("name, feature", GRAD_CASES)
def test_gradient_matches_central_differences(name, feature):
    """d(feature)/d(parameter) by reverse mode equals central differences to 1e-3 relative.

    The peak comes before the first flexion, so flexion damping cannot move it: c_flex is checked
    on the final displacement instead (and its peak gradient is ~0, see the next test)."""

    def peak(v):
        return getattr(je.simulate(GRAD_POINT._replace(**{name: v}), save="summary"), feature)

    v0 = getattr(GRAD_POINT, name)
    g = float(jax.grad(peak)(jnp.asarray(v0)))
    h = 1e-6 if name in ("latency", "activation_tau") else 1e-5 * max(1.0, abs(v0))
    fd = (float(peak(v0 + h)) - float(peak(v0 - h))) / (2 * h)
    assert g != 0.0
    assert abs(g - fd) <= 1e-3 * abs(fd), (name, g, fd)


def test_flexion_damping_does_not_move_the_peak():
    g = jax.grad(lambda v: je.simulate(GRAD_POINT._replace(c_flex=v), save="summary").peak_y)(1.4)
    assert abs(float(g)) < 1e-9


def test_latency_zero_means_no_delay():
    base = je.preset("open_eye_relaxed")
    y0 = np.asarray(je.simulate(base, save="hand"))
    y_tiny = np.asarray(je.simulate(base._replace(latency=1e-9), save="hand"))
    y_step = np.asarray(je.simulate(base._replace(latency=je.Protocol().dt), save="hand"))
    assert np.abs(y0 - y_tiny).max() < 1e-9  # continuous at 0
    assert np.abs(y0 - y_step).max() > 1e-4  # one step of delay is a different response


def test_latency_interpolates_linearly_between_whole_steps():
    dt = je.Protocol().dt
    base = je.preset("closed_eye_tensed")
    ya, yb, ym = (np.asarray(je.simulate(base._replace(latency=v), save="hand")) for v in (30 * dt, 31 * dt, 30.5 * dt))
    assert np.abs(ym - 0.5 * (ya + yb)).max() < 0.2e-3  # close to the midpoint of its neighbours
    assert np.abs(ym - ya).max() > 1e-5  # and really in between, not rounded


def test_trajectory_fields_and_equilibrium_before_cut():
    pr = je.Protocol(cut_time=0.1)
    tr = je.simulate("open_eye_tensed", protocol=pr)
    pre = np.asarray(tr.time) < 0.1
    assert np.abs(np.asarray(tr.hand_y)[pre]).max() == 0.0  # holding torque balances gravity exactly
    plant = build_plant(je.AVERAGE_SUBJECT, pr)
    np.testing.assert_allclose(np.asarray(tr.active_torque)[pre], float(plant.hold_torque))
    assert float(np.asarray(tr.hand_y).min()) < -0.04


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(kp=-1.0), "kp=-1.0"),
        (dict(ki=float("nan")), "ki=nan"),
        (dict(latency=0.5), "latency=0.5"),
        (dict(latency=-0.01), "latency=-0.01"),
        (dict(activation_tau=1e-5), "activation_tau=1e-05"),
        (dict(tau_max=0.0), "tau_max=0.0"),
    ],
)
def test_bad_parameters_raise_naming_the_value(change, message):
    with pytest.raises(je.InputError, match=message):
        je.simulate(je.preset("open_eye_tensed")._replace(**change))


def test_bad_batch_element_is_located():
    p = je.preset("open_eye_tensed")._replace(kp=jnp.array([1.0, -2.0, 3.0]))
    with pytest.raises(je.InputError, match=r"kp=-2.0 \(batch index \(1,\)\)"):
        je.simulate(p, save="summary")


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(dt=3e-4), "does not divide output_dt"),
        (dict(output_dt=3e-3), "does not divide duration"),
        (dict(static_mass=-5.0), "static_mass=-5.0"),
        (dict(duration=float("inf")), "duration=inf"),
        (dict(jerk_mode="yank"), "jerk_mode='yank'"),
        (dict(max_latency=2.0), "max_latency=2.0"),
    ],
)
def test_bad_protocol_raises(kwargs, message):
    with pytest.raises(je.InputError, match=message):
        je.Protocol(**kwargs)


def test_bad_subject_and_names():
    with pytest.raises(je.InputError, match="forearm_hand_kg=-1.0"):
        je.simulate("open_eye_tensed", subject=je.Subject(1.72, -1.0))
    with pytest.raises(je.InputError, match="unknown parameter 'gain'"):
        je.replace_params(je.preset("open_eye_tensed"), gain=3.0)
    with pytest.raises(je.InputError, match="unknown condition 'eyes_shut'"):
        je.preset("eyes_shut")


def test_worker_threads_keep_the_callers_x64_setting():
    """jax.enable_x64 is per thread: a concrete batch spread over threads must not drop to float32."""
    prev = bool(jax.config.jax_enable_x64)
    jax.config.update("jax_enable_x64", False)
    try:
        p = je.preset("closed_eye_tensed")._replace(kp=np.linspace(20.0, 120.0, 1000))
        with jax.enable_x64(True):
            threads = je.simulate(p, save="summary")
            one = je.simulate(p, save="summary", execution=Execution(workers=1))
        assert threads.peak_y.dtype == jnp.float64
        np.testing.assert_array_equal(np.asarray(threads.peak_y), np.asarray(one.peak_y))
    finally:
        jax.config.update("jax_enable_x64", prev)
