"""``irod run CASE|PATH.toml [--out DIR] [--quick]``, ``irod run --list``: run a design case end to end.

Built-in cases are the shipped pipeline files (:func:`irod_mb.resources.builtin_pipelines`,
found in an installed wheel or the source tree) and the cases in :data:`CASES`
(``name -> "module:function"``); anything ending in ``.toml`` is a user
pipeline file. A case function takes ``(out_dir: pathlib.Path, quick: bool)``
and returns an exit status.
"""

from __future__ import annotations

import argparse
import importlib
import pathlib

from irod_mb.cli import captured_warnings, run_log
from irod_mb.errors import InputError
from irod_mb.resources import builtin_pipelines, pipeline_file

__all__ = ["CASES", "CASE_TITLES", "add_parser", "list_cases", "run", "write_run_log"]

#: Built-in case studies: name -> "module:function" (``None``: a shipped pipeline file).
CASES: dict[str, str | None] = {
    "hydraulic": "irod_mb.cases.hydraulic:run_case",
    "harvester": None,
    "excavator": None,
}
#: Titles of the built-in cases that are not pipeline files (for ``--list``).
CASE_TITLES = {"hydraulic": "Hydraulic actuator: sensitivity-based robust feedback linearization (chapter 5)"}


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("run", help="run a case study or a pipeline file end to end")
    p.add_argument("case", nargs="?", help="a built-in case (see --list) or PATH.toml")
    p.add_argument("--list", action="store_true", help="print the built-in cases with their titles and exit")
    p.add_argument("--out", type=pathlib.Path, default=None,
                   help="output directory (default: results/<case>)")
    p.add_argument("--quick", action="store_true",
                   help="coarser grids and shorter runs (what the test suite uses)")
    p.set_defaults(func=run)


def run_pipeline(case: str, out: pathlib.Path, quick: bool) -> int:
    """Run a pipeline case and write its outputs (results.json, report.html, animation.html).

    The pictures come from :mod:`viz`, imported here in the command layer
    only: the library (:mod:`irod_mb.cases.pipeline` and below) never imports it.
    """
    from irod_mb.cases.pipeline import run_case

    result = run_case(case, quick=quick)
    result.results["warnings"] = captured_warnings()       # also in DIR/log.txt (see write_run_log)
    writer = importlib.import_module("viz.case_report")
    path = writer.write_case_outputs(result, out)
    timing = result.results["timing_seconds"]
    print(f"{result.spec.name}: results in {path}/ (results.json, report.html, animation.html)")
    for key, d in result.results["designs"].items():
        m = d["metrics"]
        print(f"  {key:8s} {d['parameters']}  gamma={d['gamma']:.5g}  augmented={d['gamma_augmented']:.5g}  "
              f"rms={m['rms_tracking_error']:.4g}  max|sens|={m['max_abs_sensitivity']:.4g}  "
              f"energy={m['control_energy']:.4g} J")
    print("  time: " + ", ".join(f"{k} {v:.1f} s" for k, v in timing.items()))
    return 0


def list_cases() -> int:
    """Print the built-in cases, one ``name  title`` line each (``irod run --list``)."""
    rows = {c.name: c.title for c in builtin_pipelines()}
    rows.update({k: CASE_TITLES.get(k, k) for k, v in CASES.items() if v is not None})
    width = max(map(len, rows))
    for name in sorted(rows):
        print(f"{name:{width}s}  {rows[name]}")
    return 0


def _is_pipeline(case: str) -> bool:
    """A ``.toml`` path or a shipped pipeline name."""
    return case.endswith(".toml") or CASES.get(case, "") is None or pipeline_file(case) is not None


def _resolve(case: str):
    if _is_pipeline(case):
        return run_pipeline
    if case in CASES:
        target = CASES[case]
    else:
        raise InputError(
            f"unknown case {case!r}: expected one of {', '.join(_case_names())} (irod run --list) "
            "or a .toml pipeline file")
    module_name, func_name = target.split(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name == module_name:
            raise InputError(f"case {case!r} is not available in this build ({module_name} missing)") from exc
        raise
    return getattr(module, func_name)


def _case_names() -> list[str]:
    return sorted({c.name for c in builtin_pipelines()} | {k for k, v in CASES.items() if v is not None})


def run(args: argparse.Namespace) -> int:
    if args.list:
        return list_cases()
    if args.case is None:
        raise InputError("give a case to run (irod run --list shows the built-in ones) or a PATH.toml")
    func = _resolve(args.case)
    stem = pathlib.Path(args.case).stem if args.case.endswith(".toml") else args.case
    out = args.out if args.out is not None else pathlib.Path("results") / stem
    if func is run_pipeline:
        status = run_pipeline(args.case, out, args.quick)
    else:
        status = int(func(out, args.quick) or 0)
    write_run_log(out)
    return status


def write_run_log(out: pathlib.Path) -> None:
    """Write the command's log (warnings, progress notes) to ``out/log.txt`` once ``out`` exists."""
    if pathlib.Path(out).is_dir():
        (pathlib.Path(out) / "log.txt").write_text("".join(line + "\n" for line in run_log()))
