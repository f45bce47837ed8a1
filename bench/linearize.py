"""Benchmark: one linearization, one parameter derivative, and the references.

For each mechanism in urdf/ that is present (fourbar, fourbar_floating,
harvester, excavator) this prints, measured in the same run:

* ``op``: one operating-point solve (assembly + static equilibrium),
* ``lin``: one linearization at a fixed partition (the inner loop of a design
  sweep), and ``lin+QR`` including the pivoted-QR partition choice,
* ``deriv``: one parameter derivative (nominal solve + 4 re-solved,
  re-linearized points, Richardson step study),
* ``fd``: the reference linearization by central finite differences of the
  KKT constrained forward dynamics on the manifold, its time ratio to ``lin``
  and the largest relative difference in A,
* ``fwd us``: one KKT forward-dynamics call (microseconds), the cost unit
  of the nonlinear simulations,
* four-bar only: sympy.physics.mechanics (Kane + ``Linearizer``, evaluated
  at 60 digits) and its time ratio to ``lin``.

Times are the minimum over repeats (wall clock, this machine, shared cores).
Run: ``PYTHONPATH=. python bench/linearize.py [--quick]``.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time
import timeit

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))          # the sympy oracle lives with the tests

from manifold_oracle import linearize_fd  # noqa: E402

from irod_mb.multibody.derivatives import parameter_derivative  # noqa: E402
from irod_mb.multibody.linearize import linearize  # noqa: E402
from irod_mb.multibody.mechanism import load_mechanism  # noqa: E402
from irod_mb.multibody.operating import find_operating_point  # noqa: E402

MODELS = ["fourbar", "fourbar_floating", "harvester", "excavator"]


def best(fn, number, repeat):
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def bench_model(name: str, quick: bool) -> dict:
    spec = ROOT / "urdf" / f"{name}.toml"
    mech = load_mechanism(spec)
    op = find_operating_point(mech)
    lm = linearize(mech, op)
    rep = 3 if quick else 7
    res = {"name": name, "nv": mech.nv, "m": mech.n_constraints, "order": lm.order}
    res["op"] = best(lambda: find_operating_point(mech, q_guess=op.q), 5, rep)
    res["lin"] = best(lambda: linearize(mech, op, partition=lm.partition), 50 if quick else 200, rep)
    res["lin_qr"] = best(lambda: linearize(mech, op), 50 if quick else 200, rep)
    pname = mech.spec.parameters[0].name if mech.spec.parameters else None
    if pname:
        res["param"] = pname
        res["deriv"] = best(lambda: parameter_derivative(mech, pname, op=op, partition=lm.partition), 3, rep)
    u0, v1 = op.u_vector(mech), np.full(mech.nv, 0.1)
    res["fwd"] = best(lambda: mech.forward_dynamics(op.q, v1, u0, baumgarte=(10.0, 10.0)), 100, rep)
    res["fd"] = best(lambda: linearize_fd(mech, lm, h=1e-5), 3, rep)
    Afd, _ = linearize_fd(mech, lm, h=1e-5)
    res["fd_err"] = float(np.max(np.abs(lm.A - Afd)) / np.max(np.abs(lm.A)))
    if name == "fourbar":
        import sympy_fourbar as sf

        t0 = time.perf_counter()
        km, q, u, r = sf.fourbar_ground(lm.partition.names[0])
        t1 = time.perf_counter()
        tim = {}
        A, B, _, _ = sf.linearize_sympy(km, q, u, r, op.q, [op.u["tau_crank"]], timings=tim)
        t2 = time.perf_counter()
        res["sympy_symbolic"], res["sympy_eval"] = tim["linearize"], tim["evaluate"]
        res["sympy_kane"] = t1 - t0
        res["sympy_lin"] = t2 - t1
        res["sympy_err"] = float(np.max(np.abs(lm.A - A)) / np.max(np.abs(A)))
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    args = ap.parse_args(argv)
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    print(f"# bench/linearize.py  (times: min over repeats, ms unless noted; {stamp})")
    print(f"{'model':18s} {'nv':>3s} {'m':>3s} {'n':>3s} {'op':>8s} {'lin':>8s} {'lin+QR':>8s} "
          f"{'deriv':>8s} {'fd':>8s} {'fd/lin':>7s} {'|dA| fd':>9s} {'fwd us':>7s}")
    rows = []
    for name in MODELS:
        if not (ROOT / "urdf" / f"{name}.toml").is_file():
            print(f"{name:18s} (not present, skipped)")
            continue
        r = bench_model(name, args.quick)
        rows.append(r)
        print(f"{r['name']:18s} {r['nv']:3d} {r['m']:3d} {r['order']:3d} {r['op'] * 1e3:8.3f} {r['lin'] * 1e3:8.3f} "
              f"{r['lin_qr'] * 1e3:8.3f} {r.get('deriv', float('nan')) * 1e3:8.2f} {r['fd'] * 1e3:8.3f} "
              f"{r['fd'] / r['lin']:7.1f} {r['fd_err']:9.1e} {r['fwd'] * 1e6:7.1f}   (deriv w.r.t. {r.get('param', '-')})")
    for r in rows:
        if "sympy_lin" in r:
            tot = r["sympy_kane"] + r["sympy_lin"]
            print(f"\nfour-bar vs sympy.physics.mechanics: Kane derivation {r['sympy_kane']:.2f} s, "
                  f"linearize + 60-digit evaluation {r['sympy_lin']:.2f} s (symbolic Linearizer "
                  f"{r['sympy_symbolic']:.2f} s = {r['sympy_symbolic'] / r['lin']:.3g}x ours, evaluation "
                  f"{r['sympy_eval']:.2f} s); "
                  f"ratio sympy linearize / ours = {r['sympy_lin'] / r['lin']:.3g}x "
                  f"(incl. derivation {tot / r['lin']:.3g}x); max rel |A - A_sympy| = {r['sympy_err']:.1e}")
    target = [r for r in rows if r["name"] == "fourbar"]
    if target:
        t = target[0]["lin"] * 1e3
        print(f"target one four-bar linearization <= 1 ms: {t:.3f} ms -> {'met' if t <= 1.0 else 'MISSED'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
