"""The ``irod`` command-line interface.

Each subcommand lives in its own module under :mod:`irod_mb.cli` and
provides ``add_parser(subparsers)``, which registers the parser and sets
``func`` (a callable taking the parsed namespace and returning an exit
status). Errors derived from :class:`irod_mb.errors.IrodError`, and argument
errors, are printed as one line ``error: ...`` on stderr with exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from irod_mb.errors import IrodError

__all__ = ["main", "build_parser"]

#: Subcommand modules, imported when the parser is built.
COMMAND_MODULES = (
    "irod_mb.cli.linearize",
    "irod_mb.cli.synthesize",
    "irod_mb.cli.run",
    "irod_mb.cli.sweep",
    "irod_mb.cli.pareto",
)


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors become one ``error: ...`` line."""

    def error(self, message: str):  # noqa: D401 - argparse API
        raise _UsageError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    """Build the ``irod`` parser with every available subcommand."""
    parser = _Parser(prog="irod", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:  # a subcommand not built yet
            if exc.name != name:
                raise
            continue
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``irod`` and return its exit status."""
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except (_UsageError, IrodError) as exc:
        message = " ".join(str(exc).split())
        print(f"error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
