"""The steps of the identification workflow of thesis ch. 7, each a host-side function.

:func:`make_setup` (robot, base parameters, CAD prior and CLS regions) -> :func:`load_data` (the
simulated robot on the stored exciting trajectories, or a user's recordings, filtered) ->
:func:`build_factors` (triangular forms through the regressor cache) -> :func:`estimate_all` (every
method on one identification set) -> :func:`evaluate` (Eq. 2.59/2.60 errors, per-joint errors on the
validation set, the constraint checks of Table 2.6 per link, M(q) > 0 on sampled configurations).
:func:`jaxclutter.identification.experiment.run` strings them together and writes the outputs.

A new robot plugs in at :func:`make_setup` (its :class:`Setup`: a float64 model with ``n``, joint
limits, its base parameters and a :class:`~jaxclutter.identification.methods.Prior`): the built-in
Jaco2 of the thesis (:data:`SETUPS`) or any URDF arm (``config.urdf``,
:func:`jaxclutter.identification.arm.urdf_setup`); every later step only reads the setup. The model
identified is links plus the joint-side terms of ``Setup.joint``
(:mod:`jaxclutter.identification.model`).

Library code: no printing; ``progress(stage, done, total)`` is called as work proceeds.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Callable

import numpy as np

from jaxclutter.identification import methods as M
from jaxclutter.utils.report import Progress, silent
from jaxclutter.identification.config import LOGCHOL, IdentificationConfig
from jaxclutter.identification.constraints import check_constraints
from jaxclutter.identification.model import JointModel, extend_base, split, trajectory_identifiability
from jaxclutter.identification.recordings import Recording, Samples, load_recording, preprocess
from jaxclutter.identification.regressors import LSData, build_ls_data
from jaxclutter.identification.validation import (
    base_std,
    errors,
    full_from_base,
    joint_errors,
    min_mass_eigenvalues,
    model_torques,
    pd_summary,
    sample_configurations,
)

@dataclasses.dataclass(frozen=True)
class Setup:
    """What every step reads about the robot.

    Attributes:
      robot: concrete float64 robot model. bp: base parameters of links plus joint terms
        (:class:`~jaxclutter.identification.model.ExtendedBase`).
      prior: the CAD parameters and the regions of the constrained methods.
      joint: the joint-side terms identified with the links. notes: how the regions were made.
      frame: the name of the frames the link parameters are about. joint_names: the model's joint names.
    """

    robot: object
    bp: object
    prior: M.Prior
    joint: JointModel = JointModel()
    notes: tuple[str, ...] = ()
    frame: str = "DH"
    joint_names: tuple[str, ...] = ()


def jaco2_setup(joint: JointModel = JointModel()) -> Setup:
    """The float64 Jaco2 model, its base parameters (43 rigid) and the CAD prior with the CLS regions."""
    import jax
    import jax.numpy as jnp

    from jaxclutter import robots
    from jaxclutter.dynamics import base_parameters
    from jaxclutter.identification.arm import joint_prior
    from jaxclutter.identification.geometry import jaco2_com_ellipsoids_dh, jaco2_link_ellipsoids_dh

    with jax.enable_x64(True):
        robot = robots.jaco2(jnp.float64)
        bp = extend_base(base_parameters(robot, jax.random.PRNGKey(0)), robot, joint)
    prior = M.make_prior(np.asarray(robot.inertial, float), jaco2_com_ellipsoids_dh(), jaco2_link_ellipsoids_dh(),
                         **joint_prior(robot, joint))
    return Setup(robot, bp, prior, joint, ("link regions: the Jaco2 mesh ellipsoids (data/identification/jaco2.json)",))


# Robot name -> setup builder (given the joint model); a new built-in robot adds its entry. Any URDF
# arm comes in through ``config.urdf`` instead.
SETUPS: dict[str, Callable[[JointModel], Setup]] = {"jaco2": jaco2_setup}


def make_setup(cfg: IdentificationConfig) -> Setup:
    """The :class:`Setup` of ``cfg.urdf`` (a URDF arm) or of the built-in ``cfg.robot``."""
    joint = JointModel(cfg.model_terms(), cfg.coulomb_width)
    if cfg.urdf is not None:
        from jaxclutter.identification.arm import urdf_setup

        return urdf_setup(cfg.urdf, cfg.base_link, cfg.tip_link, joint)
    if cfg.robot not in SETUPS:
        raise ValueError(f"robot must be one of {tuple(SETUPS)}, got {cfg.robot!r}")
    return SETUPS[cfg.robot](joint)


@dataclasses.dataclass(frozen=True)
class DataSets:
    """The recordings of a run and their filtered samples.

    Attributes:
      raws: recordings as measured (:class:`Recording`). sets: filtered and differentiated samples.
      names: a label per set. i_id, i_val: indices of the identification and validation sets.
      truth: the simulated robot (:class:`~jaxclutter.identification.simulate.TrueRobot`) or None (user data).
    """

    raws: list[Recording]
    sets: list[Samples]
    names: list[str]
    i_id: int
    i_val: int
    truth: object | None = None


def simulated_samples(setup: Setup, cfg: IdentificationConfig,
                      progress: Progress = silent) -> tuple[list[Recording], list[Samples]]:
    """The five simulated recordings (raw) and their filtered samples on the stored exciting trajectories.

    Trajectory k (0-based) gets the noise seed ``100 seed + k + 1``.
    """
    from jaxclutter.identification.simulate import jaco2_truth, simulate_recording
    from jaxclutter.identification.trajectories import jaco2_trajectories

    truth = jaco2_truth()
    raws, samples = [], []
    trajs = jaco2_trajectories()
    for k, traj in enumerate(trajs):
        rec = simulate_recording(setup.robot, truth, traj, cfg.duration_s, seed=cfg.seed * 100 + k + 1, fs=cfg.fs)
        rec = dataclasses.replace(rec, source=f"simulated trajectory {k + 1}")
        raws.append(rec)
        samples.append(preprocess(rec, cfg.cutoff_hz))
        progress("simulate", k + 1, len(trajs))
    return raws, samples


def load_data(setup: Setup, cfg: IdentificationConfig, progress: Progress = silent) -> DataSets:
    """The run's data: ``cfg.data`` / ``cfg.val_data`` when given, else the simulated robot.

    Raises:
      ValueError / FileNotFoundError: a bad recording (naming the file and row).
    """
    if cfg.simulated:
        from jaxclutter.identification.simulate import jaco2_truth

        raws, sets = simulated_samples(setup, cfg, progress)
        return DataSets(raws, sets, [f"trajectory {k + 1}" for k in range(len(sets))], cfg.id_traj - 1,
                        cfg.val_traj - 1, jaco2_truth())
    files = [cfg.data] + ([cfg.val_data] if cfg.val_data is not None else [])
    raws = [load_recording(f, setup.robot.n, setup.bp.n_b, cfg.convention, cfg.robot,
                           joint_names=setup.joint_names or None) for f in files]
    sets = [preprocess(r, cfg.cutoff_hz) for r in raws]
    return DataSets(raws, sets, [Path(f).name for f in files], 0, len(sets) - 1, load_truth(cfg.truth, setup))


def load_truth(path, setup: Setup):
    """The true arm of a ``truth.json`` (:meth:`~jaxclutter.identification.simulate.TrueRobot.to_json`
    under the key ``"truth"``), or None for ``path`` None."""
    if path is None:
        return None
    import json

    from jaxclutter.identification.simulate import truth_from_json

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"truth file {path} does not exist")
    try:
        d = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(d, dict) or not isinstance(d.get("truth"), dict):
        raise ValueError(f"{path}: expected an object with a 'truth' object (TrueRobot.to_json)")
    return truth_from_json(d["truth"], setup.robot.n, str(path))


def build_factors(setup: Setup, data: DataSets, cache_dir: str | Path | None,
                  progress: Progress = silent) -> tuple[list[LSData], list[bool]]:
    """The triangular form of every data set (through the cache); ``built[k]`` is False for a cache hit."""
    lss, built = [], []
    for name, s in zip(data.names, data.sets):
        ls, b = build_ls_data(setup.robot, s, cache_dir, progress=progress, stage=f"regressor {name}", joint=setup.joint)
        lss.append(ls)
        built.append(b)
    return lss, built


def _estimate(method: str, ls: LSData, setup: Setup, cfg: IdentificationConfig, uls_b: np.ndarray | None) -> M.Estimate:
    K, base_idx, prior = setup.bp.K, setup.bp.base_idx, setup.prior
    if method == "CAD":
        return M.cad(prior, K)
    if method == "ULS":
        return M.uls(ls, base_idx)
    if method == "CLS-1":
        return M.cls1(uls_b if uls_b is not None else M.uls(ls, base_idx).pi_b, K, prior, cfg.reg, cfg.solver)
    if method == "CLS-2":
        return M.cls2(ls, K, prior, cfg.reg, cfg.solver)
    if method == "CLS-3":
        return M.cls3(ls, K, prior, cfg.reg, cfg.solver)
    if method != LOGCHOL:
        raise ValueError(f"unknown method {method!r}")
    from jaxclutter.identification.logchol import fit_logchol

    P, info = fit_logchol(ls, prior.pi_cad, prior.com_regions, prior.link_regions, cfg.reg.gamma_r, cfg.lc_steps,
                          prior.joint_cad, prior.joint_lower, prior.joint_upper)
    e = M.Estimate(LOGCHOL, P, np.zeros(0), info["solve_s"], "fixed steps", "optax.lbfgs", info["pi_joint"])
    return dataclasses.replace(e, pi_b=K @ e.vector())


def estimate_all(ls: LSData, setup: Setup, cfg: IdentificationConfig, methods=None, progress: Progress = silent,
                 tag: str = "solve") -> dict[str, M.Estimate | M.SolveError]:
    """Every method (default ``cfg.methods``) on one identification set; a failed solve is kept as its
    :class:`~jaxclutter.identification.methods.SolveError`."""
    methods = cfg.methods if methods is None else methods
    out: dict[str, M.Estimate | M.SolveError] = {}
    uls_b = None
    for k, m in enumerate(methods):
        try:
            e = _estimate(m, ls, setup, cfg, uls_b)
            if m == "ULS":
                uls_b = e.pi_b
            out[m] = e
        except M.SolveError as err:
            out[m] = err
        progress(tag, k + 1, len(methods))
    return out


def full_parameters(e: M.Estimate, setup: Setup) -> tuple[np.ndarray, np.ndarray]:
    """(links (n, 10), joint terms (n, k)) of an estimate; for ULS the base values in the base columns
    (same ``pi_b``, so the same torques and the same M(q))."""
    n, k = setup.robot.n, setup.joint.k
    if e.pi_full is not None:
        return np.asarray(e.pi_full), (np.zeros((n, 0)) if e.pi_joint is None else np.asarray(e.pi_joint))
    return split(full_from_base(e.pi_b, setup.bp.base_idx, n, 0) if k == 0 else
                 np.concatenate([x.reshape(-1) for x in full_from_base(e.pi_b, setup.bp.base_idx, n, k)]), n, k)


def armature(setup: Setup, phi: np.ndarray) -> np.ndarray | None:
    """(n,) rotor inertias of joint parameters ``phi`` (n, k), or None when the model has none."""
    return np.asarray(phi)[:, setup.joint.index("armature")] if "armature" in setup.joint.terms else None


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """One method's validation (thesis Sec. 2.1.8).

    Attributes:
      row: the method's entry of ``metrics["methods"]`` (JSON values).
      std: (n_b,) standard deviations of the base parameters, Eq. (2.60), on the identification set.
      tau_val: (T_val, n) predicted torques on the validation samples [N m].
      min_eig: (n_pd,) smallest eigenvalue of M(q) at each sampled configuration [kg m^2].
      checks: the :func:`~jaxclutter.identification.constraints.check_constraints` result, or None (ULS).
    """

    row: dict
    std: np.ndarray
    tau_val: np.ndarray
    min_eig: np.ndarray
    checks: dict | None


def evaluate(e: M.Estimate, setup: Setup, ls_id: LSData, ls_val: LSData, val: Samples, q_pd: np.ndarray,
             truth=None) -> Evaluation:
    """Errors (Eq. 2.59) on the identification and validation sets, Eq. (2.60), per-joint errors on ``val``,
    the constraint checks (full estimates) and the M(q) > 0 test on ``q_pd`` (n_pd, n)."""
    bp, prior = setup.bp, setup.prior
    e_id = errors(ls_id, e.pi_b, bp.base_idx)
    e_val = errors(ls_val, e.pi_b, bp.base_idx)
    full, phi = full_parameters(e, setup)
    tau_val = model_torques(setup.robot, full, val.q, val.qd, val.qdd, setup.joint, phi)
    lam = min_mass_eigenvalues(setup.robot, full, q_pd, armature(setup, phi))
    pd = pd_summary(lam)
    row = {"status": e.status, "solver": e.solver, "solve_s": e.solve_s,
           "id_error": e_id["error"], "id_error_rel": e_id["error_rel"],
           "val_error": e_val["error"], "val_error_rel": e_val["error_rel"],
           "val_joint_error_rel": joint_errors(val.tau, tau_val)["error_rel"],
           "pd_fraction": pd["fraction"], "min_eig_M": pd["min"], "median_min_eig_M": pd["median"]}
    checks = None
    if e.pi_full is not None:
        checks = check_constraints(e.pi_full, prior.com_regions, prior.link_regions, prior.mc_lower, prior.mc_upper)
        row["constraints"] = {k: {"ok": v["ok"], "worst": v["worst"], "per_link": list(v["per_link"])}
                              for k, v in checks.items()}
        row["constraints_ok"] = bool(all(v["ok"] for v in checks.values()))
        row["masses"] = np.asarray(e.pi_full)[:, 0].tolist()
        row["total_mass"] = float(np.sum(np.asarray(e.pi_full)[:, 0]))
    else:
        row["constraints"] = None
        row["constraints_ok"] = None  # no full parameters to check (ULS)
    if setup.joint.k:
        row["joint_terms"] = {t: phi[:, c].tolist() for c, t in enumerate(setup.joint.terms)}
    if truth is not None:
        row.update(truth_errors(e, setup, truth))
    return Evaluation(row, base_std(ls_id, e.pi_b, bp.base_idx), tau_val, lam, checks)


def truth_pi_b(setup: Setup, truth) -> np.ndarray:
    """(n_b,) the true arm's base parameters (links and joint terms)."""
    return setup.bp.K @ np.concatenate([truth.inertial.reshape(-1), truth.joint_vector(setup.joint.terms).reshape(-1)])


