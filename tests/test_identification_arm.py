"""Identification of any arm: joint-side terms, the velocity/acceleration step, derived regions, and an
end-to-end run on recordings that MuJoCo made (not our regressor) of an arm that differs from its file."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxclutter.dynamics import friction as fr
from jaxclutter.identification import arm
from jaxclutter.identification import geometry as geo
from jaxclutter.identification import model as mo
from jaxclutter.identification import mujoco_sim as ms
from jaxclutter.identification import recordings as rc

# float64 identities of sums of the same products (regressor vs direct evaluation).
EXACT = 1e-10
# MuJoCo's and our dynamics on the same bodies: float64 rounding of two different algorithms.
MJ_TOL = 1e-8


@pytest.fixture(scope="module")
def jaco2():
    from jaxclutter import robots

    with jax.enable_x64(True):
        return robots.jaco2(jnp.float64)


@pytest.fixture(scope="module")
def urdf_text(jaco2):
    from jaxclutter.urdf import to_urdf

    return to_urdf(jaco2)


# --- joint-side terms -------------------------------------------------------------------------------


def test_joint_regressor_matches_the_closed_form():
    rng = np.random.default_rng(0)
    qd, qdd, phi = rng.normal(size=3), rng.normal(size=3), rng.normal(size=(3, 4))
    w = 0.07
    with jax.enable_x64(True):
        Y = np.asarray(fr.joint_regressor(jnp.asarray(qd), jnp.asarray(qdd), fr.JOINT_TERMS, w))
        tau = np.asarray(fr.joint_torques(jnp.asarray(phi), jnp.asarray(qd), jnp.asarray(qdd), fr.JOINT_TERMS, w))
    direct = phi[:, 0] * qd + phi[:, 1] * np.tanh(qd / w) + phi[:, 2] + phi[:, 3] * qdd
    np.testing.assert_allclose(tau, direct, atol=EXACT)
    np.testing.assert_allclose(Y @ phi.reshape(-1), direct, atol=EXACT)
    assert fr.term_names(2, ("armature", "viscous")) == ["fv_1", "Ia_1", "fv_2", "Ia_2"]  # canonical order
    with pytest.raises(ValueError, match="joint terms must be distinct names"):
        fr.joint_regressor(jnp.zeros(3), jnp.zeros(3), ("stiction",))
    with pytest.raises(ValueError, match=r"phi must have shape \(3, 4\)"):
        fr.joint_torques(jnp.zeros((3, 2)), jnp.zeros(3), jnp.zeros(3))
    with pytest.raises(ValueError, match="width must be > 0"):
        fr.joint_regressor(jnp.zeros(3), jnp.zeros(3), width=0.0)


def test_model_regressor_is_rnea_plus_joint_terms(jaco2):
    from jaxclutter.dynamics import rnea

    rng = np.random.default_rng(1)
    joint = mo.JointModel(fr.JOINT_TERMS, 0.05)
    q, qd, qdd = (rng.normal(size=7) for _ in range(3))
    P, phi = np.asarray(jaco2.inertial), rng.uniform(0.0, 1.0, (7, 4))
    with jax.enable_x64(True):
        Y = np.asarray(mo.model_regressor(jaco2, joint, q, qd, qdd))
        tau = np.asarray(rnea(jaco2, jnp.asarray(P.reshape(-1)), q, qd, qdd))
        tau = tau + np.asarray(fr.joint_torques(phi, qd, qdd))
    np.testing.assert_allclose(Y @ mo.join(P, phi), tau, atol=EXACT)


@pytest.fixture(scope="module")
def setup(jaco2):
    return arm.arm_setup(jaco2, mo.JointModel(fr.JOINT_TERMS, 0.05))


def test_extended_base_reproduces_the_regressor_on_fresh_states(setup, jaco2):
    from jaxclutter.identification.regressors import stacked_regressor

    bp = setup.bp
    rng = np.random.default_rng(11)  # states the base parameters were not computed on
    q = rng.uniform(-np.pi, np.pi, (50, 7))
    W = stacked_regressor(jaco2, q, 2 * rng.normal(size=q.shape), rng.normal(size=q.shape), joint=setup.joint)
    scale = np.abs(W).max()
    assert np.abs(W - W[:, bp.base_idx] @ bp.K).max() < 1e-9 * scale
    # Joint 1 turns about the fixed base axis: its rotor inertia has the column of the link inertia about
    # that axis, so it merges into a link base parameter; every friction and offset term stays its own.
    assert "Ia_1" in bp.merged and not any(m.startswith(("fv", "fc", "off")) for m in bp.merged)
    assert bp.n_b == bp.rigid.n_b + 4 * 7 - len(bp.merged)


# --- the velocity and acceleration step ---------------------------------------------------------------


def _sine_log(rng, T=3000, fs=500.0, jitter=0.2, repeat=0.03, gap=None):
    """A two-joint log of known q = A sin(w t + p): jittered stamps (fraction of the interval), repeated
    rows, and optionally a removed stretch ``gap`` = (start, stop) row indices."""
    h = 1.0 / fs
    t = np.arange(T) * h + rng.uniform(-jitter * h / 2, jitter * h / 2, T)
    A, w, p = np.array([0.8, 0.3]), np.array([2 * np.pi * 0.7, 2 * np.pi * 1.3]), np.array([0.1, 1.0])
    q = A * np.sin(w * t[:, None] + p)
    tau = np.cos(t)[:, None] * np.ones((1, 2))
    exact = (t, q, A * w * np.cos(w * t[:, None] + p), -A * w**2 * np.sin(w * t[:, None] + p))
    rep = np.nonzero(rng.uniform(size=T) < repeat)[0]
    rep = rep[rep > 0]
    qm, taum = q.copy(), tau.copy()
    for k in rep:
        qm[k], taum[k] = qm[k - 1], taum[k - 1]
    keep = np.ones(T, bool)
    if gap is not None:
        keep[gap[0]:gap[1]] = False
    return rc.Recording(t[keep], qm[keep], taum[keep], source="synthetic"), exact, rep, keep


def test_derivatives_of_a_jittered_log_with_repeated_rows_and_a_gap():
    rng = np.random.default_rng(3)
    rec, (t, q, qd, qdd), rep, keep = _sine_log(rng, gap=(1500, 1560))
    s = rc.preprocess(rec, cutoff_hz=20.0)
    assert s.info["repeated_rows"] == np.isin(np.nonzero(keep)[0], rep).sum()
    assert s.info["segments"] == 2  # the 60-sample hole (0.12 s) is above 10 median intervals
    rows = np.nonzero(keep)[0][s.rows]  # input rows -> original sample index
    assert not np.isin(rows, rep).any()  # repeated rows carry no measurement: none is kept
    np.testing.assert_allclose(s.t, rec.t[s.rows])
    # Tolerances: 20 Hz zero-phase filtering of 0.7 / 1.3 Hz sines attenuates them by < 1e-4; the rest is
    # interpolation over the jittered stamps and the differences on the 2 ms grid.
    np.testing.assert_allclose(s.q, q[rows], atol=2e-4)
    np.testing.assert_allclose(s.qd, qd[rows], atol=3e-3 * np.abs(qd).max())
    np.testing.assert_allclose(s.qdd, qdd[rows], atol=1e-2 * np.abs(qdd).max())


def test_derivatives_with_noise_follow_the_cutoff():
    rng = np.random.default_rng(4)
    rec, (t, q, qd, qdd), _, _ = _sine_log(rng, T=5000, repeat=0.0)
    noisy = rc.Recording(rec.t, rec.q + 1e-4 * rng.normal(size=rec.q.shape), rec.tau)
    err = {}
    for fc in (5.0, 50.0):
        s = rc.preprocess(noisy, cutoff_hz=fc)
        err[fc] = float(np.sqrt(np.mean((s.qdd - qdd[s.rows]) ** 2)))
    # 1e-4 rad of white noise differentiated twice at 500 Hz is large; a lower cut-off removes more of it.
    assert err[5.0] < 0.1 * np.abs(qdd).max() and err[5.0] < err[50.0]


def test_preprocess_refuses_what_it_cannot_use():
    t = np.arange(20) / 100.0
    rec = rc.Recording(t, np.outer(t, [1.0, 2.0]), np.zeros((20, 2)))
    with pytest.raises(ValueError, match="no segment of at least 30 samples"):
        rc.preprocess(rec)
    t = np.arange(200) / 100.0
    rec = rc.Recording(t, np.outer(t, [1.0, 2.0]), np.zeros((200, 2)))
    with pytest.raises(ValueError, match=r"cutoff_hz must be in \(0, fs/2 = 50\) Hz"):
        rc.preprocess(rec, cutoff_hz=60.0)


def test_csv_columns_matched_by_joint_name(tmp_path):
    names = ["shoulder", "elbow"]
    rng = np.random.default_rng(5)
    rec = rc.Recording(np.arange(40) / 10.0, rng.normal(size=(40, 2)), rng.normal(size=(40, 2)))
    path = rc.save_recording(tmp_path / "named.csv", rec, joint_names=names)
    header = path.read_text().splitlines()[0]
    assert header == "t,q_shoulder,q_elbow,tau_shoulder,tau_elbow"
    # Columns in another order come back in the model's joint order.
    cols = header.split(",")
    order = [0, 2, 1, 4, 3]
    data = np.loadtxt(path, delimiter=",", skiprows=1)[:, order]
    shuffled = tmp_path / "shuffled.csv"
    np.savetxt(shuffled, data, delimiter=",", header=",".join(cols[k] for k in order), comments="")
    back = rc.load_recording(shuffled, 2, 5, joint_names=names)
    np.testing.assert_allclose(back.q, rec.q)
    np.testing.assert_allclose(back.tau, rec.tau)
    with pytest.raises(ValueError, match=r"unknown column\(s\) \['q_wrist'\].*joints \['shoulder', 'elbow'\]"):
        bad = tmp_path / "bad.csv"
        bad.write_text(header.replace("q_elbow", "q_wrist") + "\n" + "0,0,0,0,0\n" * 10)
        rc.load_recording(bad, 2, 5, joint_names=names)


# --- regions derived from the file ------------------------------------------------------------------


def test_enclosing_ellipsoid_of_points_on_a_known_ellipsoid():
    rng = np.random.default_rng(6)
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    E = geo.Ellipsoid.from_axes([0.3, 0.1, 0.05], [0.1, -0.2, 0.3], R)
    u = rng.normal(size=(400, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    pts = E.centre + (u * [0.3, 0.1, 0.05]) @ R.T  # on the surface: the minimum ellipsoid is E itself
    F = geo.enclosing_ellipsoid(pts)
    np.testing.assert_allclose(F.centre, E.centre, atol=1e-3)
    np.testing.assert_allclose(F.Q_s, E.Q_s, rtol=2e-2, atol=1e-2 * np.abs(E.Q_s).max())
    assert np.all(F.level(pts) <= 1 + 1e-5)
    with pytest.raises(ValueError, match=r"points must have shape"):
        geo.enclosing_ellipsoid(pts[:3])


def test_urdf_collision_primitives_and_fixed_children():
    urdf = """<robot name="two">
      <link name="base"/>
      <link name="l1"><collision><origin xyz="0 0 0.2"/><geometry><box size="0.1 0.1 0.4"/></geometry></collision></link>
      <link name="l2"><collision><origin xyz="0.15 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.04" length="0.3"/></geometry></collision></link>
      <link name="tool"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
      <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/></joint>
      <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.4"/><axis xyz="0 1 0"/></joint>
      <joint name="f" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0.3 0 0"/></joint>
    </robot>"""
    p1, p2 = arm.urdf_collision_points(urdf, ["l1", "l2"])
    assert p1.shape == (8, 3) and np.allclose(p1.min(0), [-0.05, -0.05, 0.0]) and np.allclose(p1.max(0), [0.05, 0.05, 0.4])
    # l2: the cylinder along x from 0 to 0.3 plus the welded tool's sphere around x = 0.3.
    assert p2.shape == (32 + 8, 3) and p2[:, 0].max() == pytest.approx(0.35) and p2[:, 0].min() == pytest.approx(0.0, abs=1e-6)
    S = geo.enclosing_ellipsoid(p2)
    assert np.all(S.level(p2) <= 1 + 1e-5)
    assert arm.urdf_collision_points(urdf, ["nothing"]) == [None]
    with pytest.raises(ValueError, match="not well-formed XML"):
        arm.urdf_collision_points("<robot", ["l1"])


def test_derived_regions_hold_the_prior(setup):
    from jaxclutter.identification.constraints import check_constraints

    pr = setup.prior
    checks = check_constraints(pr.pi_cad, pr.com_regions, pr.link_regions)
    assert all(v["ok"] for v in checks.values())  # CAD satisfies every constraint it seeds (CLS-3 feasible)
    assert len(setup.notes) == 7 and all("default (segment" in n for n in setup.notes)
    with pytest.raises(ValueError, match="a positive mass"):
        geo.fit_regions_to_prior(pr.link_regions[0], np.zeros(10))


# --- MuJoCo: the simulator we did not write -----------------------------------------------------------


def test_mujoco_reads_the_same_frames_and_dynamics(jaco2, urdf_text):
    import mujoco

    from jaxclutter.identification.validation import predicted_torques

    rng = np.random.default_rng(8)
    assert ms.frame_mismatch(jaco2, urdf_text, rng.uniform(-np.pi, np.pi, (6, 7))) < 1e-12
    P = ms.perturb_inertials(np.asarray(jaco2.inertial), ms.Perturbation(seed=3))
    jd = ms.JointDynamics(np.full(7, 0.1), np.full(7, 0.3), np.zeros(7))  # no dry friction: a smooth reference
    model, (jidx, _) = ms.mujoco_model(jaco2, urdf_text, P, jd)
    d = mujoco.MjData(model)
    for _ in range(3):
        q, qd, qdd = rng.uniform(-2, 2, 7), rng.normal(size=7), rng.normal(size=7)
        d.qpos[jidx], d.qvel[:], d.qacc[:] = q, qd, qdd
        mujoco.mj_inverse(model, d)
        ours = predicted_torques(jaco2, P, q[None], qd[None], qdd[None])[0] + 0.3 * qd + 0.1 * qdd
        np.testing.assert_allclose(d.qfrc_inverse, ours, atol=MJ_TOL * max(1.0, np.abs(ours).max()))


def test_perturbation_is_stated_and_physical(jaco2):
    from jaxclutter.dynamics import inertial_to_com, is_physical

    P0 = np.asarray(jaco2.inertial)
    pert = ms.Perturbation(mass=0.15, com_shift_m=0.01, inertia=0.25, rot_deg=10.0, seed=1)
    P = ms.perturb_inertials(P0, pert)
    assert is_physical(P.reshape(-1), 7)
    ratio = P[:, 0] / P0[:, 0]
    assert np.all(np.abs(ratio - 1) <= 0.15) and np.std(ratio) > 0.01
    shift = [np.linalg.norm(inertial_to_com(a)[1] - inertial_to_com(b)[1]) for a, b in zip(P, P0)]
    np.testing.assert_allclose(shift, 0.01, rtol=1e-9)


@pytest.fixture(scope="module")
def mujoco_run(jaco2, urdf_text, setup, tmp_path_factory):
    """MuJoCo recordings of the perturbed Jaco2 (30 s identification, 15 s validation, logged at 200 Hz)
    and the identification run on them."""
    from jaxclutter.identification import experiment
    from jaxclutter.identification.config import IdentificationConfig

    d = tmp_path_factory.mktemp("mujoco")
    sim = ms.write_simulated_recordings(jaco2, urdf_text, d, durations_s=(30.0, 15.0), cfg=ms.SimConfig(log_every=5))
    cfg = IdentificationConfig.quick(data=str(sim["recordings"][0]), val_data=str(sim["recordings"][1]),
                                     truth=str(sim["truth"]), joint_terms=fr.JOINT_TERMS, n_pd=200, figures=False,
                                     cutoff_hz=10.0, methods=("CAD", "ULS", "CLS-2", "CLS-3"))
    m = experiment.run(cfg, d / "out", setup=setup)
    return sim, m, d / "out"


def test_identification_on_mujoco_recordings(mujoco_run, setup):
    sim, m, out = mujoco_run
    cad, uls, cls3 = (m["methods"][k] for k in ("CAD", "ULS", "CLS-3"))
    # The truth differs from the file: the prior predicts the held-out torques badly, identification well.
    assert cad["val_error_rel"] > 0.08 and cls3["val_error_rel"] < 0.3 * cad["val_error_rel"]
    assert cls3["val_error_rel"] <= 1.1 * uls["val_error_rel"]
    assert cls3["constraints_ok"] and cls3["pd_fraction"] == 1.0
    # Link base parameters closer to the truth than the prior's; the joint terms MuJoCo models exactly
    # (rotor inertia) and its dry friction (against our smooth sign) within 25 %.
    assert cls3["link_base_error_to_truth"] < 0.5 * cad["link_base_error_to_truth"]
    truth = sim["truth_robot"]
    fc = np.asarray(cls3["joint_terms"]["coulomb"])
    np.testing.assert_allclose(fc, truth.coulomb, rtol=0.25)
    ia = np.asarray(cls3["joint_terms"]["armature"])[2:]  # joints 1 and 2: merged into link parameters
    np.testing.assert_allclose(ia, truth.armature[2:], rtol=0.25)
    assert m["model"]["merged_joint_terms"] == setup.bp.merged
    assert all(not t["not_identifiable"] for t in m["trajectories"])


def test_predictions_one_row_per_kept_input_row(mujoco_run):
    sim, m, out = mujoco_run
    val = np.loadtxt(sim["recordings"][1], delimiter=",", skiprows=1)
    for meth in m["methods"]:
        path = out / "predictions" / f"{meth}_val.csv"
        assert path.read_text().splitlines()[0] == "t," + ",".join(f"tau{j}" for j in range(1, 8))
        pred = np.loadtxt(path, delimiter=",", skiprows=1)
        assert pred.shape[1] == 8
        # Every predicted row is an input row (its stamp), in order, none twice.
        idx = np.searchsorted(val[:, 0], pred[:, 0] - 1e-9)
        np.testing.assert_allclose(val[idx, 0], pred[:, 0], rtol=0, atol=1e-9 * max(1.0, val[-1, 0]))
        assert np.all(np.diff(idx) > 0)
    # Scoring the file against the recording (its filtered torques at those rows) gives the reported error.
    from jaxclutter.identification.validation import joint_errors

    header = Path(sim["recordings"][1]).read_text().splitlines()[0].split(",")
    names = [h[2:] for h in header if h.startswith("q_")] or None  # the recording names its joints
    s = rc.preprocess(rc.load_recording(sim["recordings"][1], 7, 10, joint_names=names),
                      cutoff_hz=m["config"]["cutoff_hz"])
    pred = np.loadtxt(out / "predictions" / "CLS-3_val.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(joint_errors(s.tau, pred[:, 1:])["error_rel"],
                               m["methods"]["CLS-3"]["val_joint_error_rel"], rtol=1e-6)
    p = json.loads((out / "params" / "CLS-3.json").read_text())
    assert p["joint_terms"]["terms"] == list(fr.JOINT_TERMS) and len(p["joint_terms"]["values"]) == 7


def test_config_rejects_bad_arm_fields():
    from jaxclutter.identification.config import IdentificationConfig

    for change, message in [(dict(urdf="a.urdf"), "urdf needs data"),
                            (dict(base_link="x"), "base_link and tip_link pick a chain of a URDF"),
                            (dict(truth="t.json"), "truth belongs to a recording"),
                            (dict(coulomb_width=0.0), "coulomb_width must be > 0"),
                            (dict(joint_terms=("stiction",)), "joint terms must be distinct names")]:
        with pytest.raises(ValueError, match=message):
            IdentificationConfig(**change).check()
    assert IdentificationConfig().model_terms() == ()
    assert IdentificationConfig(urdf="a.urdf", data="d.csv").model_terms() == fr.JOINT_TERMS


# --- the command line on a URDF arm ------------------------------------------------------------------

PANDA_URDF = "tests/fixtures/panda/panda.urdf"


def _readme_example() -> tuple[str, list[str]]:
    """The README's "Your own robot" example: (its Python lines, the argv of its ``jaxclutter`` line)."""
    import re
    import shlex
    from pathlib import Path

    text = (Path(__file__).parents[1] / "README.md").read_text()
    section = text.split("## Your own robot", 1)[1].split("\n## ", 1)[0]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    line = re.search(r"```bash\n(.*?)```", section, re.S).group(1).split("#")[0]
    argv = shlex.split(line)
    assert argv[0] == "jaxclutter"
    return code, argv[1:]


