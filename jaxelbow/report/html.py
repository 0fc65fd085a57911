"""A self-contained HTML validation report of a fit (``jaxelbow report``), and optionally a sweep.

The report re-simulates every fitted condition from ``fit.json`` (its ``parameters``, ``protocol``
and ``subject``; schema 4 on), re-reads the data it names (``data.source`` read as ``data.reader``
says, or ``data=`` elsewhere; a changed file is flagged against ``data.sha256``), rates each
simulation with exact CORA and ISO/TS 18571 against the same reference the fit used (its
``objective``), and writes per condition the test corridors with the simulated response (a PNG
embedded as a data URI), a table of every sub-rating in the layout a CORA user knows (corridor,
phase, size, progression, cross-correlation; ISO corridor, phase, magnitude, slope), beside the
value ``fit.json`` recorded, then the fitted quantities with their intervals, the warnings and the
provenance. One HTML file, no scripts, no external resources: it opens in a browser with no
server. ``docs/cli.md`` ("report") shows its use.
"""

from __future__ import annotations

import base64
import html
import io
import math
from pathlib import Path

import numpy as np

from .. import precision
from .._io import atomic_write
from ..errors import InputError
from ..fit.report import file_sha256, read_fit_json, replay_params, replay_setup
from ..formats.readers import fit_references
from ..model import display_unit, get_model
from ..reference import iso_score, score

