"""``irod run CASE|PATH.toml [--out DIR] [--quick]``: run a design case end to end.

Built-in cases are looked up in :data:`CASES` (``name -> "module:function"``);
anything ending in ``.toml`` is a user pipeline file. The case function takes
``(out_dir: pathlib.Path, quick: bool)`` and returns an exit status.
"""

from __future__ import annotations

import argparse
import importlib
import pathlib

from irod_mb.errors import InputError

__all__ = ["CASES", "add_parser", "run"]

#: Built-in case studies: name -> "module:function".
CASES: dict[str, str] = {
    "hydraulic": "irod_mb.cases.hydraulic:run_case",
    "harvester": "irod_mb.pipeline:run_builtin",
    "excavator": "irod_mb.pipeline:run_builtin",
}


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("run", help="run a case study or a pipeline file end to end")
    p.add_argument("case", help="harvester | excavator | hydraulic | PATH.toml")
    p.add_argument("--out", type=pathlib.Path, default=None,
                   help="output directory (default: results/<case>)")
    p.add_argument("--quick", action="store_true",
                   help="coarser grids and shorter runs (what the test suite uses)")
    p.set_defaults(func=run)


def _resolve(case: str):
    if case.endswith(".toml"):
        target = "irod_mb.pipeline:run_file"
    elif case in CASES:
        target = CASES[case]
    else:
        raise InputError(
            f"unknown case {case!r}: expected one of {', '.join(sorted(CASES))} or a .toml pipeline file")
    module_name, func_name = target.split(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name == module_name:
            raise InputError(f"case {case!r} is not available in this build ({module_name} missing)") from exc
        raise
    return getattr(module, func_name)


def run(args: argparse.Namespace) -> int:
    func = _resolve(args.case)
    stem = pathlib.Path(args.case).stem if args.case.endswith(".toml") else args.case
    out = args.out if args.out is not None else pathlib.Path("results") / stem
    if func.__name__ in ("run_builtin", "run_file"):
        return int(func(args.case, out, args.quick) or 0)
    return int(func(out, args.quick) or 0)
