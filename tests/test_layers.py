"""The import direction of the package is a contract (docs/models.md, "Layers"):

    core ← models ← data ← fit / sweep ← report ← cli

A module may import its own layer and those to its left, never one to its right; every import
statement counts, at the top of a file or inside a function. Every module belongs to a layer, so
a new module has to be placed. The package root (``jaxelbow/__init__.py``) is the public facade:
it re-exports names lazily from below and stands outside the layers.
"""

import ast
from pathlib import Path

import pytest

import jaxelbow

ROOT = Path(jaxelbow.__file__).parent

#: layer -> module prefixes under jaxelbow (the longest matching prefix decides)
LAYERS = {
    "core": ("errors", "_io", "_fastmath", "_mjx", "_export_cache", "resources", "control", "integrate", "execution",
             "loop", "model", "structure", "sampling", "metrics", "formats.cfc", "formats.lsdyna", "formats.wpd",
             "testdata", "precision"),
    "models": ("models",),
    "data": ("formats", "reference", "arclength", "synth"),
    "fit": ("fit", "sweep"),
    "report": ("report",),
    "cli": ("cli",),
}
ORDER = list(LAYERS)


def layer_of(module: str) -> str | None:
    parts = module.split(".")[1:]
    best, depth = None, 0
    for name, prefixes in LAYERS.items():
        for prefix in prefixes:
            p = prefix.split(".")
            if parts[:len(p)] == p and len(p) > depth:
                best, depth = name, len(p)
    return best


def _modules():
    for f in sorted(ROOT.rglob("*.py")):
        rel = f.relative_to(ROOT.parent).with_suffix("")
        name = ".".join(rel.parts)
        is_pkg = f.name == "__init__.py"
        yield (name[: -len(".__init__")] if is_pkg else name), f, is_pkg


def _is_module(name: str) -> bool:
    p = ROOT.parent.joinpath(*name.split("."))
    return p.with_suffix(".py").is_file() or (p / "__init__.py").is_file()


def _imports(name: str, path: Path, is_pkg: bool):
    """(imported jaxelbow module, line) of every import statement in the file."""
    package = name if is_pkg else name.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # "from . import x" names a submodule x, or a name of the package itself; "from .m import x" module m
            package_itself = node.module is None or (not node.level and mod == "jaxelbow")
            targets = [f"{mod}.{a.name}" if _is_module(f"{mod}.{a.name}") else mod for a in node.names] \
                if package_itself else [mod]
        else:
            continue
        for t in targets:
            if t.startswith("jaxelbow.") or t == "jaxelbow":
                yield t, node.lineno


def test_every_module_has_a_layer():
    unplaced = [name for name, _, _ in _modules() if name != "jaxelbow" and layer_of(name) is None]
    assert not unplaced, f"place these modules in a layer (tests/test_layers.py LAYERS): {unplaced}"


def test_imports_point_towards_the_core():
    wrong = []
    for name, path, is_pkg in _modules():
        if name == "jaxelbow":
            continue
        here = ORDER.index(layer_of(name))
        for target, line in _imports(name, path, is_pkg):
            if target == "jaxelbow":  # the facade (``from .. import __version__``): imported with any submodule
                continue
            there = layer_of(target)
            assert there is not None, f"{path}:{line}: imports {target}, which is in no layer"
            if ORDER.index(there) > here:
                wrong.append(f"{path.relative_to(ROOT.parent)}:{line} ({layer_of(name)}) imports {target} ({there})")
    assert not wrong, "imports against the layer order:\n" + "\n".join(wrong)


@pytest.mark.parametrize("source, expect", [
    ("from ...cli.commands import fit\n", "jaxelbow.cli.commands"),
    ("def f():\n    from ...cli import main\n", "jaxelbow.cli"),
    ("import jaxelbow.sweep.runner\n", "jaxelbow.sweep.runner"),
    ("from jaxelbow import cli\n", "jaxelbow.cli"),
])
def test_the_check_sees_every_kind_of_import(tmp_path, source, expect):
    """The parser behind the contract finds relative, function-local and absolute imports (a check
    that could not see them could not fail)."""
    f = tmp_path / "m.py"
    f.write_text(source)
    found = [t for t, _ in _imports("jaxelbow.models.elbow.m", f, False)]
    assert found == [expect]
    assert ORDER.index(layer_of(expect)) > ORDER.index("models")


def _local_imports(path: Path):
    """(line number, source line) of every import statement inside a function."""
    src = path.read_text(encoding="utf-8")
    lines = src.split("\n")
    for fn in ast.walk(ast.parse(src)):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    yield node.lineno, lines[node.lineno - 1]


def test_a_function_local_import_in_the_library_says_why():
    """Below the command line, an import inside a function only defers a heavy or optional dependency,
    and says so (``# deferred: why``); anything else is imported at the top, where a cycle would show.
    The command line (``jaxelbow.cli``) defers the library by design, so that ``--help`` and input
    errors answer before JAX is imported (its module docstring)."""
    silent = []
    for name, path, _ in _modules():
        if layer_of(name) == "cli":
            continue
        for lineno, line in _local_imports(path):
            if "# deferred:" not in line:
                silent.append(f"{path.relative_to(ROOT.parent)}:{lineno}: {line.strip()}")
    assert not silent, "function-local imports without a reason:\n" + "\n".join(silent)


def test_the_reason_check_sees_a_silent_local_import(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("import numpy\n\ndef f():\n    import scipy.stats  # deferred: slow\n    from .x import y\n")
    found = [line.strip() for _, line in _local_imports(f)]
    assert found == ["import scipy.stats  # deferred: slow", "from .x import y"]
    assert ["# deferred:" in line for line in found] == [True, False]