__all__ = ["build_report", "write_report"]

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:2em auto;max-width:1100px;
color:#222;line-height:1.4}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.6em 0}td,th{border:1px solid #bbb;padding:.25em .6em;text-align:right}
th{background:#eee}td.l,th.l{text-align:left}.warn{background:#fff3cd;border:1px solid #e0c36c;padding:.5em 1em}
.synth{background:#fde2e1;border:1px solid #d9534f;padding:.5em 1em;font-weight:bold}
img{max-width:100%;border:1px solid #ddd}.small{color:#666;font-size:.9em}
"""


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _num(v, digits: int = 3) -> str:
    if v is None:
        return "-"
    try:
        f = float(v)
    except (TypeError, ValueError):
        return _e(v)
    if not math.isfinite(f):
        return "-"
    return f"{f:.{digits}f}" if abs(f) >= 10 ** -digits or f == 0 else f"{f:.3g}"


def _png(fig) -> str:
    import matplotlib.pyplot as plt  # deferred: matplotlib, figures only

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _table(header, rows, left: int = 1) -> str:
    head = "".join(f'<th class="l">{_e(h)}</th>' if i < left else f"<th>{_e(h)}</th>" for i, h in enumerate(header))
    body = "".join("<tr>" + "".join(f'<td class="l">{c}</td>' if i < left else f"<td>{c}</td>"
                                    for i, c in enumerate(r)) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _condition_figure(cond, ref, t, y, traces, label, model):
    import matplotlib  # deferred: matplotlib, figures only

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # deferred: matplotlib, figures only

    n = len(ref.channels)
    fig, axes = plt.subplots(1, n, figsize=(7.5 if n == 1 else 4.6 * n, 3.8), constrained_layout=True, squeeze=False)
    several = sum(1 for ch, _, _ in traces if ch == ref.channels[0].name) > 1
    for ax, ch in zip(axes[0], ref.channels):
        scale, unit = display_unit(model.channel_units[ch.name])
        if several:  # individual trials behind the mean (one trace per channel is the mean itself)
            for name, tt, yy in traces:
                if name == ch.name:
                    ax.plot(np.asarray(tt) * 1e3, np.asarray(yy) * scale, color="0.75", lw=0.7, zorder=1)
            ax.plot([], [], color="0.75", lw=0.7, label="test trials")
        rt = ref.time * 1e3
        if ch.corridor is not None:
            ax.fill_between(rt, np.asarray(ch.corridor.outer_lower) * scale, np.asarray(ch.corridor.outer_upper) * scale,
                            color="C0", alpha=0.12, label="test mean ±2 SD", zorder=2)
            ax.fill_between(rt, np.asarray(ch.corridor.inner_lower) * scale, np.asarray(ch.corridor.inner_upper) * scale,
                            color="C0", alpha=0.25, label="test mean ±1 SD", zorder=2)
        ax.plot(rt, np.asarray(ch.mean) * scale, color="k", lw=1.6, marker=None if several else ".", ms=4,
                label="test mean" if several else "test", zorder=3)
        ax.plot(t * 1e3, y[ch.name] * scale, color="C3", lw=1.6, ls="--", label="fitted model", zorder=4)
        ax.set_xlabel("time after the onset [ms]")
        ax.set_ylabel(f"{ch.name} [{unit}]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
        if n > 1:
            ax.set_title(ch.name, fontsize=10)
    fig.suptitle(model.condition_labels.get(cond, cond) + (f"  ({label})" if label else ""), fontsize=10)
    return _png(fig)


def build_report(fit_path, *, data=None, sweep=None) -> tuple[str, dict]:
    """(HTML text, the recomputed scores ``{condition: {"cora": {...}, "iso18571": {...}}}``) of a
    fit.json of any registered model (its ``fit_setup`` rebuilds what was simulated)."""

    fit_path = Path(fit_path)
    fit = read_fit_json(fit_path, model=None)
    model = get_model(fit.get("model", "elbow"))
    subject, protocol = replay_setup(fit, fit_path)
    sweep_html = _sweep_section(sweep) if sweep is not None else ""  # a bad sweep file fails before any work
    conds = list(fit["parameters"])
    for c in conds:
        model.preset(c)  # an unknown condition: one line
    fd = fit_references(fit, fit_path, protocol, data=data)
    data_note = None
    if fit["data"].get("sha256") and file_sha256(fd.source) != fit["data"]["sha256"]:
        data_note = (f"the data at {fd.source} differ from those the fit read (sha256 {fit['data']['sha256'][:12]}...): "
                     "the scores below rate the fitted model against these data, not the fit's")
    refs = fd.references
    synthetic = bool(fit["data"].get("synthetic"))
    label = ("SYNTHETIC virtual volunteers" if model.name == "elbow" else "SYNTHETIC data") if synthetic else None
    scores: dict = {}
    sections = []
    t = np.asarray(model.output_times(protocol), float)
    params = {c: replay_params(fit, c, fit_path) for c in conds}
    for c in conds:
        model.validate(params[c], protocol)
    with precision.analysis():
        for c in conds:
            y = {k: np.asarray(v, dtype=float) for k, v in model.simulate_channels(params[c], subject, protocol).items()}
            used = {ch.name: y[ch.name] for ch in refs[c].channels}
            if not all(np.all(np.isfinite(v)) for v in used.values()):
                raise InputError(f"--fit {fit_path}: the simulation of {c} went non-finite")
            cr = score(refs[c], {k: v[None] for k, v in used.items()}, "exact")
            cora = {f: float(np.asarray(getattr(cr, f)).ravel()[0]) for f in cr._fields}
            iso = dict(iso_score(refs[c], used)._asdict())
            scores[c] = {"cora": cora, "iso18571": {k: float(v) for k, v in iso.items()}}
            sections.append(_condition_section(c, refs[c], t, used, fd.traces.get(c, []), label, cora, iso,
                                               fit["scores"].get(c, {}), model))
    parts = ["<h1>jaxelbow validation report</h1>"]
    if synthetic:
        parts.append('<p class="synth">Scored on SYNTHETIC data (made by a model, not people): '
                     "these scores are evidence about the fitting method, not about real volunteers, and are not "
                     "comparable with scores against measured data.</p>")
    parts.append(_summary(fit, fit_path, fd, scores, conds, model))
    if data_note:
        parts.append(f'<p class="warn">{_e(data_note)}</p>')
    warnings = list(fit.get("warnings") or [])
    if warnings:
        parts.append("<h2>Warnings recorded by the fit</h2><ul>" + "".join(f"<li>{_e(w)}</li>" for w in warnings)
                     + "</ul>")
    parts += sections
    parts.append(_parameters_section(fit))
    if sweep_html:
        parts.append(sweep_html)
    parts.append(_provenance_section(fit, fit_path))
    doc = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>jaxelbow validation report"
           f"</title><style>{_CSS}</style></head><body>\n" + "\n".join(parts) + "\n</body></html>\n")
    return doc, scores


def _summary(fit, fit_path, fd, scores, conds, model) -> str:
    st = fit["structure"]
    rows = [[_e(c), _num(scores[c]["cora"]["total"]), _num(scores[c]["iso18571"]["overall"]),
             _num((fit["scores"].get(c, {}).get("cora") or {}).get("total"))] for c in conds]
    opt = fit.get("optimiser", {})
    who = ", ".join(f"{k} = {_num(v) if isinstance(v, (int, float)) else _e(v)}" for k, v in fit["subject"].items())
    return (f"<p>Fit <code>{_e(fit_path)}</code> of the <b>{_e(model.name)}</b> model: structure "
            f"<b>{_e(st.get('name'))}</b>, objective <b>{_e(fit['objective'])}</b>, optimiser stopped: "
            f"<b>{_e(opt.get('stopped', '-'))}</b>. Data <code>{_e(fd.source)}</code>: {_e(fd.description)}. "
            f"Subject simulated: {who}.</p>"
            + _table(["condition", "CORA (recomputed)", "ISO/TS 18571 (recomputed)", "CORA in fit.json"], rows))


def _condition_section(c, ref, t, y, traces, label, cora, iso, recorded, model) -> str:
    img = _condition_figure(c, ref, t, y, traces, label, model)
    rec_c = recorded.get("cora") or {}
    rec_i = recorded.get("iso18571") or {}
    cora_rows = [[_e(f.replace("_", " ")), _num(cora[f]), _num(rec_c.get(f))] for f in
                 ("total", "corridor", "phase", "size", "progression", "cross_correlation")]
    iso_rows = [[_e(f), _num(iso[f]), _num(rec_i.get(f))] for f in ("overall", "corridor", "phase", "magnitude", "slope")]
    opts = ref.cora_options
    peaks = []
    for ch in ref.channels:
        scale, unit = display_unit(model.channel_units[ch.name])
        i = int(np.argmax(np.abs(y[ch.name])))
        peaks.append(f"{_e(ch.name)} {y[ch.name][i] * scale:.1f} {unit} at {t[i] * 1e3:.0f} ms")
    weights = ", ".join(f"{_e(ch.name)} {_num(ch.weight, 2)}" for ch in ref.channels) if len(ref.channels) > 1 else ""
    return (f'<h2 id="{_e(c)}">{_e(model.condition_labels.get(c, c))} <span class="small">({_e(c)})</span></h2>'
            f'<img alt="{_e(c)}: test data and fitted model" src="{img}">'
            f"<p>Simulated peak (largest magnitude): {'; '.join(peaks)}; rated over "
            f"{ref.time[0] * 1e3:.0f}–{ref.time[-1] * 1e3:.0f} ms against the test {_e(ref.mode)}"
            f"{' (' + str(ref.n_subjects) + ' subjects)' if ref.n_subjects else ''}"
            + (f"; channel weights {weights}" if weights else "")
            + f"; CORA weights: corridor "
            f"{_num(opts.G_1, 2)} and cross-correlation {_num(opts.G_2, 2)} (progression {_num(opts.G_V, 2)}, size "
            f"{_num(opts.G_G, 2)}, phase {_num(opts.G_P, 2)}); corridor half-widths a_0 = {_num(opts.a_0, 2)}, "
            f"b_0 = {_num(opts.b_0, 2)}.</p>"
            + '<div style="display:flex;gap:2em;flex-wrap:wrap">'
            + "<div><b>CORA</b>" + _table(["rating", "recomputed", "fit.json"], cora_rows) + "</div>"
            + "<div><b>ISO/TS 18571</b>" + _table(["rating", "recomputed", "fit.json"], iso_rows) + "</div></div>")


def _parameters_section(fit) -> str:
    q = fit["structure"].get("quantities", {})
    rows = []
    for name, d in q.items():
        iv = d.get("interval")
        rows.append([_e(name), _num(d.get("value"), 4), _num(d.get("map"), 4),
                     "-" if not iv else f"{_num(iv[0], 4)} – {_num(iv[1], 4)}",
                     "not determined" if d.get("undetermined") else "", _e(d.get("unit", "")),
                     _num(d.get("paper"), 4), _e(d.get("at_bound") or "")])
    level = (fit.get("uncertainty") or {}).get("level")
    head = ["quantity", "fitted (CORA)", "MAP", f"{round(level * 100) if level else 95} % interval", "", "unit",
            "paper", "at bound"]
    combos = (fit.get("uncertainty") or {}).get("combinations") or {}
    extra = ""
    if combos:
        extra = "<p>Correlated pairs, judged as their sum:</p>" + _table(
            ["combination", "value", "interval", "unit"],
            [[_e(k), _num(v.get("value"), 4), f"{_num(v['interval'][0], 4)} – {_num(v['interval'][1], 4)}",
              _e(v.get("unit", ""))] for k, v in combos.items()])
    return "<h2>Fitted quantities</h2>" + _table(head, rows) + extra


def _provenance_section(fit, fit_path) -> str:
    prov = fit.get("provenance") or {}
    rows = [[_e(k), _e(v)] for k, v in prov.items()]
    rows.append(["data sha256", _e(fit["data"].get("sha256", "-"))])
    rows.append(["protocol", _e(", ".join(f"{k}={v}" for k, v in fit["protocol"].items()))])
    return "<h2>Provenance</h2>" + _table(["", ""], rows, left=2)


def _sweep_section(path) -> str:
    import pandas as pd  # deferred: pandas, slow to import

    p = Path(path)
    if not p.is_file():
        raise InputError(f"--sweep {path}: file not found")
    try:
        df = pd.read_parquet(p)
    except Exception as exc:  # pyarrow raises several types for a file that is not Parquet
        raise InputError(f"--sweep {path}: not a Parquet sweep table ({type(exc).__name__})") from None
    if len(df) == 0:
        raise InputError(f"--sweep {path}: no rows")
    ok = df[df["status"] == "ok"] if "status" in df else df
    parts = [f"<h2>Sweep <code>{_e(p.name)}</code></h2><p>{len(df)} parameter sets, {len(ok)} finite"
             + (f", conditions {_e(', '.join(sorted(map(str, df['condition'].unique()))))}" if "condition" in df else "")
             + ".</p>"]
    import matplotlib  # deferred: matplotlib, figures only

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # deferred: matplotlib, figures only

    cols = [c for c in ("peak_mm", "peak_time_ms", "final_mm", "cora_total") if c in ok]
    if cols:
        fig, axes = plt.subplots(1, len(cols), figsize=(3.2 * len(cols), 2.8), constrained_layout=True, squeeze=False)
        for ax, c in zip(axes[0], cols):
            ax.hist(np.asarray(ok[c], dtype=float), bins=40, color="C0")
            ax.set_xlabel(c)
        axes[0][0].set_ylabel("parameter sets")
        parts.append(f'<img alt="sweep distributions" src="{_png(fig)}">')
    if "cora_total" in ok:
        best = ok.sort_values("cora_total", ascending=False).head(10)
        show = [c for c in best.columns if c not in ("design_id", "chunk")]
        parts.append("<p>The ten best sets by exact CORA:</p>" + _table(
            ["set"] + show, [[_e(i)] + [_num(v, 4) if isinstance(v, (int, float, np.floating)) else _e(v)
                                        for v in r] for i, r in zip(best.index, best[show].itertuples(index=False))]))
    return "".join(parts)


def write_report(out, fit_path, *, data=None, sweep=None) -> dict:
    """Build the report and write it atomically to ``out``; returns the recomputed scores."""

    doc, scores = build_report(fit_path, data=data, sweep=sweep)
    with atomic_write(out, encoding="utf-8") as fh:
        fh.write(doc)
    return scores
