"""The muscle-driven virtual-volunteer generator (issue 11 §1): plant, muscles, neural control, calibration."""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from jaxelbow.synth import muscle as sm, pid as synth
from jaxelbow.formats.dataset import PAPER_TABLE2_SD, read_responses
from jaxelbow.models.elbow import muscle as mm
from jaxelbow.models.elbow.anthropometry import load_subjects
from jaxelbow.models.elbow.model import ELBOW
from jaxelbow.models.elbow.presets import CONDITIONS, PAPER_INTRA_SUBJECT_CORA_MEAN
from jaxelbow.errors import InputError

VV = Path(__file__).resolve().parent.parent / "data" / "virtual_volunteers"
TWO = {i: s for i, s in load_subjects().items() if i <= 2}


@pytest.fixture(scope="module")
def arms():
    return mm.build_arms([1.72, 1.60], [1.714, 1.5])


def test_muscles_come_from_the_cited_data_file():
    muscles = mm.load_muscles()
    assert [m.name for m in muscles] == ["TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA"]
    assert {m.role for m in muscles if m.name.startswith("TRI")} == {"extensor"}
    assert {m.role for m in muscles if m.name.startswith("B")} == {"flexor"}
    from jaxelbow.resources import data_dir

    for name in ("arm26_elbow_muscles.csv", "arm26_elbow_paths.csv"):
        text = (data_dir() / "muscles" / name).read_text()
        assert "Holzbaur" in text and "arm26" in text


def test_moment_arms_change_with_angle_and_have_the_anatomical_sign(arms):
    import mujoco

    m, d = arms.model, mujoco.MjData(arms.model)
    lengths = []
    for q in (1.0, math.pi / 2, 2.0):
        d.qpos[arms.qpos_adr] = q
        mujoco.mj_fwdPosition(m, d)
        lengths.append(d.actuator_length[arms.act_ids[0]].copy())
    L = np.array(lengths)
    arm = -(L[2] - L[0]) / 1.0  # mean moment arm over 1-2 rad: positive = flexor
    assert np.all(arm[arms.flexor] > 0.01) and np.all(arm[~arms.flexor] < -0.01)
    biceps = -np.gradient(L[:, 3], [1.0, math.pi / 2, 2.0])
    assert 0.03 < biceps[1] < 0.06  # ~48 mm at 90 degrees (arm26 path)
    assert abs(biceps[0] - biceps[2]) > 0.002  # it changes with the angle
    # the smaller subject's geometry is scaled down
    assert np.all(arms.l_opt[1] < arms.l_opt[0])


def test_mujoco_curves_approximate_thelen_2003():
    import mujoco

    lr = np.array([0.0, 1.0])
    prm = np.array([0.0, 1.0, 1.0, 200.0, *mm._CURVES])
    # arm26: Thelen2003Muscle KshapeActive 0.5, KshapePassive 4, FmaxMuscleStrain 0.6, Flen 1.8
    for L in (0.74, 0.84):
        g = -mujoco.mju_muscleGain(L, 0.0, lr, 1.0, prm)  # range (0, 1) and lengthrange (0, 1): len is L
        assert g == pytest.approx(math.exp(-((L - 1) ** 2) / 0.5), abs=0.01)
    fp = -mujoco.mju_muscleBias(1.26, lr, 1.0, prm)
    assert fp == pytest.approx((math.exp(4 * 0.26 / 0.6) - 1) / (math.exp(4) - 1), abs=0.005)
    assert mm._CURVES[4] == 1.8 and mm._CURVES[2] == 10.0  # eccentric plateau and vmax: arm26's Flen, vmax


def _control(n, **kw):
    base = sm._condition_control(sm.MuscleSettings(), "closed_eye_relaxed")
    base.update(kw)
    return {k: np.full(n, float(base[k])) for k in sm._CONTROL_FIELDS}


def test_static_hold_before_the_cut_and_a_drop_after(arms):
    r = mm.simulate_arms(arms, _control(2), t_start=-0.3, t_end=0.4)
    pre = r["time"] < 0
    assert np.abs(r["hand_y"][:, pre]).max() < 1e-4  # drift below 0.1 mm over 0.3 s with the load held
    assert r["hand_y"][:, -1].max() < -0.02  # the 3 kg jerk load drops the hand
    hold = r["holding"]
    assert np.all((hold[:, arms.flexor] > 0.2) & (hold[:, arms.flexor] < 0.9))
    assert np.allclose(hold[:, ~arms.flexor], 0.02)  # extensors at the co-contraction level


