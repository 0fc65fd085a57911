"""The whole body through the model interface: test-trace files, references, and the fit command's input checks.

(The fit itself compiles a gradient through MJX for minutes; its recovery on synthetic data is
what ``jaxelbow body fit`` prints beside the generating values, docs/body.md; not re-run here.)
"""

import numpy as np
import pytest

from jaxelbow.body.data import read_body_traces, write_body_traces
from jaxelbow.body.model import BODY, BODY_BOUNDS, BODY_CHANNELS
from jaxelbow.body.rollout import BodyProtocol
from jaxelbow.errors import InputError
from jaxelbow.model import check_model, get_model
from jaxelbow.reference import reference_from_traces


def test_body_is_a_model():
    check_model(BODY)
    assert get_model("body") is BODY
    assert set(BODY.fit_params) == set(BODY_BOUNDS) and set(BODY.default_free) <= set(BODY.fit_params)
    for c in BODY.conditions:
        p = BODY.preset(c)
        for name in BODY.fit_params:  # every preset lies inside its bounds
            lo, hi = BODY_BOUNDS[name]
            assert lo <= float(getattr(p, name)) <= hi, (c, name)
    with pytest.raises(InputError, match="pre-tensioned belt is not supported"):
        BODY.validate(BODY.preset("relaxed_unaware"), BodyProtocol(belt="pretensioned"))


def test_traces_round_trip_and_units(tmp_path):
    t = np.linspace(0.0, 0.5, 16)
    traces = {"relaxed_unaware": {"head_x": (t, 0.1 * t), "head_pitch": (t, 0.5 * t)}}
    path = tmp_path / "traces.csv"
    write_body_traces(path, traces, comment="test")
    back = read_body_traces(path)
    for ch in ("head_x", "head_pitch"):
        assert np.allclose(back["relaxed_unaware"][ch][1], traces["relaxed_unaware"][ch][1], rtol=1e-7)
    mm = tmp_path / "mm.csv"
    mm.write_text("condition,channel,unit,time_s,value\nrelaxed_unaware,head_x,mm,0,0\nrelaxed_unaware,head_x,mm,0.1,50\n"
                  "relaxed_unaware,head_pitch,deg,0,0\nrelaxed_unaware,head_pitch,deg,0.1,90\n")
    got = read_body_traces(mm)["relaxed_unaware"]
    assert got["head_x"][1][1] == pytest.approx(0.05) and got["head_pitch"][1][1] == pytest.approx(np.pi / 2)
    ref = reference_from_traces("relaxed_unaware", got, BodyProtocol(), weights={"head_x": 2.0})
    assert ref.channel_names == ("head_x", "head_pitch") and ref.channel("head_x").weight == 2.0
    assert ref.i0 == 0 and ref.i1 == 101 and np.isclose(ref.channel("head_x").mean[-1], 0.05)


@pytest.mark.parametrize("text, match", [
    ("condition,channel,time_s,value\n", "missing column(s) unit"),
    ("condition,channel,unit,time_s,value\nrelaxed_unaware,neck_x,m,0,0\n", "unknown channel 'neck_x'"),
    ("condition,channel,unit,time_s,value\nrelaxed_unaware,head_x,in,0,0\n", "unit 'in' for head_x"),
    ("condition,channel,unit,time_s,value\nrelaxed_unaware,head_x,m,0,0\nrelaxed_unaware,head_x,m,0,1\n",
     "time_s=0.0 is not after 0.0"),
    ("condition,channel,unit,time_s,value\nrelaxed_unaware,head_x,m,0,nan\n", "value='nan' is not finite"),
])
def test_trace_file_errors(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=match.replace("(", r"\(").replace(")", r"\)")):
        read_body_traces(path)


@pytest.mark.parametrize("argv, needle", [
    (["--channels", "head_x,neck_x"], "unknown channel 'neck_x'"),
    (["--free", "kp_wrist"], "unknown parameter 'kp_wrist'"),
    (["--condition", "tense"], "unknown condition 'tense'"),
    (["--weights", "t1_x=2", "--channels", "head_x"], "--weights t1_x: not one of the --channels"),
    (["--duration-s", "0.01"], "--duration-s 0.01"),
    (["--data", "missing.csv"], "missing.csv"),
])
def test_fit_command_bad_input_is_one_line(argv, needle, tmp_path, capsys):
    from jaxelbow.cli import main

    assert main(["body", "fit", "--out", str(tmp_path / "o"), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not (tmp_path / "o" / "fit.json").exists()


def test_channels_are_documented():
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "channels.md").read_text()
    for ch in BODY_CHANNELS:
        assert f"`{ch}" in text, ch
