"""Subcommands of the ``jaxelbow`` CLI, one module each (see :mod:`jaxelbow.cli`)."""
