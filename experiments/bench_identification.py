"""Benchmark of the identification methods on the simulated Jaco2 against its speed targets.

* each CLS-3 solve (70 unknowns, 30,000 samples = 210,000 rows, through the 70 x 70 QR factor) with
  Clarabel: target < 1 s on the 2-core CPU;
* the whole 25-run comparison (ULS, CLS-1, CLS-2, CLS-3 identified on each of the 5 trajectories and
  validated on all 5): target < 2 minutes;
* the log-Cholesky CLS-3 (optax L-BFGS under jit) beside the SDP: time, torque error, error to truth;
* SCS on the same CLS-3 problems (time and constraint slack), for the record.

    python experiments/bench_identification.py --out results/identification/solver_speed_cpu.json
    python experiments/bench_identification.py --smoke --out /tmp/bench_id.json   # seconds
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from jaxclutter.identification import methods as M
from jaxclutter.identification.config import IdentificationConfig
from jaxclutter.identification.constraints import check_constraints
from jaxclutter.identification.logchol import fit_logchol
from jaxclutter.identification.regressors import build_ls_data
from jaxclutter.identification.simulate import jaco2_truth
from jaxclutter.identification.toolbox import estimate_all, jaco2_setup, simulated_samples
from jaxclutter.identification.validation import errors
from jaxclutter.utils.bench import median_time
from jaxclutter.utils.report import write_metrics


@dataclasses.dataclass(frozen=True)
class BenchConfig:
    duration_s: float = 300.0
    repeats: int = 3
    lc_steps: int = 300
    scs: bool = True
    cache: str = "runs/identification_cache"


def _cls3_objective(ls, P, pi_cad, gamma):
    r = ls.R @ P.reshape(-1) - ls.z
    return float(r @ r / ls.n_rows + gamma * np.sum((P - pi_cad) ** 2))


def run(cfg: BenchConfig) -> dict:
    setup = jaco2_setup()
    bp, prior = setup.bp, setup.prior
    icfg = IdentificationConfig(duration_s=cfg.duration_s, figures=False)
    _, sets = simulated_samples(setup, icfg)
    t0 = time.perf_counter()
    lss = [build_ls_data(setup.robot, s, cfg.cache)[0] for s in sets]
    factor_s = time.perf_counter() - t0
    truth = jaco2_truth()
    pib_true = bp.K @ truth.inertial.reshape(-1)
    rel_truth = lambda pb: float(np.linalg.norm(pb - pib_true) / np.linalg.norm(pib_true))  # noqa: E731

    cls3 = []
    for k, ls in enumerate(lss):
        e = M.cls3(ls, bp.K, prior)
        t = median_time(lambda ls=ls: M.cls3(ls, bp.K, prior), repeats=cfg.repeats, min_sample_s=0.0)
        cls3.append({"trajectory": k + 1, "wall_s": t, "solver_s": e.solve_s, "rows": ls.n_rows,
                     "val_error_rel_mean": float(np.mean([errors(lss[j], e.pi_b, bp.base_idx)["error_rel"]
                                                          for j in range(5) if j != k])),
                     "base_error_to_truth": rel_truth(e.pi_b),
                     "objective": _cls3_objective(ls, e.pi_full, prior.pi_cad, M.Regularisation().gamma_r)})

    methods = ("ULS", "CLS-1", "CLS-2", "CLS-3")

    def comparison():
        table = {}
        for k in range(5):
            res = estimate_all(lss[k], setup, icfg, methods)
            for m, e in res.items():
                table.setdefault(m, []).append([errors(lss[j], e.pi_b, bp.base_idx)["error_rel"] for j in range(5)])
        return table

    t0 = time.perf_counter()
    cross = comparison()
    comparison_s = time.perf_counter() - t0

    lc = []
    for k, ls in enumerate(lss):
        P, info = fit_logchol(ls, prior.pi_cad, prior.com_regions, prior.link_regions, steps=cfg.lc_steps)
        t = median_time(lambda ls=ls: fit_logchol(ls, prior.pi_cad, prior.com_regions, prior.link_regions,
                                                  steps=cfg.lc_steps)[1]["solve_s"], repeats=1, min_sample_s=0.0,
                        warmup=0)
        c = check_constraints(P, prior.com_regions, prior.link_regions)
        pb = bp.K @ P.reshape(-1)
        lc.append({"trajectory": k + 1, "solve_s": info["solve_s"], "first_call_s": info["first_call_s"],
                   "call_with_compiled_s": t,
                   "val_error_rel_mean": float(np.mean([errors(lss[j], pb, bp.base_idx)["error_rel"]
                                                        for j in range(5) if j != k])),
                   "base_error_to_truth": rel_truth(pb),
                   "objective": _cls3_objective(ls, P, prior.pi_cad, M.Regularisation().gamma_r),
                   "constraints": {key: v["ok"] for key, v in c.items()},
                   "worst_slack": {key: v["worst"] for key, v in c.items()}})

    scs = []
    if cfg.scs:
        for k, ls in enumerate(lss):
            row = {"trajectory": k + 1}
            try:
                e = M.cls3(ls, bp.K, prior, solver="scs")
                c = check_constraints(e.pi_full, prior.com_regions, prior.link_regions)
                row.update(solve_s=e.solve_s, status=e.status, base_error_to_truth=rel_truth(e.pi_b),
                           worst_slack={key: v["worst"] for key, v in c.items()})
            except M.SolveError as err:
                row.update(status=str(err))
            scs.append(row)

    # The same CLS-3 on the raw stacked rows of the first 1,000 samples (7,000 rows) against its factor:
    # what the triangular form saves the solver (LSData's data term only needs a matrix and a vector).
    from jaxclutter.identification.regressors import LSData, factor, stacked_regressor

    s0 = dataclasses.replace(sets[0], **{k: getattr(sets[0], k)[:1000] for k in ("t", "q", "qd", "qdd", "tau")})
    Y = stacked_regressor(setup.robot, s0.q, s0.qd, s0.qdd)
    tau = s0.tau.reshape(-1)
    raw = LSData(Y, tau, float(tau @ tau), Y.shape[0], 1000, "raw rows")
    fac = factor(setup.robot, s0)
    direct = {"rows": int(Y.shape[0]),
              "raw_rows_s": median_time(lambda: M.cls3(raw, bp.K, prior), repeats=1, min_sample_s=0.0),
              "factor_s": median_time(lambda: M.cls3(fac, bp.K, prior), repeats=1, min_sample_s=0.0)}
    direct["max_param_difference"] = float(np.max(np.abs(M.cls3(raw, bp.K, prior).pi_full - M.cls3(fac, bp.K, prior).pi_full)))

    wall = [r["wall_s"] for r in cls3]
    return {
        "factor_s_all_5": factor_s,
        "cls3_clarabel": cls3,
        "cls3_clarabel_max_s": max(wall), "cls3_clarabel_median_s": float(np.median(wall)),
        "target_cls3_s": 1.0, "cls3_under_target": bool(max(wall) < 1.0),
        "comparison_25_runs_s": comparison_s, "target_comparison_s": 120.0,
        "comparison_under_target": bool(comparison_s < 120.0),
        "cross_val_error_rel": cross,
        "logchol": lc,
        "logchol_vs_sdp_time_ratio": float(np.median([r["solve_s"] for r in lc]) / np.median(wall)),
        "scs": scs,
        "raw_rows_vs_factor": direct,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="results/identification/solver_speed_cpu.json")
    p.add_argument("--smoke", action="store_true", help="20 s trajectories, 1 repeat, no SCS")
    p.add_argument("--cache", default="runs/identification_cache")
    args = p.parse_args()
    cfg = BenchConfig(cache=args.cache)
    if args.smoke:
        cfg = dataclasses.replace(cfg, duration_s=20.0, repeats=1, scs=False, lc_steps=50)
    res = run(cfg)
    write_metrics(args.out, res, config=cfg)
    print(f"CLS-3 Clarabel: max {res['cls3_clarabel_max_s']:.3f} s per solve; 25-run comparison "
          f"{res['comparison_25_runs_s']:.1f} s; log-Cholesky {np.median([r['solve_s'] for r in res['logchol']]):.3f} s "
          f"per fit -> {args.out}")


if __name__ == "__main__":
    main()
