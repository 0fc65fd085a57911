"""A sweep definition (TOML) -> a validated, immutable :class:`SweepSpec`, and its design.

Everything a sweep needs is checked here, before anything is compiled or simulated: unknown
tables, keys and parameter names, empty ranges, invalid distribution bounds, values that
``validate_params`` rejects, subjects, the protocol, and a reference that does not cover the
sweep's conditions. Errors are :class:`~jaxelbow.errors.InputError` naming the file and key.

The schema (``sweeps/README.md`` has the long form with examples)::

    model       = "elbow"                                      (the jaxelbow.model to run; default elbow)
    [sweep]       name, description, design = "factorial" | "one_at_a_time",
                  sampler = "sobol" | "latin_hypercube" | "random", n, seed, chunk_size
    conditions  = ["open_eye_tensed", ...] or "all"          (top level or in [sweep])
    subjects    = ["average", 1, 3] or "all"; subjects_file = "..."
    [fixed]       NAME = value                                 (overrides on top of the preset)
    [parameters.NAME]  kind = "grid" (low, high, num, spacing = "linear"|"log")
                            | "list" (values)
                            | "uniform" | "loguniform" (low, high)
                       mode = "absolute" | "factor" (x preset) | "offset" (+ preset)
    [protocol]    any Protocol field (SI)
    [reference]   corridors = "file.csv"  or  dataset = "dir or responses.csv"; use_corridor_bands
    [outputs]     metrics = ["cora", "iso18571"], keep_trajectories = false | "npz"
    [outputs.cora_options]  any CoraOptions field

Design (what a "parameter set" is): grid/list axes form a full factorial; uniform/log-uniform axes
are drawn jointly (``n`` points of the sampler, seeded) and crossed with the factorial. With
``design = "one_at_a_time"`` every axis must be grid/list and is varied alone, the others staying
at the base (preset + fixed). Each design point is run for every subject and every condition; the
base of each condition is its preset (docs/model.md §5), so ``mode = "factor"`` gives a neighbourhood
around each preset.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import number_value as _number
from ..errors import InputError
from ..metrics import CoraOptions
from ..model import get_model, missing_members
from ..models.elbow.protocol import Protocol

__all__ = [
    "Axis", "SubjectEntry", "ReferenceSpec", "OutputSpec", "SweepSpec", "load_spec", "parse_spec",
    "design_points", "condition_params", "AXIS_KINDS", "SAMPLERS", "METRICS",
]

AXIS_KINDS = ("grid", "list", "uniform", "loguniform")
MODES = ("absolute", "factor", "offset")
SAMPLERS = ("sobol", "latin_hypercube", "random")
DESIGNS = ("factorial", "one_at_a_time")
METRICS = ("cora", "iso18571")

_TOP_KEYS = {"model", "sweep", "conditions", "subjects", "subjects_file", "fixed", "parameters", "protocol", "reference",
             "outputs"}
_SWEEP_KEYS = {"name", "description", "design", "sampler", "n", "seed", "chunk_size", "conditions", "subjects",
               "subjects_file"}
_AXIS_KEYS = {"kind", "mode", "low", "high", "num", "spacing", "values"}
_REF_KEYS = {"corridors", "dataset", "traces", "use_corridor_bands", "grid_dt", "channels", "weights"}
_OUT_KEYS = {"metrics", "keep_trajectories", "cora_options"}


@dataclass(frozen=True)
class Axis:
    """One varied parameter. ``values`` for grid/list (already expanded), ``low``/``high`` for random kinds."""

    name: str
    kind: str
    mode: str = "absolute"
    values: tuple[float, ...] = ()
    low: float | None = None
    high: float | None = None

    @property
    def random(self) -> bool:
        return self.kind in ("uniform", "loguniform")


@dataclass(frozen=True)
class SubjectEntry:
    """A subject of the sweep: ``label`` ("average", an id of the subjects file, or the file's own
    label) and ``values``, the model's Subject fields (SI) as (name, value) pairs in field order."""

    label: str
    values: tuple[tuple[str, float], ...]

    def subject(self, Subject):
        return Subject(**dict(self.values))


