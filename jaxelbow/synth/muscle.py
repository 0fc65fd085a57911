"""SYNTHETIC virtual volunteers from a muscle-driven elbow (the default generator; docs/muscle.md).

The truth is not the fitted model: six Hill-type MuJoCo muscles on arm26 paths, driven by a neural
controller (co-contraction, a short- and long-latency stretch reflex, a voluntary correction, an
anticipatory activation with open eyes: :mod:`jaxelbow.models.elbow.muscle`), on each subject's Table 1
anthropometry. Variation:

* per subject (shared by the four conditions): log-normal factors on strength (every muscle's
  maximum isometric force), reflex gain, co-contraction and voluntary gain, a normal offset on the
  three latencies, and a log-normal consistency factor on the subject's trial variation;
* per trial: log-normal factors on reflex gain, co-contraction, voluntary gain, strength and the
  anticipation amplitude, normal jitter on the latencies and on the anticipation time, each scaled
  by the condition's calibrated ``trial_scale`` and the subject's consistency;
* video sampling at 30 frames/s with a random frame phase, digitisation noise (as the PID generator).

Calibration, to what is known of the volunteers and nothing more (:func:`calibrate`):

1. *responses* (``calibrate_response``; the defaults below are its result): the condition-level
   neural control (co-contraction when tensed, reflex gains tensed/relaxed, long-latency weight
   open/closed, anticipation tensed/relaxed, voluntary gain, filter and latency) of the average
   subject without variation, by least squares on the relative errors of the peak hand drop and its
   time against the paper's model (its Table 3 parameters simulated by jaxelbow, docs/model.md §6),
   with a small weight on y(1 s) so that the recovery stays near the paper's;
2. *repeatability*: each condition's ``trial_scale`` by bisection so that the mean intra-subject
   CORA, **averaged over ``n_seeds`` seeds**, is Table 2's mean.

:func:`calibration_report` gives both checks as expected values over seeds: intra-subject CORA
mean and SD per condition vs Table 2 (within 0.03 and 0.05) and the mean peak drop and peak time
vs the paper's model (within 20 %).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from .. import precision
from ..errors import InputError, check_nonnegative, check_positive
from ..formats.dataset import PAPER_TABLE2_SD, ResponseSet
from ..models.elbow.anthropometry import AVERAGE_SUBJECT, load_subjects
from ..models.elbow.muscle import build_arms, simulate_arms
from ..models.elbow.presets import CONDITIONS, PAPER_INTRA_SUBJECT_CORA_MEAN
from ..models.elbow.rollout import simulate
from .pid import VirtualVolunteers, _video, bisect_trial_scale, check_shared_settings, intra_subject_cora

__all__ = ["MuscleSettings", "generate", "calibrate", "calibrate_response", "calibration_report",
           "reference_peaks", "GENERATOR", "TRUTH_FILE", "RESPONSE_KNOBS"]

GENERATOR = "muscle"
TRUTH_FILE = "truth_neural_control_SYNTHETIC.csv"

#: The condition-level controls fitted by :func:`calibrate_response`, with their bounds.
RESPONSE_KNOBS = {
    "cocontraction_tensed": (0.10, 0.35),
    "reflex_gain_tensed": (0.0, 30.0),
    "reflex_gain_relaxed": (0.0, 30.0),
    "voluntary_gain": (0.0, 5.0),
    "voluntary_tau": (0.02, 0.3),
    "anticipation_tensed": (0.0, 0.5),
    "anticipation_relaxed": (0.0, 0.5),
    "long_to_short_open": (0.0, 6.0),
    "long_to_short_closed": (0.0, 6.0),
    "voluntary_latency": (0.10, 0.25),
}


@dataclass(frozen=True)
class MuscleSettings:
    """Every number of the muscle generator (SI; log-normal sds are of the natural log of the factor)."""

    seed: int = 401  # the shipped dataset's draw (docs/muscle.md: chosen by its nearness to Table 2)
    n_trials: int = 2
    # --- condition-level neural control: calibrate_response(starts=8)'s result on the average subject
    cocontraction_tensed: float = 0.1631
    cocontraction_relaxed: float = 0.02
    reflex_gain_tensed: float = 4.3862
    reflex_gain_relaxed: float = 2.3701
    long_to_short_open: float = 1.0865
    long_to_short_closed: float = 0.6196
    anticipation_tensed: float = 0.0714
    anticipation_relaxed: float = 0.0374
    voluntary_gain: float = 0.2911
    voluntary_tau: float = 0.1224
    voluntary_latency: float = 0.1
    latency_short: float = 0.025
    latency_long: float = 0.060
    velocity_weight: float = 0.1
    anticipation_time: float = 0.0
    anticipation_rise: float = 0.05
    anticipation_decay: float = 0.3
    strength: float = 1.0
    # --- per subject
    subject_log_sd_strength: float = 0.15
    subject_log_sd_reflex: float = 0.2
    subject_log_sd_cocontraction: float = 0.2
    subject_log_sd_voluntary: float = 0.2
    subject_sd_latency: float = 0.003
    subject_log_sd_consistency: float = 0.2  # chosen by check (a)'s SDs: 0.4 and 0.3 gave closed_eye_tensed 0.17 on held-out seeds
    # --- per trial (times the condition's trial_scale and the subject's consistency)
    # reflex gain 0.075 and co-contraction 0.3 (were 0.15 and 0.15): the reflex output already scales
    # with the trial's background activation (automatic gain compensation), so most of its trial
    # variation comes through the co-contraction; see docs/muscle.md, "Variation between people and trials"
    trial_log_sd_reflex: float = 0.075
    trial_log_sd_cocontraction: float = 0.3
    trial_log_sd_voluntary: float = 0.15
    trial_log_sd_strength: float = 0.05
    trial_log_sd_anticipation: float = 0.3
    trial_sd_anticipation_time: float = 0.02
    trial_sd_latency: float = 0.003
    # calibrate()'s result over 64 seeds from 2016 (the calibration stored in the shipped settings.json)
    trial_scale: Mapping[str, float] = field(default_factory=lambda: dict(zip(CONDITIONS, (1.5, 1.3125, 0.9375, 1.875))))
    # --- measurement and numerics
    frame_rate: float = 30.0
    noise_sd: float = 0.0015
    sim_dt: float = 0.0005

    def __post_init__(self):
        check_shared_settings(self)
        for f in dataclasses.fields(self):
            if f.name in ("seed", "n_trials", "trial_scale"):
                continue
            v = getattr(self, f.name)
            if f.name in ("frame_rate", "sim_dt", "voluntary_tau", "anticipation_rise", "anticipation_decay",
                          "strength"):
                check_positive(f.name, v)
            elif f.name != "anticipation_time":
                check_nonnegative(f.name, v)
            elif not math.isfinite(v):
                raise InputError(f"{f.name}={v!r} must be finite")
        for name in ("cocontraction_tensed", "cocontraction_relaxed"):
            if getattr(self, name) >= 1:
                raise InputError(f"{name}={getattr(self, name)!r} must be < 1 (an activation)")

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["trial_scale"] = dict(self.trial_scale)
        d["generator"] = GENERATOR
        return d

    @classmethod
    def from_json(cls, d: Mapping) -> "MuscleSettings":
        d = {k: v for k, v in d.items() if k != "generator"}
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = [k for k in d if k not in names]
        if unknown:
            raise InputError(f"unknown muscle-generator setting(s) {', '.join(unknown)}")
        return cls(**d)


# --------------------------------------------------------------------------- draws and controls

_SUBJECT_DRAWS = ("strength", "reflex", "cocontraction", "voluntary", "latency", "consistency")
_TRIAL_DRAWS = ("reflex", "cocontraction", "voluntary", "strength", "anticipation", "anticipation_time",
                "latency_short", "latency_long", "latency_voluntary")


def _draws(settings: MuscleSettings, n_subjects: int) -> dict:
    """All random numbers, in a fixed order and shape before any scaling (a seed fixes the dataset;
    calibration only rescales the same draws). Per-subject draws are centred over the subjects."""
    rng = np.random.default_rng(settings.seed)
    S, C, T = n_subjects, len(CONDITIONS), settings.n_trials
    out = {f"subj_{n}": rng.standard_normal(S) for n in _SUBJECT_DRAWS}
    out.update({f"trial_{n}": rng.standard_normal((S, C, T)) for n in _TRIAL_DRAWS})
    out["frame_phase"] = rng.uniform(size=(S, C, T))
    out["noise"] = rng.standard_normal((S, C, T, int(math.ceil(settings.frame_rate * 1.0)) + 3))
    if S > 1:
        for n in _SUBJECT_DRAWS:
            out[f"subj_{n}"] = out[f"subj_{n}"] - out[f"subj_{n}"].mean()
    return out


def _condition_control(s: MuscleSettings, cond: str) -> dict:
    tensed = cond.endswith("tensed")
    open_eye = cond.startswith("open")
    return {
        "cocontraction": s.cocontraction_tensed if tensed else s.cocontraction_relaxed,
        "reflex_gain": s.reflex_gain_tensed if tensed else s.reflex_gain_relaxed,
        "long_to_short": s.long_to_short_open if open_eye else s.long_to_short_closed,
        "anticipation": (s.anticipation_tensed if tensed else s.anticipation_relaxed) if open_eye else 0.0,
        "latency_short": s.latency_short, "latency_long": s.latency_long,
        "voluntary_latency": s.voluntary_latency, "voluntary_gain": s.voluntary_gain,
        "voluntary_tau": s.voluntary_tau, "velocity_weight": s.velocity_weight,
        "anticipation_time": s.anticipation_time, "anticipation_rise": s.anticipation_rise,
        "anticipation_decay": s.anticipation_decay, "strength": s.strength,
    }


def _truth(settings: MuscleSettings, draws: Mapping, subject_ids: list[int], *, vary: bool = True) -> list[dict]:
    """One row per (subject, condition, trial): the neural control and strength behind the trial."""
    s = settings
    rows = []
    for i, sid in enumerate(subject_ids):
        cons = math.exp(s.subject_log_sd_consistency * draws["subj_consistency"][i]) if vary else 0.0
        for j, cond in enumerate(CONDITIONS):
            base = _condition_control(s, cond)
            sc = s.trial_scale[cond] * cons
            for k in range(s.n_trials):
                def tr(name):
                    return draws[f"trial_{name}"][i, j, k] if vary else 0.0

                def sj(name):
                    return draws[f"subj_{name}"][i] if vary else 0.0

                lat_subject = s.subject_sd_latency * sj("latency")
                row = dict(base)
                row.update({
                    "subject": sid, "condition": cond, "trial": k + 1,
                    "strength": base["strength"] * math.exp(s.subject_log_sd_strength * sj("strength")
                                                            + sc * s.trial_log_sd_strength * tr("strength")),
                    "reflex_gain": base["reflex_gain"] * math.exp(s.subject_log_sd_reflex * sj("reflex")
                                                                  + sc * s.trial_log_sd_reflex * tr("reflex")),
                    "cocontraction": min(0.4, base["cocontraction"] * math.exp(
                        s.subject_log_sd_cocontraction * sj("cocontraction")
                        + sc * s.trial_log_sd_cocontraction * tr("cocontraction"))),
                    "voluntary_gain": base["voluntary_gain"] * math.exp(
                        s.subject_log_sd_voluntary * sj("voluntary") + sc * s.trial_log_sd_voluntary * tr("voluntary")),
                    "anticipation": base["anticipation"] * math.exp(sc * s.trial_log_sd_anticipation
                                                                    * tr("anticipation")),
                    # never before the cut: the hand is at rest until then (the video's first frame)
                    "anticipation_time": max(0.0, base["anticipation_time"] + sc * s.trial_sd_anticipation_time
                                             * tr("anticipation_time")),
                    "latency_short": max(0.01, base["latency_short"] + lat_subject
                                         + sc * s.trial_sd_latency * tr("latency_short")),
                    "latency_long": max(0.03, base["latency_long"] + lat_subject
                                        + sc * s.trial_sd_latency * tr("latency_long")),
                    "voluntary_latency": max(0.08, base["voluntary_latency"] + lat_subject
                                             + sc * s.trial_sd_latency * tr("latency_voluntary")),
                    "frame_phase_s": float(draws["frame_phase"][i, j, k]) / s.frame_rate,
                    "trial_variation_scale": sc,
                })
                rows.append(row)
    return rows


_CONTROL_FIELDS = ("cocontraction", "reflex_gain", "latency_short", "latency_long", "long_to_short",
                   "velocity_weight", "voluntary_gain", "voluntary_latency", "voluntary_tau", "anticipation",
                   "anticipation_time", "anticipation_rise", "anticipation_decay")


class _Batch:
    """Built MuJoCo arms for a fixed layout of rows (heights and masses), reused across calls that
    change only the controls and the strength (calibration)."""

    def __init__(self, heights, masses, dt):
        self.arms = build_arms(heights, masses, dt=dt)
        m = self.arms.model
        self.f0 = m.actuator_gainprm[self.arms.act_ids, 2].copy()

    def run(self, rows, t_end, progress=None):
        m = self.arms.model
        ids = self.arms.act_ids
        f = self.f0 * np.array([r["strength"] for r in rows])[:, None]
        control = {k: np.array([r[k] for r in rows], float) for k in _CONTROL_FIELDS}
        try:
            m.actuator_gainprm[ids, 2] = f
            m.actuator_biasprm[ids, 2] = f
            return simulate_arms(self.arms, control, t_start=-0.1, t_end=t_end, progress=progress)
        finally:  # the built arms keep their own strength between runs
            m.actuator_gainprm[ids, 2] = self.f0
            m.actuator_biasprm[ids, 2] = self.f0


def _duration(fps: float) -> float:
    return round(math.ceil((1.0 + 2.0 / fps) * 10) / 10, 6)


def _layout(settings: MuscleSettings, subjects: Mapping, n_seeds: int = 1):
    ids = sorted(subjects)
    rows_per_seed = []
    for k in range(n_seeds):
        s = dataclasses.replace(settings, seed=settings.seed + k)
        rows_per_seed.append((s, _draws(s, len(ids))))
    heights, masses = [], []
    for _ in range(n_seeds):
        for sid in ids:
            for _c in CONDITIONS:
                for _t in range(settings.n_trials):
                    heights.append(float(subjects[sid].height_m))
                    masses.append(float(subjects[sid].forearm_hand_kg))
    return ids, rows_per_seed, heights, masses


def _responses(settings, ids, draws, rows, result, offset):
    traces = {}
    t = result["time"]
    y = result["hand_y"]
    for n, row in enumerate(rows):
        i, j, k = ids.index(row["subject"]), CONDITIONS.index(row["condition"]), row["trial"] - 1
        traces[(row["subject"], row["condition"], row["trial"])] = _video(
            t, y[offset + n], row["frame_phase_s"], settings.frame_rate, settings.noise_sd * draws["noise"][i, j, k])
    return ResponseSet.from_traces(traces, "<SYNTHETIC virtual volunteers, muscle-driven generator>")


def _subjects(subjects):
    return dict(load_subjects() if subjects is None else subjects)


def generate_many(settings: MuscleSettings, subjects: Mapping | None = None, *, n_seeds: int = 1, batch=None,
                  progress=None) -> list:
    """Datasets for seeds ``settings.seed`` .. ``settings.seed + n_seeds - 1`` in one batched run.
    Returns a list of :class:`jaxelbow.synth.pid.VirtualVolunteers`."""

    subjects = _subjects(subjects)
    ids, per_seed, heights, masses = _layout(settings, subjects, n_seeds)
    if batch is None:
        batch = _Batch(heights, masses, settings.sim_dt)
    rows_all = []
    truths = []
    for s, draws in per_seed:
        rows = _truth(s, draws, ids)
        truths.append(rows)
        rows_all += rows
    result = batch.run(rows_all, _duration(settings.frame_rate), progress=progress)
    out = []
    offset = 0
    for (s, draws), rows in zip(per_seed, truths):
        resp = _responses(s, ids, draws, rows, result, offset)
        for n, r in enumerate(rows):
            r["holding_flexor_activation"] = float(result["holding"][offset + n][batch.arms.flexor].mean())
        out.append(VirtualVolunteers(resp, rows, s))
        offset += len(rows)
    return out


def generate(settings: MuscleSettings = MuscleSettings(), subjects: Mapping | None = None, progress=None):
    """One SYNTHETIC dataset (``VirtualVolunteers``: responses, truth rows, settings)."""
    return generate_many(settings, subjects, progress=progress)[0]


# --------------------------------------------------------------------------- reference and checks


def reference_peaks() -> dict[str, tuple[float, float]]:
    """{condition: (peak hand drop [m], time of the peak [s])} of the paper's model: its Table 3
    parameters on the average subject, simulated by jaxelbow (docs/model.md §6)."""

    out = {}
    with precision.analysis():
        for c in CONDITIONS:
            y = np.asarray(simulate(c, save="hand"), dtype=float)
            i = int(np.argmin(y))
            out[c] = (float(y[i]), i * 1e-3)
    return out


def _peaks(responses, dt: float = 0.001) -> dict[str, tuple[float, float]]:
    """Per condition, the peak drop and its time of the condition's mean trace (every trial linearly
    interpolated to 1 ms on 0–1 s and averaged: the mean line of the paper's Fig. 3 corridors)."""
    grid = np.arange(int(round(1.0 / dt)) + 1) * dt
    acc: dict = {}
    for (s, c, tr), (t, y) in responses.items():
        acc.setdefault(c, []).append(np.interp(grid, t, y))
    out = {}
    for c, v in acc.items():
        mean = np.mean(v, axis=0)
        i = int(np.argmin(mean))
        out[c] = (float(mean[i]), float(grid[i]))
    return out


