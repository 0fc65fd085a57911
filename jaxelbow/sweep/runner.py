"""Run a sweep in chunks: simulate (float32) + exact CORA + write one Parquet file per chunk, atomically.

Rows are ordered condition, then subject, then design point; ``set_id`` is the row number in that
order (the table's index), so a table is the same however it was computed. Chunks never span two
conditions (one reference per chunk) and are padded to ``chunk_size`` rows (one compiled shape);
padded rows are dropped before writing.

Stages of one chunk, each a jitted pure function (compiled once per process and configuration,
cached by :func:`_kernels`):

* simulate: the model's ``simulate_channels`` over the chunk (float32), its summary columns
  (:func:`jaxelbow.model.summary_columns`: the elbow's peak hand drop, its time and the final value;
  the body's peak, time and final value of each channel), a finite mask; a row with any non-finite
  sample is status "nonfinite", its outputs NaN. Its trajectory is replaced by the reference before
  scoring, so it cannot poison its chunk. Scored and kept (npz) is the model's first channel.
* score: ``cora_kernel`` (the exact CORA of ``jaxelbow.metrics``) of each row against the condition's
  reference mean, with the corridor's inner/outer band curves when the reference has them and
  ``use_corridor_bands`` is on, else CORA's a_0/b_0 bands.
* ISO/TS 18571 (optional, numpy/numba, per trace, slow) and the write, on the host.

Execution (identical tables, tested): serial on the default device; ``devices=N``: groups of N
chunks stacked on a leading axis sharded over N devices (``NamedSharding``), so each device runs
exactly the serial per-chunk program; Dask: each task one chunk (:func:`compute_chunk` in the
worker, the client writes), a bounded number of tasks in flight.

Output: ``OUT.parts/`` holds ``manifest.json`` and ``chunk-NNNNNN.parquet`` while the sweep runs;
a chunk file exists only when complete (temp file + rename), so ``resume=True`` skips the
existing ones and loses nothing. At the end the parts are streamed into ``OUT`` (atomically) and
removed. Trajectories (``keep_trajectories = "npz"``) go to ``OUT.trajectories/chunk-NNNNNN.npz``.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .. import precision
from .._io import atomic_path, atomic_write, progress as _progress
from ..errors import InputError
from ..execution import Execution, device_mesh, shard
from ..metrics import CoraOptions, CoraRating, IsoRating, cora_kernel
from ..model import column_name, get_model, summary_columns, summary_names
from ..models.body.data import read_body_traces
from ..reference import iso_score, load_references, reference_from_traces, score
from .spec import SweepSpec, condition_params, design_points

__all__ = ["run_sweep", "SweepResult", "param_columns", "CORA_COLUMNS", "ISO_COLUMNS", "compute_chunk",
           "KernelConfig", "connect_scheduler", "local_cluster", "worker_compiles"]



def param_columns(model) -> dict:
    """The model's parameter fields -> Parquet columns (SI, unit in the name)."""
    return {f: column_name(f, model.param_units[f]) for f in model.param_names}
CORA_COLUMNS = {f: f"cora_{f}" for f in CoraRating._fields}
ISO_COLUMNS = {f: f"iso_{f}" for f in IsoRating._fields}
STATUSES = ("ok", "nonfinite")


# --------------------------------------------------------------------------- the per-chunk kernels


@dataclass(frozen=True)
class KernelConfig:
    """Everything static about a chunk computation (hashable: the compile-cache key)."""

    protocol: object  # the model's protocol
    rows: int  # rows per chunk (chunk_size)
    interval: tuple[int, int] | None  # CORA samples [i0, i1) of the simulation grid, None = no scoring
    cora_options: object = None  # CoraOptions with T_MIN/T_MAX cleared (they only pick the interval)
    iso: bool = False
    model: str = "elbow"  # the jaxelbow.model whose first channel is simulated and scored
    score_channels: tuple = ()  # channels returned for scoring on the host (a multi-channel traces reference)


_COMPILES = {"count": 0}


def worker_compiles() -> tuple[int, int]:
    """(process id, number of kernel configurations built in this process): the 'compiled once' check."""
    return os.getpid(), _COMPILES["count"]


