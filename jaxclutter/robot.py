"""One robot model for any serial chain of revolute and prismatic joints.

Conventions (fixed project-wide):

* Joint space: ``q``, ``qd``, ``qdd``, ``tau``; ``n`` joints. Revolute joints in [rad, rad/s, rad/s^2]
  with torques [N m]; prismatic joints in [m, m/s, m/s^2] with forces [N].
* Poses ``T_a_b`` (4, 4) give the pose of frame b in frame a, so ``p_a = T_a_b @ p_b``.
  Rotations ``R_a_b`` (3, 3), positions ``p`` (3,) [m].
* Quaternions are (w, x, y, z) with w >= 0 (the thesis's eta >= 0, Eq. 2.6).
* 6-vectors and Jacobian rows are [linear; angular]; Jacobians are (6, n) in the world frame.

The chain (Pinocchio's and URDF's model of a serial arm). Frames, all fixed to a body:

* the *world* frame, in which every pose, Jacobian and the gravity vector are expressed;
* the *base* frame, ``T_world_base = T_base`` (the mounting; identity for a loaded file);
* the *joint frame* i (i = 1..n), fixed to link i: ``T_{i-1,i}(q_i) = T_parent_joint[i] @ X_i(q_i)``
  with joint frame 0 = the base frame, ``X_i = Rot(axis_i, q_i)`` for a revolute joint and
  ``X_i = Trans(axis_i q_i)`` for a prismatic one; ``axis_i`` (a unit 3-vector) is constant in joint
  frame i, so it is both the axis before and after the motion. For a URDF, joint frame i is the
  frame of the joint's child link (origin xyz/rpy of the ``<joint>``, then its ``<axis>``);
* the *link frame* i, ``T_joint_link[i]`` in joint frame i: the frame the inertial parameters of
  link i are about. Identity for URDF and MJCF imports (the URDF child-link frame, MuJoCo's body
  frame when its joint sits at the body origin); the DH frame i for :meth:`Robot.from_dh`;
* the *tool* frame (flange or TCP), ``T_tool`` in joint frame n: the end effector of :func:`fk`.

Inertial parameters per link, thesis order
``pi_i = [m, mc_x, mc_y, mc_z, l_xx, l_xy, l_xz, l_yy, l_yz, l_zz]``: mass, first moment ``m c`` and
the inertia ``L_i`` about the origin of link frame i, expressed in that frame.

Standard DH (thesis Table 2.1) ``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` and modified (Craig)
DH ``A_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)`` map exactly onto this model
(:meth:`Robot.from_dh`, :meth:`Robot.from_mdh`); files are read by :func:`jaxclutter.robots.from_urdf`
and :func:`jaxclutter.robots.from_mjcf`.
"""

from __future__ import annotations

import dataclasses
import hashlib
from typing import Any, Sequence

import jax
import jax.numpy as jnp
import numpy as np

Array = jax.Array

REVOLUTE, PRISMATIC = "revolute", "prismatic"
JOINT_TYPES = (REVOLUTE, PRISMATIC)


def _static(default=dataclasses.MISSING):
    return dataclasses.field(default=default, metadata=dict(static=True))