def calibration_report(datasets: list, reference: Mapping | None = None) -> dict:
    """The two calibration checks as expected values over the datasets (one per seed):
    ``cora``: {condition: {mean, sd, paper_mean, paper_sd, ok}} (|mean − paper| ≤ 0.03, |sd − paper| ≤ 0.05);
    ``peaks``: {condition: {peak_m, time_s, ref_peak_m, ref_time_s, ok}}: peak drop and time of the
    condition's mean trace, averaged over the seeds (both within 20 %)."""

    reference = reference_peaks() if reference is None else reference
    means = {c: [] for c in CONDITIONS}
    sds = {c: [] for c in CONDITIONS}
    peaks = {c: [] for c in CONDITIONS}
    for vv in datasets:
        table = intra_subject_cora(vv.responses)
        for c, v in table["by_condition"].items():
            means[c].append(v["mean"].total)
            sds[c].append(v["sd"].total)
        for c, p in _peaks(vv.responses).items():
            peaks[c].append(p)
    cora_rows, peak_rows = {}, {}
    for c in CONDITIONS:
        m, sd = float(np.mean(means[c])), float(np.mean(sds[c]))
        pm, psd = PAPER_INTRA_SUBJECT_CORA_MEAN[c], PAPER_TABLE2_SD[c]
        cora_rows[c] = {"mean": m, "sd": sd, "paper_mean": pm, "paper_sd": psd,
                        "ok": abs(m - pm) <= 0.03 and abs(sd - psd) <= 0.05}
        pk = float(np.mean([p for p, _ in peaks[c]]))
        tm = float(np.mean([q for _, q in peaks[c]]))
        rp, rt = reference[c]
        peak_rows[c] = {"peak_m": pk, "time_s": tm, "ref_peak_m": rp, "ref_time_s": rt,
                        "ok": abs(pk / rp - 1) <= 0.2 and abs(tm / rt - 1) <= 0.2}
    return {"n_seeds": len(datasets), "cora": cora_rows, "peaks": peak_rows}


