"""Coverage of the whole body's Laplace intervals on data from exactly the fitted model.

``--datasets`` SYNTHETIC datasets of the body fit's demonstration (``jaxelbow body fit`` without
``--data``): the relaxed unaware driver in 1.1 g braking, 0.5 s record after 1 s of settling, head
x, T1 x and head pitch at 30 frames/s with 1 mm / 0.5° noise, at the demonstration's generating
values, one noise seed each. On each, the fit of the command's defaults (2 starts, 30 steps) and
its 95 % Laplace intervals (:func:`jaxelbow.fit.traces.fit_traces`, what the command runs).
Counted: how many datasets' intervals cover each generating value, against the binomial range a
nominal 95 % coverage gives (the central 95 % of Binomial(datasets, 0.95)). Writes
``benchmarks/results/body_coverage.json``.

    python benchmarks/body_coverage.py [--datasets 8]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from scipy.stats import binom  # noqa: E402

from benchmarks import _results  # noqa: E402
from jaxelbow.synth.body import SYNTHETIC_TRUTH, synthetic_body_traces  # noqa: E402
from jaxelbow.models.body.model import BODY  # noqa: E402
from jaxelbow.models.body.rollout import BodyProtocol  # noqa: E402
from jaxelbow.models.body.scenario import load_scenario  # noqa: E402
from jaxelbow.fit.traces import fit_traces  # noqa: E402

CONDITION = "relaxed_unaware"
CHANNELS = ("head_x", "t1_x", "head_pitch")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--datasets", type=int, default=8)
    args = ap.parse_args()
    if args.datasets < 1:
        ap.error(f"--datasets {args.datasets} must be >= 1")
    import dataclasses

    sc = dataclasses.replace(load_scenario("braking"), duration_s=0.5, settle_s=1.0)
    protocol = BodyProtocol(scenario=sc)
    truth = {CONDITION: BODY.preset(CONDITION)._replace(**SYNTHETIC_TRUTH)}
    names = [f"{k}[{CONDITION}]" for k in SYNTHETIC_TRUTH]
    cover = {k: 0 for k in names}
    runs = []
    t_all = time.perf_counter()
    for i in range(args.datasets):
        t0 = time.perf_counter()
        traces = synthetic_body_traces(truth, protocol, channels=CHANNELS, seed=i)  # SYNTHETIC
        tf = fit_traces(BODY, traces, conditions=(CONDITION,), channels=CHANNELS, free=tuple(SYNTHETIC_TRUTH),
                        protocol=protocol, seed=i, source=f"SYNTHETIC seed {i}")
        u = tf.uncertainty
        missed = []
        for k in names:
            lo, hi = u.intervals[k]
            ok = lo <= SYNTHETIC_TRUTH[k.split("[")[0]] <= hi
            cover[k] += int(ok)
            missed += [] if ok else [k]
        row = {"seed": i, "map": u.map_values, "intervals": {k: list(v) for k, v in u.intervals.items()},
               "map_converged": u.map_converged, "cora_fit_stopped": tf.result.stopped, "missed": missed,
               "noise_sd": u.noise_sd, "wall_s": time.perf_counter() - t0}
        runs.append(row)
        print(f"dataset {i + 1}/{args.datasets}: {row['wall_s']:.0f} s, MAP converged {u.map_converged}, intervals "
              f"missing the truth: {', '.join(missed) or 'none'}", flush=True)
    n = args.datasets
    lo_ok, hi_ok = int(binom.ppf(0.025, n, 0.95)), int(binom.ppf(0.975, n, 0.95))
    rows = [[k, f"{SYNTHETIC_TRUTH[k.split('[')[0]]:g}", f"{cover[k]}/{n}"] for k in names]
    print(f"# body Laplace coverage {_results.today()}: {n} datasets, nominal 95 % gives {lo_ok}-{hi_ok} of {n}")
    for r in rows:
        print(f"{r[0]:32s} {r[1]:>8s} {r[2]:>6s}")
    n_conv = sum(r["map_converged"] for r in runs)
    targets = [_results.target(f"Laplace 95 % intervals covering {k} (of {n})", cover[k],
                               f"{lo_ok}-{hi_ok} (Binomial({n}, 0.95), central 95 %)", lo_ok <= cover[k] <= hi_ok)
               for k in names]
    targets.append(_results.target("MAP searches converged", f"{n_conv}/{n}", f"{n}/{n}", n_conv == n))
    _results.print_targets(targets)
    title = (f"{n} SYNTHETIC datasets of the body fit's demonstration (relaxed unaware driver, 1.1 g braking, 0.5 s, "
             f"head x, T1 x, head pitch at 30 frames/s, 1 mm / 0.5 deg noise, one noise seed each), the command's "
             f"fit (2 starts, 30 steps) and its 95 % Laplace intervals; {time.perf_counter() - t_all:.0f} s in all")
    md = _results.md_table(["quantity", "generating value", "Laplace intervals covering it"], rows)
    readme = [_results.caption(title), "", *md, "", *_results.target_lines(targets)]
    _results.write("body_coverage", {"rows": runs, "coverage": cover, "truth": SYNTHETIC_TRUTH, "targets": targets,
                                     "readme": readme})


if __name__ == "__main__":
    main()
