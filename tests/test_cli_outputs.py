"""Command outputs: an unwritable output is refused before any work (one line, exit 2, nothing
written), defaults never land in the shipped data or an input folder, named outputs are replaced
atomically, progress displays suit logs, and the small output formats (fit table, JSON times,
help units, sweep --list / shipped names / --resume)."""

from __future__ import annotations

import errno
import io
import json
import os
import re
import shutil
import textwrap
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from jaxelbow import resources
from jaxelbow.cli import main


def run(argv):
    """main()'s exit status; argparse's own exits (usage errors, --help) come through SystemExit."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def snapshot(*roots) -> dict:
    """Every file under ``roots``: (bytes, mtime) — to prove nothing was written or changed."""
    out = {}
    for root in roots:
        root = Path(root)
        files = [root] if root.is_file() else sorted(p for p in root.rglob("*") if p.is_file())
        for p in files:
            out[str(p)] = (p.read_bytes(), p.stat().st_mtime_ns)
    return out


def one_error_line(capsys, *needles) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for n in needles:
        assert str(n) in lines[0], lines[0]
    return lines[0]


TINY_SWEEP = textwrap.dedent("""
    [sweep]
    name = "tiny"
    sampler = "random"
    n = 2
    seed = 1
    chunk_size = 4
    conditions = ["open_eye_tensed"]
    subjects = ["average"]
    [protocol]
    duration = 0.3
    max_latency = 0.1
    [parameters.kp]
    kind = "uniform"
    low = 40
    high = 80
""")


@pytest.fixture
def work(tmp_path, monkeypatch):
    """A scratch cwd holding a regular file ``afile`` (outputs under it cannot be created) and a tiny sweep."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("not a folder\n")
    (tmp_path / "tiny.toml").write_text(TINY_SWEEP)
    return tmp_path


def _under_file_cases():
    data = str(resources.default_dataset())
    return {
        "simulate --out": (["simulate", "--condition", "open_eye_tensed", "--out", "afile/out.csv"], "--out"),
        "simulate --plot": (["simulate", "--condition", "open_eye_tensed", "--plot", "afile/fig.png"], "--plot"),
        "fit --out": (["fit", "--out", "afile/fit_results"], "--out"),
        "fit --out FILE": (["fit", "--out", "afile"], "--out"),
        "select --out": (["select", "--out", "afile/sel"], "--out"),
        "corridors --out": (["corridors", "--data", data, "--out", "afile/c.csv"], "--out"),
        "corridors --plot": (["corridors", "--data", data, "--out", "c.csv", "--plot", "afile/c.png"], "--plot"),
        "population --out": (["population", "--n-subjects", "4", "--out", "afile/pop"], "--out"),
        "synth --out": (["synth", "--out", "afile/vv"], "--out"),
        "sweep --out": (["sweep", "tiny.toml", "--out", "afile/r.parquet"], "--out"),
    }


@pytest.mark.parametrize("case", list(_under_file_cases()))
def test_output_under_a_file_is_refused_before_any_work(work, capsys, case):
    argv, option = _under_file_cases()[case]
    bad = argv[argv.index(option) + 1]
    before = snapshot(work, resources.data_dir(), resources.sweeps_dir())
    t0 = time.perf_counter()
    assert run(argv) == 2
    elapsed = time.perf_counter() - t0
    one_error_line(capsys, option, bad)
    assert snapshot(work, resources.data_dir(), resources.sweeps_dir()) == before
    assert elapsed < 10, f"{case}: refused only after {elapsed:.1f} s (work done first?)"


def test_output_that_is_a_directory_is_refused(work, capsys):
    (work / "d").mkdir()
    assert run(["simulate", "--condition", "open_eye_tensed", "--out", "d"]) == 2
    one_error_line(capsys, "--out", "d", "directory")


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs /proc (a file system nobody can create files in)")
def test_output_on_a_read_only_place_is_refused(work, capsys):
    assert run(["simulate", "--condition", "open_eye_tensed", "--out", "/proc/jaxelbow-test/out.csv"]) == 2
    one_error_line(capsys, "--out", "/proc/jaxelbow-test/out.csv")
    assert not os.path.exists("/proc/jaxelbow-test")


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores folder permissions")
def test_output_in_a_read_only_folder_is_refused(work, capsys):
    ro = work / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert run(["simulate", "--condition", "open_eye_tensed", "--out", str(ro / "out.csv")]) == 2
        one_error_line(capsys, "--out", ro / "out.csv", "not writable")
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


