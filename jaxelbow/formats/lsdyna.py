"""LS-DYNA keyword text in fixed format (80 columns): the cards jaxelbow writes, and a reader for them.

Writers: :func:`define_curve` (``*DEFINE_CURVE``: card 1 of eight 10-character fields, then points as
two 20-character fields), :func:`parameter` (``*PARAMETER``: a type letter and a name of at most 7
characters in 10 columns, then the value in 10), :func:`joint_stiffness_generalized`
(``*CONSTRAINED_JOINT_STIFFNESS_GENERALIZED``: four cards of 10-character fields; a field may hold
a parameter reference ``&NAME``). Comment lines start with ``$``. :func:`parse_keywords` reads such
text back (every card split at the fixed columns), for the tests and for a user's own checks.

Units: the kN–mm–ms system of the paper's LS-DYNA model, with :data:`CONVERSIONS` from SI.
"""

from __future__ import annotations

import math
import textwrap

from ..errors import InputError

__all__ = ["CONVERSIONS", "fmt10", "fmt20", "define_curve", "parameter", "joint_stiffness_generalized",
           "parse_keywords", "CARD_WIDTHS", "conversion_comments", "damping_curve", "wrap_comments"]

#: SI unit -> (kN-mm-ms unit, factor): value_kN_mm_ms = factor * value_SI
CONVERSIONS = {
    "N*m": ("kN*mm", 1.0),
    "N*m/rad": ("kN*mm/rad", 1.0),
    "N*m*s/rad": ("kN*mm*ms/rad", 1000.0),
    "N*m/(rad*s)": ("kN*mm/(rad*ms)", 0.001),
    "s": ("ms", 1000.0),
    "rad": ("rad", 1.0),
    "rad/s": ("rad/ms", 0.001),
    "kg": ("kg", 1.0),  # kN-mm-ms-kg is consistent: 1 kN = 1 kg * 1 mm/ms^2
    "m": ("mm", 1000.0),
}

#: field widths of each card, by keyword (the reader splits at these columns)
CARD_WIDTHS = {
    "*DEFINE_CURVE": ([10] * 8, [20, 20]),  # card 1, then the point cards
    "*PARAMETER": ([10, 10] * 4,),
    "*CONSTRAINED_JOINT_STIFFNESS_GENERALIZED": ([10] * 6, [10] * 6, [10] * 6, [10] * 6),
}


def _fit(text: str, width: int, value) -> str:
    if len(text) > width - 1:  # one blank between fields
        raise InputError(f"LS-DYNA field: {value!r} does not fit in {width} characters")
    return text.rjust(width)


def fmt10(value) -> str:
    """A number (or ``&NAME``, or blank for None) right-aligned in 10 columns, as precise as fits."""
    return _fmtw(value, 10)


def fmt20(value) -> str:
    return _fmtw(value, 20)


def _fmtw(value, width: int) -> str:
    if value is None:
        return " " * width
    if isinstance(value, str):
        return _fit(value, width, value)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"LS-DYNA field: {value!r} is not a finite number")
    if isinstance(value, int):
        return _fit(str(value), width, value)
    best = None
    for digits in range(min(width - 2, 16), -1, -1):  # the most precise text that fits, one blank kept
        for text in (f"{value:.{max(digits, 1)}g}", _short_e(value, digits)):
            if len(text) <= width - 1:
                err = abs(float(text) - value)
                if best is None or err < best[0]:
                    best = (err, text)
        if best is not None and best[0] == 0:
            break
    if best is None:
        raise InputError(f"LS-DYNA field: {value!r} does not fit in {width} characters")
    return best[1].rjust(width)


def _short_e(value: float, digits: int) -> str:
    """Scientific notation with the exponent's leading zeros dropped (2.6786E-4), as Fortran reads it."""
    mant, _, exp = f"{value:.{digits}E}".partition("E")
    sign = "-" if exp.startswith("-") else ""
    return f"{mant}E{sign}{int(exp.lstrip('+-') or 0)}"


def define_curve(lcid: int, points, *, title: str | None = None, sfa: float = 1.0, sfo: float = 1.0) -> list[str]:
    """``*DEFINE_CURVE`` (or ``*DEFINE_CURVE_TITLE`` with ``title``) of (abscissa, ordinate) ``points``."""
    lines = ["*DEFINE_CURVE" + ("_TITLE" if title else "")]
    if title:
        lines.append(title[:80])
    lines.append("$" + "lcid".rjust(9) + "sidr".rjust(10) + "sfa".rjust(10) + "sfo".rjust(10) + "offa".rjust(10)
                 + "offo".rjust(10) + "dattyp".rjust(10))
    lines.append(fmt10(lcid) + fmt10(0) + fmt10(sfa) + fmt10(sfo) + fmt10(0.0) + fmt10(0.0) + fmt10(0))
    lines.append("$" + "a1".rjust(19) + "o1".rjust(20))
    for a, o in points:
        lines.append(fmt20(float(a)) + fmt20(float(o)))
    return lines


