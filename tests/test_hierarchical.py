"""The hierarchical inter-subject fit (issue 11 §4): recovery on data from the population model itself,
shrinkage of what a subject's own data do not determine, bad input."""

import pytest

from jaxelbow.models.elbow.anthropometry import AVERAGE_SUBJECT
from jaxelbow.models.elbow.model import ELBOW
from jaxelbow.errors import InputError
from jaxelbow.fit import fit, make_structure
from jaxelbow.fit.hierarchical import hierarchical_fit, population_volunteers
from jaxelbow.reference import references_from_responses

CONDS = ("closed_eye_tensed", "closed_eye_relaxed")
#: the generating population: medians and spreads (in the fit's unconstrained coordinate u)
MEAN = {"k": 2.0, "c_tensed": 1.5, "c_ext_relaxed": 0.5, "kp_closed": 50.0, "ki": 15.0,
        "relaxed_gain_factor": 0.35, "latency_closed": 0.03}
SPREAD = {"kp_closed": 0.3, "relaxed_gain_factor": 0.3, "latency_closed": 0.3, "c_tensed": 0.3}


@pytest.fixture(scope="module")
def population():
    data, truth = population_volunteers(MEAN, SPREAD, n_subjects=30, seed=4, conditions=CONDS)
    refs = references_from_responses(data, ELBOW.default_protocol)
    st = make_structure(ELBOW, "paper", CONDS)
    pooled = fit(refs, st, starts=4, max_steps=60, seed=0, progress=False)
    subjects = {s: AVERAGE_SUBJECT for s in truth}
    h = hierarchical_fit(pooled, data, refs, subjects, progress=False)
    return h, truth


def test_population_means_and_spreads_are_recovered(population):
    h, truth = population
    assert h.converged and len(h.subjects) == 30
    for k, v in MEAN.items():
        assert k not in h.mean_undetermined, k
        lo, hi = h.mean_interval[k]
        assert lo <= v <= hi, (k, v, h.mean[k], (lo, hi))
    for k, tau in SPREAD.items():
        lo, hi = h.spread_interval_u[k]
        assert lo <= tau <= hi, (k, tau, h.spread_u[k], (lo, hi))
        assert k not in h.undetermined
    # people do not differ in stiffness, relaxed damping or K_i here, and the data cannot say that
    # they do not: the spreads are flagged
    assert set(h.spread_undetermined) == {"k", "c_ext_relaxed", "ki"}
    assert all(h.spread_interval_u[k][1] is None for k in h.spread_undetermined)


def test_shrinks_what_a_subject_does_not_determine(population):
    """K_p and the relaxed factor of each subject are well determined by its own traces: hierarchical
    and independent estimates spread alike. Stiffness, relaxed extension damping and K_i, which the
    generating population holds equal for everyone and each subject's data pin down poorly, are
    pulled to the population median."""
    h, _ = population
    for k in ("kp_closed", "relaxed_gain_factor"):
        assert h.hierarchical_spread_u[k] == pytest.approx(h.independent_spread_u[k], rel=0.25), k
    for k in ("k", "c_ext_relaxed", "ki"):
        assert h.hierarchical_spread_u[k] < 0.5 * h.independent_spread_u[k], k


def test_one_subject_is_refused(tmp_path, capsys):
    from jaxelbow.cli import main
    from jaxelbow.formats.dataset import ResponseSet, write_responses

    data, _ = population_volunteers(MEAN, {}, n_subjects=2, seed=1, conditions=CONDS)
    refs = references_from_responses(data, ELBOW.default_protocol)
    one = ResponseSet.from_traces({k: v for k, v in data.items() if k[0] == 1}, "<one subject>")
    st = make_structure(ELBOW, "paper", CONDS)
    pooled = fit(refs, st, starts=1, max_steps=1, progress=False)
    with pytest.raises(InputError, match="at least 2 subjects"):
        hierarchical_fit(pooled, one, refs, {1: AVERAGE_SUBJECT}, progress=False)
    for bad in (0.0, -1e-5, float("nan"), True):
        with pytest.raises(InputError, match=r"tol=.* must be a positive number"):
            hierarchical_fit(pooled, data, refs, {1: AVERAGE_SUBJECT, 2: AVERAGE_SUBJECT}, tol=bad, progress=False)
    write_responses(tmp_path / "one_SYNTHETIC.csv", one)
    rc = main(["population", "--fit", "--reference", str(tmp_path / "one_SYNTHETIC.csv"), "--out", str(tmp_path / "o")])
    assert rc == 2 and "at least 2 subjects" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()



def test_a_failed_extrapolation_falls_back_and_a_failed_em_step_is_one_error(monkeypatch):
    """SQUAREM's fallback: when an extrapolated EM step fails (here the first by a singular precision,
    the second by a non-finite one), the fit goes on from the second plain step and counts it; when
    every EM step fails, one InputError, not a traceback."""
    import numpy as np

    import jaxelbow.fit.hierarchical as hmod

    data, _ = population_volunteers(MEAN, {"kp_closed": 0.3}, n_subjects=3, seed=2, conditions=CONDS)
    refs = references_from_responses(data, ELBOW.default_protocol)
    st = make_structure(ELBOW, "paper", CONDS)
    pooled = fit(refs, st, starts=1, max_steps=1, progress=False)
    subjects = {s: AVERAGE_SUBJECT for s in (1, 2, 3)}
    real, calls = hmod._inverse_batch, []

    def inv(H):  # the 3rd call (the first extrapolated step) raises, the 6th (the second) gives NaN
        calls.append(1)
        if len(calls) == 3:
            raise np.linalg.LinAlgError("singular (test)")
        return real(H) * (np.nan if len(calls) == 6 else 1.0)

    monkeypatch.setattr(hmod, "_inverse_batch", inv)
    h = hierarchical_fit(pooled, data, refs, subjects, max_iter=8, progress=False)
    assert len(calls) >= 6 and h.extrapolations_rejected == 2
    assert all(np.isfinite(v) for v in h.mean.values()) and all(np.isfinite(h.tau_u))
    assert h.to_dict()["extrapolations_rejected"] == 2

    def always(H):
        raise np.linalg.LinAlgError("singular (test)")

    monkeypatch.setattr(hmod, "_inverse_batch", always)
    with pytest.raises(InputError, match="EM step failed"):
        hierarchical_fit(pooled, data, refs, subjects, max_iter=6, progress=False)
