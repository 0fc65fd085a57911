"""Parameter uncertainty (jaxelbow.fit.uncertainty): coverage of the generating values on data from
exactly the fitted model, correlated pairs judged as one, the subject bootstrap, bad input."""

import math

import numpy as np
import pytest

import jaxelbow as je
from jaxelbow.models.elbow.model import ELBOW
from jaxelbow.fit import fit, make_structure
from jaxelbow.fit.uncertainty import laplace, samples_from_responses
from jaxelbow.reference import references_from_responses
from jaxelbow.formats.dataset import ResponseSet
from jaxelbow.synth.pid import structured_volunteers

PROTOCOL = je.Protocol()
#: generating values inside the bounds and away from the paper's (the fit's first start)
TRUTH = dict(k=1.0, c_tensed=1.2, c_ext_relaxed=0.4, kp_open=70.0, kp_closed=45.0, ki=12.0,
             relaxed_gain_factor=0.4, latency_closed=0.035)


def covered(u, truth):
    """{quantity: inside its interval}; a quantity in a correlated same-unit pair is judged by the
    pair's sum instead (the data determine the combination, not each)."""
    out = {k: u.intervals[k][0] <= truth[k] <= u.intervals[k][1] for k in u.intervals}
    for name, c in u.combinations.items():
        a, b = name.split("+")
        ok = c["interval"][0] <= truth[a] + truth[b] <= c["interval"][1]
        out[a] = out[b] = ok
    return out


@pytest.fixture(scope="module")
def paper_case():
    data = structured_volunteers(TRUTH, seed=0)  # SYNTHETIC: 5 x 4 x 2 traces, 1.5 mm noise, 30 frames/s
    refs = references_from_responses(data, PROTOCOL)
    st = make_structure(ELBOW, "paper", tuple(refs))
    result = fit(refs, st, starts=8, max_steps=150, progress=False)
    return data, refs, result, laplace(result, samples_from_responses(data, refs), bootstrap=16, seed=1)


def test_structured_generator_is_the_model_plus_video_noise():
    a = structured_volunteers(TRUTH, n_subjects=2, n_trials=1, noise_sd=0.0, seed=3)
    b = structured_volunteers(TRUTH, n_subjects=2, n_trials=1, noise_sd=0.0, seed=3)
    assert list(a) == list(b) and all(np.array_equal(a[k][1], b[k][1]) for k in a)
    t, y = a[(1, "closed_eye_tensed", 1)]
    assert np.allclose(np.diff(t), 1 / 30, atol=2e-6) and -1 / 30 <= t[0] < 0 and t[-1] >= 1.0
    assert np.all(y[t < 0] == 0)
    # noise-free frames lie on the structure's response (interpolated from its 1 ms grid)
    st = make_structure(ELBOW, "paper")
    import jax

    with jax.enable_x64(True):
        sim = np.asarray(ELBOW.simulate_channels(st.params(TRUTH), ELBOW.default_subject,
                                                 je.Protocol(duration=1.1))["hand_y"])[st.conditions.index(
                                                     "closed_eye_tensed")]
    grid = np.arange(sim.size) * 1e-3
    inside = t >= 0
    assert np.max(np.abs(np.interp(t[inside], grid, sim) - y[inside])) < 2e-6
    with pytest.raises(je.InputError, match="'gain' is not a quantity of the 'paper' structure"):
        structured_volunteers({"gain": 1.0})


def test_intervals_cover_the_generating_values(paper_case):
    """Data from exactly the fitted model (the paper structure, no activation lag, only
    digitisation noise): every 95 % Laplace interval covers its generating value (a pair the
    posterior calls correlated by its sum). Fixed seed; one draw of a 95 % procedure."""
    _, _, result, u = paper_case
    assert u.map_converged
    ok = covered(u, TRUTH)
    assert all(ok.values()), {k: (TRUTH[k], u.intervals[k]) for k, v in ok.items() if not v}
    # the residuals are independent noise: lag-1 near 0, noise SD near the 1.5 mm added
    assert max(abs(v) for v in u.residual_lag1_autocorrelation.values()) < 0.2
    assert all(abs(s - 0.0015) < 0.0004 for s in u.noise_sd.values())
    # intervals lie inside the bounds and around the MAP
    for k, (lo, hi) in u.intervals.items():
        b = result.bounds[k]
        assert b[0] <= lo <= u.map_values[k] <= hi <= b[1]


