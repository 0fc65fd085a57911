"""Traced programs kept on disk between command-line runs (``jax.export``), beside JAX's persistent
compilation cache.

JAX's persistent compilation cache skips XLA's compilation on a second run, but not the tracing
that makes the program it looks up: for the whole-body closed loop that tracing takes seconds.
:func:`cached` wraps a jitted function so that, when the cache is on, the first call in a process
looks for the function's serialized StableHLO (``jax.export``) in ``$JAXELBOW_EXPORT_CACHE`` and calls
it without tracing; on a miss it traces, exports and stores it (written to a temporary file and
renamed). The file name is a hash of the caller's key (the static configuration), the arguments'
tree structure, shapes and dtypes, the x64 flag and the backend; its first line is a hash of the
versions of jaxelbow, JAX, jaxlib and MuJoCo and the content of every file of the installed
jaxelbow package and its shipped data folder: a file with another stamp is exported again and
overwritten, so any change of code or shipped data misses. Only forward calls on concrete arrays
use it (under ``grad``/``vmap``/``jit`` the function runs as usual), and the stored output
structure is ``jax.export``'s own (plain containers; no pickle is loaded). The command line sets
``$JAXELBOW_EXPORT_CACHE`` to a folder inside JAX's persistent cache when it turns that on (``jaxelbow.cli``: ``$JAXELBOW_CACHE_DIR``, empty:
off); without it (library calls) everything traces as usual. Any failure to
read, export or write falls back to the plain jitted call.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import logging
import os
import pickle
from pathlib import Path
from typing import Callable

from .errors import InputError
from .resources import data_dir

__all__ = ["cached", "cache_dir"]

log = logging.getLogger(__name__)


def cache_dir() -> Path | None:
    """``$JAXELBOW_EXPORT_CACHE`` (a folder, set by jaxelbow's command line), else None: off."""
    where = os.environ.get("JAXELBOW_EXPORT_CACHE")
    return Path(where) if where else None


@functools.lru_cache(maxsize=1)
def _package_hash() -> str:
    import jax  # deferred: JAX on first use
    import jaxlib  # deferred: JAX on first use
    import mujoco  # deferred: MuJoCo, when a model is built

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
    ``key``: picklable, everything static that the traced program depends on beyond its arguments.
    Calls under a transformation (``grad``, ``vmap``, an outer ``jit``: traced arguments) go to
    ``fn`` itself: a stored program is a forward computation on concrete arrays."""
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
        import jax  # deferred: JAX on first use

        leaves, tree = jax.tree.flatten(args)
        if any(isinstance(x, jax.core.Tracer) for x in leaves):
            return fn(*args)
        try:  # the tree structure by content (its str() shows MJX's static arrays by address)
            struct = hashlib.sha256(pickle.dumps(tree)).hexdigest()
        except Exception:  # noqa: BLE001 - not picklable: not cached
            return fn(*args)
        sig = (struct, tuple((tuple(getattr(x, "shape", ())), str(getattr(x, "dtype", type(x)))) for x in leaves),
               bool(jax.config.jax_enable_x64), jax.default_backend())
        if sig not in loaded:
            loaded[sig] = _load_or_export(fn, key, tree, sig, leaves, where)
        exp = loaded[sig]
        if exp is not None:
            try:
                return exp.call(*leaves)
            except Exception as e:  # noqa: BLE001 - e.g. a program for another platform: trace instead
                log.debug("export cache: calling the stored program failed (%s); tracing", e)
                loaded[sig] = None
        return fn(*args)

    return call


def _load_or_export(fn, key, tree, sig, leaves, where: Path):
    """The stored program for (key, sig), or a new one exported and stored; None if export fails.

    The file is named by (key, sig); its first line holds the package hash, so a changed package
    overwrites the file instead of adding one. Errors raised by ``fn`` while it is traced (bad
    input) propagate as they are."""
    import jax  # deferred: JAX on first use
    from jax import export  # deferred: JAX on first use

    path = where / (hashlib.sha256(repr((key, sig)).encode()).hexdigest()[:32] + ".bin")
    stamp = _package_hash().encode()
    try:
        blob = path.read_bytes()
        head, _, program = blob.partition(b"\n")
        if head == stamp:
            return export.deserialize(bytearray(program))
    except FileNotFoundError:
        pass
    except Exception as e:  # noqa: BLE001 - unreadable or corrupt: export again and overwrite it
        log.debug("export cache: %s unreadable (%s); exporting again", path, e)

    def flat(*xs):
        return fn(*jax.tree.unflatten(tree, xs))

    try:
        shapes = [jax.ShapeDtypeStruct(x.shape, x.dtype) for x in map(jax.numpy.asarray, leaves)]
        exp = export.export(jax.jit(flat))(*shapes)
        program = exp.serialize()
    except InputError:
        raise
    except Exception as e:  # noqa: BLE001 - a program export cannot hold: not cached
        log.debug("export cache: export failed (%s); tracing as usual", e)
        return None
    try:
        where.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        try:
            tmp.write_bytes(stamp + b"\n" + bytes(program))
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
    except OSError as e:  # a read-only cache: use the program anyway
        log.debug("export cache: could not write %s (%s)", path, e)
    return exp
