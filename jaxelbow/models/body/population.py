"""The whole body's population design (:class:`BodyDesign`, the model's ``population``), for
:func:`jaxelbow.sweep.population.run_population`.

Anthropometry X = (stature, body mass, sex), stature and body mass Normal and independent,
truncated to the body's plausible ranges (1.40–2.10 m, 35–150 kg), by default Table 1's stature and
weight (sample SDs of ``data/subjects.csv``: the study's five men), sex female with probability
``female_share`` (default 0: the study's subjects were men); control Z per joint group,
independent: kp and ki × exp(N(0, cv)) each, latency + N(0, latency_sd) clipped to [0,
max_latency], and the passive damping scale × exp(N(0, cv)). Outputs: peak forward head and T1
excursion [mm] and peak forward head flexion [deg]; predicted corridors of head_x, t1_x and head_pitch.
"""

from __future__ import annotations

import numpy as np

from ..elbow.population import table1_distribution
from ...errors import InputError
from ...sampling import truncated_normal
from .anthropometry import _HEIGHT_RANGE_M, _MASS_RANGE_KG
from .controller import GROUPS, BodyParams, body_preset

__all__ = ["BodyDesign"]


class BodyDesign:
    """The whole body's population (module docstring)."""

    outputs = (("head_x_peak_mm", "head_x", "max", 1e3), ("t1_x_peak_mm", "t1_x", "max", 1e3),
               ("head_pitch_peak_deg", "head_pitch", "max", 180 / np.pi))
    corridor_channels = ("head_x", "t1_x", "head_pitch")
    block = 128

    def distribution(self, opts) -> dict:
        if opts.forearm_hand_kg is not None:
            raise InputError("the body population samples body mass (body_mass_kg), not the forearm+hand mass")
        dist = table1_distribution()
        return {"height_m": opts.height_m or dist["height_m"], "body_mass_kg": opts.body_mass_kg or dist["body_mass_kg"],
                "female_share": opts.female_share}

    def subjects(self, n, rng, dist) -> np.ndarray:
        return np.column_stack([truncated_normal(rng, *dist["height_m"], *_HEIGHT_RANGE_M, n),
                                truncated_normal(rng, *dist["body_mass_kg"], *_MASS_RANGE_KG, n),
                                (rng.random(n) < dist["female_share"]).astype(float)])

    def controls(self, n, rng, opts) -> np.ndarray:
        """(n, 3 G + 1): log-factors of kp and ki per group, the damping scale's, latency offsets per group."""
        g = len(GROUPS)
        return np.column_stack([rng.normal(0.0, opts.cv, (n, 2 * g + 1)), rng.normal(0.0, opts.latency_sd, (n, g))])

    def params(self, condition, Z, protocol) -> BodyParams:
        p = body_preset(condition)
        g = len(GROUPS)
        leaves = {f: np.full(len(Z), float(getattr(p, f))) for f in BodyParams._fields}
        for j, grp in enumerate(GROUPS):
            leaves[f"kp_{grp}"] = leaves[f"kp_{grp}"] * np.exp(Z[:, j])
            leaves[f"ki_{grp}"] = leaves[f"ki_{grp}"] * np.exp(Z[:, g + j])
            leaves[f"latency_{grp}"] = np.clip(leaves[f"latency_{grp}"] + Z[:, 2 * g + 1 + j], 0.0, protocol.max_latency)
        leaves["damping_scale"] = leaves["damping_scale"] * np.exp(Z[:, 2 * g])
        return BodyParams(**{k: v.astype(np.float32) for k, v in leaves.items()})
