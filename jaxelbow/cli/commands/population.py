"""``jaxelbow population``: sampled subjects x control distributions -> predicted corridors, Fig. 3 style
figure, and the share of response variance due to anthropometry vs control (jaxelbow.sweep.population)."""

from __future__ import annotations

import argparse
import json

import numpy as np

from ...errors import InputError
from ... import precision

ORDER = 45

#: What ``population`` writes into its --out folder.
OUTPUT_FILES = ("predicted_corridors.csv", "population_summary.json", "fig3_population.png")
#: What ``population --fit`` writes there.
FIT_OUTPUT_FILES = ("population_fit.json", "population_fit_subjects.csv", "fig3_population_fit.png")
BODY_FIT_OUTPUT_FILES = ("population_fit.json", "population_fit_subjects.csv", "body_population_fit.png")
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
                   "(default: the shipped SYNTHETIC virtual volunteers); 'none' for no comparison; for --model body a "
                   "body test-trace CSV (condition,channel,unit,time_s,value; default none)")
    p.add_argument("--out", metavar="DIR", help="output folder (default ./population)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--height", nargs=2, type=float, metavar=("MEAN_M", "SD_M"), help="stature distribution [m]")
    p.add_argument("--forearm-hand", nargs=2, type=float, metavar=("MEAN_KG", "SD_KG"),
                   help="forearm+hand mass distribution [kg] (default: Table 1's, which the authors computed with GEBOD)")
    p.add_argument("--body-mass", nargs=2, type=float, metavar=("MEAN_KG", "SD_KG"),
                   help="elbow: sample body mass instead (e.g. Table 1's weights: 72.8 5.7) and take forearm+hand = 0.0223 x "
                   "body mass (docs/model.md §3); body: the body mass distribution (default Table 1's weights)")
    p.add_argument("--female-share", type=float, default=None, metavar="P",
                   help="body: probability that a sampled occupant is female (default 0: the study's subjects were men; "
                   "0.5 for the --fit demonstration's occupants)")
    p.add_argument("--cv", type=float, default=0.2, help="log-SD of the factors (default 0.2): elbow kp, ki, c_ext; body kp and ki per "
                   "group and the passive damping scale")
    p.add_argument("--latency-sd", type=float, default=0.01, help="SD of the latency offset [s] (default 0.01)")
    f = p.add_argument_group("hierarchical fit (--fit; docs/fitting.md#the-hierarchical-inter-subject-fit)")
    f.add_argument("--fit", action="store_true",
                   help="fit a population model to the test responses of --reference (a responses CSV or dataset folder; "
                   "default the shipped SYNTHETIC virtual volunteers): per-subject parameters of the paper structure "
                   "drawn from population distributions, fitted jointly to every trace; population mean and spread, "
                   "per-subject estimates with intervals, independent per-subject fits beside them, predicted "
                   "population corridors against the test corridors")
    f.add_argument("--starts", type=int, default=None, help="--fit: starts of the pooled fit that seeds it (default 32; "
                   "the body 2)")
    f.add_argument("--subjects-file", metavar="CSV", help="--model body --fit --reference: the tested occupants' "
                   "anthropometry, columns subject,height_m,body_mass_kg,sex (docs/formats.md)")
    f.add_argument("--channels", default="head_x,t1_x,head_pitch",
                   help="--model body --fit: the channels fitted (default head_x,t1_x,head_pitch)")
    f.add_argument("--level", type=float, default=0.95, help="--fit: interval level (default 0.95)")
    f.add_argument("--no-progress", action="store_true", help="--fit: no progress bars")
    b = p.add_argument_group("whole body (--model body)")
    b.add_argument("--scenario", help="shipped vehicle scenario (default braking)")
    b.add_argument("--occupant", choices=("driver", "passenger"), help="default driver")
    b.add_argument("--duration-s", type=float, help="record length after the onset [s] (default: the scenario's)")
    b.add_argument("--settle-s", type=float, help="settling time before the onset [s] (default: the scenario's)")
    from ._common import add_isomme_args

    add_isomme_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ._common import check_input_paths, check_output_dir, check_output_path

    reference = None if args.reference is None or args.reference.lower() == "none" else args.reference
    check_input_paths(("--reference", reference), ("--mapping", getattr(args, "mapping", None)),
                      ("--subjects-file", args.subjects_file))  # before JAX
    out = check_output_dir(args.out or "population", "--out", explicit=args.out is not None)  # before any work
    files = (BODY_FIT_OUTPUT_FILES if args.fit else BODY_OUTPUT_FILES) if args.model == "body" else \
        FIT_OUTPUT_FILES if args.fit else OUTPUT_FILES
    for name in files:
        check_output_path(out / name, "--out")
    from ...model import get_model

    model = get_model(args.model)
    body_fit = args.model == "body" and args.fit
    if not body_fit:
        for opt, v in (("--subjects-file", args.subjects_file),
                       ("--channels", None if args.channels == "head_x,t1_x,head_pitch" else args.channels)):
            if v is not None:
                raise InputError(f"{opt} applies to --model body --fit")
    args.conditions_given = args.conditions is not None
    args.conditions = args.conditions or list(model.conditions)
    for c in args.conditions:
        if c not in model.conditions:
            raise InputError(f"unknown condition {c!r}; valid: {', '.join(model.conditions)}")
    from ...sweep.population import PopulationOptions, plot_population, run_population

    if args.seed < 0:
        raise InputError(f"--seed {args.seed} must be >= 0")
    if args.fit and args.model == "body":
        return _run_body_fit(args, out)
    if args.starts is None:
        args.starts = 32
    if args.female_share is None:
        args.female_share = 0.0
    if args.fit:
        return _run_fit(args, out)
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
        from ...resources import default_dataset

        args.reference = str(default_dataset())
    if args.reference.lower() == "none":
        from ._common import refuse_isomme_options

        refuse_isomme_options(args, args.reference, "--reference")
    if args.reference.lower() != "none":
        from ...models.elbow.protocol import Protocol
        from ...reference import load_references
        from ...formats import isomme

        if isomme.is_isomme(args.reference):
            from ...reference import references_from_responses
            from ._common import load_responses

            refs = references_from_responses(load_responses(args.reference, args, "--reference")[1], Protocol())
        else:
            from ._common import refuse_isomme_options

            refuse_isomme_options(args, args.reference, "--reference")
            refs = load_references(args.reference, Protocol())
        missing = [c for c in args.conditions if c not in refs]
        if missing:
            raise InputError(f"--reference {args.reference} has no corridor for {', '.join(missing)}")
        refs = {c: refs[c] for c in args.conditions}
        corridors = {c: r.channels[0].corridor for c, r in refs.items()}
    res = run_population(args.conditions, opts, None if corridors is None else refs)
    out.mkdir(parents=True, exist_ok=True)
    from ...formats.dataset import write_corridors

    write_corridors(out / "predicted_corridors.csv", {c: (e["predicted"], opts.n_subjects)
                                                      for c, e in res["conditions"].items()})
    from ...sweep.population import write_population_summary
    write_population_summary(out, res, {c: {"cora_vs_test": e.get("cora_vs_test")} for c, e in res["conditions"].items()})
    from ...formats.dataset import is_synthetic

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


