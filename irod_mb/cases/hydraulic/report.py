"""The hydraulic study's outputs: Figs. 5.4-5.6, report.md and results.json, written atomically."""

from __future__ import annotations

import concurrent.futures as cf
import json
import pathlib
import time

from irod_mb.cases.hydraulic.model import HydraulicSettings
from irod_mb.cases.hydraulic.study import study
from irod_mb.errors import InputError
from irod_mb.outdir import staged_dir
from irod_mb.progress import Progress

__all__ = ["run_case"]


def _figures(out: pathlib.Path, runs: dict, fds: dict) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    spec = [("fig5_4_tracking_error.png", "e", "tracking error x_e,ref - x_e [m]",
             "Fig. 5.4: tracking error"),
            ("fig5_5_tracking_sensitivity.png", "x_e_rho", "dx_e/drho [m per kg/m^3]",
             "Fig. 5.5: sensitivity of x_e to rho"),
            ("fig5_6_force_sensitivity.png", "f_a_rho", "df_a/drho [N per kg/m^3]",
             "Fig. 5.6: sensitivity of the force to rho")]
    spec.append(("inner_loop_error.png", "inner", "x_e - x_e(ideal force actuator) [m]",
                 "Tracking deviation added by the hydraulic force loop"))
    for design in runs:
        runs[design]["inner"] = runs[design]["x_e"] - runs[design]["x_e_ideal"]
    for fname, key, ylabel, title in spec:
        fig, ax = plt.subplots(figsize=(7, 4))
        for design, style in (("nominal", "-"), ("robust", "--")):
            s = runs[design]
            ax.plot(s["t"], s[key], style, label=f"{design}" + (" (augmented eqs.)" if key.endswith("_rho") else ""))
            if key.endswith("_rho"):
                fd = fds[design][f"{key}_fd"]
                ax.plot(s["t"][::max(1, len(s["t"]) // 60)], fd[::max(1, len(s["t"]) // 60)], "o",
                        ms=3, mfc="none", label=f"{design} (central FD)")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / fname, dpi=110)
        plt.close(fig)
        files.append(fname)
    return files


def _report(res: dict) -> str:
    th = res["thesis"]
    lines = ["# Hydraulic actuator: nominal vs robust feedback linearization (thesis ch. 5)", "",
             "| metric | ours nominal | ours robust | ours improvement | thesis nominal | thesis robust | thesis improvement |",
             "|---|---|---|---|---|---|---|"]
    for key in ("rms_tracking_error", "rms_tracking_sensitivity", "rms_force_sensitivity"):
        n, r = res["nominal"][key], res["robust"][key]
        lines.append(f"| {key} | {n:.5g} | {r:.5g} | {100 * (n - r) / n:+.2f} % | "
                     f"{th[key]['nominal']:.5g} | {th[key]['robust']:.5g} | "
                     f"{th[key]['improvement_percent']:+.2f} % |")
    n, r = res["nominal"]["rms_inner_loop_error"], res["robust"]["rms_inner_loop_error"]
    lines.append(f"| rms_inner_loop_error (x_e - x_e with ideal force; our analogue of the thesis's "
                 f"tracking-error row) | {n:.5g} | {r:.5g} | {100 * (n - r) / n:+.2f} % | "
                 f"{th['rms_tracking_error']['nominal']:.5g} | {th['rms_tracking_error']['robust']:.5g} | "
                 f"{th['rms_tracking_error']['improvement_percent']:+.2f} % |")
    tb = {d: res[d]["tolerance_band"] for d in ("nominal", "robust")}
    fmt = lambda b: (f"[{'<=' if b['lower_censored'] else ''}{b['lower']:.4g}, "  # noqa: E731
                     f"{'>=' if b['upper_censored'] else ''}{b['upper']:.4g}] rho0")
    lines.append(f"| tolerance band (10 %) | {fmt(tb['nominal'])} | {fmt(tb['robust'])} | "
                 f"upper x{tb['robust']['upper'] / tb['nominal']['upper']:.3g} | "
                 f"+-{th['tolerance_band']['nominal']:.4g} | +-{th['tolerance_band']['robust']:.4g} | "
                 f"{th['tolerance_band']['improvement_percent']:+.2f} % |")
    st = res["settings"]
    lines += ["", "Units: m, m per (kg/m^3), N per (kg/m^3); band as rho/rho0. Improvement = "
              "(nominal - robust) / nominal.", "",
              f"Settings: T = {st['t_end']:g} s, h = {st['h']:g} s ({st['integrator']}), FD step "
              f"rho0 (1 +- {st['fd_rel_step']:g}), band search {st['band_search']} rho0; "
              f"quick = {res.get('quick')}; wall time {res['timing'].get('wall_s', float('nan')):.1f} s.", "",
              "## Checks", ""]
    for d in ("nominal", "robust"):
        fd, st = res[d]["fd_check"], res[d]["step_check"]
        lines.append(f"- {d}: augmented vs central FD (rho0(1 +- {fd['rel_step']:g})): relative error "
                     f"{fd['rel_err_rms_tracking_sensitivity']:.2e} (RMS tracking sens.), "
                     f"{fd['rel_err_rms_force_sensitivity']:.2e} (RMS force sens.), largest state error "
                     f"{fd['max_state_rel_err']:.2e}; step halving h -> h/2 changes the RMS figures by at most "
                     f"{st['max_rel_change']:.2e}.")
    var = res["variants"]["robust_coupling_nominal"]
    lines += ["", "## Variant of interpretation 6", "",
              f"The {var['description']} gives "
              + ", ".join(f"{k} {v:.5g} ({var['improvement_percent'][k]:+.2f} % vs nominal)"
                          for k, v in var.items() if k.startswith("rms_")) + "."]
    lines += ["", "## Why the magnitudes differ from Table 5.2", "", res["explanation"], "",
              "## Interpretations chosen", ""]
    lines += [f"{i + 1}. {s}" for i, s in enumerate(res["interpretations"])]
    lines += ["", "Figures: " + ", ".join(res["figures"]), ""]
    return "\n".join(lines)



def run_case(out_dir: pathlib.Path, quick: bool, executor: cf.Executor | None = None) -> int:
    """``irod run hydraulic``: write results.json, Figs. 5.4-5.6 and report.md to ``out_dir``.

    Files are written to a temporary directory next to ``out_dir`` which then
    replaces it, so a failed run never leaves half-written results.

    Parameters
    ----------
    out_dir : pathlib.Path
        Output directory (replaced as a whole).
    quick : bool
        Short horizon and coarse band search (:meth:`HydraulicSettings.quick`).
    executor : concurrent.futures.Executor, optional
        Runs the finite-difference and band-scan simulations.

    Returns
    -------
    int
        Exit status 0.

    Raises
    ------
    InputError
        ``out_dir`` exists and is not a directory.
    """
    out_dir = pathlib.Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"--out {out_dir} exists and is not a directory; give a directory path")
    settings = HydraulicSettings.quick() if quick else HydraulicSettings()
    wall0, cpu0 = time.perf_counter(), time.process_time()
    with Progress("hydraulic", total=14) as bar:
        res, runs, fds = study(settings, executor, bar)
        with staged_dir(out_dir, {"case": "hydraulic"}) as tmp:
            res["figures"] = _figures(tmp, runs, fds)
            res["timing"]["wall_s"] = time.perf_counter() - wall0
            res["timing"]["cpu_s_main_process"] = time.process_time() - cpu0
            res["quick"] = bool(quick)
            (tmp / "results.json").write_text(json.dumps(res, indent=2) + "\n")
            (tmp / "report.md").write_text(_report(res))
        bar.update(note=f"wrote {out_dir}")
    return 0