@dataclasses.dataclass(frozen=True)
class DHTable:
    """The DH table a chain was built from (provenance, hashable: a static field of :class:`Robot`).

    The kinematics and dynamics read only the robot's transforms; this record keeps the table for
    reports (DH lengths by name in :func:`jaxclutter.dynamics.base_parameters`) and DH tools. After
    ``dataclasses.replace`` of the transforms it no longer describes the chain: rebuild the robot with
    :meth:`Robot.from_dh` instead.

    Attributes:
      a, alpha, d, offset: per joint [m, rad, m, rad] (prismatic joints: ``d`` is the value at q = 0
        and ``offset`` the constant theta).
      convention: "standard" (Table 2.1) or "modified" (Craig).
    """

    a: tuple[float, ...]
    alpha: tuple[float, ...]
    d: tuple[float, ...]
    offset: tuple[float, ...]
    convention: str = "standard"


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Robot:
    """A serial chain of revolute and prismatic joints (module docstring for the frames).

    Build it with :meth:`from_dh`, :meth:`from_mdh`, :meth:`from_transforms` or a file importer
    (:func:`jaxclutter.robots.from_urdf`, :func:`jaxclutter.robots.from_mjcf`), not by hand.

    Attributes:
      T_parent_joint: (n, 4, 4) pose of joint frame i in joint frame i - 1 (the base frame for the
        first joint) at q_i = 0 [m].
      axis: (n, 3) unit joint axes, in the joint frames.
      lower, upper: (n,) joint limits in q [rad or m]; ``-inf`` / ``+inf`` for an unlimited joint.
      T_base: (4, 4) pose of the base frame in the world frame.
      T_tool: (4, 4) pose of the tool frame in joint frame n.
      T_joint_link: (n, 4, 4) pose of link frame i (the frame of its inertial parameters) in joint frame i.
      joint_types: (n,) "revolute" / "prismatic" (static).
      inertial: (n, 10) inertial parameters about the link frames (thesis order), or None.
      qd_max: (n,) speed limits ``|qd_i| <= qd_max_i`` [rad/s or m/s] (``+inf``: unrated), or None.
      tau_max: (n,) effort limits ``|tau_i| <= tau_max_i`` [N m or N] (``+inf``: unrated), or None.
      armature: (n,) rotor inertia reflected to the joint [kg m^2 or kg], or None (MJCF ``armature``).
      damping: (n,) viscous friction [N m s/rad or N s/m], or None (URDF/MJCF ``damping``).
      friction: (n,) dry (Coulomb) friction [N m or N], or None (URDF ``friction``, MJCF ``frictionloss``).
        The rigid-body functions (``rnea``, ``mass_matrix``, ``regressor``) leave these three out.
      name: label (static).
      joint_names: (n,) joint names (static), e.g. the URDF's, so recordings match by name.
      link_names: (n + 1,) the base link, then the link moved by each joint (static).
      tool_name: name of the tool frame (static); equal to ``link_names[-1]`` when the tool is link n.
      dh: the DH table the chain was built from, or None (static; see :class:`DHTable`).
      dropped_joints: joints of the source file left out of the chain (static): mimic and gripper
        joints, other branches, fixed joints folded in.
      notes: one line per thing the importer changed or assumed (static).
    """

    T_parent_joint: Array
    axis: Array
    lower: Array
    upper: Array
    T_base: Array
    T_tool: Array
    T_joint_link: Array
    joint_types: tuple[str, ...] = _static()
    inertial: Array | None = None
    qd_max: Array | None = None
    tau_max: Array | None = None
    armature: Array | None = None
    damping: Array | None = None
    friction: Array | None = None
    name: str = _static("robot")
    joint_names: tuple[str, ...] = _static(())
    link_names: tuple[str, ...] = _static(())
    tool_name: str = _static("tool")
    dh: DHTable | None = _static(None)
    dropped_joints: tuple[str, ...] = _static(())
    notes: tuple[str, ...] = _static(())

    # --- shape and type facts (static) -------------------------------------------------------------

    @property
    def n(self) -> int:
        """Number of joints (static: taken from the array shape)."""
        return int(self.axis.shape[-2])

    @property
    def dtype(self):
        """Floating dtype of the robot's arrays."""
        return self.T_parent_joint.dtype

    @property
    def revolute(self) -> np.ndarray:
        """(n,) bool, True for revolute joints (static)."""
        return np.array([t == REVOLUTE for t in self.joint_types], bool)

    @property
    def has_limits(self) -> np.ndarray:
        """(n,) bool: joints whose both limits are finite (host-side, concrete robots only)."""
        return np.isfinite(np.asarray(self.lower)) & np.isfinite(np.asarray(self.upper))

    # --- the DH table (robots built from one) --------------------------------------------------------

    def _dh_field(self, key: str) -> Array:
        if self.dh is None:
            raise ValueError(f"robot '{self.name}' was not built from a DH table, so it has no DH '{key}'; "
                             "use its transforms (T_parent_joint, axis)")
        return jnp.asarray(np.asarray(getattr(self.dh, key), np.float64), self.dtype)

    @property
    def a(self) -> Array:
        """(n,) DH link lengths [m] of a robot built from a DH table (ValueError otherwise)."""
        return self._dh_field("a")

    @property
    def alpha(self) -> Array:
        """(n,) DH link twists [rad] of a robot built from a DH table."""
        return self._dh_field("alpha")

    @property
    def d(self) -> Array:
        """(n,) DH link offsets along z [m] of a robot built from a DH table."""
        return self._dh_field("d")

    @property
    def offset(self) -> Array:
        """(n,) DH joint-angle offsets [rad] of a robot built from a DH table."""
        return self._dh_field("offset")

    # --- utilities -------------------------------------------------------------------------------

    def astype(self, dtype: Any) -> "Robot":
        """Returns the same robot with every array cast to ``dtype``."""
        return jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), self)

    def fingerprint(self) -> str:
        """SHA-256 of every array (values and dtype) and static field: equal fingerprints, equal results.

        Host-side, concrete robots only (for caches of compiled functions and regressors).
        """
        h = hashlib.sha256()
        leaves, treedef = jax.tree_util.tree_flatten(self)
        h.update(repr(treedef).encode())
        for x in leaves:
            a = np.ascontiguousarray(np.asarray(x))
            h.update(str(a.dtype).encode() + str(a.shape).encode() + a.tobytes())
        return h.hexdigest()

    def cache_key(self) -> "RobotKey":
        """A hashable handle on this (concrete) robot for ``functools.lru_cache``: equal by fingerprint."""
        return RobotKey(self.fingerprint(), self)

    # --- constructors ------------------------------------------------------------------------------

    @staticmethod
    def from_transforms(
        T_parent_joint: Any,
        axis: Any,
        joint_types: Sequence[str] | None = None,
        lower: Any = None,
        upper: Any = None,
        *,
        T_base: Any = None,
        T_tool: Any = None,
        T_joint_link: Any = None,
        inertial: Any = None,
        qd_max: Any = None,
        tau_max: Any = None,
        armature: Any = None,
        damping: Any = None,
        friction: Any = None,
        name: str = "robot",
        joint_names: Sequence[str] | None = None,
        link_names: Sequence[str] | None = None,
        tool_name: str | None = None,
        dh: DHTable | None = None,
        dropped_joints: Sequence[str] = (),
        notes: Sequence[str] = (),
        dtype: Any = None,
        where: str = "Robot.from_transforms",
    ) -> "Robot":
        """Builds a robot from its transforms, checking every argument (host-side).

        Args:
          T_parent_joint: (n, 4, 4) joint placements (class docstring); rigid transforms.
          axis: (n, 3) joint axes in the joint frames; normalised here (must be nonzero).
          joint_types: (n,) "revolute" / "prismatic"; all revolute if None.
          lower, upper: (n,) limits [rad or m]; unlimited (+-inf) if None.
          T_base, T_tool: (4, 4); identity if None.
          T_joint_link: (n, 4, 4) link frames in the joint frames; identity if None.
          inertial: (n, 10) about the link frames, or None.
          qd_max, tau_max: (n,) ratings (> 0, inf for unrated), or None.
          armature, damping, friction: (n,) >= 0, or None.
          name, joint_names, link_names, tool_name, dh, dropped_joints, notes: static labels
            (defaults: ``joint_i``, ``base_link`` + ``link_i``, ``ee_link``).
          dtype: floating dtype; float64 if x64 is enabled, else float32.
          where: the caller's name for the error messages.

        Raises:
          ValueError: naming the argument, for wrong shapes, non-finite values, a zero axis, a
            non-rigid transform, an unknown joint type, NaN limits, lower > upper, ratings that are
            not > 0, negative armature/damping/friction, or names of the wrong count.
        """
        if dtype is None:
            dtype = jnp.float64 if jax.config.jax_enable_x64 else jnp.float32
        T = _as_float(T_parent_joint, "T_parent_joint", where)
        if T.ndim != 3 or T.shape[1:] != (4, 4):
            raise ValueError(f"{where}: T_parent_joint must have shape (n, 4, 4), got {T.shape}")
        n = T.shape[0]
        if n == 0:
            raise ValueError(f"{where}: a robot needs at least one joint (T_parent_joint is empty)")
        ax = _as_float(axis, "axis", where)
        if ax.shape != (n, 3):
            raise ValueError(f"{where}: axis must have shape ({n}, 3), got {ax.shape}")
        norm = np.linalg.norm(ax, axis=1)
        if not np.all(norm > 1e-9):
            raise ValueError(f"{where}: axis of joint(s) {np.nonzero(~(norm > 1e-9))[0].tolist()} is zero")
        ax = ax / norm[:, None]
        types = _joint_types(joint_types, n, where)
        for i in range(n):
            _check_rigid(T[i], f"T_parent_joint[{i}]", where)
        Tb = np.eye(4) if T_base is None else _as_float(T_base, "T_base", where)
        Tt = np.eye(4) if T_tool is None else _as_float(T_tool, "T_tool", where)
        _check_rigid(Tb, "T_base", where)
        _check_rigid(Tt, "T_tool", where)
        C = np.tile(np.eye(4), (n, 1, 1)) if T_joint_link is None else _as_float(T_joint_link, "T_joint_link", where)
        if C.shape != (n, 4, 4):
            raise ValueError(f"{where}: T_joint_link must have shape ({n}, 4, 4), got {C.shape}")
        for i in range(n):
            _check_rigid(C[i], f"T_joint_link[{i}]", where)
        lims = {}
        for key, val, default in (("lower", lower, -np.inf), ("upper", upper, np.inf)):
            v = np.full(n, default) if val is None else np.asarray(val, dtype=np.float64)
            if v.shape != (n,):
                raise ValueError(f"{where}: {key} must have shape ({n},), got {v.shape}")
            if np.any(np.isnan(v)):
                raise ValueError(f"{where}: {key} contains NaN: {v}")
            lims[key] = v
        bad = np.nonzero(lims["lower"] > lims["upper"])[0]
        if bad.size:
            raise ValueError(f"{where}: lower > upper for joint(s) {bad.tolist()}: "
                             f"lower={lims['lower'][bad].tolist()}, upper={lims['upper'][bad].tolist()}")
        inert = None
        if inertial is not None:
            inert = np.asarray(inertial, dtype=np.float64)
            if inert.shape != (n, 10):
                raise ValueError(f"{where}: inertial must have shape ({n}, 10), got {inert.shape}")
            if not np.all(np.isfinite(inert)):
                raise ValueError(f"{where}: inertial contains non-finite values")
            inert = jnp.asarray(inert, dtype)
        opt = {}
        for key, val, strict in (("qd_max", qd_max, True), ("tau_max", tau_max, True), ("armature", armature, False),
                                 ("damping", damping, False), ("friction", friction, False)):
            if val is None:
                opt[key] = None
                continue
            v = np.asarray(val, dtype=np.float64)
            if v.shape != (n,):
                raise ValueError(f"{where}: {key} must have shape ({n},), got {v.shape}")
            ok = v > 0 if strict else (v >= 0) & np.isfinite(v)  # also refuses NaN
            if not np.all(ok):
                rule = "> 0 (inf for unrated)" if strict else "finite and >= 0"
                raise ValueError(f"{where}: {key} must be {rule}, got {v.tolist()}")
            opt[key] = jnp.asarray(v, dtype)
        joint_names = tuple(f"joint_{i + 1}" for i in range(n)) if joint_names is None else tuple(joint_names)
        link_names = (("base_link",) + tuple(f"link_{i + 1}" for i in range(n)) if link_names is None
                      else tuple(link_names))
        if len(joint_names) != n:
            raise ValueError(f"{where}: joint_names must have {n} entries, got {len(joint_names)}")
        if len(link_names) != n + 1:
            raise ValueError(f"{where}: link_names must have {n + 1} entries (base + one per joint), got {len(link_names)}")
        for key, names in (("joint_names", joint_names), ("link_names", link_names)):
            if len(set(names)) != len(names) or not all(isinstance(s, str) and s for s in names):
                raise ValueError(f"{where}: {key} must be distinct non-empty strings, got {list(names)}")
        return Robot(
            T_parent_joint=jnp.asarray(T, dtype), axis=jnp.asarray(ax, dtype),
            lower=jnp.asarray(lims["lower"], dtype), upper=jnp.asarray(lims["upper"], dtype),
            T_base=jnp.asarray(Tb, dtype), T_tool=jnp.asarray(Tt, dtype), T_joint_link=jnp.asarray(C, dtype),
            joint_types=types, inertial=inert, **opt, name=name, joint_names=joint_names,
            link_names=link_names, tool_name="ee_link" if tool_name is None else tool_name, dh=dh,
            dropped_joints=tuple(dropped_joints), notes=tuple(notes),
        )

    @staticmethod
    def from_dh(
        a: Any,
        alpha: Any,
        d: Any,
        offset: Any = None,
        lower: Any = None,
        upper: Any = None,
        inertial: Any = None,
        name: str = "robot",
        dtype: Any = None,
        qd_max: Any = None,
        tau_max: Any = None,
        *,
        joint_types: Sequence[str] | None = None,
        T_base: Any = None,
        T_tool: Any = None,
        joint_names: Sequence[str] | None = None,
        link_names: Sequence[str] | None = None,
    ) -> "Robot":
        """Builds a chain from a standard DH table (thesis Table 2.1).

        ``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``; a revolute joint has ``theta_i = q_i +
        offset_i``, a prismatic one ``theta_i = offset_i`` and ``d_i = q_i + d``. In the general model
        (module docstring) joint frame i is DH frame i - 1 turned by theta_i (and slid by d_i), the
        link frame i is DH frame i (``T_joint_link[i] = Tz(d_i) Tx(a_i) Rx(alpha_i)``, the inertial
        parameters stay about the DH frames), and the tool is DH frame n.

        Args:
          a, alpha, d: (n,) DH parameters [m, rad, m].
          offset: (n,) joint offsets [rad]; zeros if None.
          lower, upper: (n,) joint limits [rad or m]; unlimited (+-inf) if None.
          inertial: (n, 10) inertial parameters in the DH frames, or None.
          name: label.
          dtype: floating dtype of the arrays; float64 if x64 is enabled, else float32.
          qd_max: (n,) joint speed limits (+inf for an unrated joint), or None.
          tau_max: (n,) joint torque limits (+inf for an unrated joint), or None.
          joint_types: (n,) "revolute" / "prismatic"; all revolute if None.
          T_base: (4, 4) pose of DH frame 0 in the world (identity if None).
          T_tool: (4, 4) tool in DH frame n (identity if None: the tool is DH frame n).
          joint_names, link_names: static labels (defaults ``joint_i``; ``base_link``, ``link_i``).

        Raises:
          ValueError: naming the argument, for unequal lengths, non-finite DH values, NaN limits,
            lower > upper, or speed/torque limits that are not > 0.
        """
        arrs, n, types, dh = _dh_table(a, alpha, d, offset, joint_types, "standard", "Robot.from_dh")
        a_, al, d_, off = (arrs[k] for k in ("a", "alpha", "d", "offset"))
        # joint frame i = DH_{i-1} Rz(theta_off) [Tz(d) for a prismatic joint]; DH_i = joint frame i  C_i
        C = np.stack([_trans(0, 0, 0 if types[i] == PRISMATIC else d_[i]) @ _trans(a_[i], 0, 0) @ _rotx(al[i])
                      for i in range(n)])
        T = []
        for i in range(n):
            prev = np.eye(4) if i == 0 else C[i - 1]
            T.append(prev @ _rotz(off[i]) @ (_trans(0, 0, d_[i]) if types[i] == PRISMATIC else np.eye(4)))
        Tt = C[-1] if T_tool is None else C[-1] @ _as_float(T_tool, "T_tool", "Robot.from_dh")
        return Robot.from_transforms(
            np.stack(T), np.tile([0.0, 0.0, 1.0], (n, 1)), types, lower, upper, T_base=T_base, T_tool=Tt,
            T_joint_link=C, inertial=inertial, qd_max=qd_max, tau_max=tau_max, name=name, joint_names=joint_names,
            link_names=link_names, dh=dh, dtype=dtype, where="Robot.from_dh",
        )

    @staticmethod
    def from_mdh(
        a: Any,
        alpha: Any,
        d: Any,
        offset: Any = None,
        lower: Any = None,
        upper: Any = None,
        inertial: Any = None,
        name: str = "robot",
        dtype: Any = None,
        qd_max: Any = None,
        tau_max: Any = None,
        *,
        joint_types: Sequence[str] | None = None,
        T_base: Any = None,
        T_tool: Any = None,
        joint_names: Sequence[str] | None = None,
        link_names: Sequence[str] | None = None,
    ) -> "Robot":
        """Builds a chain from a modified (Craig) DH table.

        ``A_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)``, with ``a[i]``, ``alpha[i]`` the
        values of row i (``a_{i-1}``, ``alpha_{i-1}`` in Craig's indexing: the common normal and twist
        *before* joint i); a revolute joint has ``theta_i = q_i + offset_i``, a prismatic one
        ``theta_i = offset_i`` and ``d_i = q_i + d``. Frame i sits on joint i's axis, so the joint
        frames and the link frames are Craig's frames and the inertial parameters are about them; the
        tool is frame n (``T_tool`` in frame n if given).

        Args and Raises: as :meth:`from_dh`.
        """
        arrs, n, types, dh = _dh_table(a, alpha, d, offset, joint_types, "modified", "Robot.from_mdh")
        T = [_rotx(arrs["alpha"][i]) @ _trans(arrs["a"][i], 0, 0) @ _rotz(arrs["offset"][i]) @ _trans(0, 0, arrs["d"][i])
             for i in range(n)]
        return Robot.from_transforms(
            np.stack(T), np.tile([0.0, 0.0, 1.0], (n, 1)), types, lower, upper, T_base=T_base, T_tool=T_tool,
            inertial=inertial, qd_max=qd_max, tau_max=tau_max, name=name, joint_names=joint_names,
            link_names=link_names, dh=dh, dtype=dtype, where="Robot.from_mdh",
        )