def test_bootstrap_intervals_hold_the_map(paper_case):
    _, _, _, u = paper_case
    boot = u.bootstrap
    assert boot["resamples"] == 16 and boot["subjects"] == 5
    for k, (lo, hi) in boot["intervals"].items():
        assert lo <= hi
        # with exact-model data every subject is alike: the bootstrap spread stays near the MAP
        assert lo <= u.map_values[k] * 1.05 + 1e-9 and hi >= u.map_values[k] * 0.95 - 1e-9, k


def test_collinear_pair_is_judged_as_one_and_profiled():
    """Open eyes, no latency: passive stiffness k and the proportional gain K_p add up to one
    static stiffness, which the data determine; each alone they do not."""
    cond = "open_eye_tensed"
    truth = {f"k[{cond}]": 8.0, f"kp[{cond}]": 60.0}
    data = structured_volunteers(truth, structure="free", seed=2)
    refs = references_from_responses(data, PROTOCOL, conditions=[cond])
    st = make_structure(ELBOW, "free", (cond,), ["k", "kp"])
    result = fit(refs, st, starts=4, max_steps=60, progress=False)
    u = laplace(result, samples_from_responses(data, refs))
    assert [(p["a"], p["b"]) for p in u.correlated] == [(f"k[{cond}]", f"kp[{cond}]")]
    assert u.correlated[0]["correlation"] < -0.95
    combo = u.combinations[f"k[{cond}]+kp[{cond}]"]
    assert combo["interval"][0] <= 68.0 <= combo["interval"][1]
    assert combo["interval"][1] - combo["interval"][0] < 0.2 * 68.0
    prof = u.profiles[f"k[{cond}]"]
    assert len(prof["grid"]) == 17 and min(prof["delta_2nll"]) > -0.1  # the MAP is (nearly) the profile minimum
    lo, hi = prof["interval"]
    assert lo < u.map_values[f"k[{cond}]"] < hi
    # each member alone is far less certain than the sum
    width = u.intervals[f"kp[{cond}]"][1] - u.intervals[f"kp[{cond}]"][0]
    assert width > 2 * (combo["interval"][1] - combo["interval"][0])


def test_bad_input(paper_case):
    data, refs, result, _ = paper_case
    s = samples_from_responses(data, refs)
    with pytest.raises(je.InputError, match="level=1.5 must lie between 0 and 1"):
        laplace(result, s, level=1.5)
    with pytest.raises(je.InputError, match="bootstrap=-1 must be an integer from 0 to 2000"):
        laplace(result, s, bootstrap=-1)
    one = samples_from_responses(data.subset(conditions=["open_eye_tensed"]), {"open_eye_tensed": refs["open_eye_tensed"]})
    with pytest.raises(je.InputError, match="no raw samples for condition 'closed_eye_tensed'"):
        laplace(result, one)
    with pytest.raises(je.InputError, match="bootstrap=5000 must be an integer from 0 to 2000"):
        laplace(result, s, bootstrap=5000)
    for bad in (1, 2, -3, 2.5, True):
        with pytest.raises(je.InputError, match=rf"profile_points={bad!r} must be 0 \(no profiles\) or an integer >= 3"):
            laplace(result, s, profile_points=bad)
    # an activation time constant allowed below the time step would make the filter unstable
    act = make_structure(ELBOW, "paper+activation", tuple(refs))
    with pytest.raises(je.InputError, match=r"lower bound of tau_tensed \(0.0002 s\) is below the protocol's time step"):
        fit(refs, act, bounds={"tau_tensed": (0.0002, 0.1)}, progress=False)