def truth_errors(e: M.Estimate, setup: Setup, truth) -> dict:
    """Errors of an estimate to the true arm: ``param_error_to_truth`` (relative, all base parameters),
    ``link_base_error_to_truth`` (the base parameters that are not joint terms of their own),
    ``param_error_full`` (full link parameters, when the estimate has them) and, per joint term,
    ``joint_term_error`` ``{term: [estimate - truth per joint]}``."""
    bp = setup.bp
    pib_true = truth_pi_b(setup, truth)
    out = {"param_error_to_truth": float(np.linalg.norm(e.pi_b - pib_true) / np.linalg.norm(pib_true))}
    links = np.setdiff1d(np.arange(bp.n_b), bp.joint_base)
    if setup.joint.k:
        out["link_base_error_to_truth"] = float(np.linalg.norm(e.pi_b[links] - pib_true[links])
                                                / np.linalg.norm(pib_true[links]))
    if e.pi_full is not None:
        out["param_error_full"] = float(np.linalg.norm(np.asarray(e.pi_full) - truth.inertial)
                                        / np.linalg.norm(truth.inertial))
    if setup.joint.k:
        _, phi = full_parameters(e, setup)
        tv = truth.joint_vector(setup.joint.terms)
        out["joint_term_error"] = {t: (phi[:, c] - tv[:, c]).tolist() for c, t in enumerate(setup.joint.terms)}
    return out


