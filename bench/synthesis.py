"""Benchmark of the synthesis: our local optimizer vs a HIFOO-style baseline, same start.

For every problem the start controller is the best certified start of
:func:`irod_mb.control.synthesis.synthesize` (LMI steps (3.25)/(3.31), the nominal
full-order LMI controller, reductions for lower orders). From that start:

* ours: ``synthesize(..., warm_start=start, lmi_starts=False)`` -- direct
  nonsmooth BFGS step + local BMI (nu_gamma, bisection) + certificate;
* baseline: BFGS on the closed-loop H-infinity norm over the controller
  entries (HIFOO-style, :func:`irod_mb.control.synthesis.direct.direct_hinf`) run
  to convergence (1000 iterations or 120 s).

Targets (issue 3): gamma <= 1.01 x baseline at <= its time. Also reported:
the full synthesis (LMIs, lower bounds, local phase) wall time, and the
certified lower bound with its method.

Run: ``PYTHONPATH=. python bench/synthesis.py [--quick]``; writes
``bench/synthesis_results.md``.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time
import warnings

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from irod_mb.control.plant import GeneralizedPlant  # noqa: E402
from irod_mb.control.synthesis import synthesize  # noqa: E402
from irod_mb.control.synthesis.bmi import LFTModel  # noqa: E402
from irod_mb.control.synthesis.core import worst_norm  # noqa: E402
from irod_mb.control.synthesis.direct import direct_hinf  # noqa: E402

from test_synthesis_plants import compleib_entry, dc_motor, two_mass  # noqa: E402

DATA = ROOT / "irod_mb" / "data" / "compleib"
HINFSYN = {"AC4": 0.557291, "AC8": 1.61648, "NN13": 10.1843}
SOF = ["AC1", "AC2", "AC4", "AC8", "AC15", "AC16", "HE1", "HE3", "NN2", "NN4", "NN13", "REA1", "DIS1", "TF1"]


def compleib(name):
    return GeneralizedPlant.from_compleib(DATA / f"{name}.json"), []


def run_case(label, plant, dplants, order):
    t0 = time.perf_counter()
    full = synthesize(plant, dplants, order=order)
    t_full = time.perf_counter() - t0
    # the start both local methods share
    start = synthesize(plant, dplants, order=order, bmi=False, polish=False, lower_bound=False)
    K0 = start.controller
    t1 = time.perf_counter()
    ours = synthesize(plant, dplants, order=order, warm_start=K0, lmi_starts=False, lower_bound=False)
    t_ours = time.perf_counter() - t1
    lfts = [LFTModel.build(plant, dplants, None, K0.nc)]
    t2 = time.perf_counter()
    th, g_base, nfev, _ = direct_hinf(lfts, K0.theta, maxiter=1000, time_limit=120.0)
    t_base = time.perf_counter() - t2
    g_base = worst_norm(lfts, th, fast=False)
    return {
        "problem": label, "n": plant.n, "order": K0.nc, "p": len(dplants),
        "start": start.gamma, "gamma": ours.gamma, "t_ours": t_ours,
        "lower": full.gamma_lower, "lower_method": full.gamma_lower_method,
        "full_gamma": full.gamma, "t_full": t_full,
        "lmi_upper": full.gamma_lmi_upper, "base": g_base, "t_base": t_base, "nfev": nfev,
    }


def fmt(rows, title):
    out = [f"### {title}", "",
           "| problem | n | order | p | start | ours gamma | ours s | baseline gamma | baseline s | "
           "gamma ratio | time ratio | target | full synth gamma | full synth s | lower bound (method) |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            out.append(f"| {r['problem']} | | | | | failed: {r['error'][:80]} | | | | | | | | | |")
            continue
        gr, tr = r["gamma"] / r["base"], r["t_ours"] / max(r["t_base"], 1e-9)
        ok = "yes" if (gr <= 1.01 and tr <= 1.0) else ("gamma only" if gr <= 1.01 else "no")
        out.append(f"| {r['problem']} | {r['n']} | {r['order']} | {r['p']} | {r['start']:.5g} | {r['gamma']:.5g} | "
                   f"{r['t_ours']:.2f} | {r['base']:.5g} | {r['t_base']:.2f} | {gr:.4f} | {tr:.2f} | {ok} | "
                   f"{r['full_gamma']:.5g} | {r['t_full']:.2f} | {r['lower']:.4g} ({r['lower_method']}) |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer problems")
    ap.add_argument("--out", type=pathlib.Path, default=ROOT / "bench" / "synthesis_results.md")
    args = ap.parse_args(argv)
    warnings.filterwarnings("ignore")
    sections = []
    sens = [("two-mass, k", *two_mass()), ("DC motor, J", *dc_motor()), ("AC4, A[0,0]", *compleib_entry()),
            ("AC8, A[0,0] (9 states)", *compleib_entry("AC8"))]
    cases = [(f"{lab} (full)", pl, [d], "full") for lab, pl, d in sens]
    cases += [(f"{lab} (order 1)", pl, [d], 1) for lab, pl, d in sens[:3]]
    rows = []
    for lab, pl, dps, order in (cases[:3] if args.quick else cases):
        try:
            rows.append(run_case(lab, pl, dps, order))
        except Exception as exc:  # noqa: BLE001 - a benchmark row records the failure
            rows.append({"problem": lab, "error": f"{type(exc).__name__}: {exc}"})
        print(fmt(rows[-1:], lab), flush=True)
    sections.append(fmt(rows, "Sensitivity-augmented design (one uncertain parameter)"))
    rows = []
    for name in (SOF[:4] if args.quick else SOF):
        pl, _ = compleib(name)
        try:
            rows.append(run_case(name, pl, [], 0))
        except Exception as exc:  # noqa: BLE001
            rows.append({"problem": name, "error": f"{type(exc).__name__}: {exc}"})
        print(fmt(rows[-1:], name), flush=True)
    sections.append(fmt(rows, "Static output feedback (order 0), COMPleib"))
    rows = []
    for name, ref in HINFSYN.items():
        pl, _ = compleib(name)
        t0 = time.perf_counter()
        r = synthesize(pl, order="full")
        rows.append(f"| {name} | {pl.n} | {r.gamma:.6g} | {ref} | {100 * (r.gamma / ref - 1):+.3f}% | "
                    f"{r.gamma_lower:.5g} | {time.perf_counter() - t0:.2f} |")
    sections.append("### Full order, no sensitivity (vs hinfsyn optimum)\n\n| problem | n | gamma | hinfsyn | "
                    "diff | lower bound | s |\n|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n")
    text = ("# Synthesis benchmark\n\nGenerated by `bench/synthesis.py`"
            f"{' --quick' if args.quick else ''}; times are wall seconds on the shared 2-core machine "
            "(other jobs running), so compare ratios within a row.\n\n" + "\n".join(sections))
    args.out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
