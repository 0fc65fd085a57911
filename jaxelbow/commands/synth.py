"""``jaxelbow synth``: generate the SYNTHETIC virtual-volunteer dataset (5 subjects x 4 conditions x 2 trials)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..errors import InputError

ORDER = 40



def register(sub) -> None:
    p = sub.add_parser(
        "synth",
        help="generate the synthetic virtual-volunteer test dataset",
        description="Generate SYNTHETIC test responses (5 subjects of Table 1 x 4 conditions x 2 trials) from a "
        "richer truth than the fitted model (activation dynamics, per-subject and per-trial variation, 30 "
        "frames/s video sampling, digitisation noise), calibrated so that the mean intra-subject CORA per "
        "condition matches the paper's Table 2. Writes the responses, the settings, the truth parameters, the "
        "achieved intra-subject table, the corridors and two figures into --out.",
    )
    p.add_argument("--seed", type=int, default=2016, help="random seed (default 2016, the shipped dataset)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (e.g. data/virtual_volunteers)")
    p.add_argument("--settings", metavar="FILE", help="start from the settings of a settings.json (its seed is "
                   "replaced by --seed; its trial_scale by calibration unless --no-calibrate)")
    p.add_argument("--no-calibrate", action="store_true", help="use the trial_scale as given, do not calibrate")
    p.add_argument("--tolerance", type=float, default=0.01,
                   help="calibration: largest |achieved - paper| of a condition's mean intra-subject CORA (default 0.01)")
    p.add_argument("--no-plots", action="store_true", help="do not write the figures")
    p.set_defaults(func=run)


def _write_csv(path, header, rows) -> None:
    from .._io import write_csv

    write_csv(path, header, rows, comments=["SYNTHETIC data (jaxelbow synth virtual volunteers), not measured."])


def _preset_check(corridors) -> dict:
    """Exact CORA of each preset (average subject) against the generated mean, and against the corridor."""
    import numpy as np

    from ..metrics import CoraOptions, cora
    from ..elbow.rollout import simulate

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
    import jax

    with jax.enable_x64(True):
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    import dataclasses

    from .. import __version__, synth
    from ..dataset import condition_corridors, write_corridors, write_responses
    from ..elbow.presets import CONDITIONS, PAPER_CORA, PAPER_INTRA_SUBJECT_CORA_MEAN

    from ._common import check_output_dir, check_output_path

    out = check_output_dir(args.out, "--out")  # before any work (calibration takes a while)
    names = [synth.RESPONSES_FILE, synth.TRUTH_FILE, synth.INTRA_FILE, synth.CORRIDORS_FILE, synth.SETTINGS_FILE,
             "README.md"]
    if not args.no_plots:
        names += ["fig2_trials_subject1_SYNTHETIC.png", "fig3_corridors_SYNTHETIC.png"]
    for name in names:
        check_output_path(out / name, "--out")
    if args.seed < 0:
        raise InputError(f"--seed {args.seed} must be >= 0")
    if not args.tolerance > 0:
        raise InputError(f"--tolerance {args.tolerance} must be > 0")
    settings = synth.SynthSettings()
    if args.settings:
        try:
            doc = json.loads(Path(args.settings).read_text())
        except FileNotFoundError:
            raise InputError(f"{args.settings}: file not found") from None
        except json.JSONDecodeError as exc:
            raise InputError(f"{args.settings}: not JSON ({exc})") from None
        settings = synth.SynthSettings.from_json(doc.get("settings", doc))
    settings = dataclasses.replace(settings, seed=args.seed)
    if not args.no_calibrate:
        print(f"calibrating the trial variation (seed {args.seed}, tolerance {args.tolerance}) ...")
        settings = synth.calibrate(settings, tolerance=args.tolerance, log=lambda s: print("  " + s))
    vv = synth.generate(settings)
    table = synth.intra_subject_cora(vv.responses)
    corridors = condition_corridors(vv.responses)
    check = _preset_check(corridors)

    label = "SYNTHETIC virtual volunteers (jaxelbow synth), not measured data"
    write_responses(out / synth.RESPONSES_FILE, vv.responses, comments=[
        label,
        f"seed {settings.seed}; generation settings: {synth.SETTINGS_FILE}; truth: {synth.TRUTH_FILE}",
        "time_s: time after the cut [s] (30 frames/s video, random frame phase); hand_y_mm: vertical hand "
        "displacement [mm], downward negative",
    ])
    from ..elbow.model import ELBOW, FIT_PARAMS
    from ..model import column_name

    fields = (*FIT_PARAMS, "activation_tau")
    truth_cols = ["subject", "condition", "trial", *fields, "frame_phase_s", "trial_variation_scale"]
    header = ["subject", "condition", "trial", *(f"truth_{column_name(f, ELBOW.param_units[f])}" for f in fields),
              "frame_phase_s", "trial_variation_scale"]
    _write_csv(out / synth.TRUTH_FILE, header,
               [[r[c] if isinstance(r[c], (int, str)) else f"{r[c]:.8g}" for c in truth_cols] for r in vv.truth])
    from ..metrics import CoraRating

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
    from .._io import atomic_write

    extra = {
        "jaxelbow_version": __version__,
        "calibrated": not args.no_calibrate,
        "calibration": {"targets_paper_table2_mean": dict(PAPER_INTRA_SUBJECT_CORA_MEAN), "tolerance": args.tolerance,
                        "achieved_mean_intra_subject_cora": achieved,
                        "method": "CORA of trial 2 vs trial 1 (jaxelbow.metrics.intra_subject_table), both resampled "
                                  "linearly to 1 ms on 0-1000 ms, CORA interval T_MIN=0, T_MAX=1 s"},
        "check_presets_vs_generated_mean": check,
        "files": {"responses": synth.RESPONSES_FILE, "truth": synth.TRUTH_FILE, "intra_subject_cora": synth.INTRA_FILE,
                  "corridors": synth.CORRIDORS_FILE},
        "notes": synth.__doc__.split("\n\n")[1:4],
    }
    with atomic_write(out / synth.SETTINGS_FILE) as fh:
        fh.write(synth.settings_json(settings, extra))
    with atomic_write(out / "README.md") as fh:
        fh.write(_readme(settings, achieved, check))
    if not args.no_plots:
        from ..figures import plot_corridors, plot_trials

        tag = f"({synth.SYNTHETIC_LABEL})"
        plot_trials(out / "fig2_trials_subject1_SYNTHETIC.png", vv.responses, 1, label=tag)
        plot_corridors(out / "fig3_corridors_SYNTHETIC.png", corridors, label=tag, responses=vv.responses)

    print(f"\nSYNTHETIC virtual volunteers, seed {settings.seed}: {len(vv.responses)} trials -> {out}/")
    print("mean intra-subject CORA (trial 2 vs trial 1, 0-1000 ms) per condition:")
    print(f"  {'condition':<20} {'achieved':>8} {'paper':>7} {'diff':>7}  trial_scale")
    for c in CONDITIONS:
        print(f"  {c:<20} {achieved[c]:8.3f} {PAPER_INTRA_SUBJECT_CORA_MEAN[c]:7.3f} "
              f"{achieved[c] - PAPER_INTRA_SUBJECT_CORA_MEAN[c]:+7.3f}  {settings.trial_scale[c]:.4g}")
    print("check: preset (average subject) vs generated mean, exact CORA 0-1000 ms:")
    for c in CONDITIONS:
        v = check[c]
        print(f"  {c:<20} vs mean {v['vs_mean']:.3f}  vs corridor {v['vs_corridor']:.3f}  (paper's fit: "
              f"{PAPER_CORA[c]:.3f}); peak mean {v['mean_peak_mm']:.1f} mm, preset {v['preset_peak_mm']:.1f} mm")
    return 0


def _readme(settings, achieved, check) -> str:
    from ..elbow.presets import CONDITIONS, PAPER_INTRA_SUBJECT_CORA_MEAN

    lines = [
        "# SYNTHETIC virtual volunteers (not measured data)",
        "",
        "Generated by `jaxelbow synth --seed {} --out <this folder>` from a richer truth than the model a fit "
        "uses (activation dynamics, per-subject and per-trial parameter variation around the paper's presets, "
        "Table 1 anthropometry, 30 frames/s video sampling with a random frame phase, digitisation noise). "
        "See `../README.md` for the formats and `settings.json` for every distribution.".format(settings.seed),
        "",
        "| file | content |",
        "|---|---|",
        "| `responses_SYNTHETIC.csv` | the trials, tidy long format (`subject, condition, trial, time_s, hand_y_mm`) |",
        "| `truth_parameters_SYNTHETIC.csv` | the truth behind each trial (SI), frame phase, trial-variation scale |",
        "| `intra_subject_cora_SYNTHETIC.csv` | achieved Table 2: CORA of trial 2 vs trial 1 (+ mean, sd rows) |",
        "| `corridors_SYNTHETIC.csv` | per-condition mean, +/-1 SD, +/-2 SD over the 5 subjects, 1 ms grid 0-1000 ms |",
        "| `settings.json` | seed, all distributions, calibrated trial scales, achieved table, preset check |",
        "| `fig2_trials_subject1_SYNTHETIC.png`, `fig3_corridors_SYNTHETIC.png` | Fig. 2 and Fig. 3 style plots |",
        "",
        "| condition | mean intra-subject CORA (synthetic) | paper Table 2 mean | preset vs synthetic mean (CORA) |",
        "|---|---|---|---|",
    ]
    for c in CONDITIONS:
        lines.append(f"| {c} | {achieved[c]:.3f} | {PAPER_INTRA_SUBJECT_CORA_MEAN[c]:.3f} | {check[c]['vs_mean']:.3f} |")
    return "\n".join(lines) + "\n"
