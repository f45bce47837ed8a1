"""Helpers shared by the mechanism-layer tests: model discovery and small specs."""

from __future__ import annotations

import pathlib
import textwrap

ROOT = pathlib.Path(__file__).resolve().parents[1]
URDF_DIR = ROOT / "urdf"
#: Every mechanism spec in urdf/ (harvester and excavator are covered when they land).
ALL_SPECS = sorted(URDF_DIR.glob("*.toml"))
FOURBAR = URDF_DIR / "fourbar.toml"
FOURBAR_FLOATING = URDF_DIR / "fourbar_floating.toml"


def spec_ids(paths):
    return [p.stem for p in paths]


def write(tmp_path: pathlib.Path, name: str, text: str) -> pathlib.Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


MASS_SPRING_URDF = """\
<?xml version="1.0"?>
<robot name="mass_spring">
  <link name="world"/>
  <link name="mass">
    <inertial><origin xyz="0 0 0"/><mass value="{m}"/>
      <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="z" type="prismatic"><parent link="world"/><child link="mass"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1000" velocity="10"/></joint>
</robot>
"""

MASS_SPRING_TOML = """\
[mechanism]
urdf = "mass_spring.urdf"
gravity = [0.0, 0.0, -9.81]

[[actuator]]
name = "F"
type = "prismatic_force"
joint = "z"

[[force]]
name = "spring"
type = "spring_damper"
frame = "mass"
axis = "z"
stiffness = {k}
damping = {c}
rest_length = 0.0

[[sensor]]
name = "height"
type = "joint"
joint = "z"

[[parameter]]
name = "m"
nominal = {m}
bounds = [{m_lo}, 100.0]
unit = "kg"
  [[parameter.effect]]
  kind = "mass"
  link = "mass"

[[parameter]]
name = "k"
nominal = {k}
bounds = [0.0, 1.0e5]
unit = "N/m"
  [[parameter.effect]]
  kind = "force"
  force = "spring"
  field = "stiffness"
"""


def mass_spring(tmp_path, m=2.0, k=800.0, c=6.0, m_lo=0.5):
    """A mass on a vertical spring-damper: A = [[0, 1], [-k/m, -c/m]], B = [[0], [1/m]]."""
    write(tmp_path, "mass_spring.urdf", MASS_SPRING_URDF.format(m=m))
    return write(tmp_path, "mass_spring.toml", MASS_SPRING_TOML.format(m=m, k=k, c=c, m_lo=m_lo))


def fourbar_variant(tmp_path, *, urdf_edit=None, toml_edit=None, name="variant"):
    """A copy of the four-bar with textual edits ``[(old, new), ...]`` to its URDF / TOML."""
    u = (URDF_DIR / "fourbar.urdf").read_text()
    t = FOURBAR.read_text().replace('urdf = "fourbar.urdf"', f'urdf = "{name}.urdf"')
    for old, new in urdf_edit or []:
        assert old in u, old
        u = u.replace(old, new)
    for old, new in toml_edit or []:
        assert old in t, old
        t = t.replace(old, new)
    (tmp_path / f"{name}.urdf").write_text(u)
    (tmp_path / f"{name}.toml").write_text(t)
    return tmp_path / f"{name}.toml"


def drop_blocks(text: str, header: str, name: str | None = None) -> str:
    """Remove top-level TOML tables ``header`` (e.g. ``[[loop]]``), optionally only the one named ``name``.

    Block starts are lines beginning with ``[`` at column 0 (nested
    ``[[parameter.effect]]`` lines are indented in our specs).
    """
    blocks, cur = [], []
    for line in text.splitlines(keepends=True):
        if line.startswith("[") and cur:
            blocks.append("".join(cur))
            cur = []
        cur.append(line)
    blocks.append("".join(cur))
    keep = []
    for b in blocks:
        if b.startswith(header) and (name is None or f'name = "{name}"' in b):
            continue
        keep.append(b)
    return "".join(keep)
