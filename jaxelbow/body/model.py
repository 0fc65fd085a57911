"""The whole-body occupant as a :mod:`jaxelbow.model`: what fit, sweep and population see of it.

Channels (SI, SAE J211 vehicle frame, relative to the vehicle and to the record's start; docs/channels.md):

| channel | what | unit |
|---|---|---|
| ``head_x``, ``t1_x``, ``chest_x``, ``pelvis_x`` | forward displacement of head CoG, T1, upper sternum, H-point | m |
| ``head_y``, ``t1_y`` | lateral displacement (to the right) of head CoG and T1 | m |
| ``head_pitch``, ``torso_pitch`` | forward flexion in space of head and thorax | rad |
| ``belt_force`` | total belt tension | N |

Conditions: :data:`jaxelbow.body.controller.BODY_CONDITIONS`. Fit parameters: every field of
:class:`~jaxelbow.body.controller.BodyParams`, with the bounds :data:`BODY_BOUNDS` (choices: wide
physiological ranges around the presets). Fits and sweeps run with the standard belt (the record
starts at t = 0); a pre-tensioned belt's record starts earlier and is refused there for now.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import jax.numpy as jnp

from ..errors import InputError
from ..execution import DEFAULT_EXECUTION, Execution
from .anthropometry import DEFAULT_BODY_SUBJECT, BodySubject
from .controller import BODY_CONDITIONS, BODY_PARAM_UNITS, GROUPS, BodyParams, body_preset
from .rollout import BodyProtocol

__all__ = ["BodyModel", "BODY", "BODY_CHANNELS", "BODY_BOUNDS"]

#: The channels of :meth:`BodyModel.simulate_channels`, in order (module docstring).
BODY_CHANNELS = ("head_x", "t1_x", "chest_x", "pelvis_x", "head_y", "t1_y", "head_pitch", "torso_pitch", "belt_force")


def _bounds() -> dict:
    """Fit and sweep ranges (choice): gains 0 to 2× the braced preset (braced = relaxed / 0.35), latencies
    0–150 ms, in-space weights 0–3, passive scales 0.2–10."""
    braced = body_preset("braced_unaware")
    b = {}
    for g in GROUPS:
        for k in ("kp", "ki"):
            b[f"{k}_{g}"] = (0.0, 2.0 * float(getattr(braced, f"{k}_{g}")))
        b[f"kd_{g}"] = (0.0, 0.1 * 2.0 * float(getattr(braced, f"kp_{g}")))
        b[f"latency_{g}"] = (0.0, 0.15)
    b.update(w_head=(0.0, 3.0), w_torso=(0.0, 3.0), stiffness_scale=(0.2, 10.0), damping_scale=(0.2, 10.0))
    return b


#: (lo, hi) of each fit parameter (SI): :func:`_bounds`.
BODY_BOUNDS = _bounds()


def _channels(outs) -> dict:
    pts, head, torso, _, _, belt = outs[:6]
    return {"head_x": pts[..., 0, 0], "t1_x": pts[..., 1, 0], "chest_x": pts[..., 2, 0], "pelvis_x": pts[..., 3, 0],
            "head_y": pts[..., 0, 1], "t1_y": pts[..., 1, 1], "head_pitch": -head[..., 1], "torso_pitch": -torso[..., 1],
            "belt_force": belt}


@dataclass(frozen=True)
class BodyModel:
    name: str = "body"
    Params: type = BodyParams
    param_names: tuple = BodyParams._fields
    param_units: Mapping[str, str] = field(default_factory=lambda: dict(BODY_PARAM_UNITS))
    fit_params: tuple = BodyParams._fields
    #: what ``--free`` frees by default: the neck's and spine's gains and latencies (what head and
    #: T1 motion in braking are most sensitive to)
    default_free: tuple = ("kp_neck", "latency_neck", "kp_spine", "latency_spine")
    bounds: Mapping[str, tuple] = field(default_factory=lambda: dict(BODY_BOUNDS))
    conditions: tuple = BODY_CONDITIONS
    channels: tuple = BODY_CHANNELS
    Subject: type = BodySubject
    default_subject: BodySubject = DEFAULT_BODY_SUBJECT
    Protocol: type = BodyProtocol
    default_protocol: BodyProtocol = BodyProtocol()

    @property
    def structures(self):
        return {}

    def preset(self, condition: str) -> BodyParams:
        return body_preset(condition)

    def validate(self, params: BodyParams, protocol: BodyProtocol) -> None:
        from .rollout import _validate

        if not isinstance(protocol, BodyProtocol):
            raise InputError(f"protocol must be a BodyProtocol, got {type(protocol).__name__}")
        if protocol.t_start != 0 or protocol.keep_settling:
            raise InputError("fits and sweeps of the body take records that start at t = 0 (standard belt, "
                             "keep_settling off); a pre-tensioned belt is not supported there yet")
        _validate(params, protocol)

    def simulate_channels(self, params, subject=DEFAULT_BODY_SUBJECT, protocol: BodyProtocol = BodyProtocol(), *,
                          execution: Execution = DEFAULT_EXECUTION) -> dict:
        """{channel: batch + (n_outputs,)}: jit-, vmap- and grad-compatible (no host checks here:
        :meth:`validate` does them); any number of leading batch axes. ``execution`` is not used yet
        (the whole batch is one vmap)."""
        from .passive import load_passive
        from .rollout import _compiled, plant_for

        plant = plant_for(subject, protocol.occupant)
        passive = load_passive(order=plant.dofs)
        leaves = [jnp.asarray(x) for x in params]
        shape = jnp.broadcast_shapes(*(x.shape for x in leaves))
        flat = BodyParams(*(jnp.broadcast_to(x, shape).reshape(-1) for x in leaves))
        run = _compiled(plant, protocol, True)
        outs = run(flat, passive, plant.mjx_model)
        return {k: v.reshape(shape + v.shape[1:]) for k, v in _channels(outs).items()}

    def output_times(self, protocol: BodyProtocol):
        return jnp.asarray(protocol.times())


BODY = BodyModel()
