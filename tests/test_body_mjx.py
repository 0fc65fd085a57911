"""The occupant's JAX physics step against mjx.step and C MuJoCo, and gradients through the closed
loop against finite differences.

Step check: jaxelbow.body.physics's tree engine (the rollout's default) against C MuJoCo's
``mj_step`` at a random state, velocity, joint and body loads and damping, float64, one step; and
its ``forward`` (mass matrix, bias forces, axes) against ``mj_forward`` / ``mj_fullM``. (Against
``mjx.step``: benchmarks/body_checks.py runs both engines against C MuJoCo.)
Engine check (jaxelbow.body.crosscheck): the same model, Δt, integrator and load functions, 1 s of
1.1 g braking from the seated posture, float64: controllers off (host-evaluated passive torques)
≤ 1e-6 m; controllers on (C replays the JAX run's joint torques) ≤ 1e-5 m at every site and step.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxelbow.body.controller import body_preset


def test_tree_step_matches_mujoco_step_in_float64():
    """One step of the tree engine and its forward() against C MuJoCo's mj_step / mj_forward at a
    random state (the engine cross-check below runs 1 s of braking, body_checks both engines)."""
    import mujoco

    from jaxelbow._mjx import mjx
    from jaxelbow.body import physics
    from jaxelbow.body.rollout import plant_for

    plant = plant_for(None, "driver")
    model = plant.model.__copy__()
    rng = np.random.default_rng(1)
    q = np.array(plant.qpos0, dtype=float)
    q[7:] += rng.normal(0.0, 0.2, model.nv - 6)
    q[:3] += rng.normal(0.0, 0.1, 3)
    quat = rng.normal(size=4)
    q[3:7] = 1.3 * quat / np.linalg.norm(quat)  # not normalised: both normalise it
    v, qf = rng.normal(0.0, 1.0, model.nv), rng.normal(0.0, 5.0, model.nv)
    xfrc = rng.normal(0.0, 20.0, (model.nbody, 6))
    xfrc[0] = 0.0
    damping = np.abs(rng.normal(0.5, 0.2, model.nv))
    model.dof_damping[:] = damping
    d = mujoco.MjData(model)
    d.qpos[:], d.qvel[:], d.qfrc_applied[:], d.xfrc_applied[:] = q, v, qf, xfrc
    mujoco.mj_step(model, d)  # its kinematics are those of the state it started from
    d0 = mujoco.MjData(model)
    d0.qpos[:], d0.qvel[:] = q, v
    mujoco.mj_forward(model, d0)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, d0, M)
    with jax.enable_x64(True):
        m = physics.device_model(model)  # the rollout's TreeModel
        a = [jnp.asarray(x) for x in (q, v, qf, xfrc, damping)]
        tree, fw = jax.jit(lambda *a: (physics.step(m, *a), physics.forward(m, a[0], a[1])))(*a)
        # the TreeModel holds the mjx.Model's values; an mjx.Model passed as an argument (every array
        # traced: no constants folded) gives the same step
        mm = mjx().put_model(model)
        assert all(np.array_equal(np.asarray(getattr(m, k)), np.asarray(getattr(mm, k)))
                   for k in physics._ARRAYS + physics._STRUCTURE + physics._COUNTS + physics._CONSTANTS)
        assert float(m.opt.timestep) == float(mm.opt.timestep) and int(m.opt.disableflags) == int(mm.opt.disableflags)
        traced = jax.jit(physics.step)(mm, *a)
        assert max(float(np.max(np.abs(np.asarray(x) - np.asarray(y)))) for x, y in
                   zip(jax.tree.leaves(traced), jax.tree.leaves(tree))) <= 1e-12
    ref = {"qpos": d.qpos, "qvel": d.qvel, "site_xpos": d.site_xpos, "xpos": d.xpos,
           "xmat": d.xmat.reshape(-1, 3, 3), "xipos": d.xipos, "cvel": d.cvel, "subtree_com": d.subtree_com}
    mine = {"qpos": tree[0], "qvel": tree[1], **tree[2]._asdict()}
    err = {k: float(np.max(np.abs(np.asarray(mine[k]) - ref[k]))) for k in ref}
    err_fw = {k: float(np.max(np.abs(np.asarray(x) - y))) for k, x, y in
              [("M", fw.mass_matrix, M), ("bias", fw.bias, d0.qfrc_bias), ("axes", fw.axes[6:], d0.xaxis[1:]),
               ("site_xpos", fw.kin.site_xpos, d0.site_xpos), ("cvel", fw.kin.cvel, d0.cvel)]}
    assert np.max(np.abs(d.qvel - v)) > 1e-3  # the step changed the velocities
    assert err["qvel"] <= 1e-10 and all(e <= 1e-12 for k, e in err.items() if k != "qvel"), err
    assert all(e <= 1e-11 for e in err_fw.values()), err_fw
    with pytest.raises(ValueError, match="engine='warp'"):
        physics.step(m, *a, engine="warp")
    model.opt.integrator = 0  # Euler: not what the tree engine computes
    with pytest.raises(ValueError, match="integrator"):
        physics.device_model(model)
    with pytest.raises(ValueError, match="integrator"):
        physics.step(mjx().put_model(model), *a)


@pytest.mark.parametrize("controllers, tol", [(False, 1e-6), (True, 1e-5)])
def test_tree_step_matches_c_mujoco_in_float64(controllers, tol):
    from jaxelbow.body.crosscheck import compare

    with jax.enable_x64(True):
        r = compare(controllers=controllers, duration=1.0)
    assert r["steps"] == 1000
    assert r["max_site_error_m"] <= tol, r


def test_head_peak_gradient_matches_finite_differences():
    """d(head peak forward excursion)/d(kp_neck, damping_scale, latency_neck) by forward-mode AD through
    the whole closed loop (settling, delay line, belt, the physics step) vs central differences, float64,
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
            return jnp.max(run(p, subject, passive, plant.device_model())[0][:, 0, 0])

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
