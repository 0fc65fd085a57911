"""``jaxelbow population``: sampled subjects x control distributions -> predicted corridors, Fig. 3 style
figure, and the share of response variance due to anthropometry vs control (jaxelbow.sweep.population)."""

from __future__ import annotations

import argparse
import json

import numpy as np

from ..errors import InputError

ORDER = 45

#: What ``population`` writes into its --out folder.
OUTPUT_FILES = ("predicted_corridors.csv", "population_summary.json", "fig3_population.png")
#: What ``population --model body`` writes there.
BODY_OUTPUT_FILES = ("predicted_corridors.csv", "population_summary.json", "body_population.png")


def register(sub) -> None:
    p = sub.add_parser(
        "population",
        help="population study: predicted corridors and anthropometry vs control variance shares",
        description="Sample N subjects (stature and forearm+hand mass ~ Normal, default the Table 1 mean and SD "
        "of data/subjects.csv) crossed with control parameters (kp, ki, c_ext x lognormal(0, cv), latency + "
        "N(0, latency_sd)) around each condition's preset; simulate (float32), write the predicted corridors "
        "(mean +/- 1 and 2 SD), a Fig. 3 style figure against the test corridors, and first-order Sobol "
        "shares of the peak drop's variance (anthropometry vs control; 3 N simulations per condition). "
        "--model body: stature and body mass ~ Normal (default Table 1's), sex by --female-share, crossed with "
        "per-group kp, ki and latency and the passive damping scale; predicted corridors of head x, T1 x and head "
        "pitch and the variance shares of their peaks (model predictions: no test data).",
    )
    p.add_argument("--model", choices=("elbow", "body"), default="elbow",
                   help="elbow (default) or body: the whole-body occupant in a vehicle scenario (stature, body mass and "
                   "sex x per-group gains, latencies and passive damping; docs/body.md)")
    p.add_argument("--n-subjects", type=int, metavar="N",
                   help="population size (default 1000 for the elbow, 100 for the body; 3 N runs per condition)")
    p.add_argument("--conditions", nargs="+", metavar="CONDITION",
                   help="conditions (default all four of the model)")
    p.add_argument("--reference", metavar="CSV|DIR",
                   help="test corridors: a corridors CSV, a responses CSV or a dataset directory "
                   "(default: the shipped SYNTHETIC virtual volunteers); 'none' for no comparison")
    p.add_argument("--out", metavar="DIR", help="output folder (default ./population)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--height", nargs=2, type=float, metavar=("MEAN_M", "SD_M"), help="stature distribution [m]")
    p.add_argument("--forearm-hand", nargs=2, type=float, metavar=("MEAN_KG", "SD_KG"),
                   help="forearm+hand mass distribution [kg] (default: Table 1's, which the authors computed with GEBOD)")
    p.add_argument("--body-mass", nargs=2, type=float, metavar=("MEAN_KG", "SD_KG"),
                   help="elbow: sample body mass instead (e.g. Table 1's weights: 72.8 5.7) and take forearm+hand = 0.0223 x "
                   "body mass (docs/model.md §3); body: the body mass distribution (default Table 1's weights)")
    p.add_argument("--female-share", type=float, default=0.0, metavar="P",
                   help="body: probability that a sampled occupant is female (default 0: the study's subjects were men)")
    p.add_argument("--cv", type=float, default=0.2, help="log-SD of the factors (default 0.2): elbow kp, ki, c_ext; body kp and ki per "
                   "group and the passive damping scale")
    p.add_argument("--latency-sd", type=float, default=0.01, help="SD of the latency offset [s] (default 0.01)")
    b = p.add_argument_group("whole body (--model body)")
    b.add_argument("--scenario", help="shipped vehicle scenario (default braking)")
    b.add_argument("--occupant", choices=("driver", "passenger"), help="default driver")
    b.add_argument("--duration-s", type=float, help="record length after the onset [s] (default: the scenario's)")
    b.add_argument("--settle-s", type=float, help="settling time before the onset [s] (default: the scenario's)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..model import get_model
    from ._common import check_output_dir, check_output_path

    out = check_output_dir(args.out or "population", "--out", explicit=args.out is not None)  # before any work
    files = BODY_OUTPUT_FILES if args.model == "body" else OUTPUT_FILES
    for name in files:
        check_output_path(out / name, "--out")
    model = get_model(args.model)
    args.conditions = args.conditions or list(model.conditions)
    for c in args.conditions:
        if c not in model.conditions:
            raise InputError(f"unknown condition {c!r}; valid: {', '.join(model.conditions)}")
    from ..sweep.population import PopulationOptions, plot_population, run_population

    if args.seed < 0:
        raise InputError(f"--seed {args.seed} must be >= 0")
    if args.n_subjects is None:
        args.n_subjects = 100 if args.model == "body" else 1000
    if args.model == "body":
        return _run_body(args, out)
    for opt in ("female_share", "duration_s", "settle_s", "scenario", "occupant"):
        if getattr(args, opt) not in (None, 0.0):
            raise InputError(f"--{opt.replace('_', '-')} applies to --model body only")
    opts = PopulationOptions(
        n_subjects=args.n_subjects, seed=args.seed, height_m=tuple(args.height) if args.height else None,
        forearm_hand_kg=tuple(args.forearm_hand) if args.forearm_hand else None,
        body_mass_kg=tuple(args.body_mass) if args.body_mass else None, cv=args.cv, latency_sd=args.latency_sd)
    corridors = None
    if args.reference is None:
        from ..resources import default_dataset

        args.reference = str(default_dataset())
    if args.reference.lower() != "none":
        from ..elbow.protocol import Protocol
        from ..reference import load_references

        if not Path(args.reference).exists():
            raise InputError(f"--reference {args.reference}: not found")
        refs = load_references(args.reference, Protocol())
        missing = [c for c in args.conditions if c not in refs]
        if missing:
            raise InputError(f"--reference {args.reference} has no corridor for {', '.join(missing)}")
        refs = {c: refs[c] for c in args.conditions}
        corridors = {c: r.channels[0].corridor for c, r in refs.items()}
    res = run_population(args.conditions, opts, None if corridors is None else refs)
    out.mkdir(parents=True, exist_ok=True)
    from ..dataset import write_corridors

    write_corridors(out / "predicted_corridors.csv", {c: (e["predicted"], opts.n_subjects)
                                                      for c, e in res["conditions"].items()})
    _write_summary(out, res, {c: {"cora_vs_test": e.get("cora_vs_test")} for c, e in res["conditions"].items()})
    from ..dataset import is_synthetic

    synthetic = corridors is not None and is_synthetic(args.reference)
    plot_population(out / "fig3_population.png", res, corridors,
                    reference_label="synthetic virtual volunteers" if synthetic else None)
    d = res["distribution"]
    print(f"population: N = {opts.n_subjects}, stature {d['height_m'][0]:.3f} ± {d['height_m'][1]:.3f} m, "
          f"forearm+hand {d['forearm_hand_kg'][0]:.3f} ± {d['forearm_hand_kg'][1]:.3f} kg, control cv {opts.cv}, "
          f"latency SD {opts.latency_sd * 1e3:g} ms")
    print(f"{'condition':<20}{'peak SD [mm]':>13}{'S_anthro':>10}{'S_control':>11}{'interact.':>10}{'CORA mean':>11}")
    for c, e in res["conditions"].items():
        sh = e["shares"]["peak_mm"]
        cs = e.get("cora_vs_test")
        print(f"{c:<20}{sh['sd']:>13.2f}{sh['anthropometry']:>10.3f}{sh['control']:>11.3f}{sh['interaction']:>10.3f}"
              f"{'' if cs is None else f'{cs:11.3f}'}")
    print(f"wrote {out}/predicted_corridors.csv, population_summary.json, fig3_population.png")
    return 0


def _run_body(args, out) -> int:
    """``population --model body``: the whole-body pipeline of jaxelbow.sweep.population (BodyDesign)."""
    from ..body.rollout import BodyProtocol
    from ..sweep.population import PopulationOptions, plot_body_population, run_population, write_body_corridors

    if args.forearm_hand:
        raise InputError("--forearm-hand applies to the elbow; the body population samples --body-mass")
    if args.reference is not None and args.reference.lower() != "none":
        raise InputError(f"--reference {args.reference}: comparing a body population with test corridors is not built "
                         "yet (the body population predicts corridors only)")
    args.scenario, args.occupant = args.scenario or "braking", args.occupant or "driver"
    from .body import vehicle_scenario

    sc = vehicle_scenario(args.scenario, args.duration_s, args.settle_s)
    protocol = BodyProtocol(scenario=sc, occupant=args.occupant, max_latency=min(0.2, 0.5 * sc.duration_s))
    opts = PopulationOptions(n_subjects=args.n_subjects, seed=args.seed, height_m=tuple(args.height) if args.height else None,
                             body_mass_kg=tuple(args.body_mass) if args.body_mass else None,
                             female_share=args.female_share, cv=args.cv, latency_sd=args.latency_sd)
    res = run_population(args.conditions, opts, None, protocol, model="body", progress=True)
    out.mkdir(parents=True, exist_ok=True)

    write_body_corridors(out / "predicted_corridors.csv", res)
    _write_summary(out, res, {}, model="body", scenario=sc.name, occupant=args.occupant, duration_s=sc.duration_s,
                   settle_s=sc.settle_s, note="model predictions of a sampled population; no test data are involved")
    plot_body_population(out / "body_population.png", res, scenario=f"{sc.name}, {args.occupant}")
    d = res["distribution"]
    print(f"body population: N = {opts.n_subjects}, stature {d['height_m'][0]:.3f} ± {d['height_m'][1]:.3f} m, body mass "
          f"{d['body_mass_kg'][0]:.1f} ± {d['body_mass_kg'][1]:.1f} kg, female share {opts.female_share:g}, control cv "
          f"{opts.cv}, latency SD {opts.latency_sd * 1e3:g} ms; {sc.name}, {args.occupant}")
    print(f"{'condition':<18}{'output':<22}{'mean':>9}{'SD':>8}{'S_anthro':>10}{'S_control':>11}{'interact.':>10}")
    for c, e in res["conditions"].items():
        for name, sh in e["shares"].items():
            print(f"{c:<18}{name:<22}{float(np.mean(e[name])):>9.2f}{sh['sd']:>8.2f}{sh['anthropometry']:>10.3f}"
                  f"{sh['control']:>11.3f}{sh['interaction']:>10.3f}")
    print(f"wrote {out}/{', '.join(BODY_OUTPUT_FILES)}")
    return 0


def _write_summary(out, res, per_condition: dict, **top) -> None:
    """``population_summary.json`` (atomically): ``top`` keys, the distribution, per condition the
    variance shares (plus ``per_condition``'s entries), and the estimator."""
    from .._io import atomic_write

    summary = {**top, "distribution": res["distribution"],
               "conditions": {c: {"shares": e["shares"], **per_condition.get(c, {})} for c, e in res["conditions"].items()},
               "estimator": "first-order Sobol indices of the groups (anthropometry, control) by pick-freeze, "
                            "3 N simulations per condition (jaxelbow.sweep.population docstring)"}
    with atomic_write(out / "population_summary.json") as fh:
        json.dump(summary, fh, indent=1)
