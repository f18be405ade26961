"""URDF import: :func:`from_urdf` reads a serial chain from a URDF file or string (standard-library XML).

What URDF allows, and what is done with it:

* ``<joint>`` origin ``xyz``/``rpy`` (default zeros): ``T = Tr(xyz) Rz(yaw) Ry(pitch) Rx(roll)``
  (fixed-axis roll-pitch-yaw); ``<axis xyz>`` default (1, 0, 0), normalised (a zero axis is an
  error); ``revolute`` and ``prismatic`` joints take ``<limit lower upper>`` (a ``<limit>`` without
  them means 0, as the URDF specification says; a missing ``<limit>`` leaves the joint unlimited,
  with a note; limits at or beyond +-1e4, the stand-in of :func:`jaxclutter.to_urdf` for none, are
  read as unlimited), ``continuous`` joints are revolute without position limits; ``effort`` and
  ``velocity`` become ``tau_max`` and ``qd_max`` (missing or 0: unrated, ``inf``); ``<dynamics
  damping friction>`` become the robot's ``damping`` and ``friction``; ``<mimic>`` joints are left out
  (with a note) unless they are on the chain, which is an error; ``<calibration>`` and
  ``<safety_controller>`` are ignored.
* ``<inertial>``: ``<origin>`` is the centre-of-mass frame in the link frame, ``<inertia>`` the
  tensor about the centre of mass in that frame; it is moved to the project's link frame (the
  child-link frame of the joint, :mod:`jaxclutter.robot`): ``c = xyz``, ``I = R I_com R^T``,
  ``L = I + m (|c|^2 I - c c^T)``. A link without ``<inertial>`` is massless; a mass of 0 with a
  nonzero inertia is kept as a pure rotational inertia (as Pinocchio and frax read it; a note says
  so); a mass < 0, an inertia that is not positive semi-definite or violates the triangle inequality
  is an error naming the link.
* Only the direct children ``<link>`` and ``<joint>`` of ``<robot>`` count (``<transmission>``,
  ``<gazebo>`` and their nested ``<joint>`` elements are skipped); meshes are never opened.
* The chain, fixed joints, left-out joints and lumped inertials: :mod:`jaxclutter.robot_io.tree`.

Errors are one ``ValueError`` line naming the file and the element.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

from jaxclutter.robot import Robot
from jaxclutter.robot_io.export import UNLIMITED_RAD
from jaxclutter.robot_io.tree import Joint, Link, Tree, pick_chain
from jaxclutter.utils.se3 import homogeneous, rpy_to_matrix

INERTIA_TOL = 1e-9
"""Relative tolerance of the inertia checks (eigenvalues >= -tol * trace, triangle inequality
``lambda_max <= lambda_a + lambda_b + tol * trace``): URDF files print 4-8 digits."""


def read_xml(path_or_xml: Any, kind: str) -> tuple[str, str]:
    """(text, source label) of a file path, ``pathlib.Path``, XML string or bytes.

    Raises:
      ValueError: for a missing file or an argument of another type.
    """
    if isinstance(path_or_xml, bytes):
        return path_or_xml.decode("utf-8"), f"{kind} string"
    if isinstance(path_or_xml, (str, os.PathLike)):
        s = str(path_or_xml)
        if isinstance(path_or_xml, str) and s.lstrip().startswith("<"):
            return s, f"{kind} string"
        p = Path(s)
        if not p.is_file():
            raise ValueError(f"{kind} file not found: {p}")
        return p.read_text(encoding="utf-8"), p.name
    raise ValueError(f"path_or_xml must be a file path or {kind} text (str or bytes), got {type(path_or_xml).__name__}")


def _floats(el: ET.Element | None, attr: str, default: list[float], src: str, where: str) -> np.ndarray:
    if el is None or el.get(attr) is None:
        return np.asarray(default, float)
    try:
        v = np.asarray([float(x) for x in el.get(attr).split()], float)
    except ValueError:
        raise ValueError(f"{src}: {where}: <{el.tag} {attr}='{el.get(attr)}'> is not a list of numbers") from None
    if v.shape != (len(default),) or not np.all(np.isfinite(v)):
        raise ValueError(f"{src}: {where}: <{el.tag} {attr}='{el.get(attr)}'> must be {len(default)} finite numbers")
    return v


def _float(el: ET.Element | None, attr: str, src: str, where: str, default: float | None = None) -> float | None:
    if el is None or el.get(attr) is None:
        return default
    try:
        v = float(el.get(attr))
    except ValueError:
        raise ValueError(f"{src}: {where}: <{el.tag} {attr}='{el.get(attr)}'> is not a number") from None
    if np.isnan(v):
        raise ValueError(f"{src}: {where}: <{el.tag} {attr}> is NaN")
    return v


def _origin(el: ET.Element, src: str, where: str) -> np.ndarray:
    o = el.find("origin")
    xyz = _floats(o, "xyz", [0.0, 0.0, 0.0], src, where)
    rpy = _floats(o, "rpy", [0.0, 0.0, 0.0], src, where)
    return homogeneous(rpy_to_matrix(rpy), xyz)


def check_inertia(m: float, I_c: np.ndarray, src: str, where: str) -> None:
    """Raises for a negative mass or a non-physical inertia (module docstring)."""
    scale = max(float(np.trace(I_c)), 1e-300)
    if m < 0:
        raise ValueError(f"{src}: {where}: mass {m:.6g} is negative")
    if not np.allclose(I_c, I_c.T, rtol=0, atol=INERTIA_TOL * scale):
        raise ValueError(f"{src}: {where}: inertia is not symmetric")
    lam = np.linalg.eigvalsh(0.5 * (I_c + I_c.T))
    if lam[0] < -INERTIA_TOL * scale:
        raise ValueError(f"{src}: {where}: inertia is not positive semi-definite (principal moments {lam.tolist()})")
    if lam[2] > lam[0] + lam[1] + INERTIA_TOL * scale:
        raise ValueError(f"{src}: {where}: principal moments {lam.tolist()} violate the triangle inequality "
                         "(the largest exceeds the sum of the other two)")


def _inertial(link: ET.Element, src: str, where: str, notes: list[str]) -> np.ndarray | None:
    from jaxclutter.dynamics.inertia import inertial_from_com  # on use: keeps `import jaxclutter` light

    el = link.find("inertial")
    if el is None:
        return None
    T = _origin(el, src, where + " <inertial>")
    mass = el.find("mass")
    m = _float(mass, "value", src, where + " <inertial>", 0.0)
    ine = el.find("inertia")
    g = lambda k: _float(ine, k, src, where + " <inertial>", 0.0)  # noqa: E731
    I = np.array([[g("ixx"), g("ixy"), g("ixz")], [g("ixy"), g("iyy"), g("iyz")], [g("ixz"), g("iyz"), g("izz")]])
    if not (np.isfinite(m) and np.all(np.isfinite(I))):
        raise ValueError(f"{src}: {where} <inertial>: mass and inertia must be finite")
    check_inertia(m, I, src, where + " <inertial>")
    if m == 0:
        if not np.any(I != 0):
            return None
        notes.append(f"{where}: mass 0 with a nonzero inertia, kept as a pure rotational inertia")
    R = T[:3, :3]
    return inertial_from_com(m, T[:3, 3], R @ I @ R.T)


def parse_urdf(text: str, src: str) -> tuple[Tree, str, list[str]]:
    """(tree, robot name, notes) of URDF text.

    Raises:
      ValueError: one line naming the element, for malformed XML or an invalid element.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        raise ValueError(f"{src}: malformed XML ({err})") from None
    if root.tag != "robot":
        raise ValueError(f"{src}: the root element is <{root.tag}>, not <robot>")
    if any(el.tag.startswith("{") and "xacro" in el.tag for el in root.iter()):
        raise ValueError(f"{src}: contains xacro macros; expand it to plain URDF first (e.g. the `xacro` tool)")
    notes: list[str] = []
    links = []
    for el in root.findall("link"):
        name = el.get("name")
        if not name:
            raise ValueError(f"{src}: a <link> has no name")
        links.append(Link(name, _inertial(el, src, f"<link name='{name}'>", notes), f"<link name='{name}'>"))
    joints = []
    unlimited = []
    for el in root.findall("joint"):
        name = el.get("name")
        where = f"<joint name='{name}'>"
        if not name:
            raise ValueError(f"{src}: a <joint> has no name")
        kind = el.get("type")
        if kind is None:
            raise ValueError(f"{src}: {where}: no type")
        parent, child = el.find("parent"), el.find("child")
        if parent is None or child is None or not parent.get("link") or not child.get("link"):
            raise ValueError(f"{src}: {where}: needs <parent link=...> and <child link=...>")
        axis = _floats(el.find("axis"), "xyz", [1.0, 0.0, 0.0], src, where)
        if kind in ("revolute", "continuous", "prismatic") and not np.linalg.norm(axis) > 1e-9:
            raise ValueError(f"{src}: {where}: <axis xyz> is zero")
        lim = el.find("limit")
        lower = upper = None
        if kind in ("revolute", "prismatic"):
            if lim is None:
                unlimited.append(name)
            else:
                lower, upper = _float(lim, "lower", src, where, 0.0), _float(lim, "upper", src, where, 0.0)
                if lower > upper:
                    raise ValueError(f"{src}: {where}: <limit lower='{lower}' upper='{upper}'> has lower > upper")
                lower = None if lower <= -UNLIMITED_RAD else lower
                upper = None if upper >= UNLIMITED_RAD else upper
        dyn = el.find("dynamics")
        mimic = el.find("mimic")
        joints.append(Joint(
            name=name, kind=kind, parent=parent.get("link"), child=child.get("link"), T=_origin(el, src, where),
            axis=axis / max(np.linalg.norm(axis), 1e-300), lower=lower, upper=upper,
            effort=_float(lim, "effort", src, where), velocity=_float(lim, "velocity", src, where),
            damping=_float(dyn, "damping", src, where), friction=_float(dyn, "friction", src, where),
            mimic=None if mimic is None else (mimic.get("joint") or "?"), where=where))
    if unlimited:
        notes.append(f"revolute/prismatic joints without <limit> (left unlimited): {', '.join(unlimited)}")
    return Tree(links, joints, src), root.get("name") or "robot", notes


