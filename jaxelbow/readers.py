"""One entry for the elbow's test responses, whatever their file format: a responses CSV (or a folder
holding one, :mod:`jaxelbow.dataset`) or a folder of ISO-MME tests (:mod:`jaxelbow.isomme`).

The command line (``--data``, ``--reference``, ``--test``) and the HTML report (which reads the data
of a ``fit.json`` as the fit read them) both call :func:`load_responses`.
"""

from __future__ import annotations

from pathlib import Path

from . import dataset, isomme
from .errors import InputError

__all__ = ["ISOMME_OPTIONS", "load_responses", "refuse_isomme_options"]

#: the reading options that apply only to ISO-MME tests, and their command-line names
ISOMME_OPTIONS = {"mapping": "--mapping", "channel": "--channel", "cfc": "--cfc", "t0": "--t0", "point": "--point"}


def refuse_isomme_options(path, what: str = "--data", *, mapping=None, channel=None, cfc=None, t0=None,
                          point: str = "grip") -> None:
    """One line if an ISO-MME reading option was given for data that are not ISO-MME tests."""
    given = [ISOMME_OPTIONS[k] for k, v in (("mapping", mapping), ("channel", channel), ("cfc", cfc), ("t0", t0),
                                             ("point", None if point == "grip" else point)) if v is not None]
    if given:
        raise InputError(f"{given[0]} applies to a folder of ISO-MME tests; {what} {path} is not one")


def load_responses(path, what: str = "--data", *, mapping=None, channel=None, cfc=None, t0=None,
                   point: str = "grip"):
    """``(source path, ResponseSet)`` from a responses CSV, a folder holding one, or a folder of ISO-MME
    tests (then ``mapping``, ``channel``, ``point`` (grip or wrist), ``t0`` and ``cfc`` apply); ISO-MME
    options given for a CSV are refused in one line naming ``what``."""
    p = Path(path)
    if p.is_file() and p.suffix.lower() == ".mme":
        p = p.parent  # one test: its folder
    if p.is_dir() and isomme.is_isomme(p):
        if point not in ("grip", "wrist"):
            raise InputError(f"--point {point!r}; valid: grip, wrist")
        from .elbow.anthropometry import AVERAGE_SUBJECT, arm_segments

        seg = arm_segments(AVERAGE_SUBJECT)  # r_h / L_f is the same for every stature (de Leva ratios)
        scale = float(seg.grip / seg.forearm_length) if point == "wrist" else 1.0
        responses = isomme.responses_from_isomme(p, mapping=mapping, channel=channel, t0=t0 or 0.0, cfc=cfc,
                                                 scale=scale)
        return p, responses
    refuse_isomme_options(path, what, mapping=mapping, channel=channel, cfc=cfc, t0=t0, point=point)
    src = dataset.find_responses(path, what)
    return src, dataset.read_responses(src)
