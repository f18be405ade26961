"""Independent references for tests and agreement experiments (host-side, NumPy and third-party libraries).

Not part of the library's computations: the modules here re-implement or wrap competitors
(Pinocchio, pytorch-kinematics, plain NumPy products) so that the test suite and
``experiments/kinematics_agreement.py`` compare jaxclutter against code that shares none of its
formulas. Importable from an installed wheel; the optional libraries are imported only when a
reference that needs them is built.
"""
