"""``jaxelbow simulate``: one condition, one subject, optional parameter overrides."""

from __future__ import annotations

import argparse
import json
import sys

from ...errors import InputError
from ._common import (add_protocol_args, add_subject_args, check_figure_path, check_isomme_dir, check_output_path,
                      grid_decimals, param_units_help, parse_assignments, protocol_from_args, subject_from_args)
from ... import precision

ORDER = 10


def register(sub) -> None:
    from ...models.elbow.presets import CONDITIONS

    p = sub.add_parser(
        "simulate",
        help="simulate one jerk-loading test",
        description="Simulate the jerk-loading test (3 kg dropped onto the wrist while 5 kg is held) "
        "for one condition's parameters, optionally overridden. Prints peak hand drop, its time and "
        "the final displacement.",
    )
    p.add_argument("--condition", default=CONDITIONS[0], choices=CONDITIONS, metavar="CONDITION",
                   help=f"one of {', '.join(CONDITIONS)} (default {CONDITIONS[0]}, the paper's first column)")
    add_subject_args(p)
    p.add_argument(
        "--set",
        action="append",
        metavar="NAME=VALUE",
        help="override a parameter in SI, repeatable: " + param_units_help().replace("%", "%%"),
    )
    add_protocol_args(p)
    p.add_argument("--out", help="write the trajectory as CSV (time_s, angle_rad, hand_y_mm, torques ...)")
    p.add_argument("--plot", help="write a figure of hand displacement and torques (PNG/PDF/SVG)")
    p.add_argument("--isomme", metavar="DIR", help="also write the run as an ISO-MME test folder DIR (hand z, elbow "
                   "angle and active torque; the test is named after the folder; docs/formats.md)")
    p.add_argument("--json", action="store_true", help='print {"peak_mm", "peak_time_ms", "final_mm"} as JSON '
                   "(peak_time_ms rounded to the output grid)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:

    with precision.analysis():  # a single simulation in float64, without changing the process-wide setting
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from ...models.elbow.params import PARAM_NAMES, replace_params
    from ...models.elbow.presets import CONDITION_LABELS, preset
    from ...models.elbow.rollout import simulate, summarize_trajectory

    check_output_path(args.out, "--out")  # outputs first: nothing runs if a result could not be written
    check_figure_path(args.plot)
    iso_dir = check_isomme_dir(args.isomme, (("--out", args.out), ("--plot", args.plot)))
    subject = subject_from_args(args)
    protocol = protocol_from_args(args)
    overrides = parse_assignments(args.set, "--set")
    for key, value in overrides.items():
        if key not in PARAM_NAMES:
            raise InputError(f"unknown parameter {key!r}; valid names: {', '.join(PARAM_NAMES)}")
        if isinstance(value, str):
            raise InputError(f"--set {key}={value!r} is not a number")
    params = replace_params(preset(args.condition), **overrides)
    traj = simulate(params, subject=subject, protocol=protocol)
    s = summarize_trajectory(traj)
    t_dec = grid_decimals(protocol.output_dt * 1e3)  # times are samples of the output grid
    result = {"peak_mm": float(s.peak_y) * 1e3, "peak_time_ms": round(float(s.peak_time) * 1e3, t_dec),
              "final_mm": float(s.final_y) * 1e3}
    if not all(map(lambda v: v == v and abs(v) != float("inf"), result.values())):
        raise InputError(f"the simulation diverged (non-finite response) for parameters {params}")
    if args.out:
        from ...models.elbow.export import write_trajectory_csv
        write_trajectory_csv(args.out, traj)
    if args.plot:
        from ...report.figures import plot_trajectory
        plot_trajectory(args.plot, traj, f"{CONDITION_LABELS[args.condition]}: simulated")
    if iso_dir is not None:
        from ...formats.isomme import elbow_channels, write_test

        write_test(iso_dir.parent, iso_dir.name, elbow_channels(traj), header={
            "Title": f"jaxelbow simulate, {args.condition} (simulation, not a measurement)",
            "Type of the test": "Simulation"})
    if args.json:
        json.dump(result, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(f"condition      {args.condition}")
        print(f"subject        H = {float(subject.height_m):.3f} m, forearm+hand = {float(subject.forearm_hand_kg):.3f} kg")
        print("parameters     " + ", ".join(f"{n}={float(getattr(params, n)):g}" for n in PARAM_NAMES))
        print(f"peak drop      {result['peak_mm']:.2f} mm at {result['peak_time_ms']:.{t_dec}f} ms")
        print(f"final (t={protocol.duration * 1e3:.0f} ms) {result['final_mm']:.2f} mm")
        for label, path in (("trajectory", args.out), ("figure", args.plot), ("ISO-MME test", args.isomme)):
            if path:
                print(f"{label:14s} {path}")
    return 0
