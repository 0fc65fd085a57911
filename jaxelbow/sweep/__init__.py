"""Batch sweeps and population studies: TOML definition -> chunked float32 runs -> Parquet tables.

Stage "sweep / population" of the pipeline (docs/index.md): :mod:`.spec` (definition and design),
:mod:`jaxelbow.reference` (what to score against), :mod:`.runner` (chunked execution, devices, Dask),
:mod:`.population` (sampled subjects x parameter distributions, corridors, variance shares).
"""

from .runner import CORA_COLUMNS, ISO_COLUMNS, SweepResult, param_columns, connect_scheduler, local_cluster, run_sweep
from .spec import SweepSpec, design_points, load_spec, parse_spec

__all__ = ["SweepSpec", "load_spec", "parse_spec", "design_points", "run_sweep", "SweepResult", "param_columns",
           "CORA_COLUMNS", "ISO_COLUMNS", "connect_scheduler", "local_cluster"]
