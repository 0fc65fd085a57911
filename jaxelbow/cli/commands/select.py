"""``jaxelbow select``: which fit structure do the data support (model selection table)."""

from __future__ import annotations

import argparse
import sys
import time

from ...errors import InputError

ORDER = 42


def register(sub) -> None:
    p = sub.add_parser(
        "select",
        help="compare fit structures: CORA, ISO/TS 18571, AIC/BIC and held-out-trial scores",
        description="Model selection (docs/fitting.md#model-selection): fit each candidate structure to all trials "
        "and to trial 1 alone, and tabulate exact CORA, ISO/TS 18571, the Gaussian log-likelihood with AIC and BIC "
        "at the MAP, and the scores of the trial-1 fit on trial 2, which it has not seen. Default: the paper "
        "structure, paper+kd, paper+activation and free on the shipped SYNTHETIC virtual volunteers. Writes "
        "selection.json and selection.csv.",
    )
    p.add_argument("--data", help="responses CSV, a directory holding one, or a folder of ISO-MME tests (default: the shipped SYNTHETIC "
                   "virtual volunteers); needs trials 1 and 2")
    p.add_argument("--candidates", default="paper,paper+kd,paper+activation,free",
                   help="comma-separated structures (default paper,paper+kd,paper+activation,free)")
    p.add_argument("--conditions", help="comma-separated condition keys (default: all in the data)")
    p.add_argument("--starts", type=int, default=32, help="starts per fit (default 32)")
    p.add_argument("--steps", type=int, default=300, help="maximum optimiser steps per fit (default 300)")
    p.add_argument("--seed", type=int, default=0, help="seed of the start sampler")
    p.add_argument("--out", help="output folder for selection.json and selection.csv (default ./selection)")
    p.add_argument("--model", choices=("elbow", "body"), default="elbow",
                   help="elbow (default: this command's options) or body: the same command as `jaxelbow body select` "
                   "with its own options and defaults (`jaxelbow body select --help`)")
    p.add_argument("--no-progress", action="store_true", help="no progress display")
    from ._common import add_isomme_args

    add_isomme_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ._common import check_input_paths, check_output_dir, check_output_path

    if args.model != "elbow":  # `select --model body` is routed to `body select` before parsing (jaxelbow.cli)
        raise InputError(f"--model {args.model}: give it as `jaxelbow select --model {args.model} ...` or "
                         f"`jaxelbow {args.model} select ...`")
    t0 = time.perf_counter()
    check_input_paths(("--data", args.data), ("--mapping", getattr(args, "mapping", None)))  # before JAX
    out_dir = check_output_dir(args.out or "selection", "--out", explicit=args.out is not None,
                               inputs=() if args.data is None else (args.data,))
    for name in ("selection.json", "selection.csv"):
        check_output_path(out_dir / name, "--out")
    candidates = [c.strip() for c in args.candidates.split(",") if c.strip()]
    if not candidates:
        raise InputError(f"--candidates {args.candidates!r} names no structure")
    if len(set(candidates)) != len(candidates):
        raise InputError(f"--candidates {args.candidates!r} names a structure twice")
    for name, v in (("--starts", args.starts), ("--steps", args.steps)):
        if v < 1:
            raise InputError(f"{name} {v!r} must be >= 1")
    from ...formats.dataset import is_synthetic
    from ...models.elbow.model import ELBOW
    from ...fit.report import file_sha256, write_json
    from ...fit.selection import compare, format_selection, selection_record, write_selection_csv
    from ...structure import make_structure
    from ...resources import default_dataset

    for name in candidates:  # a bad name: one line, before the data are read or anything is printed
        make_structure(ELBOW, name)
    conditions = None if not args.conditions else [c.strip() for c in args.conditions.split(",") if c.strip()]
    for c in conditions or ():
        ELBOW.preset(c)
    from ._common import load_responses

    src, responses = load_responses(args.data or default_dataset(), args)
    synthetic = is_synthetic(src)
    print(f"comparing {', '.join(candidates)} on {src}" + (" (SYNTHETIC virtual volunteers)" if synthetic else ""),
          file=sys.stderr)

    def report(name, stage):
        print(f"  fitting {name}: {stage}", file=sys.stderr)

    rows = compare(responses, ELBOW, candidates, conditions=conditions, starts=args.starts, max_steps=args.steps,
                   seed=args.seed, progress=not args.no_progress and sys.stderr.isatty(), report=report)
    payload = selection_record(ELBOW, rows, data={"source": str(src), "synthetic": synthetic, "sha256": file_sha256(src),
                                                  "subjects": responses.subjects(), "n_traces": len(responses)},
                               settings={"starts": args.starts, "steps": args.steps, "seed": args.seed},
                               model_record=ELBOW.fit_record(ELBOW.default_subject, ELBOW.default_protocol),
                               argv=getattr(args, "argv", None), run_time_s=time.perf_counter() - t0)
    write_json(out_dir / "selection.json", payload)
    write_selection_csv(out_dir / "selection.csv", rows, synthetic)
    print(format_selection(rows, synthetic=synthetic))
    print()
    print(f"{time.perf_counter() - t0:.0f} s wall; wrote {out_dir / 'selection.json'} and {out_dir / 'selection.csv'}")
    return 0


