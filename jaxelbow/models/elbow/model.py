"""The elbow as a :class:`jaxelbow.model.Model`: what fit, sweep and population see of it.

One channel, ``hand_y``: the vertical displacement of the hand grip point [m], up positive,
downward negative (docs/channels.md).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Mapping

from ..._io import number_value
from ...errors import InputError
from ...execution import DEFAULT_EXECUTION, Execution
from .anthropometry import AVERAGE_SUBJECT, Subject, load_subjects, validate_subject
from .params import PARAM_UNITS, ElbowParams, validate_params
from .population import ElbowDesign
from .presets import BOUNDS, CONDITION_LABELS, CONDITIONS, PAPER_CORA, preset
from .protocol import Protocol
from .rollout import output_times, simulate
from .structure import paper_activation_structure, paper_kd_structure, paper_structure

__all__ = ["ElbowModel", "ELBOW", "FIT_PARAMS"]

#: The joint parameters a fit or a sweep may vary (docs/model.md §4).
FIT_PARAMS = ("k", "c_ext", "c_flex", "kp", "ki", "kd", "latency")


def _structures():
    return {"paper": paper_structure, "paper+kd": paper_kd_structure, "paper+activation": paper_activation_structure}


@dataclass(frozen=True)
class ElbowModel:
    name: str = "elbow"
    Params: type = ElbowParams
    param_names: tuple = ElbowParams._fields
    param_units: Mapping[str, str] = field(default_factory=lambda: dict(PARAM_UNITS))
    fit_params: tuple = FIT_PARAMS
    default_free: tuple = ("k", "c_ext", "c_flex", "kp", "ki", "latency")  # K_d insensitive (paper)
    bounds: Mapping[str, tuple] = field(default_factory=lambda: dict(BOUNDS))
    latency_params: tuple = ("latency",)
    time_constant_params: tuple = ("activation_tau",)
    conditions: tuple = CONDITIONS
    published_cora: Mapping[str, float] = field(default_factory=lambda: dict(PAPER_CORA))  # the paper's Table 3
    presets_published: bool = True  # Table 3
    channels: tuple = ("hand_y",)
    channel_units: Mapping[str, str] = field(default_factory=lambda: {"hand_y": "m"})
    condition_labels: Mapping[str, str] = field(default_factory=lambda: dict(CONDITION_LABELS))
    Subject: type = Subject
    default_subject: Subject = AVERAGE_SUBJECT
    Protocol: type = Protocol
    default_protocol: Protocol = Protocol()

    @property
    def structures(self):
        return _structures()

    def preset(self, condition: str) -> ElbowParams:
        return preset(condition)

    def validate(self, params: ElbowParams, protocol: Protocol) -> None:
        validate_params(params, max_latency=protocol.max_latency, dt=protocol.dt)

    def simulate_channels(self, params, subject=AVERAGE_SUBJECT, protocol: Protocol = Protocol(), *,
                          execution: Execution = DEFAULT_EXECUTION) -> dict:
        return {"hand_y": simulate(params, subject, protocol, save="hand", execution=execution)}

    # --- what sweeps need besides the core interface (jaxelbow.model)
    subject_label: str = "average"  #: the default subject's label in sweep files and tables
    #: per-set summary columns of a sweep table: (column stem, channel, extreme, scale, unit), see
    #: jaxelbow.model.summary_columns; the elbow's peak is the lowest hand position (largest drop)
    summaries: tuple = (("", "hand_y", "min", 1e3, "mm"),)
    #: sweeps are scored against corridors or a responses dataset ([reference] kind)
    sweep_reference_kinds: tuple = ("corridors", "dataset")
    #: simulate_channels is traced inside the caller's jit (sweeps wrap it in their own)
    compiles_itself: bool = False
    #: population studies: subjects and control variation (jaxelbow.models.elbow.population)
    population: ElbowDesign = field(default_factory=ElbowDesign)

    def validate_subject(self, subject) -> None:
        validate_subject(subject)

    def subjects_table(self, path=None) -> dict:
        """{id: Subject} of a subjects file (default data/subjects.csv)."""

        return load_subjects(path)

    def protocol_from_table(self, src: str, table, base_dir=None) -> Protocol:
        """The ``[protocol]`` table of a sweep file: any :class:`Protocol` field (SI)."""

        if table is None:
            return Protocol()
        if not isinstance(table, dict):
            raise InputError(f"{src}: [protocol] must be a table")
        bad = sorted(set(table) - set(Protocol.__dataclass_fields__))
        if bad:
            raise InputError(f"{src}: [protocol]: unknown key {bad[0]!r}; valid: {', '.join(sorted(Protocol.__dataclass_fields__))}")
        vals = {k: (v if k == "jerk_mode" else number_value(f"{src}: protocol {k}", v)) for k, v in table.items()}
        return Protocol(**vals)

    def fit_record(self, subject: Subject, protocol: Protocol) -> dict:
        return {"subject": {"height_m": float(subject.height_m), "forearm_hand_kg": float(subject.forearm_hand_kg)},
                "protocol": dataclasses.asdict(protocol)}

    def fit_setup(self, record: Mapping) -> tuple:
        try:
            protocol = Protocol(**record["protocol"])
            subject = Subject(**{k: float(v) for k, v in record["subject"].items()})
        except (TypeError, ValueError, AttributeError, KeyError) as exc:
            raise InputError(f"protocol or subject block is malformed ({exc})") from None
        validate_subject(subject)
        return subject, protocol

    def output_times(self, protocol: Protocol):
        return output_times(protocol)


ELBOW = ElbowModel()
