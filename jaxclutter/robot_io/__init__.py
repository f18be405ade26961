"""Robots from and to files: URDF and MJCF import, URDF export (host-side).

* :func:`from_urdf` (:mod:`jaxclutter.robot_io.urdf`): a URDF file or string, standard-library XML;
* :func:`from_mjcf` (:mod:`jaxclutter.robot_io.mjcf`): an MJCF file or string, read by MuJoCo's own
  compiler (meshes are dropped before compiling, so missing mesh files do not matter);
* :func:`to_urdf` (:mod:`jaxclutter.robot_io.export`): any chain as URDF, for Pinocchio,
  pytorch-kinematics and MuJoCo;
* :mod:`jaxclutter.robot_io.tree`: the kinematic tree both importers build and the serial chain
  picked from it (base and tip links, fixed joints folded, mimic and gripper joints left out,
  inertials lumped).

The same functions are reachable as ``jaxclutter.robots.from_urdf`` and ``jaxclutter.robots.from_mjcf``.
"""

from jaxclutter.robot_io.export import UNLIMITED_RAD, UNRATED_EFFORT, UNRATED_VELOCITY, to_urdf
from jaxclutter.robot_io.mjcf import from_mjcf
from jaxclutter.robot_io.urdf import from_urdf

__all__ = ["from_urdf", "from_mjcf", "to_urdf", "UNLIMITED_RAD", "UNRATED_EFFORT", "UNRATED_VELOCITY"]
