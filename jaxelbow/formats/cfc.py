"""Channel-frequency-class (CFC) filtering of test channels: SAE J211-1 Appendix C / ISO 6487.

The phaseless four-pole low-pass filter the standards give: a two-pole Butterworth recursion

    Y[t] = a0 X[t] + a1 X[t-1] + a2 X[t-2] + b1 Y[t-1] + b2 Y[t-2]

run once forward and once backward over the record (so the phase cancels and the magnitude is the
two-pole magnitude squared), with, for sampling interval ``T``,

    wd = 2 pi CFC * 2.0775 (SAE J211-1)          or  2 pi CFC * 1.25 * 5/3 (ISO 6487)
    wa = sin(wd T / 2) / cos(wd T / 2)
    a0 = wa^2 / (1 + sqrt(2) wa + wa^2),  a1 = 2 a0,  a2 = a0
    b1 = -2 (wa^2 - 1) / (1 + sqrt(2) wa + wa^2)
    b2 = (-1 + sqrt(2) wa - wa^2) / (1 + sqrt(2) wa + wa^2)

Start-up: the standards leave the ends to the user; here the record is extended at each end by its
odd reflection about the end sample (the end value and slope carry on), one filter settling length
long (``ceil(1.5 / (CFC T))`` samples, at most the record length minus one), and the extension is cut
off after both passes. Classes 60, 180, 600 and 1000 are the standard ones; any positive class is
accepted from the library. The sampling rate must be at least 10 x CFC (six times the filter's 3 dB
frequency F_N = 5/3 CFC, as the measurement-software vendors state it); a slower record, such as
30 frames/s video, is refused in one line: digitised video is not a channel a CFC class applies to.
``docs/formats.md`` ("ISO-MME") says where jaxelbow applies it.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError

__all__ = ["STANDARD_CLASSES", "cfc_coefficients", "cfc_filter", "cfc_gain_db", "check_sampling"]

STANDARD_CLASSES: tuple[int, ...] = (60, 180, 600, 1000)
_WD_FACTOR = {"sae": 2.0775, "iso": 1.25 * 5.0 / 3.0}


def cfc_coefficients(cfc: float, dt: float, standard: str = "sae") -> tuple[float, float, float, float, float]:
    """(a0, a1, a2, b1, b2) of the two-pole recursion for class ``cfc`` at sampling interval ``dt`` [s]."""
    if standard not in _WD_FACTOR:
        raise InputError(f"CFC standard {standard!r}; valid: {', '.join(_WD_FACTOR)}")
    if not (math.isfinite(cfc) and cfc > 0):
        raise InputError(f"CFC class {cfc!r} must be a positive number (standard classes: "
                         f"{', '.join(map(str, STANDARD_CLASSES))})")
    wd = 2.0 * math.pi * cfc * _WD_FACTOR[standard]
    wa = math.tan(wd * dt / 2.0)
    den = 1.0 + math.sqrt(2.0) * wa + wa * wa
    a0 = wa * wa / den
    b1 = -2.0 * (wa * wa - 1.0) / den
    b2 = (-1.0 + math.sqrt(2.0) * wa - wa * wa) / den
    return a0, 2.0 * a0, a0, b1, b2


def check_sampling(cfc: float, dt: float, where: str = "channel") -> None:
    """Refuse (one line) a record sampled slower than 10 x CFC."""
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"{where}: sampling interval {dt!r} s must be positive")
    rate = 1.0 / dt
    if rate < 10.0 * cfc * (1 - 1e-9):
        raise InputError(f"{where}: sampled at {rate:.6g} Hz, too slow for CFC {cfc:g} (needs at least "
                         f"{10 * cfc:g} Hz = 10 x CFC)")


def _pass(x: np.ndarray, c) -> np.ndarray:
    """One pass of the recursion, started at rest on the first sample (its steady state)."""
    from scipy.signal import lfilter, lfilter_zi  # deferred: SciPy submodule, slow to import

    a0, a1, a2, b1, b2 = c
    b, a = (a0, a1, a2), (1.0, -b1, -b2)
    return lfilter(b, a, x, zi=lfilter_zi(b, a) * x[0])[0]


def cfc_filter(values, dt: float, cfc: float, *, standard: str = "sae", where: str = "channel") -> np.ndarray:
    """The record ``values`` (uniform interval ``dt`` [s]) filtered with class ``cfc`` (module docstring)."""
    x = np.asarray(values, dtype=float)
    if x.ndim != 1 or x.size < 3:
        raise InputError(f"{where}: CFC filtering needs a 1-D record of at least 3 samples, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise InputError(f"{where}: non-finite value at sample {int(np.flatnonzero(~np.isfinite(x))[0])}")
    check_sampling(cfc, dt, where)
    c = cfc_coefficients(cfc, dt, standard)
    n_pad = min(x.size - 1, int(math.ceil(1.5 / (cfc * dt))))
    head = 2.0 * x[0] - x[n_pad:0:-1]
    tail = 2.0 * x[-1] - x[-2:-n_pad - 2:-1]
    ext = np.concatenate([head, x, tail])
    y = _pass(_pass(ext, c)[::-1], c)[::-1]
    return y[n_pad:n_pad + x.size]


def cfc_gain_db(frequency_hz, cfc: float, dt: float, standard: str = "sae") -> np.ndarray:
    """The forward-backward filter's magnitude response [dB] at ``frequency_hz`` from its coefficients."""
    a0, a1, a2, b1, b2 = cfc_coefficients(cfc, dt, standard)
    z = np.exp(-1j * 2.0 * np.pi * np.asarray(frequency_hz, dtype=float) * dt)
    h = (a0 + a1 * z + a2 * z * z) / (1.0 - b1 * z - b2 * z * z)
    return 20.0 * np.log10(np.abs(h) ** 2)
