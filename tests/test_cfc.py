"""CFC filtering against the SAE J211-1 Appendix C definition (jaxelbow/formats/cfc.py)."""

import math

import numpy as np
import pytest

from jaxelbow.formats.cfc import STANDARD_CLASSES, cfc_coefficients, cfc_filter, cfc_gain_db
from jaxelbow.errors import InputError


def _j211(cfc, T):
    """The coefficients exactly as J211-1 Appendix C writes them (sin/cos, not tan)."""
    wd = 2 * math.pi * cfc * 2.0775
    wa = math.sin(wd * T / 2) / math.cos(wd * T / 2)
    d = 1 + math.sqrt(2) * wa + wa ** 2
    a0 = wa ** 2 / d
    return a0, 2 * a0, a0, -2 * (wa ** 2 - 1) / d, (-1 + math.sqrt(2) * wa - wa ** 2) / d


@pytest.mark.parametrize("cfc", STANDARD_CLASSES)
def test_coefficients_are_the_standards(cfc):
    np.testing.assert_allclose(cfc_coefficients(cfc, 1e-4), _j211(cfc, 1e-4), rtol=1e-12)


def _recursion(x, c):
    a0, a1, a2, b1, b2 = c
    y = np.zeros_like(x)
    for t in range(len(x)):
        y[t] = (a0 * x[t] + a1 * (x[t - 1] if t >= 1 else x[0]) + a2 * (x[t - 2] if t >= 2 else x[0])
                + b1 * (y[t - 1] if t >= 1 else x[0]) + b2 * (y[t - 2] if t >= 2 else x[0]))
    return y


def test_filter_is_the_recursion_forward_then_backward():
    rng = np.random.default_rng(0)
    dt, cfc = 1e-4, 180
    x = np.cumsum(rng.normal(size=400))
    c = _j211(cfc, dt)
    n_pad = math.ceil(1.5 / (cfc * dt))
    ext = np.concatenate([2 * x[0] - x[n_pad:0:-1], x, 2 * x[-1] - x[-2:-n_pad - 2:-1]])
    ref = _recursion(_recursion(ext, c)[::-1], c)[::-1][n_pad:n_pad + x.size]
    np.testing.assert_allclose(cfc_filter(x, dt, cfc), ref, rtol=0, atol=1e-9)


@pytest.mark.parametrize("cfc", (60, 180))
def test_response_meets_the_j211_passband_and_is_phaseless(cfc):
    dt = 1e-4  # 10 kHz
    t = np.arange(0, 2.0, dt)
    mid = slice(t.size // 4, 3 * t.size // 4)
    for f in (0.1 * cfc, 0.5 * cfc, cfc, 5 / 3 * cfc):
        x = np.sin(2 * np.pi * f * t)
        y = cfc_filter(x, dt, cfc)
        gain = 20 * np.log10(np.max(np.abs(y[mid])))
        # the measured sinusoid gain is the coefficients' |H|^2 (forward-backward) ...
        assert gain == pytest.approx(float(cfc_gain_db(f, cfc, dt)), abs=0.01)
        # ... with no phase: the filtered peak sits on the input's peak
        lag = np.argmax(np.correlate(y[mid], x[mid], "full")) - (y[mid].size - 1)
        assert abs(lag) <= 1
    # J211-1: flat within +0.5 / -1 dB up to F_H = CFC; about -3 dB at F_N = 5/3 CFC
    g = cfc_gain_db(np.array([0.1, cfc / 2, cfc]), cfc, dt)
    assert np.all(g <= 0.5) and np.all(g >= -1.0)
    assert float(cfc_gain_db(5 / 3 * cfc, cfc, dt)) == pytest.approx(-3.0, abs=0.1)


def test_steps_keep_their_level():
    dt = 1e-4
    x = np.where(np.arange(2000) < 1000, 0.0, 1.0)
    y = cfc_filter(x, dt, 60)
    assert y[:200] == pytest.approx(0.0, abs=1e-6) and y[-200:] == pytest.approx(1.0, abs=1e-6)


def test_bad_input_is_refused():
    with pytest.raises(InputError, match="30 Hz, too slow for CFC 60"):
        cfc_filter(np.zeros(30), 1 / 30, 60)
    with pytest.raises(InputError, match="CFC class -1"):
        cfc_filter(np.zeros(100), 1e-4, -1)
    with pytest.raises(InputError, match="non-finite value at sample 3"):
        cfc_filter(np.array([0, 0, 0, np.nan, 0]), 1e-4, 60)