@pytest.mark.parametrize("exc", [PermissionError(errno.EACCES, "Permission denied", "x/out.csv"),
                                 NotADirectoryError(errno.ENOTDIR, "Not a directory", "x/out.csv"),
                                 IsADirectoryError(errno.EISDIR, "Is a directory", "x/out.csv"),
                                 OSError(errno.ENOSPC, "No space left on device", "x/out.csv")])
def test_unexpected_write_oserror_is_one_line_exit_2(work, capsys, monkeypatch, exc):
    import jaxelbow.cli.commands.simulate as sim

    def boom(*a, **k):
        raise exc

    monkeypatch.setattr(sim, "check_output_path", boom)
    assert run(["simulate", "--condition", "open_eye_tensed", "--out", "x/out.csv"]) == 2
    one_error_line(capsys, "x/out.csv", exc.strerror)


def test_named_output_is_replaced_atomically_and_kept_on_bad_input(work, capsys):
    out = work / "traj.csv"
    out.write_text("old\n")
    before = snapshot(out)
    assert run(["simulate", "--condition", "open_eye_tensed", "--set", "kp=abc", "--out", str(out)]) == 2
    one_error_line(capsys, "kp")
    assert snapshot(out) == before  # a refused run leaves the old file alone
    assert run(["simulate", "--condition", "open_eye_tensed", "--out", str(out)]) == 0
    assert out.read_text().startswith("time_s,")
    assert sorted(p.name for p in work.iterdir()) == ["afile", "tiny.toml", "traj.csv"]  # no temp file left


# --------------------------------------------------------------------------- defaults never write into data


def test_corridors_default_goes_to_cwd_not_the_shipped_data(work, capsys):
    shipped = resources.default_dataset()
    before = snapshot(resources.data_dir())
    assert run(["corridors", "--data", str(shipped)]) == 0
    assert snapshot(resources.data_dir()) == before
    assert (work / "corridors.csv").is_file()
    assert "corridors  corridors.csv" in capsys.readouterr().out
    assert run(["corridors", "--out", "default.csv"]) == 0  # without --data: the shipped data, as `fit` reads them
    assert (work / "default.csv").read_text() == (work / "corridors.csv").read_text()


def test_corridors_default_is_refused_inside_the_input_folder(work, capsys, monkeypatch):
    data = work / "mydata"
    data.mkdir()
    src = next(resources.default_dataset().glob("responses*.csv"))
    shutil.copy(src, data / src.name)
    monkeypatch.chdir(data)
    before = snapshot(data)
    assert run(["corridors", "--data", "."]) == 2
    one_error_line(capsys, "--out", "corridors.csv")
    assert snapshot(data) == before
    assert run(["corridors", "--data", ".", "--out", "corridors.csv"]) == 0  # named explicitly: allowed
    assert (data / "corridors.csv").is_file()


def test_sweep_default_out_never_lands_in_the_shipped_sweeps(work, capsys, monkeypatch):
    monkeypatch.chdir(resources.sweeps_dir())
    before = snapshot(resources.sweeps_dir())
    assert run(["sweep", str(work / "tiny.toml")]) == 2
    one_error_line(capsys, "--out", "results.parquet", "shipped")
    assert snapshot(resources.sweeps_dir()) == before


# --------------------------------------------------------------------------- progress


