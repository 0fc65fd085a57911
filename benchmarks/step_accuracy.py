"""Accuracy of the default integration step over the fitting bounds (docs/model.md §7).

Random parameter sets in ``jaxelbow.models.elbow.presets.BOUNDS`` (uniform), float64, simulated at the default
step Δt = 1 ms and at Δt/2, Δt/4 against a converged solution at Δt/40; prints the largest hand
displacement error (max over 0–1 s) for the sets whose hand stays within 250 mm (the rest are
unstable loops that swing the arm round: their error grows with the divergence, not the step).
The baseline in the same run is the converged Δt/40 solution. Writes
``benchmarks/results/step_accuracy.json``.

    python benchmarks/step_accuracy.py [--n 300] [--seed 0]
"""

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxelbow as je  # noqa: E402
from benchmarks import _results  # noqa: E402
from jaxelbow.models.elbow.presets import BOUNDS  # noqa: E402

NAMES = ("k", "c_ext", "c_flex", "kp", "ki", "kd", "latency")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    p = je.ElbowParams(**{k: jnp.asarray(rng.uniform(*BOUNDS[k], args.n)) for k in NAMES})
    base = je.Protocol()
    t0 = time.perf_counter()
    ref = np.asarray(je.simulate(p, protocol=base.replace(dt=base.dt / 40), save="hand"))
    ok = np.abs(ref).max(axis=1) < 0.25
    print(f"# {time.strftime('%Y-%m-%d')}: {args.n} random sets in BOUNDS (seed {args.seed}), {ok.sum()} with |y| < 250 mm")
    print(f"{'dt [ms]':>8s} {'max err [mm]':>13s} {'p95 [mm]':>9s} {'max err, all sets [mm]':>23s}")
    rows = []
    for m in (1, 2, 4):
        y = np.asarray(je.simulate(p, protocol=base.replace(dt=base.dt / m), save="hand"))
        err = np.abs(y - ref).max(axis=1) * 1e3
        rows.append({"dt_ms": base.dt / m * 1e3, "max_err_mm": float(err[ok].max()),
                     "p95_err_mm": float(np.percentile(err[ok], 95)), "max_err_all_mm": float(err.max()),
                     "n_physiological": int(ok.sum()), "n_all": args.n})
        r = rows[-1]
        print(f"{r['dt_ms']:8.3f} {r['max_err_mm']:13.4f} {r['p95_err_mm']:9.4f} {r['max_err_all_mm']:23.2f}")
    wall = time.perf_counter() - t0
    print(f"target: <= 0.25 mm at the default step; {wall:.1f} s")
    targets = [_results.target(f"max error at the default step (Δt = {base.dt * 1e3:g} ms) over the {int(ok.sum())} "
                               f"sets with |y| < 250 mm, against Δt/40 [mm]", round(rows[0]["max_err_mm"], 4),
                               "<= 0.25 mm", rows[0]["max_err_mm"] <= 0.25)]
    _results.print_targets(targets)
    md = _results.md_table(["Δt [ms]", "max error [mm]", "p95 [mm]", f"max error, all {args.n} sets [mm]"],
                           [[f"{r['dt_ms']:.3f}", f"{r['max_err_mm']:.4f}", f"{r['p95_err_mm']:.4f}",
                             f"{r['max_err_all_mm']:.2f}"] for r in rows])
    readme = [_results.caption(f"{args.n} random sets in `BOUNDS` (seed {args.seed}), float64, hand error against "
                               f"Δt/40, {int(ok.sum())} with |y| < 250 mm; {wall:.1f} s"),
              "", *md, "", *_results.target_lines(targets)]
    _results.write("step_accuracy", {"rows": rows, "targets": targets, "readme": readme, "wall_s": wall})

if __name__ == "__main__":
    main()
