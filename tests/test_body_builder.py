"""The whole-body occupant's anthropometry and MuJoCo model (jaxelbow.models.body.anthropometry, .builder)."""

import csv

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from jaxelbow.models.body.anthropometry import (
    DEFAULT_BODY_SUBJECT,
    SEGMENTS,
    BodySubject,
    de_leva_table,
    segment_properties,
    validate_body_subject,
)
from jaxelbow.models.body.builder import (
    DOF_NAMES,
    JOINTS,
    SITES,
    build_model,
    build_spec,
    posture_qpos,
    postures,
    subject_fields,
)
from jaxelbow.models.elbow.anthropometry import DE_LEVA, arm_segments, subject_from_body_mass
from jaxelbow.errors import InputError
from jaxelbow.resources import data_dir

SMALL_F = BodySubject(1.60, 55.0, 1.0)
TALL_M = BodySubject(1.90, 95.0, 0.0)
SUBJECTS = (DEFAULT_BODY_SUBJECT, SMALL_F, TALL_M)


@pytest.fixture(scope="module")
def model():
    return build_model()


@pytest.mark.parametrize("subject", SUBJECTS)
def test_masses_sum_to_body_mass(subject):
    p = segment_properties(subject)
    assert p.mass.shape == (15,) and p.inertia.shape == (15, 3) and p.com_pos.shape == (15, 3)
    assert float(p.mass.sum()) == pytest.approx(subject.body_mass_kg, rel=5e-3)
    assert np.all(np.asarray(p.mass) > 0) and np.all(np.asarray(p.inertia) > 0)
    I = np.asarray(p.inertia)  # a physical inertia: each moment at most the sum of the other two
    assert np.all(I.sum(axis=1)[:, None] - I >= I - 1e-12)


def test_batched_and_jitted():
    batch = BodySubject(jnp.array([1.60, 1.90]), jnp.array([55.0, 95.0]), jnp.array([1.0, 0.0]))
    p = jax.jit(segment_properties)(batch)
    assert p.mass.shape == (2, 15) and p.inertia.shape == (2, 15, 3)
    for k, s in enumerate((SMALL_F, TALL_M)):
        np.testing.assert_allclose(p.mass[k], segment_properties(s).mass, rtol=1e-12)


@pytest.mark.parametrize("height_m, body_mass_kg", [(1.72, 76.9), (1.90, 95.0)])
def test_forearm_hand_is_the_elbow_model(height_m, body_mass_kg):
    arm = arm_segments(subject_from_body_mass(height_m, body_mass_kg))
    p = segment_properties(BodySubject(height_m, body_mass_kg, 0.0))
    for side in ("r", "l"):
        i = SEGMENTS.index(f"forearm_hand_{side}")
        m, c, I_y = float(p.mass[i]), float(p.com[i]), float(p.inertia[i, 1])
        assert m == pytest.approx(float(arm.forearm_mass + arm.hand_mass), abs=1e-12)
        assert m * c == pytest.approx(float(arm.gravity_moment), abs=1e-12)
        assert abs(I_y + m * c**2 - float(arm.inertia)) < 1e-9  # about the elbow flexion axis
    # and in the compiled model: the elbow DOF's diagonal of the mass matrix, at any configuration
    mdl = build_model(BodySubject(height_m, body_mass_kg, 0.0))
    d = mujoco.MjData(mdl)
    d.qpos[:] = posture_qpos(mdl, "driver")
    mujoco.mj_forward(mdl, d)
    M = np.zeros((mdl.nv, mdl.nv))
    mujoco.mj_fullM(mdl, d, M)
    dof = mdl.jnt_dofadr[mujoco.mj_name2id(mdl, mujoco.mjtObj.mjOBJ_JOINT, "elbow_r_flex")]
    assert abs(M[dof, dof] - float(arm.inertia)) < 1e-9


def test_csv_agrees_with_the_elbow_ratios():
    t = de_leva_table()["male"]
    assert t["forearm"].mass == pytest.approx(DE_LEVA["forearm_mass_per_body_mass"])
    assert t["hand_dac3"].mass == pytest.approx(DE_LEVA["hand_mass_per_body_mass"])
    assert t["forearm"].com == pytest.approx(DE_LEVA["forearm_com_per_length"])
    assert t["hand_dac3"].com == pytest.approx(DE_LEVA["hand_com_per_length"])
    assert t["forearm"].rg[1] == pytest.approx(DE_LEVA["forearm_gyration_per_length"])
    assert t["hand_dac3"].rg[1] == pytest.approx(DE_LEVA["hand_gyration_per_length"])
    for name in ("segments_de_leva.csv", "posture.csv"):
        with open(data_dir() / "body" / name, newline="") as fh:
            rows = list(csv.DictReader(r for r in fh if not r.startswith("#")))
        assert rows and all(r["source"].strip() for r in rows)


