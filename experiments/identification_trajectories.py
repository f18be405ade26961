"""Optimises the five exciting Jaco2 trajectories of the identification chapter (thesis 2.1.9).

Writes ``data/identification/jaco2_trajectories.json`` (the stored inputs the toolbox uses), with the
seed, search settings and the grid condition number of each. ``--smoke`` runs a tiny search into --out.

    python experiments/identification_trajectories.py --out data/identification/jaco2_trajectories.json
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp

from jaxclutter import robots
from jaxclutter.dynamics import base_parameters
from jaxclutter.identification.trajectories import optimise_trajectory
from jaxclutter.utils.report import write_metrics


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="data/identification/jaco2_trajectories.json")
    p.add_argument("--candidates", type=int, default=128)
    p.add_argument("--rounds", type=int, default=12)
    p.add_argument("--smoke", action="store_true", help="2 rounds of 8 candidates")
    args = p.parse_args()
    if args.smoke:
        args.candidates, args.rounds = 8, 2
    with jax.enable_x64(True):
        robot = robots.jaco2(jnp.float64)
        bp = base_parameters(robot, jax.random.PRNGKey(0))
    out = []
    for k in range(5):
        t0 = time.perf_counter()
        traj, cond = optimise_trajectory(robot, bp.base_idx, seed=100 + k, candidates=args.candidates,
                                         rounds=args.rounds)
        print(f"trajectory {k + 1}: grid condition number {cond:.1f} ({time.perf_counter() - t0:.1f} s)", flush=True)
        out.append({**traj.to_json(), "seed": 100 + k, "grid_cond": cond})
    write_metrics(args.out, {
        "comment": "Five Fourier exciting trajectories for the Jaco2 (DH joint angles), optimised by "
                   "experiments/identification_trajectories.py (random search + perturbation for the "
                   "condition number of the stacked base regressor on 100 samples per period, inside "
                   "0.9 x the position limits and velocity ratings).",
        "candidates": args.candidates, "rounds": args.rounds, "trajectories": out}, config=vars(args))


if __name__ == "__main__":
    main()
