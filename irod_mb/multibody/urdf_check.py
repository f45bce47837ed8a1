"""Physical checks of a URDF before Pinocchio sees it (parsed with ``yourdfpy``).

Pinocchio's URDF parser prints errors and carries on: a ``<mass
value="heavy"/>`` becomes a massless link, a negative moment of inertia is
taken as given. :func:`check_urdf` refuses such a file with one located
message: numbers that do not parse or are not finite, masses that are
negative, inertia tensors that are not positive definite or break the
triangle inequality of the principal moments (``I1 + I2 >= I3``, which
every real body obeys), joints naming undeclared links, and link graphs
that are not a tree (two parents, a cycle, several roots).
"""

from __future__ import annotations

import contextlib
import logging
import math
import pathlib
import xml.etree.ElementTree as ET

import numpy as np

from irod_mb.multibody.errors import URDFError
from irod_mb.tomltable import MAX_MAGNITUDE, read_text

__all__ = ["TRIANGLE_RTOL", "check_urdf"]

#: Relative tolerance of the triangle inequality (a thin rod or a disc meets it with equality).
TRIANGLE_RTOL = 1e-6

# element tag -> {attribute: number of values}
_NUMERIC = {
    "mass": {"value": 1},
    "inertia": {k: 1 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
    "origin": {"xyz": 3, "rpy": 3},
    "axis": {"xyz": 3},
    "limit": {"lower": 1, "upper": 1, "effort": 1, "velocity": 1},
    "dynamics": {"damping": 1, "friction": 1},
}


def check_urdf(path: str | pathlib.Path, named_by: str = "[mechanism] urdf") -> None:
    """Parse a URDF and check it is a physical tree of rigid bodies.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.urdf`` file.
    named_by : str
        Where the path came from, for the "not found" message.

    Raises
    ------
    URDFError
        Missing, unreadable or malformed file; a number that does not parse
        or is not finite; a negative or zero mass with a nonzero inertia; an
        inertia tensor not positive definite or breaking the triangle
        inequality; a joint naming an undeclared link; a link graph that is
        not a tree.
    """
    path = pathlib.Path(path)
    if not path.exists():
        raise URDFError(f"{path}: URDF file not found (named by {named_by})")
    text = read_text(path, "URDF", URDFError)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise URDFError(f"{path}: malformed URDF XML: {exc}") from None
    if root.tag != "robot":
        raise URDFError(f"{path}: the root element is <{root.tag}>, expected <robot>")
    _check_numbers(root, path)
    robot = _load(path)
    _check_tree(robot, path)
    for link in robot.links:
        if link.inertial is not None:
            _check_inertial(link.name, link.inertial.mass, np.asarray(link.inertial.inertia, float), path)


def _owner(parents: dict, el: ET.Element) -> str:
    """``link 'crank'`` / ``joint 'rocker'`` for an element inside one."""
    while el is not None:
        if el.tag in ("link", "joint"):
            return f"{el.tag} '{el.get('name')}'"
        el = parents.get(el)
    return "robot"


def _check_numbers(root: ET.Element, path: pathlib.Path) -> None:
    parents = {c: p for p in root.iter() for c in p}
    for el in root.iter():
        for attr, count in _NUMERIC.get(el.tag, {}).items():
            raw = el.get(attr)
            if raw is None:
                continue
            where = f"{path}: {_owner(parents, el)} <{el.tag} {attr}=\"{raw}\">"
            try:
                vals = [float(v) for v in raw.split()]
            except ValueError:
                raise URDFError(f"{where}: not a number; give {count} decimal number(s)") from None
            if len(vals) != count:
                raise URDFError(f"{where}: expected {count} number(s), found {len(vals)}")
            if not all(map(math.isfinite, vals)):
                raise URDFError(f"{where}: not finite (NaN or inf); give finite numbers")
            if any(abs(v) > MAX_MAGNITUDE for v in vals):
                raise URDFError(f"{where}: too large (magnitude above {MAX_MAGNITUDE:g}, which overflows the "
                                "computation); check the units")


def _load(path: pathlib.Path):
    import yourdfpy

    log = logging.getLogger("yourdfpy")
    with _quiet(log):
        try:
            urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False,
                                      load_collision_meshes=False)
        except (ValueError, TypeError, KeyError, AttributeError, IndexError) as exc:
            raise URDFError(f"{path}: yourdfpy cannot parse the URDF: {' '.join(str(exc).split())}") from None
    return urdf.robot


