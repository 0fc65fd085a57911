"""``jaxelbow simulate``: the CSV, the JSON summary, and bad input (one line, exit 2, no file left)."""

import csv
import json

import pytest

from jaxelbow.cli import main
from jaxelbow.models.elbow.export import TRAJECTORY_CSV_COLUMNS as CSV_COLUMNS


def run(argv):
    """main()'s exit status; argparse's own usage errors exit through SystemExit."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def test_csv_json_and_figure(tmp_path, capsys):
    out, fig = tmp_path / "traj.csv", tmp_path / "fig.png"
    assert main(["simulate", "--condition", "closed_eye_relaxed", "--out", str(out), "--plot", str(fig), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert set(summary) == {"peak_mm", "peak_time_ms", "final_mm"}
    assert summary["peak_mm"] == pytest.approx(-202.79, abs=0.25)  # docs/model.md §6
    rows = list(csv.reader(out.open()))
    assert rows[0] == list(CSV_COLUMNS) and {"time_s", "angle_rad", "hand_y_mm"} <= set(rows[0])
    assert len(rows) == 1 + 1001
    y = [float(r[rows[0].index("hand_y_mm")]) for r in rows[1:]]
    assert min(y) == pytest.approx(summary["peak_mm"], abs=1e-6)
    assert fig.stat().st_size > 10_000


def test_overrides_and_subject(capsys):
    assert main(["simulate", "--condition", "open_eye_tensed", "--set", "kp=40", "--json"]) == 0
    soft = json.loads(capsys.readouterr().out)["peak_mm"]
    assert main(["simulate", "--condition", "open_eye_tensed", "--subject", "3", "--json"]) == 0
    tall = json.loads(capsys.readouterr().out)["peak_mm"]
    assert soft < -54.85 - 10  # half the gain: a much larger drop
    assert tall != pytest.approx(-54.85, abs=0.01)  # subject 3 (179 cm) differs from the average subject


@pytest.mark.parametrize(
    "args, message",
    [
        (["--condition", "eyes_shut"], "invalid choice: 'eyes_shut'"),
        (["--condition", "open_eye_tensed", "--set", "gain=3"], "unknown parameter 'gain'"),
        (["--condition", "open_eye_tensed", "--set", "kp=abc"], "--set kp='abc' is not a number"),
        (["--condition", "open_eye_tensed", "--set", "kp=-3"], "kp=-3.0 must be finite and >= 0"),
        (["--condition", "open_eye_tensed", "--set", "latency=0.5"], "latency=0.5 s exceeds"),
        (["--condition", "open_eye_tensed", "--protocol", "dt=0.0003"], "does not divide output_dt"),
        (["--condition", "open_eye_tensed", "--subject", "9"], "--subject 9 is not in the subjects file"),
        (["--condition", "open_eye_tensed", "--subjects-file", "/nonexistent.csv"], "not found"),
        (["--condition", "open_eye_tensed", "--plot", "fig.xyz"], "unsupported figure format 'xyz'"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_no_file(tmp_path, capsys, args, message):
    out = tmp_path / "traj.csv"
    assert run(["simulate", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()