def test_cocontraction_and_reflexes_stiffen_the_arm(arms):
    weak = mm.simulate_arms(arms, _control(2, reflex_gain=0.5, cocontraction=0.02), t_end=0.6)
    strong = mm.simulate_arms(arms, _control(2, reflex_gain=3.0, cocontraction=0.2), t_end=0.6)
    assert np.all(strong["hand_y"].min(1) > weak["hand_y"].min(1) + 0.01)


def test_flexors_that_cannot_hold_are_refused():
    weak = mm.build_arms([1.72], [1.714], strength=[0.2])
    with pytest.raises(InputError, match="cannot hold"):
        mm.simulate_arms(weak, _control(1), t_end=0.01)


def test_step_halving():
    s = sm.MuscleSettings()
    ids, per, H, M = sm._layout(s, TWO)
    rows = sm._truth(per[0][0], per[0][1], ids)
    a = sm._Batch(H, M, 0.0005).run(rows, 1.05)["hand_y"]
    b = sm._Batch(H, M, 0.00025).run(rows, 1.05)["hand_y"]
    assert np.abs(a - b).max() < 1e-3  # 0.27 mm measured: below the 1.5 mm digitisation noise


def test_generation_is_deterministic_labelled_and_varies():
    a = sm.generate(sm.MuscleSettings(seed=3), TWO)
    b = sm.generate(sm.MuscleSettings(seed=3), TWO)
    c = sm.generate(sm.MuscleSettings(seed=4), TWO)
    assert len(a.responses) == 2 * 4 * 2
    for k in a.responses:
        np.testing.assert_array_equal(a.responses[k][1], b.responses[k][1])
    assert any(not np.allclose(a.responses[k][1][:20], c.responses[k][1][:20]) for k in a.responses)
    ant = {r["condition"]: r["anticipation"] for r in a.truth}
    assert ant["closed_eye_tensed"] == 0 and ant["closed_eye_relaxed"] == 0 and ant["open_eye_tensed"] > 0
    cc = {c: np.mean([r["cocontraction"] for r in a.truth if r["condition"] == c]) for c in CONDITIONS}
    assert cc["open_eye_tensed"] > 3 * cc["open_eye_relaxed"]
    t1 = [r for r in a.truth if r["subject"] == 1 and r["condition"] == "open_eye_tensed"]
    assert t1[0]["reflex_gain"] != t1[1]["reflex_gain"]  # per-trial variation


def test_shipped_data_is_the_seed_401_muscle_generation():
    doc = json.loads((VV / synth.SETTINGS_FILE).read_text())
    assert doc["generator"] == "muscle" and doc["settings"]["generator"] == "muscle"
    settings = sm.MuscleSettings.from_json(doc["settings"])
    assert settings.seed == 401
    shipped = read_responses(VV / synth.RESPONSES_FILE)
    vv = sm.generate(settings)
    assert list(vv.responses) == list(shipped)
    for k in shipped:
        np.testing.assert_allclose(vv.responses[k][0], shipped[k][0], atol=1e-6)
        np.testing.assert_allclose(vv.responses[k][1], shipped[k][1], atol=2e-6)
    assert (VV / sm.TRUTH_FILE).read_text().startswith("# SYNTHETIC")
    assert not (VV / synth.TRUTH_FILE).exists()  # no PID truth beside muscle data