@dataclass(frozen=True)
class ReferenceSpec:
    kind: str  # "corridors" | "dataset" (the elbow) | "traces" (the body's test traces)
    path: str  # absolute
    use_corridor_bands: bool = True
    grid_dt: float = 0.001
    channels: tuple = ()  # traces: the channels scored (default: every channel of the file the model has)
    weights: tuple = ()  # traces: ((channel, weight), ...) (default equal)


@dataclass(frozen=True)
class OutputSpec:
    metrics: tuple[str, ...] = ("cora",)
    keep_trajectories: str | None = None  # None | "npz"
    cora_options: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True)
class SweepSpec:
    name: str
    axes: tuple[Axis, ...]
    conditions: tuple[str, ...]
    subjects: tuple[SubjectEntry, ...]
    protocol: Any = field(default_factory=Protocol)  # the model's protocol
    fixed: tuple[tuple[str, float], ...] = ()
    design: str = "factorial"
    sampler: str = "sobol"
    n: int = 0
    seed: int = 0
    chunk_size: int = 4096
    reference: ReferenceSpec | None = None
    outputs: OutputSpec = field(default_factory=OutputSpec)
    description: str = ""
    source: str = "<memory>"
    model: str = "elbow"  # the jaxelbow.model that runs it

    @property
    def n_design(self) -> int:
        grid = [a for a in self.axes if not a.random]
        if self.design == "one_at_a_time":
            return sum(len(a.values) for a in grid)
        n = math.prod(len(a.values) for a in grid)
        return n * (self.n if any(a.random for a in self.axes) else 1)

    @property
    def n_sets(self) -> int:
        return self.n_design * len(self.subjects) * len(self.conditions)

    def fingerprint(self) -> str:
        """Hash of everything that determines the table (not the description or the file's path)."""
        d = asdict(self)
        d.pop("description")
        d.pop("source")
        d["protocol"] = asdict(self.protocol)
        d["subjects"] = [{"label": e.label, **dict(e.values)} for e in self.subjects]  # one flat record per subject
        blob = json.dumps(d, sort_keys=True, default=repr).encode()
        return hashlib.sha256(blob).hexdigest()[:16]


# --------------------------------------------------------------------------- parsing


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a sweep TOML file. Relative paths inside it are relative to the file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"sweep file not found: {path}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    return parse_spec(data, source=str(path), base_dir=path.resolve().parent)


def _unknown(where: str, got, valid) -> None:
    bad = sorted(set(got) - set(valid))
    if bad:
        raise InputError(f"{where}: unknown key {bad[0]!r}; valid: {', '.join(sorted(valid))}")


def _int(where: str, v, lo: int = 1) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise InputError(f"{where}={v!r} must be an integer >= {lo}")
    return int(v)


def _parse_axis(src: str, name: str, t, model) -> Axis:
    where = f"{src}: [parameters.{name}]"
    if name not in model.param_names:
        raise InputError(f"{where}: unknown parameter {name!r}; valid names: {', '.join(model.param_names)}")
    if not isinstance(t, dict):
        raise InputError(f"{where} must be a table with a 'kind' (one of {', '.join(AXIS_KINDS)})")
    _unknown(where, t, _AXIS_KEYS)
    kind = t.get("kind")
    if kind not in AXIS_KINDS:
        raise InputError(f"{where}: kind={kind!r}; valid: {', '.join(AXIS_KINDS)}")
    mode = t.get("mode", "absolute")
    if mode not in MODES:
        raise InputError(f"{where}: mode={mode!r}; valid: {', '.join(MODES)}")
    allowed = {"grid": {"low", "high", "num", "spacing"}, "list": {"values"},
               "uniform": {"low", "high"}, "loguniform": {"low", "high"}}[kind] | {"kind", "mode"}
    extra = sorted(set(t) - allowed)
    if extra:
        raise InputError(f"{where}: key {extra[0]!r} does not apply to kind={kind!r} (it takes {', '.join(sorted(allowed))})")
    if kind == "list":
        vals = t.get("values")
        if not isinstance(vals, list) or not vals:
            raise InputError(f"{where}: values={vals!r} is an empty range; give a non-empty list of numbers")
        return Axis(name, kind, mode, tuple(_number(f"{where} values[{i}]", v) for i, v in enumerate(vals)))
    for key in ("low", "high"):
        if key not in t:
            raise InputError(f"{where}: kind={kind!r} needs 'low' and 'high'")
    low, high = _number(f"{where} low", t["low"]), _number(f"{where} high", t["high"])
    if kind == "grid":
        num = t.get("num")
        if isinstance(num, int) and not isinstance(num, bool) and num < 1:
            raise InputError(f"{where}: num={num!r} is an empty range (need num >= 1)")
        num = _int(f"{where} num", num)
        if high < low or (num > 1 and high == low):
            raise InputError(f"{where}: low={low!r}, high={high!r} with num={num} is an empty range (need low < high)")
        spacing = t.get("spacing", "linear")
        if spacing not in ("linear", "log"):
            raise InputError(f"{where}: spacing={spacing!r}; valid: linear, log")
        if spacing == "log":
            if low <= 0:
                raise InputError(f"{where}: spacing='log' needs low > 0, got low={low!r}")
            vals = np.geomspace(low, high, num) if num > 1 else np.array([low])
        else:
            vals = np.linspace(low, high, num)
        return Axis(name, kind, mode, tuple(float(v) for v in vals))
    if not low < high:
        raise InputError(f"{where}: invalid distribution bounds low={low!r}, high={high!r} (need low < high)")
    if kind == "loguniform" and low <= 0:
        raise InputError(f"{where}: invalid distribution bounds for loguniform: low={low!r} must be > 0")
    return Axis(name, kind, mode, (), low, high)


