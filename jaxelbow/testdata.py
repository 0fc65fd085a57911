"""Test traces of named channels: ``{condition: {channel: (time [s], value [SI])}}``, with the
published SD of each sample where the data are a mean ± SD corridor (the form most published
whole-body volunteer data take; docs/formats.md#whole-body-test-traces).

:class:`TestTraces` is that mapping itself (every reader of plain traces keeps working), with
``sd = {condition: {channel: (n,) SD [SI]}}`` for the traces that carry one. A reference built from
traces with an SD is rated in CORA's corridor mode (inner corridor ±1 SD, outer ±2 SD), and the
likelihood weighs each sample by its SD (:func:`jaxelbow.fit.uncertainty.samples_from_traces`).
"""

from __future__ import annotations

from typing import Mapping


__all__ = ["TestTraces", "trace_sd", "trace_trials"]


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


def trace_sd(traces: Mapping, condition: str, channel: str):
    """The per-sample SD of one trace (None where it has none or ``traces`` are plain)."""
    sd = traces.sd if isinstance(traces, TestTraces) else {}
    return sd.get(condition, {}).get(channel)


def trace_trials(traces: Mapping, condition: str, channel: str):
    """The individual tests behind one trace, [(subject, trial, time, value)], or None."""
    trials = traces.trials if isinstance(traces, TestTraces) else {}
    return trials.get(condition, {}).get(channel)
