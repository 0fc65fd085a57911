"""``jaxelbow fit``: the main job — fit the active joint parameters to subject corridors."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from ...errors import InputError
from ._common import (add_posterior_args, add_protocol_args, add_subject_args, check_output_dir, check_output_path,
                      check_posterior_args, param_units_help, protocol_from_args, subject_from_args)

ORDER = 40

def register(sub) -> None:
    p = sub.add_parser(
        "fit",
        help="fit PID gains, damping and latency to the test corridors (default: the shipped data)",
        description="Fit the active elbow parameters to test responses by gradient descent on a "
        "differentiable CORA surrogate (optax, a batch of starts), then report exact CORA and "
        "ISO/TS 18571. With no arguments: the structured (paper-hypothesis) fit of all four "
        "conditions to the shipped virtual-volunteer dataset (synthetic).",
    )
    p.add_argument("--data", help="responses CSV, a directory holding one, or a folder of ISO-MME tests "
                   "(default: the shipped SYNTHETIC virtual volunteers)")
    p.add_argument("--conditions", help="comma-separated condition keys (default: all in the data)")
    p.add_argument("--structure", choices=("paper", "paper+kd", "paper+activation", "free"), default="paper",
                   help="paper: the paper's hypotheses as shared quantities (default); paper+kd: with the derivative "
                   "gain fitted; paper+activation: with activation dynamics (tau_tensed, tau_relaxed, not in the "
                   "paper); free: each condition its own")
    p.add_argument("--free", help="comma-separated free quantities (paper: k,c_tensed,c_ext_relaxed,kp_open,kp_closed,"
                   "ki,kd,relaxed_gain_factor,latency_closed; free: k,c_ext,c_flex,kp,ki,kd,latency)")
    p.add_argument("--objective", choices=("mean", "corridors", "trials"), default="mean",
                   help="CORA against the test mean (default), the ±1/±2 SD corridors, or averaged over trials")
    p.add_argument("--bound", action="append", metavar="NAME=LO:HI",
                   help="override a quantity's bounds, repeatable, in the SI unit of the parameter it sets ("
                   + param_units_help().replace("%", "%%") + "): e.g. kp_open and kp[open_eye_tensed] in N*m/rad, "
                   "latency_closed in s; relaxed_gain_factor is a ratio [-]")
    p.add_argument("--starts", type=int, default=64, help="number of starts, run as one batch (default 64)")
    p.add_argument("--steps", type=int, default=300, help="maximum optimiser steps (default 300)")
    p.add_argument("--learning-rate", type=float, default=0.1, help="Adam peak learning rate (default 0.1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the start sampler")
    p.add_argument("--sensitivity", action="store_true", help="also print elasticities and identifiability")
    p.add_argument("--intervals", choices=("laplace", "none"), default="laplace",
                   help="laplace (default): MAP and Laplace intervals of a Gaussian likelihood on the raw samples, "
                   "profile likelihoods for correlated pairs (docs/fitting.md); none: skip")
    p.add_argument("--bootstrap", type=int, default=0, metavar="N",
                   help="also N subject-bootstrap refits of the MAP (percentile intervals; default 0: none)")
    p.add_argument("--level", type=float, default=0.95, help="interval probability (default 0.95)")
    add_posterior_args(p)
    p.add_argument("--out", help="output directory for fit.json and fit.png (default ./fit_results; never inside "
                   "the data folder or the shipped package data unless named here)")
    p.add_argument("--model", choices=("elbow", "body"), default="elbow",
                   help="elbow (default: this command's options) or body: the whole-body fit, the same command as "
                   "`jaxelbow body fit` with its own options and defaults (`jaxelbow body fit --help`)")
    p.add_argument("--no-plot", action="store_true", help="do not write the figure")
    p.add_argument("--json", action="store_true", help="print fit.json to stdout instead of the table")
    p.add_argument("--no-progress", action="store_true", help="no progress display (on a terminal: a bar on stderr; "
                   "redirected: a plain line per tenth of the steps)")
    add_subject_args(p)
    add_protocol_args(p)
    from ._common import add_isomme_args

    add_isomme_args(p)
    p.set_defaults(func=run)


def _bounds(items):
    out = {}
    for item in items or []:
        name, sep, rng = item.partition("=")
        lo, sep2, hi = rng.partition(":")
        try:
            out[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise InputError(f"--bound {item!r} must look like NAME=LO:HI") from None
        if not (sep and sep2):
            raise InputError(f"--bound {item!r} must look like NAME=LO:HI")
    return out


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    if args.model != "elbow":  # `fit --model body` is routed to `body fit` before parsing (jaxelbow.cli)
        raise InputError(f"--model {args.model}: give it as `jaxelbow fit --model {args.model} ...` or "
                         f"`jaxelbow {args.model} fit ...`")
    from ._common import check_input_paths

    check_input_paths(("--data", args.data), ("--mapping", getattr(args, "mapping", None)))  # before JAX
    out_dir = check_output_dir(args.out or "fit_results", "--out", explicit=args.out is not None,
                               inputs=() if args.data is None else (args.data,))  # before any work
    check_output_path(out_dir / "fit.json", "--out")
    if not args.no_plot:
        check_output_path(out_dir / "fit.png", "--out")
    if not (0 < args.level < 1):
        raise InputError(f"--level {args.level!r} must lie between 0 and 1")
    for name, v in (("--starts", args.starts), ("--steps", args.steps)):  # before any output
        if v < 1:
            raise InputError(f"{name} {v!r} must be >= 1")
    if not (args.learning_rate > 0 and args.learning_rate < float("inf")):
        raise InputError(f"--learning-rate {args.learning_rate!r} must be finite and > 0")
    from ...fit.uncertainty import MAX_BOOTSTRAP

    if not 0 <= args.bootstrap <= MAX_BOOTSTRAP:
        raise InputError(f"--bootstrap {args.bootstrap!r} must be from 0 to {MAX_BOOTSTRAP}")
    if args.bootstrap and args.intervals == "none":
        raise InputError(f"--bootstrap {args.bootstrap} needs --intervals laplace")
    if args.posterior and args.intervals == "none":
        raise InputError("--posterior needs --intervals laplace (the sampler starts from the MAP)")
    check_posterior_args(args)
    if not 0 <= args.seed < 2 ** 63:
        raise InputError(f"--seed {args.seed!r} must be from 0 to 2**63 - 1")
    from ...formats.dataset import is_synthetic
    from ...models.elbow.model import ELBOW
    from ...fit import fit, make_structure
    from ...reference import references_from_responses
    from ...fit.report import (file_sha256, format_table, json_safe, read_truth, result_to_dict,
                              write_json)

    from ...resources import default_dataset

    from ._common import load_responses, reader_options

    src, responses = load_responses(args.data or default_dataset(), args)
    synthetic = is_synthetic(src)
    truth = read_truth(src) if synthetic else None  # read (and checked) before any work
    conditions = None if not args.conditions else [c.strip() for c in args.conditions.split(",") if c.strip()]
    for c in conditions or ():
        ELBOW.preset(c)  # an unknown name: one line listing the valid ones

    subject = subject_from_args(args)
    protocol = protocol_from_args(args)
    targets = references_from_responses(responses, protocol, conditions=conditions, mode=args.objective)
    free = None if not args.free else [f.strip() for f in args.free.split(",") if f.strip()]
    structure = make_structure(ELBOW, args.structure, tuple(targets), free)
    from ...fit.optimize import check_bounds

    check_bounds(structure, protocol, _bounds(args.bound))  # before any output
    if not args.json:
        print(f"fitting {structure.name} structure, {len(targets)} condition(s), {args.starts} starts, data {src}"
              + (" (SYNTHETIC virtual volunteers)" if synthetic else ""),
              file=sys.stderr)
    samples = None
    if args.intervals == "laplace":  # the raw samples in every scoring window (checked before the fit)
        from ...fit.uncertainty import samples_from_responses

        samples = samples_from_responses(responses, targets)
    result = fit(targets, structure, subject=subject, protocol=protocol,
                 starts=args.starts, seed=args.seed, max_steps=args.steps, learning_rate=args.learning_rate,
                 bounds=_bounds(args.bound), progress=not args.no_progress and (sys.stderr.isatty() or not args.json))
    unc = None
    if args.intervals == "laplace":
        from ...fit.uncertainty import laplace

        unc = laplace(result, samples, subject=subject, protocol=protocol,
                      level=args.level, bootstrap=args.bootstrap, seed=args.seed)
    post = None
    if args.posterior:
        from ...fit.posterior import nuts

        post = nuts(result, samples, unc, subject=subject, protocol=protocol,
                    chains=args.chains, warmup=args.warmup, draws=args.draws, seed=args.seed, level=args.level,
                    target_accept=args.target_accept, progress=not args.no_progress and (sys.stderr.isatty() or not args.json))
    sens = ident = None
    if args.sensitivity:
        from ...fit.analysis import identifiability, sensitivity

        sens = sensitivity(result, targets, subject=subject, protocol=protocol)
        ident = identifiability(result, targets, subject=subject, protocol=protocol)
    from ...fit.report import fit_warnings

    if post is not None:
        unc.posterior = post
    for w in fit_warnings(result) + (unc.warnings if unc else []) + (post["warnings"] if post else []):
        print(f"warning: {w}", file=sys.stderr)
    data = {"source": str(Path(src).resolve()), "synthetic": synthetic, "subjects": responses.subjects(),
            "conditions": list(targets), "n_traces": len(responses), "sha256": file_sha256(src),
            "reader": reader_options(src, args)}
    payload = result_to_dict(result, data=data, sensitivity=sens, identifiability=ident, uncertainty=unc,
                             truth=truth, subject=subject, protocol=protocol, argv=getattr(args, "argv", None))
    payload["run_time_s"] = time.perf_counter() - t0  # the whole job: reading, fitting, scoring
    write_json(out_dir / "fit.json", payload)
    fig_path = None
    if not args.no_plot:
        from ...report.fit_figure import plot_fit

        fig_path = out_dir / "fit.png"
        plot_fit(fig_path, result, targets, subject=subject, protocol=protocol, synthetic=data["synthetic"],
                 paper_cora=ELBOW.published_cora)
    if args.json:
        json.dump(json_safe(payload), sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write("\n")
        return 0
    if synthetic:
        print("scored on SYNTHETIC virtual volunteers (jaxelbow synth), not measured data")
    print(format_table(result, sensitivity=sens, identifiability=ident, uncertainty=unc, truth=truth))
    print()
    print(f"{result.steps} steps ({result.stopped}), {result.simulations} simulations, "
          f"{payload['run_time_s']:.1f} s wall")
    print(f"wrote {out_dir / 'fit.json'}" + (f" and {fig_path}" if fig_path else ""))
    return 0
