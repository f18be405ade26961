"""A kinematic tree read from a robot file, and the serial chain picked out of it (host-side NumPy).

Both importers (:mod:`jaxclutter.robot_io.urdf`, :mod:`jaxclutter.robot_io.mjcf`) describe the file
as links and joints (:class:`Link`, :class:`Joint`) and let :func:`pick_chain` build the
:class:`~jaxclutter.robot.Robot`:

* the chain is the path from ``base`` to ``tip``; without ``tip`` it walks down from the base while
  exactly one child branch holds a moving joint, then on through a lone fixed child (a flange), and
  stops where the tree ends or branches (a gripper, several tool frames; a second arm before any
  moving joint: then it asks for ``tip``);
* fixed joints on the path are folded into the neighbouring joint placements (``T_parent_joint``,
  ``T_tool``); a floating, planar or ball joint, or a mimic joint, on the path is an error;
* every joint off the path (mimic and gripper joints, other branches) is left out, frozen at q = 0,
  and named in ``dropped_joints`` and ``notes``;
* inertials: each chain link carries its own inertial plus those of every link rigidly attached to it
  (through fixed joints, or through left-out joints at q = 0), moved into its joint frame (the
  child-link frame of its joint); links that do not move with the chain (the base and what hangs
  from it before the first moving joint, links above the base) are left out with a note.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from jaxclutter.robot import PRISMATIC, REVOLUTE, Robot

MOVING = ("revolute", "continuous", "prismatic")
"""Joint types that become chain joints (``continuous``: a revolute joint without position limits)."""
UNSUPPORTED = ("floating", "planar", "ball", "free")
"""Joint types that cannot be part of a serial chain of 1-DoF joints."""


@dataclasses.dataclass
class Joint:
    """One joint of the tree (host-side).

    Attributes:
      name, kind: name and type (``revolute``, ``continuous``, ``prismatic``, ``fixed``, or an unsupported one).
      parent, child: link names.
      T: (4, 4) pose of the child-link frame in the parent-link frame at q = 0 (the joint's origin).
      axis: (3,) unit axis in the child-link frame.
      lower, upper: position limits or None (unlimited). effort, velocity: ratings or None.
      damping, friction, armature: per-joint scalars or None. mimic: name of the joint it follows, or None.
      where: the element in the file, for messages (``<joint name='j3'>``).
    """

    name: str
    kind: str
    parent: str
    child: str
    T: np.ndarray
    axis: np.ndarray
    lower: float | None = None
    upper: float | None = None
    effort: float | None = None
    velocity: float | None = None
    damping: float | None = None
    friction: float | None = None
    armature: float | None = None
    mimic: str | None = None
    where: str = ""


@dataclasses.dataclass
class Link:
    """One link: its name and its inertial (10,) about the link frame (thesis order), or None (massless)."""

    name: str
    inertial: np.ndarray | None = None
    where: str = ""


class Tree:
    """Links and joints of a file, checked to form a tree (every link has at most one parent joint)."""

    def __init__(self, links: list[Link], joints: list[Joint], source: str):
        self.source = source
        self.links: dict[str, Link] = {}
        for link in links:
            if link.name in self.links:
                raise ValueError(f"{source}: {link.where}: link name '{link.name}' is used twice")
            self.links[link.name] = link
        self.joints: dict[str, Joint] = {}
        self.parent_joint: dict[str, Joint] = {}
        self.children: dict[str, list[Joint]] = {name: [] for name in self.links}
        for j in joints:
            if j.name in self.joints:
                raise ValueError(f"{source}: {j.where}: joint name '{j.name}' is used twice")
            for role, link in (("parent", j.parent), ("child", j.child)):
                if link not in self.links:
                    raise ValueError(f"{source}: {j.where}: {role} link '{link}' is not defined")
            if j.child in self.parent_joint:
                raise ValueError(f"{source}: {j.where}: link '{j.child}' is already the child of joint "
                                 f"'{self.parent_joint[j.child].name}' (a kinematic loop; a robot file must be a tree)")
            self.joints[j.name] = j
            self.parent_joint[j.child] = j
            self.children[j.parent].append(j)
        roots = [name for name in self.links if name not in self.parent_joint]
        if len(roots) != 1:
            raise ValueError(f"{source}: the links must form one tree with one root link, found roots {roots}"
                             + (" (a kinematic loop)" if not roots else ""))
        self.root = roots[0]
        self._check_acyclic()

    def _check_acyclic(self) -> None:
        seen, stack = set(), [self.root]
        while stack:
            link = stack.pop()
            seen.add(link)
            stack += [j.child for j in self.children[link]]
        if len(seen) != len(self.links):
            missing = sorted(set(self.links) - seen)
            raise ValueError(f"{self.source}: links {missing[:5]} are not reachable from the root "
                             f"'{self.root}' (a kinematic loop)")

    def link(self, name: str, role: str) -> Link:
        if name not in self.links:
            raise ValueError(f"{self.source}: {role} '{name}' is not a link of the file "
                             f"(links: {', '.join(list(self.links)[:12])}{', ...' if len(self.links) > 12 else ''})")
        return self.links[name]

    def subtree_moves(self, joint: Joint) -> bool:
        """Whether the joint or anything below it is a non-fixed joint."""
        if joint.kind != "fixed":
            return True
        return any(self.subtree_moves(j) for j in self.children[joint.child])

    def path(self, base: str, tip: str) -> list[Joint]:
        """Joints from ``base`` down to ``tip``; ValueError when tip is not below base."""
        out, link = [], tip
        while link != base:
            j = self.parent_joint.get(link)
            if j is None:
                raise ValueError(f"{self.source}: tip link '{tip}' is not below base link '{base}'")
            out.append(j)
            link = j.parent
        return out[::-1]

    def default_tip(self, base: str) -> str:
        """Walk down from base while exactly one child branch moves (module docstring)."""
        link, passed_moving = base, False
        while True:
            kids = self.children[link]
            moving = [j for j in kids if self.subtree_moves(j)]
            if not moving and len(kids) == 1 and passed_moving:  # a lone fixed child: the flange or tool
                link = kids[0].child
                continue
            if len(moving) != 1:
                if len(moving) > 1 and not passed_moving:
                    raise ValueError(
                        f"{self.source}: link '{link}' has {len(moving)} moving branches (joints "
                        f"{', '.join(j.name for j in moving)}) before any chain joint; give tip_link to pick one")
                return link
            passed_moving = passed_moving or moving[0].kind != "fixed"
            link = moving[0].child


def _transform_inertial(pi: np.ndarray, T: np.ndarray) -> np.ndarray:
    from jaxclutter.dynamics.inertia import transform_inertial  # on use: keeps `import jaxclutter` light

    return transform_inertial(pi, T)


def pick_chain(tree: Tree, base: str | None, tip: str | None, *, name: str, dtype: Any = None,
               notes: list[str] | None = None, roles: tuple[str, str] = ("base_link", "tip_link")) -> Robot:
    """The serial chain from ``base`` to ``tip`` as a :class:`~jaxclutter.robot.Robot` (module docstring).

    Raises:
      ValueError: one line naming the link or joint, for an unknown base/tip, a tip not below the
        base, several branches without a tip, an unsupported or mimic joint on the chain, or a chain
        without a moving joint.
    """
    src = tree.source
    notes = list(notes or [])
    base = tree.root if base is None else tree.link(base, roles[0]).name
    tip = tree.default_tip(base) if tip is None else tree.link(tip, roles[1]).name
    path = tree.path(base, tip)
    for j in path:
        if j.kind in UNSUPPORTED:
            raise ValueError(f"{src}: {j.where}: a {j.kind} joint cannot be part of a serial chain "
                             f"(between '{base}' and '{tip}')")
        if j.kind not in MOVING + ("fixed",):
            raise ValueError(f"{src}: {j.where}: unknown joint type '{j.kind}'")
        if j.mimic is not None:
            raise ValueError(f"{src}: {j.where}: mimic joint (follows '{j.mimic}') on the chain from "
                             f"'{base}' to '{tip}'; mimic joints are only supported off the chain")
    chain = [j for j in path if j.kind != "fixed"]
    if not chain:
        raise ValueError(f"{src}: no moving joint between base link '{base}' and tip link '{tip}'")

    # placements: fixed joints fold into the next moving joint (or the tool)
    T_pj, acc = [], np.eye(4)
    folded = []
    for j in path:
        if j.kind == "fixed":
            acc = acc @ j.T
            folded.append(j.name)
            continue
        T_pj.append(acc @ j.T)
        acc = np.eye(4)
    T_tool = acc
    on_path = {j.name for j in path}
    if folded:
        notes.append(f"fixed joints folded into the placements: {', '.join(folded)}")

    # inertials: each link goes to its nearest chain-link ancestor (module docstring)
    chain_children = {j.child: k for k, j in enumerate(chain)}
    inert = np.zeros((len(chain), 10))
    dropped, lumped, ignored = [], [], []

    def visit(link: str, owner: int | None, T_owner_link: np.ndarray) -> None:
        if link in chain_children:
            owner, T_owner_link = chain_children[link], np.eye(4)
        li = tree.links[link]
        if li.inertial is not None and np.any(li.inertial != 0):
            if owner is None:
                ignored.append(link)
            else:
                inert[owner] += _transform_inertial(li.inertial, T_owner_link)
                if link not in chain_children:
                    lumped.append(f"{link} -> {chain[owner].child}")
        for j in tree.children[link]:
            if j.name not in on_path and j.kind != "fixed":
                dropped.append(j)
            visit(j.child, owner, T_owner_link @ j.T)  # a left-out joint at q = 0: its origin alone

    visit(base, None, np.eye(4))
    if lumped:
        notes.append(f"inertials lumped into the moving link they are fixed to: {', '.join(lumped)}")
    if ignored:
        notes.append(f"inertials of links that do not move with the chain left out: {', '.join(ignored)}")
    groups: dict[str, list[str]] = {}
    for j in dropped:
        why = ("mimic joints" if j.mimic is not None else
               "below the tip link (gripper)" if _below(tree, j, tip) else "on other branches")
        groups.setdefault(why, []).append(j.name + (f" (follows {j.mimic})" if j.mimic is not None else ""))
    for why, names in groups.items():
        notes.append(f"left out, frozen at q = 0, {why}: {', '.join(names)}")
    above = [j.name for j in tree.joints.values() if j.kind != "fixed" and not _below(tree, j, base)]
    if above:
        notes.append(f"left out, above the base link '{base}': {', '.join(above)}")
    dropped_names = [j.name for j in dropped] + above

    kinds = [PRISMATIC if j.kind == "prismatic" else REVOLUTE for j in chain]
    lower = [(-np.inf if j.kind == "continuous" or j.lower is None else j.lower) for j in chain]  # None: unlimited
    upper = [(np.inf if j.kind == "continuous" or j.upper is None else j.upper) for j in chain]
    rating = lambda v: np.inf if v is None or not v > 0 else float(v)  # noqa: E731
    unrated = [j.name for j in chain if j.velocity is None or j.effort is None or not (j.velocity > 0 and j.effort > 0)]
    if unrated:
        notes.append(f"joints without a positive velocity/effort rating (set to inf): {', '.join(unrated)}")
    extra = {}
    for key in ("damping", "friction", "armature"):
        vals = [getattr(j, key) for j in chain]
        extra[key] = None if all(v is None for v in vals) else [0.0 if v is None else float(v) for v in vals]
    has_mass = any(tree.links[l].inertial is not None for l in tree.links)
    return Robot.from_transforms(
        np.stack(T_pj), np.stack([j.axis for j in chain]), kinds, lower, upper, T_tool=T_tool,
        inertial=inert if has_mass else None, qd_max=[rating(j.velocity) for j in chain],
        tau_max=[rating(j.effort) for j in chain], **extra, name=name, joint_names=[j.name for j in chain],
        link_names=[base] + [j.child for j in chain], tool_name=tip, dropped_joints=dropped_names, notes=notes,
        dtype=dtype, where=src,
    )


def _below(tree: Tree, joint: Joint, link: str) -> bool:
    """Whether ``joint`` lies in the subtree of ``link``."""
    cur = joint.parent
    while True:
        if cur == link:
            return True
        j = tree.parent_joint.get(cur)
        if j is None:
            return False
        cur = j.parent