def test_model_topology(model):
    assert model.nbody == 16 and model.nq == 7 + 30 and model.nv == 36
    assert model.njnt == 1 + 30 and model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    assert names == ["root", *DOF_NAMES]
    assert len(JOINTS) == 14 and sum(len(a) for _, _, a in JOINTS) == 30
    assert all(model.jnt_type[1:] == mujoco.mjtJoint.mjJNT_HINGE)
    bodies = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(model.nbody)]
    assert bodies[1:] == list(SEGMENTS)
    assert model.body_parentid[bodies.index("pelvis")] == 0 and model.jnt_bodyid[0] == bodies.index("pelvis")
    assert sorted(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, i) for i in range(model.nsite)) == sorted(SITES)
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)
    assert np.all(model.jnt_stiffness == 0) and np.all(model.dof_damping == 0)
    assert model.opt.timestep == pytest.approx(1e-3) and model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    np.testing.assert_allclose(model.opt.gravity, [0, 0, -9.81])
    np.testing.assert_allclose(model.body_mass[1:], segment_properties(DEFAULT_BODY_SUBJECT).mass, rtol=1e-12)
    spec_bodies = [b for b in build_spec().bodies if b.name != "world"]  # the spec states each segment's inertia
    assert [b.name for b in spec_bodies] == list(SEGMENTS) and all(b.explicitinertial for b in spec_bodies)
    np.testing.assert_allclose([b.mass for b in spec_bodies], segment_properties(DEFAULT_BODY_SUBJECT).mass, rtol=1e-6)


def _csv_angles(name):
    with open(data_dir() / "body" / "posture.csv", newline="") as fh:
        return {r["dof"]: float(r["angle_deg"]) for r in csv.DictReader(x for x in fh if not x.startswith("#"))
                if r["posture"] == name}


@pytest.mark.parametrize("name", ["driver", "passenger"])
def test_posture(model, name):
    assert name in postures()
    q = posture_qpos(model, name)
    ang = _csv_angles(name)
    for dof, deg in ang.items():
        if dof != "root_pitch":
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, dof)
            assert q[model.jnt_qposadr[j]] == pytest.approx(np.radians(deg))
    for side in ("r", "l"):
        assert 60 <= ang[f"hip_{side}_flex"] <= 110  # seated: hip flexion near 90 degrees
        assert ang[f"knee_{side}_flex"] > 20  # knee flexed
    pitch = np.radians(ang["root_pitch"])
    np.testing.assert_allclose(q[:7], [0, 0, 0, np.cos(pitch / 2), 0, np.sin(pitch / 2), 0], atol=1e-15)
    m = build_model(posture=name)
    np.testing.assert_allclose(m.key_qpos[0], posture_qpos(m, name), atol=1e-15)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_kinematics(m, d)
    h = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "h_point")]
    knee = d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "shank_r")]
    head = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "head_cg")]
    assert np.allclose(h, 0) and knee[0] > 0.3 and head[2] > 0.5  # knees ahead, head above the H-point


def test_unknown_posture(model):
    with pytest.raises(InputError, match="sleeping"):
        posture_qpos(model, "sleeping")


@pytest.mark.parametrize("bad, value", [(BodySubject(1.2, 70.0, 0.0), "1.2"), (BodySubject(1.75, 200.0, 0.0), "200.0"),
                                        (BodySubject(1.75, 70.0, 0.5), "0.5"),
                                        (BodySubject(np.array([1.7, 2.3]), 70.0, 0.0), "2.3"),
                                        (BodySubject(float("nan"), 70.0, 0.0), "nan")])
def test_bad_subject(bad, value):
    with pytest.raises(InputError, match=value):
        validate_body_subject(bad)
    if np.ndim(bad.height_m) == 0:
        with pytest.raises(InputError, match=value):
            build_model(bad)


def test_subject_fields_equal_rebuilt_models():
    from mujoco import mjx

    with jax.enable_x64(True):
        base = build_model(DEFAULT_BODY_SUBJECT)
        mx = mjx.put_model(base)
        subjects = (SMALL_F, TALL_M)
        rebuilt = [build_model(s) for s in subjects]
        batch = BodySubject(*(jnp.array([float(getattr(s, f)) for s in subjects]) for f in BodySubject._fields))
        fields = subject_fields(base, batch)
        for k, m in enumerate(rebuilt):
            for name, value in fields.items():
                np.testing.assert_allclose(np.asarray(value[k]), getattr(m, name), rtol=0, atol=1e-9, err_msg=name)
        qpos = jnp.asarray(posture_qpos(base, "driver"))

        @jax.jit
        @jax.vmap
        def forward(f):
            m = mx.replace(**f)
            d = mjx.forward(m, mjx.make_data(m).replace(qpos=qpos))
            return mjx.full_m(m, d), d.xipos, d.site_xpos

        qM, xipos, site_xpos = forward(fields)
        for k, m in enumerate(rebuilt):  # against C MuJoCo on the rebuilt model
            dc = mujoco.MjData(m)
            dc.qpos[:] = np.asarray(qpos)
            mujoco.mj_forward(m, dc)
            M = np.zeros((m.nv, m.nv))
            mujoco.mj_fullM(m, dc, M)
            np.testing.assert_allclose(np.asarray(qM[k]), M, rtol=0, atol=1e-9)
            np.testing.assert_allclose(np.asarray(xipos[k]), dc.xipos, rtol=0, atol=1e-9)
            np.testing.assert_allclose(np.asarray(site_xpos[k]), dc.site_xpos, rtol=0, atol=1e-9)