def test_shipped_calibration_checks_as_recorded():
    """settings.json's checks: its reference values are the paper's model as simulated now, the
    recorded expectations over the 64 calibration seeds and the 64 held-out seeds meet the stated
    criteria (issue 11 §1: Table 2 means within 0.03, SDs within 0.05, peaks within 20 %), and a seed's
    table is reproducible (seed 401, the shipped one, recomputed from the batched generator), and the
    shipped draw itself matches Table 2 (issue 29 §1: means and SDs within 0.05, the mean trace's peak
    within 20 % of the paper's model in depth and time)."""
    doc = json.loads((VV / synth.SETTINGS_FILE).read_text())
    ref = sm.reference_peaks()
    for seeds in ("calibration_seeds", "held_out_seeds"):  # issue 11 §1: both, out of sample too
        chk = doc["calibration_check"][seeds]
        assert chk["n_seeds"] == 64
        assert set(chk["cora"]) == set(chk["peaks"]) == set(CONDITIONS)
        for c, v in chk["peaks"].items():
            assert (v["ref_peak_m"], v["ref_time_s"]) == pytest.approx(ref[c], abs=1e-9)
            assert abs(v["peak_m"] / v["ref_peak_m"] - 1) <= 0.2 and abs(v["time_s"] / v["ref_time_s"] - 1) <= 0.2
        for c, v in chk["cora"].items():
            assert (v["paper_mean"], v["paper_sd"]) == (PAPER_INTRA_SUBJECT_CORA_MEAN[c], PAPER_TABLE2_SD[c])
            assert abs(v["mean"] - v["paper_mean"]) <= 0.03 and abs(v["sd"] - v["paper_sd"]) <= 0.05, (seeds, c)
    settings = sm.MuscleSettings.from_json(doc["settings"])
    assert sm.MuscleSettings() == settings  # the defaults are the shipped, calibrated settings
    one = sm.calibration_report(sm.generate_many(settings, n_seeds=1), reference=ref)
    own = synth.intra_subject_cora(read_responses(VV / synth.RESPONSES_FILE))
    for c in CONDITIONS:
        assert one["cora"][c]["mean"] == pytest.approx(own["by_condition"][c]["mean"].total, abs=1e-6)
        mean, sd = own["by_condition"][c]["mean"].total, own["by_condition"][c]["sd"].total
        assert abs(mean - PAPER_INTRA_SUBJECT_CORA_MEAN[c]) <= 0.05 and abs(sd - PAPER_TABLE2_SD[c]) <= 0.05, c
        peak, when = one["peaks"][c]["peak_m"], one["peaks"][c]["time_s"]
        assert abs(peak / ref[c][0] - 1) <= 0.2 and abs(when / ref[c][1] - 1) <= 0.2, c


def test_arms_in_one_batch_are_independent():
    """The calibration runs many seeds as one model: a seed's data must not depend on its neighbours."""
    s = sm.MuscleSettings(seed=21)
    two = sm.generate_many(s, TWO, n_seeds=2)
    alone = sm.generate(dataclasses.replace(s, seed=22), TWO)
    for k in alone.responses:
        np.testing.assert_allclose(two[1].responses[k][1], alone.responses[k][1], atol=1e-9)


def test_fit_report_shows_the_neural_control(tmp_path):
    from jaxelbow.fit.report import _muscle_truth_lines, read_truth

    (tmp_path / sm.TRUTH_FILE).write_text((VV / sm.TRUTH_FILE).read_text())
    truth = read_truth(tmp_path / "responses.csv")
    assert truth["kind"] == "muscle"
    ct = truth["conditions"]["closed_eye_tensed"]
    assert 0.02 < ct["latency_short"] < 0.03 and ct["anticipation"] == 0

    class R:  # a fit result's per-condition parameters
        params = {c: ELBOW.preset(c) for c in CONDITIONS}

    text = "\n".join(_muscle_truth_lines(R, truth))
    assert "no PID truth" in text and "fitted latency (closed_eye_tensed) 30 ms" in text
    assert "K_p open_eye_relaxed / open_eye_tensed: fitted 0.35" in text
    (tmp_path / synth.TRUTH_FILE).write_text("subject,condition,trial,truth_k_N_m_per_rad\n1,open_eye_tensed,1,0.1\n")
    with pytest.raises(InputError, match="truth files of both generators"):
        read_truth(tmp_path / "responses.csv")


def test_settings_round_trip_and_validation():
    s = sm.MuscleSettings(seed=5)
    assert sm.MuscleSettings.from_json(json.loads(json.dumps(s.to_json()))) == s
    with pytest.raises(InputError, match="cocontraction_tensed"):
        sm.MuscleSettings(cocontraction_tensed=1.2)
    with pytest.raises(InputError, match="unknown muscle-generator setting"):
        sm.MuscleSettings.from_json({"activation_tau_tensed": [0.01, 0.02]})
    with pytest.raises(InputError, match="trial_scale lacks"):
        sm.MuscleSettings(trial_scale={"open_eye_tensed": 1.0})
