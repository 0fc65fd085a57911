"""Arc-length corridors (ARCGen; Hartlen & Cronin 2022, Front. Bioeng. Biotechnol. 10:843148).

ARCGen re-parametrises every signal by its arc length in the (time, displacement) plane, registers
the signals, averages them point by point, and draws a corridor as the envelope of the ellipses of
k standard deviations around that average (``EllipseKFact`` = k), returned as its two sides. jaxelbow
calls it with k = 1 (the inner corridor, like mean ± 1 SD) and k = 2 (the outer one). Its
corridors are curves in (time, displacement), not bands on a time grid: jaxelbow uses them for
figures and export and keeps CORA's corridor rating on the time-based corridors of
:func:`jaxelbow.formats.dataset.condition_corridors` (no conversion onto the time grid is made).

The package ``arcgen-python`` is GPL-3.0, so it is an optional extra (``pip install
'jaxelbow[arcgen]'``) imported only here, when asked for; without it the call fails in one line.
Signals: per condition, each subject's trials averaged on the common grid (every subject counts
once, as in the default corridors) or, with ``average_trials=False``, every trial. They are passed
in ms and mm (ARCGen normalises both axes before measuring arc length).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ._io import progress as _progress, write_csv
from .errors import InputError
from .formats.dataset import condition_corridors, resample_trials

__all__ = ["ArcCorridor", "arcgen_corridors", "write_arc_corridors", "ARC_COLUMNS"]

ARC_COLUMNS = ("condition", "curve", "point", "time_s", "hand_y_mm")


@dataclass(frozen=True)
class ArcCorridor:
    """One condition's ARCGen result, in SI: each curve an (n, 2) array of (time [s], hand_y [m]);
    ``inner`` (1 SD) and ``outer`` (2 SD) as the pair of sides ARCGen returns."""

    average: np.ndarray
    inner: tuple[np.ndarray, np.ndarray]
    outer: tuple[np.ndarray, np.ndarray]
    n_signals: int

    CURVES = ("average", "inner_a", "inner_b", "outer_a", "outer_b")

    def curve(self, name: str) -> np.ndarray:
        if name == "average":
            return self.average
        band, side = name.split("_")
        return getattr(self, band)["ab".index(side)]


def _arcgen():
    try:
        from arcgen import arcgen  # deferred: the optional arcgen extra (GPL)
    except ImportError:
        raise InputError("--method arcgen needs the optional ARCGen package (GPL-3.0): "
                         "pip install 'jaxelbow[arcgen]' (or: pip install arcgen-python)") from None
    return arcgen


def arcgen_corridors(responses, *, grid_dt: float = 0.001, average_trials: bool = True, n_points: int = 250,
                     resolution: int = 250, warp_points: int = 2, conditions=None, t_start: float | None = None,
                     t_end: float | None = None, progress: bool = False) -> dict[str, ArcCorridor]:
    """``{condition: ArcCorridor}`` of a :class:`~jaxelbow.formats.dataset.ResponseSet` (module docstring).

    ``n_points``: ARCGen's ``nResamplePoints``; ``resolution``: its ``CorridorRes`` (the marching
    squares grid); ``warp_points``: its ``nWarpCtrlPts`` (0: no registration); ``t_start``/``t_end``:
    the signals' time window, as for :func:`jaxelbow.formats.dataset.condition_corridors`; ``progress``: a
    progress display on stderr, one step per corridor (ARCGen takes up to minutes a condition)."""

    arcgen = _arcgen()
    for name, v in (("n_points", n_points), ("resolution", resolution)):
        if not isinstance(v, int) or v < 20:
            raise InputError(f"ARCGen {name}={v!r} must be an integer >= 20")
    conds = responses.conditions() if conditions is None else list(conditions)
    out = {}
    bar = _progress(total=2 * len(conds), desc="ARCGen corridors", unit="corridor", enabled=progress)
    for cond in conds:
        grid = condition_corridors(responses.subset(conditions=[cond]), grid_dt=grid_dt, t_start=t_start,
                                   t_end=t_end)[cond][0].time
        per_trial = resample_trials(responses, cond, np.asarray(grid))
        if average_trials:
            subjects = sorted({s for s, _ in per_trial})
            curves = [np.mean([y for (s, _), y in per_trial.items() if s == subj], axis=0) for subj in subjects]
        else:
            curves = list(per_trial.values())
        if len(curves) < 2:
            raise InputError(f"{responses.source}: {cond} has {len(curves)} signal(s); ARCGen needs at least 2")
        sig = [{"data": np.column_stack([np.asarray(grid) * 1e3, np.asarray(y) * 1e3]), "specId": str(i)}
               for i, y in enumerate(curves)]
        to_si = np.array([1e-3, 1e-3])
        sides = {}
        for k in (1, 2):
            try:
                with np.errstate(divide="ignore", invalid="ignore"):  # zero SD where every signal starts at 0
                    avg, a, b, *_ = arcgen(sig, nResamplePoints=n_points, CorridorRes=resolution,
                                           nWarpCtrlPts=warp_points, EllipseKFact=k, Diagnostics="off",
                                           resultsToFile=False)
            except Exception as exc:  # ARCGen fails in many ways on too sparse a grid: say so in one line
                msg = str(exc).splitlines()[0] if str(exc) else ""
                raise InputError(f"ARCGen failed on {cond} ({type(exc).__name__}: {msg}); a larger resolution or "
                                 "n_points often helps") from None
            sides[k] = (np.asarray(a, float) * to_si, np.asarray(b, float) * to_si)
            bar.update(1)
        out[cond] = ArcCorridor(np.asarray(avg, float) * to_si, sides[1], sides[2], len(curves))
    bar.close()
    return out


def write_arc_corridors(path, arcs: Mapping[str, ArcCorridor]) -> None:
    """The tidy CSV ``condition,curve,point,time_s,hand_y_mm`` (curve: ``average``, ``inner_a``,
    ``inner_b`` (the two sides of the 1 SD corridor), ``outer_a``, ``outer_b`` (2 SD)), atomically."""
    rows = []
    for cond, a in arcs.items():
        for curve in ArcCorridor.CURVES:
            for i, (t, y) in enumerate(a.curve(curve)):
                rows.append((cond, curve, i, f"{t:.6f}", f"{y * 1e3:.4f}"))
    write_csv(path, ARC_COLUMNS, rows, comments=[
        "ARCGen arc-length corridors (Hartlen & Cronin 2022): curves in (time, displacement), not bands on a time grid;",
        "inner = 1 SD, outer = 2 SD ellipse envelopes, _a/_b their two sides; hand_y up positive, downward negative"])
