"""``jaxelbow synth``: generate the SYNTHETIC virtual-volunteer dataset (5 subjects x 4 conditions x 2 trials)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ...errors import InputError
from ... import precision

ORDER = 40



def register(sub) -> None:
    p = sub.add_parser(
        "synth",
        help="generate the synthetic virtual-volunteer test dataset",
        description="Generate SYNTHETIC test responses (5 subjects of Table 1 x 4 conditions x 2 trials). The "
        "default generator is a muscle-driven elbow on MuJoCo (six Hill-type arm26 muscles, co-contraction, "
        "short- and long-latency stretch reflexes, a voluntary correction, anticipation with open eyes; "
        "docs/muscle.md), not the fitted PID model; --generator pid is the PID model plus activation dynamics "
        "(for recovery tests). Per-subject and per-trial variation, 30 frames/s video sampling and digitisation "
        "noise; calibrated so that the mean intra-subject CORA per condition matches the paper's Table 2 (the "
        "muscle generator: as an expectation over --calibration-seeds seeds, with both calibration checks "
        "printed). Writes the responses, the settings, the truth, the achieved intra-subject table, the "
        "corridors and two figures into --out.",
    )
    p.add_argument("--generator", choices=("muscle", "pid"), default="muscle",
                   help="muscle (default: the muscle-driven MuJoCo elbow) or pid (the PID model + activation lag)")
    p.add_argument("--calibration-seeds", type=int, default=64, metavar="N",
                   help="muscle generator: seeds averaged for the calibration and its checks (default 64)")
    p.add_argument("--calibrate-response", type=int, default=0, metavar="STARTS",
                   help="muscle generator: first re-fit the condition-level neural control to the peaks of the "
                   "paper's model from STARTS starts (stage 1, about 20 s per start; default 0: keep the settings')")
    p.add_argument("--seed", type=int, default=401, help="random seed (default 401, the shipped dataset: the draw "
                   "nearest Table 2 among seeds 0-511, benchmarks/seed_scan.py)")
    p.add_argument("--calibration-seed", type=int, default=2016, metavar="N",
                   help="muscle generator: the first of the --calibration-seeds seeds the calibration and its checks "
                   "average (held-out checks from N + 100000; default 2016, the shipped calibration's); --seed is the "
                   "draw written")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (e.g. data/virtual_volunteers)")
    p.add_argument("--settings", metavar="FILE", help="start from the settings of a settings.json (its seed is "
                   "replaced by --seed; its trial_scale by calibration unless --no-calibrate)")
    p.add_argument("--no-calibrate", action="store_true", help="use the trial_scale as given, do not calibrate")
    p.add_argument("--calibrate", action="store_true",
                   help="muscle generator without --settings: recalibrate the trial variation and recompute both checks "
                   "(about 20 minutes on 2 cores); default: the shipped calibration (data/virtual_volunteers/"
                   "settings.json) and its stored checks")
    p.add_argument("--tolerance", type=float, default=0.01,
                   help="calibration: largest |achieved - paper| of a condition's mean intra-subject CORA (default 0.01)")
    p.add_argument("--no-plots", action="store_true", help="do not write the figures")
    p.set_defaults(func=run)


def _write_csv(path, header, rows) -> None:
    from ..._io import write_csv

    write_csv(path, header, rows, comments=["SYNTHETIC data (jaxelbow synth virtual volunteers), not measured."])


def _preset_check(corridors) -> dict:
    """Exact CORA of each preset (average subject) against the generated mean, and against the corridor."""
    import numpy as np

    from ...metrics import CoraOptions, cora
    from ...models.elbow.rollout import simulate

    out = {}
    for cond, (c, _) in corridors.items():
        y = np.asarray(simulate(cond, save="hand"), dtype=float)
        t = np.arange(y.size) * 1e-3
        ys = np.interp(c.time, t, y)
        dt = float(c.time[1] - c.time[0])
        opts = CoraOptions(T_MIN=float(c.time[0]), T_MAX=float(c.time[-1]))
        out[cond] = {"vs_mean": cora(c.mean, ys, dt=dt, options=opts, t0=float(c.time[0])).total,
                     "vs_corridor": cora(None, ys, dt=dt, options=opts, corridor=c, t0=float(c.time[0])).total,
                     "preset_peak_mm": float(y.min() * 1e3), "mean_peak_mm": float(c.mean.min() * 1e3)}
    return out


def run(args: argparse.Namespace) -> int:
    from ._common import check_input_paths, check_output_dir

    check_input_paths(("--settings", getattr(args, "settings", None)))  # before JAX: answered at once
    check_output_dir(args.out, "--out")

    with precision.analysis():
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    import dataclasses

    from ... import __version__
    from ...synth import pid as synth
    from ...formats.dataset import PAPER_TABLE2_SD, condition_corridors, write_corridors, write_responses
    from ...models.elbow.presets import CONDITIONS, PAPER_CORA, PAPER_INTRA_SUBJECT_CORA_MEAN

    from ._common import check_output_dir, check_output_path

    from ...synth import muscle as synth_muscle

    muscle = args.generator == "muscle"
    gen = synth_muscle if muscle else synth
    out = check_output_dir(args.out, "--out")  # before any work (calibration takes a while)
    other_truth = synth.TRUTH_FILE if muscle else synth_muscle.TRUTH_FILE
    if (out / other_truth).exists():
        raise InputError(f"--out {args.out} holds {other_truth} of the other generator; choose another folder "
                         "(a fit would read the wrong truth)")
    names = [synth.RESPONSES_FILE, gen.TRUTH_FILE, synth.INTRA_FILE, synth.CORRIDORS_FILE, synth.SETTINGS_FILE,
             "README.md"]
    if not args.no_plots:
        names += ["fig2_trials_subject1_SYNTHETIC.png", "fig3_corridors_SYNTHETIC.png"]
    for name in names:
        check_output_path(out / name, "--out")
    if args.seed < 0:
        raise InputError(f"--seed {args.seed} must be >= 0")
    if args.calibration_seed < 0:
        raise InputError(f"--calibration-seed {args.calibration_seed} must be >= 0")
    if not args.tolerance > 0:
        raise InputError(f"--tolerance {args.tolerance} must be > 0")
    if args.calibration_seeds < 1:
        raise InputError(f"--calibration-seeds {args.calibration_seeds} must be >= 1")
    if args.calibrate_response < 0:
        raise InputError(f"--calibrate-response {args.calibrate_response} must be >= 0")
    if args.calibrate_response and not muscle:
        raise InputError("--calibrate-response applies to --generator muscle only")
    if args.calibrate and args.no_calibrate:
        raise InputError("give --calibrate or --no-calibrate, not both")
    settings_cls = synth_muscle.MuscleSettings if muscle else synth.SynthSettings
    settings = settings_cls()
    # the muscle generator's default: the shipped calibration and its stored checks (no 20-minute recalibration)
    shipped = muscle and args.settings is None and not args.calibrate
    stored = None
    if shipped:
        from ...resources import default_dataset

        args.settings = str(default_dataset() / synth.SETTINGS_FILE)
        stored = json.loads(Path(args.settings).read_text()).get("calibration_check")
        print(f"using the shipped calibration ({args.settings}); --calibrate recalibrates (about 20 minutes)")
    calibrate = not (shipped or args.no_calibrate)
    if args.settings:
        try:
            doc = json.loads(Path(args.settings).read_text())
        except FileNotFoundError:
            raise InputError(f"{args.settings}: file not found") from None
        except json.JSONDecodeError as exc:
            raise InputError(f"{args.settings}: not JSON ({exc})") from None
        inner = doc.get("settings", doc)
        other = inner.get("generator", "pid") if isinstance(inner, dict) else None
        if other != args.generator:
            raise InputError(f"--settings {args.settings} holds settings of the {other!r} generator; "
                             f"add --generator {other} or give a {args.generator!r} settings.json")
        settings = settings_cls.from_json(inner)
    settings = dataclasses.replace(settings, seed=args.seed)
    log = lambda s: print("  " + s)  # noqa: E731
    if args.calibrate_response:
        print(f"calibrating the neural control to the paper's model from {args.calibrate_response} start(s) ...")
        settings = synth_muscle.calibrate_response(settings, starts=args.calibrate_response, seed=args.calibration_seed,
                                                   log=log)
    if calibrate:
        if muscle:
            print(f"calibrating the trial variation over {args.calibration_seeds} seeds from {args.calibration_seed} "
                  f"(tolerance {args.tolerance}) ...")
            settings = dataclasses.replace(synth_muscle.calibrate(
                dataclasses.replace(settings, seed=args.calibration_seed), n_seeds=args.calibration_seeds,
                tolerance=args.tolerance, log=log, progress=True), seed=args.seed)
        else:
            print(f"calibrating the trial variation (seed {args.seed}, tolerance {args.tolerance}) ...")
            settings = synth.calibrate(settings, tolerance=args.tolerance, log=log, progress=True)
    report = held_out = None
    if muscle:
        from ..._io import progress as progress_bar

        if stored is not None:  # the shipped calibration's checks, as stored with it
            report, held_out = stored["calibration_seeds"], stored["held_out_seeds"]
        else:
            print(f"checking the calibration: {args.calibration_seeds} calibration seeds and {args.calibration_seeds} "
                  "held-out seeds ...")
            reference = synth_muscle.reference_peaks()
            report = synth_muscle.calibration_report(synth_muscle.generate_many(
                dataclasses.replace(settings, seed=args.calibration_seed), n_seeds=args.calibration_seeds), reference)
            held_out = synth_muscle.calibration_report(synth_muscle.generate_many(
                dataclasses.replace(settings, seed=args.calibration_seed + HELD_OUT_OFFSET),
                n_seeds=args.calibration_seeds), reference)
        with progress_bar(total=100, desc="muscle-driven arms", unit="%") as bar:
            last = [0]

            def step(frac):
                n = int(frac * 100)
                bar.update(n - last[0])
                last[0] = n

            vv = synth_muscle.generate(settings, progress=step)
    else:
        vv = synth.generate(settings)
    table = synth.intra_subject_cora(vv.responses)
    corridors = condition_corridors(vv.responses)
    check = _preset_check(corridors)

    label = "SYNTHETIC virtual volunteers (jaxelbow synth), not measured data"
    write_responses(out / synth.RESPONSES_FILE, vv.responses, comments=[
        label,
        f"seed {settings.seed}; generator {args.generator}; generation settings: {synth.SETTINGS_FILE}; "
        f"truth: {gen.TRUTH_FILE}",
        "time_s: time after the cut [s] (30 frames/s video, random frame phase); hand_y_mm: vertical hand "
        "displacement [mm], downward negative",
    ])
    if muscle:
        _write_csv(out / synth_muscle.TRUTH_FILE, [h for h, _ in MUSCLE_TRUTH_COLUMNS],
                   [[r[c] if isinstance(r[c], (int, str)) else f"{r[c]:.8g}" for _, c in MUSCLE_TRUTH_COLUMNS]
                    for r in vv.truth])
    else:
        from ...models.elbow.model import ELBOW, FIT_PARAMS
        from ...model import column_name

        fields = (*FIT_PARAMS, "activation_tau")
        truth_cols = ["subject", "condition", "trial", *fields, "frame_phase_s", "trial_variation_scale"]
        header = ["subject", "condition", "trial", *(f"truth_{column_name(f, ELBOW.param_units[f])}" for f in fields),
                  "frame_phase_s", "trial_variation_scale"]
        _write_csv(out / synth.TRUTH_FILE, header,
                   [[r[c] if isinstance(r[c], (int, str)) else f"{r[c]:.8g}" for c in truth_cols] for r in vv.truth])
    from ...metrics import CoraRating

    _RATING_KEYS = CoraRating._fields
    rows = []
    for (s, c), r in table["ratings"].items():
        rows.append([s, c] + [f"{getattr(r, k):.4f}" for k in _RATING_KEYS] + [""])
    for c, v in table["by_condition"].items():
        rows.append(["mean", c] + [f"{getattr(v['mean'], k):.4f}" for k in _RATING_KEYS]
                    + [f"{PAPER_INTRA_SUBJECT_CORA_MEAN[c]:.3f}"])
        rows.append(["sd", c] + [f"{getattr(v['sd'], k):.4f}" for k in _RATING_KEYS] + [""])
    _write_csv(out / synth.INTRA_FILE, ["subject", "condition", "cora", "corridor", "phase", "size", "progression",
                                       "cross_correlation", "paper_mean_cora"], rows)
    write_corridors(out / synth.CORRIDORS_FILE, corridors)
    achieved = {c: v["mean"].total for c, v in table["by_condition"].items()}
    achieved_sd = {c: v["sd"].total for c, v in table["by_condition"].items()}
    from ..._io import atomic_write

    extra = {
        "jaxelbow_version": __version__,
        "calibrated": calibrate or shipped,
        "calibration": {"targets_paper_table2_mean": dict(PAPER_INTRA_SUBJECT_CORA_MEAN), "tolerance": args.tolerance,
                        "achieved_mean_intra_subject_cora": achieved,
                        "achieved_sd_intra_subject_cora": achieved_sd,
                        "method": "CORA of trial 2 vs trial 1 (jaxelbow.metrics.intra_subject_table), both resampled "
                                  "linearly to 1 ms on 0-1000 ms, CORA interval T_MIN=0, T_MAX=1 s"},
        "check_presets_vs_generated_mean": check,
        "files": {"responses": synth.RESPONSES_FILE, "truth": gen.TRUTH_FILE, "intra_subject_cora": synth.INTRA_FILE,
                  "corridors": synth.CORRIDORS_FILE},
        "notes": gen.__doc__.split("\n\n")[1:4],
    }
    extra["generator"] = args.generator
    # the seeds the calibration's checks ran on: this run's, or the stored calibration's (its held-out seeds
    # start HELD_OUT_OFFSET after them)
    cal_first = (stored["held_out_first_seed"] - HELD_OUT_OFFSET if stored is not None and "held_out_first_seed" in stored
                 else args.calibration_seed)
    if muscle:
        n_cal = report["n_seeds"] if report is not None else args.calibration_seeds
        extra["calibration"]["achieved_of"] = f"this draw (seed {settings.seed}): its own intra-subject table"
        if calibrate or stored is not None:
            extra["calibration"]["calibrated_over"] = (f"seeds {cal_first}-{cal_first + n_cal - 1}: the trial scales make "
                                                       "the mean of those seeds' per-condition means Table 2's")
    if muscle:
        extra["calibration_check"] = ({**stored, "source": "the shipped calibration's stored checks (its "
                                       f"calibration seeds from {cal_first}, its held-out seeds from "
                                       f"{cal_first + HELD_OUT_OFFSET}), not recomputed for this seed"} if stored is not None else
                                      {"calibration_seeds": report, "held_out_seeds": held_out,
                                       "held_out_first_seed": args.calibration_seed + HELD_OUT_OFFSET})
    with atomic_write(out / synth.SETTINGS_FILE) as fh:
        fh.write(synth.settings_json(settings, extra))
    with atomic_write(out / "README.md") as fh:
        fh.write(_readme(settings, achieved, check, args.generator, report, first_seed=cal_first, achieved_sd=achieved_sd))
    if not args.no_plots:
        from ...report.figures import plot_corridors, plot_trials

        tag = f"({synth.SYNTHETIC_LABEL})"
        plot_trials(out / "fig2_trials_subject1_SYNTHETIC.png", vv.responses, 1, label=tag)
        plot_corridors(out / "fig3_corridors_SYNTHETIC.png", corridors, label=tag, responses=vv.responses)

    print(f"\nSYNTHETIC virtual volunteers, seed {settings.seed}: {len(vv.responses)} trials -> {out}/")
    print("mean intra-subject CORA (trial 2 vs trial 1, 0-1000 ms) per condition:")
    print(f"  {'condition':<20} {'achieved':>8} {'paper':>7} {'diff':>7} {'SD':>7} {'paper':>7} {'diff':>7}  trial_scale")
    for c in CONDITIONS:
        print(f"  {c:<20} {achieved[c]:8.3f} {PAPER_INTRA_SUBJECT_CORA_MEAN[c]:7.3f} "
              f"{achieved[c] - PAPER_INTRA_SUBJECT_CORA_MEAN[c]:+7.3f} {achieved_sd[c]:7.3f} {PAPER_TABLE2_SD[c]:7.3f} "
              f"{achieved_sd[c] - PAPER_TABLE2_SD[c]:+7.3f}  {settings.trial_scale[c]:.4g}")
    if muscle and stored is not None:
        first = stored.get("held_out_first_seed")
        _print_report(report, f"the shipped calibration's stored check over its {report['n_seeds']} calibration seeds")
        _print_report(held_out, f"the shipped calibration's stored check over {held_out['n_seeds']} held-out seeds "
                                f"(from {first})")
    elif muscle:
        _print_report(report, f"expected over the {args.calibration_seeds} calibration seeds (from {args.calibration_seed})")
        _print_report(held_out, f"expected over {args.calibration_seeds} held-out seeds (from "
                                f"{args.calibration_seed + HELD_OUT_OFFSET})")
    print("check: preset (average subject) vs generated mean, exact CORA 0-1000 ms:")
    for c in CONDITIONS:
        v = check[c]
        print(f"  {c:<20} vs mean {v['vs_mean']:.3f}  vs corridor {v['vs_corridor']:.3f}  (paper's fit: "
              f"{PAPER_CORA[c]:.3f}); peak mean {v['mean_peak_mm']:.1f} mm, preset {v['preset_peak_mm']:.1f} mm")
    return 0


HELD_OUT_OFFSET = 100_000

#: (column, truth-row key) of the muscle generator's truth file.
MUSCLE_TRUTH_COLUMNS = (
    ("subject", "subject"), ("condition", "condition"), ("trial", "trial"),
    ("strength_factor", "strength"), ("cocontraction", "cocontraction"),
    ("holding_flexor_activation", "holding_flexor_activation"), ("reflex_gain", "reflex_gain"),
    ("reflex_latency_short_s", "latency_short"), ("reflex_latency_long_s", "latency_long"),
    ("long_to_short", "long_to_short"), ("spindle_velocity_weight_s", "velocity_weight"),
    ("voluntary_gain_per_rad", "voluntary_gain"), ("voluntary_latency_s", "voluntary_latency"),
    ("voluntary_tau_s", "voluntary_tau"), ("anticipation", "anticipation"),
    ("anticipation_time_s", "anticipation_time"), ("anticipation_rise_s", "anticipation_rise"),
    ("anticipation_decay_s", "anticipation_decay"), ("frame_phase_s", "frame_phase_s"),
    ("trial_variation_scale", "trial_variation_scale"),
)


def _print_report(report, title) -> None:
    print(f"calibration check (a), intra-subject CORA, {title}:")
    print(f"  {'condition':<20} {'mean':>6} {'Table 2':>7} {'|d|<=.03':>8} {'sd':>6} {'Table 2':>7} {'|d|<=.05':>8}")
    for c, v in report["cora"].items():
        print(f"  {c:<20} {v['mean']:6.3f} {v['paper_mean']:7.3f} {_yes(abs(v['mean'] - v['paper_mean']) <= 0.03):>8} "
              f"{v['sd']:6.3f} {v['paper_sd']:7.3f} {_yes(abs(v['sd'] - v['paper_sd']) <= 0.05):>8}")
    print(f"calibration check (b), peak of the condition's mean trace vs the paper's model (its Table 3 parameters, "
          f"docs/model.md §6), {title}:")
    print(f"  {'condition':<20} {'peak mm':>8} {'paper':>8} {'diff':>6} {'time ms':>8} {'paper':>6} {'diff':>6}  within 20%")
    for c, v in report["peaks"].items():
        print(f"  {c:<20} {v['peak_m'] * 1e3:8.1f} {v['ref_peak_m'] * 1e3:8.1f} {v['peak_m'] / v['ref_peak_m'] - 1:+6.0%} "
              f"{v['time_s'] * 1e3:8.0f} {v['ref_time_s'] * 1e3:6.0f} {v['time_s'] / v['ref_time_s'] - 1:+6.0%}  "
              f"{_yes(v['ok'])}")


def _yes(ok: bool) -> str:
    return "yes" if ok else "NO"


def _readme(settings, achieved, check, generator="pid", report=None, first_seed=None, achieved_sd=None) -> str:
    from ...formats.dataset import PAPER_TABLE2_SD
    from ...models.elbow.presets import CONDITIONS, PAPER_INTRA_SUBJECT_CORA_MEAN

    if generator == "muscle":
        origin = ("Generated by `jaxelbow synth --seed {} --out <this folder>` (the default muscle generator, "
                  "docs/muscle.md) from a truth that is not the fitted model: a muscle-driven elbow on MuJoCo (six "
                  "Hill-type muscles on the OpenSim arm26 paths; co-contraction, short- and long-latency stretch "
                  "reflexes, a voluntary correction, anticipation with open eyes), per-subject and per-trial "
                  "variation, Table 1 anthropometry, 30 frames/s video sampling with a random frame phase, "
                  "digitisation noise.").format(settings.seed)
        truth_row = ("| `truth_neural_control_SYNTHETIC.csv` | the neural control and strength behind each trial "
                     "(no PID truth exists), frame phase, trial-variation scale |")
    else:
        origin = ("Generated by `jaxelbow synth --generator pid --seed {} --out <this folder>` from the PID model "
                  "plus activation dynamics (per-subject and per-trial parameter variation around the paper's "
                  "presets, Table 1 anthropometry, 30 frames/s video sampling with a random frame phase, "
                  "digitisation noise).").format(settings.seed)
        truth_row = "| `truth_parameters_SYNTHETIC.csv` | the truth behind each trial (SI), frame phase, trial-variation scale |"
    lines = [
        "# SYNTHETIC virtual volunteers (not measured data)",
        "",
        origin + " See `../README.md` for the formats and `settings.json` for every number.",
        "",
        "| file | content |",
        "|---|---|",
        "| `responses_SYNTHETIC.csv` | the trials, tidy long format (`subject, condition, trial, time_s, hand_y_mm`) |",
        truth_row,
        "| `intra_subject_cora_SYNTHETIC.csv` | achieved Table 2: CORA of trial 2 vs trial 1 (+ mean, sd rows) |",
        "| `corridors_SYNTHETIC.csv` | per-condition mean, +/-1 SD, +/-2 SD over the 5 subjects, 1 ms grid 0-1000 ms |",
        "| `settings.json` | seed, all distributions, calibrated trial scales, achieved table, preset check |",
        "| `fig2_trials_subject1_SYNTHETIC.png`, `fig3_corridors_SYNTHETIC.png` | Fig. 2 and Fig. 3 style plots |",
        "",
        "| condition | intra-subject CORA mean / SD (this synthetic draw) | paper Table 2 mean / SD "
        "| preset vs synthetic mean (CORA) |",
        "|---|---|---|---|",
    ]
    for c in CONDITIONS:
        sd = "" if achieved_sd is None else f" / {achieved_sd[c]:.3f}"
        lines.append(f"| {c} | {achieved[c]:.3f}{sd} | {PAPER_INTRA_SUBJECT_CORA_MEAN[c]:.3f} / "
                     f"{PAPER_TABLE2_SD[c]:.3f} | {check[c]['vs_mean']:.3f} |")
    if report is not None:
        n = report["n_seeds"]
        first = settings.seed if first_seed is None else first_seed
        lines += ["", f"Calibration checks, expected over {n} seeds from {first} (`settings.json` also holds "
                  f"the same checks on {n} held-out seeds):", "",
                  "| condition | intra-subject CORA mean (Table 2) | SD (Table 2) | mean-trace peak mm (paper's model) "
                  "| peak time ms (paper's model) |", "|---|---|---|---|---|"]
        for c in CONDITIONS:
            a, p = report["cora"][c], report["peaks"][c]
            lines.append(f"| {c} | {a['mean']:.3f} ({a['paper_mean']:.3f}) | {a['sd']:.3f} ({a['paper_sd']:.3f}) | "
                         f"{p['peak_m'] * 1e3:.1f} ({p['ref_peak_m'] * 1e3:.1f}) | {p['time_s'] * 1e3:.0f} "
                         f"({p['ref_time_s'] * 1e3:.0f}) |")
    return "\n".join(lines) + "\n"
