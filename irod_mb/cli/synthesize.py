"""``irod synthesize PLANT.json [--sensitivity DPLANT.json]... [--order N|full] [--json]``.

PLANT.json holds a generalized plant with COMPleib keys (A, B1, B, C1, C,
D11, D12, D21, D22); each DPLANT.json holds dG/db for one uncertain
parameter in the same keys and shapes. The controller follows thesis
eq. 3.5 (``x_c' = Ac x_c + Bc y, u = Cc x_c + Dc y``). With ``--json`` the
output is one JSON object with the keys ``gamma`` (certified),
``gamma_lower``, ``gamma_lower_method``, ``gamma_lmi_upper``, ``controller``
(``Ac, Bc, Cc, Dc``), ``spectral_abscissa`` and ``seconds``.
"""

from __future__ import annotations

import argparse
import json
import pathlib

from irod_mb.errors import InputError

__all__ = ["add_parser", "run"]


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("synthesize", help="certified (sensitivity) H-infinity controller synthesis")
    p.add_argument("plant", type=pathlib.Path, help="PLANT.json (keys A, B1, B, C1, C, D11, D12, D21, D22)")
    p.add_argument("--sensitivity", type=pathlib.Path, action="append", default=[], metavar="DPLANT.json",
                   help="dG/db for one uncertain parameter (repeat for several)")
    p.add_argument("--order", default="full", help="controller order: an integer >= 0 or 'full' (default)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.set_defaults(func=run)


def _order(text: str):
    if text == "full":
        return "full"
    try:
        k = int(text)
    except ValueError:
        raise InputError(f"--order must be an integer >= 0 or 'full', got {text!r}") from None
    if k < 0:
        raise InputError(f"--order must be >= 0, got {k}")
    return k


def run(args: argparse.Namespace) -> int:
    """Run the synthesis and print the result."""
    from irod_mb.control.plant import GeneralizedPlant
    from irod_mb.control.synthesis import synthesize

    order = _order(args.order)
    plant = GeneralizedPlant.from_compleib(args.plant)
    dplants = []
    for i, path in enumerate(args.sensitivity):
        d = GeneralizedPlant.from_compleib(path)
        dplants.append(d)
    res = synthesize(plant, dplants, order=order)
    if args.json:
        print(json.dumps(res.to_json_dict()))
    else:
        print(f"plant {plant.name}: n={plant.n}, order={res.order}, {len(dplants)} sensitivity block(s)")
        print(f"gamma (certified)   {res.gamma:.6g}")
        print(f"gamma lower bound   {res.gamma_lower:.6g}  ({res.gamma_lower_method})")
        print(f"gamma LMI upper     {res.gamma_lmi_upper:.6g}")
        print(f"spectral abscissa   {res.spectral_abscissa:.6g} 1/s")
        print(f"seconds             {res.seconds:.2f}")
    return 0
