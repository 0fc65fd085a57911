"""``jaxelbow score``: rate a simulated response against test data with CORA and/or ISO/TS 18571.

Input formats (the first header row decides; ``#`` lines are comments):

* ``--sim``: a signal CSV with ``time_s`` and the signal column (``hand_y_mm`` by default,
  ``--column`` picks another): the layout ``jaxelbow simulate --out`` writes.
* ``--test``, one of
  - a signal CSV like the simulation's (one test trace);
  - the tidy responses CSV (``subject, condition, trial, time_s, hand_y_mm``, as shipped and as
    ``jaxelbow synth`` writes), rated over the record of the paper's figures, 0-1 s;
    ``--condition`` picks the condition (required when the file holds several), ``--subject`` and
    ``--trial`` narrow the selection. One trace is rated as it is;
    several subjects become the paper's reference (the subjects' mean, each subject's trials
    averaged first, with ±1/±2 SD corridors);
  - a corridors CSV (``condition, time_s, mean_mm, sd_mm, inner/outer_lower/upper_mm, n_traces``,
    as ``jaxelbow corridors`` writes), with ``--condition``.

Columns ending in ``_mm`` are millimetres and ``_deg`` degrees; they are converted to SI on reading.
Both signals go onto one uniform grid (step: the finer of the files' mean steps, linear
interpolation). ``--mode``: ``mean`` (CORA's a_0/b_0 bands around the test mean; default for traces
and responses), ``corridors`` (the test corridors as CORA's bands; default for a corridors file) or
``trials`` (mean CORA over the selected trials). The CORA interval is the test's whole record, cut
to T_MIN/T_MAX where a ``--cora-params`` file sets them. If the simulation does not cover that
interval the command refuses (exit 2) unless ``--overlap-only`` is given, which rates the overlap
and says so on stderr. ``--json`` prints the ratings and the interval used.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys

from ...errors import InputError
from ... import precision

ORDER = 20

_UNIT_SCALE = {"_mm": 1e-3, "_deg": math.pi / 180, "_ms": 1e-3}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "score",
        help="rate a simulation CSV against test data (CORA, ISO/TS 18571)",
        description=__doc__.split("\n\n", 1)[0].replace("``", ""),
        epilog=__doc__.split("\n\n", 1)[1].replace("``", ""),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--test", required=True, metavar="TEST.csv", help="test data: a signal, responses or corridors CSV, or a folder of ISO-MME tests")
    p.add_argument("--sim", required=True, metavar="SIM.csv", help="comparison (simulation) signal CSV")
    p.add_argument("--metric", choices=("cora", "iso18571", "both"), default="both", help="which rating (default both)")
    p.add_argument("--cora-params", metavar="FILE", help="CORAplus 4.x parameter file (GLOBAL_PARAMETERS block)")
    p.add_argument("--column", default="hand_y_mm", help="signal column of the signal CSVs (default hand_y_mm)")
    p.add_argument("--condition", help="condition to rate in a responses or corridors file")
    p.add_argument("--subject", type=int, action="append", help="subject id(s) of a responses file (repeatable)")
    p.add_argument("--trial", type=int, action="append", help="trial number(s) of a responses file (repeatable)")
    p.add_argument("--mode", choices=("mean", "corridors", "trials"), help="how to rate (default: see below)")
    p.add_argument("--overlap-only", action="store_true",
                   help="rate only the overlap when the simulation does not cover the test's interval")
    p.add_argument("--json", action="store_true", help="print the ratings and the interval as JSON")
    from ._common import add_isomme_args

    add_isomme_args(p)
    p.set_defaults(func=run)


def _unit_scale(column: str) -> float:
    for suffix, scale in _UNIT_SCALE.items():
        if column.endswith(suffix):
            return scale
    return 1.0


def read_signal_csv(path: str, column: str):
    """(time [s], values in SI) from a CSV with a header row holding ``time_s`` and ``column``."""
    import numpy as np

    try:
        fh = open(path, newline="", encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    with fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise InputError(f"{path}: empty file")
    header = [h.strip() for h in rows[0]]
    for name in ("time_s", column):
        if name not in header:
            raise InputError(f"{path}: no column {name!r} in header {header}")
    it, iv = header.index("time_s"), header.index(column)
    t, v = [], []
    for lineno, row in enumerate(rows[1:], 2):
        try:
            t.append(float(row[it]))
            v.append(float(row[iv]))
        except (IndexError, ValueError):
            raise InputError(f"{path}:{lineno}: not a number in column {'time_s' if len(t) == len(v) else column!r}: "
                             f"{row!r}") from None
    t, v = np.asarray(t), np.asarray(v)
    if t.size < 2:
        raise InputError(f"{path}: only {t.size} data rows")
    for name, arr in (("time_s", t), (column, v)):
        if not np.isfinite(arr).all():
            raise InputError(f"{path}: non-finite value in column {name!r} (row {int(np.argmax(~np.isfinite(arr))) + 2})")
    if not (np.diff(t) > 0).all():
        raise InputError(f"{path}: time_s is not strictly increasing (row {int(np.argmax(np.diff(t) <= 0)) + 3})")
    return t, v * _unit_scale(column)


def _pick_condition(have, args, path) -> str:
    if args.condition is None:
        if len(have) != 1:
            raise InputError(f"{path} holds conditions {', '.join(have)}: pick one with --condition")
        return have[0]
    if args.condition not in have:
        raise InputError(f"--condition {args.condition!r} is not in {path} (it has {', '.join(have)})")
    return args.condition


def _last_time(path: str) -> float:
    """The largest ``time_s`` in a CSV (any of the accepted layouts)."""
    from ...reference import csv_header

    header = csv_header(path)
    if "time_s" not in header:
        raise InputError(f"{path}: no column 'time_s' in header {header}")
    i, last = header.index("time_s"), -math.inf
    with open(path, newline="", encoding="utf-8-sig") as fh:
        rows = (r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#"))
        next(rows)
        for lineno, row in enumerate(rows, 2):
            try:
                last = max(last, float(row[i]))
            except (IndexError, ValueError):
                raise InputError(f"{path}:{lineno}: not a number in column 'time_s': {row!r}") from None
    if not math.isfinite(last):
        raise InputError(f"{path}: no data rows")
    return last


class _Grid:
    """The output grid of the comparison: samples i·dt, i = 0 … n−1 (what a Protocol offers a Reference)."""

    def __init__(self, dt: float, n: int):
        self.output_dt, self.n_outputs, self.duration = dt, n, (n - 1) * dt


def _reference(args, grid, interval, opts):
    """The Reference of the test file on ``grid`` inside ``interval``; also says what was selected."""
    from ...reference import reference_from_trace, references_from_corridors, references_from_responses

    from ...reference import csv_header
    from ...formats import dataset

    iso = getattr(args, "iso_responses", None) is not None
    header = set(dataset.RESPONSE_COLUMNS) if iso else set(csv_header(args.test))

    if set(dataset.RESPONSE_COLUMNS) <= header:
        # test responses are rated over the record of the paper's figures (0-1 s) unless T_MIN/T_MAX say
        window = dataset.RECORD_WINDOW
        interval = (max(interval[0], window[0]) if opts.T_MIN is None else interval[0],
                    min(interval[1], window[1]) if opts.T_MAX is None else interval[1])
        responses = args.iso_responses if iso else dataset.read_responses(args.test)
        cond = _pick_condition(responses.conditions(), args, args.test)
        keys = [k for k in responses if k[1] == cond and (args.subject is None or k[0] in args.subject)
                and (args.trial is None or k[2] in args.trial)]
        if not keys:
            raise InputError(f"{args.test}: no trial of {cond} matches --subject {args.subject} --trial {args.trial}")
        picked = dataset.ResponseSet.from_traces({k: responses[k] for k in keys}, source=str(args.test))
        what = f"{cond}, {len(keys)} trial(s) of subject(s) {', '.join(map(str, picked.subjects()))}"
        if len(keys) == 1 and (args.mode or "mean") == "mean":
            t, y = responses[keys[0]]
            return reference_from_trace(cond, t, y, grid, cora_options=opts, source=str(args.test), interval=interval), what
        if len(picked.subjects()) < 2:
            raise InputError(f"{args.test}: {len(keys)} trials of one subject; pick one with --trial, or select "
                             "at least 2 subjects to rate against their mean")
        return references_from_responses(picked, grid, conditions=[cond], mode=args.mode or "mean",
                                         interval=interval, cora_options=opts)[cond], what
    if set(dataset.CORRIDOR_COLUMNS) <= header:
        counts = dataset.read_corridors(args.test, with_counts=True)
        cond = _pick_condition(list(counts), args, args.test)
        if args.mode == "trials":
            raise InputError(f"--mode trials needs individual trials; {args.test} holds corridors")
        return references_from_corridors({cond: counts[cond][0]}, grid, mode=args.mode or "corridors", interval=interval,
                                         cora_options=opts, n_subjects={cond: counts[cond][1]},
                                         source=str(args.test))[cond], f"{cond} corridors"
    if args.mode in ("corridors", "trials"):
        raise InputError(f"--mode {args.mode} needs a responses or corridors file; {args.test} is one signal")
    t, y = read_signal_csv(args.test, args.column)
    return reference_from_trace("test", t, y, grid, cora_options=opts, source=str(args.test), interval=interval), \
        f"one trace, column {args.column}"


def run(args: argparse.Namespace) -> int:

    with precision.analysis():  # full-precision ratings, without changing the process-wide setting
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    import numpy as np

    from ...formats import dataset
    from ...metrics import CoraOptions, read_coraplus_parameters
    from ...reference import csv_header, iso_score, score

    opts = read_coraplus_parameters(args.cora_params) if args.cora_params else CoraOptions()
    t_sim, y_sim = read_signal_csv(args.sim, args.column)
    step = float(np.mean(np.diff(t_sim)))
    from ...formats.isomme import is_isomme
    from ._common import load_responses, refuse_isomme_options

    args.iso_responses = None
    if is_isomme(args.test):  # a folder of ISO-MME tests: read once, rated like a responses file
        args.iso_responses = load_responses(args.test, args, "--test")[1]
        test_kind = list(dataset.RESPONSE_COLUMNS)
        last_test = max(float(t[-1]) for t, _ in args.iso_responses.values())
    else:
        refuse_isomme_options(args, args.test, "--test")
        test_kind = csv_header(args.test)
        last_test = None
    if "time_s" in test_kind and not ({"subject", "condition"} & set(test_kind)):
        t_test, _ = read_signal_csv(args.test, args.column)
        step = min(step, float(np.mean(np.diff(t_test))))
    step = float(f"{step:.6g}")  # a file's mean step, to the precision its times are written with
    lo = -math.inf if opts.T_MIN is None else float(opts.T_MIN)
    hi = math.inf if opts.T_MAX is None else float(opts.T_MAX)
    n = int(math.floor(t_sim[-1] / step + 1e-9)) + 1
    grid = _Grid(step, n)
    # the test's own window first (on a grid long enough for the test), then the simulation's cover of it
    last_test = _last_time(args.test) if last_test is None else last_test
    n_test = int(math.floor(max(last_test, t_sim[-1]) / step + 1e-9)) + 1
    ref, what = _reference(args, _Grid(step, n_test), (lo, hi), opts)
    want = (float(ref.time[0]), float(ref.time[-1]))
    got = (max(want[0], float(t_sim[0])), min(want[1], float(t_sim[-1])))
    tol = 1e-9 * max(1.0, abs(want[1]))  # the same tolerance as the rated samples' own (below)
    if got[0] > want[0] + tol or got[1] < want[1] - tol or ref.i1 > n:
        msg = (f"the simulation {args.sim} covers [{t_sim[0]:.6g}, {t_sim[-1]:.6g}] s but the test's interval is "
               f"[{want[0]:.6g}, {want[1]:.6g}] s")
        if not args.overlap_only:
            raise InputError(msg + "; pass --overlap-only to rate the overlap only")
        print(f"jaxelbow score: warning: {msg}; rating the overlap [{got[0]:.6g}, {got[1]:.6g}] s only", file=sys.stderr)
        ref, what = _reference(args, grid, (max(lo, got[0]), min(hi, got[1])), opts)
    t_grid = np.arange(n) * step
    inside = (t_grid >= t_sim[0] - 1e-9) & (t_grid <= t_sim[-1] + 1e-9)
    y = np.interp(t_grid, t_sim, y_sim)
    y[~inside] = np.nan  # never rated: the reference window lies inside the simulation's range
    channel = ref.channels[0].name
    out: dict = {}
    decimals = max(0, -int(math.floor(math.log10(step))) + 1)
    interval = [round(float(ref.time[0]), decimals), round(float(ref.time[-1]), decimals)]
    if args.metric in ("cora", "both"):
        r = score(ref, {channel: y[None, :]}, "exact")
        out["cora"] = {k: float(v[0]) for k, v in r._asdict().items()}
    if args.metric in ("iso18571", "both"):
        r = iso_score(ref, {channel: y})
        out["iso18571"] = {k: (float(v) if not isinstance(v, str) else v) for k, v in r._asdict().items()}
    out["interval_s"] = interval
    out["mode"] = ref.mode
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"test: {args.test} ({what})  sim: {args.sim}  column: {args.column}")
    print(f"  grid: step {step:.6g} s (linear interpolation of both files onto it); "
          f"rated over [{interval[0]:g}, {interval[1]:g}] s, mode {ref.mode}")
    for metric in ("cora", "iso18571"):
        if metric not in out:
            continue
        print(f"{metric}:")
        for k, v in out[metric].items():
            print(f"  {k:<18} {v:.4f}" if isinstance(v, float) and math.isfinite(v) else f"  {k:<18} {v}")
    return 0