def _parse_conditions(src: str, v, model) -> tuple[str, ...]:
    CONDITIONS = model.conditions
    if v is None or v == "all":
        return CONDITIONS
    if isinstance(v, str):
        v = [v]
    if not isinstance(v, list) or not v:
        raise InputError(f"{src}: conditions={v!r} must be 'all' or a non-empty list of {', '.join(CONDITIONS)}")
    for c in v:
        if c not in CONDITIONS:
            raise InputError(f"{src}: unknown condition {c!r}; valid: {', '.join(CONDITIONS)}")
    if len(set(v)) != len(v):
        raise InputError(f"{src}: conditions {v!r} has duplicates")
    return tuple(c for c in CONDITIONS if c in v)  # paper order


def _parse_subjects(src: str, v, subjects_file: str | None, base_dir: Path, model) -> tuple[SubjectEntry, ...]:
    """The sweep's subjects: the model's default subject (its label, e.g. "average"), integer ids of
    a subjects file (models that have one), or inline tables of Subject fields (any model; an
    optional ``label``; every field without a default is required)."""
    default_label = model.subject_label
    fields = model.Subject._fields
    if v is None:
        v = [default_label]
    table = None
    path = None if subjects_file is None else (base_dir / subjects_file)

    def get_table():
        nonlocal table
        if table is None:
            try:
                table = model.subjects_table(path)
            except InputError as exc:
                raise InputError(f"{src}: {exc}") from None
        return table

    if subjects_file is not None:
        get_table()
    if v == "all":
        v = sorted(get_table())
    if isinstance(v, (str, int, dict)):
        v = [v]
    if not isinstance(v, list) or not v:
        raise InputError(f"{src}: subjects={v!r} must be 'all', {default_label!r}, a list of ids in {path} or of "
                         f"inline tables ({', '.join(fields)})")

    def entry(label, sub):
        return SubjectEntry(str(label), tuple((f, float(getattr(sub, f))) for f in fields))

    out = []
    for i, s in enumerate(v):
        if s == default_label:
            out.append(entry(default_label, model.default_subject))
        elif isinstance(s, int) and not isinstance(s, bool):
            if s not in get_table():
                raise InputError(f"{src}: subject {s} is not in {path} (have {sorted(get_table())})")
            out.append(entry(s, get_table()[s]))
        elif isinstance(s, dict):
            where = f"{src}: subjects[{i}]"
            _unknown(where, s, set(fields) | {"label"})
            optional = getattr(model.Subject, "_field_defaults", {})
            missing = [f for f in fields if f not in s and f not in optional]
            if missing:
                raise InputError(f"{where}: missing {', '.join(missing)} (a subject table gives {', '.join(fields)})")
            vals = {f: _number(f"{where} {f}", s[f]) if f in s else float(optional[f]) for f in fields}
            sub = model.Subject(**vals)
            try:
                model.validate_subject(sub)
            except InputError as exc:
                raise InputError(f"{where}: {exc}") from None
            out.append(entry(s.get("label", f"subject{i + 1}"), sub))
        else:
            try:  # integer ids only where the model has a subjects file
                get_table()
                ids = f"an integer id in {path or 'its subjects file'}, "
            except InputError:
                ids = ""
            raise InputError(f"{src}: subject {s!r} must be {default_label!r}, {ids}or an inline table "
                             f"of {', '.join(fields)}")
    if len({e.label for e in out}) != len(out):
        raise InputError(f"{src}: subjects {v!r} has duplicates")
    return tuple(out)


