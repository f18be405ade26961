"""How closely jaxclutter's FK and Jacobian agree with Pinocchio and pytorch-kinematics, and the
thesis DH model of the Jaco2 with the manufacturer's URDF (the numbers behind the test tolerances
in tests/test_kinematics.py and tests/test_robots.py).

Needs the test extras (Pinocchio, pytorch-kinematics); the references are those of the test suite
(``jaxclutter.testing.kinematics_refs``). The manufacturer's URDF is the test fixture
``tests/fixtures/j2s7s300.urdf`` of a source checkout (run from its root, or pass ``--urdf``).

  .venv/bin/python experiments/kinematics_agreement.py --out results/kinematics/agreement_pinocchio_pk_26robots.json
  .venv/bin/python experiments/kinematics_agreement.py --quick --out runs/kinematics_agreement
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxclutter import robots, to_urdf  # noqa: E402
from jaxclutter.kinematics import fk, fk_and_jacobian  # noqa: E402
from jaxclutter.testing import kinematics_refs as R  # noqa: E402
from jaxclutter.utils.bench import result_path  # noqa: E402
from jaxclutter.utils.report import write_metrics  # noqa: E402


@dataclasses.dataclass(frozen=True)
class Config:
    """Sizes. n_random: seeded random DH robots (seeds 0..7 give n = 1..8). n_q: configurations
    per robot. n_q_jaco_urdf: random q for the DH-vs-URDF comparison. seed: NumPy seed."""

    n_random: int = R.N_RANDOM_ROBOTS
    n_q: int = 200
    n_q_jaco_urdf: int = 10_000
    seed: int = 0

    @staticmethod
    def quick() -> "Config":
        return Config(n_q=20, n_q_jaco_urdf=500)


def run(config: Config, out: Path, urdf_path: Path = Path("tests/fixtures/j2s7s300.urdf")) -> dict:
    """Measures the agreement; writes the JSON to ``result_path(out, "kinematics_agreement")``."""
    if not Path(urdf_path).is_file():
        raise FileNotFoundError(f"Jaco2 URDF {urdf_path} not found: run from the checkout root or pass --urdf")
    rng = np.random.default_rng(config.seed)
    named = [("jaco2", robots.jaco2(jnp.float64)), ("planar3", robots.planar3(jnp.float64))]
    named += [(f"random{s}", R.random_dh_robot(s)) for s in range(config.n_random)]
    batch = jax.jit(jax.vmap(fk_and_jacobian, in_axes=(None, 0)))
    worst = {"pinocchio_T": 0.0, "pinocchio_J": 0.0, "pytorch_kinematics_T": 0.0, "pytorch_kinematics_J": 0.0}
    for _, robot in named:
        urdf = to_urdf(robot)
        pin_ref, pk_ref = R.PinocchioRef(urdf), R.PytorchKinematicsRef(urdf)
        qs = R.random_q(robot, rng, config.n_q)
        T, J = (np.asarray(x) for x in batch(robot, jnp.asarray(qs)))
        T_pk, J_pk = pk_ref.fk_jac(qs)
        worst["pytorch_kinematics_T"] = max(worst["pytorch_kinematics_T"], float(np.abs(T - T_pk).max()))
        worst["pytorch_kinematics_J"] = max(worst["pytorch_kinematics_J"], float(np.abs(J - J_pk).max()))
        for k, q in enumerate(qs):
            T_pin, J_pin = pin_ref.fk_jac(q)
            worst["pinocchio_T"] = max(worst["pinocchio_T"], float(np.abs(T[k] - T_pin).max()))
            worst["pinocchio_J"] = max(worst["pinocchio_J"], float(np.abs(J[k] - J_pin).max()))

    # Jaco2: thesis DH (Table 2.1) vs the manufacturer's URDF, q uniform in the URDF limits.
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(urdf_path))
    data = model.createData()
    fid = model.getFrameId("j2s7s300_end_effector")
    s, o = robots.jaco2_urdf_to_dh()
    ids = [model.getJointId(f"j2s7s300_joint_{j + 1}") for j in range(7)]
    lo = np.array([model.lowerPositionLimit[model.idx_qs[i]] if model.nqs[i] == 1 else -np.pi for i in ids])
    hi = np.array([model.upperPositionLimit[model.idx_qs[i]] if model.nqs[i] == 1 else np.pi for i in ids])
    q_u = rng.uniform(lo, hi, (config.n_q_jaco_urdf, 7))
    jaco = robots.jaco2(jnp.float64)
    T_dh = np.asarray(jax.jit(jax.vmap(fk, in_axes=(None, 0)))(jaco, jnp.asarray(s * q_u + o)))
    dist, rel = [], []
    for k, q in enumerate(q_u):
        qp = pin.neutral(model)
        for j, jid in enumerate(ids):
            iq = model.idx_qs[jid]
            qp[iq:iq + model.nqs[jid]] = [np.cos(q[j]), np.sin(q[j])] if model.nqs[jid] == 2 else [q[j]]
        pin.framesForwardKinematics(model, data, qp)
        Tu = data.oMf[fid].homogeneous
        dist.append(np.linalg.norm(Tu[:3, 3] - T_dh[k, :3, 3]))
        rel.append(Tu[:3, :3].T @ T_dh[k, :3, :3])
    rel = np.stack(rel)
    metrics = {
        "config": dataclasses.asdict(config),
        "robots": len(named),
        "max_abs_diff": worst,
        "jaco2_dh_vs_urdf_ee_distance_m": {"min": float(np.min(dist)), "median": float(np.median(dist)),
                                           "max": float(np.max(dist))},
        "jaco2_dh_vs_urdf_relative_rotation_spread": float(np.abs(rel - rel[0]).max()),
    }
    config_d = metrics.pop("config")
    write_metrics(result_path(out, "kinematics_agreement"), metrics, config=config_d)
    return metrics


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/kinematics_agreement"),
                    help="results JSON (a folder: <folder>/kinematics_agreement.json)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--urdf", type=Path, default=Path("tests/fixtures/j2s7s300.urdf"),
                    help="the manufacturer's Jaco2 URDF (default: the test fixture of the checkout)")
    args = ap.parse_args()
    m = run(Config.quick() if args.quick else Config(), args.out, args.urdf)
    print(f"{m['robots']} robots; max |diff|: {m['max_abs_diff']}")
    print(f"Jaco2 DH vs URDF ee distance [m]: {m['jaco2_dh_vs_urdf_ee_distance_m']}; "
          f"relative rotation spread {m['jaco2_dh_vs_urdf_relative_rotation_spread']:.2e}")


if __name__ == "__main__":
    main()