def _run_fit(args, out) -> int:
    """``population --fit``: the hierarchical inter-subject fit (jaxelbow.fit.hierarchical)."""
    import sys
    import time

    t0 = time.perf_counter()
    from ...formats.dataset import condition_corridors, is_synthetic
    from ...models.elbow.model import ELBOW
    from ...fit import fit, make_structure
    from ...fit.hierarchical import hierarchical_fit
    from ...fit.report import file_sha256, write_json
    from ...reference import references_from_responses
    from ...resources import default_dataset

    for opt, default in (("height", None), ("forearm_hand", None), ("body_mass", None), ("female_share", 0.0),
                         ("duration_s", None), ("settle_s", None), ("scenario", None), ("occupant", None),
                         ("n_subjects", None), ("cv", 0.2), ("latency_sd", 0.01)):
        if getattr(args, opt) != default:
            raise InputError(f"--{opt.replace('_', '-')} does not apply to --fit (the subjects are the data's)")
    if args.starts < 1:
        raise InputError(f"--starts {args.starts} must be >= 1")
    if not 0 < args.level < 1:
        raise InputError(f"--level {args.level} must lie between 0 and 1")
    if args.reference is not None and args.reference.lower() == "none":
        raise InputError("--fit needs test responses: --reference none is not allowed")
    from ._common import load_responses

    src, responses = load_responses(args.reference or default_dataset(), args, "--reference")
    synthetic = is_synthetic(src)
    if len(responses.subjects()) < 2:
        raise InputError(f"{src}: a population fit needs at least 2 subjects (the data have "
                         f"{len(responses.subjects())})")
    from ...models.elbow.anthropometry import load_subjects

    unknown = sorted(set(responses.subjects()) - set(load_subjects()))
    if unknown:  # before the pooled fit: each subject is simulated with its own Table 1 anthropometry
        raise InputError(f"{src}: subject {unknown[0]} has no anthropometry in data/subjects.csv (Table 1); a "
                         "population fit simulates each subject with its own")
    progress = not args.no_progress
    with precision.analysis():
        targets = references_from_responses(responses, ELBOW.default_protocol, conditions=args.conditions)
        structure = make_structure(ELBOW, "paper", tuple(targets))
        print(f"pooled fit ({structure.name} structure, {args.starts} starts) to seed the population fit, data {src}"
              + (" (SYNTHETIC virtual volunteers)" if synthetic else ""), file=sys.stderr)
        pooled = fit(targets, structure, starts=args.starts, seed=args.seed, progress=progress)
        h = hierarchical_fit(pooled, responses, targets, level=float(args.level), progress=progress)
        from ...fit.hierarchical import predicted_population
        predicted = predicted_population(h, pooled, args.seed)
    for w in h.warnings:
        print(f"warning: {w}", file=sys.stderr)
    out.mkdir(parents=True, exist_ok=True)
    from ...fit.hierarchical import population_fit_record

    payload = population_fit_record(h, pooled, data={"source": str(src), "synthetic": synthetic, "sha256": file_sha256(src),
                                                     "subjects": responses.subjects(), "conditions": list(targets)},
                                    model_record=ELBOW.fit_record(ELBOW.default_subject, ELBOW.default_protocol),
                                    argv=getattr(args, "argv", None), run_time_s=time.perf_counter() - t0)
    write_json(out / "population_fit.json", payload)
    from ...fit.hierarchical import write_subjects_csv
    write_subjects_csv(out / "population_fit_subjects.csv", h,
                        ["SYNTHETIC data (jaxelbow synth virtual volunteers), not measured."] if synthetic else ())
    from ...sweep.population import plot_population

    test = {c: v[0] for c, v in condition_corridors(responses).items() if c in targets}
    title = f"Fitted population: 200 virtual subjects drawn from the population fit to {len(h.subjects)} subjects"
    plot_population(out / "fig3_population_fit.png", {"conditions": predicted, "title": title}, test,
                    reference_label="synthetic virtual volunteers" if synthetic else None)
    from ...fit.hierarchical import format_population_table
    print(format_population_table(h, synthetic))
    print(f"wrote {out}/population_fit.json, population_fit_subjects.csv, fig3_population_fit.png")
    return 0


