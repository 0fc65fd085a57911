"""WebPlotDigitizer "export all datasets" CSVs: how digitised published curves come in (both models'
readers build on :func:`read_wpd_datasets`: :func:`jaxelbow.formats.dataset.read_webplotdigitizer` for the
elbow's hand traces, :func:`jaxelbow.models.body.data.read_body_webplotdigitizer` for body channels)."""

from __future__ import annotations

import csv

import numpy as np

from .._io import read_lines
from ..errors import InputError

__all__ = ["read_wpd_datasets"]


def read_wpd_datasets(path, names, *, sort: bool = True, ignore_unmapped: bool = False) -> dict:
    """The datasets ``names`` of a WebPlotDigitizer "export all datasets" CSV as ``{name: (x, y,
    line numbers)}`` in the file's own units (layout and rules: :func:`jaxelbow.formats.dataset.read_webplotdigitizer`)."""
    path, lines = read_lines(path)
    rows = list(csv.reader(lines))
    if len(rows) < 3:
        raise InputError(f"{path}: a WebPlotDigitizer export needs a names row, an X,Y row and data ({len(rows)} rows)")
    names_row, xy_row = rows[0], rows[1]
    columns: dict[str, int] = {}
    for j, name in enumerate(names_row):
        name = name.strip()
        if not name:
            continue
        if name in columns:
            raise InputError(f"{path}:1: dataset name {name!r} appears twice")
        sub = [c.strip().upper() for c in xy_row[j:j + 2]]
        if sub != ["X", "Y"]:
            raise InputError(f"{path}:2: dataset {name!r} (column {j + 1}) should have X,Y under it, found {sub}")
        columns[name] = j
    if not columns:
        raise InputError(f"{path}:1: no dataset names in the first row")
    missing = [n for n in names if n not in columns]
    if missing:
        raise InputError(f"{path}: dataset(s) {', '.join(map(repr, missing))} not in the file (have {', '.join(columns)})")
    unmapped = [n for n in columns if n not in names]
    if unmapped and not ignore_unmapped:
        raise InputError(f"{path}: dataset(s) {', '.join(map(repr, unmapped))} have no mapping "
                         "(map them or pass ignore_unmapped=True)")
    out = {}
    for name in names:
        j = columns[name]
        t, y, ln = [], [], []
        for lineno, row in enumerate(rows[2:], start=3):
            cx = row[j].strip() if j < len(row) else ""
            cy = row[j + 1].strip() if j + 1 < len(row) else ""
            if not cx and not cy:
                continue
            if not cx or not cy:
                raise InputError(f"{path}:{lineno}: dataset {name!r} has an X without a Y or a Y without an X")
            try:
                t.append(float(cx))
                y.append(float(cy))
            except ValueError:
                raise InputError(f"{path}:{lineno}: dataset {name!r}: not a number: {cx!r}, {cy!r}") from None
            ln.append(lineno)
        t, y, ln = np.asarray(t), np.asarray(y), np.asarray(ln)
        if sort:
            order = np.argsort(t, kind="stable")
            t, y, ln = t[order], y[order], ln[order]
        if t.size < 2:
            raise InputError(f"{path}: dataset {name!r} has {t.size} point(s), need at least 2")
        out[name] = (t, y, ln)
    return out
