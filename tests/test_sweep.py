"""Sweeps: the TOML schema and its bad inputs, the table against the core and the metrics, resume,
non-finite sets, and identical tables serial / 2 devices / Dask LocalCluster (2 worker processes)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from jaxelbow import AVERAGE_SUBJECT, CONDITIONS, InputError, Protocol, preset, simulate
from jaxelbow.sweep import connect_scheduler, load_spec, parse_spec, run_sweep
from jaxelbow.models.elbow.model import ELBOW
from jaxelbow.sweep.runner import param_columns

PARAM_COLUMNS = param_columns(ELBOW)

ROOT = Path(__file__).resolve().parent.parent
CHUNK = 16


@pytest.fixture(scope="module")
def corridors_csv(tmp_path_factory):
    """A corridors CSV built from the presets (average subject), in the dataset layer's format."""
    from jaxelbow.formats.dataset import write_corridors
    from jaxelbow.metrics import Corridor

    path = tmp_path_factory.mktemp("ref") / "corridors.csv"
    t = np.arange(1001) * 1e-3
    out = {}
    for c in CONDITIONS[:2]:
        y = np.asarray(simulate(preset(c), AVERAGE_SUBJECT, save="hand"), float)
        sd = 0.1 * np.abs(y) + 1e-3
        out[c] = (Corridor(t, y, y - sd, y + sd, y - 2 * sd, y + 2 * sd, sd), 5)
    write_corridors(path, out)
    return path


def small_toml(ref: Path, extra: str = "", n: int = 12, params: str | None = None) -> str:
    params = params if params is not None else """
        [parameters.kp]
        kind = "uniform"
        low = 20
        high = 120
        [parameters.c_ext]
        kind = "list"
        values = [0.5, 1.5]
        mode = "absolute"
    """
    return textwrap.dedent(f"""
        [sweep]
        name = "test"
        sampler = "sobol"
        n = {n}
        seed = 3
        chunk_size = {CHUNK}
        conditions = ["open_eye_tensed", "closed_eye_tensed"]
        subjects = ["average", 2]
        [reference]
        corridors = "{ref}"
        """) + textwrap.dedent(params) + textwrap.dedent(extra)


def spec_from(text: str, tmp_path: Path, name: str = "s.toml"):
    f = tmp_path / name
    f.write_text(text)
    return load_spec(f)


# --------------------------------------------------------------------------- schema


def test_shipped_sweep_files_parse():
    files = sorted((ROOT / "sweeps").glob("*.toml"))
    names = {f.stem for f in files}
    assert {"table3_neighbourhood", "gain_damping_latency_10k", "sensitivity"} <= names
    specs = {f.stem: load_spec(f) for f in files}
    assert specs["gain_damping_latency_10k"].n_design == 10_000
    assert {a.name for a in specs["gain_damping_latency_10k"].axes} == {"kp", "c_ext", "latency"}
    assert specs["table3_neighbourhood"].conditions == CONDITIONS
    assert specs["sensitivity"].design == "one_at_a_time"


def test_design_counts_and_modes(corridors_csv, tmp_path):
    spec = spec_from(small_toml(corridors_csv), tmp_path)
    assert spec.n_design == 24 and spec.n_sets == 24 * 2 * 2
    from jaxelbow.sweep.spec import condition_params, design_points

    d = design_points(spec)
    assert set(d) == {"kp", "c_ext"} and d["kp"].min() >= 20 and d["kp"].max() <= 120
    assert np.array_equal(design_points(spec)["kp"], d["kp"])  # seeded
    factor = parse_spec({"sweep": {"conditions": ["open_eye_relaxed"]},
                         "parameters": {"kp": {"kind": "list", "values": [1.0, 2.0], "mode": "factor"},
                                        "latency": {"kind": "list", "values": [0.01], "mode": "offset"}}})
    p = condition_params(factor, "open_eye_relaxed", design_points(factor))
    assert np.allclose(p.kp, [80 * 0.35, 160 * 0.35]) and np.allclose(p.latency, 0.01)
    oat = parse_spec({"sweep": {"design": "one_at_a_time"},
                      "parameters": {"kp": {"kind": "grid", "low": 40, "high": 60, "num": 3},
                                     "ki": {"kind": "list", "values": [5.0, 10.0]}}})
    assert oat.n_design == 5
    p = condition_params(oat, "open_eye_tensed", design_points(oat))
    assert np.allclose(p.kp, [40, 50, 60, 80, 80]) and np.allclose(p.ki, [15, 15, 15, 5, 10])


