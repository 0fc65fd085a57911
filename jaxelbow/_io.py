"""File writing at the edges: every writer goes through :func:`atomic_write` (temp file + rename),
so an interrupted or failed write never leaves a half-written output behind.

Progress display at the edges too: every progress bar goes through :func:`progress`, which draws a
tqdm bar only on a terminal and otherwise prints a few plain lines (no carriage returns in logs)."""

from __future__ import annotations

import contextlib
import csv
import math
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np

from .errors import InputError

__all__ = ["atomic_write", "atomic_path", "progress", "umask", "check_trace", "read_lines"]

def umask() -> int:
    """The process's file-creation mask, read without changing it where the OS tells it
    (``/proc/self/status``); elsewhere set and restored at once."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``, else delete it.

    For writers that want a file name (matplotlib ``savefig``, ``pyarrow.parquet.write_table``).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.is_dir():
        raise InputError(f"output path {path} is a directory; give a file name")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix + ".tmp", dir=path.parent)
    os.fchmod(fd, 0o666 & ~umask())  # mkstemp makes 0600; outputs get the user's usual permissions
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def pyplot():
    """matplotlib's pyplot on the non-interactive Agg backend (figures are written to files)."""
    import matplotlib  # deferred: matplotlib, figures only

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # deferred: matplotlib, figures only

    return plt


