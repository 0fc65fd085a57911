"""The synthetic virtual-volunteer dataset (issue 4, item 2): the shipped (muscle-generator) files, and
the PID generator kept for recovery tests (``jaxelbow synth --generator pid``). The muscle generator
itself: tests/test_muscle.py."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from jaxelbow.synth import muscle as synth_muscle, pid as synth
from jaxelbow.models.elbow.anthropometry import load_subjects
from jaxelbow.cli import main
from jaxelbow.formats.dataset import read_corridors, read_responses
from jaxelbow.errors import InputError
from jaxelbow.models.elbow.presets import CONDITIONS, PAPER_INTRA_SUBJECT_CORA_MEAN, PRESETS

VV = Path(__file__).resolve().parent.parent / "data" / "virtual_volunteers"


@pytest.fixture(scope="module")
def shipped_doc():
    return json.loads((VV / synth.SETTINGS_FILE).read_text())


@pytest.fixture(scope="module")
def pid():
    return synth.generate(synth.SynthSettings())


@pytest.fixture(scope="module")
def shipped():
    return read_responses(VV / synth.RESPONSES_FILE)


def test_deterministic_for_a_seed_and_different_across_seeds():
    subjects = {i: s for i, s in load_subjects().items() if i <= 2}
    a = synth.generate(synth.SynthSettings(seed=7), subjects).responses
    b = synth.generate(synth.SynthSettings(seed=7), subjects).responses
    c = synth.generate(synth.SynthSettings(seed=8), subjects).responses
    assert len(a) == 2 * 4 * 2
    for k in a:
        np.testing.assert_array_equal(a[k][0], b[k][0])
        np.testing.assert_array_equal(a[k][1], b[k][1])
    assert any(a[k][1].size != c[k][1].size or not np.allclose(a[k][1], c[k][1]) for k in a)


def test_shape_sampling_and_truth(shipped, pid):
    assert shipped.subjects() == [1, 2, 3, 4, 5] and shipped.conditions() == list(CONDITIONS)
    vv = pid
    for (s, c, tr), (t, y) in [*shipped.items(), *vv.responses.items()]:
        assert tr in (1, 2)
        np.testing.assert_allclose(np.diff(t), 1 / 30, atol=2e-6)  # video frames
        assert -1 / 30 <= t[0] < 0 and t[-1] >= 1.0  # covers the record 0-1000 ms, no extrapolation needed
    taus = np.array([r["activation_tau"] for r in vv.truth])
    assert taus.min() >= 0.010 - 1e-12 and taus.max() <= 0.040 + 1e-12 and taus.std() > 0.003
    phases = {round(r["frame_phase_s"], 9) for r in vv.truth}
    assert len(phases) == len(vv.truth)  # a random frame phase per trial
    # per-subject variation is centred on the presets: geometric mean over subjects of trial-averaged log gains
    for cond in CONDITIONS:
        kp = np.array([r["kp"] for r in vv.truth if r["condition"] == cond])
        assert math.exp(np.log(kp).mean()) == pytest.approx(PRESETS[cond].kp, rel=0.15)
    # trials of one subject differ (per-trial variation); subjects differ in stiffness (hypothesis 2)
    k_by_subject = {r["subject"]: r["k"] for r in vv.truth}
    assert len(set(np.round(list(k_by_subject.values()), 9))) == 5


def test_labelled_synthetic_everywhere(shipped_doc):
    doc = shipped_doc
    assert VV.name == "virtual_volunteers"
    for name in (synth.RESPONSES_FILE, synth_muscle.TRUTH_FILE, synth.INTRA_FILE, synth.CORRIDORS_FILE):
        assert "SYNTHETIC" in name and (VV / name).is_file()
    for name in (synth.RESPONSES_FILE, synth_muscle.TRUTH_FILE, synth.INTRA_FILE):
        assert (VV / name).read_text().startswith("# SYNTHETIC")
    assert "SYNTHETIC" in doc["label"]
    assert "SYNTHETIC" in (VV / "README.md").read_text().splitlines()[0]
    assert "SYNTHETIC" in (VV.parent / "README.md").read_text()
    assert all("SYNTHETIC" in p.name for p in VV.glob("*.png"))


def test_shipped_intra_subject_table(shipped):
    """The shipped seed is one draw of five subjects: its table is the file's (the calibration target
    is an expectation over seeds, checked in tests/test_muscle.py)."""
    table = synth.intra_subject_cora(shipped)
    for cond in CONDITIONS:
        assert table["by_condition"][cond]["n"] == 5
    # the shipped table is this one
    rows = [line.split(",") for line in (VV / synth.INTRA_FILE).read_text().splitlines() if not line.startswith("#")]
    means = {r[1]: float(r[2]) for r in rows[1:] if r[0] == "mean"}
    for cond in CONDITIONS:
        assert means[cond] == pytest.approx(table["by_condition"][cond]["mean"].total, abs=6e-5)


def test_test_mean_is_a_plausible_elbow_response():
    cors = read_corridors(VV / synth.CORRIDORS_FILE)
    peaks = [cors[c].mean.min() * 1e3 for c in CONDITIONS]
    assert peaks == sorted(peaks, reverse=True)  # the paper's order: tensed/open smallest drop
    assert -70 < peaks[0] < -40 and -240 < peaks[3] < -150


def test_pid_generator_calibrates_to_table_2(capsys):
    """The PID generator's bisection meets its target on its own seed (one batched simulation per step),
    and shows its progress (plain lines off a terminal: the evaluations done of at most 2 + max_iter)."""
    subjects = {i: s for i, s in load_subjects().items() if i <= 3}
    s = synth.calibrate(synth.SynthSettings(seed=11), subjects, tolerance=0.03, max_iter=12, progress=True)
    err = capsys.readouterr().err
    assert "calibration" in err and "/14" in err, err
    got = {c: v["mean"].total for c, v in synth.intra_subject_cora(synth.generate(s, subjects).responses)
           ["by_condition"].items()}
    for c in CONDITIONS:
        assert abs(got[c] - PAPER_INTRA_SUBJECT_CORA_MEAN[c]) <= 0.03, (c, got[c])


def test_settings_validation_and_round_trip():
    settings = synth.SynthSettings(seed=9, trial_scale={c: 1.5 for c in CONDITIONS})
    assert synth.SynthSettings.from_json(json.loads(json.dumps(settings.to_json()))) == settings
    with pytest.raises(InputError, match="unknown synth setting"):
        synth.SynthSettings.from_json({"sigma": 1})
    with pytest.raises(InputError, match="noise_sd"):
        synth.SynthSettings(noise_sd=-1.0)
    with pytest.raises(InputError, match="n_trials"):
        synth.SynthSettings(n_trials=1)


def test_command_writes_the_labelled_files(tmp_path, capsys, shipped):
    out = tmp_path / "vv"
    rc = main(["synth", "--seed", "401", "--out", str(out), "--settings", str(VV / synth.SETTINGS_FILE),
               "--no-calibrate", "--no-plots", "--calibration-seeds", "1"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "SYNTHETIC" in text and "open_eye_relaxed" in text and "calibration check (a)" in text
    assert "calibration check (b)" in text and "held-out" in text
    for name in (synth.RESPONSES_FILE, synth_muscle.TRUTH_FILE, synth.INTRA_FILE, synth.CORRIDORS_FILE,
                 synth.SETTINGS_FILE, "README.md"):
        assert (out / name).is_file()
    assert (out / synth.RESPONSES_FILE).read_text() == (VV / synth.RESPONSES_FILE).read_text()
    doc = json.loads((out / synth.SETTINGS_FILE).read_text())
    assert doc["generator"] == "muscle" and doc["calibration_check"]["calibration_seeds"]["n_seeds"] == 1
    assert main(["synth", "--seed", "-1", "--out", str(out)]) == 2
    # the PID generator writes its own truth file, and never into a folder of the other generator
    assert main(["synth", "--generator", "pid", "--out", str(out), "--no-calibrate", "--no-plots"]) == 2
    assert "of the other generator" in capsys.readouterr().err
    pid_out = tmp_path / "pid"
    assert main(["synth", "--generator", "pid", "--out", str(pid_out), "--no-calibrate", "--no-plots"]) == 0
    assert (pid_out / synth.TRUTH_FILE).is_file() and not (pid_out / synth_muscle.TRUTH_FILE).exists()
    assert json.loads((pid_out / synth.SETTINGS_FILE).read_text())["generator"] == "pid"


def test_command_defaults_to_the_shipped_calibration(tmp_path, capsys):
    """Without --settings or --calibrate the muscle generator takes the shipped calibration and prints
    its stored checks (labelled as such) instead of recalibrating for about 20 minutes: the default
    seed reproduces the shipped responses byte for byte."""
    out = tmp_path / "vv"
    assert main(["synth", "--out", str(out), "--no-plots"]) == 0
    text = capsys.readouterr().out
    assert "using the shipped calibration" in text and "stored check over its 64 calibration seeds" in text
    assert (out / synth.RESPONSES_FILE).read_text() == (VV / synth.RESPONSES_FILE).read_text()
    check = json.loads((out / synth.SETTINGS_FILE).read_text())["calibration_check"]
    shipped = json.loads((VV / synth.SETTINGS_FILE).read_text())["calibration_check"]
    assert check["source"].startswith("the shipped calibration's stored checks")
    assert check["calibration_seeds"] == shipped["calibration_seeds"] and check["held_out_seeds"] == shipped["held_out_seeds"]
    assert main(["synth", "--out", str(tmp_path / "x"), "--calibrate", "--no-calibrate"]) == 2
    assert "give --calibrate or --no-calibrate, not both" in capsys.readouterr().err
