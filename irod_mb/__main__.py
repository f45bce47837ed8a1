"""Run the command-line interface with ``python -m irod_mb``."""

from irod_mb.cli import main

raise SystemExit(main())