def from_urdf(path_or_xml: Any, base_link: str | None = None, tip_link: str | None = None, *,
              dtype: Any = None, name: str | None = None) -> Robot:
    """The serial chain of a URDF as a :class:`~jaxclutter.robot.Robot` (module docstring).

    Args:
      path_or_xml: a file path (str or ``pathlib.Path``) or the URDF text (str starting with ``<``, or bytes).
      base_link: the link the chain starts from (its frame is the base frame); default the root link.
      tip_link: the link whose frame is the tool; default: walk down from the base while exactly one
        branch moves (:mod:`jaxclutter.robot_io.tree`). Pick one arm of a two-armed robot with it.
      dtype: floating dtype of the arrays (float64 if x64 is enabled, else float32).
      name: the robot's label; default the URDF's ``<robot name>``.

    Returns:
      The robot, its joint and link names from the file, inertials about the child-link frames,
      ``dropped_joints`` and ``notes`` saying what was left out or assumed.

    Raises:
      ValueError: one line naming the file and the element, for a missing file, malformed XML, a
        kinematic loop, an unknown link, a floating/planar/mimic joint on the chain, or a
        non-physical inertial.
    """
    text, src = read_xml(path_or_xml, "URDF")
    tree, robot_name, notes = parse_urdf(text, src)
    return pick_chain(tree, base_link, tip_link, name=name or robot_name, dtype=dtype, notes=notes)
