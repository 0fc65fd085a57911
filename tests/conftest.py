"""Tests run in 64-bit mode (finite-difference checks need it); float32 paths cast explicitly."""

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

# The files whose tests take longest go first. pytest-xdist's `--dist loadfile` hands whole files to
# the two workers in collection order (with `--no-loadscope-reorder`, set in pyproject.toml; its
# default order is by number of tests, which puts most of these long files, with 1 to 11 tests
# each, last, where one of them can be left running alone on one worker at the end). Longest first,
# the other files fill in behind them. With this order a full run under load had its wall time within
# 3 % of half the summed test time (1023 s against 994 s, 2026-12-20); the suite's wall time alone
# did not change measurably (681 s against 680-692 s before), so the old order was not far off
# either. Order from the `--durations` output of full runs on the 2-core CI machine (seconds per
# file, roughly: 280, 165, 140, 130, 125, 75, 50, 40, 35, 35); a file not listed keeps its place.
_LONGEST_FIRST = ("test_uncertainty.py", "test_hierarchical.py", "test_body_mjx.py", "test_body_rollout.py",
                  "test_fit.py", "test_install.py", "test_population_fit_cli.py", "test_baselines.py",
                  "test_body_jerk.py", "test_body_sweep.py")


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(_LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: order within a file kept