@contextlib.contextmanager
def _quiet(log: logging.Logger):
    old, log.disabled = log.disabled, True
    try:
        yield
    finally:
        log.disabled = old


def _check_tree(robot, path: pathlib.Path) -> None:
    links = [lk.name for lk in robot.links]
    for what, names in (("link", links), ("joint", [j.name for j in robot.joints])):
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise URDFError(f"{path}: {what} name(s) {dup} declared twice; names must be unique")
    if not links:
        raise URDFError(f"{path}: the URDF declares no <link>")
    parent_of: dict[str, str] = {}
    for j in robot.joints:
        for tag, name in (("parent", j.parent), ("child", j.child)):
            if name not in links:
                raise URDFError(f"{path}: joint '{j.name}': <{tag} link=...> "
                                f"{'missing' if not name else repr(name)} is not a declared link")
        if j.child in parent_of:
            raise URDFError(f"{path}: link '{j.child}' is the child of two joints; a URDF is a tree "
                            "(close loops with [[loop]] entries in the spec)")
        if j.child == j.parent:
            raise URDFError(f"{path}: joint '{j.name}' connects link '{j.child}' to itself")
        parent_of[j.child] = j.parent
    roots = [lk for lk in links if lk not in parent_of]
    if len(roots) != 1:
        kind = "a cycle" if not roots else f"{len(roots)} unconnected roots {roots}"
        raise URDFError(f"{path}: the links do not form one tree ({kind}); connect every link to one root")
    for lk in links:            # with one root and one parent each, a cycle shows as a walk that never ends
        seen, cur = set(), lk
        while cur in parent_of:
            if cur in seen:
                raise URDFError(f"{path}: the joints form a cycle through link '{cur}'")
            seen.add(cur)
            cur = parent_of[cur]


def _check_inertial(name: str, mass: float, inertia: np.ndarray, path: pathlib.Path) -> None:
    where = f"{path}: link '{name}'"
    if not math.isfinite(mass) or mass < 0:
        raise URDFError(f"{where}: mass {mass} kg must be finite and >= 0")
    if not np.all(np.isfinite(inertia)):
        raise URDFError(f"{where}: the inertia tensor is not finite")
    if mass == 0:
        if np.any(inertia != 0):
            raise URDFError(f"{where}: mass 0 kg with a nonzero inertia tensor; give the mass or drop <inertial>")
        return
    with np.errstate(over="ignore", invalid="ignore"):
        ev = np.linalg.eigvalsh(0.5 * inertia + 0.5 * inertia.T) if np.all(np.abs(inertia) < 1e150) else None
    if ev is None or not np.all(np.isfinite(ev)) or not math.isfinite(mass * 1e6):
        raise URDFError(f"{where}: mass {mass:g} kg or the inertia tensor is too large to compute with (> 1e150); "
                        "check the units")
    if ev[0] <= 0:
        raise URDFError(f"{where}: the inertia tensor (kg m^2) is not positive definite (principal moments "
                        f"{', '.join(f'{e:.6g}' for e in ev)}); check ixx, iyy, izz and the products")
    if ev[0] + ev[1] < ev[2] * (1 - TRIANGLE_RTOL):
        raise URDFError(f"{where}: the principal moments {', '.join(f'{e:.6g}' for e in ev)} kg m^2 break the "
                        "triangle inequality I1 + I2 >= I3, which no rigid body can; check the inertia")
