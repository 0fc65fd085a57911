"""``jaxelbow sweep FILE``: run a TOML sweep definition into a Parquet table (``sweeps/README.md``)."""

from __future__ import annotations

import argparse

from ...errors import InputError

ORDER = 40


def register(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a parameter sweep defined in a TOML file -> Parquet table",
        description="Run the sweep defined in FILE (see sweeps/README.md) in chunks of float32 simulations "
        "scored with exact CORA (and ISO/TS 18571 if the file asks), writing one Parquet row per parameter "
        "set. Chunks are written atomically: an interrupted run continues with --resume and loses nothing.",
    )
    p.add_argument("file", metavar="FILE", nargs="?",
                   help="sweep definition (TOML), or the name of a shipped sweep (see --list)")
    p.add_argument("--list", action="store_true", help="list the shipped sweeps and exit")
    p.add_argument("--out", help="output Parquet table (default ./results.parquet in the current folder)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep (skips completed chunks)")
    p.add_argument("--devices", type=int, metavar="N",
                   help="spread chunks over N JAX devices (on CPU: N host devices, set before JAX starts)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run each chunk as a task on this Dask scheduler "
                   "(tcp://host:8786); workers need jaxelbow installed and should cap their threads")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="seconds to wait for the Dask scheduler (default 10)")
    p.add_argument("--limit", type=int, metavar="N", help="only the first N design points (try a file quickly)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def set_host_devices(n: int) -> None:
    """Ask JAX for ``n`` CPU host devices (``jax_num_cpu_devices``); possible only before JAX
    initialises its backends, and not needed where it already has ``n``."""
    import jax

    try:
        jax.config.update("jax_num_cpu_devices", n)
    except RuntimeError:  # backends already initialised: fine if they have enough devices
        if len(jax.devices()) < n:
            raise InputError(f"--devices {n}: JAX is already initialised with {len(jax.devices())} device(s)") from None


def _description(path) -> str:
    """First line of a sweep file's ``[sweep] description``, else the first sentence of its opening comment."""
    import re
    import tomllib

    text = path.read_text(encoding="utf-8")
    try:
        desc = str(tomllib.loads(text).get("sweep", {}).get("description", "")).strip()
    except tomllib.TOMLDecodeError:
        desc = ""
    if desc:
        return desc.splitlines()[0]
    head = []
    for ln in text.splitlines():
        if not ln.startswith("#") or not ln.strip("# "):
            if head:
                break
            continue
        head.append(ln.lstrip("#").strip())
    return re.split(r"(?<=\.)\s", " ".join(head) + " ", maxsplit=1)[0].strip()


def list_sweeps() -> int:
    from ...resources import shipped_sweeps

    found = shipped_sweeps()
    width = max((len(n) for n in found), default=0)
    for name, path in found.items():
        print(f"{name:<{width}}  {_description(path)}")
    return 0


def resolve_sweep_file(name: str):
    """``name`` as a file if it exists, else the shipped sweep of that name (read from its real place,
    so its relative ``../data/...`` references resolve)."""
    from pathlib import Path

    from ...resources import shipped_sweep, shipped_sweeps

    p = Path(name)
    if p.exists():
        return p
    if p.parent == Path(".") and p.suffix in ("", ".toml") and (p.stem in shipped_sweeps()):
        return shipped_sweep(p.stem)
    raise InputError(f"FILE {name}: no such file, and no shipped sweep of that name "
                     f"(shipped: {', '.join(shipped_sweeps()) or 'none'}; see --list)")


def run(args: argparse.Namespace) -> int:
    if args.list:
        return list_sweeps()
    if args.file is None:
        raise InputError("give a sweep FILE (TOML) or the name of a shipped sweep (see jaxelbow sweep --list)")
    from ._common import check_output_dir, check_output_path

    sweep_file = resolve_sweep_file(args.file)
    # before any work; the default goes to the current folder, never into the shipped sweeps/data
    out = check_output_path(args.out or "results.parquet", "--out", explicit=args.out is not None)
    check_output_dir(out.with_name(out.name + ".parts"), "--out")
    if args.devices is not None:
        if args.devices < 1:
            raise InputError(f"--devices {args.devices} must be >= 1")
        if args.scheduler:
            raise InputError("give either --devices or --scheduler, not both")
        set_host_devices(args.devices)
    if args.limit is not None and args.limit < 1:
        raise InputError(f"--limit {args.limit} must be >= 1")
    from ...sweep import connect_scheduler, load_spec, run_sweep

    spec = load_spec(sweep_file)  # every bad input fails here, before any work
    client = connect_scheduler(args.scheduler, args.connect_timeout) if args.scheduler else None
    n_design = spec.n_design if args.limit is None else min(spec.n_design, args.limit)
    n_sets = n_design * len(spec.subjects) * len(spec.conditions)
    print(f"sweep {spec.name}: {n_sets} sets = {n_design} design points x {len(spec.subjects)} subject(s) x "
          f"{len(spec.conditions)} condition(s); chunks of {spec.chunk_size}; float32")
    if spec.reference is not None and spec.outputs.metrics:
        print(f"reference {spec.reference.path}: {', '.join(spec.outputs.metrics)} "
              f"({'corridor bands' if spec.reference.use_corridor_bands else 'CORA a_0/b_0 bands'}; interval = the "
              "reference's range within the record unless cora_options set T_MIN/T_MAX)")
    try:
        res = run_sweep(spec, out, resume=args.resume, devices=args.devices, client=client, limit=args.limit,
                        progress=not args.no_progress)
    finally:
        if client is not None:
            client.close()
    t = res.timings
    if res.chunks_skipped == res.n_chunks and not t:  # --resume on a finished table: nothing ran
        print(f"{res.path}: all {res.n_sets} rows already done; nothing to run")
        return 0
    rate = res.n_sets / res.wall_s if res.wall_s > 0 else float("nan")
    print(f"wrote {res.path}: {res.n_sets} rows, {res.n_chunks} chunks ({res.chunks_skipped} resumed), "
          f"status {res.status_counts}")
    print(f"wall {res.wall_s:.2f} s ({rate:.0f} sets/s incl. compile); simulate {t.get('simulate', 0):.2f} s, "
          f"score {t.get('score', 0):.2f} s, iso {t.get('iso', 0):.2f} s, write {t.get('write', 0):.2f} s")
    return 0
