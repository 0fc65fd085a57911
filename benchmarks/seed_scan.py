"""Which draw of the muscle-driven generator is shipped: a scan of seeds against Table 2.

The generator and its calibration are fixed (``jaxelbow.synth.muscle.MuscleSettings`` with the shipped
trial scales); only the seed varies. For each seed the dataset's own intra-subject table (CORA of
trial 2 against trial 1, 0–1000 ms, five subjects: ``jaxelbow.synth.pid.intra_subject_cora``) is set
against Table 2's printed means and SDs, and the peak of each condition's mean trace (depth and
time) against the paper's model (its Table 3 parameters: ``reference_peaks``). A seed *meets Table 2*
when in every condition its mean and its SD lie within 0.05 of the printed ones and its mean peak
within 20 % of the paper model's in depth and in time (issue "what a researcher sees first").

The shipped dataset is the seed that meets them with the smallest largest deviation of a mean or an
SD: a choice by nearness to Table 2, which docs/muscle.md states; the expectation over all scanned
seeds is printed beside it (the baseline: what a draw gives on average). Writes
``benchmarks/results/seed_scan.json``.

    python benchmarks/seed_scan.py [--first 0] [--count 512] [--batch 32]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from benchmarks import _results  # noqa: E402
from jaxelbow.models.elbow.presets import CONDITIONS, PAPER_INTRA_SUBJECT_CORA_MEAN  # noqa: E402
from jaxelbow.synth.muscle import PAPER_TABLE2_SD, MuscleSettings, calibration_report, generate_many, reference_peaks  # noqa: E402

TOL_CORA = 0.05
TOL_PEAK = 0.20


def seed_row(seed: int, data, ref) -> dict:
    """One draw's own table and mean-trace peaks (the calibration's checks on this one dataset) and
    whether it meets Table 2 by this scan's tolerances."""
    report = calibration_report([data], ref)
    row = {"seed": seed}
    worst = 0.0
    ok = True
    for c in CONDITIONS:
        a, p = report["cora"][c], report["peaks"][c]
        depth = p["peak_m"] / p["ref_peak_m"] - 1.0
        when = p["time_s"] / p["ref_time_s"] - 1.0
        row[c] = {"mean": a["mean"], "sd": a["sd"], "peak_mm": p["peak_m"] * 1e3, "peak_ms": p["time_s"] * 1e3,
                  "peak_depth_rel": depth, "peak_time_rel": when}
        dm, dsd = a["mean"] - a["paper_mean"], a["sd"] - a["paper_sd"]
        worst = max(worst, abs(dm), abs(dsd))
        ok &= abs(dm) <= TOL_CORA and abs(dsd) <= TOL_CORA and abs(depth) <= TOL_PEAK and abs(when) <= TOL_PEAK
    row["max_cora_deviation"] = worst
    row["meets_table2"] = bool(ok)
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--count", type=int, default=512)
    ap.add_argument("--batch", type=int, default=32, help="seeds simulated in one batched run")
    ap.add_argument("--baseline-seed", type=int, default=2016, help="the previously shipped seed, shown beside")
    args = ap.parse_args()
    ref = reference_peaks()
    base = MuscleSettings()
    rows = []
    t0 = time.perf_counter()
    seeds = list(range(args.first, args.first + args.count))
    if args.baseline_seed not in seeds:
        seeds.append(args.baseline_seed)
    i = 0
    while i < len(seeds):
        # consecutive seeds go in one batch (generate_many draws seed .. seed + n - 1)
        n = 1
        while n < args.batch and i + n < len(seeds) and seeds[i + n] == seeds[i] + n:
            n += 1
        sets = generate_many(dataclasses.replace(base, seed=seeds[i]), n_seeds=n)
        for k, data in enumerate(sets):
            rows.append(seed_row(seeds[i] + k, data, ref))
        i += n
        print(f"  {i}/{len(seeds)} seeds, {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    scanned = [r for r in rows if args.first <= r["seed"] < args.first + args.count]
    meet = sorted((r for r in scanned if r["meets_table2"]), key=lambda r: r["max_cora_deviation"])
    chosen = meet[0] if meet else None
    baseline = next(r for r in rows if r["seed"] == args.baseline_seed)
    expect = {c: {k: float(np.mean([r[c][k] for r in scanned])) for k in ("mean", "sd", "peak_mm", "peak_ms")}
              for c in CONDITIONS}

    def line(label, get):
        return f"| {label} | " + " | ".join(get(c) for c in CONDITIONS) + " |"

    readme = [_results.caption(f"{len(scanned)} seeds, {time.perf_counter() - t0:.0f} s"), "",
              f"Seeds {args.first}–{args.first + args.count - 1} of the muscle-driven generator (shipped calibration): "
              f"{len(meet)} of {len(scanned)} meet Table 2 (every condition's intra-subject mean and SD within "
              f"{TOL_CORA} of the printed ones, the mean trace's peak within {TOL_PEAK:.0%} of the paper's model in depth "
              f"and time); shipped: seed {chosen['seed'] if chosen else '-'}.",
              "",
              "| intra-subject CORA, mean / SD | " + " | ".join(CONDITIONS) + " |",
              "|---|" + "---|" * len(CONDITIONS),
              line("Table 2 (printed)", lambda c: f"{PAPER_INTRA_SUBJECT_CORA_MEAN[c]:.3f} / {PAPER_TABLE2_SD[c]:.3f}")]
    if chosen:
        readme.append(line(f"seed {chosen['seed']} (shipped)", lambda c: f"{chosen[c]['mean']:.3f} / {chosen[c]['sd']:.3f}"))
    readme += [line(f"seed {baseline['seed']} (shipped before)",
                    lambda c: f"{baseline[c]['mean']:.3f} / {baseline[c]['sd']:.3f}"),
               line(f"mean over the {len(scanned)} seeds", lambda c: f"{expect[c]['mean']:.3f} / {expect[c]['sd']:.3f}")]
    print("\n".join(readme))
    targets = [{"what": "a scanned seed meets Table 2", "value": len(meet), "target": ">= 1", "pass": bool(meet)}]
    _results.write("seed_scan", {"rows": rows, "targets": targets, "readme": readme,
                                 "chosen_seed": chosen["seed"] if chosen else None,
                                 "meeting": [r["seed"] for r in meet], "expectation": expect,
                                 "reference_peaks": {c: [ref[c][0] * 1e3, ref[c][1] * 1e3] for c in CONDITIONS},
                                 "wall_s": time.perf_counter() - t0})


if __name__ == "__main__":
    main()