BAD = {
    "unknown parameter": ({"parameters": {"kq": {"kind": "list", "values": [1.0]}}}, "unknown parameter 'kq'"),
    "unknown key": ({"parameters": {"kp": {"kind": "list", "values": [1.0], "step": 2}}}, "unknown key 'step'"),
    "empty list": ({"parameters": {"kp": {"kind": "list", "values": []}}}, "empty range"),
    "empty grid num": ({"parameters": {"kp": {"kind": "grid", "low": 1, "high": 2, "num": 0}}}, "empty range"),
    "empty grid range": ({"parameters": {"kp": {"kind": "grid", "low": 5, "high": 5, "num": 3}}}, "empty range"),
    "uniform low > high": ({"sweep": {"n": 4}, "parameters": {"kp": {"kind": "uniform", "low": 9, "high": 1}}},
                           "invalid distribution bounds"),
    "loguniform low <= 0": ({"sweep": {"n": 4}, "parameters": {"kp": {"kind": "loguniform", "low": 0, "high": 1}}},
                            "invalid distribution bounds"),
    "negative gain": ({"sweep": {"n": 4}, "parameters": {"kp": {"kind": "uniform", "low": -5, "high": 1}}},
                      "parameter kp=-5.0"),
    "latency too long": ({"parameters": {"latency": {"kind": "list", "values": [0.5]}}}, "latency=0.5"),
    "no n for random": ({"parameters": {"kp": {"kind": "uniform", "low": 1, "high": 2}}}, "n (number of random"),
    "unknown condition": ({"conditions": ["eyes_shut"], "parameters": {"kp": {"kind": "list", "values": [1.0]}}},
                          "unknown condition 'eyes_shut'"),
    "unknown subject": ({"subjects": [9], "parameters": {"kp": {"kind": "list", "values": [1.0]}}}, "subject 9"),
    "a boolean subject": ({"subjects": [True], "parameters": {"kp": {"kind": "list", "values": [1.0]}}},
                          "subject True must be 'average', an integer id in its subjects file, or an inline table"),
    "unknown sampler": ({"sweep": {"sampler": "halton", "n": 2},
                         "parameters": {"kp": {"kind": "uniform", "low": 1, "high": 2}}}, "sampler='halton'"),
    "metrics without reference": ({"parameters": {"kp": {"kind": "list", "values": [1.0]}},
                                   "outputs": {"metrics": ["cora"]}}, "need a [reference]"),
    "unknown protocol field": ({"parameters": {"kp": {"kind": "list", "values": [1.0]}}, "protocol": {"dtt": 1}},
                               "unknown key 'dtt'"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_a_clear_error(case):
    data, msg = BAD[case]
    with pytest.raises(InputError, match=__import__("re").escape(msg)):
        parse_spec(data, source="bad.toml")


def test_reference_not_matching_conditions_fails_before_work(corridors_csv, tmp_path):
    text = small_toml(corridors_csv).replace('conditions = ["open_eye_tensed", "closed_eye_tensed"]',
                                             'conditions = ["open_eye_tensed", "open_eye_relaxed"]')
    spec = spec_from(text, tmp_path)
    out = tmp_path / "r.parquet"
    with pytest.raises(InputError, match="no test data for condition.*open_eye_relaxed"):
        run_sweep(spec, out, progress=False)
    assert not out.exists() and not (tmp_path / "r.parquet.parts").exists()


def test_unreachable_scheduler_is_a_clear_error(corridors_csv, tmp_path):
    t0 = time.perf_counter()
    with pytest.raises(InputError, match="cannot reach the Dask scheduler"):
        connect_scheduler("tcp://127.0.0.1:9", timeout=1.0)
    assert time.perf_counter() - t0 < 15
    from jaxelbow.cli import main

    f = tmp_path / "s.toml"
    f.write_text(small_toml(corridors_csv))
    out = tmp_path / "x.parquet"
    assert main(["sweep", str(f), "--out", str(out), "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1",
                 "--no-progress"]) == 2
    assert not out.exists() and not (tmp_path / "x.parquet.parts").exists()


# --------------------------------------------------------------------------- the table


@pytest.fixture(scope="module")
def serial_table(corridors_csv, tmp_path_factory):
    d = tmp_path_factory.mktemp("serial")
    f = d / "s.toml"
    f.write_text(small_toml(corridors_csv))
    res = run_sweep(load_spec(f), d / "serial.parquet", progress=False)
    return f, res, pd.read_parquet(res.path)


def test_table_columns_and_values_match_core_and_metrics(serial_table, corridors_csv):
    f, res, df = serial_table
    spec = load_spec(f)
    assert len(df) == spec.n_sets == res.n_sets and df.index.name == "set_id"
    assert list(df.index) == list(range(spec.n_sets))
    for col in list(PARAM_COLUMNS.values()) + ["subject", "condition", "peak_mm", "peak_time_ms", "final_mm",
                                               "cora_total", "cora_corridor", "cora_phase", "cora_size",
                                               "cora_progression", "status"]:
        assert col in df.columns, col
    assert (df["status"] == "ok").all()
    # against the public core (float32) and the exact CORA of the metrics layer
    from jaxelbow import ElbowParams, Subject
    from jaxelbow.formats.dataset import read_corridors
    from jaxelbow.metrics import cora_batch

    rows = df.iloc[[0, 5, 30, 61]]
    p = ElbowParams(*(rows[PARAM_COLUMNS[n]].to_numpy(np.float32) for n in ElbowParams._fields))
    s = Subject(rows["height_m"].to_numpy(np.float32), rows["forearm_hand_kg"].to_numpy(np.float32))
    summ = simulate(p, s, Protocol(), save="summary")
    np.testing.assert_allclose(rows["peak_mm"], np.asarray(summ.peak_y) * 1e3, atol=0.01)
    np.testing.assert_allclose(rows["peak_time_ms"], np.asarray(summ.peak_time) * 1e3, atol=1.01)
    np.testing.assert_allclose(rows["final_mm"], np.asarray(summ.final_y) * 1e3, atol=0.01)
    corr = read_corridors(corridors_csv)
    y = np.asarray(simulate(p, s, Protocol(), save="hand"), float) * 1e3
    for i, (_, row) in enumerate(rows.iterrows()):
        c = corr[row["condition"]]
        mm = c._replace(**{k: np.asarray(getattr(c, k)) * 1e3 for k in
                           ("mean", "inner_lower", "inner_upper", "outer_lower", "outer_upper", "sd")})
        r = cora_batch(None, y[i:i + 1], dt=1e-3, corridor=mm,
                       options=__import__("jaxelbow.metrics", fromlist=["CoraOptions"]).CoraOptions(T_MIN=0.0, T_MAX=1.0))
        assert abs(float(r.total[0]) - row["cora_total"]) < 2e-4
        assert abs(float(r.phase[0]) - row["cora_phase"]) < 2e-4


def test_resume_after_interruption_gives_the_same_table(serial_table, tmp_path):
    f, _, full = serial_table
    spec = load_spec(f)
    out = tmp_path / "r.parquet"

    class Stop(Exception):
        pass

    def stop_after_two(i):
        if i == 1:
            raise Stop

    with pytest.raises(Stop):
        run_sweep(spec, out, progress=False, on_chunk=stop_after_two)
    parts = tmp_path / "r.parquet.parts"
    assert not out.exists() and len(list(parts.glob("chunk-*.parquet"))) == 2
    with pytest.raises(InputError, match="--resume"):
        run_sweep(spec, out, progress=False)
    res = run_sweep(spec, out, progress=False, resume=True)
    assert res.chunks_skipped == 2 and not parts.exists()
    pd.testing.assert_frame_equal(pd.read_parquet(out), full, check_exact=True)
    # resuming a finished table is a no-op; resuming it with a changed sweep is refused
    again = run_sweep(spec, out, progress=False, resume=True)
    assert again.chunks_skipped == again.n_chunks == res.n_chunks
    spec2 = spec_from(f.read_text().replace("seed = 3", "seed = 4"), tmp_path, "other.toml")
    assert spec2.fingerprint() != spec.fingerprint()
    with pytest.raises(InputError, match="different sweep"):
        run_sweep(spec2, out, progress=False, resume=True)
    # a different sweep may not resume into these parts
    with pytest.raises(InputError, match="different sweep"):
        (tmp_path / "r.parquet.parts").mkdir()
        (tmp_path / "r.parquet.parts" / "manifest.json").write_text('{"fingerprint": "x"}')
        run_sweep(spec2, out, progress=False, resume=True)


def test_nonfinite_set_is_marked_not_dropped_and_does_not_poison(corridors_csv, tmp_path):
    params = """
        [parameters.kd]
        kind = "list"
        values = [0.0, 1.0e6, 0.1]
    """
    spec = spec_from(small_toml(corridors_csv, params=params).replace("n = 12\n", ""), tmp_path)
    df = pd.read_parquet(run_sweep(spec, tmp_path / "nf.parquet", progress=False).path)
    assert len(df) == spec.n_sets == 12
    bad = df["kd_N_m_s_per_rad"] == 1e6  # the explicit step cannot follow this derivative gain
    assert (df.loc[bad, "status"] == "nonfinite").all() and (df.loc[~bad, "status"] == "ok").all()
    assert df.loc[bad, ["peak_mm", "final_mm", "cora_total"]].isna().all().all()
    good = parse_spec({"sweep": {"chunk_size": CHUNK, "conditions": ["open_eye_tensed", "closed_eye_tensed"]},
                       "subjects": ["average", 2], "parameters": {"kd": {"kind": "list", "values": [0.0, 0.1]}}})
    clean = pd.read_parquet(run_sweep(good, tmp_path / "ok.parquet", progress=False).path)
    np.testing.assert_array_equal(df.loc[~bad, "peak_mm"].to_numpy(), clean["peak_mm"].to_numpy())


def test_keep_trajectories_npz_and_iso(corridors_csv, tmp_path):
    text = small_toml(corridors_csv, extra='[outputs]\nmetrics = ["cora", "iso18571"]\nkeep_trajectories = "npz"\n',
                      n=1, params='[parameters.kp]\nkind = "list"\nvalues = [50.0]\n').replace("n = 1\n", "")
    text = text.replace('subjects = ["average", 2]', 'subjects = ["average"]')
    spec = spec_from(text, tmp_path)
    res = run_sweep(spec, tmp_path / "t.parquet", progress=False)
    df = pd.read_parquet(res.path)
    assert df["iso_overall"].between(0, 1).all() and len(df) == 2
    npz = sorted((tmp_path / "t.parquet.trajectories").glob("chunk-*.npz"))
    assert len(npz) == 2
    z = np.load(npz[0])
    assert z["hand_y_mm"].shape == (1, 1001) and z["set_id"].tolist() == [0]
    assert abs(z["hand_y_mm"][0].min() - df["peak_mm"].iloc[0]) < 1e-6


# --------------------------------------------------------------------------- identical whichever way


@pytest.fixture(scope="module")
def dask_client():
    from distributed import Client

    from jaxelbow.sweep import local_cluster

    cluster = local_cluster(n_workers=2, threads_per_worker=1)
    client = Client(cluster)
    yield client
    client.close()
    cluster.close()


def test_serial_devices_and_dask_give_identical_tables(serial_table, dask_client, tmp_path):
    f, res, serial = serial_table
    # two CPU host devices need a fresh process (the flag must precede JAX's start): the CLI does it
    out2 = tmp_path / "dev.parquet"
    proc = subprocess.run([sys.executable, "-m", "jaxelbow.cli", "sweep", str(f), "--out", str(out2), "--devices", "2",
                           "--no-progress"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    pd.testing.assert_frame_equal(pd.read_parquet(out2), serial, check_exact=True)
    rd = run_sweep(load_spec(f), tmp_path / "dask.parquet", client=dask_client, progress=False)
    pd.testing.assert_frame_equal(pd.read_parquet(rd.path), serial, check_exact=True)
    # each worker process built (and so compiled) the chunk kernel once, for several chunks
    assert rd.n_chunks >= 4 and len(rd.workers) >= 1 and all(v == 1 for v in rd.workers.values())


def test_devices_with_a_shipped_file_and_its_full_chunk_size(tmp_path):
    """--devices with the shipped chunk size (4096): the core must not spread a chunk again inside
    the runner's own shard_map (nested meshes)."""
    f = ROOT / "sweeps" / "sensitivity.toml"
    outs = []
    for extra in ([], ["--devices", "2"]):
        out = tmp_path / f"s{len(outs)}.parquet"
        proc = subprocess.run([sys.executable, "-m", "jaxelbow.cli", "sweep", str(f), "--out", str(out), "--limit", "1",
                               "--no-progress", *extra], capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
        outs.append(pd.read_parquet(out))
    pd.testing.assert_frame_equal(outs[0], outs[1], check_exact=True)
