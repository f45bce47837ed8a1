"""Thesis chapter 5: robust feedback linearization of a hydraulic actuator.

A double-acting cylinder with a four-way spool valve (Table 5.1, eqs.
5.39-5.45) drives a two-mass spring-damper. The fluid density rho is the
uncertain parameter. The outer loop K_track = 1e4 (1 + 3.7 s)/s acts on the
error of x_e (reference x_e = 0.2 + 0.1 sin t m) and asks for a force; the
inner loop linearizes the transformed force output (5.48) and closes
nu = K_inner (y~_des - y~) = K_inner e_f with K_inner = 1e7 (5.51). The
robust design adds the controller's sensitivity model and corrects the spool
position with u = u_nom + K2 u_b, K2 = 1e3, where u_b makes the modelled
output sensitivity obey nu_b = -K_inner y~_b (the negative feedback that the
misprinted 5.59 must mean).

Everything is derived by :mod:`irod_mb.rfl` from the model equations; no
formula of 5.50-5.58 is typed in (they serve as checks in the tests).

Interpretations chosen (also written to ``report.md``)
-------------------------------------------------------
1. Springs: x_p in (5.39) is measured from the operating point of Table 5.1
   (x_p0 = 1.5 m, mid-stroke) and x_e from its rest position, so that the
   Table 5.1 state (x_p = 1.5 m, P_A = P_B = P_s/2, f_a = 0, x_sp = 0, at
   rest) is an equilibrium; chamber volumes use the absolute position.
   Taken literally, (5.39) has no equilibrium with f_a = 0 at x_p = 1.5 m.
2. Initial state: that equilibrium with x_e = 0 and the integrator of K_track
   at 0; the reference starts at 0.2 m, so every run starts with a 0.2 m
   step transient (the thesis gives no other initial condition).
3. Dead volumes are in m^3 (Table 5.1 prints m^-3).
4. The output linearized is y~ of (5.48) (the thesis's choice, not f_a):
   its drift term L_f y~ is identically zero, so y~' = nu (5.49); the force
   loop is first order with gain K_inner.
5. The controller always uses the nominal rho0 = 961.87 kg/m^3; "the
   sensitivity" is d/drho of the closed loop with respect to the plant's rho.
6. The robust controller's sensitivity model (5.5) is driven by the measured
   plant state and by the input actually applied, so u_b solves
   nu_b = (L_g h)_rho (u_nom + K2 u_b) + L_g h u_b
   (see :mod:`irod_mb.rfl.law`). This needs K2 < 2 rho0 here.
7. Metrics over the whole horizon [0, T]: RMS of e = x_e,ref - x_e (m), of
   dx_e/drho (m per kg/m^3) and of df_a/drho (N per kg/m^3).
8. Tolerance band: the range of rho/rho0 (searched by simulation on a log
   scale within ``band_search``) over which the RMS tracking error stays
   within 1.1 times its nominal-rho value; a side that never reaches the
   limit within the search range is reported as censored.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import json
import math
import pathlib
import time
from dataclasses import asdict, dataclass

import numpy as np
import sympy as sp

from irod_mb.errors import InputError
from irod_mb.outdir import staged_dir
from irod_mb.parallel import map_ordered
from irod_mb.progress import Progress
from irod_mb.rfl import (CompiledClosedLoop, build_closed_loop, from_expressions,
                         linearizing_law, simulate)

__all__ = [
    "TABLE_5_1",
    "TABLE_5_2",
    "DESIGNS",
    "HydraulicSettings",
    "plant_equations",
    "hydraulic_law",
    "closed_loop",
    "compiled_model",
    "initial_state",
    "run_design",
    "series",
    "rms",
    "metrics",
    "ideal_force_response",
    "fd_check",
    "tolerance_band",
    "study",
    "run_case",
]

#: Table 5.1 (SI units; dead volumes in m^3, see interpretation 3).
TABLE_5_1: dict[str, float] = dict(
    m_a=10.0, m_e=5.0, k_e=100.0, k_s=100.0, d_o=1000.0, d_s=10.0, d_e=100.0,
    P_s=2e7, P_e=0.0, rho=961.87, beta=1.2485e9, V0_A=1e-4, V0_B=1e-4, w=0.005, C_d=0.62,
    A_A=0.125, A_B=0.125, l_max=3.0, x_p0=1.5,
)

#: Table 5.2 of the thesis (nominal, robust, % improvement).
TABLE_5_2: dict[str, dict[str, float]] = {
    "rms_tracking_error": {"nominal": 2.9330e-7, "robust": 1.2619e-7, "improvement_percent": 56.97},
    "rms_tracking_sensitivity": {"nominal": 6.0487e-5, "robust": 5.6739e-5, "improvement_percent": 6.19},
    "rms_force_sensitivity": {"nominal": 168.93, "robust": 85.460, "improvement_percent": 49.41},
    "tolerance_band": {"nominal": 4.8490e-4, "robust": 5.1693e-4, "improvement_percent": 6.6057},
}

#: Controller data (eq. 5.46, 5.51, section 5.4).
K_P, K_I, K_INNER, K2_ROBUST = 3.7e4, 1e4, 1e7, 1e3

#: Design name -> K2 (None = nominal feedback linearization).
DESIGNS: dict[str, float | None] = {"nominal": None, "robust": K2_ROBUST}

_STATE = ("x_p", "v_p", "x_e", "v_e", "p_A", "p_B")


@dataclass(frozen=True)
class HydraulicSettings:
    """Numerical settings of the study.

    Attributes
    ----------
    t_end : float
        Horizon T, s.
    h : float
        Integrator step, s (Radau IIA, fixed).
    fd_rel_step : float
        Relative rho step of the central finite differences.
    band_limit : float
        Allowed growth of the RMS tracking error (1.1 = 10 %).
    band_search : tuple of float
        Range of rho / rho0 searched for the tolerance band.
    band_log_tol : float
        Bracket width (decades) at which the band search stops.
    newton_tol : float
        Newton stopping test of the integrator (scaled update).
    """

    t_end: float = 10.0
    h: float = 1e-2
    fd_rel_step: float = 1e-3
    band_limit: float = 1.1
    band_search: tuple = (1e-3, 1e6)
    band_log_tol: float = 4e-3
    newton_tol: float = 1e-12

    @classmethod
    def quick(cls) -> "HydraulicSettings":
        """Short horizon, coarser band search (tests, ``--quick``)."""
        return cls(t_end=2.0, h=1e-2, band_log_tol=2e-2)


def plant_equations():
    """The actuator and load model (5.39)-(5.45) as sympy expressions.

    State: x_p (m, from x_p0), v_p (m/s), x_e (m), v_e (m/s), p_A, p_B (Pa,
    deviations from P_s/2). Input: spool position x_sp (m). Parameter: rho.

    Returns
    -------
    dict with keys ``x`` (symbols), ``u``, ``rho``, ``xdot`` (list), ``f_a``,
    ``y_tilde`` (5.48), ``P_A``, ``P_B``, ``Q_A``, ``Q_B``, ``V_A``, ``V_B``.
    """
    x = sp.symbols(" ".join(_STATE), real=True)
    xp, vp, xe, ve, pA, pB = x
    u, rho = sp.symbols("x_sp rho", real=True)
    c = {k: sp.Float(v) for k, v in TABLE_5_1.items()}
    sg = lambda a: sp.Piecewise((1, a > 0), (0, True))  # noqa: E731 - eq. 5.45
    PA, PB = c["P_s"] / 2 + pA, c["P_s"] / 2 + pB
    VA = c["V0_A"] + c["A_A"] * (c["x_p0"] + xp)
    VB = c["V0_B"] + c["A_B"] * (c["l_max"] - c["x_p0"] - xp)
    k = c["C_d"] * c["w"] * u * sp.sqrt(2 / rho)
    QA = k * (sp.sqrt(c["P_s"] - PA) * sg(u) + sp.sqrt(PA - c["P_e"]) * sg(-u))   # 5.43
    QB = k * (sp.sqrt(PB - c["P_e"]) * sg(u) + sp.sqrt(c["P_s"] - PB) * sg(-u))   # 5.44
    fa = c["A_A"] * PA - c["A_B"] * PB                                              # 5.40
    xdot = [vp,
            (fa - c["d_s"] * (vp - ve) - c["d_o"] * vp - c["k_s"] * (xp - xe)) / c["m_a"],   # 5.39
            ve,
            (c["d_s"] * (vp - ve) - c["d_e"] * ve + c["k_s"] * (xp - xe) - c["k_e"] * xe) / c["m_e"],
            c["beta"] / VA * (QA - c["A_A"] * vp),                                      # 5.41
            c["beta"] / VB * (-QB + c["A_B"] * vp)]                                     # 5.42
    y_tilde = fa + c["A_A"] * c["beta"] * sp.log(VA) - c["A_B"] * c["beta"] * sp.log(VB)  # 5.48
    return dict(x=x, u=u, rho=rho, xdot=xdot, f_a=fa, y_tilde=y_tilde, P_A=PA, P_B=PB,
                Q_A=QA, Q_B=QB, V_A=VA, V_B=VB)


@functools.lru_cache(maxsize=None)
def hydraulic_law():
    """(plant dict, LinearizingLaw) for the output y~ of (5.48)."""
    eq = plant_equations()
    sys = from_expressions(eq["xdot"], eq["y_tilde"], eq["x"], eq["u"], eq["rho"])
    law = linearizing_law(sys, [0.0] * 6, TABLE_5_1["rho"])
    return eq, law


def closed_loop(design: str, coupling: str = "applied"):
    """The symbolic closed loop of ``design`` ("nominal" or "robust").

    ``coupling`` selects the robust variant (interpretation 6); "nominal"
    evaluates (5.38) at u_nom instead of the applied input.
    """
    if design not in DESIGNS:
        raise InputError(f"unknown design {design!r}: expected one of {', '.join(DESIGNS)}")
    eq, law = hydraulic_law()
    t, z = sp.symbols("t z", real=True)
    xe = eq["x"][2]
    ref = 0.2 + 0.1 * sp.sin(t)
    e = ref - xe
    f_des = K_I * z + K_P * e                 # K_track = 1e4 (1 + 3.7 s)/s  (5.46)
    nu = K_INNER * (f_des - eq["f_a"])        # (5.51): y~_des - y~ = f_des - f_a
    K2 = DESIGNS[design]
    return build_closed_loop(law, TABLE_5_1["rho"], t, nu, w=[z], wdot=[e], K2=K2,
                             k_b=[K_INNER] if K2 is not None else None, coupling=coupling,
                             outputs={"f_a": eq["f_a"], "x_e": xe, "e": e})


@functools.lru_cache(maxsize=None)
def compiled_model(design: str, coupling: str = "applied") -> CompiledClosedLoop:
    """Compiled closed loop of ``design`` (cached per process)."""
    return closed_loop(design, coupling).compile()


def initial_state(model: CompiledClosedLoop) -> np.ndarray:
    """The Table 5.1 equilibrium (interpretations 1-2): all deviations zero."""
    return np.zeros(model.n)


def _scale(model: CompiledClosedLoop) -> np.ndarray:
    return np.array([1e3 if name in ("p_A", "p_B") else 1.0 for name in model.names])


def run_design(design: str, settings: HydraulicSettings, rho_factor: float = 1.0, *,
               sensitivity: bool = False, h: float | None = None, coupling: str = "applied"):
    """Simulate one design at rho = rho_factor * rho0 (top-level: picklable for executors).

    Returns
    -------
    dict of 1-D arrays: ``t``, ``e``, ``x_e``, ``f_a`` and, with
    ``sensitivity``, ``x_e_rho``, ``f_a_rho`` and ``S`` (N, n); plus ``X`` (N, n).
    """
    model = compiled_model(design, coupling)
    rho = TABLE_5_1["rho"] * rho_factor
    traj = simulate(model, settings.t_end, settings.h if h is None else h, initial_state(model), rho,
                    sensitivity=sensitivity, scale=_scale(model), newton_tol=settings.newton_tol)
    return series(model, traj)


def series(model: CompiledClosedLoop, traj) -> dict:
    """Output time series of a trajectory (see :func:`run_design`)."""
    names = list(model.names)
    out = {"t": traj.t, "X": traj.X, "e": 0.2 + 0.1 * np.sin(traj.t) - traj.X[:, names.index("x_e")],
           "x_e": traj.X[:, names.index("x_e")],
           "f_a": np.array([model.output("f_a", t, X, traj.b) for t, X in zip(traj.t, traj.X)])}
    if traj.S is not None:
        out["S"] = traj.S
        out["x_e_rho"] = traj.S[:, names.index("x_e")]
        out["f_a_rho"] = np.array([model.output_sensitivity("f_a", t, X, S, traj.b)
                                   for t, X, S in zip(traj.t, traj.X, traj.S)])
    return out


def rms(t: np.ndarray, y: np.ndarray) -> float:
    """sqrt(1/T int_0^T y^2 dt), trapezoidal rule."""
    return float(math.sqrt(np.trapezoid(np.square(y), t) / (t[-1] - t[0])))


def metrics(s: dict, x_e_ideal: np.ndarray | None = None) -> dict:
    """RMS tracking error, tracking sensitivity and force sensitivity of one run.

    With ``x_e_ideal`` (:func:`ideal_force_response` on the same grid) also
    ``rms_inner_loop_error``: RMS of x_e - x_e,ideal, the part of the tracking
    error that the hydraulic force loop adds to the outer loop's own error.
    """
    t = s["t"]
    out = {"rms_tracking_error": rms(t, s["e"]),
           "rms_tracking_sensitivity": rms(t, s["x_e_rho"]),
           "rms_force_sensitivity": rms(t, s["f_a_rho"])}
    if x_e_ideal is not None:
        out["rms_inner_loop_error"] = rms(t, s["x_e"] - x_e_ideal)
    return out


class _IdealForceLoop:
    """The outer loop with an ideal force actuator (f_a = f_des): X = (x_p, v_p, x_e, v_e, z)."""

    names = ("x_p", "v_p", "x_e", "v_e", "z")
    n = 5

    def __init__(self):
        c = TABLE_5_1
        ma, me = c["m_a"], c["m_e"]
        ks, ke, d0, ds, de = c["k_s"], c["k_e"], c["d_o"], c["d_s"], c["d_e"]
        self.A = np.array([
            [0, 1, 0, 0, 0],
            [-ks / ma, -(ds + d0) / ma, (ks - K_P) / ma, ds / ma, K_I / ma],
            [0, 0, 0, 1, 0],
            [ks / me, ds / me, -(ks + ke) / me, -(ds + de) / me, 0],
            [0, 0, -1, 0, 0]], float)
        self.B = np.array([0, K_P / ma, 0, 0, 1.0])

    def rhs(self, t, X, b):
        return self.A @ X + self.B * (0.2 + 0.1 * math.sin(t))

    def jac(self, t, X, b):
        return self.A

    def rhs_b(self, t, X, b):
        return np.zeros(5)


def ideal_force_response(settings: HydraulicSettings, h: float | None = None) -> np.ndarray:
    """x_e(t) of the outer loop K_track driving the load with an ideal force, same grid."""
    traj = simulate(_IdealForceLoop(), settings.t_end, settings.h if h is None else h, np.zeros(5),
                    TABLE_5_1["rho"], newton_tol=settings.newton_tol)
    return traj.X[:, 2]


def _fd_task(args):
    design, settings, factor = args
    s = run_design(design, settings, factor)
    return {"t": s["t"], "X": s["X"], "x_e": s["x_e"], "f_a": s["f_a"]}


def fd_check(design: str, settings: HydraulicSettings, aug: dict,
             executor: cf.Executor | None = None) -> dict:
    """Central finite differences of two full simulations at rho0 (1 +- d).

    Parameters
    ----------
    aug : dict
        The augmented-equation run (:func:`run_design` with sensitivity).
    executor : concurrent.futures.Executor, optional
        Runs the two simulations (None = default process pool).

    Returns
    -------
    dict with the FD RMS figures, their relative errors against the augmented
    ones, and the largest state error max_t |S_fd - S| / max_t |S| per state.
    """
    d = settings.fd_rel_step
    plus, minus = map_ordered(_fd_task, [(design, settings, 1 + d), (design, settings, 1 - d)], executor)
    drho = 2 * d * TABLE_5_1["rho"]
    S_fd = (plus["X"] - minus["X"]) / drho
    xe_fd = (plus["x_e"] - minus["x_e"]) / drho
    fa_fd = (plus["f_a"] - minus["f_a"]) / drho
    t = aug["t"]
    rms_xe, rms_fa = rms(t, xe_fd), rms(t, fa_fd)
    a_xe, a_fa = rms(t, aug["x_e_rho"]), rms(t, aug["f_a_rho"])
    S = aug["S"]
    peak = np.max(np.abs(S), axis=0)
    big = peak > 1e-12 * max(peak.max(), 1e-300)
    state_err = np.max(np.abs(S_fd - S), axis=0)[big] / peak[big]
    rms_err = np.sqrt(np.mean((S_fd - S) ** 2, axis=0))[big] / np.sqrt(np.mean(S ** 2, axis=0))[big]
    return {"rel_step": d,
            "rms_tracking_sensitivity_fd": rms_xe, "rms_force_sensitivity_fd": rms_fa,
            "rel_err_rms_tracking_sensitivity": abs(rms_xe - a_xe) / a_xe,
            "rel_err_rms_force_sensitivity": abs(rms_fa - a_fa) / a_fa,
            "max_state_rel_err": float(np.max(state_err)),
            "max_state_rms_rel_err": float(np.max(rms_err)),
            "state_rel_err": {n: float(v) for n, v in zip(np.array(compiled_model(design).names)[big], state_err)},
            "x_e_rho_fd": xe_fd, "f_a_rho_fd": fa_fd}


def _band_task(args):
    design, settings, factor = args
    s = run_design(design, settings, factor)
    return rms(s["t"], s["e"])


def tolerance_band(design: str, settings: HydraulicSettings, e0: float,
                   executor: cf.Executor | None = None, progress: Progress | None = None) -> dict:
    """The rho / rho0 range where RMS tracking error <= band_limit * e0 (interpretation 8).

    A coarse scan (one simulation per decade, run on ``executor``) brackets
    each side, then the Illinois variant of regula falsi on log10(rho/rho0)
    narrows the bracket to ``band_log_tol`` decades.

    Returns
    -------
    dict: ``lower``, ``upper`` (rho/rho0), ``lower_censored``, ``upper_censored``,
    ``half_width`` (min(1 - lower, upper - 1)), ``simulations``.
    """
    lo, hi = settings.band_search
    limit = settings.band_limit * e0
    decades_up = [10.0 ** k for k in range(1, int(round(math.log10(hi))) + 1)]
    first = [lo] + decades_up[:3]     # one parallel batch, then decade by decade
    vals = map_ordered(_band_task, [(design, settings, f) for f in first], executor)
    count = len(first)
    for f in decades_up[3:]:
        if vals[-1] > limit:
            break
        vals.append(_band_task((design, settings, f)))
        count += 1
    if progress is not None:
        progress.update(note=f"{design}: band scan")
    phi = lambda v: v / limit - 1.0  # noqa: E731  (> 0: outside the band)

    def refine(s_in, p_in, s_out, p_out):
        nonlocal count
        side_in, side_out = 0, 0
        while abs(s_out - s_in) > settings.band_log_tol:
            s = s_in - p_in * (s_out - s_in) / (p_out - p_in)
            s = min(max(s, min(s_in, s_out) + 1e-3 * abs(s_out - s_in)),
                    max(s_in, s_out) - 1e-3 * abs(s_out - s_in))
            p = phi(_band_task((design, settings, 10.0 ** s)))
            count += 1
            if p > 0:
                s_out, p_out = s, p
                side_out, side_in = side_out + 1, 0
                if side_out >= 2:
                    p_in *= 0.5
            else:
                s_in, p_in = s, p
                side_in, side_out = side_in + 1, 0
                if side_in >= 2:
                    p_out *= 0.5
        return 10.0 ** s_in

    p0 = phi(e0)
    # lower side
    if phi(vals[0]) <= 0:
        lower, lower_c = lo, True
    else:
        lower, lower_c = refine(0.0, p0, math.log10(lo), phi(vals[0])), False
    # upper side
    upper, upper_c = hi, True
    prev_s, prev_p = 0.0, p0
    for f, v in zip(decades_up, vals[1:]):  # vals may stop early
        if phi(v) > 0:
            upper, upper_c = refine(prev_s, prev_p, math.log10(f), phi(v)), False
            break
        prev_s, prev_p = math.log10(f), phi(v)
    if progress is not None:
        progress.update(note=f"{design}: band [{lower:.4g}, {upper:.4g}] rho0")
    return {"lower": lower, "upper": upper, "lower_censored": lower_c, "upper_censored": upper_c,
            "half_width": min(1.0 - lower, upper - 1.0), "simulations": count,
            "limit_factor": settings.band_limit, "search": list(settings.band_search)}


# ----------------------------------------------------------------------------- outputs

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


INTERPRETATIONS = [
    "x_p in (5.39) is measured from the Table 5.1 operating point x_p0 = 1.5 m and x_e from its rest "
    "position, so the Table 5.1 state (P_A = P_B = P_s/2, f_a = 0, x_sp = 0, at rest) is an equilibrium; "
    "chamber volumes use the absolute position. Literally, (5.39) has no equilibrium with f_a = 0 at x_p = 1.5 m.",
    "Initial state: that equilibrium with x_e = 0 and K_track's integrator at 0; the reference "
    "0.2 + 0.1 sin t starts at 0.2 m, so each run starts with a 0.2 m step transient.",
    "Dead volumes V0_A, V0_B are 1e-4 m^3 (Table 5.1 prints m^-3).",
    "The linearized output is y~ of (5.48), as in the thesis; the tool finds L_f y~ = 0 identically, "
    "so y~' = nu (5.49) and the inner loop is nu = K_inner (f_des - f_a) (5.51).",
    "The controller always uses rho0 = 961.87 kg/m^3; sensitivities are d/drho of the closed loop "
    "with respect to the plant's rho.",
    "Robust design: the controller carries the sensitivity model (5.5) at rho0, driven by the measured "
    "state and the applied input; nu_b = -K_inner y~_b (negative feedback: with 5.59 as printed the model's "
    "y~_b' = nu_b = +K_inner y~_b is unstable); "
    "u = u_nom + K2 u_b with u_b solving (5.38) for that applied input (needs K2 < 2 rho0).",
    "Metrics are RMS values over the whole horizon [0, T] (trapezoidal rule): tracking error "
    "x_e,ref - x_e in m, dx_e/drho in m/(kg/m^3), df_a/drho in N/(kg/m^3).",
    "Tolerance band: the rho/rho0 range (log-scale search by simulation within band_search) where the "
    "RMS tracking error stays <= 1.1 x its value at rho0; a side that never reaches the limit is censored "
    "at the search bound.",
    "Stiff integration: fixed-step two-stage Radau IIA (L-stable) with Newton to round-off; "
    "the sensitivities are the exact derivatives of the discrete scheme, so finite differences of two "
    "runs on the same grid must agree with them; accuracy is shown by step halving.",
]

EXPLANATION = (
    "In (5.39)-(5.51) rho enters only through the sqrt(2/rho) factor of the valve flow, i.e. the inner "
    "loop gain becomes K_inner sqrt(rho0/rho). With K_inner = 1e7 the force loop is so fast that the "
    "force error e_f is set by how fast y~_des moves (dominated by the beta ln V terms of 5.48 when the "
    "piston moves) divided by K_inner, and the force sensitivity is about e_f/(2 rho): small, and the "
    "tracking error hardly depends on rho at all (it is the PI loop's own error). Hence our RMS "
    "sensitivities are orders of magnitude away from Table 5.2 and the 10 % tolerance band is enormous "
    "(rho may grow by a factor of order 1e3 before the error grows by 10 %; it never grows when rho "
    "falls). For this plant the parameter scales the input vector field (g_rho = -g/(2 rho)), so the "
    "controller's sensitivity model stays at xi = 0 and the correction is u = u_nom * 2 rho0/(2 rho0 - K2) "
    "= 2.08 u_nom: a higher effective inner gain. That halves the force error and with it the force "
    "and tracking sensitivities (the thesis: 49 % and 6 %), while the RMS tracking error, dominated by "
    "the outer PI loop and the initial step, barely changes. Table 5.2's tracking error (2.9e-7 m) "
    "cannot be a tracking error of this loop (the PI loop alone leaves ~1e-2 m), so the thesis must "
    "have measured something else; the part of the tracking error that the hydraulic loop adds "
    "(x_e minus the response with an ideal force actuator, rms_inner_loop_error) does fall by about "
    "half, like the thesis's 57 %. The thesis's figures are reproduced in direction, not in magnitude."
)


def _jsonable(d):
    if isinstance(d, dict):
        return {k: _jsonable(v) for k, v in d.items() if not isinstance(v, np.ndarray)}
    if isinstance(d, (list, tuple)):
        return [_jsonable(v) for v in d]
    if isinstance(d, (np.floating, np.integer)):
        return d.item()
    return d


def study(settings: HydraulicSettings, executor: cf.Executor | None = None,
          progress: Progress | None = None) -> tuple[dict, dict, dict]:
    """Run both designs: augmented runs, step check, FD check, tolerance band.

    Returns
    -------
    (results, runs, fds): the JSON-ready results, the time series of the
    augmented runs and the FD series, per design.
    """
    res, runs, fds, timing = {}, {}, {}, {}
    t0 = time.perf_counter()
    ideal = (ideal_force_response(settings), ideal_force_response(settings, settings.h / 2))
    for design in DESIGNS:
        ts = time.perf_counter()
        compiled_model(design)
        timing[f"{design}_symbolic_s"] = time.perf_counter() - ts
        if progress is not None:
            progress.update(note=f"{design}: compiled")
        ts = time.perf_counter()
        s = run_design(design, settings, sensitivity=True)
        timing[f"{design}_simulation_s"] = time.perf_counter() - ts
        if progress is not None:
            progress.update(note=f"{design}: augmented run")
        s["x_e_ideal"] = ideal[0]
        m = metrics(s, ideal[0])
        s2 = run_design(design, settings, sensitivity=True, h=settings.h / 2)
        m2 = metrics(s2, ideal[1])
        step = {k + "_half_step": v for k, v in m2.items()}
        step["max_rel_change"] = max(abs(m2[k] - m[k]) / abs(m[k]) for k in m)
        step["h"] = settings.h
        if progress is not None:
            progress.update(note=f"{design}: step check {step['max_rel_change']:.1e}")
        ts = time.perf_counter()
        fd = fd_check(design, settings, s, executor)
        timing[f"{design}_fd_s"] = time.perf_counter() - ts
        if progress is not None:
            progress.update(note=f"{design}: FD err {fd['rel_err_rms_force_sensitivity']:.1e}")
        ts = time.perf_counter()
        band = tolerance_band(design, settings, m["rms_tracking_error"], executor, progress)
        timing[f"{design}_band_s"] = time.perf_counter() - ts
        res[design] = dict(m, tolerance_band=band, step_check=step,
                           fd_check={k: v for k, v in fd.items() if not k.endswith("_fd")
                                     or k.startswith("rms")},
                           scaled={"rho_times_rms_tracking_sensitivity": TABLE_5_1["rho"] * m["rms_tracking_sensitivity"],
                                   "rho_times_rms_force_sensitivity": TABLE_5_1["rho"] * m["rms_force_sensitivity"]})
        runs[design], fds[design] = s, fd
    res["improvement_percent"] = {
        k: 100.0 * (res["nominal"][k] - res["robust"][k]) / res["nominal"][k]
        for k in ("rms_tracking_error", "rms_tracking_sensitivity", "rms_force_sensitivity",
                  "rms_inner_loop_error")}
    res["improvement_percent"]["tolerance_band_upper"] = 100.0 * (
        res["robust"]["tolerance_band"]["upper"] / res["nominal"]["tolerance_band"]["upper"] - 1.0)
    # interpretation 6, the alternative: (5.38) evaluated at u_nom (augmented run only)
    sv = run_design("robust", settings, sensitivity=True, coupling="nominal")
    mv = metrics(sv, ideal[0])
    res["variants"] = {"robust_coupling_nominal": dict(
        mv, description="robust design with u_b from (5.38) evaluated at u_nom instead of the "
        "applied input (effective gain 1 + K2/(2 rho0) instead of 2 rho0/(2 rho0 - K2))",
        improvement_percent={k: 100.0 * (res["nominal"][k] - mv[k]) / res["nominal"][k] for k in mv})}
    if progress is not None:
        progress.update(note="variant: coupling at u_nom")
    res["thesis"] = TABLE_5_2
    res["settings"] = dict(asdict(settings), K_P=K_P, K_I=K_I, K_inner=K_INNER, K2=K2_ROBUST,
                           rho0=TABLE_5_1["rho"], reference="x_e = 0.2 + 0.1 sin(t) m",
                           integrator="Radau IIA 2-stage, fixed step")
    timing["total_s"] = time.perf_counter() - t0
    res["timing"] = timing
    res["interpretations"] = INTERPRETATIONS
    res["explanation"] = EXPLANATION
    return _jsonable(res), runs, fds


def run_case(out_dir: pathlib.Path, quick: bool, executor: cf.Executor | None = None) -> int:
    """``irod run hydraulic``: write results.json, Figs. 5.4-5.6 and report.md to ``out_dir``.

    Files are written to a temporary directory next to ``out_dir`` which then
    replaces it, so a failed run never leaves half-written results.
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
