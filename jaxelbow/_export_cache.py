"""Traced programs kept on disk between command-line runs (``jax.export``), beside JAX's persistent
compilation cache.

JAX's persistent compilation cache skips XLA's compilation on a second run, but not the tracing
that makes the program it looks up: for the whole-body closed loop that tracing takes seconds.
:func:`cached` wraps a jitted function so that, when the cache is on, the first call in a process
looks for the function's serialized StableHLO (``jax.export``) in ``$JAXELBOW_EXPORT_CACHE`` and calls
it without tracing; on a miss it traces, exports and stores it (written to a temporary file and
renamed). The file name is a hash of: the caller's key (the static configuration), the arguments'
tree structure, shapes and dtypes, the versions of jaxelbow, JAX, jaxlib and MuJoCo, the x64 flag,
and the content of every file of the installed jaxelbow package and its shipped data folder, so any change of
code or shipped data misses. The command line sets ``$JAXELBOW_EXPORT_CACHE`` to a folder inside
JAX's persistent cache when it turns that on (``jaxelbow.cli``: ``$JAXELBOW_CACHE_DIR``, empty:
off); without it (library calls) everything traces as usual. Any failure to
read, export or write falls back to the plain jitted call.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
from pathlib import Path
from typing import Callable

__all__ = ["cached", "cache_dir"]


def cache_dir() -> Path | None:
    """``$JAXELBOW_EXPORT_CACHE`` (a folder, set by jaxelbow's command line), else None: off."""
    where = os.environ.get("JAXELBOW_EXPORT_CACHE")
    return Path(where) if where else None


@functools.lru_cache(maxsize=1)
def _package_hash() -> str:
    import importlib.metadata

    import jax
    import jaxlib
    import mujoco

    from .resources import data_dir

    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for name in ("jaxelbow", "mujoco-mjx"):
        try:
            h.update(f"{name}={importlib.metadata.version(name)};".encode())
        except importlib.metadata.PackageNotFoundError:
            h.update(f"{name}=?;".encode())
    h.update(f"jax={jax.__version__};jaxlib={jaxlib.__version__};mujoco={mujoco.__version__};".encode())
    data = data_dir()
    files = sorted(set(root.rglob("*")) | set(data.rglob("*")))  # the wheel holds data/ inside, a checkout beside
    for path in files:
        if path.is_file() and "__pycache__" not in path.parts:
            h.update(str(path).encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def cached(fn: Callable, key) -> Callable:
    """``fn`` (jitted), served from the on-disk export cache when it is on (module docstring).
    ``key``: picklable, everything static that the traced program depends on beyond its arguments."""
    where = cache_dir()
    if where is None:
        return fn
    try:
        key = hashlib.sha256(pickle.dumps(key)).hexdigest()
    except Exception:  # noqa: BLE001 - an unpicklable configuration is not cached
        return fn
    loaded: dict = {}

    @functools.wraps(fn)
    def call(*args):
        import jax

        leaves, tree = jax.tree.flatten(args)
        try:  # the tree structure by content (its str() shows MJX's static arrays by address)
            struct = hashlib.sha256(pickle.dumps(tree)).hexdigest()
        except Exception:  # noqa: BLE001 - not picklable: not cached
            return fn(*args)
        sig = (struct, tuple((tuple(getattr(x, "shape", ())), str(getattr(x, "dtype", type(x)))) for x in leaves))
        if sig not in loaded:
            loaded[sig] = _load_or_export(fn, key, tree, sig, leaves, where)
        exp = loaded[sig]
        if exp is None:
            return fn(*args)
        return jax.tree.unflatten(exp[1], exp[0].call(*leaves))

    return call


def _load_or_export(fn, key, tree, sig, leaves, where: Path):
    import jax
    from jax import export

    name = hashlib.sha256(repr((key, sig, bool(jax.config.jax_enable_x64), _package_hash())).encode()).hexdigest()[:32]
    path = where / f"{name}.bin"
    out_tree = []

    def flat(*xs):
        out, t = jax.tree.flatten(fn(*jax.tree.unflatten(tree, xs)))
        out_tree.append(t)
        return out

    try:
        if path.exists():  # the serialized program, then the pickled output tree structure
            blob = path.read_bytes()
            n = int.from_bytes(blob[:8], "little")
            return export.deserialize(bytearray(blob[8:8 + n])), pickle.loads(blob[8 + n:])
        shapes = [jax.ShapeDtypeStruct(x.shape, x.dtype) for x in map(jax.numpy.asarray, leaves)]
        exp = export.export(jax.jit(flat))(*shapes)
        program = exp.serialize()
        where.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_bytes(len(program).to_bytes(8, "little") + bytes(program) + pickle.dumps(out_tree[0]))
        os.replace(tmp, path)
        return exp, out_tree[0]
    except Exception:  # noqa: BLE001 - any trouble: trace as usual
        return None
