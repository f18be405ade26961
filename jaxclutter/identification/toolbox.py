"""The identification workflow of thesis ch. 7 as one Python call (:func:`run_identification`).

Host-side orchestration: data (the simulated Jaco2 of :mod:`~jaxclutter.identification.simulate` on the
five stored exciting trajectories, or a user's recording), triangular forms through the regressor
cache, every method on the identification set, validation (Eq. 2.59-2.60, Table 2.6, M(q) > 0 on
sampled configurations), and the outputs

* ``out/params/<METHOD>.json``: ``frame`` "DH", ``order`` (the 10 names of pi_i), ``inertial`` (n x 10,
  all but ULS), ``base`` (names, values, std);
* ``out/metrics.json``: ``{"methods": {M: {id_error_rel, val_error_rel, pd_fraction, constraints_ok,
  solve_s, param_error_to_truth (simulated only), ...}}, "cross": ..., "trajectories": ...}``;
* ``out/tables.md`` and ``out/figures/*.png`` (:mod:`~jaxclutter.identification.report`).

Library code: no printing; ``progress(stage, done, total)`` is called as work proceeds.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Callable

import numpy as np

from jaxclutter.identification import methods as M
from jaxclutter.identification.constraints import check_constraints
from jaxclutter.identification.recordings import Samples, load_recording, preprocess
from jaxclutter.identification.regressors import LSData, build_ls_data
from jaxclutter.identification.validation import base_std, errors, full_from_base, pd_fraction, sample_configurations
from jaxclutter.utils.io import atomic_write_json, atomic_write_text

LOGCHOL = "CLS-3-LC"
ALL_METHODS = (*M.METHODS, LOGCHOL)
ROBOTS = ("jaco2",)
N_TRAJECTORIES = 5

Progress = Callable[[str, int, int], None]


@dataclasses.dataclass(frozen=True)
class Config:
    """Settings of one identification run (defaults: the thesis's choice, trajectory 4 / 3, all methods).

    Attributes:
      robot: robot model name. id_traj, val_traj: 1-based stored trajectories (simulated data).
      methods: subset of :data:`ALL_METHODS`. solver: "clarabel" or "scs".
      duration_s: length of each simulated recording [s] (300 s = 30,000 samples at 100 Hz).
      fs: simulated sampling rate [Hz]. cutoff_hz: Butterworth cut-off [Hz] (None: no filter).
      n_pd: configurations of the M(q) > 0 test. cross: all 5 x 5 id/val pairs (simulated data).
      seed: noise and sampling seed. convention: joint convention of user files ("dh" / "kinova").
      lc_steps: L-BFGS steps of the log-Cholesky CLS-3. figures: write figures.
      cache_dir: regressor cache (None: ``out/cache``). reg: regularisation weights.
    """

    robot: str = "jaco2"
    id_traj: int = 4
    val_traj: int = 3
    methods: tuple[str, ...] = ALL_METHODS
    solver: str = "clarabel"
    duration_s: float = 300.0
    fs: float = 100.0
    cutoff_hz: float | None = 5.0
    n_pd: int = 10000
    cross: bool = True
    seed: int = 0
    convention: str = "dh"
    lc_steps: int = 300
    figures: bool = True
    cache_dir: str | None = None
    reg: M.Regularisation = M.Regularisation()

    def check(self) -> None:
        if self.robot not in ROBOTS:
            raise ValueError(f"robot must be one of {ROBOTS}, got {self.robot!r}")
        for name in ("id_traj", "val_traj"):
            k = getattr(self, name)
            if not 1 <= k <= N_TRAJECTORIES:
                raise ValueError(f"{name} must be in 1..{N_TRAJECTORIES}, got {k}")
        bad = [m for m in self.methods if m not in ALL_METHODS]
        if bad or not self.methods:
            raise ValueError(f"methods must be a non-empty subset of {ALL_METHODS}, got {list(self.methods)}")
        if self.solver not in M.SOLVERS:
            raise ValueError(f"solver must be one of {M.SOLVERS}, got {self.solver!r}")


def parse_methods(text: str) -> tuple[str, ...]:
    """``"CAD,ULS"`` / ``"ALL"`` -> a tuple of method names (case-insensitive)."""
    names = [s.strip().upper() for s in text.split(",") if s.strip()]
    if "ALL" in names:
        return ALL_METHODS
    lookup = {m.upper(): m for m in ALL_METHODS}
    bad = [s for s in names if s not in lookup]
    if bad or not names:
        raise ValueError(f"--method: unknown method(s) {bad or text!r}; choose from {', '.join(ALL_METHODS)} or ALL")
    return tuple(dict.fromkeys(lookup[s] for s in names))


@dataclasses.dataclass(frozen=True)
class Setup:
    """Robot, base parameters and prior shared by every run (:func:`jaco2_setup`)."""

    robot: object
    bp: object
    prior: M.Prior


def jaco2_setup() -> Setup:
    """The float64 Jaco2 model, its 43 base parameters and the CAD prior with the CLS regions."""
    import jax
    import jax.numpy as jnp

    from jaxclutter import robots
    from jaxclutter.dynamics import base_parameters
    from jaxclutter.identification.geometry import jaco2_com_ellipsoids_dh, jaco2_link_ellipsoids_dh

    with jax.enable_x64(True):
        robot = robots.jaco2(jnp.float64)
        bp = base_parameters(robot, jax.random.PRNGKey(0))
    prior = M.make_prior(np.asarray(robot.inertial, float), jaco2_com_ellipsoids_dh(), jaco2_link_ellipsoids_dh())
    return Setup(robot, bp, prior)


def simulated_samples(setup: Setup, cfg: Config, progress: Progress | None = None) -> tuple[list, list[Samples]]:
    """The five simulated recordings (raw) and their filtered samples, trajectories of the data folder."""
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
        if progress:
            progress("simulate", k + 1, len(trajs))
    return raws, samples


def _estimate(method: str, ls: LSData, setup: Setup, cfg: Config, uls_b: np.ndarray | None) -> M.Estimate:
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
    from jaxclutter.identification.logchol import fit_logchol

    P, info = fit_logchol(ls, prior.pi_cad, prior.com_regions, prior.link_regions, cfg.reg.gamma_r, cfg.lc_steps)
    return M.Estimate(LOGCHOL, P, K @ P.reshape(-1), info["solve_s"], "fixed steps", "optax.lbfgs")


def estimate_all(ls: LSData, setup: Setup, cfg: Config, methods, progress: Progress | None = None,
                 tag: str = "solve") -> dict[str, M.Estimate | M.SolveError]:
    """Every method on one identification set; a failed solve is kept as its :class:`SolveError`."""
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
        if progress:
            progress(tag, k + 1, len(methods))
    return out


def _param_json(e: M.Estimate, setup: Setup, std: np.ndarray) -> dict:
    from jaxclutter.dynamics import PARAM_NAMES

    d = {"method": e.method, "frame": "DH", "order": list(PARAM_NAMES),
         "base": {"names": list(setup.bp.labels), "expressions": list(setup.bp.numeric),
                  "values": e.pi_b.tolist(), "std": std.tolist()},
         "solver": e.solver, "status": e.status, "solve_s": e.solve_s}
    if e.pi_full is not None:
        d["inertial"] = np.asarray(e.pi_full).tolist()
    return d


def run_identification(out: str | Path, cfg: Config = Config(), data: str | Path | None = None,
                       val_data: str | Path | None = None, progress: Progress | None = None,
                       setup: Setup | None = None) -> dict:
    """Runs the workflow (module docstring) and writes its outputs into ``out``.

    Args:
      out: output folder. cfg: settings. data: a user recording (CSV/NPZ) to identify on (None:
        simulated data). val_data: a user recording to validate on (default: ``data`` itself).
      progress: ``progress(stage, done, total)``. setup: reuse a :func:`jaco2_setup`.

    Returns:
      the metrics (as written to ``out/metrics.json``).

    Raises:
      ValueError / FileNotFoundError: bad settings or files (naming them).
    """
    cfg.check()
    out = Path(out)
    setup = setup or jaco2_setup()
    robot, bp, prior = setup.robot, setup.bp, setup.prior
    cache = Path(cfg.cache_dir) if cfg.cache_dir else out / "cache"
    say = progress or (lambda *a: None)
    truth = None
    raws = None
    if data is None:
        from jaxclutter.identification.simulate import jaco2_truth

        truth = jaco2_truth()
        raws, sets = simulated_samples(setup, cfg, progress)
        names = [f"trajectory {k + 1}" for k in range(len(sets))]
        i_id, i_val = cfg.id_traj - 1, cfg.val_traj - 1
    else:
        recs = [load_recording(data, robot.n, bp.n_b, cfg.convention, cfg.robot)]
        if val_data is not None:
            recs.append(load_recording(val_data, robot.n, bp.n_b, cfg.convention, cfg.robot))
        raws = recs
        sets = [preprocess(r, cfg.cutoff_hz) for r in recs]
        names = [Path(data).name] + ([Path(val_data).name] if val_data is not None else [])
        i_id, i_val = 0, len(sets) - 1
    lss = []
    built = []
    for k, s in enumerate(sets):
        ls, b = build_ls_data(robot, s, cache, progress=lambda d, t, k=k: say(f"regressor {names[k]}", d, t))
        lss.append(ls)
        built.append(b)

    cross_ids = list(range(len(sets))) if (data is None and cfg.cross) else [i_id]
    results: dict[int, dict] = {}
    for k in cross_ids:
        results[k] = estimate_all(lss[k], setup, cfg, cfg.methods, progress, tag=f"solve on {names[k]}")
    main = results[i_id]

    q_pd = sample_configurations(robot, cfg.n_pd, cfg.seed)
    pib_true = None if truth is None else bp.K @ truth.inertial.reshape(-1)
    metrics: dict = {"data": "simulated" if data is None else str(data),
                     "validation_data": "simulated" if data is None else str(val_data or data),
                     "id_set": names[i_id], "val_set": names[i_val], "solver": cfg.solver,
                     "n_b": int(bp.n_b), "n_combinations": int(bp.n_combinations), "methods": {}, "cross": {},
                     "trajectories": [], "config": {k: v for k, v in dataclasses.asdict(cfg).items() if k != "reg"},
                     "regularisation": dataclasses.asdict(cfg.reg), "cache_built": built}
    for k, (s, ls) in enumerate(zip(sets, lss)):
        sv = ls.base_singular_values(bp.base_idx)
        metrics["trajectories"].append({"name": names[k], "samples": int(ls.n_samples), "rows": int(ls.n_rows),
                                        "cond": float(sv[0] / sv[-1]), "sigma_min": float(sv[-1]),
                                        "sigma_max": float(sv[0])})
    params_dir = out / "params"
    estimates: dict[str, M.Estimate] = {}
    stds: dict[str, np.ndarray] = {}
    checks: dict[str, dict] = {}
    for n_done, (m, e) in enumerate(main.items()):
        if isinstance(e, M.SolveError):
            metrics["methods"][m] = {"status": f"failed: {e}", "id_error_rel": None, "val_error_rel": None,
                                     "pd_fraction": None, "constraints_ok": None, "solve_s": None}
            continue
        estimates[m] = e
        e_id = errors(lss[i_id], e.pi_b, bp.base_idx)
        e_val = errors(lss[i_val], e.pi_b, bp.base_idx)
        stds[m] = base_std(lss[i_id], e.pi_b, bp.base_idx)
        full = e.pi_full if e.pi_full is not None else full_from_base(e.pi_b, bp.base_idx, robot.n)
        frac, lam_min = pd_fraction(robot, full, q_pd)
        say("M(q) > 0 test", n_done + 1, len(main))
        row = {"status": e.status, "solver": e.solver, "solve_s": e.solve_s,
               "id_error": e_id["error"], "id_error_rel": e_id["error_rel"],
               "val_error": e_val["error"], "val_error_rel": e_val["error_rel"],
               "pd_fraction": frac, "min_eig_M": lam_min}
        if e.pi_full is not None:
            c = check_constraints(e.pi_full, prior.com_regions, prior.link_regions, prior.mc_lower, prior.mc_upper)
            checks[m] = c
            row["constraints"] = {k: {"ok": v["ok"], "worst": v["worst"]} for k, v in c.items()}
            row["constraints_ok"] = bool(all(v["ok"] for v in c.values()))
            row["masses"] = np.asarray(e.pi_full)[:, 0].tolist()
        else:
            row["constraints"] = None
            row["constraints_ok"] = None  # no full parameters to check (ULS)
        if pib_true is not None:
            row["param_error_to_truth"] = float(np.linalg.norm(e.pi_b - pib_true) / np.linalg.norm(pib_true))
            if e.pi_full is not None:
                row["param_error_full"] = float(np.linalg.norm(np.asarray(e.pi_full) - truth.inertial)
                                                / np.linalg.norm(truth.inertial))
        metrics["methods"][m] = row
        atomic_write_json(params_dir / f"{m}.json", _param_json(e, setup, stds[m]))
    if truth is not None:
        metrics["truth"] = {"total_mass": float(truth.inertial[:, 0].sum()), "masses": truth.inertial[:, 0].tolist(),
                            "cad_total_mass": float(prior.pi_cad[:, 0].sum())}
    if len(cross_ids) > 1:
        for m in cfg.methods:
            table = []
            for k in cross_ids:
                e = results[k][m]
                table.append([None if isinstance(e, M.SolveError) else errors(lss[j], e.pi_b, bp.base_idx)["error_rel"]
                              for j in range(len(sets))])
            metrics["cross"][m] = table
        metrics["cross_solve_s"] = {m: [None if isinstance(results[k][m], M.SolveError) else results[k][m].solve_s
                                        for k in cross_ids] for m in cfg.methods}
    metrics["failed"] = [m for m, e in main.items() if isinstance(e, M.SolveError)]

    from jaxclutter.identification import report

    t0 = time.perf_counter()
    atomic_write_text(out / "tables.md", report.tables_markdown(metrics, setup, estimates, stds, pib_true))
    if cfg.figures:
        metrics["figures"] = report.figures(out / "figures", setup, raws, sets, i_id, i_val, names, estimates, cfg)
    metrics["report_s"] = time.perf_counter() - t0
    atomic_write_json(out / "metrics.json", metrics)
    return metrics
