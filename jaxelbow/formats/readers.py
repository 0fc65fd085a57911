"""One entry for the elbow's test responses, whatever their file format: a responses CSV (or a folder
holding one, :mod:`jaxelbow.formats.dataset`) or a folder of ISO-MME tests (:mod:`jaxelbow.formats.isomme`).

The command line (``--data``, ``--reference``, ``--test``) and the HTML report (which reads the data
of a ``fit.json`` as the fit read them) both call :func:`load_responses`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..models.body.data import read_body_traces, read_body_webplotdigitizer
from . import dataset, isomme

__all__ = ["ISOMME_OPTIONS", "load_responses", "refuse_isomme_options", "fit_references", "FitData", "load_traces"]

#: the reading options that apply only to ISO-MME tests, and their command-line names
ISOMME_OPTIONS = {"mapping": "--mapping", "channel": "--channel", "cfc": "--cfc", "t0": "--t0", "point": "--point"}


def refuse_isomme_options(path, what: str = "--data", *, mapping=None, channel=None, cfc=None, t0=None,
                          point: str = "grip") -> None:
    """One line if an ISO-MME reading option was given for data that are not ISO-MME tests."""
    given = [ISOMME_OPTIONS[k] for k, v in (("mapping", mapping), ("channel", channel), ("cfc", cfc), ("t0", t0),
                                             ("point", None if point == "grip" else point)) if v is not None]
    if given:
        raise InputError(f"{given[0]} applies to a folder of ISO-MME tests; {what} {path} is not one")


def load_responses(path, what: str = "--data", *, mapping=None, channel=None, cfc=None, t0=None,
                   point: str = "grip"):
    """``(source path, ResponseSet)`` from a responses CSV, a folder holding one, or a folder of ISO-MME
    tests (then ``mapping``, ``channel``, ``point`` (grip or wrist), ``t0`` and ``cfc`` apply); ISO-MME
    options given for a CSV are refused in one line naming ``what``."""
    from ..models.elbow.anthropometry import AVERAGE_SUBJECT, arm_segments  # deferred: JAX (the CLI reads its paths first)
    p = Path(path)
    if p.is_file() and p.suffix.lower() == ".mme":
        p = p.parent  # one test: its folder
    if p.is_dir() and isomme.is_isomme(p):
        if point not in ("grip", "wrist"):
            raise InputError(f"--point {point!r}; valid: grip, wrist")

        seg = arm_segments(AVERAGE_SUBJECT)  # r_h / L_f is the same for every stature (de Leva ratios)
        scale = float(seg.grip / seg.forearm_length) if point == "wrist" else 1.0
        responses = isomme.responses_from_isomme(p, mapping=mapping, channel=channel, t0=t0 or 0.0, cfc=cfc,
                                                 scale=scale)
        return p, responses
    refuse_isomme_options(path, what, mapping=mapping, channel=channel, cfc=cfc, t0=t0, point=point)
    src = dataset.find_responses(path, what)
    return src, dataset.read_responses(src)


def load_traces(path, channels, what: str = "--data", *, wpd_mapping=None, mapping=None, codes=None, t0=None,
                cfc=None) -> tuple:
    """``(traces, reader)``: whole-body test traces (:class:`jaxelbow.testdata.TestTraces`) from the
    tidy traces CSV, a WebPlotDigitizer export (``wpd_mapping``) or a folder of ISO-MME tests (then
    ``mapping``, ``codes`` ({channel: code}), ``t0`` and ``cfc`` apply; several tests of a condition
    give its mean ± SD corridor), and ``reader``: how they were read (fit.json's ``data.reader``, so a
    replay reads them the same way). ISO-MME options for other data: one line naming ``what``."""

    p = Path(path)
    if p.is_file() and p.suffix.lower() == ".mme":
        p = p.parent
    iso = {"--mapping": mapping, "--channel": codes or None, "--t0": t0, "--cfc": cfc}
    if p.is_dir() and isomme.is_isomme(p):
        if wpd_mapping is not None:
            raise InputError(f"--wpd-mapping applies to a WebPlotDigitizer export; {what} {path} is a folder of "
                             "ISO-MME tests")
        traces = isomme.traces_from_isomme(p, channels, mapping=mapping, codes=codes, t0=t0 or 0.0, cfc=cfc)
        reader = {"format": "isomme-traces", "mapping": None if mapping is None else str(Path(mapping).resolve()),
                  "codes": dict(codes or {}), "t0": t0, "cfc": cfc}
        return traces, reader
    given = [k for k, v in iso.items() if v is not None]
    if given:
        raise InputError(f"{given[0]} applies to a folder of ISO-MME tests; {what} {path} is not one")
    if wpd_mapping is not None:
        return (read_body_webplotdigitizer(p, wpd_mapping),
                {"format": "wpd", "mapping": str(Path(wpd_mapping).resolve())})
    return read_body_traces(p), {"format": "body-traces-csv"}


@dataclass
class FitData:
    """The test data of a ``fit.json`` read again: the references the fit scored against, and the
    test traces to draw, ``{condition: [(channel, time [s], value [SI]), ...]}``."""

    source: Path
    references: dict
    traces: dict
    description: str  #: e.g. "6 trials of subjects 1, 2, 3" or "3 traces (one per condition and channel)"


def fit_references(fit: dict, fit_path, protocol, *, data=None) -> FitData:
    """The data a fit.json names (``data.source``, relative paths read from beside fit.json; or
    ``data``) read as the fit read them (``data.reader``): the elbow's responses (CSV or ISO-MME,
    references with the fit's objective) or test traces of named channels (the tidy traces CSV or a
    WebPlotDigitizer export, references with the fit's channel weights). One line where they cannot
    be read or lack a condition or channel the fit used."""
    from ..reference import references_from_responses, references_from_traces  # deferred: jaxelbow.reference imports JAX; the CLI reads its paths first

    d = fit["data"]
    reader = d.get("reader") or {"format": "csv"}
    fmt = reader.get("format", "csv")
    src = data if data is not None else d.get("source")
    if not src:
        raise InputError(f"--fit {fit_path}: data.source is empty; give --data")
    p = Path(src)
    if not p.is_absolute() and not p.exists() and (Path(fit_path).parent / p).exists():
        p = Path(fit_path).parent / p  # a relative source, read from beside fit.json
    if not p.exists():
        raise InputError(f"{'--data' if data is not None else 'data.source'} {src}: not found"
                         + ("" if data is not None else "; point --data at the test data"))
    conds = list(fit["parameters"])
    if fmt in ("csv", "isomme"):
        options = {} if fmt == "csv" else {
            "mapping": reader.get("mapping"), "channel": reader.get("channel"), "point": reader.get("point", "grip"),
            "t0": reader.get("t0"), "cfc": reader.get("cfc")}
        source, responses = load_responses(p, "--data", **options)
        refs = references_from_responses(responses, protocol, conditions=conds, mode=fit["objective"])
        traces = {c: [(refs[c].channels[0].name, np.asarray(t), np.asarray(y))
                      for (s_, c_, tr), (t, y) in responses.items() if c_ == c] for c in conds}
        return FitData(Path(source), refs, traces, f"{len(responses)} trials of subjects "
                       f"{', '.join(map(str, responses.subjects()))}")
    if fmt in ("body-traces-csv", "wpd", "isomme-traces"):
        weights = fit.get("channels") or {}
        if fmt == "wpd" and not (reader.get("mapping") and Path(reader["mapping"]).is_file()):
            raise InputError(f"--fit {fit_path}: the WebPlotDigitizer mapping {reader.get('mapping')!r} is not found")
        tr, _ = load_traces(p, list(weights), "--data", wpd_mapping=reader.get("mapping") if fmt == "wpd" else None,
                            **({} if fmt != "isomme-traces" else {
                                "mapping": reader.get("mapping"), "codes": reader.get("codes") or None,
                                "t0": reader.get("t0"), "cfc": reader.get("cfc")}))
        refs = references_from_traces(tr, conditions=conds, channels=list(weights), protocol=protocol, weights=weights,
                                      source=str(p))
        traces = {c: [(ch, *tr[c][ch]) for ch in weights] for c in conds}
        n = sum(len(v) for v in traces.values())
        kind = "mean ± SD corridors" if getattr(tr, "sd", None) else "one per condition and channel"
        return FitData(p, refs, traces, f"{n} traces ({kind})")
    raise InputError(f"--fit {fit_path}: data.reader format {fmt!r} is not one jaxelbow reads")
