"""jaxelbow: the active elbow joint of Han & Choi (2016) as a batched, differentiable JAX simulator.

Pipeline: anthropometry → parameters → protocol → dynamics → simulate → metrics → fit / sweep / population.
The elbow's own stages live in :mod:`jaxelbow.models.elbow`; the shared layers (control, integrate,
execution, reference, metrics, fit, sweep, dataset, CLI) at the top.

The public names below are loaded lazily (PEP 562): ``import jaxelbow`` imports neither JAX nor
the simulator until one of them is first used, so ``jaxelbow --help`` stays fast.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import TYPE_CHECKING

__version__ = "0.1.0"

#: public name -> submodule that defines it
_EXPORTS: dict[str, str] = {
    **dict.fromkeys(
        ("AVERAGE_SUBJECT", "ArmSegments", "Subject", "arm_segments", "load_subjects", "subject_from_body_mass"),
        "models.elbow.anthropometry",
    ),
    **dict.fromkeys(("Plant", "ElbowState", "build_plant"), "models.elbow.dynamics"),
    "InputError": "errors",
    **dict.fromkeys(("PARAM_NAMES", "PARAM_UNITS", "ElbowParams", "replace_params"), "models.elbow.params"),
    **dict.fromkeys(("BOUNDS", "CONDITIONS", "PRESETS", "preset"), "models.elbow.presets"),
    "Protocol": "models.elbow.protocol",
    **dict.fromkeys(("SAVE", "Summary", "Trajectory", "simulate", "summarize_trajectory"), "models.elbow.rollout"),
    "Execution": "execution",
}

__all__ = ["AVERAGE_SUBJECT", "ArmSegments", "BOUNDS", "CONDITIONS", "ElbowParams", "ElbowState",
    "Execution", "InputError", "PARAM_NAMES", "PARAM_UNITS", "PRESETS", "Plant", "Protocol", "SAVE",
    "Subject", "Summary", "Trajectory", "arm_segments", "build_plant", "load_subjects", "preset",
    "replace_params", "simulate", "subject_from_body_mass", "summarize_trajectory"]
assert set(__all__) == set(_EXPORTS)  # one list, checked against the export table


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is not None:
        value = getattr(importlib.import_module(f".{module}", __name__), name)
        globals()[name] = value  # cached: later look-ups do not come here
        return value
    if not name.startswith("__") and importlib.util.find_spec(f"{__name__}.{name}") is not None:
        # a submodule (``je.metrics``, ``je.elbow``): attribute access imports it
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # static analysers and IDEs see the eager imports
    from .models.elbow.anthropometry import AVERAGE_SUBJECT, ArmSegments, Subject, arm_segments, load_subjects, subject_from_body_mass
    from .models.elbow.dynamics import ElbowState, Plant, build_plant
    from .models.elbow.params import PARAM_NAMES, PARAM_UNITS, ElbowParams, replace_params
    from .models.elbow.presets import BOUNDS, CONDITIONS, PRESETS, preset
    from .models.elbow.protocol import Protocol
    from .models.elbow.rollout import SAVE, Summary, Trajectory, simulate, summarize_trajectory
    from .errors import InputError
    from .execution import Execution
