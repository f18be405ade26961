"""Dynamic identification of a manipulator's inertial parameters (thesis Sec. 2.1.5-2.1.10, ch. 7).

Exciting Fourier trajectories (:mod:`.trajectories`), a simulated stand-in for a real arm
(:mod:`.simulate`), user recordings and filtering (:mod:`.recordings`), the stacked regressor in
triangular form with a disk cache (:mod:`.regressors`), the methods CAD / ULS / CLS-1 / CLS-2 / CLS-3
(:mod:`.methods`, cvxpy) and a solver-free log-Cholesky CLS-3 (:mod:`.logchol`, optax), the
constraint checks (:mod:`.constraints`), validation (:mod:`.validation`) and the workflow
(:func:`run_identification`).
"""

from jaxclutter.identification.constraints import check_constraints
from jaxclutter.identification.geometry import Ellipsoid, jaco2_com_ellipsoids_dh, jaco2_link_ellipsoids_dh
from jaxclutter.identification.methods import METHODS, Estimate, Prior, Regularisation, SolveError, make_prior
from jaxclutter.identification.recordings import Recording, Samples, load_recording, preprocess, save_recording
from jaxclutter.identification.regressors import LSData, build_ls_data
from jaxclutter.identification.simulate import TrueRobot, jaco2_truth, simulate_recording
from jaxclutter.identification.toolbox import ALL_METHODS, Config, jaco2_setup, run_identification
from jaxclutter.identification.trajectories import FourierTrajectory, jaco2_trajectories, optimise_trajectory

__all__ = [
    "check_constraints", "Ellipsoid", "jaco2_com_ellipsoids_dh", "jaco2_link_ellipsoids_dh", "METHODS", "Estimate",
    "Prior", "Regularisation", "SolveError", "make_prior", "Recording", "Samples", "load_recording", "preprocess",
    "save_recording", "LSData", "build_ls_data", "TrueRobot", "jaco2_truth", "simulate_recording", "ALL_METHODS", "Config",
    "jaco2_setup", "run_identification", "FourierTrajectory", "jaco2_trajectories", "optimise_trajectory",
]