def _run_body_fit(args, out) -> int:
    """``population --model body --fit``: the hierarchical inter-subject fit of the whole body to the
    tests of several occupants (--reference: a folder of ISO-MME tests with --subjects-file), or the
    SYNTHETIC demonstration: --n-subjects virtual occupants (default 5) of drawn stature, mass and
    sex, each with its own gains and latencies around the body fit's generating values."""
    import sys
    import time

    import numpy as np

    from ...models.body.model import BODY, BODY_CHANNELS
    from ...models.body.rollout import BodyProtocol
    from .body import vehicle_scenario

    t0 = time.perf_counter()
    for opt in ("forearm_hand",):
        if getattr(args, opt) is not None:
            raise InputError(f"--{opt.replace('_', '-')} applies to the elbow")
    channels = [c.strip() for c in args.channels.split(",") if c.strip()]
    for c in channels:
        if c not in BODY_CHANNELS:
            raise InputError(f"unknown channel {c!r}; valid: {', '.join(BODY_CHANNELS)}")
    if not channels:
        raise InputError("--channels names no channel")
    conditions = list(args.conditions) if args.conditions_given else ["relaxed_unaware"]  # the body fit's default
    starts = 2 if args.starts is None else args.starts
    if starts < 1:
        raise InputError(f"--starts {starts} must be >= 1")
    if not 0 < args.level < 1:
        raise InputError(f"--level {args.level} must lie between 0 and 1")
    reference = None if args.reference is None or args.reference.lower() == "none" else args.reference
    if reference is None:
        n = 5 if args.n_subjects is None else args.n_subjects
        if n < 5:
            raise InputError(f"--n-subjects {n}: the demonstration's population fit needs at least 5 occupants")
        if args.subjects_file is not None:
            raise InputError("--subjects-file gives the anthropometry of --reference tests")
    elif args.subjects_file is None:
        raise InputError("--reference tests need --subjects-file (each occupant's stature, mass and sex)")
    share = 0.5 if args.female_share is None else args.female_share
    if not 0 <= share <= 1:
        raise InputError(f"--female-share {share} must lie in [0, 1]")
    # the record of `body fit` by default: 0.5 s after the onset, 1 s of settling
    sc = vehicle_scenario(args.scenario or "braking", args.duration_s or 0.5, args.settle_s or 1.0)
    protocol = BodyProtocol(scenario=sc, occupant=args.occupant or "driver")
    truth_subjects = None
    if reference is None:
        from ...models.body.anthropometry import BodySubject
        from ...synth.body import SYNTHETIC_TRUTH, synthetic_body_tests
        from ...sweep.population import PopulationOptions

        rng = np.random.default_rng(args.seed)
        opts = PopulationOptions(n_subjects=max(10, n), seed=args.seed, height_m=args.height, body_mass_kg=args.body_mass,
                                 female_share=share)
        draws = BODY.population.subjects(n, rng, BODY.population.distribution(opts))
        subjects = {i + 1: BodySubject(*(float(x) for x in row)) for i, row in enumerate(draws)}
        centre = {c: BODY.preset(c)._replace(**SYNTHETIC_TRUTH) for c in conditions}
        traces, truth_subjects = synthetic_body_tests(centre, protocol, n_subjects=n, channels=channels, seed=args.seed,
                                                      subjects=subjects)
        source = (f"SYNTHETIC: {n} virtual occupants made by the body model (not people), each its own gains and "
                  "latencies around the generating values")
    else:
        from ...formats.readers import load_traces

        subjects = BODY.subjects_table(args.subjects_file)
        codes = None
        if args.channel:
            from .body import _codes

            codes = _codes([args.channel])
        traces, _ = load_traces(reference, channels, "--reference", mapping=args.mapping, codes=codes, t0=args.t0,
                                cfc=args.cfc)
        source = str(reference)
    from ...fit.traces import fit_population_traces

    print(f"population fit of {', '.join(BODY.default_free)} for {', '.join(conditions)} on {', '.join(channels)}; "
          f"data: {source}", file=sys.stderr)
    res = fit_population_traces(BODY, traces, subjects, conditions=conditions, channels=channels,
                                free=BODY.default_free, protocol=protocol, starts=starts, seed=args.seed,
                                level=float(args.level), source=source, progress=not args.no_progress)
    h = res.population
    for w in h.warnings:
        print(f"warning: {w}", file=sys.stderr)
    truth = None
    if truth_subjects is not None:
        from ...synth.body import SYNTHETIC_SPREAD, SYNTHETIC_TRUTH

        truth = {"centre": {f"{k}[{c}]": v for c in conditions for k, v in SYNTHETIC_TRUTH.items()},
                 "subjects": {s: {f"{k}[{c}]": float(getattr(p[c], k)) for c in conditions for k in SYNTHETIC_TRUTH}
                              for s, p in truth_subjects.items()},
                 "spread": dict(SYNTHETIC_SPREAD)}
        truth["median"] = {q: float(np.median([truth["subjects"][s][q] for s in truth["subjects"]]))
                           for q in truth["centre"]}
    from ...fit.report import file_sha256, write_json

    out.mkdir(parents=True, exist_ok=True)
    from ...fit.hierarchical import population_fit_record

    payload = population_fit_record(
        h, res.pooled, data={"source": source, "synthetic": truth is not None, "subjects": h.subjects,
                             **({} if reference is None else {"sha256": file_sha256(reference)}),
                             "conditions": conditions, "channels": channels,
                             "anthropometry": {s: dict(subjects[s]._asdict()) for s in h.subjects}},
        model_record=BODY.fit_record(BODY.default_subject, protocol), truth=truth, argv=getattr(args, "argv", None),
        run_time_s=time.perf_counter() - t0)
    write_json(out / "population_fit.json", json.loads(json.dumps(payload, default=str)))
    from ...fit.hierarchical import write_subjects_csv
    write_subjects_csv(out / "population_fit_subjects.csv", h,
                        ["SYNTHETIC data made by the body model (not people); generating: the value that made them"]
                        if truth else (), generating={} if truth is None else truth["subjects"])
    from ...report.fit_figure import plot_population_trace_fit
    plot_population_trace_fit(out / "body_population_fit.png", res, traces, subjects, protocol, channels, conditions[0],
                              truth is not None)
    from ...fit.hierarchical import format_population_table
    print(format_population_table(h, truth is not None, truth=truth))
    print("occupants (stature, mass, sex): " + "; ".join(
        f"{s} {float(subjects[s].height_m):.2f} m {float(subjects[s].body_mass_kg):.0f} kg "
        f"{'female' if float(subjects[s].female) >= 0.5 else 'male'}" for s in h.subjects))
    print(f"{time.perf_counter() - t0:.0f} s wall; wrote {out}/population_fit.json, population_fit_subjects.csv, "
          "body_population_fit.png")
    return 0