def _parse_reference(src: str, t, base_dir: Path) -> ReferenceSpec | None:
    if t is None:
        return None
    where = f"{src}: [reference]"
    if not isinstance(t, dict):
        raise InputError(f"{where} must be a table")
    _unknown(where, t, _REF_KEYS)
    kinds = [k for k in ("corridors", "dataset", "traces") if k in t]
    if len(kinds) != 1:
        raise InputError(f"{where}: give exactly one of 'corridors' (a corridors CSV), 'dataset' "
                         "(a responses CSV or a dataset directory) or 'traces' (body test traces)")
    kind = kinds[0]
    if not isinstance(t[kind], str):
        raise InputError(f"{where}: {kind}={t[kind]!r} must be a path")
    p = Path(t[kind])
    p = p if p.is_absolute() else (base_dir / p)
    if not p.exists():
        raise InputError(f"{where}: {kind}={t[kind]!r} not found (looked at {p})")
    if kind == "traces":
        for k in ("use_corridor_bands", "grid_dt"):
            if k in t:
                raise InputError(f"{where}: {k} applies to corridors/dataset, not to traces")
        chans = t.get("channels", [])
        if not isinstance(chans, list) or not all(isinstance(c, str) for c in chans):
            raise InputError(f"{where}: channels={chans!r} must be a list of channel names")
        w = t.get("weights", {})
        if not isinstance(w, dict):
            raise InputError(f"{where}: weights={w!r} must be a table channel = weight")
        weights = tuple(sorted((str(k), _number(f"{where} weights.{k}", v)) for k, v in w.items()))
        return ReferenceSpec(kind, str(p.resolve()), channels=tuple(chans), weights=weights)
    for k in ("channels", "weights"):
        if k in t:
            raise InputError(f"{where}: {k} applies to traces (body test traces), not to {kind}")
    bands = t.get("use_corridor_bands", True)
    if not isinstance(bands, bool):
        raise InputError(f"{where}: use_corridor_bands={bands!r} must be true or false")
    grid_dt = _number(f"{where} grid_dt", t.get("grid_dt", 0.001))
    if grid_dt <= 0:
        raise InputError(f"{where}: grid_dt={grid_dt!r} must be > 0")
    return ReferenceSpec(kind, str(p.resolve()), bands, grid_dt)


def _parse_outputs(src: str, t, has_reference: bool) -> OutputSpec:
    if t is None:
        t = {}
    where = f"{src}: [outputs]"
    if not isinstance(t, dict):
        raise InputError(f"{where} must be a table")
    _unknown(where, t, _OUT_KEYS)
    metrics = t.get("metrics", ["cora"] if has_reference else [])
    if isinstance(metrics, str):
        metrics = [metrics]
    if not isinstance(metrics, list):
        raise InputError(f"{where}: metrics={metrics!r} must be a list drawn from {', '.join(METRICS)}")
    for m in metrics:
        if m not in METRICS:
            raise InputError(f"{where}: unknown metric {m!r}; valid: {', '.join(METRICS)}")
    if metrics and not has_reference:
        raise InputError(f"{where}: metrics={metrics!r} need a [reference] to score against")
    keep = t.get("keep_trajectories", False)
    if keep is False:
        keep = None
    elif keep != "npz":
        raise InputError(f"{where}: keep_trajectories={keep!r}; valid: false, \"npz\"")
    cora_opts = t.get("cora_options", {})
    if not isinstance(cora_opts, dict):
        raise InputError(f"{where}: cora_options must be a table of CoraOptions fields")

    _unknown(f"{where} cora_options", cora_opts, CoraOptions.__dataclass_fields__)
    CoraOptions(**cora_opts)  # validates the values
    return OutputSpec(tuple(m for m in METRICS if m in metrics), keep, tuple(sorted(cora_opts.items())))


