"""Rigid-body dynamics, the joint-torque regressor and base parameters (thesis Sec. 2.1.2-2.1.7).

Pure single-instance functions (``rnea``, ``mass_matrix``, ``bias_forces``, ``gravity``,
``coriolis``, ``forward_dynamics``, ``regressor``) to batch with ``jax.vmap``; the host-side
:func:`base_parameters` (Gautier's numerical QR) with its Table 2.2 / 2.3 analogues
(``identifiability_table``, ``combinations_table``) and the inertial-parameter helpers of
:mod:`jaxclutter.dynamics.inertia`. The chapter (``DynamicsConfig``, ``base_params_report``, ``run``,
``reproduce``) is :mod:`jaxclutter.dynamics.experiment` (``jaxclutter dynamics base-params|run``).
"""

from jaxclutter.dynamics import experiment
from jaxclutter.dynamics.base_params import BaseParameters, base_parameters, combinations_table, identifiability_table
from jaxclutter.dynamics.experiment import DynamicsConfig, base_params_report
from jaxclutter.dynamics.inertia import (
    PARAM_NAMES,
    check_physical,
    full_param_names,
    inertial_from_com,
    inertial_to_com,
    is_physical,
    param_name,
    pseudo_inertia,
    random_physical,
    transform_inertial,
)
from jaxclutter.dynamics.regressor import regressor
from jaxclutter.dynamics.rnea import (
    GRAVITY,
    bias_forces,
    coriolis,
    forward_dynamics,
    gravity,
    mass_matrix,
    rnea,
)

__all__ = [
    "rnea", "mass_matrix", "bias_forces", "gravity", "coriolis", "forward_dynamics", "regressor",
    "base_parameters", "BaseParameters", "GRAVITY", "PARAM_NAMES", "check_physical", "is_physical",
    "full_param_names", "inertial_from_com", "transform_inertial", "pseudo_inertia", "inertial_to_com",
    "param_name", "random_physical", "identifiability_table", "combinations_table", "base_params_report",
    "DynamicsConfig", "experiment",
]
