"""Argument helpers shared by the subcommands (parsing ``KEY=VALUE``, subjects, protocol)."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from ...errors import InputError

__all__ = ["check_input_paths", "add_body_subject_args", "body_subject_from_args", "grid_decimals", "param_units_help", "protocol_units_help", "check_output_path", "check_output_dir", "check_figure_path", "parse_assignments", "add_subject_args", "subject_from_args", "add_protocol_args", "protocol_from_args", "add_isomme_args", "refuse_isomme_options", "load_responses", "reader_options", "check_isomme_dir"]


def parse_assignments(items: list[str] | None, what: str) -> dict[str, float | str]:
    """``["kp=60", "latency=0.04"]`` -> ``{"kp": 60.0, "latency": 0.04}``; names checked by the caller."""
    out: dict[str, float | str] = {}
    for item in items or []:
        if "=" not in item:
            raise InputError(f"{what} {item!r} must look like NAME=VALUE")
        key, _, raw = item.partition("=")
        key = key.strip()
        try:
            value: float | str = float(raw)
        except ValueError:
            value = raw.strip()
        if isinstance(value, float) and math.isnan(value):
            raise InputError(f"{what} {key}={raw!r} is not a number")
        out[key] = value
    return out


def add_subject_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("subject (default: the average subject of Table 1, 172 cm, 1.714 kg)")
    g.add_argument("--subject", type=int, help="subject id in the subjects file (Table 1: 1-5)")
    g.add_argument("--height-m", type=float, help="stature [m]")
    g.add_argument("--forearm-hand-kg", type=float, help="forearm + hand mass [kg]")
    g.add_argument("--subjects-file", help="subjects CSV (default: data/subjects.csv)")


def subject_from_args(args):
    from ...models.elbow.anthropometry import AVERAGE_SUBJECT, Subject, load_subjects, validate_subject

    if args.subject is not None and (args.height_m is not None or args.forearm_hand_kg is not None):
        raise InputError("give either --subject or --height-m/--forearm-hand-kg, not both")
    if args.subject is not None:
        table = load_subjects(args.subjects_file)
        if args.subject not in table:
            raise InputError(f"--subject {args.subject} is not in the subjects file (have {sorted(table)})")
        return table[args.subject]
    if args.subjects_file:
        load_subjects(args.subjects_file)  # validate even if unused
    subject = Subject(
        height_m=AVERAGE_SUBJECT.height_m if args.height_m is None else args.height_m,
        forearm_hand_kg=AVERAGE_SUBJECT.forearm_hand_kg if args.forearm_hand_kg is None else args.forearm_hand_kg,
    )
    validate_subject(subject)
    return subject


def add_body_subject_args(p: argparse.ArgumentParser) -> None:
    """Stature, mass and sex of the whole-body occupant (jaxelbow.models.body.anthropometry)."""
    p.add_argument("--height-m", type=float, default=1.75, help="stature [m] (default 1.75)")
    p.add_argument("--body-mass-kg", type=float, default=75.0, help="body mass [kg] (default 75)")
    p.add_argument("--sex", default="male", help="male | female (default male)")


def body_subject_from_args(args):
    """The validated :class:`jaxelbow.models.body.anthropometry.BodySubject` of those options."""
    if args.sex not in ("male", "female"):
        raise InputError(f"--sex {args.sex!r}; valid: male, female")
    from ...models.body.anthropometry import BodySubject, validate_body_subject

    subject = BodySubject(args.height_m, args.body_mass_kg, 1.0 if args.sex == "female" else 0.0)
    validate_body_subject(subject)
    return subject


def add_posterior_args(p: argparse.ArgumentParser, *, default_chains: int = 4, default_warmup: int = 400,
                       default_draws: int = 500) -> None:
    """--posterior and the NUTS settings of a fit command (each model's fit supplies its defaults)."""
    p.add_argument("--posterior", action="store_true",
                   help="also sample the full posterior by NUTS (blackjax; minutes: docs/fitting.md), with R-hat and "
                   "effective sample sizes")
    p.add_argument("--chains", type=int, default=default_chains, help=f"NUTS chains (default {default_chains})")
    p.add_argument("--warmup", type=int, default=default_warmup,
                   help=f"NUTS warm-up steps per chain (default {default_warmup})")
    p.add_argument("--draws", type=int, default=default_draws, help=f"NUTS draws per chain (default {default_draws})")
    p.add_argument("--target-accept", type=float, default=0.95,
                   help="NUTS warm-up's target mean acceptance, strictly between 0 and 1 (default 0.95; higher: smaller "
                   "steps, fewer divergent transitions, slower)")


def check_posterior_args(args) -> None:
    """One line for a NUTS setting :func:`jaxelbow.fit.posterior.nuts` would refuse, before any work."""
    for name, v, lo in (("--chains", args.chains, 2), ("--warmup", args.warmup, 10), ("--draws", args.draws, 10)):
        if v < lo:
            raise InputError(f"{name} {v!r} must be >= {lo}")
    if not 0 < args.target_accept < 1:
        raise InputError(f"--target-accept {args.target_accept!r} must be strictly between 0 and 1")


def grid_decimals(step: float, max_decimals: int = 9) -> int:
    """Decimals that write every multiple of ``step`` exactly (1.0 -> 0, 0.5 -> 1, 0.25 -> 2)."""
    for d in range(max_decimals + 1):
        if abs(round(step, d) - step) <= 1e-9 * max(1.0, abs(step)):
            return d
    return max_decimals


def param_units_help(names=None) -> str:
    """``"k [N*m/rad], c_ext [N*m*s/rad], ..."`` from :data:`jaxelbow.models.elbow.params.PARAM_UNITS`."""
    from ...models.elbow.params import PARAM_UNITS

    return ", ".join(f"{n} [{PARAM_UNITS[n]}]" for n in (names or PARAM_UNITS))


def protocol_units_help() -> str:
    """``"static_mass [kg], ..., jerk_mode (attached|force_step), ..."`` from the Protocol docstring
    (the last ``[unit]`` of each field's entry) and its fields."""
    import re

    from ...models.elbow.protocol import JERK_MODES, Protocol

    entries: dict[str, str] = {}
    current = None
    for line in (Protocol.__doc__ or "").splitlines():
        m = re.match(r"\s*(\w+): (.*)", line)
        if m and m.group(1) in Protocol.__dataclass_fields__:
            current = m.group(1)
            entries[current] = m.group(2)
        elif current and line.strip():
            entries[current] += " " + line.strip()
        else:
            current = None
    out = []
    for name in Protocol.__dataclass_fields__:
        units = re.findall(r"\[([^\]]+)\]", entries.get(name, ""))
        if name == "jerk_mode":
            out.append(f"{name} ({'|'.join(JERK_MODES)})")
        else:
            out.append(f"{name} [{units[-1]}]" if units else name)
    return ", ".join(out)


def add_protocol_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--protocol",
        action="append",
        metavar="FIELD=VALUE",
        help="protocol field in SI, repeatable: " + protocol_units_help().replace("%", "%%"),
    )


