"""Throughput of exact batched CORA (``jaxelbow.metrics.cora_batch``) against a plain numpy loop.

10 000 traces x 1 000 samples (1 kHz, 0-1 s), float32, whole record as the evaluation interval.
Target (issue 3): < 2 s excluding compile on a 2-core CPU. The baseline is a straightforward numpy
loop (one trace at a time, one dot product per shift) over 100 traces, scaled to the batch; it
also cross-checks the JAX numbers on those traces.

ISO/TS 18571 (``jaxelbow.metrics.iso18571``, numba): one rating of a 1 s trace pair at 10 kHz (the
standard's rate; 10 000 samples), target < 1 s after the first call; beside it the reference
implementation objective-rating-metrics (when installed: the test extra) on 2 000 samples, the
longest it rates in seconds (it builds the whole DTW matrix), with jaxelbow on the same pair.
Writes ``benchmarks/results/score_throughput.json``.

    python benchmarks/score_throughput.py [--batch 10000] [--samples 1000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from benchmarks import _results  # noqa: E402


def numpy_cora_total(x, y, opts):
    """Baseline: exact CORA total of one trace, plain numpy (docs/scoring.md §2 formulas)."""
    n = x.size
    y_norm = np.abs(x).max()
    d = np.abs(y - x)
    inner, outer = opts.a_0 * y_norm, opts.b_0 * y_norm
    z = np.mean(np.clip((outer - d) / (outer - inner), 0, 1) ** opts.K)
    max_m = int(np.floor((1 - opts.INT_MIN) * n + 1e-9))
    best = (-np.inf, 0, 0.0, 0.0)
    for m in sorted(range(-max_m, max_m + 1), key=lambda m: (abs(m), -m)):
        xs, ys = (x[: n - m], y[m:]) if m >= 0 else (x[-m:], y[: n + m])
        ex, ey = xs @ xs, ys @ ys
        k = xs @ ys / np.sqrt(ex * ey) if ex * ey > 0 else 0.0
        if k > best[0]:
            best = (k, m, ex, ey)
    k, m, ex, ey = best
    f = abs(m) / (n - 1)
    e_p = np.clip((opts.D_MAX - f) / (opts.D_MAX - opts.D_MIN), 0, 1) ** opts.K_P
    e_g = (min(ex, ey) / max(ex, ey)) ** opts.K_G
    e_v = ((k + 1) / 2) ** opts.K_V
    e_xc = (opts.G_V * e_v + opts.G_G * e_g + opts.G_P * e_p) / (opts.G_V + opts.G_G + opts.G_P)
    return (opts.G_1 * z + opts.G_2 * e_xc) / (opts.G_1 + opts.G_2)


def _iso_rows():
    """ISO/TS 18571 timings (module docstring): rows and the 10 kHz target."""
    from jaxelbow.metrics import iso18571

    t = np.arange(0, 1.0, 1e-4)
    ref = -0.15 * np.sin(np.pi * t / 0.6) * np.exp(-1.5 * t)
    cmp_ = np.empty_like(ref)  # 0.8 x the reference, 50 ms early, held at its end
    cmp_[:-500], cmp_[-500:] = 0.8 * ref[500:], 0.8 * ref[-1]

    def best(f, *a, repeat=3):
        f(*a)  # numba compile / cache load
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            f(*a)
            times.append(time.perf_counter() - t0)
        return min(times)

    run = best(iso18571, ref, cmp_)
    rows = [{"method": "jaxelbow iso18571 (numba)", "samples": ref.size, "run_s": run}]
    n = 2000
    rows.append({"method": "jaxelbow iso18571 (numba)", "samples": n, "run_s": best(iso18571, ref[:n], cmp_[:n])})
    try:
        from objective_rating_metrics.rating import ISO18571
    except ImportError:
        print("objective-rating-metrics not installed (pip install -e '.[test]'): no reference row")
    else:
        tt = t[:n]
        peer = best(lambda: ISO18571(np.c_[tt, ref[:n]], np.c_[tt, cmp_[:n]]).overall_rating(-1), repeat=1)
        rows.append({"method": "objective-rating-metrics 1.3 (reference)", "samples": n, "run_s": peer})
    target = _results.target("one ISO/TS 18571 rating of 1 s at 10 kHz after the first call [s]", round(run, 3),
                             "< 1 s", run < 1)
    return rows, target


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batch", type=int, default=10_000)
    ap.add_argument("--samples", type=int, default=1_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--baseline", type=int, default=100, help="traces in the numpy baseline")
    args = ap.parse_args()

    import jax

    from jaxelbow.metrics import CoraOptions, cora_batch
    from benchmarks.families import random_family

    t = np.arange(args.samples) * (1.0 / args.samples)
    _, ref, ys = random_family(args.batch, seed=0, t=t)
    ys = ys.astype(np.float32)
    dt = float(t[1] - t[0])
    opts = CoraOptions(T_MIN=0.0, T_MAX=float(t[-1]))

    t0 = time.perf_counter()
    jax.block_until_ready(cora_batch(ref, ys, dt=dt, options=opts))
    first = time.perf_counter() - t0
    runs = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        out = jax.block_until_ready(cora_batch(ref, ys, dt=dt, options=opts))
        runs.append(time.perf_counter() - t0)
    run = min(runs)

    nb = min(args.baseline, args.batch)
    t0 = time.perf_counter()
    base = np.array([numpy_cora_total(ref, ys[i].astype(float), opts) for i in range(nb)])
    base_t = (time.perf_counter() - t0) * args.batch / nb
    err = float(np.max(np.abs(base - np.asarray(out.total[:nb], dtype=float))))

    iso_rows, iso_target = _iso_rows()

    what = (f"exact CORA, {args.batch} traces x {args.samples} samples, float32, {jax.device_count()} "
            f"{jax.devices()[0].platform} device(s)")
    print(what)
    print(f"{'method':<34}{'compile [s]':>12}{'run [s]':>10}{'traces/s':>12}")
    print(f"{'jax cora_batch (vmap, chunked)':<34}{first - run:>12.2f}{run:>10.3f}{args.batch / run:>12.0f}")
    print(f"{f'numpy loop ({nb} traces, scaled)':<34}{'-':>12}{base_t:>10.2f}{args.batch / base_t:>12.0f}")
    print(f"speed-up {base_t / run:.0f}x; max |jax - numpy| total over {nb} traces: {err:.2e}; "
          f"target run < 2 s: {'met' if run < 2 else 'NOT met'}")
    rows = [{"method": "jax cora_batch (vmap, chunked)", "traces": args.batch, "compile_s": first - run, "run_s": run,
             "runs_s": runs, "traces_per_s": args.batch / run},
            {"method": f"numpy loop ({nb} traces, scaled)", "traces": nb, "compile_s": None, "run_s": base_t,
             "traces_per_s": args.batch / base_t, "max_abs_diff_total": err}]
    targets = [_results.target(f"run time of {args.batch} x {args.samples} exact CORA, excluding compile [s]",
                               round(run, 3), "< 2 s", run < 2), iso_target]
    md = _results.md_table(["method", "compile [s]", "run [s]", "traces/s"],
                           [[rows[0]["method"], f"{first - run:.2f}", f"{run:.3f}", f"{args.batch / run:.0f}"],
                            [rows[1]["method"], "-", f"{base_t:.2f}", f"{args.batch / base_t:.0f}"]])
    iso_md = _results.md_table(["ISO/TS 18571, one trace pair", "samples", "run [s]"],
                               [[r["method"], str(r["samples"]), f"{r['run_s']:.3f}"] for r in iso_rows])
    print("\n".join(iso_md))
    rows += iso_rows
    readme = [_results.caption(f"{what}; best of {args.repeat}"), "", *md, "",
              f"Speed-up over the NumPy loop {base_t / run:.0f}×; largest |JAX − NumPy| of the total over {nb} "
              f"traces {err:.1e}.", "", *iso_md, "", *_results.target_lines(targets)]
    _results.write("score_throughput", {"rows": rows, "targets": targets, "readme": readme,
                                        "speedup": base_t / run})

if __name__ == "__main__":
    main()
