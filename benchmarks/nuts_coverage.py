"""Coverage of the NUTS (and Laplace) intervals on data from exactly the fitted model.

``--datasets`` SYNTHETIC datasets from the paper structure's own PID model with known values
(``jaxelbow.synth.pid.structured_volunteers``: 5 subjects × 4 conditions × 2 trials, 30 frames/s, 1.5 mm
noise, one seed each); on each, the CORA fit (``--starts`` starts), the Laplace intervals and a NUTS
posterior (``--chains`` × ``--draws`` after ``--warmup``, dense mass matrix, target acceptance
``--target-accept``). Counted: how many of the datasets' 95 %
intervals cover each generating value, against the binomial range a nominal 95 % coverage gives
(the central 95 % of Binomial(datasets, 0.95)). Writes ``benchmarks/results/nuts_coverage.json``.
With the defaults each dataset took 10–19 minutes on a 2-core machine (100 minutes in all, 2026-12-20).

    python benchmarks/nuts_coverage.py [--datasets 8] [--chains 4] [--warmup 400] [--draws 500] [--target-accept 0.95]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import jax  # noqa: E402
from scipy.stats import binom  # noqa: E402

from benchmarks import _results  # noqa: E402
from jaxelbow.models.elbow.model import ELBOW  # noqa: E402
from jaxelbow.fit import fit, make_structure  # noqa: E402
from jaxelbow.fit.posterior import nuts  # noqa: E402
from jaxelbow.fit.uncertainty import laplace, samples_from_responses  # noqa: E402
from jaxelbow.reference import references_from_responses  # noqa: E402
from jaxelbow.synth.pid import structured_volunteers  # noqa: E402

#: the generating values (the paper structure, SI)
TRUTH = dict(k=1.0, c_tensed=1.2, c_ext_relaxed=0.4, kp_open=70.0, kp_closed=45.0, ki=12.0,
             relaxed_gain_factor=0.4, latency_closed=0.035)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--datasets", type=int, default=8)
    ap.add_argument("--starts", type=int, default=4)
    ap.add_argument("--chains", type=int, default=4)
    ap.add_argument("--warmup", type=int, default=400)
    ap.add_argument("--draws", type=int, default=500)
    ap.add_argument("--target-accept", type=float, default=0.95)
    args = ap.parse_args()
    if args.datasets < 1:
        ap.error(f"--datasets {args.datasets} must be >= 1")
    st = make_structure(ELBOW, "paper")
    names = [q.name for q in st.free_quantities]
    cover = {"nuts": {k: 0 for k in names}, "laplace": {k: 0 for k in names}}
    mass = None
    runs = []
    t_all = time.perf_counter()
    with jax.enable_x64(True):
        for i in range(args.datasets):
            t0 = time.perf_counter()
            data = structured_volunteers(TRUTH, seed=100 + i)  # SYNTHETIC
            refs = references_from_responses(data, ELBOW.default_protocol)
            samples = samples_from_responses(data, refs)
            res = fit(refs, st, starts=args.starts, max_steps=150, seed=i, progress=False)
            unc = laplace(res, samples, profile_points=5)
            post = nuts(res, samples, unc, chains=args.chains, warmup=args.warmup, draws=args.draws, seed=i,
                        target_accept=args.target_accept, progress=False)
            mass = post["mass_matrix"]
            row = {"seed": 100 + i, "converged": bool(post["converged"]),
                   "max_rhat": max((v for v in post["rhat"].values() if v is not None), default=None),
                   "min_ess": min((v for v in post["ess"].values() if v is not None), default=None),
                   "divergences": post["divergences"], "wall_s": time.perf_counter() - t0}
            missed = []
            for k in names:
                lo, hi = post["intervals"][k]
                cover["nuts"][k] += int(lo <= TRUTH[k] <= hi)
                missed += [] if lo <= TRUTH[k] <= hi else [k]
                llo, lhi = unc.intervals[k]
                cover["laplace"][k] += int(llo <= TRUTH[k] <= lhi)
            row["nuts_missed"] = missed
            runs.append(row)
            print(f"dataset {i + 1}/{args.datasets}: {row['wall_s']:.0f} s, max R-hat {_fmt(row['max_rhat'], '.3f')}, "
                  f"min ESS {_fmt(row['min_ess'], '.0f')}, {row['divergences']} divergent, NUTS intervals missing "
                  f"the truth: {', '.join(missed) or 'none'}", flush=True)
    n = args.datasets
    lo_ok, hi_ok = int(binom.ppf(0.025, n, 0.95)), int(binom.ppf(0.975, n, 0.95))
    rows = [[k, f"{TRUTH[k]:g}", f"{cover['nuts'][k]}/{n}", f"{cover['laplace'][k]}/{n}"] for k in names]
    print(f"# NUTS coverage {_results.today()}: {n} datasets, nominal 95 % gives {lo_ok}-{hi_ok} of {n}")
    print(f"{'quantity':22s} {'truth':>8s} {'NUTS':>6s} {'Laplace':>8s}")
    for r in rows:
        print(f"{r[0]:22s} {r[1]:>8s} {r[2]:>6s} {r[3]:>8s}")
    n_conv = sum(r["converged"] for r in runs)
    targets = [_results.target(f"NUTS 95 % intervals covering {k} (of {n})", cover["nuts"][k],
                               f"{lo_ok}-{hi_ok} (Binomial({n}, 0.95), central 95 %)",
                               lo_ok <= cover["nuts"][k] <= hi_ok) for k in names]
    targets.append(_results.target("runs converged (every R-hat <= 1.01, no divergent transition)", f"{n_conv}/{n}",
                                   f"{n}/{n}", n_conv == n))
    _results.print_targets(targets)
    title = (f"{n} SYNTHETIC datasets from the paper structure's own model (5 subjects x 4 conditions x 2 trials, "
             f"1.5 mm noise), NUTS {args.chains} x {args.draws} after {args.warmup} per dataset ({mass} mass matrix, target acceptance {args.target_accept:g}); {n_conv} of {n} "
             f"runs converged by R-hat <= 1.01 and no divergence; {time.perf_counter() - t_all:.0f} s in all")
    md = _results.md_table(["quantity", "generating value", "NUTS intervals covering it", "Laplace intervals covering it"],
                           rows)
    readme = [_results.caption(title), "", *md, "", *_results.target_lines(targets)]
    _results.write("nuts_coverage", {"rows": runs, "coverage": cover, "truth": TRUTH, "targets": targets,
                                     "settings": {"chains": args.chains, "warmup": args.warmup, "draws": args.draws,
                                                  "target_accept": args.target_accept, "mass_matrix": mass},
                                     "readme": readme})


def _fmt(x, spec):
    return "-" if x is None else format(x, spec)


if __name__ == "__main__":
    main()
