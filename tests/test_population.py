"""Population study: the stated distributions, the variance-share estimator, corridors, figure, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from jaxelbow import InputError
from jaxelbow.models.elbow.population import sample_subjects, table1_distribution
from jaxelbow.sweep.population import PopulationOptions, first_order_shares, run_population


def test_default_distribution_is_table1():
    d = table1_distribution()
    assert d["height_m"][0] == pytest.approx(1.72, abs=1e-9) and d["height_m"][1] == pytest.approx(0.0505, abs=1e-3)
    assert d["forearm_hand_kg"][0] == pytest.approx(1.7144, abs=1e-4)
    x = sample_subjects(20_000, np.random.default_rng(0), d["height_m"], d["forearm_hand_kg"])
    assert x[:, 0].mean() == pytest.approx(1.72, abs=2e-3) and x[:, 1].std() == pytest.approx(d["forearm_hand_kg"][1], rel=0.05)


def test_shares_estimator_on_an_additive_function():
    # f = 2 X + Z with Var X = Var Z = 1: S_X = 0.8, S_Z = 0.2, no interaction
    rng = np.random.default_rng(1)
    n = 200_000
    xa, xb, za = rng.normal(size=(3, n))
    zb = rng.normal(size=n)
    f = lambda x, z: 100.0 + 2 * x + z  # noqa: E731  (large mean: the estimator is centred)
    s_x, s_z = first_order_shares(f(xa, za), f(xb, zb), f(xb, za))
    assert s_x == pytest.approx(0.8, abs=0.02) and s_z == pytest.approx(0.2, abs=0.02)


def test_population_corridors_and_shares(tmp_path):
    from jaxelbow.formats.dataset import read_corridors, write_corridors

    res = run_population(["open_eye_tensed"], PopulationOptions(n_subjects=100, seed=2))
    e = res["conditions"]["open_eye_tensed"]
    p = e["predicted"]
    assert np.all(p.outer_lower <= p.inner_lower) and np.all(p.inner_upper <= p.outer_upper)
    assert -0.08 < p.mean.min() < -0.04  # preset peak -54.9 mm (docs/model.md §6)
    sh = e["shares"]["peak_mm"]
    assert 0.5 < sh["control"] <= 1.05 and -0.1 < sh["anthropometry"] < 0.5
    # the predicted corridor round-trips through the dataset layer's corridor format
    write_corridors(tmp_path / "c.csv", {"open_eye_tensed": (p, 100)})
    back = read_corridors(tmp_path / "c.csv")["open_eye_tensed"]
    np.testing.assert_allclose(back.mean, p.mean, atol=1e-6)


def test_bad_options():
    with pytest.raises(InputError, match="n_subjects"):
        PopulationOptions(n_subjects=3)
    with pytest.raises(InputError, match="height_m"):
        PopulationOptions(height_m=(-1.7, 0.05))


def test_cli_writes_corridors_summary_and_figure(tmp_path):
    from jaxelbow.cli import main

    out = tmp_path / "pop"
    assert main(["population", "--n-subjects", "50", "--conditions", "open_eye_tensed", "closed_eye_relaxed",
                 "--out", str(out)]) == 0
    summary = json.loads((out / "population_summary.json").read_text())
    assert set(summary["conditions"]) == {"open_eye_tensed", "closed_eye_relaxed"}
    assert (out / "fig3_population.png").stat().st_size > 10_000 and (out / "predicted_corridors.csv").exists()
    assert main(["population", "--conditions", "eyes_shut", "--out", str(out)]) == 2
    assert main(["population", "--reference", str(tmp_path / "nope.csv"), "--out", str(out)]) == 2


def test_forearm_mass_from_body_mass_by_the_anthropometry():
    """--body-mass: m_fh = 0.0223 x body mass (docs/model.md §3) rather than Table 1's GEBOD values."""
    from jaxelbow.models.elbow.anthropometry import FOREARM_HAND_PER_BODY_MASS

    res = run_population(["open_eye_tensed"], PopulationOptions(n_subjects=10, seed=1, body_mass_kg=(72.8, 5.7)))
    mean, sd = res["distribution"]["forearm_hand_kg"]
    assert FOREARM_HAND_PER_BODY_MASS == pytest.approx(0.0223)
    assert mean == pytest.approx(0.0223 * 72.8) and sd == pytest.approx(0.0223 * 5.7)
    with pytest.raises(InputError, match="not both"):
        PopulationOptions(forearm_hand_kg=(1.7, 0.1), body_mass_kg=(72.8, 5.7))
