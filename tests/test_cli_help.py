"""``jaxelbow --help`` stays fast: building the parser imports no JAX (each check in a fresh
interpreter, so this test process's own imports do not interfere)."""

import os
import pkgutil
import subprocess
import sys

import pytest

import jaxelbow.cli.commands

HEAVY = ("jax", "jaxlib")
COMMAND_MODULES = sorted(i.name for i in pkgutil.iter_modules(jaxelbow.cli.commands.__path__) if not i.name.startswith("_"))


def _python(code: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONSTARTUP"}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)


def _heavy_after(statements: str) -> list[str]:
    r = _python(f"import sys\n{statements}\nprint('HEAVY=' + ','.join(m for m in {HEAVY!r} if m in sys.modules))")
    assert r.returncode == 0, r.stderr
    (line,) = [ln for ln in r.stdout.splitlines() if ln.startswith("HEAVY=")]
    return [m for m in line[len("HEAVY="):].split(",") if m]


def test_import_package_imports_no_jax():
    assert _heavy_after("import jaxelbow\nfrom jaxelbow import InputError, __version__") == []


def test_build_parser_imports_no_jax():
    assert _heavy_after("import jaxelbow.cli\njaxelbow.cli.build_parser()") == []


@pytest.mark.parametrize("name", COMMAND_MODULES)
def test_command_module_imports_no_jax_at_module_level(name):
    # names the offending module if the parser test above fails
    heavy = _heavy_after(f"import jaxelbow.cli.commands.{name} as m\nimport argparse\n"
                         "m.register(argparse.ArgumentParser().add_subparsers())")
    assert heavy == [], f"jaxelbow/cli/commands/{name}.py imports {heavy} at import/register time; import it inside run()"


def test_help_lists_the_subcommands():
    names = _python(
        "import argparse, jaxelbow.cli as c\n"
        "p = c.build_parser()\n"
        "(sub,) = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]\n"
        "print(' '.join(sub.choices))"
    )
    assert names.returncode == 0, names.stderr
    commands = names.stdout.split()
    assert {"simulate", "score"} <= set(commands)
    r = subprocess.run([sys.executable, "-m", "jaxelbow.cli", "--help"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("usage: jaxelbow")
    for name in commands:
        assert f"    {name}" in r.stdout, f"subcommand {name!r} missing from --help:\n{r.stdout}"


def test_lazy_package_keeps_its_public_names():
    r = _python(
        "import types, jaxelbow as je\n"
        "from jaxelbow.models.elbow.rollout import simulate\n"
        "assert isinstance(je.simulate, types.FunctionType), je.simulate\n"
        "assert je.simulate is simulate and je.simulate.__module__ == 'jaxelbow.models.elbow.rollout'\n"
        "for n in je.__all__: getattr(je, n)\n"
        "from jaxelbow import InputError, ElbowParams\n"
        "assert je.ElbowParams is ElbowParams and je.models.elbow.presets.BOUNDS is je.BOUNDS\n"
    )
    assert r.returncode == 0, r.stderr
