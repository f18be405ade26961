"""Any serial arm as an identification setup: the file's inertials are the CAD prior.

:func:`arm_setup` turns a robot model (float64, with inertials) into a
:class:`~jaxclutter.identification.toolbox.Setup`; :func:`urdf_setup` first reads the chain from a
URDF (:func:`jaxclutter.robots.from_urdf`, ``base_link`` / ``tip_link`` pick a sub-chain). What the
setup holds:

* the prior ``pi_CAD``: the file's inertials in the model's link frames (for a URDF, the frame of each
  joint's child link); the joint-side terms' prior from the file where it has them (URDF
  ``<dynamics damping friction>``, MJCF ``damping``, ``frictionloss``, ``armature``), else 0;
* the base parameters of links plus joint terms (:func:`~jaxclutter.identification.model.extend_base`);
* CLS-3's regions. With no hand-made link ellipsoids they are derived, per link, in its link frame:

  1. from the URDF's collision geometry of the link (and of links welded to it by fixed joints):
     the minimum-volume ellipsoid around its boxes, cylinders and spheres
     (:func:`~jaxclutter.identification.geometry.enclosing_ellipsoid` of
     :func:`~jaxclutter.identification.geometry.primitive_points`); meshes are not read;
  2. else (no primitive geometry) the default: the ellipsoid around the segment from the link's joint
     to the next joint (the tool frame for the last link), with
     :data:`~jaxclutter.identification.geometry.DEFAULT_LINK_RADIUS` around it
     (:func:`~jaxclutter.identification.geometry.segment_ellipsoid`);

  then S_i is grown until the prior's COM and mass sit well inside
  (:func:`~jaxclutter.identification.geometry.fit_regions_to_prior`: the prior must satisfy every
  constraint it seeds), and E_i is S_i scaled by ``COM_SCALE``. The run's notes say which rule gave
  each link's region and how much it grew.

The model-specific glue (where a joint and the next one sit in a link frame) is :func:`link_skeleton`,
the file-specific glue (collision primitives) :func:`urdf_collision_points`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from jaxclutter.identification import geometry as geo
from jaxclutter.identification import methods as M
from jaxclutter.identification.model import JointModel, extend_base
from jaxclutter.kinematics.numpy_fk import dh_frames
from jaxclutter.utils.se3 import homogeneous, rpy_to_matrix

# Prior attribute of the robot model per joint term (None: 0 in the prior).
_TERM_ATTR = {"viscous": "damping", "coulomb": "friction", "offset": None, "armature": "armature"}


def _joint_motion(axis: np.ndarray, qi: float, revolute: bool) -> np.ndarray:
    """(4, 4) motion of one joint: rotation by ``qi`` about the unit ``axis`` or translation ``axis qi``."""
    from scipy.spatial.transform import Rotation

    X = np.eye(4)
    if revolute:
        X[:3, :3] = Rotation.from_rotvec(qi * axis / np.linalg.norm(axis)).as_matrix()
    else:
        X[:3, 3] = axis * qi
    return X


def chain_poses(robot, q=None) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    """(joint frames J_i (n), link frames L_i (n), tool frame) in the world frame at ``q`` (n,) (default
    0), (4, 4) each, NumPy (host-side). A joint frame sits on its joint's axis."""
    n = robot.n
    q = np.zeros(n) if q is None else np.asarray(q, float)
    if hasattr(robot, "T_parent_joint"):
        T = np.asarray(robot.T_base, float)
        Tp, Tl, ax = (np.asarray(x, float) for x in (robot.T_parent_joint, robot.T_joint_link, robot.axis))
        joints, links = [], []
        for i in range(n):
            T = T @ Tp[i]
            joints.append(T)
            T = T @ _joint_motion(ax[i], q[i], robot.joint_types[i] != "prismatic")
            links.append(T @ Tl[i])
        return joints, links, T @ np.asarray(robot.T_tool, float)
    # Standard DH: joint i turns about z of DH frame i - 1; link frame i is DH frame i.
    T = dh_frames(robot, q)
    return [T[i] for i in range(n)], [T[i + 1] for i in range(n)], T[n]


def link_skeleton(robot) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per link i: (position of joint i, position of joint i + 1 or the tool for the last link), both
    in link frame i [m]. The axis of a link's default region runs between them."""
    joints, links, tool = chain_poses(robot)
    nxt = joints[1:] + [tool]
    out = []
    for J, L, N in zip(joints, links, nxt):
        Linv = np.linalg.inv(L)
        out.append(((Linv @ J[:, 3])[:3], (Linv @ N[:, 3])[:3]))
    return out


def _origin(el) -> np.ndarray:
    o = el.find("origin") if el is not None else None
    xyz = np.zeros(3) if o is None else np.asarray((o.get("xyz") or "0 0 0").split(), float)
    rpy = np.zeros(3) if o is None else np.asarray((o.get("rpy") or "0 0 0").split(), float)
    return homogeneous(rpy_to_matrix(rpy), xyz)


