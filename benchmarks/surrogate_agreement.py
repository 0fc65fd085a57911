"""Agreement of the differentiable CORA surrogate with exact CORA over a random sweep.

Responses (``--family simulated``, the default): for each of the four conditions of
``jaxelbow.models.elbow.presets.CONDITIONS`` the preset's simulated hand displacement is the reference, and the
comparisons are simulated responses of random parameter sets around that preset: a broad part
(log-uniform factors 0.3-3 on kp, ki, c_ext, c_flex, k; latency uniform 0-0.1 s) and a near part
(factors 0.9-1.1 on the same five, latency preset + U(-5, 5) ms clipped at 0) so that the
exact > 0.8 region is well populated; everything stays inside ``jaxelbow.models.elbow.presets.BOUNDS``.
CORA is evaluated over the whole 0-1 s record (CoraOptions(T_MIN=0, T_MAX=1)), as the elbow
workflows do. ``--family synthetic`` uses the synthetic response family of
``benchmarks/families.py`` instead (``--n`` traces).

Targets (issue 3, item 5): Spearman >= 0.98; max |surrogate - exact| <= 0.02 for traces with
exact > 0.8. The baseline in the same run is exact CORA itself. Writes
``benchmarks/results/surrogate_agreement.json``.

    python benchmarks/surrogate_agreement.py [--family simulated|synthetic] [--per-condition 300]
        [--near-fraction 0.3] [--n 2000] [--seed 0] [--x64]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks import _results  # noqa: E402

SCALED = ("kp", "ki", "c_ext", "c_flex", "k")


def sample_params(base, n: int, near: int, rng: np.random.Generator, bounds):
    """``n`` parameter sets (dict of (n,) arrays) around ``base``: ``n - near`` broad, ``near`` close."""
    n_broad = n - near
    out = {}
    for name in SCALED:
        lo, hi = bounds[name]
        f = np.concatenate([np.exp(rng.uniform(np.log(0.3), np.log(3.0), n_broad)),
                            rng.uniform(0.9, 1.1, near)])
        out[name] = np.clip(float(getattr(base, name)) * f, max(lo, 1e-9), hi)
    lo, hi = bounds["latency"]
    lat = np.concatenate([rng.uniform(0.0, 0.1, n_broad),
                          float(base.latency) + rng.uniform(-0.005, 0.005, near)])
    out["latency"] = np.clip(lat, lo, hi)
    return out


def simulated_sweep(per_condition: int, near_fraction: float, seed: int):
    """[(condition, reference (N,), comparisons (B, N))] in mm, from the simulator."""
    import jaxelbow as je

    rng = np.random.default_rng(seed)
    near = int(round(near_fraction * per_condition))
    cases = []
    for cond in je.CONDITIONS:
        base = je.preset(cond)
        ref = 1e3 * np.asarray(je.simulate(cond, save="hand"), dtype=float)
        draws = sample_params(base, per_condition, near, rng, je.BOUNDS)
        n = per_condition
        params = base._replace(**draws, kd=np.full(n, float(base.kd)),
                               activation_tau=np.full(n, float(base.activation_tau)),
                               tau_max=np.full(n, float(base.tau_max)))
        ys = 1e3 * np.asarray(je.simulate(params, save="hand"), dtype=float)
        cases.append((cond, ref, ys))
    return cases


def agreement(ex, sf):
    from scipy.stats import spearmanr

    err = np.abs(sf - ex)
    high = ex > 0.8
    return {
        "n": ex.size,
        "rho": float(spearmanr(ex, sf).statistic),
        "max_high": float(err[high].max()) if high.any() else float("nan"),
        "n_high": int(high.sum()),
        "max_all": float(err.max()),
        "bias": float(np.mean(sf - ex)),
        "range": (float(ex.min()), float(ex.max())),
    }


def met(r) -> bool:
    """Both issue-3 targets (a set with no trace above 0.8 fails the second)."""
    return r["rho"] >= 0.98 and r["max_high"] <= 0.02


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--family", choices=("simulated", "synthetic"), default="simulated")
    ap.add_argument("--per-condition", type=int, default=300, help="simulated: sets per condition (default 300)")
    ap.add_argument("--near-fraction", type=float, default=0.3, help="simulated: share drawn with factors 0.9-1.1")
    ap.add_argument("--n", type=int, default=2000, help="synthetic: number of traces")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--x64", action="store_true", help="float64 (default float32)")
    args = ap.parse_args()

    import jax

    jax.config.update("jax_enable_x64", args.x64)
    from jaxelbow.metrics import CoraOptions, SoftCoraOptions, cora_batch, soft_cora_batch

    soft = SoftCoraOptions()
    t0 = time.perf_counter()
    if args.family == "synthetic":
        from benchmarks.families import random_family

        t, ref, ys = random_family(args.n, seed=args.seed)
        cases = [("synthetic", ref, ys)]
        T_MAX = float(t[-1])
        what = f"{args.n} synthetic elbow responses"
    else:
        cases = simulated_sweep(args.per_condition, args.near_fraction, args.seed)
        T_MAX = 1.0
        what = (f"{len(cases) * args.per_condition} simulated elbow responses ({args.per_condition} per condition, "
                f"{args.near_fraction:.0%} near the preset)")
    t_sim = time.perf_counter() - t0
    opts = CoraOptions(T_MIN=0.0, T_MAX=T_MAX)

    t0 = time.perf_counter()
    rows, all_ex, all_sf = [], [], []
    for name, ref, ys in cases:
        ex = np.asarray(cora_batch(ref, ys, dt=1e-3, options=opts).total, dtype=float)
        sf = np.asarray(soft_cora_batch(ref, ys, dt=1e-3, options=opts, soft=soft), dtype=float)
        rows.append((name, agreement(ex, sf)))
        all_ex.append(ex)
        all_sf.append(sf)
    t_score = time.perf_counter() - t0
    if len(rows) > 1:
        rows.append(("overall", agreement(np.concatenate(all_ex), np.concatenate(all_sf))))

    title = f"{what} (seed {args.seed}), {'float64' if args.x64 else 'float32'}, CORA over 0-{T_MAX:g} s"
    print(title)
    print(f"{soft}")
    head = f"{'set':<20}{'n':>6}{'exact range':>16}{'n>0.8':>7}{'Spearman':>10}{'maxerr>0.8':>12}{'maxerr':>9}{'bias':>9}{'targets':>9}"
    print(head)
    print("-" * len(head))
    for name, r in rows:
        lo, hi = r["range"]
        print(f"{name:<20}{r['n']:>6}{f'[{lo:.3f}, {hi:.3f}]':>16}{r['n_high']:>7}{r['rho']:>10.5f}"
              f"{r['max_high']:>12.5f}{r['max_all']:>9.5f}{r['bias']:>9.5f}{'PASS' if met(r) else 'FAIL':>9}")
    final = rows[-1][1]
    ok_rho, ok_err = final["rho"] >= 0.98, final["max_high"] <= 0.02
    print(f"Spearman {final['rho']:.5f} (target >= 0.98): {'PASS' if ok_rho else 'FAIL'}")
    print(f"max |surrogate - exact|, exact > 0.8: {final['max_high']:.5f} over {final['n_high']} traces "
          f"(target <= 0.02): {'PASS' if ok_err else 'FAIL'}")
    print(f"overall: {'PASS' if ok_rho and ok_err else 'FAIL'}; wall: responses {t_sim:.1f} s, score {t_score:.1f} s "
          "(incl. compile)")
    targets = [_results.target(f"Spearman rank correlation, surrogate vs exact CORA ({rows[-1][0]}, {final['n']} traces)",
                               round(final["rho"], 5), ">= 0.98", ok_rho),
               _results.target(f"max |surrogate - exact| where exact > 0.8 ({final['n_high']} traces)",
                               round(final["max_high"], 5), "<= 0.02", ok_err)]
    md = _results.md_table(
        ["set", "n", "exact range", "n > 0.8", "Spearman", "max err > 0.8", "max err", "bias", "targets"],
        [[name, r["n"], f"[{r['range'][0]:.3f}, {r['range'][1]:.3f}]", r["n_high"], f"{r['rho']:.5f}",
          f"{r['max_high']:.5f}", f"{r['max_all']:.5f}", f"{r['bias']:.5f}", _results.verdict(met(r))]
         for name, r in rows])
    readme = [_results.caption(title), "", *md, "", *_results.target_lines(targets)]
    _results.write("surrogate_agreement", {
        "rows": [dict(r, set=name, range=list(r["range"])) for name, r in rows], "targets": targets,
        "readme": readme, "soft_options": str(soft), "wall_s": {"responses": t_sim, "score": t_score}})

if __name__ == "__main__":
    main()
