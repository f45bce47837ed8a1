"""Independent sympy.physics.mechanics derivations of the two test four-bars.

Written from the geometry in ``urdf/fourbar.urdf`` and
``urdf/fourbar_floating.urdf`` (lengths, masses, inertias, springs), not from
Pinocchio: Kane's method with holonomic loop constraints, linearized by
sympy's ``Linearizer`` in its implicit ``(M, A, B)`` form and solved
numerically, ``A_min = P^T M^-1 A`` (DESIGN.md: ``A_and_B=True`` with
numeric operating values gave a wrong A on a four-bar). The expressions are
evaluated at 60 significant digits: in double precision (and even at 30 digits) they
cancel catastrophically (measured: an equilibrium force of 1e-3 N m instead
of 1e-15, and A[1, 0] = -4e11 instead of -62.2).

Used by ``tests/test_linearize_sympy.py`` and ``bench/linearize.py``.
"""

from __future__ import annotations

import numpy as np
import sympy as sm
import sympy.physics.mechanics as me

__all__ = ["fourbar_ground", "fourbar_floating", "linearize_sympy"]

G = 9.81
A_LEN, B_LEN, C_LEN = 0.3, 0.8, 0.5
M_A, M_B, M_C = 1.0, 2.0, 1.5


def _rod(frame, point, mass, length, name, inertia_mass=None):
    """A slender link of the URDFs: iyy = izz = m0 L^2 / 12, ixx = 4e-4 m0, about the COM.

    ``m0 = inertia_mass`` (default ``mass``): a ``mass`` parameter effect changes the
    mass but keeps the inertia about the COM, as the URDF convention does.
    """
    m0 = mass if inertia_mass is None else inertia_mass
    I = me.inertia(frame, 4e-4 * m0, m0 * length ** 2 / 12, m0 * length ** 2 / 12)
    return me.RigidBody(name, point, frame, mass, (I, point))


def fourbar_ground(independent: str, d: float = 0.8, k: float = 20.0, c: float = 0.5, rest: float = -1.0,
                   m_coupler: float = M_B):
    """Serial crank -> coupler -> rocker, rocker tip pinned to ground at (d, 0, 0).

    Returns ``(kane, coords, speeds, inputs, bodies, loads)`` with coords in
    (crank, coupler, rocker) order; ``independent`` names the independent coordinate.
    """
    q = me.dynamicsymbols("q_crank q_coupler q_rocker")
    u = me.dynamicsymbols("u_crank u_coupler u_rocker")
    tau = me.dynamicsymbols("tau_crank")
    N = me.ReferenceFrame("N")
    Af = N.orientnew("Af", "Axis", [q[0], N.y])
    Bf = Af.orientnew("Bf", "Axis", [q[1], Af.y])
    Cf = Bf.orientnew("Cf", "Axis", [q[2], Bf.y])
    Af.set_ang_vel(N, u[0] * N.y)
    Bf.set_ang_vel(Af, u[1] * Af.y)
    Cf.set_ang_vel(Bf, u[2] * Bf.y)
    O = me.Point("O")
    O.set_vel(N, 0)
    P1 = O.locatenew("P1", A_LEN * Af.x)
    P2 = P1.locatenew("P2", B_LEN * Bf.x)
    P3 = P2.locatenew("P3", C_LEN * Cf.x)
    Ga = O.locatenew("Ga", A_LEN / 2 * Af.x)
    Gb = P1.locatenew("Gb", B_LEN / 2 * Bf.x)
    Gc = P2.locatenew("Gc", C_LEN / 2 * Cf.x)
    for pt, fr, base in ((Ga, Af, O), (P1, Af, O), (Gb, Bf, P1), (P2, Bf, P1), (Gc, Cf, P2), (P3, Cf, P2)):
        pt.v2pt_theory(base, N, fr)
    bodies = [_rod(Af, Ga, M_A, A_LEN, "crank"), _rod(Bf, Gb, m_coupler, B_LEN, "coupler", inertia_mass=M_B),
              _rod(Cf, Gc, M_C, C_LEN, "rocker")]
    loads = [(Ga, -M_A * G * N.z), (Gb, -m_coupler * G * N.z), (Gc, -M_C * G * N.z),
             (Af, (tau - k * (q[0] - rest) - c * u[0]) * N.y)]
    r = P3.pos_from(O)
    config = [r.dot(N.x) - d, r.dot(N.z)]
    vel = [P3.vel(N).dot(N.x), P3.vel(N).dot(N.z)]
    return _kane(N, q, u, ["crank", "coupler", "rocker"], independent, config, vel, bodies, loads), q, u, [tau]