def test_progress_prints_plain_lines_when_not_a_terminal():
    from jaxelbow._io import progress

    buf = io.StringIO()
    bar = progress(total=50, desc="fit", unit="step", enabled=True, file=buf, leave=False)
    for _ in range(50):
        bar.update(1)
        bar.set_postfix(cora="0.9")
    bar.close()
    text = buf.getvalue()
    assert "\r" not in text and "\x1b" not in text
    lines = text.splitlines()
    assert len(lines) == 10 and lines[-1].startswith("fit: 50/50 step (100 %)") and "cora=0.9" in lines[-1]
    stopped = io.StringIO()
    bar = progress(total=100, desc="fit", enabled=True, file=stopped)
    bar.update(3)
    bar.close()  # stopped early: one last line says where
    assert stopped.getvalue().splitlines() == [stopped.getvalue().splitlines()[0]]
    assert stopped.getvalue().startswith("fit: 3/100")
    quiet = io.StringIO()
    assert list(progress(range(5), enabled=False, file=quiet)) == [0, 1, 2, 3, 4]
    assert quiet.getvalue() == ""


def test_progress_is_a_bar_on_a_terminal():
    from tqdm.auto import tqdm

    from jaxelbow._io import progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    bar = progress(total=3, desc="x", file=Tty())
    assert isinstance(bar, tqdm)
    bar.close()


def test_fit_has_no_progress_flag(work, capsys):
    assert run(["fit", "--help"]) == 0
    assert "--no-progress" in capsys.readouterr().out


# --------------------------------------------------------------------------- output formats


def test_fit_table_columns_fit_their_content():
    from jaxelbow.models.elbow.params import PARAM_UNITS
    from jaxelbow.models.elbow.presets import CONDITIONS, PRESETS
    from jaxelbow.fit.report import format_table

    from jaxelbow.models.elbow.model import ELBOW, FIT_PARAMS
    # the free structure's names: PARAM[condition], units from the model
    qs = tuple(SimpleNamespace(name=f"{n}[{c}]", unit=PARAM_UNITS[n], paper=float(getattr(PRESETS[c], n)))
               for n in FIT_PARAMS for c in CONDITIONS)
    st = SimpleNamespace(name="free", quantities=qs, free=tuple(q.name for q in qs[:-1]),
                         model=ELBOW)
    cora = SimpleNamespace(total=0.91, corridor=0.9, phase=0.95, size=0.9, progression=0.88)
    result = SimpleNamespace(structure=st, values={q.name: q.paper for q in st.quantities},
                             params={c: PRESETS[c] for c in CONDITIONS},
                             scores={c: {"cora": cora, "iso18571": SimpleNamespace(overall=0.8)} for c in CONDITIONS})
    text = format_table(result)
    blocks = [b.splitlines() for b in text.split("\n\n")]
    quantities, params = blocks[0], blocks[1]
    assert any("c_ext[open_eye_relaxed]" in ln for ln in quantities)
    def right_edges_aligned(lines, names):
        header = lines[0]
        for n in names:  # every cell of a right-aligned column ends where its header ends
            end = re.search(rf"(?<= ){re.escape(n)}(?= |$)", header).end()
            for ln in lines[1:]:
                assert ln[end - 1] != " " and (len(ln) == end or ln[end] == " "), (n, ln)

    right_edges_aligned(quantities, ["fitted (CORA)", "paper"])
    right_edges_aligned(params, FIT_PARAMS)
    units = params[-1]
    assert units.startswith("(units)")
    for n in FIT_PARAMS:
        assert PARAM_UNITS[n] in units.split()  # not cut off


def test_simulate_json_times_are_on_the_output_grid(work, capsys):
    from jaxelbow.cli.commands._common import grid_decimals

    assert [grid_decimals(x) for x in (1.0, 0.5, 0.25, 2.0, 0.1)] == [0, 1, 2, 0, 1]
    for argv, dec in ((["--condition", "open_eye_tensed", "--set", "kp=64"], 0),  # unrounded: 349.00000000000006
                      (["--condition", "open_eye_tensed", "--protocol", "output_dt=0.0005", "--protocol", "dt=0.0005"], 1)):
        assert run(["simulate", *argv, "--json"]) == 0
        raw = capsys.readouterr().out
        t = json.loads(raw)["peak_time_ms"]
        assert t == round(t, dec)
        text = raw.split('"peak_time_ms": ')[1].split(",")[0]
        assert len(text.split(".")[-1]) <= max(dec, 1), raw


