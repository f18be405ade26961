"""Dynamic identification of a manipulator's inertial parameters (thesis Sec. 2.1.5-2.1.10, ch. 7).

The chapter's rooms:

* settings: :class:`IdentificationConfig` (``.quick()``; :mod:`.config`), shared by the CLI
  ``jaxclutter identification`` (alias ``identify``) and ``jaxclutter reproduce``;
* the math: exciting Fourier trajectories (:mod:`.trajectories`), a simulated stand-in for a real arm
  (:mod:`.simulate`), user recordings and filtering (:mod:`.recordings`), the stacked regressor in
  triangular form with a disk cache (:mod:`.regressors`), the methods CAD / ULS / CLS-1 / CLS-2 / CLS-3
  (:mod:`.methods`, cvxpy) and a solver-free log-Cholesky CLS-3 (:mod:`.logchol`, optax), the link
  regions (:mod:`.geometry`), the constraint checks (:mod:`.constraints`) and validation
  (:mod:`.validation`: Eq. 2.59/2.60, per-joint torques, M(q) > 0);
* the workflow's steps (:mod:`.toolbox`: setup, data, factors, estimates, evaluation), the run
  (:func:`run` / :func:`reproduce` of :mod:`.experiment`) and its tables, figures and report page
  (:mod:`.report`).
"""

from jaxclutter.identification import (
    config,
    constraints,
    experiment,
    geometry,
    logchol,
    methods,
    recordings,
    regressors,
    report,
    simulate,
    toolbox,
    trajectories,
    validation,
)
from jaxclutter.identification.config import ALL_METHODS, LOGCHOL, IdentificationConfig, parse_methods
from jaxclutter.identification.constraints import check_constraints
from jaxclutter.identification.experiment import reproduce, reproduce_config, run
from jaxclutter.identification.geometry import Ellipsoid, jaco2_com_ellipsoids_dh, jaco2_link_ellipsoids_dh
from jaxclutter.identification.logchol import fit_logchol
from jaxclutter.identification.methods import (
    METHODS,
    Estimate,
    Prior,
    Regularisation,
    SolveError,
    cad,
    cls1,
    cls2,
    cls3,
    make_prior,
    uls,
)
from jaxclutter.identification.recordings import Recording, Samples, load_recording, preprocess, save_recording
from jaxclutter.identification.regressors import LSData, build_ls_data
from jaxclutter.identification.simulate import TrueRobot, jaco2_truth, simulate_recording
from jaxclutter.identification.toolbox import (
    DataSets,
    Evaluation,
    Setup,
    estimate_all,
    evaluate,
    jaco2_setup,
    load_data,
    make_setup,
)
from jaxclutter.identification.trajectories import FourierTrajectory, jaco2_trajectories, optimise_trajectory
from jaxclutter.identification.validation import errors, joint_errors, pd_fraction, predicted_torques

__all__ = [
    # modules
    "config", "constraints", "experiment", "geometry", "logchol", "methods", "recordings", "regressors", "report",
    "simulate", "toolbox", "trajectories", "validation",
    # settings and the run
    "IdentificationConfig", "ALL_METHODS", "LOGCHOL", "parse_methods", "run", "reproduce", "reproduce_config",
    # workflow steps
    "Setup", "DataSets", "Evaluation", "make_setup", "jaco2_setup", "load_data", "estimate_all", "evaluate",
    # methods
    "METHODS", "Estimate", "Prior", "Regularisation", "SolveError", "make_prior", "cad", "uls", "cls1", "cls2",
    "cls3", "fit_logchol",
    # data
    "Recording", "Samples", "load_recording", "save_recording", "preprocess", "LSData", "build_ls_data",
    "TrueRobot", "jaco2_truth", "simulate_recording", "FourierTrajectory", "jaco2_trajectories",
    "optimise_trajectory",
    # regions, checks, validation
    "Ellipsoid", "jaco2_com_ellipsoids_dh", "jaco2_link_ellipsoids_dh", "check_constraints", "errors",
    "joint_errors", "pd_fraction", "predicted_torques",
]