def test_truth_file_errors_name_the_line(tmp_path):
    from jaxelbow.fit.report import read_truth
    from jaxelbow.synth.pid import TRUTH_FILE

    assert read_truth(tmp_path / "responses.csv") is None
    (tmp_path / TRUTH_FILE).write_text("# SYNTHETIC\nsubject,condition,trial,truth_k_N_m_per_rad\n"
                                      "1,open_eye_tensed,1,0.1\n1,open_eye_tensed,2,abc\n")
    with pytest.raises(je.InputError, match="line 4: truth_k_N_m_per_rad='abc' is not a number"):
        read_truth(tmp_path / "responses.csv")
    (tmp_path / TRUTH_FILE).write_text("subject,condition,trial,truth_k_N_m_per_rad\n1,open_eye_tensed,1,0.1\n"
                                      "2,open_eye_tensed,1,0.3\n")
    assert read_truth(tmp_path / "responses.csv")["conditions"] == {"open_eye_tensed": {"k": pytest.approx(0.2)}}
    (tmp_path / TRUTH_FILE).write_text("subject,condition,trial,truth_k_N_m_per_rad\n1,open_eye_tensed,1,nan\n")
    with pytest.raises(je.InputError, match="line 2: truth_k_N_m_per_rad='nan' is not finite"):
        read_truth(tmp_path / "responses.csv")
    (tmp_path / TRUTH_FILE).write_text("subject,condition,trial,truth_k_N_m_per_rad\n")
    with pytest.raises(je.InputError, match="header but no data rows"):
        read_truth(tmp_path / "responses.csv")


def test_table_shows_every_interval_column_and_a_missing_r_hat_as_a_dash(paper_case):
    import dataclasses
    import json

    from jaxelbow.fit.report import format_table, json_safe, result_to_dict

    _, _, result, u = paper_case
    free = list(u.intervals)
    post = {"chains": 2, "draws": 10, "warmup": 10, "divergences": 0, "converged": False, "run_time_s": 1.0,
            "intervals": {k: list(v) for k, v in u.intervals.items()}, "warnings": ["not converged"],
            "rhat": {k: (None if i == 0 else 1.001) for i, k in enumerate(free)},
            "ess": {k: (None if i == 0 else 50.0) for i, k in enumerate(free)}}
    text = format_table(result, uncertainty=dataclasses.replace(u, posterior=post))
    head, first = text.splitlines()[:2]
    assert "95% Laplace" in head and "95% subject bootstrap" in head and "95% NUTS" in head and "R-hat" in head
    assert first.split()[0] == free[0] and " - " in first  # its R-hat is None
    assert "minimum ESS 50" in text and "NOT converged" in text
    payload = result_to_dict(result, uncertainty=dataclasses.replace(u, posterior=post))
    assert "not converged" in payload["warnings"]
    assert json.loads(json.dumps(json_safe({"a": [float("nan"), 1.0], "b": float("inf")}), allow_nan=False)) == \
        {"a": [None, 1.0], "b": None}


def test_extension_structures_set_what_they_name():
    st = make_structure(ELBOW, "paper+activation")
    assert [q.name for q in st.quantities if not q.published] == ["tau_tensed", "tau_relaxed"]
    got = st.condition_params({"tau_tensed": 0.012, "tau_relaxed": 0.031})
    assert float(got["open_eye_tensed"].activation_tau) == 0.012
    assert float(got["closed_eye_relaxed"].activation_tau) == 0.031
    assert float(make_structure(ELBOW, "paper").condition_params({})["open_eye_tensed"].activation_tau) == 0.0
    kd = make_structure(ELBOW, "paper+kd")
    assert "kd" in kd.free and "kd" not in make_structure(ELBOW, "paper").free


