"""The scoring reference: test data of one condition on a protocol's output grid, and one ``score``.

A :class:`Reference` is built once (from a :class:`jaxelbow.formats.dataset.ResponseSet`, from corridors,
or from a file with :func:`load_references`) and then rates any number of simulated responses:

* **Grid.** The protocol's output samples t_i = i·output_dt. The reference keeps the samples
  [i0, i1) that lie inside the test data's own time range (never extrapolated) and inside the
  requested interval; its curves are the tests linearly interpolated onto those samples (exact
  where the tests are already on the grid). CORA's evaluation interval is that range (the elbow
  workflows rate the whole record, not CORA's automatic interval).
* **Mode.** ``"mean"``: CORA against the test mean with CORA's a_0/b_0 bands; ``"corridors"``:
  against the tests' ±1/±2 SD corridors (the paper's Fig. 3); ``"trials"``: the mean CORA over the
  individual trials.
* **Channels.** One or several named channels (docs/channels.md: ``hand_y`` for the elbow;
  ``head_x``, ``t1_x``, ``head_pitch``, … for the whole body), each with a weight. The rating of
  a response is the weighted mean of the channels' ratings, sub-rating by sub-rating, as CORA
  combines weighted signals.
* **Units.** SI inside (m, rad, s); files and figures convert at their edges.

:func:`score` rates responses exactly (:func:`jaxelbow.metrics.cora_batch`) or with the
differentiable surrogate (:func:`jaxelbow.metrics.soft_cora_ratings`, for gradient fits).
"""

from __future__ import annotations

import csv
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from .errors import InputError
from .formats import dataset
from .formats.dataset import condition_corridors, resample_trials
from .metrics import CoraOptions, CoraRating, Corridor, IsoRating, cora_batch, iso18571, soft_cora_ratings
from .metrics.cora import band_curves
from .metrics.surrogate import SoftCoraOptions
from .testdata import trace_sd

__all__ = ["MODES", "ChannelReference", "Reference", "score", "iso_score", "reference_from_trace", "reference_from_traces",
           "references_from_traces",
           "references_from_responses",
           "references_from_corridors", "load_references", "read_corridor_source"]

#: How a response is rated against the tests (module docstring).
MODES = ("mean", "corridors", "trials")
_BANDS = ("inner_lower", "inner_upper", "outer_lower", "outer_upper")


@dataclass(frozen=True, eq=False)
class ChannelReference:
    """One channel's test data on the reference grid (SI)."""

    name: str
    weight: float
    mean: np.ndarray  # (n,)
    corridor: Corridor | None = None  # curves (n,) on the grid
    trials: np.ndarray | None = None  # (n_trials, n)


@dataclass(frozen=True, eq=False)
class Reference:
    """Test data of one condition on the output samples [i0, i1) of a protocol (module docstring)."""

    condition: str
    i0: int
    i1: int
    dt: float  # the protocol's output_dt [s]
    channels: tuple[ChannelReference, ...]
    mode: str = "mean"
    cora_options: CoraOptions = CoraOptions()
    n_subjects: int | None = None
    source: str = "<memory>"
    t0: float = 0.0  # time of the protocol's output sample 0 [s] (a body record with a pre-tensioner starts before 0)

    def __post_init__(self):
        if self.mode not in MODES:
            raise InputError(f"unknown scoring mode {self.mode!r}; valid: {', '.join(MODES)}")
        for ch in self.channels:
            if self.mode == "corridors" and ch.corridor is None:
                raise InputError(f"{self.source}: mode 'corridors' needs corridors for {self.condition} {ch.name} "
                                 "(at least 2 test traces)")
            if self.mode == "trials" and (ch.trials is None or len(ch.trials) == 0):
                raise InputError(f"{self.source}: mode 'trials' needs the individual trials for {self.condition} {ch.name}")
        object.__setattr__(self, "cora_options", dataclasses.replace(
            self.cora_options, T_MIN=float(self.time[0]), T_MAX=float(self.time[-1])))

    @property
    def time(self) -> np.ndarray:
        return self.t0 + np.arange(self.i0, self.i1) * self.dt

    @property
    def channel_names(self) -> tuple[str, ...]:
        return tuple(ch.name for ch in self.channels)

    def channel(self, name: str) -> ChannelReference:
        for ch in self.channels:
            if ch.name == name:
                return ch
        raise InputError(f"reference {self.condition} has no channel {name!r} (has {', '.join(self.channel_names)})")

    def with_mode(self, mode: str) -> "Reference":
        return dataclasses.replace(self, mode=mode)

    def bands(self, name: str | None = None) -> np.ndarray:
        """(4, n) band curves (inner lower/upper, outer lower/upper) of a channel: its corridors in
        mode "corridors", else CORA's a_0/b_0 bands around the mean."""

        ch = self.channels[0] if name is None else self.channel(name)
        if self.mode == "corridors":
            return np.stack([np.asarray(getattr(ch.corridor, f), float) for f in _BANDS])
        return np.stack([np.asarray(b, float) for b in band_curves(ch.mean, np.zeros_like(ch.mean), self.cora_options)])


