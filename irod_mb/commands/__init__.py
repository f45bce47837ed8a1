"""Subcommands of the ``irod`` command line, one module each."""
