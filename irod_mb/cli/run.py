"""``irod run CASE|PATH.toml [--out DIR] [--force] [--quick] [--check]``: run a design case end to end.

Built-in cases are looked up in :data:`CASES` (``name -> "module:function"``);
anything ending in ``.toml`` is a user pipeline file. The case function takes
``(out_dir: pathlib.Path, quick: bool)`` and returns an exit status.

Before any computation ``--out`` is checked (:func:`irod_mb.outdir.check_out_dir`):
an existing file, an unwritable location, or an existing folder that no irod
run wrote (no ``.irod-run`` marker) is refused, the last one unless
``--force``. A pipeline file is then validated completely, with the
scenario pre-flight check (:func:`irod_mb.cases.preflight.preflight`);
``--check`` stops there.
"""

from __future__ import annotations

import argparse
import importlib
import pathlib

from irod_mb.errors import InputError

__all__ = ["CASES", "add_parser", "run"]

#: Built-in case studies: name -> "module:function" (``None``: a shipped pipeline file).
CASES: dict[str, str | None] = {
    "hydraulic": "irod_mb.cases.hydraulic:run_case",
    "harvester": None,
    "excavator": None,
}


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("run", help="run a case study or a pipeline file end to end")
    p.add_argument("case", help="harvester | excavator | hydraulic | PATH.toml")
    p.add_argument("--out", type=pathlib.Path, default=None,
                   help="output directory (default: results/<case>)")
    p.add_argument("--force", action="store_true",
                   help="replace an existing --out directory even if no irod run wrote it")
    p.add_argument("--quick", action="store_true",
                   help="coarser grids and shorter runs (what the test suite uses)")
    p.add_argument("--check", action="store_true",
                   help="validate the inputs and --out, run the pre-flight checks, and stop")
    p.set_defaults(func=run)


def run_pipeline(case: str, out: pathlib.Path, quick: bool) -> int:
    """Run a pipeline case and write its outputs (results.json, report.html, animation.html).

    The pictures come from :mod:`viz`, imported here in the command layer
    only: the library (:mod:`irod_mb.cases.pipeline` and below) never imports it.
    """
    from irod_mb.cases.pipeline import run_case

    result = run_case(case, quick=quick)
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


#: Folder of the shipped pipeline files (the same as :data:`irod_mb.cases.pipeline.PIPELINE_DIR`,
#: found here without importing the computation modules, so ``--out`` is checked first).
PIPELINE_DIR = pathlib.Path(__file__).resolve().parents[2] / "pipelines"


def _is_pipeline(case: str) -> bool:
    if case.endswith(".toml") or CASES.get(case, "") is None:
        return True
    if case not in CASES:
        raise InputError(
            f"unknown case {case!r}: expected one of {', '.join(sorted(CASES))} or a .toml pipeline file")
    return False


def _resolve(case: str):
    target = CASES[case]
    module_name, func_name = target.split(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name == module_name:
            raise InputError(f"case {case!r} is not available in this build ({module_name} missing)") from exc
        raise
    return getattr(module, func_name)


def run(args: argparse.Namespace) -> int:
    """Check ``--out`` and the inputs, then run the case (see the module docstring)."""
    from irod_mb.outdir import check_out_dir

    pipeline = _is_pipeline(args.case)
    stem = pathlib.Path(args.case).stem if args.case.endswith(".toml") else args.case
    out = args.out if args.out is not None else pathlib.Path("results") / stem
    if pipeline:
        path = pathlib.Path(args.case) if args.case.endswith(".toml") else PIPELINE_DIR / f"{args.case}.toml"
        check_out_dir(out, force=args.force, inputs=[path])      # before any import of the computation
        from irod_mb.cases.preflight import preflight

        spec = preflight(path, quick=args.quick)
        if args.check:
            print(f"{spec.name}: inputs and --out {out} checked; nothing computed (--check)")
            return 0
        return run_pipeline(str(path), out, args.quick)
    check_out_dir(out, force=args.force)
    if args.check:
        print(f"{args.case}: --out {out} checked; nothing computed (--check)")
        return 0
    return int(_resolve(args.case)(out, args.quick) or 0)