def _rate(rating, ref: Reference, ch: ChannelReference, y, **kw) -> CoraRating:
    opts, t0 = ref.cora_options, float(ref.time[0])
    if ref.mode == "mean":
        return rating(ch.mean, y, dt=ref.dt, options=opts, t0=t0, **kw)
    if ref.mode == "corridors":
        return rating(None, y, dt=ref.dt, options=opts, corridor=ch.corridor, t0=t0, **kw)
    import jax.numpy as jnp  # deferred: JAX on first use

    rs = [rating(tr, y, dt=ref.dt, options=opts, t0=t0, **kw) for tr in ch.trials]
    return CoraRating(*(jnp.mean(jnp.stack([getattr(r, f) for r in rs]), axis=0) for f in CoraRating._fields))


def score(reference: Reference, response, method: str = "exact", *, soft: SoftCoraOptions = SoftCoraOptions()) -> CoraRating:
    """Rate simulated responses against ``reference``: a :class:`CoraRating` of (B,) arrays.

    ``response``: ``{channel: (B, n_outputs)}`` on the protocol's whole output grid, or one
    ``(B, n_outputs)`` array for a one-channel reference (1-D: B = 1). ``method``: ``"exact"`` or
    ``"soft"`` (differentiable; use under ``jax.grad``). The dtype of the response is kept.
    """
    import jax.numpy as jnp  # deferred: JAX on first use

    if method not in ("exact", "soft"):
        raise InputError(f"unknown scoring method {method!r}; valid: exact, soft")
    if not isinstance(response, Mapping):
        if len(reference.channels) != 1:
            raise InputError(f"reference {reference.condition} has channels {', '.join(reference.channel_names)}: "
                             "pass the response as {channel: array}")
        response = {reference.channels[0].name: response}
    if method == "exact":
        rating = cora_batch
        kw = {}
    else:
        rating = soft_cora_ratings
        kw = {"soft": soft}
    rated, weights = [], []
    for ch in reference.channels:
        if ch.name not in response:
            raise InputError(f"the response has no channel {ch.name!r} (has {', '.join(response)})")
        y = response[ch.name]
        y = y[None, :] if jnp.ndim(y) == 1 else y
        if y.shape[-1] < reference.i1:
            raise InputError(f"the response has {y.shape[-1]} samples; reference {reference.condition} needs "
                             f"{reference.i1} (to {reference.time[-1]:g} s at {reference.dt:g} s)")
        rated.append(_rate(rating, reference, ch, y[:, reference.i0:reference.i1], **kw))
        weights.append(ch.weight)
    if len(rated) == 1:
        return rated[0]
    w = np.asarray(weights, float) / float(np.sum(weights))
    return CoraRating(*(sum(wi * getattr(r, f) for wi, r in zip(w, rated)) for f in CoraRating._fields))


# --------------------------------------------------------------------------- building


def _t0(protocol) -> float:
    """Time of the protocol's output sample 0 [s]: 0, or a body protocol's ``t_start``."""
    return float(getattr(protocol, "t_start", 0.0))


def _window(ranges: Sequence[tuple[float, float]], protocol, interval, source: str) -> tuple[int, int]:
    lo = max(r[0] for r in ranges)
    hi = min(r[1] for r in ranges)
    if interval is not None:
        lo, hi = max(lo, float(interval[0])), min(hi, float(interval[1]))
    t_sim = _t0(protocol) + np.arange(protocol.n_outputs) * protocol.output_dt
    tol = 1e-9
    inside = np.flatnonzero((t_sim >= lo - tol) & (t_sim <= hi + tol))
    if inside.size < 10:
        raise InputError(f"reference {source} covers [{lo:.4g}, {hi:.4g}] s, which holds {inside.size} simulation "
                         f"samples of the protocol ({_t0(protocol):g}-{protocol.duration:g} s every "
                         f"{protocol.output_dt:g} s); need >= 10")
    return int(inside[0]), int(inside[-1]) + 1


