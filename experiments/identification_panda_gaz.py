"""Identification of a real Franka Emika Panda from the public recording of Gaz et al. (RA-L 2019).

The data and the authors' model are not in this repository: their repository
(``marcocognetti/FrankaEmikaPandaDynModel`` on GitHub, GPL-3.0) cannot be redistributed in this MIT
project. Clone it yourself and pass its folder:

    python experiments/identification_panda_gaz.py --gaz PATH/FrankaEmikaPandaDynModel \\
        --urdf tests/fixtures/panda/panda.urdf --out results/identification

What it does:

1. reads the robot log of their exciting trajectory (``matlab/data/Exciting_Traj/Trajectory_1/rbt_log``:
   about 21 s at a nominal 1 kHz with jittered stamps and repeated rows; link-side joint torques of
   the Panda's torque sensors) and writes it as two CSV recordings in a scratch folder (never
   committed): the first ``--id-fraction`` of the time identifies, the rest validates;
2. picks the Butterworth cut-off and the Coulomb smooth-sign width on the identification part only
   (its first 75 % identifies with CLS-3, its last 25 % scores);
3. runs ``jaxclutter identify --urdf`` (the Python API, same config) on the two files: the URDF's
   inertials (example-robot-data's Panda: the identified values of Gaz et al.) are the CAD prior;
4. evaluates the authors' own published model on the same validation samples: their Matlab
   functions ``get_MassMatrix``, ``get_CoriolisVector``, ``get_GravityVector`` and
   ``get_FrictionTorque`` (``matlab/dyn_model_panda``), read from the copy and evaluated by
   translating their element-wise Matlab expressions to NumPy (:func:`matlab_function`);
5. writes ``panda_gaz2019.json`` (per method and for their model: overall and per-joint relative
   torque error ||tau - tau_hat|| / ||tau|| on the validation samples, constraint checks) and the
   validation torque figure.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

N = 7
JOINTS = [f"panda_joint{j}" for j in range(1, N + 1)]


def read_gaz(repo: Path):
    """The robot log as a :class:`~jaxclutter.identification.recordings.Recording` (t, q, tau)."""
    from jaxclutter.identification.recordings import Recording

    d = repo / "matlab" / "data" / "Exciting_Traj" / "Trajectory_1" / "rbt_log"
    if not d.is_dir():
        raise ValueError(f"--gaz {repo}: no folder {d} (expected a copy of FrankaEmikaPandaDynModel)")
    t = np.loadtxt(d / "exciting_traj_time.txt")
    q = np.loadtxt(d / "exciting_traj_positions.txt").reshape(-1, N)
    tau = np.loadtxt(d / "exciting_traj_torques.txt").reshape(-1, N)
    if not (t.shape[0] == q.shape[0] == tau.shape[0]):
        raise ValueError(f"{d}: {t.shape[0]} stamps, {q.shape[0]} positions, {tau.shape[0]} torques")
    return Recording(t, q, tau, source="Gaz et al. 2019, Trajectory_1")


def _split_top(text: str, sep: str) -> list[str]:
    """Splits at ``sep`` outside parentheses and brackets."""
    out, depth, cur = [], 0, []
    for ch in text:
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        if ch == sep and depth == 0:
            out.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    out.append("".join(cur))
    return [s for s in out if s.strip()]


def matlab_function(path: Path):
    """A NumPy function of the generated element-wise Matlab function in ``path`` (statements
    ``name = expr;``, ``.*``/``./``/``.^``, 1-based ``x(k)`` indexing, a final matrix literal).

    Returns:
      ``f(**inputs)``: the final value, a flat list for a vector literal, a list of rows for a matrix.
    """
    text = path.read_text()
    lines = [ln.split("%")[0] for ln in text.splitlines()]
    body = "\n".join(lines).replace("...\n", " ")
    stmts = [s.strip() for s in body.split("\n") if "=" in s and not s.strip().startswith("function")]
    code = []
    for s in stmts:
        s = s.rstrip(";").strip()
        name, expr = s.split("=", 1)
        expr = expr.strip().replace(".*", "*").replace("./", "/").replace(".^", "**").replace("^", "**")
        expr = re.sub(r"\b([A-Za-z_]\w*)\((\d+)\)", lambda m: f"{m.group(1)}[{int(m.group(2)) - 1}]", expr)
        if expr.startswith("["):
            rows = [_split_top(r, ",") for r in _split_top(expr.strip()[1:-1], ";")]
            if len(rows) == 1 or all(len(r) == 1 for r in rows):  # a vector: one flat list
                expr = "[" + ", ".join(c.strip() for r in rows for c in r) + "]"
            else:
                expr = "[" + ", ".join("[" + ", ".join(c.strip() for c in r) + "]" for r in rows) + "]"
        code.append(f"{name.strip()} = {expr}")
    compiled = compile("\n".join(code), str(path), "exec")

    def f(**inputs):
        ns = {"cos": np.cos, "sin": np.sin, "exp": np.exp, "sqrt": np.sqrt, **inputs}
        exec(compiled, ns)  # noqa: S102 - the authors' generated arithmetic, translated above
        return ns[code[-1].split("=", 1)[0].strip()]

    return f


def gaz_friction(path: Path):
    """Their friction model, parameters read from ``get_FrictionTorque.m`` (its ``fp`` table: rows A, k,
    qdotsign, alpha) and its formula ``tau_f = -A / (1 + exp(-alpha s)) + A / (1 + exp(-alpha (qd + s)))``."""
    text = path.read_text()
    m = re.search(r"fp\s*=\s*\[(.*?)\];", text, re.S)
    if m is None:
        raise ValueError(f"{path}: no friction table fp = [...]")
    rows = [[float(x) for x in r.replace("...", " ").split(",") if x.strip()] for r in m.group(1).split(";") if r.strip()]
    A, _, sgn, alpha = (np.asarray(r) for r in rows)
    return lambda qd: -A / (1 + np.exp(-alpha * sgn)) + A / (1 + np.exp(-alpha * (qd + sgn)))


def gaz_model(repo: Path):
    """Their published model ``tau(q, qd, qdd) = M qdd + c + g (+ tau_f)`` on samples (T, 7) each."""
    d = repo / "matlab" / "dyn_model_panda"
    Mf, cf, gf = (matlab_function(d / f"{n}.m") for n in ("get_MassMatrix", "get_CoriolisVector", "get_GravityVector"))
    ff = gaz_friction(d / "get_FrictionTorque.m")

    def tau(q, qd, qdd, friction: bool = True):
        T = q.shape[0]
        full = lambda x: np.broadcast_to(np.asarray(x, float), (T,))  # noqa: E731
        qa, qda = [q[:, j] for j in range(N)], [qd[:, j] for j in range(N)]
        M = np.stack([np.stack([full(x) for x in row], -1) for row in Mf(q=qa)], -2)  # (T, 7, 7)
        c = np.stack([full(x) for x in cf(q=qa, dq=qda)], -1)
        g = np.stack([full(x) for x in gf(q=qa)], -1)
        out = np.einsum("tij,tj->ti", M, qdd) + c + g
        return out + ff(qd) if friction else out

    return tau


# Standard DH of the Panda (its published modified-DH table moved to the standard convention):
# standard frame i = modified frame i followed by Tx(a_{i+1}) Rx(alpha_{i+1}) of the next modified row.
PANDA_DH = {"d": [0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0], "a": [0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088, 0.0],
            "alpha": [-np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2, 0.0]}


def panda_dh_robot(urdf: Path, with_hand: bool):
    """The Panda as a standard-DH :class:`~jaxclutter.robot.Robot` with the URDF's inertials moved into
    the DH frames (link 7 with the hand folded in when ``with_hand``): a stand-in for
    ``jaxclutter.robots.from_urdf`` in builds without it (the URDF's child-link frames are the
    modified-DH frames)."""
    import xml.etree.ElementTree as ET

    import jax
    import jax.numpy as jnp

    from jaxclutter.dynamics import inertial_from_com, transform_inertial
    from jaxclutter.robot import Robot
    from jaxclutter.utils.se3 import homogeneous, rpy_to_matrix, rot_x

    root = ET.parse(urdf).getroot()

    def link_pi(name, T=np.eye(4)):
        el = root.find(f"link[@name='{name}']/inertial")
        o = el.find("origin")
        c = np.asarray(o.get("xyz").split(), float)
        R = rpy_to_matrix(np.asarray(o.get("rpy").split(), float))
        I = el.find("inertia")
        g = lambda k: float(I.get(k))  # noqa: E731
        Ic = np.array([[g("ixx"), g("ixy"), g("ixz")], [g("ixy"), g("iyy"), g("iyz")], [g("ixz"), g("iyz"), g("izz")]])
        return transform_inertial(inertial_from_com(float(el.find("mass").get("value")), c, R @ Ic @ R.T), T)

    P = [link_pi(f"panda_link{i}") for i in range(1, N + 1)]
    if with_hand:
        T_7_hand = homogeneous(np.eye(3), [0, 0, 0.107]) @ homogeneous(rpy_to_matrix([0, 0, -np.pi / 4]), np.zeros(3))
        P[6] = P[6] + link_pi("panda_hand", T_7_hand)
    a, al = PANDA_DH["a"], PANDA_DH["alpha"]
    rows = []
    for i in range(N):
        F = homogeneous(np.eye(3), [a[i], 0, 0]) @ homogeneous(rot_x(al[i]), np.zeros(3))  # std_i in modified_i
        rows.append(transform_inertial(P[i], np.linalg.inv(F)))
    lim = {j.get("name"): j.find("limit") for j in root.findall("joint")}
    f = lambda k: [float(lim[n].get(k)) for n in JOINTS]  # noqa: E731
    with jax.enable_x64(True):
        return Robot.from_dh(a, al, PANDA_DH["d"], None, f("lower"), f("upper"), inertial=np.stack(rows), name="panda",
                             dtype=jnp.float64, qd_max=f("velocity"), tau_max=f("effort"))


@dataclasses.dataclass(frozen=True)
class GazConfig:
    """Settings of the experiment (defaults: the reported run; ``quick()``: one cut-off and one width).

    Attributes:
      id_fraction: leading share of the log's duration that identifies (the rest validates).
      cutoffs_hz, widths: candidate Butterworth cut-offs [Hz] and Coulomb widths [rad/s], chosen on the
        identification part (its first 75 % fits CLS-3, the last 25 % scores).
      methods: the methods of the final run. with_hand: fold the Franka hand into link 7 of the
        stand-in DH model (their published model has no hand).
    """

    id_fraction: float = 0.6
    cutoffs_hz: tuple[float, ...] = (5.0, 10.0, 20.0)
    widths: tuple[float, ...] = (0.02, 0.05, 0.1, 0.2)
    methods: tuple[str, ...] = ("CAD", "ULS", "CLS-1", "CLS-2", "CLS-3")
    with_hand: bool = False

    @classmethod
    def quick(cls) -> "GazConfig":
        return cls(cutoffs_hz=(10.0,), widths=(0.05,))


def _write(rec, path: Path) -> Path:
    from jaxclutter.identification.recordings import save_recording

    return save_recording(path, rec, joint_names=JOINTS)


def _part(rec, lo: float, hi: float):
    import dataclasses as dc

    m = (rec.t >= lo) & (rec.t < hi)
    return dc.replace(rec, t=rec.t[m], q=rec.q[m], tau=rec.tau[m])


def _setup(urdf: Path, joint, with_hand: bool):
    """The identification setup of the Panda: ``urdf_setup`` where the build reads URDFs, else the DH stand-in."""
    from jaxclutter import robots
    from jaxclutter.identification import arm

    if hasattr(robots, "from_urdf"):
        return arm.urdf_setup(urdf, None, "panda_hand" if with_hand else "panda_link7", joint), "from_urdf"
    import dataclasses as dc

    r = panda_dh_robot(urdf, with_hand)
    s = arm.arm_setup(r, joint)
    return dc.replace(s, joint_names=tuple(JOINTS)), "standard-DH stand-in (panda_dh_robot)"


def run(gaz: Path, urdf: Path, out: Path, cfg: GazConfig) -> dict:
    from jaxclutter.dynamics.friction import JOINT_TERMS
    from jaxclutter.identification import experiment
    from jaxclutter.identification.config import IdentificationConfig
    from jaxclutter.identification.model import JointModel
    from jaxclutter.identification.recordings import load_recording, preprocess
    from jaxclutter.identification.validation import joint_errors
    from jaxclutter.utils.report import figure, save_figure, write_metrics

    rec = read_gaz(gaz)
    t0, t1 = float(rec.t[0]), float(rec.t[-1])
    t_split = t0 + cfg.id_fraction * (t1 - t0)
    t_sel = t0 + 0.75 * (t_split - t0)
    scratch = Path(tempfile.mkdtemp(prefix="gaz_"))
    files = {k: _write(_part(rec, lo, hi), scratch / f"{k}.csv") for k, (lo, hi) in
             {"id": (t0, t_split), "val": (t_split, t1 + 1), "sel_fit": (t0, t_sel), "sel_score": (t_sel, t_split)}.items()}

    # 1. cut-off and Coulomb width on the identification part only.
    selection = []
    base_setup, model_source = _setup(urdf, JointModel(JOINT_TERMS, cfg.widths[0]), cfg.with_hand)
    # The base columns do not depend on the width (a tanh of any width is independent of the other columns).
    setups = {w: (dataclasses.replace(base_setup, joint=JointModel(JOINT_TERMS, w)), model_source) for w in cfg.widths}
    for width in cfg.widths:
        for fc in cfg.cutoffs_hz:
            c = IdentificationConfig(data=str(files["sel_fit"]), val_data=str(files["sel_score"]), methods=("CLS-3",),
                                     cutoff_hz=fc, coulomb_width=width, joint_terms=JOINT_TERMS, n_pd=100,
                                     figures=False, cross=False)
            m = experiment.run(c, scratch / f"sel_{fc}_{width}", setup=setups[width][0])
            r = m["methods"]["CLS-3"]
            selection.append({"cutoff_hz": fc, "coulomb_width": width, "score_error_rel": r["val_error_rel"],
                              "status": r["status"]})
    best = min((r for r in selection if r["score_error_rel"] is not None), key=lambda r: r["score_error_rel"])
    setup, model_source = setups[best["coulomb_width"]]

    # 2. the final run: identification part -> held-out part.
    c = IdentificationConfig(data=str(files["id"]), val_data=str(files["val"]), methods=cfg.methods,
                             cutoff_hz=best["cutoff_hz"], coulomb_width=best["coulomb_width"], joint_terms=JOINT_TERMS,
                             figures=False, cross=False)
    m = experiment.run(c, scratch / "final", setup=setup)

    # 3. their model on the same validation samples (same preprocessing).
    val = preprocess(load_recording(files["val"], N, 10, joint_names=JOINTS), best["cutoff_hz"])
    model = gaz_model(gaz)
    theirs = {}
    for name, fric in (("Gaz et al. 2019 (published model, with friction)", True),
                       ("Gaz et al. 2019 (rigid body only)", False)):
        tau_hat = model(val.q, val.qd, val.qdd, friction=fric)
        je = joint_errors(val.tau, tau_hat)
        theirs[name] = {"val_error_rel": float(np.linalg.norm(val.tau - tau_hat) / np.linalg.norm(val.tau)),
                        "val_joint_error_rel": je["error_rel"], "val_joint_rms": je["rms"]}
    ours = {k: {f: r.get(f) for f in ("val_error_rel", "id_error_rel", "val_joint_error_rel", "constraints_ok",
                                      "pd_fraction", "total_mass", "joint_terms", "status")}
            for k, r in m["methods"].items()}

    # 4. figure: measured vs CLS-3 vs theirs on the held-out part.
    pred = np.loadtxt(scratch / "final" / "predictions" / "CLS-3_val.csv", delimiter=",", skiprows=1)
    theirs_tau = model(val.q, val.qd, val.qdd, friction=True)
    fig, ax = figure(N, 1, figsize=(9, 11), sharex=True)
    for j in range(N):
        ax[j].plot(val.t, val.tau[:, j], lw=0.8, label="measured (filtered)")
        ax[j].plot(pred[:, 0], pred[:, 1 + j], lw=0.8, label="CLS-3 (ours)")
        ax[j].plot(val.t, theirs_tau[:, j], lw=0.8, ls="--", label="Gaz et al. model")
        ax[j].set_ylabel(f"tau_{j + 1} [N m]", fontsize=7)
    ax[0].legend(fontsize=7, ncol=3)
    ax[-1].set_xlabel("t [s]")
    fig.suptitle("Panda, held-out part of the Gaz et al. exciting trajectory", fontsize=9)
    fig.tight_layout()
    figpath = save_figure(fig, out / "panda_gaz2019_torques.png", dpi=90)

    metrics = {
        "data": "Gaz et al. RA-L 2019, FrankaEmikaPandaDynModel matlab/data/Exciting_Traj/Trajectory_1/rbt_log "
                "(GPL-3.0: not redistributed; this JSON holds results only)",
        "split": {"t_start": t0, "t_split": t_split, "t_end": t1, "id_fraction": cfg.id_fraction},
        "preprocessing": {"id": m["trajectories"][0], "val": val.info},
        "selection": selection, "chosen": best, "robot_model": model_source, "prior": str(urdf),
        "ours": ours, "theirs": theirs, "model": m["model"], "figure": figpath,
        "metric": "relative torque error ||tau - tau_hat|| / ||tau|| over the held-out samples (Eq. 2.59's "
                  "varsigma_r), per joint and overall; tau: the logged link-side torques, Butterworth-filtered "
                  "at the chosen cut-off; both models evaluated on the same samples and derivatives",
    }
    write_metrics(out / "panda_gaz2019.json", metrics, config=dataclasses.asdict(cfg))
    return metrics


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gaz", required=True, help="a copy of the FrankaEmikaPandaDynModel repository")
    ap.add_argument("--urdf", default="tests/fixtures/panda/panda.urdf", help="the Panda URDF (prior)")
    ap.add_argument("--out", default="results/identification")
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    m = run(Path(a.gaz), Path(a.urdf), Path(a.out), GazConfig.quick() if a.quick else GazConfig())
    for k, r in {**{f"ours {k}": v for k, v in m["ours"].items()}, **m["theirs"]}.items():
        if r.get("val_error_rel") is not None:
            print(f"{k:55s} {100 * r['val_error_rel']:6.2f} %  per joint " +
                  " ".join(f"{100 * x:5.1f}" for x in r["val_joint_error_rel"]))
    print("chosen", m["chosen"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
