"""URDF export and import under their historical module name: see :mod:`jaxclutter.robot_io`.

``to_urdf`` (:mod:`jaxclutter.robot_io.export`) writes any chain as URDF; ``from_urdf``
(:mod:`jaxclutter.robot_io.urdf`) reads one.
"""

from jaxclutter.robot_io.export import UNLIMITED_RAD, UNRATED_EFFORT, UNRATED_VELOCITY, to_urdf
from jaxclutter.robot_io.urdf import from_urdf

__all__ = ["to_urdf", "from_urdf", "UNLIMITED_RAD", "UNRATED_EFFORT", "UNRATED_VELOCITY"]