def failed_row(err: M.SolveError) -> dict:
    """The ``metrics["methods"]`` entry of a method whose solve failed."""
    return {"status": f"failed: {err}", "id_error_rel": None, "val_error_rel": None, "pd_fraction": None,
            "constraints_ok": None, "solve_s": None}


def cross_table(results: dict[int, dict], lss: list[LSData], setup: Setup, methods) -> dict[str, list[list]]:
    """``{method: [[varsigma_r of the estimate of set i on set j]]}`` (rows: identification set i; None: failed)."""
    out = {}
    for m in methods:
        out[m] = [[None if isinstance(results[k][m], M.SolveError)
                   else errors(ls, results[k][m].pi_b, setup.bp.base_idx)["error_rel"] for ls in lss]
                  for k in sorted(results)]
    return out


def cross_summary(cross: dict[str, list[list]], thesis_methods=M.METHODS) -> dict[str, dict]:
    """Per method of a cross table (:func:`cross_table`): the mean varsigma_r on the diagonal (its own
    identification set) and off it (validation on the others), and in how many off-diagonal cells it is
    the smallest, among the thesis's five methods (``best_of_thesis_methods``) and among all
    (``best_of_all``); a failed solve counts as +inf."""
    ms = list(cross)
    C = np.array([[[np.inf if x is None else x for x in row] for row in cross[m]] for m in ms], float)
    k = C.shape[1]
    off = ~np.eye(k, dtype=bool)
    thesis = [i for i, m in enumerate(ms) if m in thesis_methods]
    best_all = np.argmin(C, axis=0)[off]
    best_thesis = np.asarray(thesis)[np.argmin(C[thesis], axis=0)[off]] if thesis else np.array([], int)
    return {m: {"diagonal_mean": float(np.mean(np.diag(C[i]))), "off_diagonal_mean": float(np.mean(C[i][off])),
                "best_of_all": int(np.sum(best_all == i)),
                "best_of_thesis_methods": int(np.sum(best_thesis == i)) if m in thesis_methods else None}
            for i, m in enumerate(ms)}


