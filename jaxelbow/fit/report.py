"""Fit results at the edges: the printed table, ``fit.json`` and the Fig. 5 style figure."""

from __future__ import annotations

import datetime
import hashlib
import json
import math
import platform
import shlex
import sys
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from .. import __version__
from .._io import atomic_write, finite_number, read_csv_table
from ..errors import InputError
from ..metrics import CoraRating
from ..model import MODELS, get_model
from ..models.elbow.model import FIT_PARAMS
from ..synth.muscle import TRUTH_FILE as MUSCLE_FILE
from ..synth.pid import TRUTH_FILE
from .optimize import FitResult

__all__ = ["result_to_dict", "write_json", "format_table", "at_bound", "fit_warnings", "BOUND_FRACTION",
           "SCHEMA_VERSION", "MIN_REPLAY_SCHEMA", "read_fit_json", "replay_setup", "replay_params", "provenance", "file_sha256", "read_truth", "json_safe"]

#: fit.json layout version (docs/formats.md); 2 added intervals, provenance and the truth block; 3 the
#: truth block's "kind" (pid | muscle) and the muscle generator's neural control; 4 the "protocol" and
#: "subject" blocks and the data block's "reader" (what `jaxelbow report` needs to re-simulate and re-read); 5 the
#: "model" key (elbow | body) and the body's fits in the same layout (with its "channels" and protocol block)
SCHEMA_VERSION = 5

#: the first fit.json layout that records the protocol and the subject (what a replay needs)
MIN_REPLAY_SCHEMA = 4

#: a fitted quantity this close to a bound (share of its bound range) is flagged
BOUND_FRACTION = 0.01


def at_bound(result: FitResult, frac: float = BOUND_FRACTION) -> dict:
    """{free quantity: "lower" | "upper"} for each fitted value within ``frac`` of its bound range
    from a bound (in log space for a positive range, as the fit searches it): the optimum may lie
    beyond it, and the value says little by itself."""
    out = {}
    st = result.structure
    for q in (q for q in st.quantities if q.name in st.free):
        b = getattr(result, "bounds", {}).get(q.name, getattr(q, "bounds", None))
        if b is None:
            continue
        lo, hi = b
        v = result.values[q.name]
        if lo > 0 and v > 0:  # the fit searches a positive range in log space (fit.optimize.to_bounded)
            lo, hi, v = math.log(lo), math.log(hi), math.log(v)
        span = hi - lo
        if v - lo <= frac * span:
            out[q.name] = "lower"
        elif hi - v <= frac * span:
            out[q.name] = "upper"
    return out


def fit_warnings(result: FitResult) -> list[str]:
    """What a user must know before reading the numbers: a fit that stopped without converging, and
    fitted values at a bound (:func:`at_bound`). One line each (printed on stderr, kept in fit.json)."""
    out = []
    if result.stopped.startswith("non-finite"):
        out.append(f"the fit stopped: {result.stopped}; the best finite iterate is reported (check the bounds "
                   "and the data)")
    elif result.stopped != "converged":
        out.append(f"the fit stopped ({result.stopped}) after {result.steps} steps without meeting its convergence "
                   "criterion: more --steps, or read its values as unconverged")
    for name, side in at_bound(result).items():
        lo, hi = result.bounds.get(name, next(q for q in result.structure.quantities if q.name == name).bounds)
        b = lo if side == "lower" else hi
        out.append(f"{name} = {result.values[name]:.4g} lies within {BOUND_FRACTION:.0%} of its bound range from the "
                   f"{side} bound {b:.4g}" + (" (log scale)" if lo > 0 else ""))
    return out


