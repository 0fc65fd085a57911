"""The on-disk cache of traced programs (jaxelbow._export_cache): a second process calls the stored
program without tracing the function again, and gets the same numbers."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxelbow import _export_cache


def test_second_wrapper_loads_the_program_without_tracing(tmp_path, monkeypatch):
    monkeypatch.setenv("JAXELBOW_EXPORT_CACHE", str(tmp_path / "export"))
    traces = []

    def make():  # a new function object each time: nothing shared through JAX's in-memory caches
        def f(x, pair):
            traces.append(1)
            return {"s": jnp.sin(x) * pair[0], "t": (x + pair[1],)}

        return f

    args = (jnp.arange(4.0), (jnp.float32(2.0), jnp.ones(4)))
    want = make()(*args)
    traces.clear()
    first = _export_cache.cached(jax.jit(make()), ("test", 1))(*args)
    assert len(traces) == 1 and len(list((tmp_path / "export").glob("*.bin"))) == 1
    second = _export_cache.cached(jax.jit(make()), ("test", 1))(*args)  # as a new process would
    assert len(traces) == 1  # loaded from disk, not traced
    for got in (first, second):
        assert jax.tree.structure(got) == jax.tree.structure(want)
        for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(want)):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6)
    _export_cache.cached(jax.jit(make()), ("test", 2))(*args)  # another configuration: another program
    assert len(traces) == 2 and len(list((tmp_path / "export").glob("*.bin"))) == 2
    # under a transformation the function itself runs: gradients work
    g = jax.grad(lambda x: _export_cache.cached(jax.jit(make()), ("test", 1))(x, args[1])["s"].sum())(args[0])
    np.testing.assert_allclose(np.asarray(g), 2.0 * np.cos(np.arange(4.0)), rtol=1e-6)
    # a file from another package version (its stamp differs) is exported again and overwritten
    for f in (tmp_path / "export").glob("*.bin"):
        f.write_bytes(b"old\n" + f.read_bytes().partition(b"\n")[2])
    n = len(traces)
    _export_cache.cached(jax.jit(make()), ("test", 1))(*args)
    assert len(traces) == n + 1 and len(list((tmp_path / "export").glob("*.bin"))) == 2
    stamps = [f.read_bytes().partition(b"\n")[0] for f in (tmp_path / "export").glob("*.bin")]
    assert stamps.count(b"old") == 1  # the ("test", 2) program, not called again, keeps its old stamp


def test_off_without_the_command_line_switch(monkeypatch):
    monkeypatch.delenv("JAXELBOW_EXPORT_CACHE", raising=False)
    g = jax.jit(lambda x: x + 1)
    assert _export_cache.cached(g, "k") is g