@functools.cache
def _kernels(cfg: KernelConfig, mesh=None):
    """(simulate stage, score stage) of ``cfg``, built once per configuration and device mesh."""
    import jax  # deferred: JAX on first use
    import jax.numpy as jnp  # deferred: JAX on first use

    model = get_model(cfg.model)

    protocol = cfg.protocol


    def sim_stage(params, subject):
        g, c = params[0].shape
        chans = model.simulate_channels(params, subject, protocol, execution=Execution(chunk_size=g * c))
        values, index, finite = summary_columns(model.summaries, chans)
        # (G, C, T) [SI]: the model's first channel (the elbow: hand_y), scored and kept; and the
        # channels a traces reference scores on the host
        return chans[model.channels[0]], finite, values, index, {k: chans[k] for k in cfg.score_channels}

    def score_stage(y, finite, x, bands):
        i0, i1 = cfg.interval
        # CORA is scale-free; both sides go in as millimetres (x and bands come so from ref_arrays)
        # because float32 near-ties in the lag search then fall as they did when the tables were first
        # made (in SI some phase ratings moved by one lag step, 0.009)
        ys = jnp.where(finite[..., None], y[..., i0:i1] * 1e3, x[:, None, :])  # non-finite rows: placeholder

        def one_group(xg, bg, yg):
            return jax.vmap(lambda y: cora_kernel(xg, y, (bg[0], bg[1], bg[2], bg[3]), cfg.cora_options))(yg)

        return jax.vmap(one_group, in_axes=(0, 1, 0))(x, bands, ys)

    if mesh is not None:  # each device runs the per-chunk program on its own (1, rows) slice
        from jax.sharding import PartitionSpec as P  # deferred: JAX on first use

        n, g, b = mesh.devices.size, P("sets"), P(None, "sets")
        sim_stage = shard(sim_stage, n, in_specs=(g, g), out_specs=g)
        score_stage = shard(score_stage, n, in_specs=(g, g, g, b), out_specs=g)
    _COMPILES["count"] += 1
    # a model whose simulate_channels compiles itself (per protocol and batch shape: the body) runs
    # it unwrapped, so that the sweep, a population and a user's own calls share one compilation
    own = model.compiles_itself and mesh is None
    return sim_stage if own else jax.jit(sim_stage), jax.jit(score_stage) if cfg.interval is not None else None


def compute_chunk(cfg: KernelConfig, params, subject, x=None, bands=None, sharding=None) -> dict:
    """Run G stacked chunks: ``params``/``subject`` leaves (G, rows) float32, ``x`` (G, n), ``bands``
    (4, G, n) in mm. Returns numpy arrays with leading (G, rows) and stage timings. The same
    function runs in the serial loop, over sharded devices, and inside a Dask worker."""

    with precision.batch():  # the same float32 program whatever the caller's global setting
        return _compute_chunk(cfg, params, subject, x, bands, sharding)


def _compute_chunk(cfg, params, subject, x, bands, sharding):
    import jax  # deferred: JAX on first use

    sim_fn, score_fn = _kernels(cfg, None if sharding is None else sharding[0].mesh)
    if sharding is not None:
        g_sh, b_sh = sharding
        params, subject = jax.device_put((params, subject), g_sh)
        if x is not None:
            x, bands = jax.device_put(x, g_sh), jax.device_put(bands, b_sh)
    timings = {}
    t0 = time.perf_counter()
    y, finite, values, index, extra = jax.block_until_ready(sim_fn(params, subject))
    timings["simulate"] = time.perf_counter() - t0
    out = {"finite": np.asarray(finite), "values": {k: np.asarray(v) for k, v in values.items()},
           "peak_index": {k: np.asarray(v) for k, v in index.items()}, "extra": {k: np.asarray(v) for k, v in extra.items()}}
    if score_fn is not None:
        t0 = time.perf_counter()
        ratings = jax.block_until_ready(score_fn(y, finite, x, bands))
        timings["score"] = time.perf_counter() - t0
        out["cora"] = {f: np.asarray(getattr(ratings, f)) for f in CORA_COLUMNS}
    out["y"] = y  # [m], device array; host copy only if needed (trajectories, ISO)
    out["timings"] = timings
    return out


