"""``jaxelbow population --fit`` end to end (its own file, so that pytest-xdist runs it beside the
hierarchical recovery test of tests/test_hierarchical.py rather than after it)."""

CONDS = ("closed_eye_tensed", "closed_eye_relaxed")
QUANTITIES = {"k", "c_tensed", "c_ext_relaxed", "kp_closed", "ki", "relaxed_gain_factor", "latency_closed"}


def test_population_fit_command(tmp_path, capsys):
    """The CLI end to end on three synthetic subjects of the shipped data, two conditions."""
    import json

    from jaxelbow.cli import main
    from jaxelbow.formats.dataset import read_responses, write_responses
    from jaxelbow.resources import default_dataset

    data = read_responses(default_dataset() / "responses_SYNTHETIC.csv")
    three = type(data).from_traces({k: v for k, v in data.items() if k[0] <= 3}, "<three subjects>")
    write_responses(tmp_path / "three_SYNTHETIC.csv", three)
    out = tmp_path / "pop"
    rc = main(["population", "--fit", "--reference", str(tmp_path / "three_SYNTHETIC.csv"), "--starts", "2",
               "--conditions", *CONDS, "--out", str(out), "--no-progress"])
    text = capsys.readouterr().out
    assert rc == 0 and "fitted to SYNTHETIC virtual volunteers" in text and "population fit: 3 subjects" in text
    doc = json.loads((out / "population_fit.json").read_text())
    assert doc["subjects"] == [1, 2, 3] and set(doc["population_mean"]) == QUANTITIES
    for k, (lo, hi) in doc["population_spread_interval_u"].items():
        assert lo >= 0 and (hi is None or hi > lo)
    assert (out / "population_fit_subjects.csv").read_text().startswith("# SYNTHETIC")
    assert (out / "fig3_population_fit.png").stat().st_size > 10_000
    assert main(["population", "--fit", "--cv", "0.3", "--out", str(tmp_path / "x")]) == 2