@dataclasses.dataclass(frozen=True, eq=False)
class RobotKey:
    """A concrete robot with equality and hash by :meth:`Robot.fingerprint` (from :meth:`Robot.cache_key`)."""

    fingerprint: str
    robot: Robot

    def __hash__(self) -> int:
        return hash(self.fingerprint)

    def __eq__(self, other) -> bool:
        return isinstance(other, RobotKey) and other.fingerprint == self.fingerprint


# --- host-side helpers of the constructors -----------------------------------------------------------


def _as_float(x: Any, key: str, where: str) -> np.ndarray:
    try:
        v = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{where}: {key} must be a float array ({err})") from None
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{where}: {key} contains non-finite values")
    return v


def _check_rigid(T: np.ndarray, key: str, where: str, tol: float = 1e-6) -> None:
    if T.shape != (4, 4):
        raise ValueError(f"{where}: {key} must have shape (4, 4), got {T.shape}")
    R = T[:3, :3]
    if (np.abs(T[3] - [0, 0, 0, 1]).max() > 1e-12 or np.abs(R.T @ R - np.eye(3)).max() > tol
            or np.linalg.det(R) < 0):
        raise ValueError(f"{where}: {key} is not a rigid transform (rotation not orthonormal with det +1, "
                         "or last row not [0, 0, 0, 1])")


