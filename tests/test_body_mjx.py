"""MJX against C MuJoCo on the exported occupant model, and gradients through MJX against finite differences.

Engine check (jaxelbow.body.crosscheck): the same model, Δt, integrator and load functions, 1 s of
1.1 g braking from the seated posture, float64: controllers off (host-evaluated passive torques)
≤ 1e-6 m; controllers on (C replays MJX's joint torques) ≤ 1e-5 m at every site and step.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxelbow.body.controller import body_preset


@pytest.mark.parametrize("controllers, tol", [(False, 1e-6), (True, 1e-5)])
def test_mjx_matches_c_mujoco_in_float64(controllers, tol):
    from jaxelbow.body.crosscheck import compare

    with jax.enable_x64(True):
        r = compare(controllers=controllers, duration=1.0)
    assert r["steps"] == 1000
    assert r["max_site_error_m"] <= tol, r


def test_head_peak_gradient_matches_finite_differences():
    """d(head peak forward excursion)/d(kp_neck, damping_scale, latency_neck) by forward-mode AD through
    the whole closed loop (settling, delay line, belt, mjx.step) vs central differences, float64,
    in one compiled batch (three tangents at the centre, six shifted points)."""
    from jaxelbow.body.anthropometry import DEFAULT_BODY_SUBJECT
    from jaxelbow.body.passive import load_passive
    from jaxelbow.body.rollout import BodyProtocol, _compiled, plant_for
    from jaxelbow.body.scenario import load_scenario

    sc = dataclasses.replace(load_scenario("braking"), settle_s=0.3, duration_s=0.4)  # the head peaks near 300 ms
    with jax.enable_x64(True):
        protocol = BodyProtocol(scenario=sc)
        plant = plant_for(None, "driver")
        passive = load_passive(order=plant.dofs)
        subject = type(DEFAULT_BODY_SUBJECT)(*(jnp.asarray(float(v)) for v in DEFAULT_BODY_SUBJECT))
        run = _compiled(plant, protocol, False)
        # a latency between grid points: the delay line interpolates linearly, so on a multiple of Δt
        # (the preset's 30 ms) the derivative has a kink, and central differences average its two sides
        base = body_preset("relaxed_unaware")._replace(latency_neck=0.0305)
        names = ("kp_neck", "damping_scale", "latency_neck")
        x0 = np.array([float(getattr(base, n)) for n in names])
        h = np.array([1e-3 * x0[0], 1e-3 * x0[1], 1e-5])

        def head_peak(x):
            p = base._replace(**{n: x[i] for i, n in enumerate(names)})
            p = type(p)(*(jnp.asarray(v, jnp.float64) for v in p))
            return jnp.max(run(p, subject, passive, plant.mjx_model)[0][:, 0, 0])

        def primal_and_tangent(x, t):
            return jax.jvp(head_peak, (x,), (t,))

        eye = np.eye(3)
        xs = np.concatenate([np.tile(x0, (3, 1)), x0 + np.diag(h), x0 - np.diag(h)])
        ts = np.concatenate([eye, np.zeros((6, 3))])
        f, df = jax.jit(jax.vmap(primal_and_tangent))(jnp.asarray(xs), jnp.asarray(ts))
        f, df = np.asarray(f), np.asarray(df)
    ad = df[:3]
    fd = (f[3:6] - f[6:9]) / (2 * h)
    assert np.all(np.isfinite(ad)) and np.all(ad != 0), ad
    assert np.allclose(ad, fd, rtol=2e-3, atol=1e-9), (ad, fd)
