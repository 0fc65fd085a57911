"""The model interface: what fit, sweep and population need of a model, and nothing more.

A model is an object with these attributes (the elbow's is :data:`jaxelbow.elbow.model.ELBOW`; the
whole-body occupant implements the same)::

    name: str                          # "elbow", "body": the key of --model and of sweep files
    Params: type                       # its parameter pytree (a NamedTuple; a batch = leading axes)
    param_names: tuple[str, ...]       # Params._fields
    param_units: Mapping[str, str]     # SI unit of each field, e.g. "N*m/rad"
    fit_params: tuple[str, ...]        # the fields a fit or a sweep may vary
    bounds: Mapping[str, (lo, hi)]     # physiological range of each fit parameter (SI)
    conditions: tuple[str, ...]        # the test conditions, in their published order
    channels: tuple[str, ...]          # what simulate_channels returns (docs/channels.md)
    Subject: type; default_subject     # the anthropometry pytree and the reference occupant
    Protocol: type; default_protocol   # loads, timing and numerics (hashable: static under jit)
    structures: Mapping[str, builder]  # named fit structures: builder(model, conditions, free) -> Structure
    default_free: tuple[str, ...]      # (optional) the fit parameters the free structure frees by default

    preset(condition) -> Params                       # the published parameters of a condition
    validate(params, protocol) -> None                # InputError naming the first bad value
    simulate_channels(params, subject, protocol, *, execution) -> {channel: (*batch, n_outputs)}
    output_times(protocol) -> (n_outputs,) [s]

``simulate_channels`` is jit-, vmap- and grad-compatible and returns SI; fit and sweep score its
channels against a :class:`jaxelbow.reference.Reference`. A model is a plain object, not a
subclass: :func:`check_model` tells what is missing.

Sweeps (jaxelbow.sweep) need these too (:data:`SWEEP_REQUIRED`)::

    subject_label: str                 # the default subject's label in sweep files ("average")
    summaries: tuple                   # (column stem, channel, extreme, scale, unit): :func:`summary_columns`
    validate_subject(subject) -> None  # InputError naming the first implausible value
    protocol_from_table(src, table, base_dir) -> Protocol   # a sweep file's [protocol] table
    subjects_table(path) -> {id: Subject}                   # (optional) a subjects file's subjects
    sweep_reference_kinds: tuple       # (optional, default ("corridors", "dataset")) the [reference] kinds its sweeps score against
    compiles_itself: bool              # (optional, default False) simulate_channels is jitted inside: sweeps
                                       # call it without their own jit
"""

from __future__ import annotations

import re

from .errors import InputError

__all__ = ["REQUIRED", "SWEEP_REQUIRED", "EXTREMES", "check_model", "column_name", "get_model", "summary_columns",
           "summary_names", "MODELS"]

REQUIRED = ("name", "Params", "param_names", "param_units", "fit_params", "bounds", "conditions", "channels",
            "Subject", "default_subject", "Protocol", "default_protocol", "structures", "preset", "validate",
            "simulate_channels", "output_times")

SWEEP_REQUIRED = ("subject_label", "summaries", "validate_subject", "protocol_from_table")

#: how a summary picks a channel's peak: its minimum, its maximum, or its largest magnitude (signed)
EXTREMES = ("min", "max", "absmax")

#: model name -> "module:attribute" (imported on first use)
MODELS = {"elbow": "jaxelbow.elbow.model:ELBOW", "body": "jaxelbow.body.model:BODY"}


def check_model(model) -> None:
    missing = [a for a in REQUIRED if not hasattr(model, a)]
    if missing:
        raise InputError(f"{type(model).__name__} is not a jaxelbow model: it lacks {', '.join(missing)}")


def get_model(name: str):
    """The model registered as ``name``."""
    if name not in MODELS:
        raise InputError(f"unknown model {name!r}; valid: {', '.join(MODELS)}")
    import importlib

    module, attr = MODELS[name].split(":")
    return getattr(importlib.import_module(module), attr)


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
    import jax.numpy as jnp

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