def _joint_types(joint_types, n: int, where: str) -> tuple[str, ...]:
    types = tuple([REVOLUTE] * n if joint_types is None else joint_types)
    if len(types) != n or any(t not in JOINT_TYPES for t in types):
        raise ValueError(f"{where}: joint_types must be {n} of {JOINT_TYPES}, got {list(types)}")
    return types


def _dh_table(a, alpha, d, offset, joint_types, convention: str, where: str):
    """(checked arrays, n, joint types, DHTable) of a DH table's arguments."""
    arrs, n = _dh_arrays(a, alpha, d, offset, where)
    dh = DHTable(*(tuple(float(x) for x in arrs[k]) for k in ("a", "alpha", "d", "offset")), convention=convention)
    return arrs, n, _joint_types(joint_types, n, where), dh


def _dh_arrays(a, alpha, d, offset, where: str) -> tuple[dict[str, np.ndarray], int]:
    arrs = {}
    for key, val in (("a", a), ("alpha", alpha), ("d", d)):
        v = np.asarray(val, dtype=np.float64)
        if v.ndim != 1:
            raise ValueError(f"{where}: {key} must be 1-D (n,), got shape {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{where}: {key} contains non-finite values: {v}")
        arrs[key] = v
    n = arrs["a"].shape[0]
    if n == 0:
        raise ValueError(f"{where}: a robot needs at least one joint (a is empty)")
    for key in ("alpha", "d"):
        if arrs[key].shape[0] != n:
            raise ValueError(f"{where}: DH arrays must have equal length; a has {n}, {key} has {arrs[key].shape[0]}")
    off = np.zeros(n) if offset is None else np.asarray(offset, dtype=np.float64)
    if off.shape != (n,):
        raise ValueError(f"{where}: offset must have shape ({n},), got {off.shape}")
    if not np.all(np.isfinite(off)):
        raise ValueError(f"{where}: offset must be finite, got {off}")
    arrs["offset"] = off
    return arrs, n


def _rotz(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def _rotx(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    T = np.eye(4)
    T[1:3, 1:3] = [[c, -s], [s, c]]
    return T


def _trans(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def check_q(robot: Robot, q: Array, name: str = "q") -> Array:
    """Checks a single joint vector at trace time and returns it as an array.

    Args:
      robot: the chain.
      q: (n,) joint vector.
      name: argument name for the error message.

    Raises:
      ValueError: if ``q`` is not (n,) or (when concrete) contains NaN/inf.
    """
    q = jnp.asarray(q)
    if q.shape != (robot.n,):
        raise ValueError(f"{name} must have shape ({robot.n},) for robot '{robot.name}', got {q.shape}")
    if not jnp.issubdtype(q.dtype, jnp.floating):
        q = q.astype(robot.dtype)
    if not isinstance(q, jax.core.Tracer) and not np.all(np.isfinite(np.asarray(q))):
        raise ValueError(f"{name} contains NaN or inf: {np.asarray(q)}")
    return q
