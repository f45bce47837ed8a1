"""``[[exogenous]] type = "force"`` / ``"torque"``: loads at a frame entering as ``J^T f``.

Known answers on a pendulum (static deflection and the linear ``A``, ``B``
entries by hand), the generalized force against virtual work by finite
differences of frame placements, the load stiffness ``d(J^T e)/dq`` of all
four kinds (force/torque, world/frame axis) against finite differences on a
spatial chain, and the linear model's ``B`` column and stiffness against
finite differences of the constrained (KKT) dynamics of a closed four-bar, and a
2R arm's ``B`` column and load stiffness against a sympy virtual-work derivation; a
``[[feed]]`` into a force input through the harvester's design plant.
"""

from __future__ import annotations

import math
import shutil
import types

import numpy as np
import pinocchio as pin
import pytest
from mech_helpers import URDF_DIR
from pendulum_specs import I_HINGE, G, L, M, write_pendulum

from irod_mb.multibody.errors import SpecError, UnknownFrameError
from irod_mb.multibody.linearize import linearize
from irod_mb.multibody.mechanism import load_mechanism
from irod_mb.multibody.operating import assemble, find_operating_point
from irod_mb.multibody.spec import read_spec


def _pendulum(tmp_path, **loads):
    op = "exogenous = { " + ", ".join(f"{k} = {v!r}" for k, v in loads.items()) + " }\nguess = { hinge = 0.0 }"
    mech = load_mechanism(write_pendulum(tmp_path, op=op))
    opp = find_operating_point(mech)
    return mech, opp, linearize(mech, opp)


# ------------------------------------------------------------------ known answers (pendulum)
def test_unloaded_pendulum_linear_entries_by_hand(tmp_path):
    """At theta = 0: A = -m g L / I; B per N at the bob = -L / I (both axes), per N m = 1 / I; displacement 0."""
    _, _, lm = _pendulum(tmp_path)
    assert lm.state_names == ("hinge", "hinge_dot")
    col = {n: lm.B[1, k] for k, n in enumerate(lm.input_names)}
    assert lm.A[1, 0] == pytest.approx(-M * G * L / I_HINGE, rel=1e-10)
    assert col["push"] == pytest.approx(-L / I_HINGE, rel=1e-12)
    assert col["push_body"] == pytest.approx(-L / I_HINGE, rel=1e-12)
    assert col["twist"] == pytest.approx(1.0 / I_HINGE, rel=1e-12)
    assert col["tau"] == pytest.approx(1.0 / I_HINGE, rel=1e-12)
    assert col["ground"] == 0.0
    assert np.all(lm.B[0] == 0.0)
    assert "push_rate" not in lm.input_names       # a load has no rate input


@pytest.mark.parametrize("force", [3.0, -7.5])
def test_world_force_static_deflection(tmp_path, force):
    """-m g L sin(th) - F L cos(th) = 0: tan(th) = -F / (m g); A = (-m g L cos th + F L sin th) / I."""
    _, op, lm = _pendulum(tmp_path, push=force)
    th = op.joint_values["hinge"]
    assert th == pytest.approx(math.atan2(-force, M * G), abs=1e-12)
    assert lm.A[1, 0] == pytest.approx((-M * G * L * math.cos(th) + force * L * math.sin(th)) / I_HINGE, rel=1e-9)
    assert lm.B[1, lm.input_names.index("push")] == pytest.approx(-L * math.cos(th) / I_HINGE, rel=1e-10)
    assert lm.y0[lm.output_names.index("tip_x")] == pytest.approx(-L * math.sin(th), abs=1e-12)


def test_frame_force_static_deflection(tmp_path):
    """A force along the arm's own x axis stays perpendicular to it: sin(th) = -F / (m g), A = -m g L cos th / I."""
    force = 6.0
    _, op, lm = _pendulum(tmp_path, push_body=force)
    th = op.joint_values["hinge"]
    assert th == pytest.approx(math.asin(-force / (M * G)), abs=1e-12)
    assert lm.A[1, 0] == pytest.approx(-M * G * L * math.cos(th) / I_HINGE, rel=1e-9)
    assert lm.B[1, lm.input_names.index("push_body")] == pytest.approx(-L / I_HINGE, rel=1e-10)


def test_torque_static_deflection(tmp_path):
    """-m g L sin(th) + T = 0."""
    torque = 4.0
    _, op, _ = _pendulum(tmp_path, twist=torque)
    assert op.joint_values["hinge"] == pytest.approx(math.asin(torque / (M * G * L)), abs=1e-12)


