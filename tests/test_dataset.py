"""Test-response files, WebPlotDigitizer exports, corridors and the paper's tables (issue 4, items 1, 3, 5)."""

from pathlib import Path

import numpy as np
import pytest

from jaxelbow.formats import dataset
from jaxelbow.cli import main
from jaxelbow.formats.dataset import (CORRIDOR_COLUMNS, RESPONSE_COLUMNS, ResponseSet, condition_corridors, read_corridors,
                              read_responses, read_webplotdigitizer, write_corridors, write_responses)
from jaxelbow.errors import InputError
from jaxelbow.models.elbow.presets import CONDITIONS, PAPER_INTRA_SUBJECT_CORA_MEAN

DATA = Path(__file__).resolve().parent.parent / "data"
VV = DATA / "virtual_volunteers"

GOOD = """# a comment
subject,condition,trial,time_s,hand_y_mm
1,open_eye_tensed,1,0.0,0.0
1,open_eye_tensed,1,0.033,-5.5
2,open_eye_tensed,1,0.01,1.0
1,open_eye_tensed,1,0.066,-12.25
2,open_eye_tensed,1,0.05,-3.0
"""


def write(tmp_path, text, name="r.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_reads_the_tidy_format_each_trial_on_its_own_time_base(tmp_path):
    rs = read_responses(write(tmp_path, GOOD))
    assert rs.subjects() == [1, 2] and rs.conditions() == ["open_eye_tensed"] and rs.trials(1, "open_eye_tensed") == [1]
    t, y = rs[(1, "open_eye_tensed", 1)]
    np.testing.assert_allclose(t, [0.0, 0.033, 0.066])
    np.testing.assert_allclose(y, [0.0, -0.0055, -0.01225])  # metres inside
    assert len(rs.traces("open_eye_tensed")) == 2


def test_round_trip(tmp_path):
    rs = read_responses(write(tmp_path, GOOD))
    out = tmp_path / "out.csv"
    write_responses(out, rs, comments=["SYNTHETIC test"])
    text = out.read_text()
    assert text.startswith("# SYNTHETIC test\n") and ",".join(RESPONSE_COLUMNS) in text
    back = read_responses(out)
    assert list(back) == list(rs)
    for k in rs:
        np.testing.assert_allclose(back[k][0], rs[k][0])
        np.testing.assert_allclose(back[k][1], rs[k][1], atol=1e-9)


@pytest.mark.parametrize("text, match", [
    (GOOD.replace("2,open_eye_tensed,1,0.05", "2,eyes_shut,1,0.05"), r"r\.csv:7: unknown condition 'eyes_shut'"),
    (GOOD.replace("0.066,-12.25", "0.020,-12.25"), r"r\.csv:6: time 0\.02 s is not after"),
    (GOOD.replace("0.066,-12.25", "0.033,-12.25"), r"r\.csv:6: duplicate time"),
    (GOOD.replace("trial,time_s", "run,time_s"), r"r\.csv:2: missing column\(s\) trial"),
    (GOOD.replace("-5.5", "abc"), r"r\.csv:4: column hand_y_mm is not a number"),
    (GOOD.replace("-5.5", "nan"), r"r\.csv:4: column hand_y_mm is not finite"),
    (GOOD.replace("2,open_eye_tensed,1,0.01", "x,open_eye_tensed,1,0.01"), r"r\.csv:5: column subject is not an integer"),
    (GOOD.replace("1,open_eye_tensed,1,0.033,-5.5", "1,open_eye_tensed,1,0.033"), r"r\.csv:4: 4 fields"),
    ("subject,condition,trial,time_s,hand_y_mm\n", "no data rows"),
])
def test_bad_files_name_file_and_line(tmp_path, text, match):
    with pytest.raises(InputError, match=match):
        read_responses(write(tmp_path, text))


def test_missing_file():
    with pytest.raises(InputError, match="not found"):
        read_responses("/nonexistent/r.csv")


WPD = """S1 trial 1,,S1 trial 2,,ignored,
X,Y,X,Y,X,Y
0,0,10,-1,0,0
100,-20,0,0,1,1
50,-8,200,-40,,
,,100,-18,,
"""


def test_webplotdigitizer_export(tmp_path):
    p = write(tmp_path, WPD, "wpd.csv")
    mapping = {"S1 trial 1": (1, "open_eye_relaxed", 1), "S1 trial 2": (1, "open_eye_relaxed", 2)}
    rs = read_webplotdigitizer(p, mapping, x_unit="ms", y_unit="mm", ignore_unmapped=True)
    t, y = rs[(1, "open_eye_relaxed", 1)]
    np.testing.assert_allclose(t, [0.0, 0.05, 0.1])  # sorted by X, ms -> s
    np.testing.assert_allclose(y, [0.0, -0.008, -0.02])  # mm -> m
    t2, _ = rs[(1, "open_eye_relaxed", 2)]
    np.testing.assert_allclose(t2, [0.0, 0.01, 0.1, 0.2])
    cm = read_webplotdigitizer(p, mapping, x_unit="s", y_unit="cm", ignore_unmapped=True)
    np.testing.assert_allclose(cm[(1, "open_eye_relaxed", 1)][1], [0.0, -0.08, -0.2])


def test_webplotdigitizer_errors(tmp_path):
    p = write(tmp_path, WPD, "wpd.csv")
    m = {"S1 trial 1": (1, "open_eye_relaxed", 1)}
    with pytest.raises(InputError, match="have no mapping"):
        read_webplotdigitizer(p, m)
    with pytest.raises(InputError, match="not in the file"):
        read_webplotdigitizer(p, {"S9": (9, "open_eye_relaxed", 1)}, ignore_unmapped=True)
    with pytest.raises(InputError, match=r"wpd\.csv:5 \(dataset 'S1 trial 1'\): time 0\.05 s is not after"):
        read_webplotdigitizer(p, m, sort=False, ignore_unmapped=True)
    with pytest.raises(InputError, match="unknown condition"):
        read_webplotdigitizer(p, {"S1 trial 1": (1, "tensed", 1)}, ignore_unmapped=True)
    with pytest.raises(InputError, match="x_unit"):
        read_webplotdigitizer(p, m, x_unit="min")
    bad = write(tmp_path, WPD.replace("X,Y,X,Y", "X,Y,T,Y"), "bad.csv")
    with pytest.raises(InputError, match=r"bad\.csv:2: dataset 'S1 trial 2'.*X,Y"):
        read_webplotdigitizer(bad, m, ignore_unmapped=True)
    bad = write(tmp_path, WPD.replace("50,-8", "50,oops"), "bad2.csv")
    with pytest.raises(InputError, match=r"bad2\.csv:5: .*not a number"):
        read_webplotdigitizer(bad, m, ignore_unmapped=True)


def _small_set():
    """Two subjects x two trials of linear traces on different time bases: closed-form corridors."""
    c = "closed_eye_tensed"
    ta, tb = np.linspace(-0.1, 1.2, 14), np.linspace(0.0, 1.0, 6)
    return ResponseSet.from_traces({
        (1, c, 1): (ta, 1.0 * ta), (1, c, 2): (tb, 3.0 * tb),  # subject 1 mean: 2 t
        (2, c, 1): (tb, 4.0 * tb), (2, c, 2): (ta, 8.0 * ta),  # subject 2 mean: 6 t
    })


def test_corridors_hand_computed_subject_means_first():
    corr, n = condition_corridors(_small_set(), grid_dt=0.25)["closed_eye_tensed"]
    t = np.array([0.0, 0.25, 0.5, 0.75, 1.0])  # the record window cut to the common range [0, 1]
    np.testing.assert_allclose(corr.time, t)
    assert n == 2
    # over subject means 2t and 6t: mean 4t, sample SD sqrt(((2t)^2 + (2t)^2) / 1) = 2 sqrt(2) t
    sd = 2 * np.sqrt(2) * t
    np.testing.assert_allclose(corr.mean, 4 * t, atol=1e-12)
    np.testing.assert_allclose(corr.sd, sd, atol=1e-12)
    np.testing.assert_allclose(corr.inner_lower, 4 * t - sd, atol=1e-12)
    np.testing.assert_allclose(corr.outer_upper, 4 * t + 2 * sd, atol=1e-12)


def test_corridors_pooled_trials():
    corr, n = condition_corridors(_small_set(), grid_dt=0.5, average_trials=False)["closed_eye_tensed"]
    assert n == 4
    t = corr.time
    slopes = np.array([1.0, 3.0, 4.0, 8.0])
    np.testing.assert_allclose(corr.mean, slopes.mean() * t, atol=1e-12)
    np.testing.assert_allclose(corr.sd, slopes.std(ddof=1) * t, atol=1e-12)


def test_corridors_never_extrapolate():
    with pytest.raises(InputError, match="extrapolate"):
        condition_corridors(_small_set(), t_end=1.1)
    with pytest.raises(InputError, match="extrapolate"):
        condition_corridors(_small_set(), t_start=-0.05)
    corr, _ = condition_corridors(_small_set(), grid_dt=0.1, t_start=0.2, t_end=0.6)["closed_eye_tensed"]
    np.testing.assert_allclose(corr.time, [0.2, 0.3, 0.4, 0.5, 0.6])
    with pytest.raises(InputError, match="at least 2"):
        condition_corridors(_small_set().subset(subjects=[1]))


def test_corridor_csv_round_trip(tmp_path):
    cors = condition_corridors(_small_set(), grid_dt=0.25)
    p = tmp_path / "c.csv"
    write_corridors(p, cors)
    assert p.read_text().splitlines()[0] == ",".join(CORRIDOR_COLUMNS)
    back = read_corridors(p, with_counts=True)
    corr, n = back["closed_eye_tensed"]
    assert n == 2
    ref = cors["closed_eye_tensed"][0]
    for f in ("time", "mean", "sd", "inner_lower", "inner_upper", "outer_lower", "outer_upper"):
        np.testing.assert_allclose(getattr(corr, f), getattr(ref, f), atol=1e-7)
    plain = read_corridors(p)["closed_eye_tensed"]
    np.testing.assert_allclose(plain.mean, ref.mean, atol=1e-7)


def test_bad_corridor_files(tmp_path):
    head = ",".join(CORRIDOR_COLUMNS) + "\n"
    with pytest.raises(InputError, match=r"c\.csv:1: missing column\(s\) n_traces"):
        read_corridors(write(tmp_path, head.replace(",n_traces", ""), "c.csv"))
    row = "open_eye_tensed,{t},-1,0.5,-1.5,-0.5,-2,0,5\n"
    with pytest.raises(InputError, match=r"c\.csv:3 \(open_eye_tensed\): duplicate time"):
        read_corridors(write(tmp_path, head + row.format(t=0) + row.format(t=0), "c.csv"))
    with pytest.raises(InputError, match=r"c\.csv:3: .*must nest"):
        read_corridors(write(tmp_path, head + row.format(t=0) + "open_eye_tensed,1,-1,0.5,-0.5,-1.5,-2,0,5\n", "c.csv"))
    with pytest.raises(InputError, match=r"c\.csv:2: unknown condition"):
        read_corridors(write(tmp_path, head + row.format(t=0).replace("open_eye_tensed", "x"), "c.csv"))


def test_corridors_command_reproduces_the_shipped_file(tmp_path, capsys):
    out = tmp_path / "c.csv"
    assert main(["corridors", "--data", str(VV), "--out", str(out)]) == 0
    assert out.read_text() == (VV / "corridors_SYNTHETIC.csv").read_text()
    text = capsys.readouterr().out
    assert "SYNTHETIC" in text and "0.0000..1.0000 s" in text
    assert main(["corridors", "--data", str(tmp_path)]) == 2  # no responses*.csv there


def test_shipped_corridors_cover_the_record():
    cors = read_corridors(VV / "corridors_SYNTHETIC.csv", with_counts=True)
    assert list(cors) == list(CONDITIONS)
    for corr, n in cors.values():
        assert n == 5 and corr.time[0] == 0.0 and corr.time[-1] == pytest.approx(1.0) and corr.time.size == 1001


def test_paper_tables_are_the_presets(tmp_path):
    written = dataset.write_paper_tables(tmp_path)
    for p in written:
        assert p.read_text() == (DATA / p.name).read_text(), f"data/{p.name} is stale: rerun write_paper_tables"
    rows = dataset.paper_table2_rows()
    means = {c: v for s, c, v in rows if s == "mean"}
    assert means == dict(PAPER_INTRA_SUBJECT_CORA_MEAN)
    per = {c: np.mean([v for s, cc, v in rows if isinstance(s, int) and cc == c]) for c in CONDITIONS}
    for c in CONDITIONS[1:]:  # the printed open_eye_tensed mean disagrees with its column (documented)
        assert per[c] == pytest.approx(means[c], abs=6e-4)
    t3 = {(r[0], r[2]): r for r in dataset.paper_table3_rows()}
    assert t3[("kp", "open_eye_relaxed")][3:7] == [80.0, 0.35, "kN*m/rad", 28.0]
    assert t3[("latency", "closed_eye_tensed")][3] == 30.0 and t3[("latency", "closed_eye_tensed")][6] == 0.03
