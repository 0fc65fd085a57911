"""jaxelbow report on a whole-body fit: the HTML report rebuilds subject and protocol from fit.json
(the model's fit_setup), re-reads the traces file it names, re-simulates in float64 and re-scores."""

import json

import numpy as np
import pytest

from jaxelbow.models.body.data import write_body_traces
from jaxelbow.synth.body import SYNTHETIC_TRUTH, synthetic_body_traces
from jaxelbow.models.body.model import BODY
from jaxelbow.models.body.rollout import BodyProtocol
from jaxelbow.reference import reference_from_traces


def test_html_report_of_a_body_fit(tmp_path):
    """A body fit.json (two channels, one free gain; SYNTHETIC traces written beside it, scores of
    the fit's float32 response): the report's recomputed float64 scores equal the recorded ones, it
    has one section with one figure, says SYNTHETIC, and lists the fitted quantity; a changed traces
    file is flagged."""
    from jaxelbow.cli.commands.body import vehicle_scenario
    from jaxelbow.fit.optimize import FitResult, score_exact
    from jaxelbow.fit.report import file_sha256, result_to_dict, write_json
    from jaxelbow.report.html import write_report
    from jaxelbow.metrics import CoraRating
    from jaxelbow.reference import iso_score
    from jaxelbow.structure import free_structure

    protocol = BodyProtocol(scenario=vehicle_scenario("braking", 0.25, 0.2))
    cond, channels = "relaxed_unaware", ("head_x", "head_pitch")
    truth = {cond: BODY.preset(cond)._replace(**SYNTHETIC_TRUTH)}
    traces = synthetic_body_traces(truth, protocol, channels=channels)
    path = tmp_path / "traces.csv"
    write_body_traces(path, traces, comment="SYNTHETIC")
    refs = {cond: reference_from_traces(cond, traces[cond], protocol, source="SYNTHETIC")}
    st = free_structure(BODY, (cond,), ("kp_neck",))
    values = st.values({f"kp_neck[{cond}]": 1.05 * SYNTHETIC_TRUTH["kp_neck"]})
    params = {cond: BODY.Params(*(float(x) for x in st.condition_params(values)[cond]))}
    y = {k: np.asarray(v)[None] for k, v in BODY.simulate_channels(params[cond], protocol=protocol).items()}
    cora = score_exact(refs, cond, y)
    scores = {cond: {"cora": CoraRating(*(float(np.ravel(getattr(cora, f))[0]) for f in CoraRating._fields)),
                     "iso18571": iso_score(refs[cond], {k: v[0] for k, v in y.items()})}}
    result = FitResult(st, values, params, scores, "mean", 1, 0, 0, 0.0, 0,
                       bounds={q.name: q.bounds for q in st.free_quantities})
    payload = result_to_dict(result, data={
        "source": str(path), "synthetic": True, "reader": {"format": "body-traces-csv"}, "sha256": file_sha256(path)})
    payload["channels"] = {ch.name: ch.weight for ch in refs[cond].channels}
    payload.update(BODY.fit_record(BODY.default_subject, protocol))
    write_json(tmp_path / "fit.json", payload)
    assert json.loads((tmp_path / "fit.json").read_text())["protocol"]["duration_s"] == 0.25
    got = write_report(tmp_path / "report.html", tmp_path / "fit.json")
    for f in CoraRating._fields:
        assert got[cond]["cora"][f] == pytest.approx(getattr(scores[cond]["cora"], f), abs=2e-3), f
    assert got[cond]["iso18571"]["overall"] == pytest.approx(scores[cond]["iso18571"].overall, abs=2e-3)
    html = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert f'<h2 id="{cond}">' in html and "SYNTHETIC" in html and html.count("data:image/png;base64,") == 1
    assert f"kp_neck[{cond}]" in html and "head_pitch" in html and "differ from those the fit read" not in html
    with path.open("a") as fh:  # the data changed since the fit: flagged
        fh.write(f"{cond},head_x,m,0.26,0.0\n")
    write_report(tmp_path / "report2.html", tmp_path / "fit.json")
    assert "differ from those the fit read" in (tmp_path / "report2.html").read_text(encoding="utf-8")