def test_simulated_step_settles_at_static_deflection(tmp_path):
    """simulate_closed_loop (no feedback) under a 3 N step push: the damped pendulum settles at atan(-F / m g)."""
    from irod_mb.cases.simulate import simulate_closed_loop

    mech = load_mechanism(write_pendulum(tmp_path, damping=4.0, op="guess = { hinge = 0.0 }"))
    op = find_operating_point(mech)
    zero = types.SimpleNamespace(Ac=np.zeros((0, 0)), Bc=np.zeros((0, 1)), Cc=np.zeros((1, 0)), Dc=np.zeros((1, 1)))
    w = np.zeros(len(mech.exogenous))
    w[mech.exogenous.index("push")] = 3.0
    res = simulate_closed_loop(mech, op, zero, ["angle"], ["tau"], lambda t: (w, np.zeros_like(w)), 12.0,
                               n_out=121)
    assert res.q[-1, 0] == pytest.approx(math.atan2(-3.0, M * G), abs=1e-5)
    assert res.q[0, 0] == 0.0


# ------------------------------------------------------------------ independent cross-checks
_CHAIN_URDF = """<?xml version="1.0"?>
<robot name="chain3">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.1 0.0 0.2"/><mass value="2.0"/>
    <inertia ixx="0.05" ixy="0.001" ixz="0" iyy="0.04" iyz="0" izz="0.03"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.3 0.05 0.0"/><mass value="1.5"/>
    <inertia ixx="0.02" ixy="0" ixz="0.002" iyy="0.05" iyz="0" izz="0.04"/></inertial></link>
  <link name="l3"><inertial><origin xyz="0.2 0.0 -0.1"/><mass value="1.0"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0.001" izz="0.02"/></inertial></link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="100" velocity="10"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.1 0 0.4" rpy="0.2 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="100" velocity="10"/></joint>
  <joint name="j3" type="prismatic"><parent link="l2"/><child link="l3"/><origin xyz="0.5 0 0" rpy="0 0.3 0.1"/>
    <axis xyz="1 0 0"/><limit lower="-0.5" upper="0.5" effort="100" velocity="1"/></joint>
  <joint name="jt" type="fixed"><parent link="l3"/><child link="tip"/>
    <origin xyz="0.3 0.1 -0.05" rpy="0.4 0.2 -0.3"/></joint>
</robot>
"""
_CHAIN_LOADS = [("fw", "force", "tip", [0.3, -0.5, 0.8], "world"), ("ff", "force", "tip", [0.6, 0.2, -0.4], "frame"),
                ("tw", "torque", "l3", [0.1, 0.9, 0.3], "world"), ("tf", "torque", "tip", [-0.7, 0.2, 0.5], "frame")]


@pytest.fixture
def chain(tmp_path):
    (tmp_path / "chain3.urdf").write_text(_CHAIN_URDF)
    text = '[mechanism]\nurdf = "chain3.urdf"\ngravity = [0.0, 0.0, 0.0]\n'
    for name, typ, frame, axis, coords in _CHAIN_LOADS:
        text += (f'\n[[exogenous]]\nname = "{name}"\ntype = "{typ}"\nframe = "{frame}"\naxis = {axis}\n'
                 f'coordinates = "{coords}"\n')
    (tmp_path / "chain3.toml").write_text(text)
    return load_mechanism(tmp_path / "chain3.toml")


def _world_direction(mech, q, k):
    """The load's world direction at q, from the spec (normalized) and the frame placement."""
    _, _, frame, axis, coords = _CHAIN_LOADS[k]
    e = np.array(axis) / np.linalg.norm(axis)
    pin.framesForwardKinematics(mech.model, mech.data, q)
    return mech.data.oMf[mech.frame_id(frame)].rotation @ e if coords == "frame" else e


@pytest.mark.parametrize("k", range(4), ids=[c[0] for c in _CHAIN_LOADS])
def test_load_column_is_virtual_work(chain, k):
    """B column g: g . dq = e . dp (force) or e . dtheta (torque), dp and dtheta from placements at q +- h."""
    mech, q, h = chain, np.array([0.4, -0.7, 0.2]), 1e-6
    _, typ, frame, _, _ = _CHAIN_LOADS[k]
    w = np.zeros(4)
    g = mech.static_terms(q, None, w).Bw[:, k]
    e = _world_direction(mech, q, k)
    fid = mech.frame_id(frame)
    for a in range(3):
        dq = np.zeros(3)
        dq[a] = h
        pin.framesForwardKinematics(mech.model, mech.data, q + dq)
        Mp = mech.data.oMf[fid].copy()
        pin.framesForwardKinematics(mech.model, mech.data, q - dq)
        Mm = mech.data.oMf[fid].copy()
        if typ == "force":
            rate = (Mp.translation - Mm.translation) / (2 * h)
        else:
            rate = pin.log3(Mp.rotation @ Mm.rotation.T) / (2 * h)
        assert g[a] == pytest.approx(e @ rate, abs=1e-8)


