"""A pendulum on a hinge about y (side view in x-z), written to a temporary folder.

Point-like bob of mass ``m`` at distance ``L`` from the hinge (below it for
``up = False``, above it, inverted, for ``up = True``), centroidal inertia
``ic`` about y, so the inertia about the hinge is ``I = m L^2 + ic``. A frame
``tip`` sits at the bob. Shared by the exogenous-load, joint-limit and
open-loop tests.
"""

from __future__ import annotations

import pathlib
import textwrap

M, L, IC, G = 2.0, 0.8, 0.01, 9.81
I_HINGE = M * L ** 2 + IC

_URDF = """\
<?xml version="1.0"?>
<robot name="pendulum">
  <link name="base"/>
  <link name="arm">
    <inertial><origin xyz="0 0 {z}"/><mass value="{m}"/>
      <inertia ixx="{ic}" iyy="{ic}" izz="{ic}" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="tip"/>
  <joint name="hinge" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 1 0"/><limit lower="{lo}" upper="{hi}" effort="1000" velocity="10"/></joint>
  <joint name="tip_fix" type="fixed"><parent link="arm"/><child link="tip"/><origin xyz="0 0 {z}"/></joint>
</robot>
"""

_TOML = """\
[mechanism]
urdf = "pendulum.urdf"
planar = "xz"

[[exogenous]]
name = "push"                # horizontal world force at the bob (N)
type = "force"
frame = "tip"
axis = "x"

[[exogenous]]
name = "push_body"           # force along the arm's own x axis (N), turns with it
type = "force"
frame = "tip"
axis = "x"
coordinates = "frame"

[[exogenous]]
name = "twist"               # torque about world y on the arm (N m)
type = "torque"
frame = "arm"
axis = "y"

[[exogenous]]
name = "ground"              # a displacement input (drives nothing here)

[[actuator]]
name = "tau"
type = "joint_torque"
joint = "hinge"

[[force]]
name = "damper"
type = "joint_spring_damper"
joint = "hinge"
damping = {c}

[[sensor]]
name = "angle"
type = "joint"
joint = "hinge"

[[sensor]]
name = "tip_x"
type = "position"
frame = "tip"
axis = "x"

[operating_point]
{op}
"""


def write_pendulum(folder: pathlib.Path, *, up: bool = False, damping: float = 0.0, op: str = "",
                   limits: tuple[float, float] = (-3.0, 3.0), extra: str = "") -> pathlib.Path:
    """Write ``pendulum.urdf`` and ``pendulum.toml`` into ``folder``; return the TOML path.

    ``op`` is the body of ``[operating_point]``; ``extra`` is appended to the TOML.
    """
    z = L if up else -L
    (folder / "pendulum.urdf").write_text(_URDF.format(z=z, m=M, ic=IC, lo=limits[0], hi=limits[1]))
    path = folder / "pendulum.toml"
    path.write_text(_TOML.format(c=damping, op=textwrap.dedent(op)) + textwrap.dedent(extra))
    return path
