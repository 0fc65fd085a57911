"""The model interface: what fit, sweep, population and report may ask of a model, as a type.

:class:`Model` is a :class:`typing.Protocol` (in the spirit of optax's ``GradientTransformation``):
a model is any object with these members, not a subclass of anything. The elbow
(:data:`jaxelbow.models.elbow.model.ELBOW`) and the whole-body occupant (:data:`jaxelbow.models.body.model.BODY`)
implement it, a test holds both (and a minimal third model, ``tests/test_model_interface.py``) to it,
and nothing in ``fit/`` or ``sweep/`` asks a model anything else or guesses from a quantity's name
(docs/models.md: "Add your own model").

``simulate_channels`` is jit-, vmap- and grad-compatible and returns SI; fit and sweep score its
channels against a :class:`jaxelbow.reference.Reference`. :func:`missing_members` names what an
object lacks; :func:`get_model` looks a registered model up by name.
"""

from __future__ import annotations

import importlib
import math
import re
from typing import Any, Callable, Mapping, Protocol, runtime_checkable

from .errors import InputError

__all__ = ["Model", "ModelProtocol", "PopulationDesign", "MEMBERS", "EXTREMES", "missing_members", "column_name",
           "display_unit", "get_model",
           "summary_columns", "summary_names", "MODELS"]


@runtime_checkable
class ModelProtocol(Protocol):
    """What a model's ``Protocol`` (its loads, timing and numerics) must offer the fit and sweep layers.

    Hashable (a static ``jit`` argument); SI throughout."""

    dt: float  # the integration step [s]
    output_dt: float  # spacing of the output samples [s]
    n_outputs: int  # output samples per channel
    max_latency: float  # the longest latency the delay line holds [s]


@runtime_checkable
class PopulationDesign(Protocol):
    """What a population study (:func:`jaxelbow.sweep.population.run_population`) samples and
    summarises for a model (the elbow's: :class:`jaxelbow.models.elbow.population.ElbowDesign`)."""

    #: (name, channel, how, scale) of each scalar output whose variance is shared out; how: min | max | final
    outputs: tuple
    corridor_channels: tuple  #: the channels whose predicted corridors are returned (the first: ``predicted``)
    block: Any  #: sets per simulate call (None: all at once)

    def distribution(self, opts) -> dict:
        """The anthropometry distribution of :class:`~jaxelbow.sweep.population.PopulationOptions` ``opts``."""

    def subjects(self, n: int, rng, dist) -> Any:
        """(n, n_subject_fields) draws of the model's Subject fields."""

    def controls(self, n: int, rng, opts) -> Any:
        """(n, k) draws of the control variation (standard units of the design)."""

    def params(self, condition: str, Z, protocol) -> Any:
        """The model's Params (leading axis n) of a condition under the control draws ``Z``."""


@runtime_checkable
class Model(Protocol):
    """A jaxelbow model (module docstring). Every member is required."""

    # --- identity and parameters
    name: str  #: "elbow", "body": the key of --model and of sweep files
    Params: type  #: its parameter pytree (a NamedTuple; a batch = leading axes on the leaves)
    param_names: tuple  #: Params._fields
    param_units: Mapping[str, str]  #: SI unit of each field, e.g. "N*m/rad"
    fit_params: tuple  #: the fields a fit or a sweep may vary
    default_free: tuple  #: the fit parameters the free structure frees by default
    bounds: Mapping[str, tuple]  #: physiological (lo, hi) of (at least) each fit parameter (SI)
    #: the fields that are reflex latencies read from the delay line [s]: their upper bound must stay
    #: within the protocol's ``max_latency``
    latency_params: tuple
    #: the fields that are time constants of an explicit first-order filter [s] (0 = off): a bound below
    #: the protocol's step would make the filter unstable
    time_constant_params: tuple
    # --- conditions, channels, subjects, protocol
    conditions: tuple  #: the test conditions, in their published order
    #: the source study's own CORA per condition (its simulation against its volunteers): context in
    #: tables and reports, never a comparable score; empty where the study published none
    published_cora: Mapping[str, float]
    #: True where ``preset`` gives a source study's published values (the elbow's Table 3), False where
    #: the presets are stated starting values (fit reports then call them starts, not published values)
    presets_published: bool
    channels: tuple  #: what ``simulate_channels`` returns (docs/channels.md)
    channel_units: Mapping[str, str]  #: SI unit of each channel ("m", "rad", "N")
    condition_labels: Mapping[str, str]  #: a reader's label of each condition (reports and figures)
    Subject: type  #: the anthropometry pytree
    default_subject: Any  #: the reference occupant
    Protocol: type  #: loads, timing and numerics (a :class:`ModelProtocol`)
    default_protocol: Any
    #: named fit structures: builder(model, conditions, free) -> jaxelbow.structure.Structure ("free" always exists)
    structures: Mapping[str, Callable]

    def preset(self, condition: str) -> Any:
        """The published (or stated starting) parameters of a condition."""

    def validate(self, params, protocol) -> None:
        """InputError naming the first bad value of ``params`` under ``protocol``."""

    def simulate_channels(self, params, subject, protocol, *, execution) -> dict:
        """{channel: batch + (n_outputs,)} in SI; jit-, vmap- and grad-compatible."""

    def output_times(self, protocol) -> Any:
        """(n_outputs,) output times [s]."""

    # --- a fit.json's record of what was simulated
    def fit_record(self, subject, protocol) -> dict:
        """``{"subject": {...}, "protocol": {...}}``: the JSON blocks of a fit.json that let
        :meth:`fit_setup` rebuild ``subject`` and ``protocol``."""

    def fit_setup(self, record: Mapping) -> tuple:
        """(subject, protocol) of a fit.json's ``subject`` and ``protocol`` blocks; InputError naming
        the first bad key or value."""

    # --- sweeps and populations
    subject_label: str  #: the default subject's label in sweep files and tables
    #: per-set summary columns of a sweep table: (column stem, channel, extreme, scale, unit), see
    #: :func:`summary_columns`
    summaries: tuple
    sweep_reference_kinds: tuple  #: the [reference] kinds its sweeps score against
    #: True where ``simulate_channels`` compiles itself (sweeps then call it without their own jit)
    compiles_itself: bool

    def validate_subject(self, subject) -> None:
        """InputError naming the first implausible value of a subject."""

    def subjects_table(self, path=None) -> dict:
        """{id: Subject} of a subjects file; InputError where the model has none."""

    def protocol_from_table(self, src: str, table, base_dir=None) -> Any:
        """A sweep file's ``[protocol]`` table as the model's Protocol."""

    # --- population studies
    #: what a population study samples and summarises; None: the model runs no population study
    population: PopulationDesign | None


