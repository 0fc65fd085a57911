"""Test traces of named channels: ``{condition: {channel: (time [s], value [SI])}}``, with the
published SD of each sample where the data are a mean ± SD corridor (the form most published
whole-body volunteer data take; docs/formats.md#whole-body-test-traces).

:class:`TestTraces` is that mapping itself (every reader of plain traces keeps working), with
``sd = {condition: {channel: (n,) SD [SI]}}`` for the traces that carry one. A reference built from
traces with an SD is rated in CORA's corridor mode (inner corridor ±1 SD, outer ±2 SD), and the
likelihood weighs each sample by its SD (:func:`jaxelbow.fit.uncertainty.samples_from_traces`).
"""

from __future__ import annotations

from typing import Iterable, Mapping

import numpy as np

from .errors import InputError

__all__ = ["TestTraces", "mean_of_tests", "trace_sd", "trace_trials"]


class TestTraces(dict):
    """``{condition: {channel: (time, value)}}`` with ``sd``: the per-sample SD of the traces that
    have one (``{condition: {channel: (n,)}}``; empty where none has), and ``trials``: where the
    traces were formed from individual tests, those tests (``{condition: {channel: [(subject,
    trial, time, value), ...]}}``; the likelihood and a subject bootstrap then use them)."""

    __test__ = False  # not a pytest class

    def __init__(self, traces: Mapping = (), sd: Mapping | None = None, trials: Mapping | None = None):
        super().__init__(traces)
        self.sd = {c: dict(v) for c, v in (sd or {}).items() if v}
        self.trials = {c: {ch: list(v) for ch, v in d.items()} for c, d in (trials or {}).items() if d}

    def subjects(self, condition: str | None = None) -> list[int]:
        """The subjects of the individual tests (of ``condition``), sorted; [] where there are none."""
        conds = self.trials if condition is None else {condition: self.trials.get(condition, {})}
        return sorted({s for d in conds.values() for runs in d.values() for s, *_ in runs})

    def subset(self, subjects: Iterable[int]) -> "TestTraces":
        """The traces of ``subjects`` only: each condition's traces formed again from those subjects'
        tests (:func:`mean_of_tests`; with an SD where the trace had one and at least two tests
        remain). A held-out split of subjects (:func:`jaxelbow.fit.selection.heldout_by_subject`)
        fits one part and scores the other."""
        keep = set(subjects)
        traces, sds, trials = {}, {}, {}
        for c, chans in self.trials.items():
            for ch, runs in chans.items():
                mine = [r for r in runs if r[0] in keep]
                if not mine:
                    continue
                t, mean, sd = mean_of_tests(mine, where=f"{c} {ch}")
                traces.setdefault(c, {})[ch] = (t, mean)
                trials.setdefault(c, {})[ch] = mine
                if sd is not None and trace_sd(self, c, ch) is not None:
                    sds.setdefault(c, {})[ch] = sd
        if not traces:
            raise InputError(f"no tests of subjects {sorted(keep)}")
        return TestTraces(traces, sds, trials)


def mean_of_tests(runs, *, where: str = "the tests"):
    """(time, mean, SD or None) of tests ``[(subject, trial, time, value), ...]``: on the first test's
    time base inside the range all tests share, each subject's trials averaged first, then the mean
    over subjects and their SD (ddof 1; over one subject's trials where there is one subject; None
    for a single test)."""
    if len(runs) == 1:
        _, _, t, y = runs[0]
        return np.asarray(t, float), np.asarray(y, float), None
    t_ref = np.asarray(runs[0][2], float)
    lo = max(float(np.asarray(r[2])[0]) for r in runs)
    hi = min(float(np.asarray(r[2])[-1]) for r in runs)
    t = t_ref[(t_ref >= lo - 1e-12) & (t_ref <= hi + 1e-12)]
    if t.size < 2:
        raise InputError(f"{where}: the tests share no time range")
    curves: dict = {}
    for subject, _, tt, yy in runs:
        curves.setdefault(subject, []).append(np.interp(t, np.asarray(tt, float), np.asarray(yy, float)))
    per_subject = np.stack([np.mean(v, axis=0) for v in curves.values()])
    spread = per_subject if per_subject.shape[0] > 1 else np.stack(next(iter(curves.values())))
    return t, per_subject.mean(axis=0), spread.std(axis=0, ddof=1)


def trace_sd(traces: Mapping, condition: str, channel: str):
    """The per-sample SD of one trace (None where it has none or ``traces`` are plain)."""
    sd = traces.sd if isinstance(traces, TestTraces) else {}
    return sd.get(condition, {}).get(channel)


def trace_trials(traces: Mapping, condition: str, channel: str):
    """The individual tests behind one trace, [(subject, trial, time, value)], or None."""
    trials = traces.trials if isinstance(traces, TestTraces) else {}
    return trials.get(condition, {}).get(channel)