# --------------------------------------------------------------------------- calibration


def calibrate_response(settings: MuscleSettings = MuscleSettings(), *, reference: Mapping | None = None,
                       starts: int = 1, seed: int = 0, max_nfev: int = 80, log=None) -> MuscleSettings:
    """Stage 1: the condition-level neural control (:data:`RESPONSE_KNOBS`) of the average subject
    without variation, by least squares on the relative errors of the peak drop and its time against
    :func:`reference_peaks`, plus 0.3 × the y(1 s) error over 60 mm. ``starts``: the first from
    ``settings``, the others log-normal perturbations of it (SD 0.3, ``seed``), clipped to the bounds;
    the lowest cost wins. The shipped defaults are ``calibrate_response(starts=8)`` from the previous
    defaults (``jaxelbow synth --calibrate-response 8``). :func:`calibration_report` then checks the
    expected values with the variation."""
    from scipy.optimize import least_squares  # deferred: SciPy submodule, slow to import

    reference = reference_peaks() if reference is None else reference
    y1 = _reference_y1()
    names = list(RESPONSE_KNOBS)
    lo = np.array([RESPONSE_KNOBS[n][0] for n in names])
    hi = np.array([RESPONSE_KNOBS[n][1] for n in names])
    n_c = len(CONDITIONS)
    batch = _Batch([AVERAGE_SUBJECT.height_m] * n_c, [AVERAGE_SUBJECT.forearm_hand_kg] * n_c, settings.sim_dt)
    draws = {"frame_phase": np.zeros((1, n_c, 2))}

    def residual(x):
        s = dataclasses.replace(settings, n_trials=2, **dict(zip(names, map(float, x))))
        rows = [r for r in _truth(s, draws, [0], vary=False) if r["trial"] == 1]
        try:
            res = batch.run(rows, 1.05)
        except InputError:
            return np.full(3 * n_c, 10.0)
        t, y = res["time"], res["hand_y"]
        out = []
        for n, c in enumerate(CONDITIONS):
            i = int(np.argmin(y[n]))
            rp, rt = reference[c]
            out += [(y[n, i] - rp) / abs(rp), (t[i] - rt) / rt, 0.3 * (np.interp(1.0, t, y[n]) - y1[c]) / 0.06]
        return np.array(out)

    check_positive("starts", starts)
    rng = np.random.default_rng(seed)
    x0 = np.clip([getattr(settings, n) for n in names], lo, hi)
    best = None
    for k in range(int(starts)):
        x = x0 if k == 0 else np.clip(x0 * np.exp(0.3 * rng.standard_normal(x0.size)), lo, hi)
        sol = least_squares(residual, x, bounds=(lo, hi), diff_step=0.03, max_nfev=max_nfev)
        if log:
            log(f"response calibration, start {k + 1}/{starts}: cost {sol.cost:.4g} after {sol.nfev} evaluations")
        if best is None or sol.cost < best.cost:
            best = sol
    return dataclasses.replace(settings, **{n: round(float(v), 4) for n, v in zip(names, best.x)})