def _score_host(res: dict, conds, ref) -> None:
    """Exact CORA (float64, on the host) of each group's rows against its condition's multi-channel
    reference (body test traces), into ``res["cora"]`` as the fused scorer would leave it: (G, rows)."""

    per = []
    with precision.analysis():
        for g, cond in enumerate(conds):
            r = ref[cond]
            fin = res["finite"][g]
            resp = {ch: np.where(fin[:, None], np.asarray(res["extra"][ch][g], np.float64), 0.0) for ch in r.channel_names}
            per.append(score(r, resp, "exact"))
    res["cora"] = {f: np.stack([np.asarray(getattr(p, f), np.float32) for p in per]) for f in CORA_COLUMNS}


def _iso_columns(y, finite: np.ndarray, ref, rows: int) -> dict:
    """ISO/TS 18571 of each finite row of ``y`` ([m], full record; or ``{channel: rows}`` for a
    multi-channel reference) against the Reference ``ref``."""

    multi = isinstance(y, dict)
    y = {k: v[:rows] for k, v in y.items()} if multi else y[:rows]
    n = len(next(iter(y.values()))) if multi else len(y)
    cols = {c: np.full(n, np.nan) for c in ISO_COLUMNS.values()}
    for i in np.flatnonzero(finite[:n]):
        r = iso_score(ref, {k: v[i].astype(float) for k, v in y.items()} if multi else y[i].astype(float))
        for f, c in ISO_COLUMNS.items():
            cols[c][i] = getattr(r, f)
    return cols


def _dask_task(cfg, params, subject, x, bands, iso_ref, keep, n_rows):
    """One chunk on a Dask worker: numpy in, numpy out (the client writes)."""
    out = compute_chunk(cfg, params, subject, x, bands)
    y = np.asarray(out.pop("y"))
    if iso_ref is not None:
        t0 = time.perf_counter()
        out["iso"] = _iso_columns(y[0], out["finite"][0], iso_ref, n_rows)
        out["timings"]["iso"] = time.perf_counter() - t0
    out["y"] = y if keep else None
    out["worker"] = worker_compiles()
    return out


# --------------------------------------------------------------------------- scale-out helpers


