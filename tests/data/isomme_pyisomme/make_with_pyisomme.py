"""Regenerate the synthetic ISO-MME tests in this folder with pyisomme's own writer.

Run with a Python that has pyisomme installed (it pins numpy~=1.26, so not the project's
environment), from any directory:

    python3.11 -m venv /tmp/pyisomme-venv
    /tmp/pyisomme-venv/bin/pip install pyisomme==1.1.0
    /tmp/pyisomme-venv/bin/python tests/data/isomme_pyisomme/make_with_pyisomme.py

It writes the folders VOL01_T1/, VOL01_T2/, VOL02_T1/ (each: <test>.mme, Channel/<test>.chn,
Channel/<test>.001[, .002]) and mapping.csv next to this script, then reads every test back with
pyisomme and checks the round trip. The curves are synthetic, not measurements:

    z(t) = A * (1 - exp(-t / tau))           hand-point displacement, SAE J211 z (down positive)
    a(t) = d2z/dt2 = -(A / tau**2) exp(-t / tau)   (VOL02_T1 only; written in g)

sampled at 1000 Hz from t = 0 to t = 0.8 s inclusive (801 samples).
"""

from __future__ import annotations

import csv
import logging
import os
from pathlib import Path

os.environ.setdefault("TQDM_DISABLE", "1")  # before pyisomme imports tqdm

import numpy as np
import pandas as pd
import pyisomme
from pyisomme import Channel, Isomme
from pyisomme.unit import g0

logging.basicConfig(level=logging.WARNING, format="%(name)s %(levelname)s %(message)s")

HERE = Path(__file__).resolve().parent
PYISOMME_VERSION = getattr(pyisomme, "__version__", None)
if PYISOMME_VERSION is None:
    from importlib.metadata import version

    PYISOMME_VERSION = version("pyisomme")

# 16-character ISO-MME channel codes (ISO/TS 13499 RED B):
#   0    test object        0   = undefined / other (a human volunteer: no vehicle, no dummy)
#   0    position           0   = undefined
#   WRIS main location      Wrist: the nearest main location RED B 1.6.2 defines to the hand
#                                  grip point ("HAND" is not a defined main location)
#   RI   fine location 1    Right (side goes in FL1, as in dummy codes such as 11FEMRLE00H3FOZB)
#   00   fine location 2    not defined
#   00   fine location 3    not defined (FL3 normally holds the dummy type, e.g. H3)
#   DS / AC physical dim.   displacement / acceleration
#   Z    direction          vertical, SAE J211 sign convention (z down: positive = downward)
#   0    filter class       unfiltered (the curves are synthetic, no filter was applied)
CODE_DISPLACEMENT = "00WRISRI0000DSZ0"
CODE_ACCELERATION = "00WRISRI0000ACZ0"

FS_HZ = 1000.0
DURATION_S = 0.8
TAU_S = 0.1

# test -> (subject, condition, trial, amplitude [m], displacement unit, add acceleration?)
TESTS = {
    "VOL01_T1": (1, "open_eye_tensed", 1, 0.050, "m", False),
    "VOL01_T2": (1, "open_eye_tensed", 2, 0.045, "mm", False),
    "VOL02_T1": (2, "open_eye_tensed", 1, 0.055, "m", True),
}


def time_axis() -> np.ndarray:
    n = int(round(DURATION_S * FS_HZ)) + 1
    return np.arange(n) / FS_HZ


def displacement_m(t: np.ndarray, amplitude: float) -> np.ndarray:
    return amplitude * (1.0 - np.exp(-t / TAU_S))


def acceleration_m_s2(t: np.ndarray, amplitude: float) -> np.ndarray:
    return -(amplitude / TAU_S**2) * np.exp(-t / TAU_S)


def channel_info(name: str, location: str, direction: str) -> list[tuple[str, object]]:
    """Descriptive channel-file header entries in ISO-MME order. pyisomme's Channel.write fills
    (or overwrites in place) Channel code, Unit, Number of samples, Time of first sample,
    Sampling interval and the first global max/min values and their times."""
    return [
        ("Name of the channel", name),
        ("Laboratory channel code", None),
        ("Customer channel code", None),
        ("Channel code", None),
        ("Location", location),
        ("Direction", direction),
        ("Channel frequency class", None),
        ("Unit", None),
        ("Reference system", "SAE J211"),
        ("Transducer type", "synthetic"),
        ("Pre-filter type", None),
        ("Cut off frequency", None),
        ("Channel amplitude class", None),
        ("Sampling interval", None),
        ("Bit resolution", None),
        ("Time of first sample", None),
        ("Number of samples", None),
        ("Reference channel", "implicit"),
        ("Data source", "synthetic"),
        ("Comments", "synthetic curve z(t) = A*(1-exp(-t/tau)), not a measurement"),
    ]


