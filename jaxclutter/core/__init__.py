"""Internal numerical layer shared by the subpackages; no stability promise.

Like MJX's ``_src``: the code here is what :mod:`jaxclutter.kinematics`, :mod:`jaxclutter.ik`,
:mod:`jaxclutter.dynamics` and the chapter-5 workspace package are built from, and any subpackage of
jaxclutter may import it. Users should call those packages' public functions instead; names here may
change without notice.

* :mod:`jaxclutter.core.chain`: the step-frame recursion every serial chain is run as (a DH-like
  form for a concrete robot, a general one for a traced robot), frames, joint axes, the geometric
  Jacobian and its derivative, single instance, for ``vmap``.
* :mod:`jaxclutter.core.lanes`: the same chain written lane-wise (every scalar a (B,) vector or a Python
  float folded at trace time), for the hand-written Pallas kernels and the lane-wise XLA paths.
* :mod:`jaxclutter.core.linalg`: small dense solves unrolled over static sizes (Cholesky, SPD solve,
  log-det), which take arrays and lanes alike.
* :mod:`jaxclutter.core.trig`: sin and cos together by one quadrant reduction.

Rules of the layer: modules here import only each other, :mod:`jaxclutter.robot` and JAX/NumPy (never a
subpackage, so there is no import cycle); names without a leading underscore may be imported by any
subpackage; a leading underscore keeps a name inside its module. The backend names, input checks and
"auto" rules of the batched entry points are public and live in :mod:`jaxclutter.backends`.
"""
