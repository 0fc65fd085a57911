"""``jaxelbow corridors``: per-condition test corridors (mean, +/-1 SD, +/-2 SD) as in the paper's Fig. 3."""

from __future__ import annotations

import argparse


ORDER = 45


def register(sub) -> None:
    p = sub.add_parser(
        "corridors",
        help="per-condition corridors (mean, +/-1 SD, +/-2 SD) from test responses",
        description="Corridors as in the paper's Fig. 3: per condition, each subject's trials are interpolated "
        "onto a uniform grid and averaged, then the mean and sample SD over the subjects give the inner "
        "(mean +/- 1 SD) and outer (mean +/- 2 SD) corridors. By default the grid covers the record 0-1000 ms "
        "cut to every trial's own time range (no extrapolation); --t-start/--t-end set it explicitly.",
    )
    p.add_argument("--data", metavar="DIR|CSV",
                   help="a responses CSV (subject, condition, trial, time_s, hand_y_mm) or a folder holding one "
                   "responses*.csv, or a folder of ISO-MME tests (with --mapping/--channel; docs/formats.md); "
                   "default: the shipped SYNTHETIC virtual volunteers, as for `jaxelbow fit`")
    p.add_argument("--out", metavar="CSV", help="write the corridors CSV here (default: ./corridors.csv in the current "
                   "folder; never into the data folder unless named here)")
    p.add_argument("--plot", metavar="FIG", help="also write a Fig. 3 style figure (PNG/PDF/SVG)")
    p.add_argument("--grid-dt", type=float, default=0.001, help="grid step [s] (default 0.001)")
    p.add_argument("--t-start", type=float, help="grid start [s] (default: max(0, latest trial start))")
    p.add_argument("--t-end", type=float, help="grid end [s] (default: min(1.0, earliest trial end))")
    p.add_argument("--pool-trials", action="store_true",
                   help="pool all trials instead of averaging each subject's trials first")
    p.add_argument("--method", choices=("meansd", "arcgen"), default="meansd",
                   help="meansd (default): mean +/- 1 and 2 SD on the time grid; arcgen: also the arc-length corridors "
                   "of ARCGen (Hartlen & Cronin 2022; the optional GPL package: pip install 'jaxelbow[arcgen]'), "
                   "written to --arc-out; CORA keeps rating against the time-based corridors")
    p.add_argument("--arc-out", metavar="CSV", help="with --method arcgen: the arc-length corridors CSV (default: "
                   "corridors_arcgen.csv beside --out, or in the current folder)")
    p.add_argument("--arc-points", type=int, default=250, help="ARCGen resampling points (default 250)")
    p.add_argument("--arc-resolution", type=int, default=250, help="ARCGen corridor grid resolution (default 250)")
    p.add_argument("--no-progress", action="store_true", help="no progress display for the ARCGen corridors (on a "
                   "terminal: a bar on stderr; redirected: a line per tenth)")
    from ._common import add_isomme_args

    add_isomme_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ...formats.dataset import condition_corridors, find_responses, is_synthetic, write_corridors
    from ...errors import InputError
    from ...formats.isomme import is_isomme
    from ...resources import default_dataset
    from ._common import check_figure_path, check_output_path, load_responses

    data = args.data if args.data is not None else default_dataset()  # the shipped data, as `fit` finds them
    iso = is_isomme(data)
    src = Path(data) if iso else find_responses(data)
    # outputs first, before any work; a default never lands in the data folder or the shipped data
    out = check_output_path(args.out or "corridors.csv", "--out", explicit=args.out is not None,
                            inputs=[src if iso else src.parent])
    arc_out = None
    if args.method == "arcgen":
        # every file it writes goes beside --out when --out is given
        default_arc = out.with_name("corridors_arcgen.csv") if args.out is not None else Path("corridors_arcgen.csv")
        arc_out = check_output_path(args.arc_out or default_arc, "--arc-out",  # beside a named --out: its folder was chosen
                                    explicit=args.arc_out is not None or args.out is not None,
                                    inputs=[src if iso else src.parent])
        if arc_out.resolve() == out.resolve():
            raise InputError(f"--arc-out {arc_out} is the --out file")
        from ...arclength import _arcgen

        _arcgen()  # missing package: one line, before any work
    elif args.arc_out is not None:
        raise InputError("--arc-out needs --method arcgen")
    check_figure_path(args.plot)
    src, responses = load_responses(src, args)
    corridors = condition_corridors(responses, grid_dt=args.grid_dt, t_start=args.t_start, t_end=args.t_end,
                                    average_trials=not args.pool_trials)
    synthetic = is_synthetic(src)
    arcs = None
    if arc_out is not None:
        from ...arclength import arcgen_corridors, write_arc_corridors

        arcs = arcgen_corridors(responses, grid_dt=args.grid_dt, average_trials=not args.pool_trials,
                                n_points=args.arc_points, resolution=args.arc_resolution, t_start=args.t_start,
                                t_end=args.t_end, progress=not args.no_progress)
    write_corridors(out, corridors)
    if arcs is not None:
        write_arc_corridors(arc_out, arcs)
    print(f"responses  {src} ({len(responses)} trials, subjects {responses.subjects()})"
          + ("  [SYNTHETIC virtual volunteers]" if synthetic else ""))
    print(f"statistic  {'all trials pooled' if args.pool_trials else 'per subject: trials averaged first'}; "
          "mean +/- 1 SD (inner), +/- 2 SD (outer), sample SD (n - 1)")
    for cond, (c, n) in corridors.items():
        print(f"  {cond:<20} grid {c.time[0]:.4f}..{c.time[-1]:.4f} s step {args.grid_dt:g} s ({c.time.size} points), "
              f"n = {n}, mean peak {c.mean.min() * 1e3:.1f} mm")
    print(f"corridors  {out}")
    if arcs is not None:
        print(f"arc-length {arc_out} (ARCGen, 1 and 2 SD; for figures and export: CORA rates the time-based corridors)")
    if args.plot:
        from ...report.figures import plot_corridor_kinds, plot_corridors

        label = "(synthetic virtual volunteers)" if synthetic else None
        if arcs is not None:
            plot_corridor_kinds(args.plot, corridors, arcs, label=label)
        else:
            plot_corridors(args.plot, corridors, label=label, responses=responses)
        print(f"figure     {args.plot}")
    return 0
