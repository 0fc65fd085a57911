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
"""

from __future__ import annotations

import re

from .errors import InputError

__all__ = ["REQUIRED", "check_model", "column_name", "get_model", "MODELS"]

REQUIRED = ("name", "Params", "param_names", "param_units", "fit_params", "bounds", "conditions", "channels",
            "Subject", "default_subject", "Protocol", "default_protocol", "structures", "preset", "validate",
            "simulate_channels", "output_times")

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