def make_test(test: str, subject: int, condition: str, trial: int, amplitude: float,
              unit: str, with_acc: bool) -> Isomme:
    t = time_axis()
    z = displacement_m(t, amplitude)
    if unit == "mm":
        z = z * 1000.0
    channels = [
        Channel(
            CODE_DISPLACEMENT,
            pd.DataFrame({"value": z}, index=pd.Index(t, name="time")),
            unit=unit,
            info=channel_info("HAND POINT RIGHT DISPLACEMENT Z", "HAND POINT RIGHT", "Z"),
        )
    ]
    if with_acc:
        a_g = acceleration_m_s2(t, amplitude) / g0.si.scale  # m/s^2 -> g (9.80665 m/s^2)
        channels.append(
            Channel(
                CODE_ACCELERATION,
                pd.DataFrame({"value": a_g}, index=pd.Index(t, name="time")),
                unit="g",
                info=channel_info("HAND POINT RIGHT ACCELERATION Z", "HAND POINT RIGHT", "Z"),
            )
        )
    test_info = [
        ("Data format edition number", "1.6"),
        ("Laboratory name", "synthetic (jaxelbow test data)"),
        ("Laboratory contact name", None),
        ("Laboratory test ref. number", test),
        ("Customer name", None),
        ("Customer test ref. number", None),
        ("Title", f"Synthetic volunteer elbow test {test}"),
        ("Medium No./number of media", "1/1"),
        ("Timestamp", "2024-01-01 00:00:00"),
        ("Type of the test", "Volunteer"),
        ("Subtype of the test", condition),
        ("Regulation", None),
        ("Reference temperature", None),
        ("Relative air humidity", None),
        ("Number of test objects", 1),
        ("Name of test object 1", f"Volunteer subject {subject}"),
        ("Comments", f"subject {subject}, condition {condition}, trial {trial}; synthetic data"),
    ]
    return Isomme(
        test_number=test,
        test_info=test_info,
        channels=channels,
        channel_info=[("Instrumentation standard", "SAE J211")],
    )


def check_round_trip(test: str, amplitude: float, unit: str, with_acc: bool) -> None:
    back = Isomme().read(HERE / test)
    assert back.test_number == test, back.test_number
    codes = [str(c.code) for c in back.channels]
    expected = [CODE_DISPLACEMENT] + ([CODE_ACCELERATION] if with_acc else [])
    assert codes == expected, codes
    t = time_axis()
    ds = back.get_channel(CODE_DISPLACEMENT)
    assert str(ds.unit) == unit, ds.unit
    assert np.allclose(ds.data.index.to_numpy(), t, atol=1e-12)
    z_m = ds.get_data(unit="m")
    # pyisomme writes values with pandas' default 6 decimals -> in m that is 0.5 um resolution
    assert np.allclose(z_m, displacement_m(t, amplitude), atol=1e-6), np.abs(z_m - displacement_m(t, amplitude)).max()
    if with_acc:
        ac = back.get_channel(CODE_ACCELERATION)
        assert ac.unit.to_isomme() == "g", ac.unit
        assert np.allclose(ac.get_data(unit="m/s^2"), acceleration_m_s2(t, amplitude), atol=1e-4)
    print(f"{test}: read back OK, channels {codes}, unit {ds.unit}, "
          f"n={len(ds.data)}, max |dz| (m) = {np.abs(z_m - displacement_m(t, amplitude)).max():.2e}")


def main() -> None:
    for test, (subject, condition, trial, amplitude, unit, with_acc) in TESTS.items():
        make_test(test, subject, condition, trial, amplitude, unit, with_acc).write(HERE / test, max_workers=1)
    with open(HERE / "mapping.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["test", "subject", "condition", "trial"])
        for test, (subject, condition, trial, *_rest) in TESTS.items():
            w.writerow([test, subject, condition, trial])
    for test, (_s, _c, _t, amplitude, unit, with_acc) in TESTS.items():
        check_round_trip(test, amplitude, unit, with_acc)
    print(f"written with pyisomme {PYISOMME_VERSION}")


if __name__ == "__main__":
    main()