def test_help_states_units_from_the_model(capsys):
    from jaxelbow.models.elbow.params import PARAM_UNITS

    assert run(["simulate", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    for n, u in PARAM_UNITS.items():
        assert f"{n} [{u}]" in text
    for piece in ("static_mass [kg]", "cut_time [s]", "gravity [m/s^2]", "damping_blend [rad/s]",
                  "jerk_mode (attached|force_step)"):
        assert piece in text
    assert run(["fit", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--bound NAME=LO:HI" in text and "kp [N*m/rad]" in text and "latency [s]" in text


def test_sweep_list_names_every_shipped_sweep(capsys):
    assert run(["sweep", "--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    shipped = resources.shipped_sweeps()
    assert len(lines) == len(shipped)
    for line, name in zip(lines, shipped):
        assert line.split()[0] == name and len(line.split()) > 1  # a description follows


def test_sweep_accepts_a_shipped_name_and_its_data_references_resolve(work, capsys):
    from jaxelbow.cli.commands.sweep import resolve_sweep_file
    from jaxelbow.sweep import load_spec

    path = resolve_sweep_file("table3_neighbourhood")
    assert path == resources.shipped_sweep("table3_neighbourhood")
    spec = load_spec(path)
    assert spec.reference is not None and Path(spec.reference.path).exists()
    assert run(["sweep", "no_such_sweep"]) == 2
    one_error_line(capsys, "no_such_sweep", "--list")


def test_sweep_resume_on_a_finished_table_says_so(work, capsys):
    out = work / "r.parquet"
    assert run(["sweep", "tiny.toml", "--out", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    before = snapshot(out)
    assert run(["sweep", "tiny.toml", "--out", str(out), "--resume", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "all 2 rows already done; nothing to run" in text and "status {}" not in text
    assert snapshot(out) == before


@pytest.mark.parametrize("args, needle", [
    (["--candidates", "paper,nope"], "unknown structure 'nope'"),
    (["--candidates", "paper,paper"], "names a structure twice"),
    (["--candidates", " , "], "names no structure"),
    (["--starts", "0"], "--starts 0 must be >= 1"),
    (["--conditions", "eyes_wide"], "unknown condition"),
])
def test_select_bad_input_is_one_line_before_any_work(work, capsys, args, needle):
    t0 = time.perf_counter()
    assert run(["select", "--out", "sel", *args]) == 2
    one_error_line(capsys, needle)
    assert time.perf_counter() - t0 < 10 and not (work / "sel" / "selection.json").exists()


def test_fit_latency_bound_beyond_the_delay_line_is_one_line_in_option_names(work, capsys):
    """The bound check runs before the progress line, and names the options to change, not Python fields."""
    assert run(["fit", "--protocol", "max_latency=0.02", "--out", "f", "--no-progress"]) == 2
    one_error_line(capsys, "lower the bound (on the command line --bound NAME=LO:HI) or raise max_latency "
                           "(--protocol max_latency=S)")
    assert not (work / "f" / "fit.json").exists()


def test_select_writes_its_record_and_table(work, capsys):
    """The one end-to-end run of `jaxelbow select` (tiny budget: one condition, one start, 3 steps):
    selection.json in the shared layout (jaxelbow.fit.selection.selection_record) with the held-out
    split named, and selection.csv with its SYNTHETIC label, a row per candidate."""
    import csv
    import json

    argv = ["select", "--candidates", "paper,free", "--starts", "1", "--steps", "3", "--conditions",
            "closed_eye_tensed", "--out", "sel", "--no-progress"]
    assert run(argv) == 0
    out = capsys.readouterr().out
    assert "held-out" in out and "SYNTHETIC" in out
    doc = json.loads((work / "sel" / "selection.json").read_text())
    assert (doc["schema_version"], doc["model"]) == (2, "elbow")
    assert doc["heldout"] == "fitted to trial 1, scored on trial 2" and doc["no_heldout"] is None
    assert [r["structure"] for r in doc["candidates"]] == ["paper", "free"] and doc["run_time_s"] > 0
    lines = (work / "sel" / "selection.csv").read_text().splitlines()
    assert lines[0].startswith("# scored on SYNTHETIC")
    rows = list(csv.DictReader(lines[1:]))
    assert [r["structure"] for r in rows] == ["paper", "free"] and all(0 < float(r["heldout_cora"]) <= 1 for r in rows)
