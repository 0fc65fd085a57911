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


__all__ = ["TestTraces", "trace_sd"]


class TestTraces(dict):
    """``{condition: {channel: (time, value)}}`` with ``sd``: the per-sample SD of the traces that
    have one (``{condition: {channel: (n,)}}``; empty where none has)."""

    __test__ = False  # not a pytest class

    def __init__(self, traces: Mapping = (), sd: Mapping | None = None):
        super().__init__(traces)
        self.sd = {c: dict(v) for c, v in (sd or {}).items() if v}


def trace_sd(traces: Mapping, condition: str, channel: str):
    """The per-sample SD of one trace (None where it has none or ``traces`` are plain)."""
    sd = traces.sd if isinstance(traces, TestTraces) else {}
    return sd.get(condition, {}).get(channel)