def test_readme_your_own_robot_lines_run():
    """The README's Python lines, on the fixture's Panda, give Pinocchio's FK and Jacobian."""
    import _kin_refs as R
    import jaxclutter as jc

    code, _ = _readme_example()
    qs = jnp.asarray(np.random.default_rng(2).uniform(-1.0, 1.0, (4, 7)))
    scope = {"jc": jc, "jax": jax, "qs": qs}
    exec(code.replace('"panda.urdf"', repr(PANDA_URDF)), scope)
    robot, T, J = scope["robot"], np.asarray(scope["T"]), np.asarray(scope["J"])
    assert T.shape == (4, 4, 4) and J.shape == (4, 6, 7)
    ref = R.PinocchioChainRef(open(PANDA_URDF).read(), robot)
    for k in range(len(qs)):
        T_p, J_p = ref.fk_jac(np.asarray(qs[k]))
        np.testing.assert_allclose(T[k], T_p, atol=R.TOL_PIN)
        np.testing.assert_allclose(J[k], J_p, atol=R.TOL_PIN)


def test_cli_identify_urdf_on_mujoco_recordings(tmp_path, capsys):
    """``jaxclutter identify --urdf`` end to end on recordings MuJoCo made of a perturbed Panda: the
    README's command line, on the fixture's URDF and the simulated recording, at quick sizes."""
    from pathlib import Path

    from jaxclutter import robots
    from jaxclutter.cli import main

    urdf = Path(PANDA_URDF)
    with jax.enable_x64(True):
        panda = robots.from_urdf(str(urdf), tip_link="panda_link7", dtype=jnp.float64)
    sim = ms.write_simulated_recordings(panda, urdf.read_text(), tmp_path, durations_s=(20.0, 10.0),
                                        cfg=ms.SimConfig(log_every=5))
    header = sim["recordings"][0].read_text().splitlines()[0]
    assert "q_panda_joint1" in header  # joints named after the URDF
    out = tmp_path / "out"
    given = {"panda.urdf": str(urdf), "rec.csv": str(sim["recordings"][0]), "runs/panda": str(out)}
    argv = [given.get(a, a) for a in _readme_example()[1]]
    assert argv[:2] == ["identify", "--urdf"] and set(given.values()) <= set(argv)
    rc_ = main(argv + ["--val-data", str(sim["recordings"][1]), "--truth", str(sim["truth"]),
                       "--method", "CAD,ULS,CLS-3", "--cutoff-hz", "10", "--quick"])
    assert rc_ == 0
    m = json.loads((out / "metrics.json").read_text())
    cad, cls3 = m["methods"]["CAD"], m["methods"]["CLS-3"]
    assert cls3["constraints_ok"] and cls3["val_error_rel"] < 0.3 * cad["val_error_rel"]
    assert cls3["link_base_error_to_truth"] < cad["link_base_error_to_truth"]
    assert m["model"]["joint_names"] == [f"panda_joint{j}" for j in range(1, 8)]
    for meth in ("CAD", "ULS", "CLS-3"):
        assert (out / "predictions" / f"{meth}_val.csv").is_file()
    assert "CLS-3" in capsys.readouterr().out