@pytest.mark.parametrize("k", range(4), ids=[c[0] for c in _CHAIN_LOADS])
def test_load_stiffness_against_finite_differences(chain, k):
    """K = d(w g)/dq of each load kind (no gravity) against central differences of F."""
    mech, q, h = chain, np.array([0.4, -0.7, 0.2]), 1e-6
    w = np.zeros(4)
    w[k] = 3.0
    K = mech.static_terms(q, None, w).K
    Kfd = np.zeros((3, 3))
    for a in range(3):
        dq = np.zeros(3)
        dq[a] = h
        Kfd[:, a] = (mech.static_terms(q + dq, None, w).F - mech.static_terms(q - dq, None, w).F) / (2 * h)
    assert np.abs(Kfd).max() > 0.1
    np.testing.assert_allclose(K, Kfd, atol=1e-8)


@pytest.fixture
def loaded_fourbar(tmp_path):
    for ext in (".toml", ".urdf"):
        shutil.copy(URDF_DIR / f"fourbar{ext}", tmp_path / f"fourbar{ext}")
    p = tmp_path / "fourbar.toml"
    p.write_text(p.read_text() + '\n[[exogenous]]\nname = "push"\ntype = "force"\nframe = "coupler_mid"\n'
                 'axis = [1.0, 0.0, 0.5]\n\n[[exogenous]]\nname = "turn"\ntype = "torque"\nframe = "rocker"\n'
                 'axis = "-y"\ncoordinates = "frame"\n')
    return load_mechanism(p)


def test_closed_chain_B_and_A_against_constrained_dynamics(loaded_fourbar):
    """B columns of the loads and the stiffness row under a load, against finite differences of the KKT dynamics."""
    mech = loaded_fourbar
    w0 = {"push": 12.0, "turn": -3.0}
    op = find_operating_point(mech, w=w0)
    lm = linearize(mech, op)
    (name,) = lm.partition.names
    i = mech.joint_index(name)
    u, w = op.u_vector(mech), op.w_vector(mech)
    zero = np.zeros(mech.nv)
    for k, wname in enumerate(mech.exogenous):
        h = 1e-4
        dw = np.zeros(len(w))
        dw[k] = h
        fd = (mech.forward_dynamics(op.q, zero, u, w + dw)[i] - mech.forward_dynamics(op.q, zero, u, w - dw)[i]) / (2 * h)
        assert lm.B[1, lm.input_names.index(wname)] == pytest.approx(fd, rel=1e-6)
        assert abs(fd) > 1e-3
    h = 1e-5
    qp = assemble(mech, op.q, {name: op.q[i] + h})
    qm = assemble(mech, op.q, {name: op.q[i] - h})
    fd = (mech.forward_dynamics(qp, zero, u, w)[i] - mech.forward_dynamics(qm, zero, u, w)[i]) / (2 * h)
    assert lm.A[1, 0] == pytest.approx(fd, rel=1e-5)
    # the load moves the linear model: without it the stiffness entry differs
    lm0 = linearize(mech, find_operating_point(mech))
    assert abs(lm0.A[1, 0] - lm.A[1, 0]) > 1e-3 * abs(lm.A[1, 0])


def test_displacement_inputs_unchanged(tmp_path):
    """A type-less [[exogenous]] is a displacement; 'type = "displacement"' reads the same."""
    src = (URDF_DIR / "harvester.toml").read_text()
    assert src.count("[[exogenous]]") == 3
    plain = read_spec(URDF_DIR / "harvester.toml", check_urdf=False)
    assert [e.type for e in plain.exogenous_inputs] == ["displacement"] * 3
    shutil.copy(URDF_DIR / "harvester.urdf", tmp_path / "harvester.urdf")
    (tmp_path / "harvester.toml").write_text(src.replace("[[exogenous]]\n", '[[exogenous]]\ntype = "displacement"\n'))
    typed = read_spec(tmp_path / "harvester.toml", check_urdf=False)
    assert typed.exogenous_inputs == plain.exogenous_inputs and typed.exogenous == plain.exogenous