def fourbar_floating(independent: tuple, k_s: float = 4.0e4, c_s: float = 300.0, preload: float = 142.245,
                     k: float = 20.0, c: float = 0.5, rest: float = -1.0, m_carriage: float = 10.0,
                     x_rocker: float = 0.8):
    """Four-bar on a sprung carriage (heave z); the loop closes coupler end = rocker tip.

    Coordinates (heave, crank, coupler, rocker); inputs (tau_crank, ground, ground_rate).
    """
    q = me.dynamicsymbols("q_heave q_crank q_coupler q_rocker")
    u = me.dynamicsymbols("u_heave u_crank u_coupler u_rocker")
    tau, w, wd = me.dynamicsymbols("tau_crank w_ground wd_ground")
    N = me.ReferenceFrame("N")
    Af = N.orientnew("Af", "Axis", [q[1], N.y])
    Bf = Af.orientnew("Bf", "Axis", [q[2], Af.y])
    Cf = N.orientnew("Cf", "Axis", [q[3], N.y])
    Af.set_ang_vel(N, u[1] * N.y)
    Bf.set_ang_vel(Af, u[2] * Af.y)
    Cf.set_ang_vel(N, u[3] * N.y)
    O = me.Point("O")
    O.set_vel(N, 0)
    Oc = O.locatenew("Oc", q[0] * N.z)
    Oc.set_vel(N, u[0] * N.z)
    Gcar = Oc.locatenew("Gcar", 0.4 * N.x - 0.05 * N.z)
    Gcar.set_vel(N, u[0] * N.z)
    mount = Oc.locatenew("mount", 0.4 * N.x)
    mount.set_vel(N, u[0] * N.z)
    R0 = Oc.locatenew("R0", x_rocker * N.x)
    R0.set_vel(N, u[0] * N.z)
    P1 = Oc.locatenew("P1", A_LEN * Af.x)
    P2 = P1.locatenew("P2", B_LEN * Bf.x)
    P3 = R0.locatenew("P3", C_LEN * Cf.x)
    Ga = Oc.locatenew("Ga", A_LEN / 2 * Af.x)
    Gb = P1.locatenew("Gb", B_LEN / 2 * Bf.x)
    Gc = R0.locatenew("Gc", C_LEN / 2 * Cf.x)
    for pt, fr, base in ((Ga, Af, Oc), (P1, Af, Oc), (Gb, Bf, P1), (P2, Bf, P1), (Gc, Cf, R0), (P3, Cf, R0)):
        pt.v2pt_theory(base, N, fr)
    Ncar = N.orientnew("Ncar", "Axis", [0, N.y])
    carriage = me.RigidBody("carriage", Gcar, Ncar, m_carriage, (me.inertia(Ncar, 0.1, 0.6, 0.6), Gcar))
    bodies = [carriage, _rod(Af, Ga, M_A, A_LEN, "crank"), _rod(Bf, Gb, M_B, B_LEN, "coupler"),
              _rod(Cf, Gc, M_C, C_LEN, "rocker")]
    spring = preload - k_s * (q[0] - w) - c_s * (u[0] - wd)
    loads = [(Gcar, -m_carriage * G * N.z), (Ga, -M_A * G * N.z), (Gb, -M_B * G * N.z), (Gc, -M_C * G * N.z),
             (mount, spring * N.z), (Af, (tau - k * (q[1] - rest) - c * u[1]) * N.y)]
    r = P2.pos_from(P3)
    config = [r.dot(N.x), r.dot(N.z)]
    vel = [(P2.vel(N) - P3.vel(N)).dot(N.x), (P2.vel(N) - P3.vel(N)).dot(N.z)]
    names = ["heave", "crank", "coupler", "rocker"]
    return _kane(N, q, u, names, independent, config, vel, bodies, loads), q, u, [tau, w, wd]