def provenance(argv=None) -> dict:
    """Who made a result file and how: versions, the command line, the time (UTC)."""

    import jax  # deferred: JAX on first use

    argv = sys.argv if argv is None else argv
    return {"jaxelbow_version": __version__, "python": platform.python_version(), "jax_version": jax.__version__,
            "command_line": " ".join(shlex.quote(a) for a in argv),
            "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}


def file_sha256(path) -> str:
    """SHA-256 of a file; of a folder (ISO-MME tests), over every file's relative path and bytes in
    sorted order."""

    h = hashlib.sha256()
    root = Path(path)
    files = [root] if not root.is_dir() else sorted(f for f in root.rglob("*") if f.is_file())
    for f in files:
        if root.is_dir():
            h.update(f.relative_to(root).as_posix().encode() + b"\0")
        with open(f, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()


#: (truth-file column, key, label) of the muscle generator's neural control shown beside a fit.
MUSCLE_TRUTH = (("cocontraction", "cocontraction", "co-contraction"),
                ("holding_flexor_activation", "holding", "holding act."),
                ("reflex_gain", "reflex_gain", "reflex gain"),
                ("reflex_latency_short_s", "latency_short", "reflex short [s]"),
                ("reflex_latency_long_s", "latency_long", "reflex long [s]"),
                ("voluntary_latency_s", "voluntary_latency", "voluntary [s]"),
                ("anticipation", "anticipation", "anticipation"))


def read_truth(responses_path) -> dict | None:
    """What generated a SYNTHETIC responses file (``jaxelbow synth``'s truth file in the same folder):
    ``{"kind": "pid", "conditions": {condition: {parameter: median}}}`` in SI for the PID generator
    (with the activation time constant under "activation_tau", a mechanism the fitted model lacks),
    ``{"kind": "muscle", ...}`` with the muscle generator's neural control (:data:`MUSCLE_TRUTH`;
    there are no PID values to recover); medians over subjects and trials. None when there is no
    truth file."""

    folder = Path(responses_path).parent
    if (folder / TRUTH_FILE).is_file() and (folder / MUSCLE_FILE).is_file():
        raise InputError(f"{folder} holds truth files of both generators ({TRUTH_FILE}, {MUSCLE_FILE}); "
                         "remove the stale one")
    if (folder / TRUTH_FILE).is_file():
        path = folder / TRUTH_FILE
        header, rows = _truth_rows(path)
        cols = {}
        for name in (*FIT_PARAMS, "activation_tau"):
            match = [i for i, h in enumerate(header) if h.startswith(f"truth_{name}_")]
            if len(match) == 1:
                cols[name] = match[0]
        kind = "pid"
    elif (folder / MUSCLE_FILE).is_file():
        path = folder / MUSCLE_FILE
        header, rows = _truth_rows(path)
        cols = {key: header.index(col) for col, key, _ in MUSCLE_TRUTH if col in header}
        kind = "muscle"
    else:
        return None
    return {"kind": kind, "file": str(path), "statistic": "median over subjects and trials",
            "conditions": _medians(path, header, rows, cols)}


def _truth_rows(path):
    header, rows = read_csv_table(path, ["condition"], empty="the truth file is empty")
    if not rows:
        raise InputError(f"{path}: the truth file has a header but no data rows")
    return header, rows


def _medians(path, header, rows, cols) -> dict:
    ci = header.index("condition")
    values: dict = {}
    for n, r in rows:
        if len(r) != len(header):
            raise InputError(f"{path}, line {n}: {len(r)} cells, the header has {len(header)}")
        vals = {k: finite_number(f"{path}, line {n}", header[i], r[i]) for k, i in cols.items()}
        values.setdefault(r[ci], []).append(vals)
    return {c: {k: float(np.median([v[k] for v in rs])) for k in cols} for c, rs in values.items()}


def _muscle_truth_lines(result, truth) -> list[str]:
    """The muscle generator's neural control beside the fitted PID: no value to recover, but the
    fitted latency and gain ratio can be set beside the generator's reflex latencies and levels."""
    conds = [c for c in result.params if c in truth["conditions"]]
    t = truth["conditions"]
    lines = ["", "the SYNTHETIC data come from the muscle-driven generator (docs/muscle.md): there is no PID truth. "
             "Its neural control (truth file, median over subjects and trials):"]
    keys = [(k, lab) for _, k, lab in MUSCLE_TRUTH if any(k in t[c] for c in conds)]
    rows = [["condition", *(lab for _, lab in keys)]]
    rows += [[c, *(f"{t[c][k]:.3g}" if k in t[c] else "-" for k, _ in keys)] for c in conds]
    lines += _columns(rows, "l" + "r" * len(keys))
    fitted = {c: result.params[c] for c in conds}
    closed = [c for c in conds if c.startswith("closed") and float(fitted[c].latency) > 0]
    if closed:
        c = closed[0]
        lines.append(f"  fitted latency ({c}) {float(fitted[c].latency) * 1e3:.0f} ms vs the generator's reflex "
                     f"latencies {t[c].get('latency_short', float('nan')) * 1e3:.0f} / "
                     f"{t[c].get('latency_long', float('nan')) * 1e3:.0f} ms and voluntary "
                     f"{t[c].get('voluntary_latency', float('nan')) * 1e3:.0f} ms")
    pairs = [(a, b) for a, b in (("open_eye_tensed", "open_eye_relaxed"), ("closed_eye_tensed", "closed_eye_relaxed"))
             if a in conds and b in conds]
    def ratio(x, y):
        return x / y if y > 0 else float("nan")

    nan = float("nan")
    for a, b in pairs:
        kp = ratio(float(fitted[b].kp), float(fitted[a].kp))
        rg = ratio(t[b].get("reflex_gain", nan), t[a].get("reflex_gain", nan))
        cc = ratio(t[b].get("cocontraction", nan), t[a].get("cocontraction", nan))
        lines.append(f"  K_p {b} / {a}: fitted {kp:.2f}; the generator's reflex gain ratio {rg:.2f}, "
                     f"co-contraction ratio {cc:.2f}")
    return lines


def json_safe(obj):
    """``obj`` with every non-finite float (NaN, ±inf) replaced by None: JSON has no NaN."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def _cora_dict(r: CoraRating) -> dict:
    return dict(r._asdict())


def result_to_dict(result: FitResult, *, data: Mapping | None = None, sensitivity=None, identifiability=None,
                   uncertainty=None, truth: Mapping | None = None, subject=None, protocol=None,
                   channels: Mapping[str, float] | None = None, argv=None) -> dict:
    """fit.json, one layout for every model (``schema_version``): the fitted parameters per condition,
    the structure's quantities with their intervals, the scores, the optimiser's record, warnings,
    uncertainty, the data and where given the generating values (``truth``), the sensitivity and
    identifiability, the weighted ``channels``, the model's own record of ``subject`` and ``protocol``
    (``Model.fit_record``: what a replay rebuilds) and provenance (``argv``, versions, time)."""
    st = result.structure
    FIT_PARAMS, PARAM_UNITS = st.model.fit_params, st.model.param_units
    edge = at_bound(result)
    quantities = {
        q.name: {"value": result.values[q.name], "paper": q.paper if getattr(q, "published", True) else None,
                 "start": q.paper, "unit": q.unit, "free": q.name in st.free,
                 "bounds": list(result.bounds.get(q.name, q.bounds)), "at_bound": edge.get(q.name),
                 "description": q.description}
        for q in st.quantities
    }
    structure = {"name": st.name, "quantities": quantities}
    if st.name.startswith("paper"):
        structure["relaxed_gain_factor"] = result.values.get("relaxed_gain_factor")
        structure["closed_eye_latency_s"] = result.values.get("latency_closed")
    if uncertainty is not None:
        for name, q in quantities.items():
            if name in uncertainty.intervals:
                q["map"] = uncertainty.map_values[name]
                q["interval"] = list(uncertainty.intervals[name])
                q["undetermined"] = name in uncertainty.undetermined
    out = {
        "schema_version": SCHEMA_VERSION,
        "model": st.model.name,
        "parameters": {c: {n: getattr(p, n) for n in FIT_PARAMS} for c, p in result.params.items()},
        "parameter_units": {n: PARAM_UNITS[n] for n in FIT_PARAMS},
        "paper_parameters": {c: {n: float(getattr(st.model.preset(c), n)) for n in FIT_PARAMS} for c in result.params},
        "structure": structure,
        "scores": {
            c: {
                "cora": _cora_dict(s["cora"]),
                "iso18571": dict(s["iso18571"]._asdict()),
                "paper_cora": st.model.published_cora.get(c),
            }
            for c, s in result.scores.items()
        },
        "objective": result.objective,
        "optimiser": {"starts": result.starts, "steps": result.steps, "best_start": result.best_start,
                      "stopped": result.stopped, "converged": result.stopped == "converged",
                      "simulations": result.simulations,
                      "best_surrogate_history": result.history},
        "run_time_s": result.run_time_s,
        "warnings": fit_warnings(result) + (list(uncertainty.warnings) if uncertainty is not None else [])
        + (list(uncertainty.posterior["warnings"]) if uncertainty is not None and uncertainty.posterior else []),
    }
    if uncertainty is not None:
        out["intervals"] = {k: list(v) for k, v in uncertainty.intervals.items()}
        out["uncertainty"] = uncertainty.to_dict()
    if truth is not None:
        out["truth"] = dict(truth)
    if data is not None:
        out["data"] = dict(data)
    if sensitivity is not None:
        out["sensitivity"] = sensitivity
    if identifiability is not None:
        out["identifiability"] = identifiability
    if channels is not None:
        out["channels"] = dict(channels)
    if protocol is not None or subject is not None:
        out.update(st.model.fit_record(st.model.default_subject if subject is None else subject,
                                       st.model.default_protocol if protocol is None else protocol))
    out["provenance"] = provenance(argv)
    return out


def write_json(path, payload: dict) -> None:
    def default(o):
        if isinstance(o, (np.floating, np.integer)):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        raise TypeError(type(o).__name__)

    with atomic_write(path) as fh:
        json.dump(json_safe(payload), fh, indent=2, default=default, allow_nan=False)
        fh.write("\n")


def _columns(rows: list[list[str]], align: str, sep: str = "  ") -> list[str]:
    """Lay out string cells in columns sized from their content ('l'/'r' per column)."""
    n = max(len(r) for r in rows)
    widths = [max(len(r[i]) for r in rows if i < len(r)) for i in range(n)]
    out = []
    for r in rows:
        cells = [c.ljust(w) if a == "l" else c.rjust(w) for c, w, a in zip(r, widths, align)]
        out.append(sep.join(cells).rstrip())
    return out


def _range(iv) -> str:
    return f"[{iv[0]:.4g}, {iv[1]:.4g}]"


def format_table(result: FitResult, *, sensitivity=None, identifiability=None, uncertainty=None,
                 truth: Mapping | None = None, generating: Mapping[str, float] | None = None,
                 columns: Sequence[str] | None = None) -> str:
    """The fit's text table: each quantity's fitted value, MAP and intervals (and, with
    ``generating`` = {quantity: value}, the value that made SYNTHETIC data, beside it); the
    per-condition parameters (``columns``: which fields, default every fit parameter); the scores;
    sensitivity and identifiability where given. ``truth``: the elbow's truth file (a block below)."""
    PARAM_UNITS = result.structure.model.param_units
    FIT_PARAMS = tuple(result.structure.model.fit_params if columns is None else columns)
    st = result.structure
    unc = uncertainty
    boot = unc.bootstrap["intervals"] if unc is not None and unc.bootstrap else None
    post = unc.posterior if unc is not None and unc.posterior else None
    pct = f"{unc.level:.0%}" if unc is not None else ""
    head = ["quantity", "fitted (CORA)"]
    if unc is not None:
        head += ["MAP", f"{pct} Laplace"] + ([f"{pct} subject bootstrap"] if boot else []) \
            + ([f"{pct} NUTS", "R-hat"] if post else [])
    if generating is not None:
        head.append("truth (SYNTHETIC)")
    published = result.structure.model.presets_published  # a "paper" column only where there is a paper
    rows = [head + (["paper", "unit"] if published else ["unit"])]
    edge = at_bound(result)
    for q in st.quantities:
        if columns is not None and q.param not in FIT_PARAMS and q.name not in st.free:
            continue  # a fixed quantity of a field outside ``columns``
        mark = "" if q.name in st.free else "  (fixed)"
        if q.name in edge:
            mark = f"  (at the {edge[q.name]} bound)"
        if unc is not None and q.name in unc.undetermined:
            mark += "  (not determined)"
        cells = [q.name, f"{result.values[q.name]:.4g}"]
        if unc is not None:
            free = q.name in unc.intervals
            cells += [f"{unc.map_values[q.name]:.4g}" if free else "-", _range(unc.intervals[q.name]) if free else "-"]
            if boot:
                cells.append(_range(boot[q.name]) if free else "-")
            if post:
                rh = post["rhat"].get(q.name) if free else None
                cells += [_range(post["intervals"][q.name]) if free else "-", "-" if rh is None else f"{rh:.3f}"]
        if generating is not None:
            cells.append(f"{generating[q.name]:.4g}" if q.name in generating else "-")
        rows.append(cells + ([f"{q.paper:.4g}" if getattr(q, "published", True) else "-"] if published else [])
                    + [f"{q.unit}{mark}"])
    lines = _columns(rows, "l" + "r" * (len(rows[0]) - 2) + "l")  # the name and the unit left, numbers right
    if unc is not None:
        for name, c in unc.combinations.items():
            lines.append(f"  {name} (a correlated pair, judged as one): {c['value']:.4g}, {pct} {_range(c['interval'])} "
                         f"{c['unit']}")
        for name, pr in unc.profiles.items():
            ends = ["open" if o else "" for o in pr["open"]]
            lines.append(f"  {name}: profile-likelihood {pct} interval {_range(pr['interval'])}"
                         + (" (reaches the end of the profiled range: " + ", ".join(
                             s for s, e in zip(("lower", "upper"), ends) if e) + ")" if any(pr["open"]) else ""))
        if post:
            ess = [v for v in post["ess"].values() if v is not None]
            lines.append(f"  NUTS: {post['chains']} chains x {post['draws']} draws after {post['warmup']} warm-up, "
                         f"{post['divergences']} divergent, minimum ESS "
                         + (f"{min(ess):.0f}, " if ess else "-, ")
                         + ("converged (R-hat <= 1.01)" if post["converged"] else "NOT converged")
                         + f", {post['run_time_s']:.0f} s")
        lines.append(f"  MAP and intervals: {unc.to_dict()['likelihood']}; prior uniform on the bounds; "
                     f"residual lag-1 autocorrelation {unc.max_lag1:.2f} "
                     "(near 0 for independent samples)")
    lines.append("")
    rows = [["condition", *FIT_PARAMS]]
    rows += [[c, *(f"{getattr(p, n):.4g}" for n in FIT_PARAMS)] for c, p in result.params.items()]
    rows.append(["(units)", *(PARAM_UNITS[n] for n in FIT_PARAMS)])
    lines += _columns(rows, "l" + "r" * len(FIT_PARAMS))
    if truth is not None and truth.get("kind") == "muscle":
        lines += _muscle_truth_lines(result, truth)
    elif truth is not None:
        conds = [c for c in result.params if c in truth["conditions"]]
        tau = [truth["conditions"][c].get("activation_tau") for c in conds]
        lines.append("")
        lines.append("generating values of the SYNTHETIC data (truth file, median over subjects and trials):")
        rows = [["condition", *FIT_PARAMS]]
        rows += [[c, *(f"{truth['conditions'][c][n]:.4g}" if n in truth["conditions"][c] else "-" for n in FIT_PARAMS)]
                 for c in conds]
        lines += _columns(rows, "l" + "r" * len(FIT_PARAMS))
        if any(t is not None for t in tau):
            lines.append("  the generator also lags each torque by muscle activation dynamics (median tau "
                         + ", ".join(f"{c} {t * 1e3:.0f} ms" for c, t in zip(conds, tau) if t is not None)
                         + "), which the fitted model lacks: the fitted values need not equal these")
    lines.append("")
    # the paper's CORA is its simulation against its own volunteers: context, not a comparable score
    has_paper = bool(result.structure.model.published_cora)
    rows = [["condition", "CORA", "corr.", "phase", "size", "prog.", "ISO18571"]
            + (["paper, vs its volunteers"] if has_paper else [])]
    order = result.structure.model.conditions
    for c in [c for c in order if c in result.scores] + [c for c in result.scores if c not in order]:
        s = result.scores[c]
        r, iso = s["cora"], s["iso18571"]
        paper = result.structure.model.published_cora.get(c)
        rows.append([c, *(f"{v:.3f}" for v in (r.total, r.corridor, r.phase, r.size, r.progression, iso.overall))]
                    + (["-" if paper is None else f"{paper:.3f}"] if has_paper else []))
    lines += _columns(rows, "lrrrrrr" + ("r" if has_paper else ""))
    if sensitivity is not None:
        lines.append("")
        lines.append("sensitivity at the optimum: elasticity of the peak drop | exact CORA change for a 10 % change")
        lines.append("  (Δp = p; * = parameter at 0, Δp = 1 % of its range)")
        names = [n for n in FIT_PARAMS if all(n in row for row in sensitivity.values())]
        rows = [["condition", *names]]
        for c, row in sensitivity.items():
            cells = []
            for n in names:
                e = row[n]
                cells.append(f"{e['peak_elasticity']:+5.2f} |{e['exact_cora_change_10pct']:+7.4f}{'*' if e['at_zero'] else ' '}")
            rows.append([c, *cells])
        lines += _columns(rows, "l" + "r" * len(names))
    if identifiability is not None:
        j = identifiability["joint"]
        lines.append("")
        lines.append(f"identifiability (joint fit): condition number {j['condition_number']:.3g}; most collinear pairs: "
                     + ", ".join(f"{p['a']}~{p['b']} {p['correlation']:+.3f}" for p in j["most_collinear"][:3]))
        if j["not_separable"]:
            lines.append("  the data cannot tell apart: " + ", ".join(f"{p['a']} and {p['b']}" for p in j["not_separable"]))
        for c, d in identifiability["per_condition"].items():
            top = d["most_collinear"][0] if d["most_collinear"] else None  # none with one parameter
            lines.append(f"  {c} alone ({len(d['parameters'])} parameters): condition number {d['condition_number']:.3g}"
                         + (f", {top['a']}~{top['b']} {top['correlation']:+.4f}" if top else ""))
    return "\n".join(lines)


def read_fit_json(path, option: str = "--fit", *, model: str | None = "elbow") -> dict:
    """A fit.json of ``model`` (None: of any registered model) of schema :data:`MIN_REPLAY_SCHEMA` or
    later (it records the protocol and subject a replay needs; before schema 5 every fit.json was the
    elbow's), checked; every problem is one line naming ``option`` and the file."""

    p = Path(path)
    try:
        fit = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{option} {path}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{option} {path}: cannot read ({exc})") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{option} {path}: not JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(fit, dict) or "schema_version" not in fit:
        raise InputError(f"{option} {path}: not a jaxelbow fit.json (no schema_version)")
    v = fit["schema_version"]
    if not isinstance(v, int) or v < MIN_REPLAY_SCHEMA:
        raise InputError(f"{option} {path}: schema_version {v!r} does not record the protocol and subject "
                         f"(needs >= {MIN_REPLAY_SCHEMA}); rerun `jaxelbow fit` with this version")
    have = fit.get("model", "elbow")
    if model is None:
        if have not in MODELS:
            raise InputError(f"{option} {path}: model {have!r} is not one of {', '.join(MODELS)}")
    elif have != model:
        raise InputError(f"{option} {path}: a fit of the {have!r} model; this reads {model} fits")
    for key in ("parameters", "protocol", "subject", "objective", "data", "structure", "scores"):
        if key not in fit:
            raise InputError(f"{option} {path}: missing key {key!r}")
    return fit


def replay_setup(fit: dict, path, option: str = "--fit"):
    """(subject, protocol) a fit.json of :func:`read_fit_json` simulated, rebuilt by its model's
    ``fit_setup`` (one line naming ``option`` and the file where a block is bad)."""

    try:
        return get_model(fit.get("model", "elbow")).fit_setup(fit)
    except InputError as exc:
        raise InputError(f"{option} {path}: {exc}") from None


def replay_params(fit: dict, condition: str, path, option: str = "--fit"):
    """The fitted parameters (the model's ``Params``) of ``condition`` in a fit.json (one line if the
    condition is absent or its block malformed)."""

    model = get_model(fit.get("model", "elbow"))
    if condition not in fit["parameters"]:
        raise InputError(f"--condition {condition!r} is not in {path} (has {', '.join(fit['parameters'])})")
    try:
        return model.Params(**{k: float(v) for k, v in fit["parameters"][condition].items()})
    except (TypeError, ValueError, AttributeError) as exc:
        raise InputError(f"{option} {path}: parameters of {condition} are malformed ({exc})") from None
