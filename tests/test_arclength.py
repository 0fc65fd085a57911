"""ARCGen arc-length corridors (jaxelbow/arclength.py) and `jaxelbow corridors --method arcgen`."""

import sys

import numpy as np
import pytest

from jaxelbow.formats.dataset import ResponseSet, condition_corridors, write_responses
from jaxelbow.errors import InputError

T = np.arange(0.0, 0.6, 0.01)


def _responses():
    traces = {}
    for s, (amp, tp) in enumerate(((0.05, 0.25), (0.06, 0.28), (0.045, 0.22), (0.055, 0.3)), 1):
        for tr in (1, 2):
            a = amp * (1 + 0.03 * tr)
            traces[(s, "open_eye_tensed", tr)] = (T, -a * np.sin(np.pi * np.clip(T / (2 * tp), 0, 1)) * np.exp(-T))
    return ResponseSet.from_traces(traces)


def test_arc_corridors_bracket_the_time_based_mean():
    pytest.importorskip("arcgen")
    from jaxelbow.arclength import arcgen_corridors

    r = _responses()
    a = arcgen_corridors(r, n_points=60, resolution=60, grid_dt=0.01)["open_eye_tensed"]
    assert a.n_signals == 4 and a.average.shape == (60, 2)
    mean = condition_corridors(r, grid_dt=0.01)["open_eye_tensed"][0]
    # the arc-length average follows the time-based mean closely for these aligned curves
    y = np.interp(a.average[:, 0], np.asarray(mean.time), np.asarray(mean.mean))
    assert np.max(np.abs(a.average[:, 1] - y)) < 0.1 * 0.06
    # at the peak the 1 SD sides lie on either side of the average, inside the 2 SD sides
    i = int(np.argmin(a.average[:, 1]))
    t_pk, y_pk = a.average[i]

    def at(side):  # the side's value nearest the peak's time
        return side[np.argmin(np.abs(side[:, 0] - t_pk)), 1]

    inner = sorted(at(s) for s in a.inner)
    outer = sorted(at(s) for s in a.outer)
    assert outer[0] < inner[0] < y_pk < inner[1] < outer[1]


def test_corridors_command_arcgen_writes_both_and_refuses_bad_options(tmp_path, capsys):
    pytest.importorskip("arcgen")
    from jaxelbow.cli import main

    write_responses(tmp_path / "responses.csv", _responses())
    out = tmp_path / "c.csv"
    arc = tmp_path / "corridors_arcgen.csv"  # not named: it goes beside --out, not into the current folder
    rc = main(["corridors", "--data", str(tmp_path / "responses.csv"), "--out", str(out), "--method", "arcgen",
               "--arc-points", "40", "--arc-resolution", "40", "--grid-dt", "0.01",
               "--plot", str(tmp_path / "both.png")])
    assert rc == 0, capsys.readouterr().err
    import pandas as pd

    df = pd.read_csv(arc, comment="#")
    assert list(df.columns) == ["condition", "curve", "point", "time_s", "hand_y_mm"]
    assert set(df["curve"]) == {"average", "inner_a", "inner_b", "outer_a", "outer_b"}
    assert (df["curve"] == "average").sum() == 40 and out.exists() and (tmp_path / "both.png").stat().st_size > 10_000
    capsys.readouterr()
    assert main(["corridors", "--data", str(tmp_path), "--out", str(tmp_path / "x.csv"), "--arc-out",
                 str(tmp_path / "y.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--arc-out needs --method arcgen" in err[0]


def test_missing_arcgen_is_one_line(monkeypatch, tmp_path, capsys):
    from jaxelbow.cli import main

    monkeypatch.setitem(sys.modules, "arcgen", None)  # import arcgen now raises ImportError
    write_responses(tmp_path / "responses.csv", _responses())
    assert main(["corridors", "--data", str(tmp_path), "--out", str(tmp_path / "c.csv"), "--method", "arcgen"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'jaxelbow[arcgen]'" in err[0]
    assert not (tmp_path / "c.csv").exists()
    from jaxelbow.arclength import arcgen_corridors

    with pytest.raises(InputError, match="optional ARCGen package"):
        arcgen_corridors(_responses())