def _kane(N, q, u, names, independent, config, vel, bodies, loads):
    ind = [independent] if isinstance(independent, str) else list(independent)
    qi = [q[names.index(n)] for n in ind]
    ui = [u[names.index(n)] for n in ind]
    qd = [x for x in q if x not in qi]
    ud = [x for x in u if x not in ui]
    kd = [qq.diff() - uu for qq, uu in zip(q, u)]
    km = me.KanesMethod(N, q_ind=qi, u_ind=ui, kd_eqs=kd, q_dependent=qd, configuration_constraints=config,
                        u_dependent=ud, velocity_constraints=vel)
    fr, frstar = km.kanes_equations(bodies, loads)
    km._fr_value = fr
    km._qi, km._ui = qi, ui
    return km


def linearize_sympy(km, q, u, inputs, q_values, input_values, timings=None):
    """Numeric ``(A, B)`` of the minimal model from sympy's implicit form.

    Parameters
    ----------
    km : sympy KanesMethod
    q, u : lists of dynamicsymbols (full)
    inputs : list of dynamicsymbols (B column order)
    q_values : sequence of float
        Operating configuration (same order as ``q``).
    input_values : sequence of float
        Operating inputs.
    timings : dict, optional
        Filled with ``linearize`` (symbolic Linearizer call, s) and
        ``evaluate`` (60-digit numeric evaluation and solve, s).

    Returns
    -------
    A, B : ndarray
        On ``[q_ind, u_ind]``; B columns in ``inputs`` order.
    fr_residual : float
        max |generalized active force| at the point with zero speeds (an
        independent equilibrium check).
    phi_residual : float
        max |configuration constraint| at the point.
    """
    import time

    t0 = time.perf_counter()
    t = me.dynamicsymbols._t
    lin = km.to_linearizer()
    lin.r = sm.Matrix(inputs)
    zero_u = {x: 0 for x in u}
    zero_qd = {x.diff(t): 0 for x in q}
    zero_ud = {x.diff(t): 0 for x in u}
    M, A, B = lin.linearize(op_point=[zero_u, zero_qd, zero_ud], A_and_B=False)
    t1 = time.perf_counter()
    # Evaluate at 60 digits: in double precision these long expressions cancel
    # catastrophically (1e-3 errors in the equilibrium force, a wrong A).
    hp = {**{x: sm.Float(float(v), 80) for x, v in zip(q, q_values)},
          **{x: sm.Float(float(v), 80) for x, v in zip(inputs, input_values)}, **zero_u, **zero_qd, **zero_ud}

    def hp_eval(expr):
        return sm.Matrix(expr).xreplace(hp).evalf(60)

    def num(expr):
        return np.array(hp_eval(expr), dtype=float)

    # the implicit-form M can be ill-conditioned: solve at 60 digits too
    Mh = hp_eval(M)
    P = lin.perm_mat
    A_min = np.array((P.T * Mh.LUsolve(hp_eval(A))).evalf(60), dtype=float)
    B_min = np.array((P.T * Mh.LUsolve(hp_eval(B))).evalf(60), dtype=float)
    if timings is not None:
        timings["linearize"] = t1 - t0
        timings["evaluate"] = time.perf_counter() - t1
    fr = num(km._fr_value)
    phi = num(sm.Matrix(km._f_h))
    return A_min, B_min, float(np.max(np.abs(fr))), float(np.max(np.abs(phi))) if phi.size else 0.0
