"""Test responses and corridors as files: the tidy long CSV, WebPlotDigitizer exports, corridor CSV.

Stage "data" at the edge of the pipeline: files in, :class:`ResponseSet` / corridors out, and back.

**Responses** (``data/README.md``): one long CSV, one row per sample::

    subject,condition,trial,time_s,hand_y_mm

``subject`` and ``trial`` are integers, ``condition`` one of :data:`jaxelbow.models.elbow.presets.CONDITIONS`,
``time_s`` the time after the cut [s] (t = 0 is the cut), ``hand_y_mm`` the vertical hand
displacement [mm], downward negative. Any number of subjects, trials and samples; each trial has
its own time base (strictly increasing, no duplicates; rows of a trial need not be contiguous, but
their order in the file is their time order). Lines starting with ``#`` are comments. Inside the
code displacements are in metres (SI); millimetres appear only in the file.

**Corridors**: ``condition,time_s,mean_mm,sd_mm,inner_lower_mm,inner_upper_mm,outer_lower_mm,
outer_upper_mm,n_traces``; one block of rows per condition on its own grid.

**Corridor statistic** (:func:`condition_corridors`, the paper's Fig. 3): per condition, each
subject's trials are first interpolated onto the grid and averaged (so every subject counts once,
whatever its number of trials), then the mean and sample SD (n − 1) over the subjects give
mean ± 1 SD (inner) and mean ± 2 SD (outer) via :func:`jaxelbow.metrics.corridors_from_tests`.
The paper's corridor is "the mean of the five subjects ± 1/± 2 SD", which this reproduces.
The grid is ``t_start + k·grid_dt``; by default it covers the record window 0–1000 ms of the
paper's figures (``RECORD_WINDOW``, ``docs/model.md`` §1) cut to the part inside every trial's own time
range (multiples of ``grid_dt``), so nothing is ever extrapolated; an explicit ``t_start``/``t_end``
outside a trial's range is an error.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import atomic_write, check_trace as _check_trace, read_lines as _open
from ..errors import InputError, check_positive
from ..models.elbow.params import PARAM_UNITS
from ..models.elbow.presets import (
    CONDITIONS,
    PAPER_CORA,
    PAPER_INTRA_SUBJECT_CORA_MEAN,
    PAPER_TABLE3_PRINTED,
    PRESETS,
    RELAXED_GAIN_FACTOR,
)
from .wpd import read_wpd_datasets

__all__ = [
    "RESPONSE_COLUMNS",
    "CORRIDOR_COLUMNS",
    "TrialKey",
    "ResponseSet",
    "read_responses",
    "write_responses",
    "read_webplotdigitizer",
    "condition_corridors",
    "resample_trials",
    "write_corridors",
    "read_corridors",
    "TIME_UNITS",
    "LENGTH_UNITS",
    "RECORD_WINDOW",
    "PAPER_TABLE2_BY_SUBJECT",
    "PAPER_TABLE2_SD",
    "paper_table2_rows",
    "paper_table3_rows",
    "write_paper_tables",
]

RESPONSE_COLUMNS: tuple[str, ...] = ("subject", "condition", "trial", "time_s", "hand_y_mm")
CORRIDOR_COLUMNS: tuple[str, ...] = (
    "condition", "time_s", "mean_mm", "sd_mm", "inner_lower_mm", "inner_upper_mm", "outer_lower_mm",
    "outer_upper_mm", "n_traces",
)
#: Unit name -> factor to SI, for the WebPlotDigitizer reader.
TIME_UNITS: Mapping[str, float] = {"s": 1.0, "ms": 1e-3}
LENGTH_UNITS: Mapping[str, float] = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}

TrialKey = tuple[int, str, int]  # (subject, condition, trial)


def trial_key(key, where: str, conditions=CONDITIONS) -> TrialKey:
    """``key`` as a checked (subject, condition, trial) triple (condition one of ``conditions``, the
    elbow's by default); ``where`` prefixes the error."""
    try:
        subject, condition, trial = key
        subject, trial = int(subject), int(trial)
    except (TypeError, ValueError):
        raise InputError(f"{where} {key!r} must be (subject, condition, trial)") from None
    if condition not in conditions:
        raise InputError(f"{where} {key!r}: unknown condition {condition!r}; valid: {', '.join(conditions)}")
    return subject, str(condition), trial


@dataclass(frozen=True)
class ResponseSet(Mapping):
    """Test responses: a read-only mapping (subject, condition, trial) -> (time [s], hand_y [m]).

    Each trial keeps its own time base. Build it with :meth:`from_traces` (validates) or a reader.
    """

    _data: Mapping = field(default_factory=dict)
    source: str = "<memory>"

    @classmethod
    def from_traces(cls, traces: Mapping, source: str = "<memory>") -> "ResponseSet":
        """``{(subject, condition, trial): (time_s, hand_y_m)}`` -> a validated ResponseSet."""
        data = {}
        for key, tr in traces.items():
            subject, condition, trial = trial_key(key, f"{source}: key")
            try:
                t, y = (np.asarray(a, dtype=float).ravel().copy() for a in tr)
            except (TypeError, ValueError):
                raise InputError(f"{source}: trace {key!r} must be a (time, values) pair of numbers") from None
            if t.size != y.size:
                raise InputError(f"{source}: trace {key!r} has {t.size} times but {y.size} values")
            _check_trace(f"{source}: trace {key!r}", t, y)
            t.setflags(write=False)
            y.setflags(write=False)
            data[(subject, condition, trial)] = (t, y)
        if not data:
            raise InputError(f"{source}: no traces")
        return cls(dict(sorted(data.items(), key=lambda kv: (kv[0][0], CONDITIONS.index(kv[0][1]), kv[0][2]))), source)

    # Mapping protocol
    def __getitem__(self, key):
        return self._data[key]

    def __iter__(self):
        return iter(self._data)

    def __len__(self):
        return len(self._data)

    def subjects(self) -> list[int]:
        return sorted({s for s, _, _ in self._data})

    def conditions(self) -> list[str]:
        """Conditions present, in the paper's order."""
        present = {c for _, c, _ in self._data}
        return [c for c in CONDITIONS if c in present]

    def trials(self, subject: int, condition: str) -> list[int]:
        return sorted(tr for s, c, tr in self._data if s == subject and c == condition)

    def traces(self, condition: str) -> list[tuple[np.ndarray, np.ndarray]]:
        """All (time [s], hand_y [m]) of ``condition``, ordered by subject then trial."""
        return [v for (s, c, tr), v in self._data.items() if c == condition]

    def subset(self, *, subjects: Iterable[int] | None = None, conditions: Iterable[str] | None = None,
               trials: Iterable[int] | None = None) -> "ResponseSet":
        subs = None if subjects is None else set(subjects)
        conds = None if conditions is None else set(conditions)
        trs = None if trials is None else set(trials)
        kept = {k: v for k, v in self._data.items()
                if (subs is None or k[0] in subs) and (conds is None or k[1] in conds) and (trs is None or k[2] in trs)}
        return ResponseSet.from_traces(kept, self.source)

    def trial_pairs(self, first: int = 1, second: int = 2) -> dict:
        """``{(subject, condition): [trial first, trial second]}`` for every pair present."""
        out = {}
        for s in self.subjects():
            for c in self.conditions():
                if (s, c, first) in self._data and (s, c, second) in self._data:
                    out[(s, c)] = [self._data[(s, c, first)], self._data[(s, c, second)]]
        return out


def find_responses(path, what: str = "--data") -> Path:
    """The responses CSV named by ``path``: the file itself, or the one ``responses*.csv`` in a folder."""
    p = Path(path)
    if p.is_file():
        return p
    if not p.is_dir():
        raise InputError(f"{what} {path}: no such file or folder")
    found = sorted(p.glob("responses*.csv"))
    if len(found) != 1:
        raise InputError(f"{what} {path}: expected exactly one responses*.csv in the folder, found "
                         f"{[f.name for f in found] or 'none'}")
    return found[0]


def is_synthetic(path) -> bool:
    """Synthetic data carry SYNTHETIC in their file names (``jaxelbow synth`` writes them so)."""
    p = Path(path)
    if p.is_dir():
        return any("SYNTHETIC" in f.name.upper() for f in p.glob("*.csv"))
    return "SYNTHETIC" in p.name.upper()


def _table(path, lines: list[str], required, *, skip_blank: bool = False):
    """CSV rows after the header (comments ``#`` skipped) as (line number, fields), and the column
    index of each required column; errors name the file and line."""
    rows = [(i + 1, r) for i, r in enumerate(csv.reader(lines)) if r and not r[0].lstrip().startswith("#")
            and (not skip_blank or any(c.strip() for c in r))]
    if not rows:
        raise InputError(f"{path}: no header row")
    header_line, header = rows[0]
    header = [h.strip() for h in header]
    missing = [c for c in required if c not in header]
    if missing:
        raise InputError(f"{path}:{header_line}: missing column(s) {', '.join(missing)} (header {header})")
    for lineno, row in rows[1:]:
        if len(row) < len(header):
            raise InputError(f"{path}:{lineno}: {len(row)} fields, the header has {len(header)}")
    return rows[1:], {c: header.index(c) for c in required}

def read_responses(path) -> ResponseSet:
    """Read the tidy long CSV (module docstring); every error names the file and line."""
    path, lines = _open(path)
    rows, idx = _table(path, lines, RESPONSE_COLUMNS, skip_blank=True)
    acc: dict = {}
    for lineno, row in rows:
        cell = {c: row[i].strip() for c, i in idx.items()}
        if cell["condition"] not in CONDITIONS:
            raise InputError(f"{path}:{lineno}: unknown condition {cell['condition']!r}; valid: {', '.join(CONDITIONS)}")
        values = {}
        for col, conv in (("subject", int), ("trial", int), ("time_s", float), ("hand_y_mm", float)):
            try:
                values[col] = conv(cell[col])
            except ValueError:
                kind = "an integer" if conv is int else "a number"
                raise InputError(f"{path}:{lineno}: column {col} is not {kind}: {cell[col]!r}") from None
            if conv is float and not math.isfinite(values[col]):
                raise InputError(f"{path}:{lineno}: column {col} is not finite: {cell[col]!r}")
        key = (values["subject"], cell["condition"], values["trial"])
        t, y, ln = acc.setdefault(key, ([], [], []))
        t.append(values["time_s"])
        y.append(values["hand_y_mm"] * 1e-3)
        ln.append(lineno)
    if not acc:
        raise InputError(f"{path}: no data rows")
    traces = {}
    for key, (t, y, ln) in acc.items():
        t, y = np.asarray(t), np.asarray(y)
        where = f"{path}"
        if t.size < 2:
            raise InputError(f"{path}:{ln[0]}: trial {key} has only {t.size} sample (need at least 2)")
        _check_trace(where, t, y, ln)
        traces[key] = (t, y)
    return ResponseSet.from_traces(traces, str(path))


def write_responses(path, responses: Mapping, *, comments: Iterable[str] = ()) -> None:
    """Write ``responses`` ({(subject, condition, trial): (time_s, hand_y_m)}) as the tidy long CSV,
    atomically. ``comments`` become ``# ...`` lines above the header."""
    rs = responses if isinstance(responses, ResponseSet) else ResponseSet.from_traces(responses)
    with atomic_write(path, newline="") as fh:
        for line in comments:
            for part in str(line).splitlines() or [""]:
                fh.write(f"# {part}\n".replace("#  ", "# ") if part else "#\n")
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(RESPONSE_COLUMNS)
        for (s, c, tr), (t, y) in rs.items():
            for ti, yi in zip(t, y):
                w.writerow((s, c, tr, f"{ti:.6f}", f"{yi * 1e3:.3f}"))


def read_webplotdigitizer(path, mapping: Mapping, *, x_unit: str = "ms", y_unit: str = "mm",
                          sort: bool = True, ignore_unmapped: bool = False) -> ResponseSet:
    """Read a WebPlotDigitizer "export all datasets" CSV.

    Layout: row 1 holds the dataset names, each spanning two columns (name, empty); row 2 holds
    ``X,Y`` under each; then the points, shorter datasets padded with empty cells. ``mapping``
    maps dataset name -> (subject, condition, trial). ``x_unit`` (s, ms) and ``y_unit`` (m, cm, mm)
    say what the figure's axes were in; y must be the hand displacement with downward negative.
    ``sort``: order each dataset's points by X (manual clicking order is arbitrary); with
    ``sort=False`` the file order must already be increasing. A dataset in the file but not in
    ``mapping`` is an error unless ``ignore_unmapped``; a mapped name missing from the file always is.
    """
    if x_unit not in TIME_UNITS:
        raise InputError(f"x_unit={x_unit!r}; valid: {', '.join(TIME_UNITS)}")
    if y_unit not in LENGTH_UNITS:
        raise InputError(f"y_unit={y_unit!r}; valid: {', '.join(LENGTH_UNITS)}")
    sx, sy = TIME_UNITS[x_unit], LENGTH_UNITS[y_unit]
    data = read_wpd_datasets(path, list(mapping), sort=sort, ignore_unmapped=ignore_unmapped)
    traces = {}
    for name, key in mapping.items():
        t, y, ln = data[name]
        t, y = t * sx, y * sy
        _check_trace(str(path), t, y, list(ln), f" (dataset {name!r})")
        k = trial_key(key, f"mapping[{name!r}]")
        if k in traces:
            raise InputError(f"mapping: two datasets map to {k}")
        traces[k] = (t, y)
    return ResponseSet.from_traces(traces, str(path))


# --------------------------------------------------------------------------- grids and corridors


#: Default corridor window [s]: the record of the paper's figures (docs/model.md §1), cut to the data.
RECORD_WINDOW = (0.0, 1.0)


def _default_grid(traces, grid_dt: float, t_start: float | None, t_end: float | None, where: str,
                  window: tuple[float, float] = RECORD_WINDOW) -> np.ndarray:
    """Multiples of grid_dt inside every trace's range and ``window``; explicit ends must lie in the range."""
    lo = max(float(t[0]) for t, _ in traces)
    hi = min(float(t[-1]) for t, _ in traces)
    tol = 1e-9 * max(1.0, abs(hi))
    for name, v in (("t_start", t_start), ("t_end", t_end)):
        if v is not None and not (lo - tol <= v <= hi + tol):
            raise InputError(f"{where}: {name}={v!r} s is outside the common time range [{lo!r}, {hi!r}] s "
                             "of the traces (refusing to extrapolate)")
    a = max(lo, window[0]) if t_start is None else float(t_start)
    b = min(hi, window[1]) if t_end is None else float(t_end)
    if t_start is None:
        a = math.ceil(a / grid_dt - 1e-9) * grid_dt
    if not b > a:
        raise InputError(f"{where}: empty grid window [{a!r}, {b!r}] s (common time range [{lo!r}, {hi!r}] s)")
    n = int(math.floor((b - a) / grid_dt + 1e-9)) + 1
    if n < 2:
        raise InputError(f"{where}: fewer than 2 grid points in [{a!r}, {b!r}] s at step {grid_dt!r} s")
    return np.round(a + grid_dt * np.arange(n), 12)


def resample_trials(responses: ResponseSet, condition: str, grid: np.ndarray) -> dict[tuple[int, int], np.ndarray]:
    """{(subject, trial): hand_y [m] on ``grid``} by linear interpolation (refuses to extrapolate)."""
    from ..metrics.corridors import resample_trace  # deferred: jaxelbow.metrics imports JAX; the CLI checks its paths first

    return {(s, tr): resample_trace(f"{responses.source}: trial {(s, c, tr)}", v, grid)
            for (s, c, tr), v in responses.items() if c == condition}


def condition_corridors(responses: ResponseSet, grid_dt: float = 0.001, *, t_start: float | None = None,
                        t_end: float | None = None, window: tuple[float, float] = RECORD_WINDOW,
                        average_trials: bool = True, inner_factor: float = 1.0, outer_factor: float = 2.0) -> dict:
    """Per condition the paper's Fig. 3 corridors: ``{condition: (Corridor [m], n_traces)}``.

    ``average_trials=True`` (default): each subject's trials are averaged on the grid first, and
    the statistic runs over subjects (n_traces = number of subjects); ``False`` pools all trials.
    The grid and the statistic: module docstring. Needs at least 2 traces per condition.
    """
    from ..metrics import corridors_from_tests  # deferred: jaxelbow.metrics imports JAX; the CLI checks its paths first

    grid_dt = check_positive("grid_dt", grid_dt)
    out = {}
    for cond in responses.conditions():
        traces = responses.traces(cond)
        grid = _default_grid(traces, grid_dt, t_start, t_end, f"{responses.source}: {cond}", window)
        ys = resample_trials(responses, cond, grid)
        if average_trials:
            subs = sorted({s for s, _ in ys})
            curves = [np.mean([y for (s2, _), y in ys.items() if s2 == s], axis=0) for s in subs]
        else:
            curves = list(ys.values())
        if len(curves) < 2:
            raise InputError(f"{responses.source}: condition {cond} has {len(curves)} "
                             f"{'subject' if average_trials else 'trace'}(s); a corridor needs at least 2")
        corr = corridors_from_tests([(grid, y) for y in curves], grid=grid, inner_factor=inner_factor,
                                    outer_factor=outer_factor)
        out[cond] = (corr, len(curves))
    return out


def _corridor_and_n(value):
    """Accept a Corridor or a (Corridor, n_traces) pair."""
    from ..metrics import Corridor  # deferred: jaxelbow.metrics imports JAX; the CLI checks its paths first

    if isinstance(value, Corridor):
        return value, None
    corr, n = value
    return corr, n


def write_corridors(path, corridors: Mapping) -> None:
    """Write ``{condition: Corridor}`` (or ``{condition: (Corridor, n_traces)}``, as
    :func:`condition_corridors` returns) in the corridor CSV format, atomically. Curves are in
    metres in the Corridor and millimetres in the file; ``sd_mm`` is empty when the corridor has no SD,
    ``n_traces`` empty when unknown."""
    rows = []
    for cond, value in corridors.items():
        if cond not in CONDITIONS:
            raise InputError(f"unknown condition {cond!r}; valid: {', '.join(CONDITIONS)}")
        corr, n = _corridor_and_n(value)
        t = np.asarray(corr.time, dtype=float)
        curves = [np.asarray(getattr(corr, f), dtype=float) for f in
                  ("mean", "sd", "inner_lower", "inner_upper", "outer_lower", "outer_upper")
                  if not (f == "sd" and corr.sd is None)]
        for i in range(t.size):
            vals = [f"{c[i] * 1e3:.4f}" for c in curves]
            if corr.sd is None:
                vals.insert(1, "")
            rows.append([cond, f"{t[i]:.6f}", *vals, "" if n is None else str(int(n))])
    with atomic_write(path, newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(CORRIDOR_COLUMNS)
        w.writerows(rows)


def read_corridors(path, *, with_counts: bool = False) -> dict:
    """Read the corridor CSV -> ``{condition: Corridor}`` (curves in metres); with ``with_counts``
    -> ``{condition: (Corridor, n_traces)}`` (n_traces None when the column is empty)."""
    from ..metrics import Corridor  # deferred: jaxelbow.metrics imports JAX; the CLI checks its paths first

    path, lines = _open(path)
    rows, idx = _table(path, lines, CORRIDOR_COLUMNS)
    acc: dict = {}
    for lineno, row in rows:
        cond = row[idx["condition"]].strip()
        if cond not in CONDITIONS:
            raise InputError(f"{path}:{lineno}: unknown condition {cond!r}; valid: {', '.join(CONDITIONS)}")
        vals = []
        for col in CORRIDOR_COLUMNS[1:-1]:
            raw = row[idx[col]].strip()
            if col == "sd_mm" and raw == "":
                vals.append(math.nan)
                continue
            try:
                v = float(raw)
            except ValueError:
                raise InputError(f"{path}:{lineno}: column {col} is not a number: {raw!r}") from None
            if not math.isfinite(v):
                raise InputError(f"{path}:{lineno}: column {col} is not finite: {raw!r}")
            vals.append(v)
        raw_n = row[idx["n_traces"]].strip()
        try:
            n = None if raw_n == "" else int(raw_n)
        except ValueError:
            raise InputError(f"{path}:{lineno}: column n_traces is not an integer: {raw_n!r}") from None
        entry = acc.setdefault(cond, {"rows": [], "lines": [], "n": set()})
        entry["rows"].append(vals)
        entry["lines"].append(lineno)
        entry["n"].add(n)
    if not acc:
        raise InputError(f"{path}: no data rows")
    out = {}
    for cond, e in acc.items():
        a = np.asarray(e["rows"])
        t = a[:, 0]
        _check_trace(str(path), t, a[:, 1], e["lines"], f" ({cond})")
        mean, sd, il, iu, ol, ou = (a[:, j] * 1e-3 for j in range(1, 7))
        bad = ~((ol <= il + 1e-12) & (il <= mean + 1e-12) & (mean <= iu + 1e-12) & (iu <= ou + 1e-12))
        if bad.any():
            raise InputError(f"{path}:{e['lines'][int(np.argmax(bad))]}: corridor curves must nest "
                             "outer_lower <= inner_lower <= mean <= inner_upper <= outer_upper")
        corr = Corridor(t, mean, il, iu, ol, ou, None if np.isnan(sd).all() else sd)
        ns = e["n"]
        n = ns.pop() if len(ns) == 1 else None
        out[cond] = (corr, n) if with_counts else corr
    return {c: out[c] for c in CONDITIONS if c in out}


# --------------------------------------------------------------------------- the paper's tables as data

#: The paper's Table 2, per subject (CORA of trial 2 vs trial 1), in the order of CONDITIONS.
#: ``jaxelbow.models.elbow.presets`` holds only the printed means. Note: the five open-eye-tensed values average
#: 0.664, while the paper prints 0.693 as their mean (the other three columns agree with their
#: printed means); the printed means are the calibration targets.
PAPER_TABLE2_BY_SUBJECT: Mapping[int, tuple[float, float, float, float]] = {
    1: (0.699, 0.967, 0.957, 0.493),
    2: (0.746, 0.732, 0.948, 0.768),
    3: (0.962, 0.642, 0.955, 0.898),
    4: (0.365, 0.828, 0.720, 0.851),
    5: (0.546, 0.766, 0.795, 0.914),
}
#: The printed SDs of Table 2 (the means are ``presets.PAPER_INTRA_SUBJECT_CORA_MEAN``).
PAPER_TABLE2_SD: Mapping[str, float] = dict(zip(CONDITIONS, (0.21, 0.11, 0.10, 0.15)))

_TABLE3_SYMBOLS = {"k": "k", "c_ext": "c_ext", "c_flex": "c_flex", "kp": "K_p", "ki": "K_i", "kd": "K_d",
                   "latency": "delta"}


def paper_table2_rows() -> list[list]:
    """Rows ``subject, condition, cora_printed`` (subjects 1-5, then ``mean`` and ``sd`` as printed)."""

    rows = [[s, c, v] for s, vals in PAPER_TABLE2_BY_SUBJECT.items() for c, v in zip(CONDITIONS, vals)]
    rows += [["mean", c, PAPER_INTRA_SUBJECT_CORA_MEAN[c]] for c in CONDITIONS]
    rows += [["sd", c, PAPER_TABLE2_SD[c]] for c in CONDITIONS]
    return rows


def paper_table3_rows() -> list[list]:
    """Rows of Table 3: ``parameter, symbol, condition, printed_value, printed_factor, printed_unit,
    si_value, si_unit`` from :data:`jaxelbow.models.elbow.presets.PAPER_TABLE3_PRINTED` and ``PRESETS`` (the SI
    reading of ``docs/model.md`` §5), plus the paper's CORA of its simulation against the test."""

    rows = []
    for name, symbol in _TABLE3_SYMBOLS.items():
        printed, unit = PAPER_TABLE3_PRINTED[name]
        for cond in CONDITIONS:
            eyes, state = cond.split("_eye_")
            value = printed.get(state, printed.get(eyes)) if isinstance(printed, dict) else printed
            factor = RELAXED_GAIN_FACTOR if name in ("kp", "ki", "kd") and state == "relaxed" else 1.0
            si = float(getattr(PRESETS[cond], name))
            rows.append([name, symbol, cond, value, factor, unit, round(si, 12), PARAM_UNITS[name]])
    for cond in CONDITIONS:
        rows.append(["cora_vs_test", "CORA", cond, PAPER_CORA[cond], 1.0, "-", PAPER_CORA[cond], "-"])
    return rows


def write_paper_tables(directory) -> list[Path]:
    """Write ``paper_table2_intra_subject_cora.csv`` and ``paper_table3_parameters.csv`` into
    ``directory`` (atomically) and return their paths."""
    directory = Path(directory)
    out = []
    for name, header, rows, note in (
        ("paper_table2_intra_subject_cora.csv", ("subject", "condition", "cora_printed"), paper_table2_rows(),
         "Han & Choi (2016) Table 2: CORA of trial 2 against trial 1, as printed. The printed open_eye_tensed "
         "mean (0.693) differs from the mean of its five values (0.664); the other means agree."),
        ("paper_table3_parameters.csv",
         ("parameter", "symbol", "condition", "printed_value", "printed_factor", "printed_unit", "si_value", "si_unit"),
         paper_table3_rows(),
         "Han & Choi (2016) Table 3: printed value x printed_factor in printed_unit; si_value in si_unit is "
         "jaxelbow's reading (docs/model.md section 5: the printed kN*m units are N*m, LS-DYNA kN-mm-ms system)."),
    ):
        path = directory / name
        with atomic_write(path, newline="") as fh:
            fh.write(f"# {note}\n# Generated by jaxelbow.formats.dataset.write_paper_tables (from jaxelbow.models.elbow.presets; per-subject Table 2 values: dataset.PAPER_TABLE2_BY_SUBJECT).\n")
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(header)
            w.writerows(rows)
        out.append(path)
    return out