def connect_scheduler(address: str, timeout: float = 10.0):
    """A Dask ``Client`` for ``address``, or InputError if the scheduler cannot be reached in ``timeout`` s."""
    try:
        from distributed import Client  # deferred: the optional dask extra
    except ImportError:  # pragma: no cover
        raise InputError("--scheduler needs dask[distributed] installed") from None
    try:
        return Client(address, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {address!r} within {timeout:g} s ({type(exc).__name__}: "
                         f"{exc})") from None
    except ValueError as exc:
        raise InputError(f"bad Dask scheduler address {address!r}: {exc}") from None


def worker_env(threads: int = 1) -> dict:
    """Environment for JAX worker processes: one XLA compute thread pool capped to ``threads``."""
    flags = "--xla_cpu_multi_thread_eigen=false" if threads == 1 else ""
    return {"XLA_FLAGS": flags, "OMP_NUM_THREADS": str(threads), "OPENBLAS_NUM_THREADS": str(threads),
            "MKL_NUM_THREADS": str(threads), "JAX_PLATFORMS": os.environ.get("JAX_PLATFORMS", "cpu")}


def local_cluster(n_workers: int = 2, threads_per_worker: int = 1, **kwargs):
    """A ``LocalCluster`` of spawned worker processes with capped threads (workers x threads <= cores)."""
    import dask  # deferred: the optional dask extra
    from distributed import LocalCluster  # deferred: the optional dask extra

    with dask.config.set({"distributed.worker.multiprocessing-method": "spawn"}):
        return LocalCluster(n_workers=n_workers, threads_per_worker=threads_per_worker, processes=True,
                            env=worker_env(threads_per_worker), dashboard_address=None, **kwargs)


# --------------------------------------------------------------------------- planning


@dataclass(frozen=True)
class _Chunk:
    index: int
    condition: str
    start: int  # row offset inside the condition block
    stop: int


@dataclass
class SweepResult:
    path: Path
    n_sets: int
    n_chunks: int
    chunks_skipped: int
    status_counts: dict
    timings: dict = field(default_factory=dict)
    wall_s: float = 0.0
    workers: dict = field(default_factory=dict)  # pid -> kernel builds (Dask)


def _plan(spec: SweepSpec, n_design: int) -> list[_Chunk]:
    block = n_design * len(spec.subjects)
    c = spec.chunk_size
    out = []
    for cond in spec.conditions:
        for s in range(0, block, c):
            out.append(_Chunk(len(out), cond, s, min(s + c, block)))
    return out


class _Inputs:
    """Builds the padded float32 inputs and the metadata of a chunk from the design."""

    def __init__(self, spec: SweepSpec, design: dict, n_design: int):
        self.spec, self.design, self.n_design = spec, design, n_design
        self.model = get_model(spec.model)
        #: Subject field -> (n_subjects,) values; the table's columns carry the same names (SI, unit in the name)
        self.subject_values = {f: np.array([dict(s.values)[f] for s in spec.subjects]) for f in self.model.Subject._fields}
        self.labels = np.array([s.label for s in spec.subjects], dtype=object)
        self.block = n_design * len(spec.subjects)
        self.param_columns = param_columns(self.model)

    def __call__(self, ch: _Chunk):
        model = self.model
        rows = np.arange(ch.start, ch.stop)
        pad = np.concatenate([rows, np.full(self.spec.chunk_size - rows.size, rows[-1])])
        s_idx, d_idx = pad // self.n_design, pad % self.n_design
        p64 = condition_params(self.spec, ch.condition, {k: v[d_idx] for k, v in self.design.items()})
        p32 = model.Params(*(np.asarray(v, np.float32)[None] for v in p64))
        subj = model.Subject(**{f: v[s_idx].astype(np.float32)[None] for f, v in self.subject_values.items()})
        n = rows.size
        meta = {
            "set_id": self.spec.conditions.index(ch.condition) * self.block + rows,
            "design_id": d_idx[:n],
            "chunk": np.full(n, ch.index, np.int32),
            "condition": np.full(n, ch.condition, dtype=object),
            "subject": self.labels[s_idx[:n]],
        }
        meta.update({f: v[s_idx[:n]] for f, v in self.subject_values.items()})
        meta.update({c: np.asarray(getattr(p64, f))[:n] for f, c in self.param_columns.items()})
        return p32, subj, meta


def _frame(meta: dict, out: dict, g: int, protocol, scoring: bool, iso: dict | None, summaries):
    import pandas as pd  # deferred: pandas, slow to import

    n = meta["set_id"].size
    finite = out["finite"][g, :n]
    nan = np.float32(np.nan)
    cols = dict(meta)
    for peak, when, final in summary_names(summaries):
        cols[peak] = np.where(finite, out["values"][peak][g, :n], nan).astype(np.float32)
        cols[when] = np.where(finite, out["peak_index"][when][g, :n] * (protocol.output_dt * 1e3), np.nan)
        cols[final] = np.where(finite, out["values"][final][g, :n], nan).astype(np.float32)
    if scoring:
        for f, c in CORA_COLUMNS.items():
            cols[c] = np.where(finite, out["cora"][f][g, :n], nan).astype(np.float32)
    if iso is not None:
        cols.update({c: v[:n] for c, v in iso.items()})
    cols["status"] = np.where(finite, "ok", "nonfinite").astype(object)
    df = pd.DataFrame(cols)
    for c in ("condition", "subject", "status"):
        df[c] = df[c].astype(str)
    return df.set_index("set_id")


# --------------------------------------------------------------------------- the run


def _reference(spec: SweepSpec):
    """({condition: Reference} on one common interval, core CoraOptions) or (None, None); errors
    before any work. The interval: the reference's range within the record, cut to
    [T_MIN, T_MAX] where cora_options set them (one interval, so one compiled scorer serves all)."""
    if spec.reference is None or not spec.outputs.metrics:
        return None, None


    opts = CoraOptions(**dict(spec.outputs.cora_options))
    lo = -np.inf if opts.T_MIN is None else opts.T_MIN
    hi = np.inf if opts.T_MAX is None else opts.T_MAX
    if spec.reference.kind == "traces":
        return _trace_references(spec, opts, (lo, hi)), dataclasses.replace(opts, T_MIN=None, T_MAX=None)
    refs = load_references(spec.reference.path, spec.protocol, conditions=spec.conditions,
                           mode="corridors" if spec.reference.use_corridor_bands else "mean",
                           interval=(lo, hi), common=True, cora_options=opts, grid_dt=spec.reference.grid_dt)
    return refs, dataclasses.replace(opts, T_MIN=None, T_MAX=None)


def _trace_references(spec: SweepSpec, opts, interval) -> dict:
    """``{condition: Reference}`` of body test traces (``[reference] traces``), each condition's
    channels (the file's, or ``channels``) on its own interval: they are scored on the host."""

    model = get_model(spec.model)
    path = spec.reference.path
    traces = read_body_traces(path)
    weights = dict(spec.reference.weights) or None
    refs = {}
    for c in spec.conditions:
        if c not in traces:
            raise InputError(f"[reference] traces {path}: no traces for condition {c!r} (has {', '.join(traces)})")
        want = spec.reference.channels or tuple(ch for ch in traces[c] if ch in model.channels)
        for ch in want:
            if ch not in model.channels:
                raise InputError(f"[reference] channels: {ch!r} is not a {spec.model} channel "
                                 f"({', '.join(model.channels)})")
            if ch not in traces[c]:
                raise InputError(f"[reference] traces {path}: {c} has no {ch} trace (has {', '.join(traces[c])})")
        if not want:
            raise InputError(f"[reference] traces {path}: {c} has no trace of a {spec.model} channel")
        for ch in weights or {}:
            if ch not in want:
                raise InputError(f"[reference] weights: {ch!r} is not one of the scored channels ({', '.join(want)})")
        refs[c] = reference_from_traces(c, {ch: traces[c][ch] for ch in want}, spec.protocol, weights=weights,
                                        cora_options=opts, interval=interval, source=path)
    return refs


def _write_manifest(parts: Path, spec: SweepSpec, n_design: int, n_chunks: int) -> None:
    with atomic_write(parts / "manifest.json") as fh:
        json.dump({"fingerprint": spec.fingerprint(), "n_design": n_design, "n_chunks": n_chunks,
                   "chunk_size": spec.chunk_size, "source": spec.source, "name": spec.name}, fh, indent=1)


def _check_manifest(parts: Path, spec: SweepSpec, n_design: int, n_chunks: int) -> None:
    try:
        m = json.loads((parts / "manifest.json").read_text())
    except (OSError, ValueError):
        raise InputError(f"{parts}: no readable manifest.json; cannot resume (delete the folder to start over)") from None
    want = {"fingerprint": spec.fingerprint(), "n_design": n_design, "n_chunks": n_chunks}
    have = {k: m.get(k) for k in want}
    if have != want:
        raise InputError(f"{parts} belongs to a different sweep or --limit ({have} vs {want}); "
                         "delete it or run without --resume into another --out")


def _chunk_path(parts: Path, i: int) -> Path:
    return parts / f"chunk-{i:06d}.parquet"


def run_sweep(spec: SweepSpec, out: str | Path, *, resume: bool = False, devices: int | None = None, client=None,
              limit: int | None = None, progress: bool = True, on_chunk: Callable[[int], None] | None = None,
              max_in_flight: int | None = None) -> SweepResult:
    """Run ``spec`` and write the Parquet table ``out`` (module docstring). Returns a :class:`SweepResult`.

    ``devices``: spread groups of chunks over the first N JAX devices; ``client``: a Dask
    ``distributed.Client`` (one task per chunk); ``limit``: only the first N design points;
    ``on_chunk(i)``: called after chunk i is written (tests use it to interrupt a run).
    """
    wall0 = time.perf_counter()
    out = Path(out)
    if devices is not None and client is not None:
        raise InputError("give either devices or a Dask client, not both")
    design = design_points(spec)
    n_design = spec.n_design
    if limit is not None:
        if not (isinstance(limit, int) and limit >= 1):
            raise InputError(f"limit={limit!r} must be a positive integer")
        n_design = min(n_design, limit)
        design = {k: v[:n_design] for k, v in design.items()}
    ref, core_opts = _reference(spec)
    iso = "iso18571" in spec.outputs.metrics and ref is not None
    keep = spec.outputs.keep_trajectories == "npz"
    chunks = _plan(spec, n_design)
    n_sets = n_design * len(spec.subjects) * len(spec.conditions)

    dev_list = None
    if devices is not None and devices > 1:
        import jax  # deferred: JAX on first use

        avail = jax.devices()
        if len(avail) < devices:
            raise InputError(f"devices={devices} but JAX sees {len(avail)} device(s) ({avail[0].platform}); on CPU "
                             "start with XLA_FLAGS=--xla_force_host_platform_device_count=N (jaxelbow sweep --devices N)")
        dev_list = avail[:devices]

    parts = out.with_name(out.name + ".parts")
    traj_dir = out.with_name(out.name + ".trajectories")
    if parts.exists() and any(parts.iterdir()):
        if not resume:
            raise InputError(f"{parts} holds an unfinished sweep; pass --resume to continue it, or delete the folder")
        _check_manifest(parts, spec, n_design, len(chunks))
    elif resume and out.exists():
        import pyarrow.parquet as pq  # deferred: pyarrow, Parquet only

        pf = pq.ParquetFile(out)
        meta = (pf.schema_arrow.metadata or {}).get(b"jaxelbow_sweep")
        have = json.loads(meta) if meta else {}
        same = (have.get("fingerprint") == spec.fingerprint() and have.get("n_design") == n_design
                and have.get("n_chunks") == len(chunks))
        if not same:
            raise InputError(f"{out} holds the results of a different sweep or --limit; "
                             "run without --resume, or into another --out")
        if pf.metadata.num_rows == n_sets:
            return SweepResult(out, n_sets, len(chunks), len(chunks), {}, {}, time.perf_counter() - wall0)
    parts.mkdir(parents=True, exist_ok=True)
    if not (parts / "manifest.json").exists():
        _write_manifest(parts, spec, n_design, len(chunks))
    done = {i for i in range(len(chunks)) if _chunk_path(parts, i).exists()}
    todo = [c for c in chunks if c.index not in done]

    traces = ref is not None and spec.reference.kind == "traces"
    interval = None if ref is None or traces else (ref[spec.conditions[0]].i0, ref[spec.conditions[0]].i1)
    score_channels = tuple(sorted({ch for r in ref.values() for ch in r.channel_names})) if traces else ()
    cfg = KernelConfig(spec.protocol, spec.chunk_size, interval, core_opts, iso, spec.model, score_channels)
    inputs = _Inputs(spec, design, n_design)
    timings = {"simulate": 0.0, "score": 0.0, "iso": 0.0, "write": 0.0}
    workers: dict = {}


    bar = _progress(total=n_sets, initial=sum(c.stop - c.start for c in chunks if c.index in done), unit="set",
                    enabled=progress, desc=spec.name, unit_scale=True, smoothing=0.05, dynamic_ncols=True)

    def ref_arrays(conds):
        if ref is None or traces:
            return None, None
        x = (np.stack([ref[c].channels[0].mean for c in conds]) * 1e3).astype(np.float32)  # mm: see score_stage
        b = (np.stack([ref[c].bands() for c in conds], axis=1) * 1e3).astype(np.float32)
        return x, b

    def write(ch: _Chunk, meta, res, g, y_host, iso_cols):
        t0 = time.perf_counter()
        n = meta["set_id"].size
        if keep:
            with atomic_path(traj_dir / f"chunk-{ch.index:06d}.npz") as tmp, open(tmp, "wb") as fh:
                np.savez(fh, set_id=meta["set_id"], time_s=np.arange(spec.protocol.n_outputs) * spec.protocol.output_dt,
                         **{f"{inputs.model.channels[0]}_mm": np.asarray(y_host[g, :n] * 1e3, np.float32)})
        df = _frame(meta, res, g, spec.protocol, ref is not None, iso_cols, inputs.model.summaries)
        with atomic_path(_chunk_path(parts, ch.index)) as tmp:
            df.to_parquet(tmp, engine="pyarrow", index=True)  # set_id stored as a column, not a range
        timings["write"] += time.perf_counter() - t0
        bar.update(n)
        if on_chunk is not None:
            on_chunk(ch.index)

    try:
        if client is not None:
            _run_dask(client, todo, inputs, cfg, ref, ref_arrays, keep, iso, write, timings, workers, max_in_flight,
                      traces)
        else:
            group = 1 if dev_list is None else len(dev_list)
            sharding = None
            if dev_list is not None:
                from jax.sharding import NamedSharding, PartitionSpec as P  # deferred: JAX on first use

                mesh = device_mesh(len(dev_list))
                sharding = (NamedSharding(mesh, P("sets")), NamedSharding(mesh, P(None, "sets")))
            for gi in range(0, len(todo), group):
                batch = todo[gi:gi + group]
                built = [inputs(ch) for ch in batch]
                while len(built) < group:  # pad the last group with a copy (results dropped)
                    built.append(built[-1])
                import jax  # deferred: JAX on first use

                p = jax.tree.map(lambda *a: np.concatenate(a), *[b[0] for b in built])
                s = jax.tree.map(lambda *a: np.concatenate(a), *[b[1] for b in built])
                x, b = ref_arrays([ch.condition for ch in batch] + [batch[-1].condition] * (group - len(batch)))
                res = compute_chunk(cfg, p, s, x, b, sharding=sharding)
                for k, v in res.pop("timings").items():
                    timings[k] += v
                if traces:
                    t0 = time.perf_counter()
                    _score_host(res, [ch.condition for ch in batch] + [batch[-1].condition] * (group - len(batch)), ref)
                    timings["score"] += time.perf_counter() - t0
                y_host = np.asarray(res["y"]) if (keep or (iso and not traces)) else None
                for g, ch in enumerate(batch):
                    iso_cols = None
                    if iso:
                        t0 = time.perf_counter()
                        rows_y = {k: v[g] for k, v in res["extra"].items()} if traces else y_host[g]
                        iso_cols = _iso_columns(rows_y, res["finite"][g], ref[ch.condition], built[g][2]["set_id"].size)
                        timings["iso"] += time.perf_counter() - t0
                    write(ch, built[g][2], res, g, y_host, iso_cols)
    finally:
        bar.close()

    t0 = time.perf_counter()
    _assemble(parts, out, len(chunks))
    timings["assemble"] = time.perf_counter() - t0
    import pyarrow.parquet as pq  # deferred: pyarrow, Parquet only

    counts = pq.read_table(out, columns=["status"]).column("status").value_counts().to_pylist()
    status = {s: 0 for s in STATUSES} | {d["values"]: int(d["counts"]) for d in counts}
    return SweepResult(out, n_sets, len(chunks), len(done), status, timings, time.perf_counter() - wall0, workers)


def _run_dask(client, todo, inputs, cfg, ref, ref_arrays, keep, iso, write, timings, workers, max_in_flight,
              traces=False):
    from distributed import as_completed  # deferred: the optional dask extra

    n_workers = max(1, len(client.scheduler_info().get("workers", {})))
    window = max_in_flight or 2 * n_workers
    pending = iter(todo)
    meta_of = {}

    def submit(ch):
        p, s, meta = inputs(ch)
        x, b = ref_arrays([ch.condition])
        iso_ref = ref[ch.condition] if iso and not traces else None  # traces: rated here, after the chunk
        fut = client.submit(_dask_task, cfg, p, s, x, b, iso_ref, keep, meta["set_id"].size, key=f"jaxelbow-chunk-{ch.index}-{os.getpid()}",
                            pure=False)
        meta_of[fut.key] = (ch, meta)
        return fut

    first = [submit(ch) for _, ch in zip(range(window), pending)]
    ac = as_completed(first)
    for fut in ac:
        res = fut.result()
        ch, meta = meta_of.pop(fut.key)
        for k, v in res.pop("timings").items():
            timings[k] += v
        pid, count = res.pop("worker")
        workers[pid] = count
        if traces:
            t0 = time.perf_counter()
            _score_host(res, [ch.condition], ref)
            timings["score"] += time.perf_counter() - t0
            if iso:
                res["iso"] = _iso_columns({k: v[0] for k, v in res["extra"].items()}, res["finite"][0],
                                          ref[ch.condition], meta["set_id"].size)
        write(ch, meta, res, 0, res["y"], res.get("iso"))
        nxt = next(pending, None)
        if nxt is not None:
            ac.add(submit(nxt))


def _assemble(parts: Path, out: Path, n_chunks: int) -> None:
    """Stream the chunk files, in order, into ``out`` (atomic), then remove the parts folder."""
    import pyarrow.parquet as pq  # deferred: pyarrow, Parquet only

    missing = [i for i in range(n_chunks) if not _chunk_path(parts, i).exists()]
    if missing:
        raise RuntimeError(f"{parts}: chunk(s) {missing[:5]} missing after the run")  # pragma: no cover
    with atomic_path(out) as tmp:
        writer = None
        try:
            for i in range(n_chunks):
                table = pq.read_table(_chunk_path(parts, i))
                if writer is None:  # the sweep's identity travels with the table, for --resume
                    meta = dict(table.schema.metadata or {})
                    meta[b"jaxelbow_sweep"] = (parts / "manifest.json").read_bytes()
                    writer = pq.ParquetWriter(tmp, table.schema.with_metadata(meta))
                writer.write_table(table)
        finally:
            if writer is not None:
                writer.close()
    shutil.rmtree(parts)