# ------------------------------------------------------------------ bad input
_LOAD = '[[exogenous]]\nname = "push"\ntype = "force"\nframe = "tip"\naxis = "x"\n'


@pytest.mark.parametrize("old, new, match", [
    ('type = "force"', 'type = "pressure"', "'type' must be displacement, force or torque, found 'pressure'"),
    ('axis = "x"', "axis = [0.0, 0.0, 0.0]", "'axis' must be a nonzero finite vector"),
    ('axis = "x"', 'axis = "w"', "'axis' must be x, y, z"),
    ('axis = "x"\n', "", "a force input needs 'axis'"),
    ('frame = "tip"\n', "", "a force input needs 'frame'"),
    ('axis = "x"', 'axis = "x"\ncoordinates = "body"', "'coordinates' must be 'world'"),
    ('axis = "x"', 'axis = "x"\naxes = "world"', r"unknown key\(s\) \['axes'\]"),
])
def test_bad_load_tables(tmp_path, old, new, match):
    path = write_pendulum(tmp_path, extra="\n" + _LOAD.replace(old, new).replace('"push"', '"extra"'))
    with pytest.raises(SpecError, match=match):
        read_spec(path, check_urdf=False)


def test_displacement_with_frame_refused(tmp_path):
    path = write_pendulum(tmp_path, extra='\n[[exogenous]]\nname = "lift"\nframe = "tip"\n')
    with pytest.raises(SpecError, match=r"a displacement input takes no \['frame'\]; for a load at a frame give "
                                        'type = "force" or "torque"'):
        read_spec(path, check_urdf=False)


def test_unknown_and_ground_frames_refused(tmp_path):
    path = write_pendulum(tmp_path, extra="\n" + _LOAD.replace('"push"', '"extra"').replace('"tip"', '"tipp"'))
    with pytest.raises(UnknownFrameError, match=r"\[\[exogenous\]\] 'extra' frame: frame 'tipp' is not in"):
        load_mechanism(path)
    path = write_pendulum(tmp_path, extra="\n" + _LOAD.replace('"push"', '"extra"').replace('"tip"', '"world"'))
    with pytest.raises(SpecError, match="frame 'world' does not move .* a force there does nothing"):
        load_mechanism(path)


@pytest.mark.parametrize("key", ["driven_by", "subtract"])
def test_loads_cannot_drive_elements_or_sensors(tmp_path, key):
    path = write_pendulum(tmp_path)
    text = path.read_text()
    anchor = "damping = 0.0\n" if key == "driven_by" else 'joint = "hinge"\n\n[[sensor]]'
    new = (f'damping = 0.0\n{key} = "push"\n' if key == "driven_by"
           else f'joint = "hinge"\n{key} = "push"\n\n[[sensor]]')
    assert anchor in text
    path.write_text(text.replace(anchor, new, 1))
    with pytest.raises(SpecError, match=f"'{key}' names 'push', a force input; '{key}' needs a displacement"):
        read_spec(path, check_urdf=False)


# ------------------------------------------------------------------ sympy: a 2R arm, by virtual work
_ARM_URDF = """<?xml version="1.0"?>
<robot name="arm2">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.35 0 0"/><mass value="1.0"/>
    <inertia ixx="0.01" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.25 0 0"/><mass value="1.0"/>
    <inertia ixx="0.01" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tip"/>
  <joint name="q1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="100" velocity="10"/></joint>
  <joint name="q2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.7 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="100" velocity="10"/></joint>
  <joint name="tf" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0.5 0 0.1" rpy="0 0.3 0"/></joint>
</robot>
"""