def parameter(kind: str, name: str, value) -> str:
    """One ``*PARAMETER`` pair on its own card: ``kind`` R (real) or I (integer), ``name`` <= 7 characters."""
    if kind not in ("R", "I") or not name or len(name) > 7 or not name.replace("_", "").isalnum():
        raise InputError(f"LS-DYNA parameter {kind!r} {name!r}: type R or I and a name of 1-7 letters/digits")
    return (kind + " " + name).ljust(10) + fmt10(int(value) if kind == "I" else float(value))


def joint_stiffness_generalized(jsid, pida, pidb, cida, cidb, *, lcid=(0, 0, 0), dlcid=(0, 0, 0)) -> list[str]:
    """``*CONSTRAINED_JOINT_STIFFNESS_GENERALIZED`` with moment curves ``lcid`` and damping curves
    ``dlcid`` for the (φ, θ, ψ) axes; friction and stop angles left blank (LS-DYNA's defaults: none)."""
    return [
        "*CONSTRAINED_JOINT_STIFFNESS_GENERALIZED",
        "$" + "jsid".rjust(9) + "pida".rjust(10) + "pidb".rjust(10) + "cida".rjust(10) + "cidb".rjust(10)
        + "jid".rjust(10),
        "".join(fmt10(v) for v in (jsid, pida, pidb, cida, cidb, 0)),
        "$" + "lcidph".rjust(9) + "lcidt".rjust(10) + "lcidps".rjust(10) + "dlcidph".rjust(10) + "dlcidt".rjust(10)
        + "dlcidps".rjust(10),
        "".join(fmt10(v) for v in (*lcid, *dlcid)),
        "$" + "esph".rjust(9) + "fmph".rjust(10) + "est".rjust(10) + "fmt".rjust(10) + "esps".rjust(10) + "fmps".rjust(10),
        " " * 60,
        "$" + "nsabph".rjust(9) + "psabph".rjust(10) + "nsabt".rjust(10) + "psabt".rjust(10) + "nsabps".rjust(10)
        + "psabps".rjust(10),
        " " * 60,
    ]


#: the conversions a joint fragment's header lists
_HEADER_UNITS = ("N*m", "N*m/rad", "N*m*s/rad", "N*m/(rad*s)", "s")


def conversion_comments() -> list[str]:
    """The header comment of a fragment: the factor from each SI unit its numbers were converted from."""
    lines = ["$ unit conversion from jaxelbow's SI values (value in this file = factor x SI):"]
    for si in _HEADER_UNITS:
        unit, factor = CONVERSIONS[si]
        lines.append(f"$   {si:<14} -> {unit:<16} x {factor:g}")
    return lines


#: damping-curve abscissae [rad/ms] (±100 rad/s): the moment is linear on each side of 0
_RATES = (-0.1, -0.001, 0.0, 0.001, 0.1)


def damping_curve(lcid: int, c_ext: float, c_flex: float, title: str) -> list[str]:
    """``*DEFINE_CURVE_TITLE`` of a direction-dependent damping moment [kN*mm] against rotation rate
    [rad/ms]: ``c_ext`` below 0, ``c_flex`` above, both given in SI (N*m*s/rad)."""
    import numpy as np  # deferred: NumPy on first use

    rate = np.asarray(_RATES)
    c = np.where(rate < 0, c_ext, c_flex) * CONVERSIONS["N*m*s/rad"][1]
    return define_curve(lcid, zip(rate, c * rate), title=title)


def wrap_comments(lines) -> list[str]:
    """Comment lines (``$ ...``) wrapped to 80 columns; cards are fixed format already."""

    out = []
    for line in lines:
        if line.startswith("$ ") and len(line) > 80:
            out += ["$ " + part for part in textwrap.wrap(line[2:], 78, break_on_hyphens=False)]
        else:
            out.append(line)
    return out


def _split(line: str, widths) -> list[str]:
    out, pos = [], 0
    for w in widths:
        out.append(line[pos:pos + w].strip())
        pos += w
    return out


def parse_keywords(text: str) -> list[tuple[str, list[list[str]]]]:
    """``[(keyword, cards)]``: each card split at the fixed columns of :data:`CARD_WIDTHS` (a title
    line of ``*..._TITLE`` is kept whole); a line over 80 columns, or a tab, is an error."""
    blocks: list = []
    for n, line in enumerate(text.splitlines(), 1):
        if len(line) > 80 or "\t" in line:
            raise InputError(f"line {n}: not fixed format (over 80 columns or a tab): {line!r}")
        if line.startswith("$"):
            continue
        if line.startswith("*"):
            blocks.append([line.strip(), []])
            continue
        if not blocks:
            raise InputError(f"line {n}: a card before the first keyword")
        blocks[-1][1].append(line)
    out = []
    for kw, lines in blocks:
        base = kw[:-len("_TITLE")] if kw.endswith("_TITLE") else kw
        if kw.endswith("_TITLE"):
            title, lines = lines[0], lines[1:]
        widths = CARD_WIDTHS.get(base)
        if widths is None:
            out.append((kw, [[ln] for ln in lines]))
            continue
        cards = []
        for i, ln in enumerate(lines):
            cards.append(_split(ln, widths[min(i, len(widths) - 1)]))
        if kw.endswith("_TITLE"):
            cards.insert(0, [title])
        out.append((kw, cards))
    return out
