"""Gradient fit vs a gradient-free baseline on the same problem.

The problem: the structured (paper-hypothesis) four-condition fit to the shipped virtual-volunteer
data (``jaxelbow fit`` with defaults). The gradient fit is ``jaxelbow.fit.fit`` (a batch of starts,
Adam on surrogate CORA). The baseline is SciPy's Nelder–Mead on the exact mean CORA in the same
bounded parameterisation, started from the paper's values: the tool a modeller without gradients
would reach for. Reported: simulations needed and wall time to reach the gradient fit's exact mean
CORA (or the baseline's best if it never gets there within its budget). Writes
``benchmarks/results/fit_vs_gradient_free.json``.

    python benchmarks/fit_vs_gradient_free.py [--starts 64] [--maxfev 4000]
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import jax  # noqa: E402
import numpy as np  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

import jaxelbow as je  # noqa: E402
from benchmarks import _results  # noqa: E402
from jaxelbow.formats.dataset import find_responses, read_responses  # noqa: E402
from jaxelbow.models.elbow.model import ELBOW  # noqa: E402
from jaxelbow.fit import fit, make_structure, score_exact, to_bounded, to_unconstrained  # noqa: E402
from jaxelbow.reference import references_from_responses  # noqa: E402
from jaxelbow.resources import default_dataset  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=64)
    ap.add_argument("--maxfev", type=int, default=4000)
    args = ap.parse_args()

    protocol = je.Protocol()
    targets = references_from_responses(read_responses(find_responses(default_dataset())), protocol, mode="mean")
    st = make_structure(ELBOW, "paper", tuple(targets))

    t0 = time.perf_counter()
    res = fit(targets, st, starts=args.starts, progress=False)
    t_grad = time.perf_counter() - t0
    goal = float(np.mean([res.scores[c]["cora"].total for c in st.conditions]))

    free = st.free_quantities
    sim = jax.jit(lambda p: je.simulate(p, protocol=protocol, save="hand"))
    counter = {"evals": 0, "best": -np.inf, "t_reach": None, "sims_reach": None}
    t1 = time.perf_counter()

    def objective(u):
        vals = {q.name: float(to_bounded(u[i], *q.bounds)) for i, q in enumerate(free)}
        y = np.asarray(sim(st.params(vals)))
        score = float(np.mean([score_exact(targets, c, y[None, j]).total[0]
                               for j, c in enumerate(st.conditions)]))
        counter["evals"] += 1
        if score > counter["best"]:
            counter["best"] = score
        if counter["t_reach"] is None and score >= goal - 1e-4:
            counter["t_reach"] = time.perf_counter() - t1
            counter["sims_reach"] = counter["evals"] * len(st.conditions)
        return -score

    u0 = np.array([to_unconstrained(q.paper, *q.bounds) for q in free])
    with jax.enable_x64(True):
        minimize(objective, u0, method="Nelder-Mead", options={"maxfev": args.maxfev, "xatol": 1e-6, "fatol": 1e-7})
    t_nm = time.perf_counter() - t1

    title = (f"structured four-condition fit, {len(st.conditions)} conditions, {len(free)} free quantities, "
             f"{args.starts} starts; Nelder–Mead maxfev {args.maxfev}; {jax.device_count()} JAX device(s)")
    print(f"# fit benchmark {time.strftime('%Y-%m-%d')} on {platform.processor() or platform.machine()}, "
          f"{jax.device_count()} JAX device(s), {len(st.conditions)} conditions, {len(free)} free quantities")
    print(f"{'method':34s} {'mean exact CORA':>16s} {'simulations':>12s} {'wall [s]':>9s}")
    rows = [{"method": "gradient (optax, surrogate)", "mean_exact_cora": goal, "simulations": int(res.simulations),
             "wall_s": t_grad, "note": "wall includes compilation"},
            {"method": "Nelder-Mead (exact CORA), best", "mean_exact_cora": counter["best"],
             "simulations": counter["evals"] * len(st.conditions), "wall_s": t_nm}]
    if counter["t_reach"] is not None:
        rows.append({"method": "Nelder-Mead, reaching the gradient CORA", "mean_exact_cora": goal,
                     "simulations": counter["sims_reach"], "wall_s": counter["t_reach"]})
    for r in rows:
        print(f"{r['method']:34s} {r['mean_exact_cora']:16.4f} {r['simulations']:12d} {r['wall_s']:9.1f}")
    if counter["t_reach"] is None:
        print(f"Nelder-Mead did not reach the gradient fit's CORA {goal:.4f} within {args.maxfev} evaluations")
    print(f"gradient fit wall time includes compilation; target < 60 s: {'PASS' if t_grad < 60 else 'FAIL'} ({t_grad:.1f} s)")
    targets = [_results.target("gradient fit wall time, compilation included [s]", round(t_grad, 1), "< 60 s",
                               t_grad < 60)]
    md = _results.md_table(["method", "mean exact CORA", "simulations", "wall [s]"],
                           [[r["method"], f"{r['mean_exact_cora']:.4f}", f"{r['simulations']:,}".replace(",", " "),
                             f"{r['wall_s']:.1f}"] for r in rows])
    readme = [_results.caption(title), "", *md, ""]
    if counter["t_reach"] is None:
        readme += [f"Nelder–Mead did not reach the gradient fit's mean exact CORA {goal:.4f} within {args.maxfev} "
                   "evaluations.", ""]
    readme += _results.target_lines(targets)
    _results.write("fit_vs_gradient_free", {"rows": rows, "targets": targets, "readme": readme,
                                            "reached": counter["t_reach"] is not None})

if __name__ == "__main__":
    main()