def test_model_selection_prefers_the_generating_structure():
    """Data from the paper structure (one condition, 3 subjects): the free structure, which adds a
    separate flexion damping the truth does not have, scores no better held out and loses on BIC."""
    from jaxelbow.fit.selection import compare, format_selection

    data = structured_volunteers(TRUTH, n_subjects=3, seed=5).subset(conditions=["closed_eye_tensed"])
    rows = compare(data, ELBOW, ("paper", "free"), starts=2, max_steps=40, progress=False)
    by = {r["structure"]: r for r in rows}
    assert by["paper"]["free"] == 5 and by["free"]["free"] == 6
    assert by["paper"]["delta_bic"] == 0 < by["free"]["delta_bic"]
    for r in rows:
        assert 0 < r["heldout_cora"] <= 1 and 0 < r["heldout_iso18571"] <= 1 and math.isfinite(r["heldout_nlpd"])
    # the free structure's extra freedom buys nothing on the unseen trial
    assert by["free"]["heldout_nlpd"] >= by["paper"]["heldout_nlpd"] - 0.01
    text = format_selection(rows)
    assert text.splitlines()[0].split()[:3] == ["structure", "free", "CORA"] and "held-out" in text
    with pytest.raises(je.InputError, match="unknown structure 'nope'"):
        compare(data, ELBOW, ("nope",), progress=False)
    with pytest.raises(je.InputError, match="no trial 2"):
        only_first = ResponseSet.from_traces({k: v for k, v in data.items() if k[2] == 1})
        compare(only_first, ELBOW, ("paper",), progress=False)


def test_nuts_agrees_with_laplace_where_identified_and_not_where_the_profile_is_flat():
    """Open eyes, truth latency 0 (on its lower bound) and K_p 70: K_p is well identified, so the
    NUTS and Laplace intervals agree; the posterior of the latency piles up against its bound,
    where the likelihood is flat and the Normal in the unconstrained coordinate is a poor
    approximation, so there they disagree: the NUTS interval is the narrower one. Short chains (time-boxed): checks of agreement, not
    of convergence, which the run reports by itself."""
    from jaxelbow.fit.posterior import nuts

    cond = "open_eye_tensed"
    data = structured_volunteers({f"kp[{cond}]": 70.0, f"latency[{cond}]": 0.0}, structure="free", n_subjects=3,
                                 seed=4)
    refs = references_from_responses(data, PROTOCOL, conditions=[cond])
    st = make_structure(ELBOW, "free", (cond,), ["kp", "latency"])
    result = fit(refs, st, starts=4, max_steps=60, progress=False)
    s = samples_from_responses(data, refs)
    u = laplace(result, s)
    post = nuts(result, s, u, chains=2, warmup=80, draws=120, progress=False)
    kp, lat = f"kp[{cond}]", f"latency[{cond}]"
    width = u.intervals[kp][1] - u.intervals[kp][0]
    assert all(abs(a - b) < 0.5 * width for a, b in zip(post["intervals"][kp], u.intervals[kp])), (post["intervals"][kp],
                                                                                                   u.intervals[kp])
    lw = u.intervals[lat][1] - u.intervals[lat][0]
    nw = post["intervals"][lat][1] - post["intervals"][lat][0]
    # the posterior piles up against the bound, the Laplace Normal spills past it: the NUTS interval is
    # the narrower one (measured 0.03-0.77 ms against 0.06-2.1 ms)
    assert nw < lw / 1.5 and post["intervals"][lat][1] < u.intervals[lat][1], (post["intervals"][lat], u.intervals[lat])
    # short chains: not converged to 1.01, but a broken sampler would be far off
    assert all(v is not None and v < 1.15 for v in post["rhat"].values()), post["rhat"]
    assert post["mass_matrix"] == "dense" and post["target_accept"] == 0.95 and post["divergences"] <= 2  # measured: 0 of 240
    assert set(post["ess"]) == {kp, lat} and all(v > 20 for v in post["ess"].values()), post["ess"]
    with pytest.raises(je.InputError, match="chains=1 must be an integer >= 2"):
        nuts(result, s, u, chains=1)
    with pytest.raises(je.InputError, match="target_accept=1.0 must be a number strictly between 0 and 1"):
        nuts(result, s, u, target_accept=1.0)
    with pytest.raises(je.InputError, match="dense_mass='diagonal' must be True or False"):
        nuts(result, s, u, dense_mass="diagonal")