def save_figure(fig, path, *, dpi: int = 110) -> None:
    """Write ``fig`` to ``path`` atomically, in the format its suffix names (png without one), and close it."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=str(path).rsplit(".", 1)[-1] if "." in str(path) else "png")
    pyplot().close(fig)


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator:
    """Open a temporary file beside ``path`` for writing; rename it onto ``path`` on success."""
    with atomic_path(path) as tmp:
        with open(tmp, mode, **kwargs) as fh:
            yield fh


def write_csv(path, header, rows, *, comments=()) -> None:
    """A CSV written atomically: ``comments`` first (each a line starting ``# ``), then the header
    and the rows."""
    with atomic_write(path, newline="") as fh:
        for c in comments:
            fh.write(f"# {c}\n")
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)


class _LineProgress:
    """tqdm's ``update``/``set_postfix``/``close`` API, printing one plain line per tenth of ``total``
    (and a last line if it stops short): the progress display for logs and pipes."""

    def __init__(self, iterable, total, desc, unit, initial, file, enabled):
        self.iterable, self.total, self.desc, self.unit = iterable, total, desc, unit
        self.n, self.file, self.enabled = initial, file, enabled
        self.postfix = ""
        self.t0 = time.perf_counter()
        self._printed = self._decile()
        self._last = initial
        self._closed = False

    def _decile(self) -> int:
        return int(10 * self.n / self.total) if self.total else 0

    def _line(self) -> None:
        if not self.enabled:
            return
        of = f"/{self.total}" if self.total else ""
        pct = f" ({100 * self.n / self.total:.0f} %)" if self.total else ""
        post = f", {self.postfix}" if self.postfix else ""
        print(f"{self.desc + ': ' if self.desc else ''}{self.n}{of} {self.unit}{pct}, "
              f"{time.perf_counter() - self.t0:.1f} s{post}", file=self.file or sys.stderr, flush=True)
        self._last = self.n

    def update(self, n: int = 1) -> None:
        self.n += n
        d = self._decile()
        if d > self._printed:
            self._printed = d
            self._line()

    def set_postfix(self, ordered_dict=None, refresh: bool = True, **kwargs) -> None:
        items = dict(ordered_dict or {}, **kwargs)
        self.postfix = ", ".join(f"{k}={v}" for k, v in items.items())

    def close(self) -> None:
        if not self._closed and self.n != self._last:
            self._line()
        self._closed = True

    def __iter__(self):
        for x in self.iterable:
            yield x
            self.update(1)
        self.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def progress(iterable: Iterable | None = None, *, total: int | None = None, desc: str = "", enabled: bool = True,
             unit: str = "it", initial: int = 0, file=None, **tqdm_kwargs):
    """The one progress-display policy: a tqdm bar when ``file`` (default stderr) is a terminal,
    else plain lines (one per tenth of ``total``); nothing when ``enabled`` is false.

    Returns an object with tqdm's ``update(n)``, ``set_postfix(...)``, ``close()``; iterate it when
    ``iterable`` is given. ``tqdm_kwargs`` (``leave``, ``smoothing``, ...) only apply to the bar.
    """
    if total is None and iterable is not None:
        try:
            total = len(iterable)  # type: ignore[arg-type]
        except TypeError:
            total = None
    stream = file if file is not None else sys.stderr
    isatty = getattr(stream, "isatty", None)
    if enabled and isatty is not None and isatty():
        from tqdm.auto import tqdm  # deferred: tqdm, progress bars only

        return tqdm(iterable, total=total, desc=desc or None, unit=unit, initial=initial, file=stream, **tqdm_kwargs)
    return _LineProgress(iterable, total, desc, unit, initial, stream, enabled)


def read_csv_table(path, required, *, empty: str, hint: str = ""):
    """The data of a comment-friendly CSV (blank lines and lines starting with ``#`` skipped):
    ``(header, rows)`` with ``rows`` = [(line number, cells)]. An empty file raises
    ``InputError("{path}: {empty}")``, a header without one of ``required`` names the line, the
    missing columns and the ones it has (then ``hint``)."""
    with open(path, newline="", encoding="utf-8-sig") as fh:  # a BOM (Excel) is not part of the first column
        lines = [(n, t) for n, t in enumerate(fh, start=1) if t.strip() and not t.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"{path}: {empty}")
    header = [h.strip() for h in next(csv.reader([lines[0][1]]))]
    missing = [c for c in required if c not in header]
    if missing:
        raise InputError(f"{path}:{lines[0][0]}: missing column(s) {', '.join(missing)} (have {', '.join(header)}){hint}")
    return header, [(n, next(csv.reader([t]))) for n, t in lines[1:]]


def finite_number(where: str, label: str, raw: str) -> float:
    """``float(raw)``, or ``InputError("{where}: {label}={raw!r} is not a number | is not finite")``."""
    try:
        x = float(raw)
    except ValueError:
        raise InputError(f"{where}: {label}={raw!r} is not a number") from None
    if not math.isfinite(x):
        raise InputError(f"{where}: {label}={raw!r} is not finite")
    return x


def number_value(where: str, v) -> float:
    """A parsed (TOML, JSON) value that must be a finite number: ``float(v)``, or
    ``InputError("{where}={v!r} is not a number | is not finite")`` (booleans are not numbers)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(f"{where}={v!r} is not a number")
    x = float(v)
    if not math.isfinite(x):
        raise InputError(f"{where}={v!r} is not finite")
    return x


def check_trace(where: str, t: np.ndarray, y: np.ndarray, lines: list | None = None, context: str = "") -> None:
    """Strictly increasing finite time, finite values, >= 2 samples; errors name ``where`` and the line."""

    def at(i: int) -> str:
        return f"{where}:{lines[i]}{context}" if lines is not None else f"{where} (sample {i}){context}"

    if t.size < 2:
        raise InputError(f"{where}: a trace needs at least 2 samples, got {t.size}")
    for name, a in (("time", t), ("value", y)):
        bad = ~np.isfinite(a)
        if bad.any():
            raise InputError(f"{at(int(np.argmax(bad)))}: non-finite {name} {float(a[int(np.argmax(bad))])!r}")
    d = np.diff(t)
    if (d == 0).any():
        i = int(np.argmax(d == 0)) + 1
        raise InputError(f"{at(i)}: duplicate time {float(t[i])!r} s (a sample at this time already exists)")
    if (d < 0).any():
        i = int(np.argmax(d < 0)) + 1
        raise InputError(f"{at(i)}: time {float(t[i])!r} s is not after the previous sample's {float(t[i - 1])!r} s "
                         "(time must be strictly increasing)")


def read_lines(path) -> tuple[Path, list[str]]:
    """(path, its lines) of a UTF-8 text file (a BOM dropped); one-line errors for a missing or unreadable file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    return path, text.splitlines()
