"""Inverse fitting: structure, parameter recovery, bad input, the command line."""

import json

import jax
import numpy as np
import pytest

import jaxelbow as je
from jaxelbow.formats.dataset import ResponseSet
from jaxelbow.models.elbow.model import ELBOW
from jaxelbow.models.elbow.structure import paper_structure
from jaxelbow.fit import fit, free_structure
from jaxelbow.reference import reference_from_trace, references_from_responses
from jaxelbow.models.elbow.presets import CONDITIONS, PRESETS

TRUTH = je.preset("closed_eye_tensed")._replace(kp=62.0, latency=0.041)
PROTOCOL = je.Protocol()
T = np.arange(PROTOCOL.n_outputs) * PROTOCOL.output_dt


def model_response(params, t=T):
    with jax.enable_x64(True):
        y = np.asarray(je.simulate(params, save="hand"))
    return np.interp(t, T, y)


def test_paper_structure_at_paper_values_is_table3():
    st = paper_structure(ELBOW)
    got = st.condition_params({})
    for c in CONDITIONS:
        for name in ELBOW.fit_params:
            assert float(getattr(got[c], name)) == pytest.approx(float(getattr(PRESETS[c], name)), rel=1e-12), (c, name)


def test_recovery_clean():
    """Data from the model itself: K_p within 3 %, latency within 3 ms, exact CORA >= 0.99."""
    targets = {"closed_eye_tensed": reference_from_trace("closed_eye_tensed", T, model_response(TRUTH), PROTOCOL)}
    r = fit(targets, free_structure(ELBOW, ["closed_eye_tensed"], free=["kp", "ki", "latency"]), starts=8, max_steps=200,
            progress=False)
    assert r.values["kp[closed_eye_tensed]"] == pytest.approx(62.0, rel=0.03)
    assert abs(r.values["latency[closed_eye_tensed]"] - 0.041) <= 0.003
    assert r.scores["closed_eye_tensed"]["cora"].total >= 0.99


def video_responses(params, n_subjects=3, seed=0, noise_mm=2.0, condition="closed_eye_tensed"):
    """The model's response as a test would see it: 30 frames/s, random frame phase, digitising noise."""
    rng = np.random.default_rng(seed)
    traces = {}
    for s in range(1, n_subjects + 1):
        for trial in (1, 2):
            t = rng.uniform(0, 1 / 30) + np.arange(0, 30) / 30.0
            y = model_response(params, t) + rng.normal(0, noise_mm * 1e-3, t.size)
            traces[(s, condition, trial)] = (t, y)
    return ResponseSet.from_traces(traces, source="video-test")


def test_recovery_video_sampled_and_noisy():
    targets = references_from_responses(video_responses(TRUTH), PROTOCOL)
    tg = targets["closed_eye_tensed"]
    assert tg.n_subjects == 3 and tg.channels[0].trials.shape[0] == 6
    r = fit(targets, free_structure(ELBOW, ["closed_eye_tensed"], free=["kp", "ki", "latency"]), starts=8, max_steps=200,
            progress=False)
    assert r.values["kp[closed_eye_tensed]"] == pytest.approx(62.0, rel=0.03)
    assert abs(r.values["latency[closed_eye_tensed]"] - 0.041) <= 0.003


def test_non_finite_start_stops_alone_and_the_rest_carries_on():
    targets = {"closed_eye_tensed": reference_from_trace("closed_eye_tensed", T, model_response(TRUTH), PROTOCOL)}
    st = free_structure(ELBOW, ["closed_eye_tensed"], free=["kp"])
    with pytest.warns(RuntimeWarning, match="non-finite loss at step 0 for start 0"):
        r = fit(targets, st, starts=2, max_steps=30, bounds={"kp[closed_eye_tensed]": (1.0, 1e9)},
                initial=[{"kp[closed_eye_tensed]": 5e8}, {"kp[closed_eye_tensed]": 50.0}], progress=False)
    assert r.best_start == 1
    assert np.isfinite(r.scores["closed_eye_tensed"]["cora"].total)


def test_bad_input():
    one = video_responses(TRUTH, n_subjects=1)
    with pytest.raises(je.InputError, match="at least 2 subjects"):
        references_from_responses(one, PROTOCOL)
    data = video_responses(TRUTH)
    with pytest.raises(je.InputError, match=r"no test data for condition\(s\) open_eye_relaxed"):
        references_from_responses(data, PROTOCOL, conditions=["open_eye_relaxed"])
    targets = references_from_responses(data, PROTOCOL)
    with pytest.raises(je.InputError, match="no test responses for condition 'open_eye_tensed'"):
        fit(targets, paper_structure(ELBOW), progress=False)
    with pytest.raises(je.InputError, match=r"bounds of kp\[closed_eye_tensed\] \[60.0, 70.0\] exclude its start value 50.0"):
        fit(targets, free_structure(ELBOW, ["closed_eye_tensed"], free=["kp"]), bounds={"kp[closed_eye_tensed]": (60, 70)},
            progress=False)
    with pytest.raises(je.InputError, match="'gain' is not a quantity"):
        free_structure(ELBOW, ["closed_eye_tensed"], free=["gain"])
    with pytest.raises(je.InputError, match="no traces"):
        ResponseSet.from_traces({})


