"""A mistyped input path or an unwritable output is answered before the command imports JAX: one
line, exit 2, nothing written (the answer then takes a fraction of a second, not JAX's import time;
speed itself is not timed here)."""

import subprocess
import sys

import pytest

CASES = [
    (["fit", "--data", "{tmp}/nope"], "--data {tmp}/nope: no such file or folder"),
    (["fit", "--out", "/proc/jaxelbow-test"], "--out /proc/jaxelbow-test"),
    (["fit", "--starts", "0", "--out", "{tmp}/o"], "--starts 0 must be >= 1"),  # one line, no progress line before it
    (["select", "--data", "{tmp}/nope"], "--data {tmp}/nope: no such file or folder"),
    (["population", "--reference", "{tmp}/nope"], "--reference {tmp}/nope: no such file or folder"),
    (["population", "--model", "body", "--fit", "--reference", "{tmp}", "--subjects-file", "{tmp}/s.csv"],
     "--subjects-file {tmp}/s.csv: no such file or folder"),
    (["select", "--model", "body", "--data", "{tmp}/nope.csv"], "--data {tmp}/nope.csv: no such file or folder"),
    (["body", "fit", "--data", "{tmp}", "--mapping", "{tmp}/m.csv"], "--mapping {tmp}/m.csv: no such file"),
    (["report", "--fit", "{tmp}/nope.json", "--out", "{tmp}/r.html"], "--fit {tmp}/nope.json: no such file or folder"),
    (["body", "fit", "--data", "{tmp}/nope.csv"], "--data {tmp}/nope.csv: no such file or folder"),
    (["fit", "--model", "body", "--data", "{tmp}/nope.csv"], "jaxelbow body: error: --data {tmp}/nope.csv: no such file"),
    (["fit", "--mod", "body"], "--model body: give it as `jaxelbow fit --model body ...`"),
    (["body", "fit", "--data", "{tmp}", "--wpd-mapping", "{tmp}/m.csv"], "--wpd-mapping {tmp}/m.csv: no such file"),
    (["synth", "--settings", "{tmp}/nope.json", "--out", "{tmp}/s"], "--settings {tmp}/nope.json: no such file"),
    (["synth", "--out", "/proc/jaxelbow-test"], "--out /proc/jaxelbow-test"),
    (["corridors", "--data", "{tmp}/nope"], "--data {tmp}/nope: no such file or folder"),
    (["body", "simulate", "--isomme", "/proc/jaxelbow-test"], "--isomme /proc/jaxelbow-test: cannot write"),
]

PROGRAM = """
import sys
from jaxelbow.cli import main
rc = main(sys.argv[1:])
print("JAX_IMPORTED" if "jax" in sys.modules else "NO_JAX", rc)
"""


@pytest.mark.parametrize("argv, message", CASES, ids=[" ".join(a[:2]) + f" {i}" for i, (a, _) in enumerate(CASES)])
def test_bad_paths_are_answered_before_jax_is_imported(tmp_path, argv, message):
    args = [a.format(tmp=tmp_path) for a in argv]
    r = subprocess.run([sys.executable, "-c", PROGRAM, *args], capture_output=True, text=True, timeout=120,
                       cwd=tmp_path)
    assert r.stdout.split() == ["NO_JAX", "2"], (r.stdout, r.stderr[-2000:])
    assert message.format(tmp=tmp_path) in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # nothing written