#: every member :class:`Model` requires, in its order
MEMBERS = tuple(dict.fromkeys((*Model.__annotations__, *(n for n, v in vars(Model).items()
                                                         if callable(v) and not n.startswith("_")))))


def missing_members(model) -> list[str]:
    """The :class:`Model` members ``model`` lacks (empty: it is a model)."""
    return [name for name in MEMBERS if not hasattr(model, name)]


#: how a summary picks a channel's peak: its minimum, its maximum, or its largest magnitude (signed)
EXTREMES = ("min", "max", "absmax")

#: model name -> "module:attribute" (imported on first use)
MODELS = {"elbow": "jaxelbow.models.elbow.model:ELBOW", "body": "jaxelbow.models.body.model:BODY"}


def get_model(name: str) -> Model:
    """The model registered as ``name``."""
    if name not in MODELS:
        raise InputError(f"unknown model {name!r}; valid: {', '.join(MODELS)}")
    module, attr = MODELS[name].split(":")
    return getattr(importlib.import_module(module), attr)


def display_unit(si_unit: str) -> tuple[float, str]:
    """(scale, unit) in which a channel of SI ``si_unit`` is drawn and tabulated: m as mm, rad as
    deg, anything else as it is."""
    return {"m": (1e3, "mm"), "rad": (180.0 / math.pi, "deg")}.get(si_unit, (1.0, si_unit))


def column_name(name: str, unit: str) -> str:
    """A file column with its SI unit in the name: ("kp", "N*m/(rad*s)") -> "kp_N_m_per_rad_s".

    Dimensionless ("-" or "") adds nothing.
    """
    if unit in ("", "-"):
        return name
    u = unit.replace("/", "_per_").replace("*", "_")
    u = re.sub(r"[()\s]", "", u)
    return f"{name}_{re.sub('_+', '_', u).strip('_')}"


def summary_names(summaries) -> list[tuple[str, str, str]]:
    """(peak column, peak-time column, final column) of each summary (stem, channel, extreme, scale,
    unit): ``{stem}_peak_{unit}``, ``{stem}_peak_time_ms``, ``{stem}_final_{unit}``; an empty stem
    drops its prefix (the elbow's ``peak_mm``, ``peak_time_ms``, ``final_mm``)."""
    out = []
    for stem, _, _, _, unit in summaries:
        pre = f"{stem}_" if stem else ""
        out.append((f"{pre}peak_{unit}", f"{pre}peak_time_ms", f"{pre}final_{unit}"))
    return out


def summary_columns(summaries, channels: dict):
    """Per-set summaries of simulated channels (jnp, traceable): ``(values, peak_index, finite)``.

    ``values``: {peak column: peak, final column: last sample}, each channel scaled by its summary's
    ``scale`` (SI -> the column's unit); ``peak_index``: {peak-time column: output sample of the peak};
    ``finite``: whether every sample of every summarised channel is finite. A non-finite set's
    values are computed on zeros (the caller masks them).
    """
    import jax.numpy as jnp  # deferred: importing the interface must not import JAX (fast --help)

    scaled = {i: channels[ch] * scale for i, (_, ch, _, scale, _) in enumerate(summaries)}
    finite = None
    for y in scaled.values():
        f = jnp.all(jnp.isfinite(y), axis=-1)
        finite = f if finite is None else finite & f
    values, index = {}, {}
    for i, ((_, _, extreme, _, _), (peak, when, final)) in enumerate(zip(summaries, summary_names(summaries))):
        if extreme not in EXTREMES:
            raise InputError(f"summary {summaries[i]!r}: extreme {extreme!r}; valid: {', '.join(EXTREMES)}")
        safe = jnp.where(finite[..., None], scaled[i], 0.0)
        k = {"min": jnp.argmin(safe, axis=-1), "max": jnp.argmax(safe, axis=-1),
             "absmax": jnp.argmax(jnp.abs(safe), axis=-1)}[extreme]
        values[peak] = (jnp.min(safe, axis=-1) if extreme == "min" else jnp.max(safe, axis=-1) if extreme == "max"
                        else jnp.take_along_axis(safe, k[..., None], axis=-1)[..., 0])
        index[when] = k
        values[final] = safe[..., -1]
    return values, index, finite