def param_json(e: M.Estimate, setup: Setup, std: np.ndarray) -> dict:
    """The ``params/<METHOD>.json`` document of an estimate (frame, order, base values and std, inertials)."""
    from jaxclutter.dynamics import PARAM_NAMES

    d = {"method": e.method, "frame": setup.frame, "order": list(PARAM_NAMES),
         "base": {"names": list(setup.bp.labels), "expressions": list(setup.bp.numeric),
                  "values": e.pi_b.tolist(), "std": std.tolist()},
         "solver": e.solver, "status": e.status, "solve_s": e.solve_s}
    if setup.joint_names:
        d["joint_names"] = list(setup.joint_names)
    if e.pi_full is not None:
        d["inertial"] = np.asarray(e.pi_full).tolist()
    if setup.joint.k:
        d["joint_terms"] = {"terms": list(setup.joint.terms), "coulomb_width": setup.joint.width,
                            "model": "tau_j = fv qd + fc tanh(qd / coulomb_width) + off + Ia qdd"}
        if e.pi_full is not None:
            d["joint_terms"]["values"] = np.asarray(e.pi_joint).tolist()
    return d


def trajectory_stats(data: DataSets, lss: list[LSData], setup: Setup) -> list[dict]:
    """Per data set: samples, rows, the singular values of its stacked base regressor (thesis 2.1.9)
    and which base parameters it identifies (:func:`~jaxclutter.identification.model.trajectory_identifiability`:
    ``not_identifiable`` labels, ``scaled_cond``, and per joint term of its own whether it is identifiable)."""
    out = []
    for name, ls in zip(data.names, lss):
        sv = ls.base_singular_values(setup.bp.base_idx)
        ident = trajectory_identifiability(ls, setup.bp)
        out.append({"name": name, "samples": int(ls.n_samples), "rows": int(ls.n_rows),
                    "cond": float(sv[0] / sv[-1]), "sigma_min": float(sv[-1]), "sigma_max": float(sv[0]),
                    "not_identifiable": ident["not_identifiable"], "scaled_cond": ident["scaled_cond"],
                    "joint_terms_identifiable": {k: v["identifiable"] for k, v in ident["joint_terms"].items()}})
    return out


def configurations(setup: Setup, cfg: IdentificationConfig) -> np.ndarray:
    """(n_pd, n) configurations of the M(q) > 0 test (uniform over the joint range, ``cfg.seed``)."""
    return sample_configurations(setup.robot, cfg.n_pd, cfg.seed)