def test_fit_command_line(tmp_path, capsys, monkeypatch):
    from jaxelbow.cli import main
    from jaxelbow.formats.dataset import write_responses

    write_responses(tmp_path / "responses.csv", video_responses(TRUTH))
    out = tmp_path / "out"
    monkeypatch.chdir(tmp_path)  # a relative --data: fit.json must still find it from elsewhere
    rc = main(["fit", "--data", ".", "--structure", "free", "--free", "kp,latency", "--starts", "4",
               "--steps", "40", "--out", str(out), "--json", "--no-plot", "--height-m", "1.80"])
    assert rc == 0
    payload = json.loads(capsys.readouterr().out)
    saved = json.loads((out / "fit.json").read_text())
    assert payload["parameters"] == saved["parameters"]
    p = saved["parameters"]["closed_eye_tensed"]
    assert set(p) == set(ELBOW.fit_params)
    assert set(saved["scores"]["closed_eye_tensed"]["cora"]) >= {"total", "corridor", "phase", "size", "progression"}
    assert "overall" in saved["scores"]["closed_eye_tensed"]["iso18571"]
    assert saved["structure"]["name"] == "free" and saved["run_time_s"] > 0
    opt = saved["optimiser"]
    assert isinstance(opt["converged"], bool)
    assert any("without meeting its convergence" in w for w in saved["warnings"]) == (opt["stopped"] == "max_steps")
    assert all(q["at_bound"] in (None, "lower", "upper") for q in saved["structure"]["quantities"].values())
    # intervals keyed like the structure's free quantities, around the MAP, inside the bounds
    assert saved["schema_version"] == 5 and saved["model"] == "elbow" and saved["protocol"]["dt"] == 1e-3 and saved["subject"]["height_m"] == 1.80 and set(saved["intervals"]) == {"kp[closed_eye_tensed]",
                                                                       "latency[closed_eye_tensed]"}
    for name, (lo, hi) in saved["intervals"].items():
        q = saved["structure"]["quantities"][name]
        assert q["bounds"][0] <= lo <= q["map"] <= hi <= q["bounds"][1]
    assert saved["uncertainty"]["n_samples"]["closed_eye_tensed"] > 100
    prov = saved["provenance"]
    assert prov["jaxelbow_version"] == je.__version__ and "fit" in prov["command_line"]
    import hashlib

    assert saved["data"]["sha256"] == hashlib.sha256((tmp_path / "responses.csv").read_bytes()).hexdigest()

    bad = tmp_path / "one"
    bad.mkdir()
    write_responses(bad / "responses.csv", video_responses(TRUTH, n_subjects=1))
    assert main(["fit", "--data", str(bad), "--out", str(tmp_path / "o2")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "at least 2 subjects" in err[0]
    assert not (tmp_path / "o2" / "fit.json").exists()
    for args, msg in ((["--level", "1.2"], "--level 1.2 must lie between 0 and 1"),
                      (["--bootstrap", "-3"], "--bootstrap -3 must be from 0 to 2000"),
                      (["--bootstrap", "5", "--intervals", "none"], "--bootstrap 5 needs --intervals laplace"),
                      (["--posterior", "--intervals", "none"], "--posterior needs --intervals laplace"),
                      (["--posterior", "--chains", "1"], "--chains 1 must be >= 2"),
                      (["--posterior", "--target-accept", "1.5"], "--target-accept 1.5 must be strictly between 0 and 1"),
                      (["--seed", str(2 ** 64)], "--seed 18446744073709551616 must be from 0 to 2**63 - 1")):
        assert main(["fit", "--data", str(tmp_path), "--out", str(tmp_path / "o3"), *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and msg in err[0], err
        assert not (tmp_path / "o3" / "fit.json").exists()

    # the HTML validation report re-simulates from fit.json and re-scores against the same data
    assert saved["data"]["source"] == str((tmp_path / "responses.csv").resolve())
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    report = tmp_path / "report.html"
    import pandas as pd

    sweep = pd.DataFrame({"condition": ["closed_eye_tensed"] * 3, "kp_N_m_per_rad": [40.0, 50.0, 60.0],
                          "peak_mm": [-90.0, -80.0, -70.0], "cora_total": [0.71, 0.93, 0.82], "status": ["ok"] * 3})
    sweep.to_parquet(tmp_path / "sweep.parquet")
    assert main(["report", "--fit", str(out / "fit.json"), "--out", str(report), "--sweep",
                 str(tmp_path / "sweep.parquet")]) == 0, capsys.readouterr().err
    capsys.readouterr()
    text = report.read_text(encoding="utf-8")
    sweep_part = text[text.index("<h2>Sweep"):]
    text = text[:text.index("<h2>Sweep")] + text[text.index("<h2>Provenance"):]
    _check_report(text, saved)
    # the sweep's best set by CORA comes first, with its figure
    assert sweep_part.index("0.9300") < sweep_part.index("0.8200") < sweep_part.index("0.7100")
    assert "data:image/png;base64," in sweep_part and "3 parameter sets, 3 finite" in sweep_part
    # bad input: one line, exit 2, nothing written
    old = dict(saved, schema_version=3)
    (tmp_path / "old.json").write_text(json.dumps(old))
    for fit_file, msg in ((tmp_path / "none.json", "none.json: no such file or folder"),
                          (tmp_path / "old.json", "schema_version 3")):
        assert main(["report", "--fit", str(fit_file), "--out", str(tmp_path / "r2.html")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and msg in err[0], err
        assert not (tmp_path / "r2.html").exists()


def _check_report(text, saved):
    """Every condition has its section, an embedded PNG and every CORA / ISO sub-rating, recomputed
    equal to fit.json's; the file loads nothing from outside."""
    import base64
    from html.parser import HTMLParser

    class Parser(HTMLParser):
        def __init__(self):
            super().__init__()
            self.ids, self.imgs, self.cells, self.external = [], [], [], []
            self._cell = None

        def handle_starttag(self, tag, attrs):
            a = dict(attrs)
            if tag == "h2" and "id" in a:
                self.ids.append(a["id"])
            if tag == "img":
                self.imgs.append(a["src"])
            if tag in ("script", "link") or (tag == "img" and not a["src"].startswith("data:")):
                self.external.append(tag)
            if tag == "td":
                self._cell = ""

        def handle_data(self, data):
            if self._cell is not None:
                self._cell += data

        def handle_endtag(self, tag):
            if tag == "td":
                self.cells.append(self._cell.strip())
                self._cell = None

    p = Parser()
    p.feed(text)
    conds = list(saved["parameters"])
    assert p.ids == conds and not p.external
    assert len(p.imgs) == len(conds)
    for src in p.imgs:
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    for c in conds:
        section = text[text.index(f'<h2 id="{c}"'):]
        for f in ("total", "corridor", "phase", "size", "progression", "cross_correlation"):
            v = f"{saved['scores'][c]['cora'][f]:.3f}"
            assert f"<td class=\"l\">{f.replace('_', ' ')}</td><td>{v}</td><td>{v}</td>" in section, (c, f, v)
        for f in ("overall", "corridor", "phase", "magnitude", "slope"):
            v = f"{saved['scores'][c]['iso18571'][f]:.3f}"
            assert f"<td class=\"l\">{f}</td><td>{v}</td><td>{v}</td>" in section, (c, f, v)
    for name in saved["structure"]["quantities"]:
        assert name in p.cells


def test_shipped_data_structured_fit_improves_on_its_start_and_reports_sensitivity():
    """The main job, smaller batch, on the shipped SYNTHETIC data: the fit raises the exact CORA above
    that of its starting point (the paper's values) in the mean and loses nowhere by more than 0.02
    (a joint fit trades between conditions, so one may lose a little while the mean rises);
    the derivative gain comes out insensitive (as the paper found) next to the proportional gain. (The
    paper's own CORA was scored against its volunteers: not comparable, not tested against.)"""
    from jaxelbow.resources import default_dataset
    from jaxelbow.formats.dataset import find_responses
    from jaxelbow.formats.dataset import read_responses
    from jaxelbow.fit.analysis import identifiability, sensitivity
    from jaxelbow.reference import score

    targets = references_from_responses(read_responses(find_responses(str(default_dataset()))), PROTOCOL)
    r = fit(targets, paper_structure(ELBOW), starts=16, max_steps=200, progress=False)
    with jax.enable_x64(True):
        start = {c: float(score(targets[c], np.asarray(je.simulate(ELBOW.preset(c), save="hand"))[None]).total[0])
                 for c in CONDITIONS}
    fitted = {c: r.scores[c]["cora"].total for c in CONDITIONS}
    assert np.mean(list(fitted.values())) > np.mean(list(start.values())) + 0.01, (fitted, start)
    for c in CONDITIONS:
        assert fitted[c] > start[c] - 0.02, (c, fitted[c], start[c])
    sens = sensitivity(r, targets)
    for c in CONDITIONS:
        assert abs(sens[c]["kd"]["peak_elasticity"]) < 0.1 * abs(sens[c]["kp"]["peak_elasticity"])
        assert sens[c]["kp"]["exact_cora_change_10pct"] < 0  # at the optimum every move costs CORA
    ident = identifiability(r, targets)
    assert ident["joint"]["condition_number"] > 1
    # one condition alone cannot separate stiffness from the proportional gain
    assert any({p["a"], p["b"]} == {"k", "kp"} for p in ident["per_condition"]["open_eye_tensed"]["not_separable"])


@pytest.mark.parametrize("objective", ["corridors", "trials"])
def test_objective_modes_report_exact_cora_in_that_mode(objective):
    from jaxelbow.metrics import cora

    targets = references_from_responses(video_responses(TRUTH), PROTOCOL)
    tg = targets["closed_eye_tensed"]
    r = fit(targets, free_structure(ELBOW, ["closed_eye_tensed"], free=["kp"]), objective=objective, starts=2, max_steps=4,
            progress=False)
    y = model_response(r.params["closed_eye_tensed"])[tg.i0:tg.i1]
    opts, ch = tg.cora_options, tg.channels[0]
    if objective == "corridors":
        expected = cora(None, y, dt=tg.dt, options=opts, corridor=ch.corridor, t0=tg.time[0]).total
    else:
        expected = np.mean([cora(trial, y, dt=tg.dt, options=opts, t0=tg.time[0]).total for trial in ch.trials])
    assert r.scores["closed_eye_tensed"]["cora"].total == pytest.approx(expected, abs=1e-9)
    with pytest.raises(je.InputError, match="unknown objective"):
        fit(targets, free_structure(ELBOW, ["closed_eye_tensed"], free=["kp"]), objective="median", progress=False)


def test_paper_structure_on_a_subset_of_conditions():
    st = paper_structure(ELBOW, ["open_eye_tensed", "open_eye_relaxed"])
    assert "kp_closed" not in st.free and "latency_closed" not in st.free  # they act on no chosen condition
    got = st.condition_params({"kp_open": 70.0, "relaxed_gain_factor": 0.5})
    assert set(got) == {"open_eye_tensed", "open_eye_relaxed"}
    assert float(got["open_eye_relaxed"].kp) == pytest.approx(35.0)
    assert float(got["open_eye_tensed"].latency) == 0.0


def test_fit_rejects_bad_settings():
    targets = {"closed_eye_tensed": reference_from_trace("closed_eye_tensed", T, model_response(TRUTH), PROTOCOL)}
    st = free_structure(ELBOW, ["closed_eye_tensed"], free=["latency"])
    with pytest.raises(je.InputError, match="exceeds the protocol's max_latency=0.2"):
        fit(targets, st, bounds={"latency[closed_eye_tensed]": (0.0, 0.5)}, progress=False)
    with pytest.raises(je.InputError, match="seed=-1"):
        fit(targets, st, seed=-1, progress=False)
    with pytest.raises(je.InputError, match="learning_rate=nan"):
        fit(targets, st, learning_rate=float("nan"), progress=False)


def test_unconverged_fits_and_values_at_a_bound_are_flagged():
    """fit_warnings / at_bound on a real (short) fit, with its values moved to and away from the bounds."""
    import dataclasses

    from jaxelbow.fit.report import at_bound, fit_warnings, format_table, result_to_dict

    targets = references_from_responses(video_responses(TRUTH), PROTOCOL)
    r = fit(targets, free_structure(ELBOW, ["closed_eye_tensed"], free=["kp", "latency"]), starts=2, max_steps=3,
            progress=False)
    assert r.stopped == "max_steps"
    (kp, lo_hi_kp), (lat, lo_hi_lat) = ((q.name, r.bounds[q.name]) for q in r.structure.free_quantities)
    inside = dataclasses.replace(r, values={**r.values, kp: 0.5 * sum(lo_hi_kp), lat: 0.5 * sum(lo_hi_lat)})
    assert at_bound(inside) == {}
    assert len(fit_warnings(inside)) == 1 and "stopped (max_steps) after 3 steps" in fit_warnings(inside)[0]
    lo, hi = lo_hi_kp
    edge = dataclasses.replace(inside, values={**inside.values, kp: hi - 0.005 * (hi - lo), lat: lo_hi_lat[0]},
                               stopped="converged")
    assert at_bound(edge) == {kp: "upper", lat: "lower"}
    w = fit_warnings(edge)
    assert len(w) == 2 and kp in w[0] and "upper bound" in w[0] and "lower bound" in w[1]
    d = result_to_dict(edge)
    assert d["structure"]["quantities"][kp]["at_bound"] == "upper" and d["optimiser"]["converged"] is True
    assert d["warnings"] == w and "(at the upper bound)" in format_table(edge)