def _reference_y1() -> dict[str, float]:


    with precision.analysis():
        return {c: float(np.asarray(simulate(c, save="hand"))[1000]) for c in CONDITIONS}


def calibrate(settings: MuscleSettings = MuscleSettings(), subjects: Mapping | None = None, *, n_seeds: int = 64,
              targets: Mapping[str, float] = PAPER_INTRA_SUBJECT_CORA_MEAN, tolerance: float = 0.01,
              max_iter: int = 30, scale_range: tuple[float, float] = (0.0, 3.0), log=None,
              progress: bool = False) -> MuscleSettings:
    """Stage 2: each condition's ``trial_scale`` so that the mean intra-subject CORA, averaged over
    ``n_seeds`` seeds, is ``targets`` within ``tolerance`` (bisection, all conditions at once; the
    arms are built once). Raises InputError if a target is out of reach inside ``scale_range``."""

    check_positive("n_seeds", n_seeds)
    subjects = _subjects(subjects)
    _, _, heights, masses = _layout(settings, subjects, n_seeds)
    batch = _Batch(heights, masses, settings.sim_dt)

    def achieved(scales):
        s = dataclasses.replace(settings, trial_scale=dict(scales))
        sets = generate_many(s, subjects, n_seeds=n_seeds, batch=batch)
        per = [{c: v["mean"].total for c, v in intra_subject_cora(vv.responses)["by_condition"].items()}
               for vv in sets]
        return {c: float(np.mean([p[c] for p in per])) for c in CONDITIONS}

    scales = bisect_trial_scale(achieved, targets=targets, tolerance=tolerance, max_iter=max_iter,
                                scale_range=scale_range, log=log, progress=progress)
    return dataclasses.replace(settings, trial_scale=scales)