@pytest.mark.parametrize("coords", ["world", "frame"])
def test_two_link_arm_against_sympy(tmp_path, coords):
    """tau_i = e . dp/dq_i with p(q) and R(q) written from the geometry; B = tau, K = w0 dtau/dq (no gravity)."""
    sp = pytest.importorskip("sympy")
    (tmp_path / "arm2.urdf").write_text(_ARM_URDF)
    (tmp_path / "arm2.toml").write_text(
        '[mechanism]\nurdf = "arm2.urdf"\nplanar = "xz"\ngravity = [0.0, 0.0, 0.0]\n\n[[exogenous]]\nname = "f"\n'
        f'type = "force"\nframe = "tip"\naxis = [0.6, 0.0, -0.8]\ncoordinates = "{coords}"\n')
    mech = load_mechanism(tmp_path / "arm2.toml")
    q1, q2 = sp.symbols("q1 q2")

    def Ry(t):
        return sp.Matrix([[sp.cos(t), 0, sp.sin(t)], [0, 1, 0], [-sp.sin(t), 0, sp.cos(t)]])

    p = Ry(q1) * sp.Matrix([0.7, 0, 0]) + Ry(q1 + q2) * sp.Matrix([0.5, 0, 0.1])
    e = sp.Matrix([sp.Rational(3, 5), 0, -sp.Rational(4, 5)])
    if coords == "frame":
        e = Ry(q1 + q2 + sp.Rational(3, 10)) * e
    tau = sp.Matrix([e.dot(p.diff(qi)) for qi in (q1, q2)])
    K = tau.jacobian([q1, q2])
    q, w0 = np.array([0.5, -1.1]), 1.7
    at = {q1: q[0], q2: q[1]}
    st = mech.static_terms(q, None, [w0])
    np.testing.assert_allclose(st.Bw[:, 0], np.array(tau.subs(at), dtype=float).ravel(), rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(st.K, w0 * np.array(K.subs(at), dtype=float), rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(st.F, w0 * st.Bw[:, 0], rtol=1e-13, atol=1e-14)


# ------------------------------------------------------------------ a design plant with a force feed
@pytest.mark.slow
def test_force_input_fed_in_a_design_plant(tmp_path):
    """A [[feed]] into a force input: the assembled plant's terrain -> y response is G (feeds) - W_T."""
    import control

    from irod_mb.cases.casestudy import CaseStudy
    from irod_mb.cases.pipeline_spec import read_pipeline

    (tmp_path / "urdf").mkdir()
    (tmp_path / "pipelines").mkdir()
    shutil.copy(URDF_DIR / "harvester.urdf", tmp_path / "urdf" / "harvester.urdf")
    (tmp_path / "urdf" / "harvester.toml").write_text(
        (URDF_DIR / "harvester.toml").read_text() +
        '\n[[exogenous]]\nname = "header_push"\ntype = "force"\nframe = "header_tip"\naxis = "z"\n')
    text = (URDF_DIR.parent / "pipelines" / "harvester.toml").read_text()
    anchor = "[channels]"
    assert anchor in text
    path = tmp_path / "pipelines" / "harvester.toml"
    path.write_text(text.replace(anchor, '[[feed]]\ninput = "header_push"\nsignal = "terrain"\ndelay = 0.2\n\n'
                                 + anchor, 1))
    spec = read_pipeline(path)
    cm = CaseStudy(spec).model_at({})
    (tmp_path / "pipelines" / "unfed.toml").write_text(text)
    cm0 = CaseStudy(read_pipeline(tmp_path / "pipelines" / "unfed.toml")).model_at({})
    lm, names = cm.lm, list(cm.lm.input_names)
    k = names.index("header_push")
    assert np.abs(lm.B[:, k]).max() > 0 and "header_push_rate" not in names

    def y_of_terrain(P, jw):
        M = P.matrices()
        return (M["C2"] @ np.linalg.solve(jw * np.eye(len(M["A"])) - M["A"], M["B1"]) + M["D21"])[0, 0]

    G = lm.to_statespace()
    sig = spec.signals[0]
    iy = list(lm.output_names).index("header_tip_z")
    for w in (0.3, 3.0, 30.0):
        jw = 1j * w
        wt = np.polyval(sig.weight.num, jw) / np.polyval(sig.weight.den, jw)
        col = np.zeros(len(names), dtype=complex)
        for f in spec.feeds:
            num, den = control.pade(f.delay, f.pade_order)
            col[names.index(f.input)] = np.polyval(num, jw) / np.polyval(den, jw) * wt
            if f"{f.input}_rate" in names:
                col[names.index(f"{f.input}_rate")] = jw / (spec.rate_filter_tau * jw + 1) * col[names.index(f.input)]
        Gjw = np.asarray(control.evalfr(G, jw))
        got = y_of_terrain(cm.plant, jw)
        assert got == pytest.approx((Gjw @ col)[iy] - wt, rel=1e-8)
        push = Gjw[iy, k] * col[k]          # the force feed's own part (m per m of terrain, 1 N per m)
        assert abs(push) > 0
        assert got - y_of_terrain(cm0.plant, jw) == pytest.approx(push, rel=1e-4)