def _run_body(args, out) -> int:
    """``population --model body``: the whole-body design (jaxelbow.models.body.population) through jaxelbow.sweep.population."""
    from ...models.body.rollout import BodyProtocol
    from ...sweep.population import PopulationOptions, plot_body_population, run_population, write_body_corridors

    if args.forearm_hand:
        raise InputError("--forearm-hand applies to the elbow; the body population samples --body-mass")
    from ._common import refuse_isomme_options

    refuse_isomme_options(args, args.reference, "--reference (body test traces)")
    args.scenario, args.occupant = args.scenario or "braking", args.occupant or "driver"
    from .body import vehicle_scenario

    sc = vehicle_scenario(args.scenario, args.duration_s, args.settle_s)
    protocol = BodyProtocol(scenario=sc, occupant=args.occupant, max_latency=min(0.2, 0.5 * sc.duration_s))
    opts = PopulationOptions(n_subjects=args.n_subjects, seed=args.seed, height_m=tuple(args.height) if args.height else None,
                             body_mass_kg=tuple(args.body_mass) if args.body_mass else None,
                             female_share=args.female_share, cv=args.cv, latency_sd=args.latency_sd)
    refs = None
    if args.reference is not None and args.reference.lower() != "none":
        refs = _body_references(args.reference, args.conditions, protocol)
    res = run_population(args.conditions, opts, refs, protocol, model="body", progress=True)
    out.mkdir(parents=True, exist_ok=True)

    write_body_corridors(out / "predicted_corridors.csv", res)
    per = {} if refs is None else {c: {"cora_vs_test": e["cora_vs_test"],
                                       "test_channels": list(refs[c].channel_names)} for c, e in res["conditions"].items()}
    note = ("model predictions of a sampled population; no test data are involved" if refs is None else
            f"model predictions of a sampled population; cora_vs_test: exact CORA of the predicted mean against the "
            f"test traces of {args.reference} (channels equally weighted)")
    from ...sweep.population import write_population_summary
    write_population_summary(out, res, per, model="body", scenario=sc.name, occupant=args.occupant, duration_s=sc.duration_s,
                   settle_s=sc.settle_s, note=note, reference=None if refs is None else str(args.reference))
    plot_body_population(out / "body_population.png", res, scenario=f"{sc.name}, {args.occupant}", references=refs)
    d = res["distribution"]
    print(f"body population: N = {opts.n_subjects}, stature {d['height_m'][0]:.3f} ± {d['height_m'][1]:.3f} m, body mass "
          f"{d['body_mass_kg'][0]:.1f} ± {d['body_mass_kg'][1]:.1f} kg, female share {opts.female_share:g}, control cv "
          f"{opts.cv}, latency SD {opts.latency_sd * 1e3:g} ms; {sc.name}, {args.occupant}")
    print(f"{'condition':<18}{'output':<22}{'mean':>9}{'SD':>8}{'S_anthro':>10}{'S_control':>11}{'interact.':>10}")
    for c, e in res["conditions"].items():
        for name, sh in e["shares"].items():
            print(f"{c:<18}{name:<22}{float(np.mean(e[name])):>9.2f}{sh['sd']:>8.2f}{sh['anthropometry']:>10.3f}"
                  f"{sh['control']:>11.3f}{sh['interaction']:>10.3f}")
    if refs is not None:
        for c, e in res["conditions"].items():
            print(f"{c:<18}CORA of the predicted mean vs {args.reference} ({', '.join(refs[c].channel_names)}): "
                  f"{e['cora_vs_test']:.3f}")
    print(f"wrote {out}/{', '.join(BODY_OUTPUT_FILES)}")
    return 0


def _body_references(path, conditions, protocol) -> dict:
    """``{condition: Reference}`` of body test traces (docs/formats.md) on the population's channels."""
    from ...models.body.data import read_body_traces
    from ...reference import reference_from_traces
    from ...model import get_model

    channels = get_model("body").population.corridor_channels
    traces = read_body_traces(path)
    refs = {}
    for c in conditions:
        if c not in traces:
            raise InputError(f"--reference {path}: no traces for condition {c!r} (has {', '.join(traces)})")
        have = {ch: traces[c][ch] for ch in channels if ch in traces[c]}
        if not have:
            raise InputError(f"--reference {path}: {c} has none of the population's channels "
                             f"({', '.join(channels)}); it has {', '.join(traces[c])}")
        refs[c] = reference_from_traces(c, have, protocol, source=str(path))
    return refs


