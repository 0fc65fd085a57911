"""What the uncertainty costs: the CORA fit (the baseline) against its intervals, a short NUTS
posterior and the hierarchical inter-subject fit, on the shipped SYNTHETIC virtual volunteers.

Each stage runs as a user runs it (compilation included, a fresh function per stage), in one
process, one after the other: ``jaxelbow.fit.fit`` (paper structure, ``--starts`` starts);
``jaxelbow.fit.uncertainty.laplace`` at its optimum (MAP, Laplace, profiles); a NUTS posterior of
``--chains`` chains × ``--draws`` draws after ``--warmup`` (``jaxelbow.fit.posterior.nuts``; short:
a full run of the earlier sampler is measured in docs/fitting.md); ``jaxelbow.fit.hierarchical.hierarchical_fit``
(all subjects, seeded by the same CORA fit). Writes ``benchmarks/results/uncertainty_cost.json``.

    python benchmarks/uncertainty_cost.py [--starts 32] [--chains 2] [--warmup 100] [--draws 100]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import jax  # noqa: E402

from benchmarks import _results  # noqa: E402
from jaxelbow.formats.dataset import find_responses, read_responses  # noqa: E402
from jaxelbow.models.elbow.model import ELBOW  # noqa: E402
from jaxelbow.fit import fit, make_structure  # noqa: E402
from jaxelbow.fit.hierarchical import hierarchical_fit  # noqa: E402
from jaxelbow.fit.posterior import nuts  # noqa: E402
from jaxelbow.fit.uncertainty import laplace, samples_from_responses  # noqa: E402
from jaxelbow.reference import references_from_responses  # noqa: E402
from jaxelbow.resources import default_dataset  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=32)
    ap.add_argument("--chains", type=int, default=2)
    ap.add_argument("--warmup", type=int, default=100)
    ap.add_argument("--draws", type=int, default=100)
    args = ap.parse_args()

    with jax.enable_x64(True):
        responses = read_responses(find_responses(default_dataset()))
        targets = references_from_responses(responses, ELBOW.default_protocol)
        st = make_structure(ELBOW, "paper", tuple(targets))
        samples = samples_from_responses(responses, targets)
        rows = []
        t0 = time.perf_counter()
        res = fit(targets, st, starts=args.starts, progress=False)
        rows.append(["CORA fit (baseline)", time.perf_counter() - t0, f"{res.steps} steps, {args.starts} starts"])
        t0 = time.perf_counter()
        unc = laplace(res, samples)
        rows.append(["+ MAP, Laplace intervals, profiles", time.perf_counter() - t0,
                     f"{len(unc.profiles)} profile(s)"])
        t0 = time.perf_counter()
        post = nuts(res, samples, unc, chains=args.chains, warmup=args.warmup, draws=args.draws, progress=True)
        rhat = max((v for v in post["rhat"].values() if v is not None), default=float("nan"))
        rows.append([f"+ NUTS {args.chains} x {args.draws} after {args.warmup}", time.perf_counter() - t0,
                     f"max R-hat {rhat:.3f}, {post['divergences']} divergent"])
        t0 = time.perf_counter()
        h = hierarchical_fit(res, responses, targets, progress=True)
        rows.append([f"+ hierarchical fit, {len(h.subjects)} subjects", time.perf_counter() - t0,
                     f"{h.iterations} EM steps, {'converged' if h.converged else 'NOT converged'}"])
    base = rows[0][1]
    print(f"# uncertainty cost {_results.today()}, shipped SYNTHETIC data (5 subjects x 4 conditions x 2 trials)")
    print(f"{'stage':40s} {'wall [s]':>9s} {'x CORA fit':>11s}  note")
    for name, wall, note in rows:
        print(f"{name:40s} {wall:9.1f} {wall / base:11.2f}  {note}")
    md = _results.md_table(["stage", "wall [s]", "× the CORA fit", "note"],
                           [[n, f"{w:.1f}", f"{w / base:.2f}", note] for n, w, note in rows])
    title = ("the shipped SYNTHETIC virtual volunteers, paper structure, one process, each stage compiled "
             "as a user runs it")
    readme = [_results.caption(title), "", *md, ""]
    _results.write("uncertainty_cost", {"rows": [{"stage": n, "wall_s": w, "ratio_to_fit": w / base, "note": note}
                                                 for n, w, note in rows], "readme": readme, "targets": []})


if __name__ == "__main__":
    main()
