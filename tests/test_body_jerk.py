"""The elbow jerk test on the whole body reproduces the 1-DOF elbow model (docs/body.md, elbow-jerk).

The average subject of the study (1.72 m, 76.86 kg: forearm + hand 1.714 kg, the elbow model's
default) in all four conditions, one compiled batch each side, float64: peak and final hand drop
within 1 mm, peak time within 5 ms (`benchmarks/body_checks.py` prints the differences).
"""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxelbow.models.body.anthropometry import BodySubject
from jaxelbow.models.body.jerk import simulate_jerk, summarize_jerk
from jaxelbow.models.elbow.params import ElbowParams
from jaxelbow.models.elbow.presets import CONDITIONS, preset
from jaxelbow.models.elbow.rollout import simulate, summarize_trajectory
from jaxelbow.errors import InputError

AVERAGE = BodySubject(1.72, 76.86, 0.0)


@pytest.fixture(scope="module")
def both():
    with jax.enable_x64(True):
        sets = ElbowParams(*(jnp.asarray([float(getattr(preset(c), f)) for c in CONDITIONS], jnp.float64)
                             for f in ElbowParams._fields))
        body = simulate_jerk(sets, AVERAGE)
        body = type(body)(*(np.asarray(x) for x in body))
        elbow = summarize_trajectory(simulate(sets))
        elbow = [np.asarray(x) for x in elbow]
    return body, elbow


def test_whole_body_elbow_reproduces_the_elbow_model_in_all_four_conditions(both):
    body, (peak, peak_t, final) = both
    for i, c in enumerate(CONDITIONS):
        one = type(body)(body.time, *(x[i] for x in body[1:]))
        s = summarize_jerk(one)
        assert abs(s["peak_mm"] - peak[i] * 1e3) < 1.0, (c, s, peak[i])
        assert abs(s["final_mm"] - final[i] * 1e3) < 1.0, (c, s, final[i])
        assert abs(s["peak_time_ms"] - peak_t[i] * 1e3) <= 5.0, (c, s, peak_t[i])
        assert s["peak_mm"] < -40  # the hand really drops (50-200 mm in the paper's conditions)
    assert body.hand_y.dtype == np.float64


def test_holding_torque_is_the_elbow_models():
    """MuJoCo's inverse dynamics of the locked whole body at rest, less the string's pull on the jerk
    mass, equals the elbow model's analytic τ₀ = g (m_f r_f + m_h r_h + m_s r_h)."""
    from jaxelbow.models.body.jerk import jerk_plant
    from jaxelbow.models.body.scenario import load_scenario
    from jaxelbow.models.elbow.anthropometry import AVERAGE_SUBJECT
    from jaxelbow.models.elbow.dynamics import build_plant
    from jaxelbow.models.elbow.protocol import Protocol

    with jax.enable_x64(True):
        elbow = float(build_plant(AVERAGE_SUBJECT, Protocol()).hold_torque)
    body = jerk_plant(AVERAGE, load_scenario("elbow-jerk").elbow_jerk).hold_torque
    assert abs(body - elbow) < 1e-3 * elbow, (body, elbow)


def test_command_line_prints_the_elbow_keys(capsys):
    from jaxelbow.cli import main

    assert main(["body", "simulate", "--scenario", "elbow-jerk", "--condition", "closed_eye_relaxed",
                 "--height-m", "1.72", "--body-mass-kg", "76.86", "--json"]) == 0
    body = json.loads(capsys.readouterr().out)
    assert main(["simulate", "--condition", "closed_eye_relaxed", "--json"]) == 0
    elbow = json.loads(capsys.readouterr().out)
    assert set(body) == set(elbow) == {"peak_mm", "peak_time_ms", "final_mm"}
    assert abs(body["peak_mm"] - elbow["peak_mm"]) < 1.0 and abs(body["peak_time_ms"] - elbow["peak_time_ms"]) <= 5


@pytest.mark.parametrize("argv, needle", [
    (["--condition", "relaxed"], "'relaxed' for elbow-jerk"),
    (["--belt", "pretensioned"], "--belt does not apply"),
    (["--aware"], "--aware does not apply"),
])
def test_command_line_refuses_vehicle_options(argv, needle, capsys):
    from jaxelbow.cli import main

    assert main(["body", "simulate", "--scenario", "elbow-jerk", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


def test_library_bad_input():
    with pytest.raises(InputError, match="not an elbow jerk test"):
        simulate_jerk(scenario="braking")
    with pytest.raises(InputError, match="latency=0.5 s exceeds the protocol's max_latency=0.2 s"):
        simulate_jerk(preset("open_eye_tensed")._replace(latency=0.5))