def _on_grid(t_grid, t, y) -> np.ndarray:
    return np.interp(t_grid, np.asarray(t, float), np.asarray(y, float))


def _corridor_on_grid(t_grid, corr: Corridor) -> Corridor:
    t = corr.time
    return Corridor(t_grid, *(None if getattr(corr, f) is None else _on_grid(t_grid, t, getattr(corr, f))
                              for f in Corridor._fields[1:]))


def _weights(channels: Sequence[str], weights: Mapping[str, float] | None) -> dict[str, float]:
    w = {c: 1.0 for c in channels}
    for c, v in (weights or {}).items():
        if c not in w:
            raise InputError(f"weight given for channel {c!r}, which the reference does not have ({', '.join(channels)})")
        if not (np.isfinite(v) and v >= 0):
            raise InputError(f"weight of channel {c}={v!r} must be finite and >= 0")
        w[c] = float(v)
    if sum(w.values()) <= 0:
        raise InputError("the channel weights sum to zero")
    return w


def _check_conditions(have: Sequence[str], conditions, source: str) -> tuple[str, ...]:
    conditions = tuple(have if conditions is None else conditions)
    missing = [c for c in conditions if c not in have]
    if missing:
        raise InputError(f"reference {source} has no test data for condition(s) {', '.join(missing)} "
                         f"(it has {', '.join(have) or 'none'})")
    return conditions


def references_from_corridors(corridors: Mapping, protocol, *, conditions: Sequence[str] | None = None,
                              mode: str = "mean", channel: str = "hand_y", weights: Mapping[str, float] | None = None,
                              interval: tuple[float, float] | None = None, common: bool = False,
                              cora_options: CoraOptions = CoraOptions(), trials: Mapping | None = None,
                              n_subjects: Mapping | None = None, source: str = "<memory>") -> dict[str, Reference]:
    """``{condition: Reference}`` from corridors: ``{condition: Corridor}`` (one channel, named
    ``channel``) or ``{condition: {channel: Corridor}}``. ``trials``: optional
    ``{condition: {channel: (time, (n, T) array)}}`` for mode "trials". ``common``: one interval
    for every condition (the intersection of their ranges: one compiled scorer serves them all)."""
    conditions = _check_conditions(list(corridors), conditions, source)
    per = {c: corridors[c] if isinstance(corridors[c], Mapping) else {channel: corridors[c]} for c in conditions}
    ranges = {c: [(float(cr.time[0]), float(cr.time[-1])) for cr in per[c].values()] for c in conditions}
    if common:
        window = _window([r for c in conditions for r in ranges[c]], protocol, interval, source)
    out = {}
    for c in conditions:
        i0, i1 = window if common else _window(ranges[c], protocol, interval, f"{source} ({c})")
        t = _t0(protocol) + np.arange(i0, i1) * protocol.output_dt
        w = _weights(list(per[c]), weights)
        chans = []
        for name, corr in per[c].items():
            on = _corridor_on_grid(t, corr)
            if not np.any(on.mean):
                raise InputError(f"reference {source}: the mean of {c} {name} is all zeros on [{t[0]:.4g}, {t[-1]:.4g}] s")
            tr = None
            if trials is not None and c in trials and name in trials[c]:
                tt, ys = trials[c][name]
                tr = np.stack([_on_grid(t, tt, y) for y in np.atleast_2d(ys)])
            chans.append(ChannelReference(name, w[name], on.mean, on, tr))
        out[c] = Reference(c, i0, i1, protocol.output_dt, tuple(chans), mode, cora_options,
                           None if n_subjects is None else n_subjects.get(c), source, _t0(protocol))
    return out


