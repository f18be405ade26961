"""MJCF import: :func:`from_mjcf` reads a serial chain with MuJoCo's own compiler (host-side).

The file is read into a ``mujoco.MjSpec``; mesh geoms and the mesh, height-field, skin and texture
assets are deleted before compiling, so the mesh files need not exist (MuJoCo refuses a model whose
mesh files are missing even when every body has an explicit ``<inertial>``). A body whose mass would
have come from its mesh geoms (no ``<inertial>`` and ``inertiafromgeom`` not "false") is an error: its
inertia cannot be known without the mesh. The compiled ``MjModel`` gives everything else, with
MuJoCo's defaults, classes, angle units and ``<include>`` files applied:

* bodies are links, body poses (``body_pos``, ``body_quat``) the placements; a body without joints is
  welded to its parent (a fixed joint, folded in); a body with several joints becomes that many chain
  joints in MuJoCo's order, with massless links between them named ``<body>:<joint>``;
* hinge joints are revolute (``continuous`` when not limited), slide joints prismatic, ball and free
  joints are errors on the chain; ``jnt_range`` gives the limits, ``jnt_actfrcrange`` (when
  ``actuatorfrclimited``) ``tau_max``; MJCF has no speed limit (``qd_max`` inf);
* ``dof_armature``, ``dof_damping`` and ``dof_frictionloss`` become the robot's ``armature``,
  ``damping`` and ``friction``;
* the link frame of a chain link is its joint frame: MuJoCo's body frame moved to the joint anchor
  ``jnt_pos`` (the body frame itself when the joint sits at the body origin, the usual case);
  inertials (``body_mass``, ``body_ipos``, ``body_iquat``, ``body_inertia``) are moved into it;
* a joint that an active ``<equality joint1 joint2>`` couples to another is treated as a mimic joint
  (left out off the chain, an error on it).

The chain from ``base_body`` to ``tip_body`` is picked as for a URDF (:mod:`jaxclutter.robot_io.tree`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from jaxclutter.robot import Robot
from jaxclutter.robot_io.tree import Joint, Link, Tree, pick_chain
from jaxclutter.robot_io.urdf import check_inertia, read_xml


def _first_line(err: Exception) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


def load_spec(path_or_xml: Any):
    """(``mujoco.MjSpec``, source label) of an MJCF path or text (ValueError for a missing or bad file)."""
    import mujoco

    text, src = read_xml(path_or_xml, "MJCF")
    try:
        if isinstance(path_or_xml, (str, os.PathLike)) and not (isinstance(path_or_xml, str)
                                                               and path_or_xml.lstrip().startswith("<")):
            spec = mujoco.MjSpec.from_file(str(Path(path_or_xml)))
        else:
            spec = mujoco.MjSpec.from_string(text)
    except Exception as err:  # MuJoCo's parser raises ValueError (and others) with a readable message
        raise ValueError(f"{src}: MuJoCo cannot read it: {_first_line(err)}") from None
    return spec, src


def strip_meshes(spec, src: str) -> list[str]:
    """Deletes mesh and height-field geoms and the file-based assets (module docstring); returns notes.

    Raises:
      ValueError: naming the body, when a body's inertia would have come from a deleted geom.
    """
    import mujoco

    file_geoms = (mujoco.mjtGeom.mjGEOM_MESH, mujoco.mjtGeom.mjGEOM_HFIELD)
    from_geom = spec.compiler.inertiafromgeom
    geoms = [g for g in spec.geoms if g.type in file_geoms]
    for g in geoms:
        body = g.parent
        if from_geom == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_TRUE or (
                from_geom == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_AUTO and not body.explicitinertial):
            raise ValueError(f"{src}: <body name='{body.name}'> takes its inertia from mesh geom '{g.name or g.meshname}'"
                             ", but meshes are not loaded; give the body an <inertial> element "
                             "(or set <compiler inertiafromgeom='false'>)")
    for g in geoms:
        spec.delete(g)
    assets = list(spec.meshes) + list(spec.hfields) + list(spec.skins) + list(spec.textures)
    for a in assets:
        spec.delete(a)
    for m in spec.materials:  # the textures are gone
        m.textures = [""] * len(m.textures)
    notes = []
    if geoms or assets:
        notes.append(f"{len(geoms)} mesh/height-field geoms and {len(assets)} file assets dropped before compiling")
    return notes


def _quat_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _pose(p, quat=None) -> np.ndarray:
    T = np.eye(4)
    if quat is not None:
        T[:3, :3] = _quat_to_matrix(quat)
    T[:3, 3] = p
    return T


def model_tree(model, src: str) -> tuple[Tree, list[str]]:
    """The kinematic tree of a compiled ``MjModel`` (module docstring), and notes."""
    import mujoco

    from jaxclutter.dynamics.inertia import inertial_from_com, transform_inertial

    name_of = lambda obj, i, fallback: mujoco.mj_id2name(model, obj, i) or fallback  # noqa: E731
    body_name = [("world" if b == 0 else name_of(mujoco.mjtObj.mjOBJ_BODY, b, f"body{b}")) for b in range(model.nbody)]
    jnt_name = [name_of(mujoco.mjtObj.mjOBJ_JOINT, j, f"joint{j}") for j in range(model.njnt)]
    mimic = {}
    for e in range(model.neq):
        if model.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT and model.eq_active0[e] and model.eq_obj2id[e] >= 0:
            mimic[int(model.eq_obj1id[e])] = jnt_name[int(model.eq_obj2id[e])]
    kinds = {mujoco.mjtJoint.mjJNT_HINGE: "revolute", mujoco.mjtJoint.mjJNT_SLIDE: "prismatic",
             mujoco.mjtJoint.mjJNT_BALL: "ball", mujoco.mjtJoint.mjJNT_FREE: "free"}
    links = [Link("world", None, "<worldbody>")]
    joints = []
    out_link = {0: "world"}  # body -> name of the tree link its children hang from
    anchor = {0: np.zeros(3)}  # body -> anchor of its last joint (the out link's origin in the body frame)
    for b in range(1, model.nbody):
        parent = int(model.body_parentid[b])
        where = f"<body name='{body_name[b]}'>"
        T_body = _pose(model.body_pos[b], model.body_quat[b])
        m = float(model.body_mass[b])
        R_i = _quat_to_matrix(model.body_iquat[b])
        I_c = R_i @ np.diag(model.body_inertia[b]) @ R_i.T
        check_inertia(m, I_c, src, where)
        pi_body = inertial_from_com(m, model.body_ipos[b], I_c) if m > 0 else None
        adr, k = int(model.body_jntadr[b]), int(model.body_jntnum[b])
        prev_link, prev_c = out_link[parent], anchor[parent]
        T = np.linalg.inv(_pose(prev_c)) @ T_body
        if k == 0:
            links.append(Link(body_name[b], pi_body, where))
            joints.append(Joint(f"{body_name[b]}:weld", "fixed", prev_link, body_name[b], T, np.array([0.0, 0.0, 1.0]),
                                where=where))
            out_link[b], anchor[b] = body_name[b], np.zeros(3)
            continue
        c_prev = np.zeros(3)
        for m_idx, j in enumerate(range(adr, adr + k)):
            c = np.asarray(model.jnt_pos[j], float)
            last = m_idx == k - 1
            child = body_name[b] if last else f"{body_name[b]}:{jnt_name[j]}"
            inertial = None
            if last and pi_body is not None:
                inertial = transform_inertial(pi_body, _pose(-c))  # body frame -> the joint frame at c
            links.append(Link(child, inertial, where))
            Tj = (T if m_idx == 0 else np.eye(4)) @ _pose(c - (np.zeros(3) if m_idx == 0 else c_prev))
            kind = kinds.get(int(model.jnt_type[j]), "unknown")
            limited = bool(model.jnt_limited[j])
            if kind == "revolute" and not limited:
                kind = "continuous"
            dof = int(model.jnt_dofadr[j])
            lo, hi = (float(model.jnt_range[j][0]), float(model.jnt_range[j][1])) if limited else (None, None)
            effort = (float(np.max(np.abs(model.jnt_actfrcrange[j]))) if model.jnt_actfrclimited[j] else None)
            joints.append(Joint(
                jnt_name[j], kind, prev_link, child, Tj, np.asarray(model.jnt_axis[j], float), lo, hi, effort, None,
                damping=float(model.dof_damping[dof]), friction=float(model.dof_frictionloss[dof]),
                armature=float(model.dof_armature[dof]), mimic=mimic.get(j), where=f"<joint name='{jnt_name[j]}'>"))
            prev_link, c_prev = child, c
        out_link[b], anchor[b] = body_name[b], c_prev
    notes = []
    g = np.asarray(model.opt.gravity, float)
    if np.abs(g - [0.0, 0.0, -9.81]).max() > 1e-12:
        notes.append(f"the file's gravity is {g.tolist()} m/s^2; pass it as g0 to the dynamics functions")
    return Tree(links, joints, src), notes


def from_mjcf(path_or_xml: Any, base_body: str | None = None, tip_body: str | None = None, *,
              dtype: Any = None, name: str | None = None) -> Robot:
    """The serial chain of an MJCF model as a :class:`~jaxclutter.robot.Robot` (module docstring).

    Args:
      path_or_xml: a file path (str or ``pathlib.Path``; ``<include>`` and asset paths resolve from it)
        or the MJCF text (str starting with ``<``, or bytes).
      base_body: the body the chain starts from; default the world body (named "world").
      tip_body: the body whose frame is the tool; default as :func:`jaxclutter.robots.from_urdf`.
      dtype: floating dtype of the arrays (float64 if x64 is enabled, else float32).
      name: the robot's label; default the model name.

    Raises:
      ValueError: one line naming the file and the element, for a file MuJoCo cannot read or
        compile, a body whose inertia needs its meshes, an unknown body, or a joint on the chain that
        is not a hinge or slide.
    """
    spec, src = load_spec(path_or_xml)
    notes = strip_meshes(spec, src)
    try:
        model = spec.compile()
    except Exception as err:
        raise ValueError(f"{src}: MuJoCo cannot compile it: {_first_line(err)}") from None
    tree, more = model_tree(model, src)
    return pick_chain(tree, base_body, tip_body, name=name or spec.modelname or "robot", dtype=dtype,
                      notes=notes + more, roles=("base_body", "tip_body"))
