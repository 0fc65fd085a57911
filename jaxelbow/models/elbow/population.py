"""The elbow's population design (:class:`ElbowDesign`, the model's ``population``): what a
population study (:func:`jaxelbow.sweep.population.run_population`) samples and summarises.

Subjects (choice, stated): stature H ~ Normal(mean, SD) and forearm+hand mass m_fh ~ Normal(mean,
SD), independent, both truncated to the plausible ranges of ``validate_subject``; the default mean
and SD are the sample statistics (n − 1) of ``data/subjects.csv``: 172 ± 5.1 cm, 1.714 ± 0.118 kg (Table 1
prints 4.6 cm and 0.11 kg, the n-denominator SDs of the same five subjects).
m_fh is sampled directly rather than via ``subject_from_body_mass`` (0.0223 · body mass), because
Table 1 gives m_fh itself (GEBOD) and 0.0223 · 72.8 kg = 1.62 kg would not reproduce its mean.
H and m_fh are drawn independently: five subjects cannot estimate their correlation.

Control parameters, per condition around its preset (docs/model.md §5): kp, ki, c_ext multiplied by
independent log-normal factors exp(N(0, cv)); latency = preset + N(0, latency_sd) clipped at 0;
the others stay at the preset. Outputs: the peak hand drop and the final displacement [mm];
predicted corridors of hand_y.
"""

from __future__ import annotations

import numpy as np

from ..._io import finite_number, read_csv_table
from ...resources import subjects_csv
from ...sampling import truncated_normal
from .anthropometry import FOREARM_HAND_PER_BODY_MASS, load_subjects
from .params import ElbowParams
from .presets import preset

__all__ = ["ElbowDesign", "VARIED", "table1_distribution", "sample_subjects", "sample_controls"]

#: the control parameters varied by a log-normal factor
VARIED = ("kp", "ki", "c_ext")


def table1_distribution(path=None) -> dict:
    """Mean and sample SD (n − 1) of stature [m], m_fh [kg] and body weight [kg] over the subjects file."""
    subs = load_subjects(path)
    h = np.array([s.height_m for s in subs.values()])
    m = np.array([s.forearm_hand_kg for s in subs.values()])
    path = path or subjects_csv()
    header, rows = read_csv_table(path, ("weight_kg",), empty="no subjects")
    col = header.index("weight_kg")
    w = np.array([finite_number(f"{path}:{n}", "weight_kg", cells[col]) for n, cells in rows])
    return {"height_m": (float(h.mean()), float(h.std(ddof=1))),
            "forearm_hand_kg": (float(m.mean()), float(m.std(ddof=1))),
            "body_mass_kg": (float(w.mean()), float(w.std(ddof=1)))}


def sample_subjects(n: int, rng, height, mass) -> np.ndarray:
    """(n, 2): stature [m] ~ N(*height), m_fh [kg] ~ N(*mass), truncated (module docstring)."""
    return np.column_stack([truncated_normal(rng, *height, 0.5, 2.5, n), truncated_normal(rng, *mass, 0.1, 10.0, n)])


def sample_controls(n: int, rng, cv: float, latency_sd: float) -> np.ndarray:
    """(n, 4): log-factors of kp, ki, c_ext and the latency offset [s]."""
    return np.column_stack([rng.normal(0.0, cv, (n, 3)), rng.normal(0.0, latency_sd, n)])


class ElbowDesign:
    """The elbow's population (module docstring): what is sampled, how it becomes parameters, what is
    summarised."""

    #: (name, channel, how) of each scalar output whose variance is shared out; how: min | max | final
    outputs = (("peak_mm", "hand_y", "min", 1e3), ("final_mm", "hand_y", "final", 1e3))
    corridor_channels = ("hand_y",)
    block = None  #: sets per simulate call (None: all 3 N at once)

    def distribution(self, opts) -> dict:
        dist = table1_distribution()
        height = opts.height_m or dist["height_m"]
        if opts.body_mass_kg is not None:  # m_fh = 0.0223 · body mass: a normal body mass gives a normal m_fh
            fh = FOREARM_HAND_PER_BODY_MASS
            mass = (fh * opts.body_mass_kg[0], fh * opts.body_mass_kg[1])
        else:
            mass = opts.forearm_hand_kg or dist["forearm_hand_kg"]
        return {"height_m": height, "forearm_hand_kg": mass, "body_mass_kg": opts.body_mass_kg}

    def subjects(self, n, rng, dist) -> np.ndarray:
        return sample_subjects(n, rng, dist["height_m"], dist["forearm_hand_kg"])

    def controls(self, n, rng, opts) -> np.ndarray:
        return sample_controls(n, rng, opts.cv, opts.latency_sd)

    def params(self, condition, Z, protocol) -> ElbowParams:
        p = preset(condition)
        leaves = {f: np.full(len(Z), float(getattr(p, f))) for f in ElbowParams._fields}
        for j, f in enumerate(VARIED):
            leaves[f] = leaves[f] * np.exp(Z[:, j])
        leaves["latency"] = np.clip(leaves["latency"] + Z[:, 3], 0.0, None)
        return ElbowParams(**{k: v.astype(np.float32) for k, v in leaves.items()})