def protocol_from_args(args):
    from ...models.elbow.protocol import Protocol

    changes = parse_assignments(args.protocol, "--protocol")
    fields = Protocol.__dataclass_fields__
    for key in changes:
        if key not in fields:
            raise InputError(f"unknown protocol field {key!r}; valid: {', '.join(fields)}")
    if "jerk_mode" in changes:
        changes["jerk_mode"] = str(changes["jerk_mode"])
    return Protocol(**changes)


def check_figure_path(path, option: str = "--plot") -> None:
    """Refuse an unsupported figure format before any work is done (so nothing is left half-written)."""
    if path is None:
        return
    from pathlib import Path as _P

    from matplotlib.backend_bases import FigureCanvasBase

    suffix = _P(path).suffix.lstrip(".").lower()
    supported = FigureCanvasBase.get_supported_filetypes()
    if suffix not in supported:
        raise InputError(f"{option} {path}: unsupported figure format {suffix or '(none)'!r}; "
                         f"use one of {', '.join(sorted(supported))}")
    if _P(path).is_dir():
        raise InputError(f"{option} {path} is a directory; give a file name")
    check_output_path(path, option)


def _writable_from(start: Path, option: str, path) -> None:
    """The first existing folder at or above ``start`` must be a folder we can create entries in."""
    import tempfile

    a = start
    while not os.path.lexists(a) and a != a.parent:
        a = a.parent
    if not a.is_dir():
        raise InputError(f"{option} {path}: {a} is not a folder")
    if not os.access(a, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: folder {a} is not writable")
    try:  # os.access says yes to root everywhere; a read-only or pseudo file system still refuses
        with tempfile.TemporaryFile(dir=a, prefix=".jaxelbow-probe-"):
            pass
    except OSError as exc:
        raise InputError(f"{option} {path}: cannot write in {a} ({exc.strerror or exc})") from None


def _protected(p: Path, option: str, explicit: bool, inputs) -> None:
    """A default output (``--out`` not given) never lands in the shipped data or an input folder."""
    if explicit:
        return
    from ...resources import is_shipped

    try:
        shipped = is_shipped(p)
    except InputError:  # no shipped folders in this installation: nothing to protect
        shipped = False
    where = "the shipped data/sweeps folder" if shipped else None
    rp = p.resolve()
    for d in inputs:
        try:
            rp.relative_to(Path(d).resolve())
            where = where or f"the input folder {d}"
        except ValueError:
            pass
    if where:
        raise InputError(f"{option} not given and the default {p} is inside {where}; "
                         f"name the output with {option} to write there")


def check_output_path(path, option: str = "--out", *, explicit: bool = True, inputs=()) -> Path | None:
    """Refuse, before any work, an output FILE that cannot be written: it is a folder, its parent is
    (or lies under) a regular file, or the folder it would go in is not writable. With
    ``explicit=False`` (a default, not named by the user) also refuse a place inside the shipped
    data or one of the ``inputs`` folders. Returns the path (``None`` stays ``None``)."""
    if path is None:
        return None
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{option} {path} is a directory; give a file name")
    _writable_from(p.parent, option, path)
    _protected(p, option, explicit, inputs)
    return p


def check_input_paths(*given) -> None:
    """One line for the first ``(option, path)`` whose path does not exist: checked before a command
    imports JAX, so a mistyped path is answered at once. A path of None (not given) passes."""
    for option, path in given:
        if path is not None and not os.path.lexists(path):
            raise InputError(f"{option} {path}: no such file or folder")


def check_output_dir(path, option: str = "--out", *, explicit: bool = True, inputs=()) -> Path | None:
    """:func:`check_output_path` for an output FOLDER: it may exist (as a folder) or be creatable."""
    if path is None:
        return None
    p = Path(path)
    if os.path.lexists(p) and not p.is_dir():
        raise InputError(f"{option} {path} is a file, not a folder")
    _writable_from(p, option, path)
    _protected(p, option, explicit, inputs)
    return p


def check_isomme_dir(path, others=()):
    """``--isomme DIR``: the test folder to (re)write, checked before any work; ``None`` if not given.
    Only a test jaxelbow wrote is replaced (:func:`jaxelbow.formats.isomme.check_replaceable`), and no other
    output (``others``) may lie inside it."""
    if path is None:
        return None
    from ...formats.isomme import check_replaceable

    p = Path(path).resolve()
    if not p.name or p.name.startswith("."):
        raise InputError(f"--isomme {path}: the folder name is the test name; give a plain name")
    check_replaceable(p, "--isomme")
    check_output_dir(str(p), "--isomme")
    for opt, other in others:
        if other is not None and Path(other).resolve().is_relative_to(p):
            raise InputError(f"{opt} {other} lies inside --isomme {path}, which is written as a whole; put it elsewhere")
    return p


def add_isomme_args(p: argparse.ArgumentParser) -> None:
    """Options for reading test responses from a folder of ISO-MME tests (docs/formats.md "ISO-MME")."""
    g = p.add_argument_group("ISO-MME test data (when the data path is a folder of ISO-MME tests)")
    g.add_argument("--mapping", metavar="CSV", help="which test is which: columns test,subject,condition,trial "
                   "(default: mapping.csv in the folder)")
    g.add_argument("--channel", metavar="CODE", help="the channel code to read (required when a test holds several; "
                   "population --model body --fit: NAME=CODE per body channel, comma-separated)")
    g.add_argument("--point", default="grip", help="grip | wrist: the hand point the channel measures (default grip; "
                   "wrist data are scaled to the grip by the model's radius ratio)")
    g.add_argument("--t0", type=float, default=None, metavar="S",
                   help="the cut's time on the channels' time axis [s] (default 0)")
    g.add_argument("--cfc", type=int, choices=(60, 180, 600, 1000), metavar="CLASS", help="CFC-filter the channels "
                   "first (SAE J211 class 60, 180, 600 or 1000); refused when the sampling rate is below 10 x CFC")


def _isomme_options(args) -> dict:
    """The ISO-MME reading options of parsed arguments (absent ones at their defaults)."""
    return {"mapping": getattr(args, "mapping", None), "channel": getattr(args, "channel", None),
            "cfc": getattr(args, "cfc", None), "t0": getattr(args, "t0", None), "point": getattr(args, "point", "grip")}


def refuse_isomme_options(args, path, what: str) -> None:
    """One line if an ISO-MME reading option was given for data that are not ISO-MME tests."""
    from ...formats.readers import refuse_isomme_options as refuse

    refuse(path, what, **_isomme_options(args))


def load_responses(path, args, what: str = "--data"):
    """:func:`jaxelbow.formats.readers.load_responses` with the reading options of ``args``."""
    from ...formats.readers import load_responses as load

    return load(path, what, **_isomme_options(args))


def reader_options(src, args) -> dict:
    """How the responses at ``src`` were read (kept in fit.json, so `jaxelbow report` reads them the
    same way): ``{"format": "csv"}`` or the ISO-MME options."""
    from ...formats.isomme import is_isomme

    if not is_isomme(src):
        return {"format": "csv"}
    mapping = getattr(args, "mapping", None)
    out = {"format": "isomme", "mapping": None if mapping is None else str(Path(mapping).resolve()),
           "channel": getattr(args, "channel", None), "point": getattr(args, "point", "grip"),
           "t0": getattr(args, "t0", None) or 0.0, "cfc": getattr(args, "cfc", None)}
    if mapping is not None:  # a mapping outside the data folder is part of what was read
        from ...fit.report import file_sha256

        out["mapping_sha256"] = file_sha256(mapping)
    return out
