"""Active joint parameters as a pytree (docs/model.md §4).

:class:`ElbowParams` is a NamedTuple, so a batch of parameter sets is the same type with a leading
axis on its leaves, and ``jax.vmap`` / ``jax.grad`` see through it. Units are SI.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ...errors import InputError

__all__ = ["ElbowParams", "PARAM_NAMES", "PARAM_UNITS", "PARAM_DESCRIPTIONS", "replace_params", "validate_params"]


class ElbowParams(NamedTuple):
    """Passive K-joint and PID torque actuator parameters (SI).

    k: passive stiffness [N·m/rad]
    c_ext: damping in extension, ω < 0 (the perturbation direction) [N·m·s/rad]
    c_flex: damping in flexion, ω > 0 (the recovery direction) [N·m·s/rad]
    kp: proportional gain [N·m/rad]
    ki: integral gain [N·m/(rad·s)]
    kd: derivative gain [N·m·s/rad]
    latency: reflex latency δ of the controller input [s]; 0 means no delay at all
    activation_tau: first-order activation time constant on the controller output [s]; 0 = off
    tau_max: saturation of the active torque |τ_a| ≤ tau_max [N·m]; inf = off
    """

    k: Any
    c_ext: Any
    c_flex: Any
    kp: Any
    ki: Any
    kd: Any
    latency: Any
    activation_tau: Any = 0.0
    tau_max: Any = math.inf


PARAM_NAMES: tuple[str, ...] = ElbowParams._fields

PARAM_UNITS = {
    "k": "N*m/rad",
    "c_ext": "N*m*s/rad",
    "c_flex": "N*m*s/rad",
    "kp": "N*m/rad",
    "ki": "N*m/(rad*s)",
    "kd": "N*m*s/rad",
    "latency": "s",
    "activation_tau": "s",
    "tau_max": "N*m",
}

PARAM_DESCRIPTIONS = {
    "k": "passive stiffness",
    "c_ext": "passive damping, extension",
    "c_flex": "passive damping, flexion",
    "kp": "proportional gain",
    "ki": "integral gain",
    "kd": "derivative gain",
    "latency": "reflex latency",
    "activation_tau": "activation time constant",
    "tau_max": "active torque limit",
}


def replace_params(params: ElbowParams, **changes: Any) -> ElbowParams:
    """``params`` with some fields replaced; unknown names raise InputError listing the valid ones."""
    unknown = [k for k in changes if k not in PARAM_NAMES]
    if unknown:
        raise InputError(f"unknown parameter {unknown[0]!r}; valid names: {', '.join(PARAM_NAMES)}")
    return params._replace(**changes)


def validate_params(params: ElbowParams, *, max_latency: float | None = None, dt: float | None = None) -> None:
    """Raise InputError naming the first bad value: non-finite, negative, or latency too long.

    ``tau_max`` may be +inf (no saturation) but must be > 0. Works on scalars and batches of
    concrete values; traced values are not checked (the jitted core assumes valid input).
    """
    for name in PARAM_NAMES:
        a = np.asarray(getattr(params, name), dtype=float)
        if name == "tau_max":
            bad = np.isnan(a) | (a <= 0)
            rule = "must be > 0 (inf for no limit)"
        else:
            bad = ~np.isfinite(a) | (a < 0)
            rule = "must be finite and >= 0"
        if bad.any():
            idx = np.argwhere(bad)[0] if a.ndim else ()
            where = f" (batch index {tuple(int(i) for i in idx)})" if a.ndim else ""
            raise InputError(f"parameter {name}={float(a[tuple(idx)])!r}{where} {rule}")
    if dt is not None:
        tau = np.asarray(params.activation_tau, dtype=float)
        bad = (tau > 0) & (tau < dt)
        if bad.any():
            raise InputError(f"parameter activation_tau={float(tau[bad].ravel()[0])!r} s must be 0 (off) or >= the step dt={dt!r} s")
    if max_latency is not None:
        lat = np.asarray(params.latency, dtype=float)
        if (lat > max_latency + 1e-12).any():
            raise InputError(
                f"parameter latency={float(lat.max())!r} s exceeds the protocol's max_latency={max_latency!r} s "
                "(the delay buffer length; raise it: --protocol max_latency=S on the command line, "
                "Protocol(max_latency=S) in Python)"
            )
