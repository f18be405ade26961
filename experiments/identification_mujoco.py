"""Identification on recordings MuJoCo made of a perturbed arm (the check that our regressor did not make the data).

    python experiments/identification_mujoco.py [--urdf tests/fixtures/panda/panda.urdf --tip-link panda_link7]
        [--quick] --out results/identification

The arm's file is read twice: by our importer (the model we identify, its inertials the prior) and by
MuJoCo's compiler (the simulated arm, its inertials changed by the stated perturbation, with joint
armature, damping and dry friction). Without ``--urdf`` (a build without the URDF importer) the
arm is the built-in Jaco2 exported to URDF. Writes ``mujoco_<robot>.json``: the perturbation, MuJoCo's
joint dynamics, every method's errors on the held-out recording and to the truth, the joint terms
identified against MuJoCo's values, and which terms each recording identifies.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np


@dataclasses.dataclass(frozen=True)
class MujocoConfig:
    """Lengths of the identification and validation recordings [s] and the run's knobs."""

    durations_s: tuple[float, float] = (120.0, 60.0)
    log_every: int = 1
    cutoff_hz: float = 10.0
    coulomb_width: float = 0.05
    methods: tuple[str, ...] = ("CAD", "ULS", "CLS-1", "CLS-2", "CLS-3", "CLS-3-LC")

    @classmethod
    def quick(cls) -> "MujocoConfig":
        return cls(durations_s=(30.0, 15.0), log_every=5)


def run(urdf: str | None, tip_link: str | None, out: Path, cfg: MujocoConfig) -> dict:
    import jax
    import jax.numpy as jnp

    from jaxclutter import robots
    from jaxclutter.dynamics.friction import JOINT_TERMS
    from jaxclutter.identification import arm, experiment, mujoco_sim as ms
    from jaxclutter.identification.config import IdentificationConfig
    from jaxclutter.identification.model import JointModel
    from jaxclutter.utils.report import write_metrics

    joint = JointModel(JOINT_TERMS, cfg.coulomb_width)
    if urdf is not None:
        with jax.enable_x64(True):
            robot = robots.from_urdf(urdf, tip_link=tip_link, dtype=jnp.float64)
        text = Path(urdf).read_text()
        setup = arm.urdf_setup(urdf, None, tip_link, joint)
    else:
        from jaxclutter.urdf import to_urdf

        with jax.enable_x64(True):
            robot = robots.jaco2(jnp.float64)
        text = to_urdf(robot)
        setup = arm.arm_setup(robot, joint)
    scratch = Path(tempfile.mkdtemp(prefix="mujoco_ident_"))
    sim = ms.write_simulated_recordings(robot, text, scratch, cfg.durations_s, cfg=ms.SimConfig(log_every=cfg.log_every))
    c = IdentificationConfig(data=str(sim["recordings"][0]), val_data=str(sim["recordings"][1]), truth=str(sim["truth"]),
                             methods=cfg.methods, cutoff_hz=cfg.cutoff_hz, coulomb_width=cfg.coulomb_width,
                             joint_terms=JOINT_TERMS, figures=False, cross=False)
    m = experiment.run(c, scratch / "run", setup=setup)
    import json

    truth_doc = json.loads(Path(sim["truth"]).read_text())
    keys = ("val_error_rel", "id_error_rel", "val_joint_error_rel", "param_error_to_truth", "link_base_error_to_truth",
            "param_error_full", "joint_terms", "joint_term_error", "constraints_ok", "pd_fraction", "solve_s", "status")
    metrics = {"robot": robot.name, "source": urdf or "built-in Jaco2 exported by jaxclutter.urdf.to_urdf",
               "perturbation": truth_doc["perturbation"], "joint_dynamics": truth_doc["joint_dynamics"],
               "sim": truth_doc["sim"], "true_total_mass": m["truth"]["total_mass"],
               "prior_total_mass": m["truth"]["cad_total_mass"], "trajectories": m["trajectories"], "model": m["model"],
               "methods": {k: {f: r.get(f) for f in keys} for k, r in m["methods"].items()},
               "friction_model": "MuJoCo frictionloss (constraint-solver dry friction) against fc tanh(qd / width)"}
    write_metrics(out / f"mujoco_{robot.name}.json", metrics, config=dataclasses.asdict(cfg))
    return metrics


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--urdf")
    ap.add_argument("--tip-link")
    ap.add_argument("--out", default="results/identification")
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    m = run(a.urdf, a.tip_link, Path(a.out), MujocoConfig.quick() if a.quick else MujocoConfig())
    for k, r in m["methods"].items():
        if r.get("val_error_rel") is not None:
            print(f"{k:9s} val {100 * r['val_error_rel']:6.2f} %  base error to truth {100 * r['param_error_to_truth']:6.1f} %"
                  f"  links {100 * (r.get('link_base_error_to_truth') or 0):6.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
