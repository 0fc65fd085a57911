"""The main job's wall time, and where it goes: ``jaxelbow fit`` on the shipped data.

Targets (issue "speed"): under 30 s on a first call (empty caches) and under 10 s with warm caches.
Measured as a user runs it, the console script in a fresh process: once with an empty
``JAXELBOW_CACHE_DIR`` (a temporary folder), then twice with that folder warm. Then, in one warm
process, the stages of the same command (the CORA fit, the Laplace step and its profiles, the
figure; the rest is reading, scoring and writing) and the baseline beside them: one forward
simulation of as many sets as the fit's batch holds (64 starts × 4 conditions = 256 sets; here 256 K_p
values of one condition, jitted) against its gradient, whose ratio says what a fit step's gradient
costs beyond simulating (a proxy: the fit's own loss is the CORA surrogate over four conditions). Writes ``benchmarks/results/main_job.json``.

    python benchmarks/main_job.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks import _results  # noqa: E402

FIRST_TARGET_S = 30.0
WARM_TARGET_S = 10.0


#: the console script of this interpreter's installation (not whichever ``jaxelbow`` PATH finds first)
SCRIPT = str(Path(sys.executable).parent / "jaxelbow")
#: cache settings of the user's own that would win over JAXELBOW_CACHE_DIR (the first call must start empty)
_USER_CACHE_VARS = ("JAX_COMPILATION_CACHE_DIR", "JAXELBOW_EXPORT_CACHE", "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS",
                    "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES")


def _env(cache: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in _USER_CACHE_VARS}
    env.update(JAXELBOW_CACHE_DIR=cache, JAX_PLATFORMS=os.environ.get("JAX_PLATFORMS", "cpu"))
    return env


def console(cache: str, out: str) -> float:
    t0 = time.perf_counter()
    r = subprocess.run([SCRIPT, "fit", "--out", out, "--no-progress"], env=_env(cache), capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"jaxelbow fit failed ({r.returncode}): {' '.join(r.stderr.strip().splitlines()[-1:])}")
    return wall


STAGE_PROGRAM = r'''
import functools, json, sys, time
import jaxelbow.cli as cli
cli._persistent_compilation_cache()
import jaxelbow.fit as jf, jaxelbow.fit.optimize as opt, jaxelbow.fit.uncertainty as unc
import jaxelbow.report.fit_figure as ff
T = {}
def wrap(mod, name, key):
    f = getattr(mod, name)
    @functools.wraps(f)
    def g(*a, **k):
        t0 = time.perf_counter(); r = f(*a, **k); T[key] = T.get(key, 0.0) + time.perf_counter() - t0; return r
    setattr(mod, name, g)
    return g
jf.fit = wrap(opt, "fit", "CORA fit")
wrap(unc, "laplace", "Laplace step (MAP, intervals, profiles)")
wrap(unc, "_profiles", "of it: profiles")
wrap(ff, "plot_fit", "figure")
t0 = time.perf_counter()
rc = cli.main(["fit", "--out", sys.argv[1], "--no-progress"])
T["command in process"] = time.perf_counter() - t0
import jax, jax.numpy as jnp, jaxelbow as je
p = je.preset("closed_eye_tensed")
kp = jnp.linspace(20.0, 120.0, 256)
fwd = jax.jit(lambda k: jnp.sum(je.simulate(p._replace(kp=k), save="hand")))
grad = jax.jit(jax.grad(lambda k: jnp.sum(je.simulate(p._replace(kp=k), save="hand"))))
for name, fn in (("simulate 256 sets (jit)", fwd), ("its gradient (jit)", grad)):
    fn(kp).block_until_ready()
    t1 = time.perf_counter()
    for _ in range(10):
        fn(kp).block_until_ready()
    T[name] = (time.perf_counter() - t1) / 10
print(json.dumps({"rc": rc, "stages": T}))
'''


def main():
    import json

    with tempfile.TemporaryDirectory() as tmp:
        cache = str(Path(tmp) / "cache")
        first = console(cache, str(Path(tmp) / "o1"))
        warm = [console(cache, str(Path(tmp) / f"o{i}")) for i in (2, 3)]
        r = subprocess.run([sys.executable, "-c", STAGE_PROGRAM, str(Path(tmp) / "o4")], env=_env(cache),
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise SystemExit(f"stage run failed: {' '.join(r.stderr.strip().splitlines()[-3:])}")
        run = json.loads(r.stdout.strip().splitlines()[-1])
        if run["rc"] != 0:
            raise SystemExit(f"jaxelbow fit in the stage run returned {run['rc']}: {r.stderr.strip()[-300:]}")
        stages = run["stages"]
    best = min(warm)
    ratio = stages["its gradient (jit)"] / stages["simulate 256 sets (jit)"]
    rows = [{"what": "first call (empty caches)", "wall_s": first},
            *({"what": f"warm call {i + 1}", "wall_s": w} for i, w in enumerate(warm)),
            *({"what": f"stage: {k}", "wall_s": v} for k, v in stages.items())]
    md = ["| run or stage | wall [s] |", "|---|---:|"]
    md += [f"| `jaxelbow fit`, first call (empty caches) | {first:.1f} |",
           f"| `jaxelbow fit`, warm caches (best of 2) | {best:.1f} |"]
    for k in ("CORA fit", "Laplace step (MAP, intervals, profiles)", "of it: profiles", "figure",
              "command in process"):
        md.append(f"| {k} (warm, in one process) | {stages[k]:.2f} |")
    md += [f"| baseline: simulate 256 sets of one condition (jit; the size of the fit's batch) | "
           f"{stages['simulate 256 sets (jit)'] * 1e3:.1f} ms |",
           f"| their gradient (jit; d sum(hand) / d K_p) | {stages['its gradient (jit)'] * 1e3:.1f} ms "
           f"({ratio:.1f}× the forward run) |"]
    targets = [_results.target("first call, wall [s]", round(first, 1), f"< {FIRST_TARGET_S:g} s", first < FIRST_TARGET_S),
               _results.target("warm caches, wall [s]", round(best, 1), f"< {WARM_TARGET_S:g} s", best < WARM_TARGET_S)]
    ratio_first = first / FIRST_TARGET_S
    ratio_warm = best / WARM_TARGET_S
    readme = [_results.caption("`jaxelbow fit` on the shipped SYNTHETIC data, console script in fresh processes"), "",
              *md, "", *_results.target_lines(targets),
              f"- the first call takes {ratio_first:.2f}× and a warm call {ratio_warm:.2f}× its target"]
    print("\n".join(readme))
    _results.write("main_job", {"rows": rows, "targets": targets, "readme": readme})


if __name__ == "__main__":
    main()