def references_from_responses(responses, protocol, *, conditions: Sequence[str] | None = None, mode: str = "mean",
                              channel: str = "hand_y", interval: tuple[float, float] | None = None,
                              common: bool = False, cora_options: CoraOptions = CoraOptions(),
                              grid_dt: float | None = None) -> dict[str, Reference]:
    """``{condition: Reference}`` from test responses (a :class:`jaxelbow.formats.dataset.ResponseSet`):
    per condition the subjects' mean (each subject's trials averaged first), the paper's ±1/±2 SD
    corridors over subjects, and the individual trials, on the protocol's output grid inside every
    trial's own time range. The statistics are taken on a ``grid_dt`` grid (default: the
    protocol's output step) and interpolated onto the output samples. Needs at least 2 subjects."""

    if len(responses.subjects()) < 2:
        raise InputError(f"{responses.source}: {len(responses.subjects())} subject(s); "
                         "a reference with corridors needs at least 2 subjects")
    conditions = _check_conditions(responses.conditions(), conditions, responses.source)
    corr = condition_corridors(responses.subset(conditions=conditions),
                               grid_dt=protocol.output_dt if grid_dt is None else grid_dt)
    trials = {c: {channel: (np.asarray(corr[c][0].time),
                            np.stack(list(resample_trials(responses, c, np.asarray(corr[c][0].time)).values())))}
              for c in conditions}
    return references_from_corridors({c: corr[c][0] for c in conditions}, protocol, conditions=conditions, mode=mode,
                                     channel=channel, interval=interval, common=common, cora_options=cora_options,
                                     trials=trials, n_subjects={c: corr[c][1] for c in conditions},
                                     source=str(responses.source))


def csv_header(path) -> list[str]:
    """The first non-comment row of a CSV (``#`` lines skipped), stripped; [] for an empty file.
    A missing or unreadable file is an InputError naming it."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            for row in csv.reader(fh):
                if row and not row[0].lstrip().startswith("#"):
                    return [h.strip() for h in row]
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    return []


def read_corridor_source(path) -> tuple[str, Path]:
    """What a test-data path holds: ("corridors" | "responses", file). A dataset directory must hold
    one ``corridors*.csv`` (preferred) or one ``responses*.csv``."""

    path = Path(path)
    if not path.exists():
        raise InputError(f"reference {path}: not found")
    if path.is_dir():
        for stem in ("corridors", "responses"):
            found = sorted(path.glob(f"{stem}*.csv"))
            if len(found) > 1:
                raise InputError(f"reference dataset directory {path} holds several {stem}*.csv files "
                                 f"({', '.join(f.name for f in found)}); name one file instead")
            if found:
                return read_corridor_source(found[0])
        raise InputError(f"reference dataset directory {path} holds neither corridors*.csv nor responses*.csv")
    header = csv_header(path)
    if set(dataset.CORRIDOR_COLUMNS) <= set(header):
        return "corridors", path
    if set(dataset.RESPONSE_COLUMNS) <= set(header):
        return "responses", path
    raise InputError(f"{path}: neither a corridors CSV ({', '.join(dataset.CORRIDOR_COLUMNS)}) nor a responses "
                     f"CSV ({', '.join(dataset.RESPONSE_COLUMNS)}); header is {header}")


def load_references(path, protocol, *, prefer: str = "corridors", **kwargs) -> dict[str, Reference]:
    """``{condition: Reference}`` from a corridors CSV, a responses CSV or a dataset directory.

    A directory holding both kinds uses ``prefer`` ("corridors": the published curves;
    "responses": the trials, needed by mode "trials"). Keyword arguments go to the builders.
    """

    p = Path(path)
    grid_dt = kwargs.pop("grid_dt", None)
    if p.is_dir() and prefer == "responses":
        return references_from_responses(dataset.read_responses(dataset.find_responses(p)), protocol,
                                         grid_dt=grid_dt, **kwargs)
    kind, file = read_corridor_source(p)
    if kind == "corridors":
        counts = dataset.read_corridors(file, with_counts=True)
        return references_from_corridors({c: v[0] for c, v in counts.items()}, protocol,
                                         n_subjects={c: v[1] for c, v in counts.items()}, source=str(file), **kwargs)
    return references_from_responses(dataset.read_responses(file), protocol, grid_dt=grid_dt, **kwargs)


def iso_score(reference: Reference, response):
    """ISO/TS 18571 of one simulated response (``{channel: (n_outputs,)}`` or one array) against
    the reference's mean curves: the channels' ratings combined with the channel weights."""

    if not isinstance(response, Mapping):
        response = {reference.channels[0].name: response}
    rs, w = [], []
    for ch in reference.channels:
        y = np.asarray(response[ch.name], float)[reference.i0:reference.i1]
        rs.append(iso18571(ch.mean, y, dt=reference.dt))
        w.append(ch.weight)
    if len(rs) == 1:
        return rs[0]
    w = np.asarray(w) / np.sum(w)
    return IsoRating(*(float(sum(wi * getattr(r, f) for wi, r in zip(w, rs))) for f in IsoRating._fields))


def reference_from_trace(condition: str, time, values, protocol, *, channel: str = "hand_y",
                         cora_options: CoraOptions = CoraOptions(), interval: tuple[float, float] | None = None,
                         source: str = "<memory>") -> Reference:
    """A one-trace reference (mode "mean"): ``values`` [SI] at ``time`` [s] on the protocol's
    output samples inside the trace's time range (and ``interval``)."""
    return reference_from_traces(condition, {channel: (time, values)}, protocol, cora_options=cora_options,
                                 interval=interval, source=source)


