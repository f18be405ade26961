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
* any arm from its file (:mod:`.arm`: a URDF's inertials as the prior, CLS-3 regions derived from its
  collision primitives or a documented default), links identified with joint-side terms (:mod:`.model`:
  viscous and smooth-sign Coulomb friction, an offset and the rotor inertia per joint, and the base
  parameters of the whole), and recordings MuJoCo makes of a perturbed copy of the arm
  (:mod:`.mujoco_sim`);
* the workflow's steps (:mod:`.toolbox`: setup, data, factors, estimates, evaluation), the run
  (:func:`run` / :func:`reproduce` of :mod:`.experiment`) and its tables, figures and report page
  (:mod:`.report`).
"""

from jaxclutter.identification import (
    arm,
    config,
    constraints,
    experiment,
    geometry,
    logchol,
    methods,
    model,
    mujoco_sim,
    recordings,
    regressors,
    report,
    simulate,
    toolbox,
    trajectories,
    validation,
)
from jaxclutter.identification.arm import arm_setup, urdf_setup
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
from jaxclutter.identification.model import COULOMB_WIDTH, ExtendedBase, JointModel, extend_base, trajectory_identifiability
from jaxclutter.identification.mujoco_sim import JointDynamics, Perturbation, SimConfig, write_simulated_recordings
from jaxclutter.identification.recordings import Recording, Samples, load_recording, preprocess, save_recording
from jaxclutter.identification.regressors import LSData, build_ls_data
from jaxclutter.identification.simulate import TrueRobot, jaco2_truth, simulate_recording, truth_from_json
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
from jaxclutter.identification.validation import errors, joint_errors, model_torques, pd_fraction, predicted_torques

__all__ = [
    # modules
    "arm", "config", "constraints", "experiment", "geometry", "logchol", "methods", "model", "mujoco_sim",
    "recordings", "regressors", "report", "simulate", "toolbox", "trajectories", "validation",
    # any arm, joint-side terms, MuJoCo recordings
    "arm_setup", "urdf_setup", "JointModel", "ExtendedBase", "extend_base", "trajectory_identifiability",
    "COULOMB_WIDTH", "JointDynamics", "Perturbation", "SimConfig", "write_simulated_recordings", "truth_from_json",
    "model_torques",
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