def urdf_collision_points(urdf_text: str, link_names) -> list[np.ndarray | None]:
    """Per chain link (by name): points (P, 3) around its collision boxes, cylinders and spheres, and
    those of links welded to it by fixed joints, in the link's frame; None where it has none.

    Meshes are skipped (not read). Malformed XML raises ValueError.
    """
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError as err:
        raise ValueError(f"URDF: not well-formed XML ({err})") from None
    links = {el.get("name"): el for el in root.findall("link")}
    fixed_children: dict[str, list[tuple[str, np.ndarray]]] = {}
    for j in root.findall("joint"):
        if j.get("type") == "fixed" and j.find("parent") is not None and j.find("child") is not None:
            fixed_children.setdefault(j.find("parent").get("link"), []).append((j.find("child").get("link"), _origin(j)))

    def collect(name: str, T: np.ndarray, seen: set) -> list[np.ndarray]:
        if name in seen or name not in links:
            return []
        seen.add(name)
        pts = []
        for col in links[name].findall("collision"):
            g = col.find("geometry")
            if g is None:
                continue
            Tc = T @ _origin(col)
            for kind, attrs in (("box", ("size",)), ("cylinder", ("radius", "length")), ("sphere", ("radius",))):
                el = g.find(kind)
                if el is not None:
                    size = [float(v) for a in attrs for v in (el.get(a) or "").split()]
                    pts.append(geo.primitive_points(kind, size, Tc))
        for child, Tj in fixed_children.get(name, []):
            pts += collect(child, T @ Tj, seen)
        return pts

    out = []
    for name in link_names:
        pts = collect(name, np.eye(4), set())
        out.append(np.vstack(pts) if pts else None)
    return out


def arm_regions(robot, urdf_text: str | None = None) -> tuple[list, list, list[str]]:
    """(E_i list, S_i list, notes) for the robot's links (module docstring, steps 1-2 and the growth)."""
    P = np.asarray(robot.inertial, float)
    names = list(getattr(robot, "link_names", ()) or ())[1:]
    pts = urdf_collision_points(urdf_text, names) if (urdf_text and len(names) == robot.n) else [None] * robot.n
    com, link, notes = [], [], []
    for i, ((a, b), X) in enumerate(zip(link_skeleton(robot), pts)):
        if X is not None:
            S, rule = geo.enclosing_ellipsoid(X), "collision geometry"
        else:
            S, rule = geo.segment_ellipsoid(a, b), f"default (segment joint {i + 1} -> next, radius {geo.DEFAULT_LINK_RADIUS} m)"
        E, S, steps = geo.fit_regions_to_prior(S, P[i])
        grow = "" if steps == 0 else f", grown x{geo.GROW ** steps:.2f} to hold the prior"
        notes.append(f"link {i + 1}: region from {rule}{grow}")
        com.append(E)
        link.append(S)
    return com, link, notes


def joint_prior(robot, joint: JointModel) -> dict[str, np.ndarray | None]:
    """``{"joint_cad", "joint_lower", "joint_upper"}``, each (n, k) (None without joint terms), for
    :func:`~jaxclutter.identification.methods.make_prior`: the model's ``damping``, ``friction``,
    ``armature`` where it has them, else 0; friction and rotor inertia >= 0, the offset free."""
    if joint.k == 0:
        return {"joint_cad": None, "joint_lower": None, "joint_upper": None}
    n = robot.n
    cols, lo = [], []
    for t in joint.terms:
        attr = _TERM_ATTR[t]
        v = getattr(robot, attr, None) if attr else None
        cols.append(np.zeros(n) if v is None else np.asarray(v, float))
        lo.append(np.full(n, -np.inf if t == "offset" else 0.0))
    return {"joint_cad": np.stack(cols, 1), "joint_lower": np.stack(lo, 1), "joint_upper": np.full((n, joint.k), np.inf)}


def arm_setup(robot, joint: JointModel = JointModel(), urdf_text: str | None = None, frame: str = "link"):
    """The :class:`~jaxclutter.identification.toolbox.Setup` of a robot model with inertials (module docstring).

    Args:
      robot: float64 robot with ``inertial`` (n, 10). joint: the joint-side terms to identify.
      urdf_text: the URDF it came from (for collision geometry), or None.
      frame: name of the link frames, for the outputs.

    Raises:
      ValueError: a robot without inertials or with a massless link.
    """
    import jax

    from jaxclutter.dynamics import base_parameters
    from jaxclutter.identification.toolbox import Setup

    if robot.inertial is None:
        raise ValueError(f"robot '{robot.name}' has no inertials: the CAD prior needs them (URDF <inertial>)")
    P = np.asarray(robot.inertial, float)
    light = np.nonzero(~(P[:, 0] > 0))[0]
    if light.size:
        raise ValueError(f"robot '{robot.name}': link(s) {(light + 1).tolist()} have no mass; identification needs "
                         "a positive mass per moving link (fold massless links into their neighbours)")
    with jax.enable_x64(True):
        bp = extend_base(base_parameters(robot, jax.random.PRNGKey(0)), robot, joint)
    com, link, notes = arm_regions(robot, urdf_text)
    prior = M.make_prior(P, com, link, **joint_prior(robot, joint))
    return Setup(robot, bp, prior, joint, tuple(notes), frame, tuple(getattr(robot, "joint_names", ()) or ()))


def urdf_setup(path: str | Path, base_link: str | None = None, tip_link: str | None = None,
               joint: JointModel = JointModel()):
    """:func:`arm_setup` of the chain of a URDF file (float64; ``base_link`` / ``tip_link``: a sub-chain).

    Raises:
      FileNotFoundError / ValueError: a missing or bad file (naming it), a robot without inertials.
    """
    import jax
    import jax.numpy as jnp

    from jaxclutter import robots

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"URDF {path} does not exist")
    with jax.enable_x64(True):
        robot = robots.from_urdf(str(path), base_link=base_link, tip_link=tip_link, dtype=jnp.float64)
    return arm_setup(robot, joint, path.read_text(), frame="URDF child-link frames")
