"""Timing split of the hydraulic case (thesis ch. 5): symbolic setup, simulation, FD runs.

Run: ``PYTHONPATH=. python bench/hydraulic.py [--quick]``. Prints wall and CPU
seconds (the machine is shared: CPU time is the comparable figure) for

* symbolic setup: deriving the law (Lie derivatives, total derivatives),
  assembling each closed loop, and lambdify/cse compilation;
* one augmented simulation (states + sensitivities) per design;
* the two finite-difference simulations per design (serial);
* the tolerance-band search per design (serial);
* a full ``run_case`` with the default process pool.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from irod_mb.cases import hydraulic as H  # noqa: E402
from irod_mb.parallel import SerialExecutor  # noqa: E402


def timed(label, fn, rows):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    rows.append((label, time.perf_counter() - w, time.process_time() - c))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--skip-run-case", action="store_true")
    args = p.parse_args(argv)
    st = H.HydraulicSettings.quick() if args.quick else H.HydraulicSettings()
    rows = []
    timed("symbolic: derive law (5.37-5.38)", H.hydraulic_law, rows)
    for d in H.DESIGNS:
        cl = timed(f"symbolic: assemble {d} closed loop", lambda: H.closed_loop(d), rows)
        timed(f"symbolic: lambdify+cse {d}", cl.compile, rows)
        H.compiled_model(d)  # warm the cache used below
    ex = SerialExecutor()
    for d in H.DESIGNS:
        s = timed(f"simulate {d} (augmented, T={st.t_end:g} s, h={st.h:g} s)",
                  lambda: H.run_design(d, st, sensitivity=True), rows)
        timed(f"FD runs {d} (2 simulations)", lambda: H.fd_check(d, st, s, ex), rows)
        e0 = H.rms(s["e"], s["t"])
        band = timed(f"tolerance band {d}", lambda: H.tolerance_band(d, st, e0, ex), rows)
        rows[-1] = (rows[-1][0] + f" ({band['simulations']} sims)",) + rows[-1][1:]
    if not args.skip_run_case:
        H.hydraulic_law.cache_clear()
        H.compiled_model.cache_clear()
        with tempfile.TemporaryDirectory() as tmp:
            timed("run_case (default process pool; CPU = this process only)",
                  lambda: H.run_case(pathlib.Path(tmp) / "out", args.quick), rows)
    width = max(len(r[0]) for r in rows)
    print(f"{'step':<{width}}  {'wall s':>8}  {'cpu s':>8}")
    for label, w, c in rows:
        print(f"{label:<{width}}  {w:8.2f}  {c:8.2f}")
    print(json.dumps({r[0]: {"wall_s": round(r[1], 3), "cpu_s": round(r[2], 3)} for r in rows}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