def references_from_traces(traces: Mapping, *, conditions: Sequence[str], channels: Sequence[str], protocol,
                           weights: Mapping[str, float] | None = None, source: str = "<memory>") -> dict[str, Reference]:
    """{condition: Reference} of ``channels`` of test traces ``{condition: {channel: (time, value)}}``
    (weighted by ``weights``; a :class:`jaxelbow.testdata.TestTraces` with published SDs gives
    corridor-mode references); one line naming ``source`` where a condition or a channel has no trace."""

    refs = {}
    for c in conditions:
        if c not in traces:
            raise InputError(f"{source}: no traces for condition {c!r} (has {', '.join(traces)})")
        missing = [ch for ch in channels if ch not in traces[c]]
        if missing:
            raise InputError(f"{source}: {c} has no {missing[0]} trace (has {', '.join(traces[c])}); choose other channels")
        sd = {ch: trace_sd(traces, c, ch) for ch in channels if trace_sd(traces, c, ch) is not None}
        refs[c] = reference_from_traces(c, {ch: traces[c][ch] for ch in channels}, protocol, weights=weights,
                                        source=source, sd=sd)
    return refs


def reference_from_traces(condition: str, traces: Mapping, protocol, *, weights: Mapping[str, float] | None = None,
                          cora_options: CoraOptions = CoraOptions(), interval: tuple[float, float] | None = None,
                          source: str = "<memory>", sd: Mapping[str, np.ndarray] | None = None) -> Reference:
    """A reference of one test trace per channel: ``traces`` = {channel: (time [s], values [SI])},
    weighted by ``weights`` (default equal), on the protocol's output samples inside every trace's
    time range (and ``interval``). Mode "mean"; where ``sd`` = {channel: (n,) SD} gives every channel
    a published SD (mean ± SD corridors), mode "corridors" with the inner corridor at ±1 SD and the
    outer at ±2 SD (the elbow's convention, the paper's Fig. 3)."""
    if not traces:
        raise InputError(f"reference {source}: no channels")
    sd = dict(sd or {})
    clean = {}
    for name, (time, values) in traces.items():
        t = np.asarray(time, float)
        y = np.asarray(values, float)
        if t.ndim != 1 or t.shape != y.shape or t.size < 2 or not (np.diff(t) > 0).all():
            raise InputError(f"reference {source} ({name}): time and values must be 1-D of equal length with time increasing")
        if not np.isfinite(y).all():
            raise InputError(f"reference {source} ({name}): the test trace has non-finite values")
        if name in sd:
            s = np.asarray(sd[name], float)
            if s.shape != y.shape or not np.all(np.isfinite(s)) or np.any(s < 0) or not np.any(s > 0):
                raise InputError(f"reference {source} ({name}): the SD must be finite and >= 0 at every sample, "
                                 "and > 0 somewhere")
        clean[name] = (t, y)
    unknown = [k for k in sd if k not in clean]
    if unknown:
        raise InputError(f"reference {source}: an SD for {unknown[0]!r}, which has no trace")
    if sd and len(sd) != len(clean):
        raise InputError(f"reference {source}: {', '.join(k for k in clean if k not in sd)} without an SD; give every "
                         "channel of a condition a mean ± SD corridor, or none")
    i0, i1 = _window([(float(t[0]), float(t[-1])) for t, _ in clean.values()], protocol, interval, source)
    grid = _t0(protocol) + np.arange(i0, i1) * protocol.output_dt
    w = _weights(list(clean), weights)
    chans = []
    for name, (t, y) in clean.items():
        mean = _on_grid(grid, t, y)
        corridor = None
        if name in sd:
            s = _on_grid(grid, t, sd[name])
            corridor = Corridor(grid, mean, mean - s, mean + s, mean - 2 * s, mean + 2 * s, s)
        chans.append(ChannelReference(name, w[name], mean, corridor))
    return Reference(condition, i0, i1, protocol.output_dt, tuple(chans), "corridors" if sd else "mean", cora_options,
                     None, source, _t0(protocol))
