"""A plain (non-editable) install works from any folder: the wheel carries the shipped data and sweeps.

The wheel is built from a clean copy of this checkout's files (no ``build/`` or ``*.egg-info`` left
from earlier builds) and installed into a fresh virtual environment in a temporary folder outside it (the build runs in pip's isolated build environment, as for a user), with ``--no-deps``; the environment sees the dependencies of the running
interpreter through a ``.pth`` path entry (paths only: the checkout's own editable-install hook in
that site folder is not run), so only the build backend comes from the package index, and the
package under test is the wheel's copy, which the test checks. Then the main job and the commands that read shipped files
run from an empty folder.
"""

import json
import os
import shutil
import site
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow


def _run(cmd, cwd, env, timeout=600):
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"{cmd} failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


@pytest.fixture(scope="module")
def wheel_env(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["JAX_PLATFORMS"] = "cpu"
    src = tmp / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".git", "build", "dist", "site", "*.egg-info",
                                                             "__pycache__", ".pytest_cache"))
    _run([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "-w", str(tmp / "dist")],
         cwd=tmp, env=env)
    wheels = list((tmp / "dist").glob("jaxelbow-*.whl"))
    assert len(wheels) == 1
    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], cwd=tmp, env=env)
    py = venv / "bin" / "python"
    purelib = Path(_run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp, env)
                   .stdout.strip())
    deps = [p for p in {*site.getsitepackages(), sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
            if Path(p).is_dir()]
    (purelib / "_jaxelbow_test_deps.pth").write_text("\n".join(deps) + "\n")
    _run([str(py), "-m", "pip", "install", "--no-deps", "--no-index", str(wheels[0])], cwd=tmp, env=env)
    work = tmp / "elsewhere"
    work.mkdir()
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    return py, venv, work, env


def test_the_wheel_is_the_package_and_carries_the_shipped_files(wheel_env):
    py, venv, work, env = wheel_env
    r = _run([str(py), "-c", "import jaxelbow, jaxelbow.resources as r; print(jaxelbow.__file__); "
              "print(r.default_dataset()); print(sorted(r.shipped_sweeps()))"], work, env)
    file, data, sweeps = r.stdout.strip().splitlines()
    assert Path(file).resolve().is_relative_to(venv.resolve()), file
    assert Path(data).resolve().is_relative_to(venv.resolve()) and (Path(data) / "responses_SYNTHETIC.csv").is_file()
    assert "table3_neighbourhood" in sweeps


def test_main_job_and_commands_run_from_any_folder(wheel_env):
    py, venv, work, env = wheel_env
    jx = str(venv / "bin" / "jaxelbow")
    fit = _run([jx, "fit", "--starts", "8", "--steps", "30", "--no-plot", "--no-progress"], work, env)
    assert "open_eye_tensed" in fit.stdout and (work / "fit_results" / "fit.json").is_file()
    sim = _run([jx, "simulate", "--subject", "2", "--json"], work, env)
    assert json.loads(sim.stdout)["peak_mm"] < 0
    _run([jx, "population", "--n-subjects", "20", "--out", "pop"], work, env)
    assert (work / "pop" / "population_summary.json").is_file()
    _run([jx, "synth", "--out", "vv", "--seed", "1", "--no-calibrate", "--calibration-seeds", "1", "--no-plots"],
         work, env)  # the muscle generator and its data files from the wheel
    assert (work / "vv" / "responses_SYNTHETIC.csv").is_file()
    listing = _run([jx, "sweep", "--list"], work, env).stdout
    assert "table3_neighbourhood" in listing
    _run([jx, "sweep", "table3_neighbourhood", "--limit", "2", "--out", "t3.parquet", "--no-progress"], work, env)
    assert (work / "t3.parquet").is_file()
    # nothing was written into the installed package
    pkg = Path(_run([str(py), "-c", "import jaxelbow.resources as r; print(r.data_dir())"], work, env).stdout.strip())
    assert not any(p.name.startswith(".") and p.suffix == ".tmp" for p in pkg.rglob("*"))
