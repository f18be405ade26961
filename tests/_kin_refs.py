"""The kinematics references of the tests (``jaxclutter.testing.kinematics_refs``, importable
outside tests/ so that experiments/kinematics_agreement.py can use them too)."""

from jaxclutter.testing.kinematics_refs import *  # noqa: F401,F403
from jaxclutter.testing.kinematics_refs import __all__  # noqa: F401