def parse_spec(data: dict, *, source: str = "<memory>", base_dir: str | Path = ".") -> SweepSpec:
    """Validate a parsed TOML document (a dict) into a :class:`SweepSpec`; see the module docstring."""
    base_dir = Path(base_dir)
    src = source
    if not isinstance(data, dict):
        raise InputError(f"{src}: a sweep definition is a TOML table")
    _unknown(src, data, _TOP_KEYS)
    sw = data.get("sweep", {})
    if not isinstance(sw, dict):
        raise InputError(f"{src}: [sweep] must be a table")
    _unknown(f"{src}: [sweep]", sw, _SWEEP_KEYS)
    for key in ("conditions", "subjects", "subjects_file"):
        if key in sw and key in data:
            raise InputError(f"{src}: {key!r} is given both at the top level and in [sweep]; keep one")
    get = lambda k, d=None: sw.get(k, data.get(k, d))  # noqa: E731
    model_name = data.get("model", "elbow")
    if not isinstance(model_name, str):
        raise InputError(f"{src}: model={model_name!r} must be a model name")
    try:
        model = get_model(model_name)
    except InputError as exc:
        raise InputError(f"{src}: {exc}") from None
    lacking = missing_members(model)
    if lacking:
        raise InputError(f"{src}: model {model_name!r} is not a jaxelbow model: it lacks {', '.join(lacking)}")

    design = sw.get("design", "factorial")
    if design not in DESIGNS:
        raise InputError(f"{src}: [sweep] design={design!r}; valid: {', '.join(DESIGNS)}")
    sampler = sw.get("sampler", "sobol")
    if sampler not in SAMPLERS:
        raise InputError(f"{src}: [sweep] sampler={sampler!r}; valid: {', '.join(SAMPLERS)}")
    seed = _int(f"{src}: [sweep] seed", sw.get("seed", 0), lo=0)
    chunk = _int(f"{src}: [sweep] chunk_size", sw.get("chunk_size", 4096))

    params = data.get("parameters", {})
    if not isinstance(params, dict):
        raise InputError(f"{src}: [parameters] must be a table of [parameters.NAME] tables")
    axes = tuple(_parse_axis(src, name, t, model) for name, t in params.items())
    if not axes:
        raise InputError(f"{src}: no [parameters.NAME] tables: nothing is varied")
    fixed = data.get("fixed", {})
    if not isinstance(fixed, dict):
        raise InputError(f"{src}: [fixed] must be a table of NAME = value")
    for name in fixed:
        if name not in model.param_names:
            raise InputError(f"{src}: [fixed]: unknown parameter {name!r}; valid names: {', '.join(model.param_names)}")
        if name in params:
            raise InputError(f"{src}: parameter {name!r} is both fixed and varied")
    fixed_t = tuple((k, _number(f"{src}: [fixed] {k}", v)) for k, v in fixed.items())

    has_random = any(a.random for a in axes)
    if design == "one_at_a_time" and has_random:
        bad = next(a for a in axes if a.random)
        raise InputError(f"{src}: design='one_at_a_time' takes grid/list axes only; {bad.name!r} is {bad.kind!r}")
    n = sw.get("n")
    if has_random:
        if n is None:
            raise InputError(f"{src}: [sweep] n (number of random points) is required for uniform/loguniform axes")
        n = _int(f"{src}: [sweep] n", n)
    elif n is not None:
        raise InputError(f"{src}: [sweep] n={n!r} given but no axis is random (grid/list axes set the count)")
    else:
        n = 0

    reference = _parse_reference(src, data.get("reference"), base_dir)
    kinds = model.sweep_reference_kinds
    if reference is not None and reference.kind not in kinds:
        raise InputError(f"{src}: [reference]: a {model_name!r} sweep is scored against {' or '.join(kinds)}, "
                         f"not {reference.kind}")
    spec = SweepSpec(
        name=str(sw.get("name", Path(source).stem)),
        description=str(sw.get("description", "")),
        axes=axes,
        conditions=_parse_conditions(src, get("conditions"), model),
        subjects=_parse_subjects(src, get("subjects"), get("subjects_file"), base_dir, model),
        protocol=model.protocol_from_table(src, data.get("protocol"), base_dir),
        fixed=fixed_t,
        design=design,
        sampler=sampler,
        n=n,
        seed=seed,
        chunk_size=chunk,
        reference=reference,
        outputs=_parse_outputs(src, data.get("outputs"), reference is not None),
        source=source,
        model=model_name,
    )
    _check_values(spec)
    return spec


