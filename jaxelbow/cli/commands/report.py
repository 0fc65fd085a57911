"""``jaxelbow report``: one self-contained HTML validation report of a fit (and a sweep)."""

from __future__ import annotations

import argparse
import sys

ORDER = 50


def register(sub) -> None:
    p = sub.add_parser(
        "report",
        help="write a self-contained HTML validation report of a fit (corridors, CORA and ISO/TS 18571 tables)",
        description="Re-simulate every condition of a fit from its fit.json (parameters, protocol, subject), re-read "
        "the data it names (or --data), rate each simulation with exact CORA and ISO/TS 18571 against the reference "
        "the fit used, and write one HTML file with, per condition, the test corridors and the simulated response, "
        "every sub-rating beside the value fit.json recorded, then the fitted quantities with their intervals, the "
        "warnings and the provenance. The file holds its figures (no server, no network).",
    )
    p.add_argument("--fit", required=True, metavar="FIT.json", help="a fit.json of `jaxelbow fit` (schema 4 or later)")
    p.add_argument("--out", required=True, metavar="REPORT.html", help="the HTML file to write (replaced atomically)")
    p.add_argument("--data", metavar="CSV|DIR", help="read the test data here instead of fit.json's data.source "
                   "(read the way the fit read them: CSV, or ISO-MME with the fit's mapping/channel options)")
    p.add_argument("--sweep", metavar="TABLE.parquet", help="also summarise a sweep table (distributions, best sets)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ._common import check_input_paths, check_output_path

    check_input_paths(("--fit", args.fit), ("--data", args.data), ("--sweep", args.sweep))  # before JAX
    check_output_path(args.out, "--out")
    from pathlib import Path

    from ...errors import InputError

    for opt, other in (("--fit", args.fit), ("--data", args.data), ("--sweep", args.sweep)):
        if other is not None and Path(other).resolve() == Path(args.out).resolve():
            raise InputError(f"--out {args.out} is the {opt} file")
    from ...report.html import write_report

    scores = write_report(args.out, args.fit, data=args.data, sweep=args.sweep)
    for c, s in scores.items():
        print(f"{c:<20} CORA {s['cora']['total']:.3f}  ISO/TS 18571 {s['iso18571']['overall']:.3f}")
    print(f"wrote {args.out}", file=sys.stdout)
    return 0