def _check_values(spec: SweepSpec) -> None:
    """Every parameter value of the sweep passes ``validate_params``: modes are monotone, so the
    extremes of each axis (with each condition's preset) are enough."""
    for cond in spec.conditions:
        ext = {}
        for a in spec.axes:
            lo, hi = (a.low, a.high) if a.random else (min(a.values), max(a.values))
            ext[a.name] = np.array([lo, hi])
        try:
            get_model(spec.model).validate(condition_params(spec, cond, ext), spec.protocol)
        except InputError as exc:
            axis = next((a for a in spec.axes if f"parameter {a.name}=" in str(exc)), None)
            hint = f" ([parameters.{axis.name}] mode={axis.mode!r}, condition {cond})" if axis else f" (condition {cond})"
            raise InputError(f"{spec.source}: {exc}{hint}") from None


# --------------------------------------------------------------------------- design


def _unit_samples(spec: SweepSpec, d: int) -> np.ndarray:
    """(n, d) points in [0, 1)^d from the sampler, seeded (identical on every machine)."""
    from scipy.stats import qmc  # deferred: SciPy submodule, slow to import

    if spec.sampler == "sobol":
        with warnings.catch_warnings():  # n need not be a power of 2 for a sweep
            warnings.simplefilter("ignore", UserWarning)
            return qmc.Sobol(d, scramble=True, rng=spec.seed).random(spec.n)
    if spec.sampler == "latin_hypercube":
        return qmc.LatinHypercube(d, rng=spec.seed).random(spec.n)
    return np.random.default_rng(spec.seed).random((spec.n, d))


def design_points(spec: SweepSpec) -> dict[str, np.ndarray]:
    """The raw design: ``{axis name: (n_design,) float64}`` (before ``mode`` is applied).

    Factorial: grid/list axes vary with the last axis fastest, random points innermost. One at a
    time: axis after axis; an axis not being varied holds NaN (meaning "the base value").
    """
    grid = [a for a in spec.axes if not a.random]
    rand = [a for a in spec.axes if a.random]
    if spec.design == "one_at_a_time":
        total = spec.n_design
        out = {a.name: np.full(total, np.nan) for a in grid}
        pos = 0
        for a in grid:
            out[a.name][pos:pos + len(a.values)] = a.values
            pos += len(a.values)
        return out
    mesh = np.meshgrid(*[np.asarray(a.values) for a in grid], indexing="ij") if grid else []
    cols = {a.name: m.ravel() for a, m in zip(grid, mesh)}
    n_grid = math.prod(len(a.values) for a in grid)
    if not rand:
        return cols
    u = _unit_samples(spec, len(rand))
    rcols = {}
    for j, a in enumerate(rand):
        if a.kind == "uniform":
            rcols[a.name] = a.low + u[:, j] * (a.high - a.low)
        else:
            rcols[a.name] = np.exp(math.log(a.low) + u[:, j] * (math.log(a.high) - math.log(a.low)))
    out = {k: np.repeat(v, spec.n) for k, v in cols.items()}
    out.update({k: np.tile(v, n_grid) for k, v in rcols.items()})
    return out


def condition_params(spec: SweepSpec, condition: str, design: dict[str, np.ndarray]):
    """Parameters (float64, SI) of ``design`` rows for one condition: preset, then [fixed], then axes.

    A NaN design value (one-at-a-time, axis not varied) keeps the base value.
    """
    model = get_model(spec.model)
    base = model.preset(condition)._replace(**dict(spec.fixed))
    n = len(next(iter(design.values()))) if design else 1
    leaves = {name: np.full(n, float(getattr(base, name))) for name in model.param_names}
    for a in spec.axes:
        if a.name not in design:
            continue
        v = np.asarray(design[a.name], dtype=float)
        b = leaves[a.name]
        new = v if a.mode == "absolute" else (b * v if a.mode == "factor" else b + v)
        leaves[a.name] = np.where(np.isnan(v), b, new)
    return model.Params(**leaves)
