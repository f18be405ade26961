"""Tests of jaxclutter.identification: known answers on simulated data, constraint checks, files, cache."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxclutter.identification import constraints as cs
from jaxclutter.identification import geometry as geo
from jaxclutter.identification import methods as me
from jaxclutter.identification import recordings as rc
from jaxclutter.identification import regressors as rg
from jaxclutter.identification import simulate as sim
from jaxclutter.identification import trajectories as tj
from jaxclutter.identification import validation as va
from jaxclutter.identification.config import parse_methods
from jaxclutter.identification.toolbox import jaco2_setup
from jaxclutter.robot import Robot

# Noise-free ULS: known-answer tolerance on the base parameters (float64, cond(Y_b) ~ 1e3).
ULS_TOL = 1e-8
# Noise-free constrained fits match the data to within the regularisation's pull (gamma ~ 1e-5).
FIT_REL_TOL = 1e-2
# Frame moves are exact up to float64 rounding of 4x4 products.
MOVE_TOL = 1e-12


@pytest.fixture(scope="module")
def setup():
    return jaco2_setup()


@pytest.fixture(scope="module")
def traj(setup):
    rng = np.random.default_rng(7)
    qd_max, _ = tj.joint_rate_limits(setup.robot)
    raw = tj.FourierTrajectory(rng.normal(size=(7, 5)), rng.normal(size=(7, 5)), np.zeros(7), 2 * np.pi * 0.1)
    return tj.fit_to_limits(raw, setup.robot.lower, setup.robot.upper, qd_max)


@pytest.fixture(scope="module")
def ideal_ls(setup, traj):
    """Noise-free, friction-free data with exact rates: 20 s at 100 Hz."""
    truth = sim.jaco2_truth().ideal()
    rec = sim.simulate_recording(setup.robot, truth, traj, 20.0, seed=0, exact_rates=True)
    s = rc.preprocess(rec, cutoff_hz=None, trim=0)
    return rg.factor(setup.robot, s), truth


@pytest.fixture(scope="module")
def noisy(setup, traj):
    """Noisy samples of the same length (every jitted shape compiles once per module)."""
    return rc.preprocess(sim.simulate_recording(setup.robot, sim.jaco2_truth(), traj, 20.0, seed=1))


def test_fit_to_limits_stays_inside(setup, traj):
    q, qd, _ = tj.evaluate(traj, np.linspace(0, traj.period, 3000))
    qd_max, _ = tj.joint_rate_limits(setup.robot)
    lo, hi = np.asarray(setup.robot.lower), np.asarray(setup.robot.upper)
    assert np.all(np.abs(qd) <= tj.LIMIT_MARGIN * qd_max * (1 + 1e-4))  # the fit's own grid: 2000 / period
    assert np.all((q >= lo) & (q <= hi))


def test_fourier_derivatives_match_finite_differences(traj):
    t = np.linspace(0.0, 5.0, 5001)
    q, qd, qdd = tj.evaluate(traj, t)
    h = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(q, h, axis=0)[1:-1], qd[1:-1], atol=1e-5)
    np.testing.assert_allclose(np.gradient(qd, h, axis=0)[1:-1], qdd[1:-1], atol=1e-4)


def test_uls_recovers_true_base_parameters_noise_free(setup, ideal_ls):
    ls, truth = ideal_ls
    e = me.uls(ls, setup.bp.base_idx)
    pib_true = setup.bp.K @ truth.inertial.reshape(-1)
    assert np.max(np.abs(e.pi_b - pib_true)) < ULS_TOL
    assert va.errors(ls, e.pi_b, setup.bp.base_idx)["error_rel"] < 1e-9


@pytest.mark.parametrize("method", ["CLS-2", "CLS-3"])
def test_constrained_methods_satisfy_their_constraints(setup, ideal_ls, method):
    ls, _ = ideal_ls
    p = setup.prior
    fn = me.cls2 if method == "CLS-2" else me.cls3
    e = fn(ls, setup.bp.K, p)
    c = cs.check_constraints(e.pi_full, p.com_regions, p.link_regions, p.mc_lower, p.mc_upper)
    need = ("eq2_45", "eq2_49") if method == "CLS-2" else ("eq2_45", "eq2_47", "eq2_50", "eq2_58")
    assert all(c[k]["ok"] for k in need), {k: c[k]["worst"] for k in need}
    assert np.all(e.pi_full[:, 0] >= p.m_lower - 1e-9) and np.all(e.pi_full[:, 0] <= p.m_upper + 1e-9)
    assert va.errors(ls, e.pi_b, setup.bp.base_idx)["error_rel"] < FIT_REL_TOL


@pytest.mark.slow
def test_logchol_is_consistent_and_round_trips(setup, ideal_ls):
    from jaxclutter.identification import logchol

    P = setup.prior.pi_cad
    with jax.enable_x64(True):
        back = np.asarray(logchol.pseudo_to_params(logchol.theta_to_pseudo(jnp.asarray(logchol.params_to_theta(P)))))
    np.testing.assert_allclose(back, P, rtol=1e-10, atol=1e-14)
    ls, _ = ideal_ls
    est, info = logchol.fit_logchol(ls, P, setup.prior.com_regions, setup.prior.link_regions, steps=50)
    c = cs.check_constraints(est, setup.prior.com_regions, setup.prior.link_regions)
    assert c["eq2_45"]["ok"] and c["eq2_47"]["ok"]
    assert info["loss_last"] < info["loss_first"]


def _violations(cad: np.ndarray, setup) -> dict[str, np.ndarray]:
    """One hand-made parameter set per constraint that violates it (link 4 changed)."""
    from jaxclutter.dynamics import inertial_from_com

    i = 3
    S, E = setup.prior.link_regions[i], setup.prior.com_regions[i]
    m, c = cad[i, 0], cad[i, 1:4] / cad[i, 0]
    out = {}
    P = cad.copy()
    P[i, 0] = -0.1  # negative mass
    out["eq2_45"] = P
    P = cad.copy()  # principal inertias (1, 1, 3) e-3: positive definite, not a triangle
    P[i] = inertial_from_com(m, c, np.diag([1e-3, 1e-3, 3e-3]))
    out["eq2_47"] = P
    P = cad.copy()
    P[i, 1:4] = setup.prior.mc_upper[i] * 1.5 + 0.01  # first moment beyond the box
    out["eq2_49"] = P
    # COM just outside E_i (inside the box): along E_i's first axis by 1.2 x its semi-axis.
    w, V = np.linalg.eigh(E.Q_s)
    c_out = E.centre + 1.2 * V[:, 0] / np.sqrt(w[0])
    P = cad.copy()
    P[i] = inertial_from_com(m, c_out, 1e-3 * np.eye(3))
    out["eq2_50"] = P
    P = cad.copy()  # consistent, COM in place, but spread far beyond S_i (huge second moments)
    P[i] = inertial_from_com(m, c, m * np.diag([0.5, 0.5, 0.5]))
    out["eq2_58"] = P
    return out


def test_each_constraint_check_flags_a_violating_set(setup):
    p = setup.prior
    base = cs.check_constraints(p.pi_cad, p.com_regions, p.link_regions, p.mc_lower, p.mc_upper)
    assert all(v["ok"] for v in base.values())
    for key, P in _violations(p.pi_cad, setup).items():
        c = cs.check_constraints(P, p.com_regions, p.link_regions, p.mc_lower, p.mc_upper)
        assert not c[key]["ok"], key
        assert c[key]["per_link"][3] == c[key]["worst"], key
    c = cs.check_constraints(_violations(p.pi_cad, setup)["eq2_47"], p.com_regions, p.link_regions)
    assert c["eq2_45"]["ok"]  # the triangle case is feasible (Eq. 2.45) but not consistent (2.47)


def test_check_constraints_agrees_with_dynamics_check_physical(setup):
    from jaxclutter.dynamics import is_physical

    p = setup.prior
    for key, P in _violations(p.pi_cad, setup).items():
        c = cs.check_constraints(P, p.com_regions, p.link_regions)
        assert (c["eq2_45"]["ok"] and c["eq2_47"]["ok"]) == is_physical(P.reshape(-1), 7), key


def test_mass_matrix_test_flags_nonphysical(setup):
    q = va.sample_configurations(setup.robot, 200, seed=0)
    frac, lam = va.pd_fraction(setup.robot, setup.prior.pi_cad, q)
    assert frac == 1.0 and lam > 0
    bad = setup.prior.pi_cad.copy()
    bad[:, 0] *= -1
    bad[:, 4:] *= -1
    assert va.pd_fraction(setup.robot, bad, q)[0] == 0.0
    # ULS is tested through a full vector with its base parameters: same M(q).
    pib = setup.bp.K @ setup.prior.pi_cad.reshape(-1)
    embedded = va.full_from_base(pib, setup.bp.base_idx, 7)
    np.testing.assert_allclose(va.min_mass_eigenvalues(setup.robot, embedded, q),
                               va.min_mass_eigenvalues(setup.robot, setup.prior.pi_cad, q), atol=1e-12)


def test_infeasible_solve_reports_status(setup, ideal_ls):
    ls, _ = ideal_ls
    p = dataclasses.replace(setup.prior, m_lower=setup.prior.m_upper + 1.0)
    with pytest.raises(me.SolveError, match="CLS-2: solver clarabel ended with status 'infeasible"):
        me.cls2(ls, setup.bp.K, p)


def test_ellipsoid_move_into_dh_frames():
    T = geo.jaco2_dh_from_urdf_frames()
    urdf, dh = geo.jaco2_link_ellipsoids_urdf(), geo.jaco2_link_ellipsoids_dh()
    rng = np.random.default_rng(0)
    for e_u, e_d, Ti in zip(urdf, dh, T):
        # Points on the URDF surface land on the DH surface.
        w, V = np.linalg.eigh(e_u.Q_s)
        u = rng.normal(size=(20, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        x_u = e_u.centre + (u / np.sqrt(w)) @ V.T
        np.testing.assert_allclose(e_u.level(x_u), 1.0, atol=MOVE_TOL)
        x_d = x_u @ Ti[:3, :3].T + Ti[:3, 3]
        np.testing.assert_allclose(e_d.level(x_d), 1.0, atol=1e-10)
    # The URDF COMs (data table) sit at the same level in S_i in both frames, and inside it.
    from jaxclutter.utils.data import read_json

    com_u = np.asarray(read_json("robots", "jaco2.json")["urdf_inertials"]["com"], float)
    from jaxclutter import robots

    with jax.enable_x64(True):
        P = np.asarray(robots.jaco2(jnp.float64).inertial)
    com_d = P[:, 1:4] / P[:, :1]
    for e_u, e_d, cu, cd in zip(urdf, dh, com_u, com_d):
        assert e_u.level(cu) < 1.0
        np.testing.assert_allclose(e_d.level(cd), e_u.level(cu), atol=1e-10)


def test_true_robot_is_documented_and_feasible(setup):
    truth = sim.jaco2_truth()
    assert truth.inertial[:, 0].sum() == pytest.approx(6.18)
    assert setup.prior.pi_cad[:, 0].sum() == pytest.approx(5.0294)
    p = setup.prior
    c = cs.check_constraints(truth.inertial, p.com_regions, p.link_regions, p.mc_lower, p.mc_upper)
    assert all(v["ok"] for v in c.values())
    assert np.all(truth.viscous > 0) and np.any(truth.sensor_offset != 0)


def test_regressor_cache_invalidation(setup, noisy, tmp_path):
    s = noisy
    ls1, built1 = rg.build_ls_data(setup.robot, s, tmp_path)
    ls2, built2 = rg.build_ls_data(setup.robot, s, tmp_path)
    assert built1 and not built2 and ls1.key == ls2.key
    np.testing.assert_array_equal(ls1.R, ls2.R)
    s3 = dataclasses.replace(s, q=s.q + 1e-6)  # another trajectory
    ls3, built3 = rg.build_ls_data(setup.robot, s3, tmp_path)
    assert built3 and ls3.key != ls1.key
    r = setup.robot  # another model: d_3 changed by 1 mm
    robot2 = Robot.from_dh(r.a, r.alpha, r.d.at[2].add(1e-3), r.offset, r.lower, r.upper, dtype=r.dtype)
    ls4, built4 = rg.build_ls_data(robot2, s, tmp_path)
    assert built4 and ls4.key not in (ls1.key, ls3.key)
    assert len(list(tmp_path.glob("*.npz"))) == 3


def test_factor_matches_direct_least_squares(setup, noisy):
    cat = lambda *x: np.concatenate(x)  # noqa: E731
    s = rc.Samples(*(cat(a, a, a) for a in (noisy.t, noisy.q, noisy.qd, noisy.qdd, noisy.tau)))
    assert s.q.shape[0] > rg.CHUNK  # two chunks
    ls = rg.factor(setup.robot, s)
    Y = rg.stacked_regressor(setup.robot, s.q, s.qd, s.qdd)
    pi = setup.prior.pi_cad.reshape(-1)
    chi2 = float(np.sum((s.tau.reshape(-1) - Y @ pi) ** 2))
    assert ls.chi2(pi) == pytest.approx(chi2, rel=1e-9)
    sv = np.linalg.svd(Y[:, setup.bp.base_idx], compute_uv=False)
    np.testing.assert_allclose(ls.base_singular_values(setup.bp.base_idx), sv, rtol=1e-9)


def _small_recording(T: int = 60, n: int = 7) -> rc.Recording:
    rng = np.random.default_rng(3)
    t = np.arange(T) / 100.0
    return rc.Recording(t, rng.normal(size=(T, n)), rng.normal(size=(T, n)))


def test_kinova_convention_round_trip(tmp_path):
    rec = _small_recording()
    rec = dataclasses.replace(rec, qd=np.ones_like(rec.q), qdd=2 * np.ones_like(rec.q))
    for suffix in (".csv", ".npz"):
        path = rc.save_recording(tmp_path / f"k{suffix}", rec, convention="kinova")
        back = rc.load_recording(path, 7, 43, convention="kinova")
        for name in ("q", "tau", "qd", "qdd"):
            np.testing.assert_allclose(getattr(back, name), getattr(rec, name), atol=1e-12)
    # The map itself: URDF angles -> DH by robots.jaco2_urdf_to_dh, power tau . qd preserved.
    from jaxclutter.robots import jaco2_urdf_to_dh

    s, o = jaco2_urdf_to_dh()
    qk, tk = np.full(7, 0.3), np.arange(7.0)
    q, tau, qd, _ = rc.kinova_to_dh(qk, tk, np.ones(7))
    np.testing.assert_allclose(q, s * qk + o)
    assert float(tau @ qd) == pytest.approx(float(tk @ np.ones(7)))


def _write_csv(path, header, rows):
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(str(x) for x in r) for r in rows) + "\n")
    return path


@pytest.mark.parametrize("case, message", [
    ("nan", r"row 5: NaN or inf in column\(s\) \['q3'\]"),
    ("short_row", r"row 4: 14 values but the header has 15"),
    ("time", r"row 7: time does not increase"),
    ("few", r"10 samples, fewer than the 43 base parameters"),
    ("joints", r"missing column\(s\) \['q7'"),
    ("unknown", r"row 1 \(header\): unknown column\(s\) \['torque9'\]"),
    ("extra_joint", r"columns for joint \[8\] do not exist"),
])
def test_bad_csv_files_name_file_and_row(tmp_path, case, message):
    header = rc._columns(7, False)
    rows = [[k / 100.0] + [0.1 * k] * 14 for k in range(60)]
    if case == "nan":
        rows[3][3] = float("nan")
    elif case == "short_row":
        rows[2] = rows[2][:-1]
    elif case == "time":
        rows[5][0] = rows[4][0]
    elif case == "few":
        rows = rows[:10]
    elif case == "joints":
        header = [h for h in header if h != "q7"]
        rows = [r[:-1] for r in rows]
    elif case == "unknown":
        header = header + ["torque9"]
        rows = [r + [0.0] for r in rows]
    elif case == "extra_joint":
        header = header + ["q8"]
        rows = [r + [0.0] for r in rows]
    path = _write_csv(tmp_path / f"{case}.csv", header, rows)
    with pytest.raises(ValueError, match=message) as err:
        rc.load_recording(path, 7, 43)
    assert str(path) in str(err.value)


def test_bad_npz_files(tmp_path):
    rec = _small_recording()
    p = tmp_path / "a.npz"
    np.savez(p, t=rec.t, q=rec.q, tau=rec.tau[:-1])
    with pytest.raises(ValueError, match=r"a.npz: unequal lengths: t has 60 samples but tau has 59"):
        rc.load_recording(p, 7, 43)
    q = rec.q.copy()
    q[12, 2] = np.nan
    np.savez(p, t=rec.t, q=q, tau=rec.tau)
    with pytest.raises(ValueError, match=r"NaN or inf in q at row 12"):
        rc.load_recording(p, 7, 43)
    np.savez(p, t=rec.t, q=rec.q[:, :6], tau=rec.tau)
    with pytest.raises(ValueError, match=r"q must have shape \(T, 7\) for a 7-joint robot, got \(60, 6\)"):
        rc.load_recording(p, 7, 43)
    np.savez(p, t=rec.t, q=rec.q, tau=rec.tau, qdot=rec.q)
    with pytest.raises(ValueError, match=r"unknown array\(s\) \['qdot'\]"):
        rc.load_recording(p, 7, 43)
    with pytest.raises(FileNotFoundError, match="missing.csv"):
        rc.load_recording(tmp_path / "missing.csv", 7, 43)


def test_filter_is_zero_phase_and_differentiates():
    t = np.arange(2000) / 100.0
    q = np.sin(2 * np.pi * 0.5 * t)[:, None] * np.ones((1, 2))
    rec = rc.Recording(t, q + 1e-3 * np.random.default_rng(0).normal(size=q.shape), q.copy())
    s = rc.preprocess(rec, cutoff_hz=5.0)
    w = 2 * np.pi * 0.5
    np.testing.assert_allclose(s.q, np.sin(w * s.t)[:, None] * np.ones((1, 2)), atol=2e-3)
    np.testing.assert_allclose(s.qd, w * np.cos(w * s.t)[:, None] * np.ones((1, 2)), atol=0.05)


def test_parse_methods():
    assert parse_methods("all")[:5] == me.METHODS
    assert parse_methods("cls-3,ULS") == ("CLS-3", "ULS")
    with pytest.raises(ValueError, match="unknown method"):
        parse_methods("CLS-4")


@pytest.mark.slow
def test_cli_identify_on_a_user_recording(setup, traj, tmp_path, capsys):
    import json

    from jaxclutter.cli import main

    rec = sim.simulate_recording(setup.robot, sim.jaco2_truth(), traj, 20.0, seed=4)
    data = rc.save_recording(tmp_path / "run.csv", rec, convention="kinova")
    out = tmp_path / "out"
    rc_ = main(["identify", "--data", str(data), "--convention", "kinova", "--method", "CAD,ULS,CLS-3",
                "--quick", "--out", str(out)])
    assert rc_ == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["methods"]) == {"CAD", "ULS", "CLS-3"}
    for m in ("CAD", "ULS", "CLS-3"):
        r = metrics["methods"][m]
        assert {"id_error_rel", "val_error_rel", "pd_fraction", "constraints_ok", "solve_s"} <= set(r)
        assert "param_error_to_truth" not in r  # a user file has no known truth
        p = json.loads((out / "params" / f"{m}.json").read_text())
        assert p["frame"] == "DH" and len(p["order"]) == 10 and len(p["base"]["names"]) == setup.bp.n_b
        assert ("inertial" in p) == (m != "ULS")
    assert metrics["methods"]["CLS-3"]["constraints_ok"] and metrics["methods"]["CLS-3"]["pd_fraction"] == 1.0
    assert metrics["methods"]["CLS-3"]["id_error_rel"] < metrics["methods"]["CAD"]["id_error_rel"]
    assert (out / "tables.md").read_text().startswith("# Identification")
    assert (out / "figures" / "torques_CLS-3.png").is_file() and (out / "figures" / "filter.png").is_file()
    assert metrics["machine"]["cpu_count"] >= 1 and "jax" in metrics["machine"]["versions"]
    assert metrics["config"]["data"] == str(data) and metrics["config"]["convention"] == "kinova"
    # The report page: one torque figure per method, per-joint errors of every joint, the checks, M(q).
    page = (out / "report.md").read_text()
    for m in ("CAD", "ULS", "CLS-3"):
        assert page.count(f"figures/torques_{m}.png") == 1 and (out / "figures" / f"torques_{m}.png").is_file()
        assert len(metrics["methods"][m]["val_joint_error_rel"]) == 7
    assert "| joint 7 [%] |" in page and "| link 7 |" in page
    assert f"M(q) > 0 on {metrics['config']['n_pd']} q" in page
    html = (out / "report.html").read_text()  # self-contained: every figure of the page embedded
    assert html.count("data:image/png;base64,") == page.count("![") == len(metrics["figures"]) and "figures/" not in html
    assert "CLS-3" in capsys.readouterr().out
    # A second run finds the regressor in the cache.
    main(["identify", "--data", str(data), "--convention", "kinova", "--method", "CAD", "--quick", "--out", str(out)])
    assert json.loads((out / "metrics.json").read_text())["cache_built"] == [False]


def test_cli_and_reproduce_share_one_config():
    from jaxclutter.cli import build_parser
    from jaxclutter.identification.cli import config_from_args
    from jaxclutter.identification.config import IdentificationConfig
    from jaxclutter.identification.experiment import reproduce_config

    parse = build_parser().parse_args
    for command in ("identification", "identify"):
        assert config_from_args(parse([command, "--quick", "--out", "o"])) == reproduce_config(True)
        assert config_from_args(parse([command, "--out", "o"])) == reproduce_config(False) == IdentificationConfig()
    quick, full = IdentificationConfig.quick(), IdentificationConfig()
    # The quick run differs from the full one by the length of the simulated recordings only.
    assert quick.duration_s < full.duration_s
    assert dataclasses.replace(quick, duration_s=full.duration_s) == full
    cfg = config_from_args(parse(["identify", "--quick", "--method", "cad,uls", "--cutoff-hz", "0", "--no-cross",
                                  "--out", "o"]))
    assert cfg == IdentificationConfig.quick(methods=("CAD", "ULS"), cutoff_hz=None, cross=False)


@pytest.mark.parametrize("change, message", [
    (dict(robot="ur5"), "robot must be one of"),
    (dict(id_traj=6), "id_traj must be in 1..5"),
    (dict(methods=("CLS-4",)), "methods must be a non-empty subset"),
    (dict(val_data="v.csv"), "val_data needs data"),
    (dict(n_pd=0), "n_pd and lc_steps must be at least 1"),
    (dict(duration_s=-1.0), "duration_s and fs must be positive"),
])
def test_config_rejects_bad_fields(change, message):
    from jaxclutter.identification.config import IdentificationConfig

    with pytest.raises(ValueError, match=message):
        IdentificationConfig.quick(**change).check()


def test_predicted_torques_match_the_factor_chi2(setup, noisy):
    """rnea's torques (one path) against the regressor's QR factor (another): same chi^2, Eq. (2.59)."""
    pi = setup.prior.pi_cad
    tau_hat = va.predicted_torques(setup.robot, pi, noisy.q, noisy.qd, noisy.qdd)
    ls = rg.factor(setup.robot, noisy)
    assert float(np.sum((noisy.tau - tau_hat) ** 2)) == pytest.approx(ls.chi2(pi.reshape(-1)), rel=1e-9)
    je = va.joint_errors(noisy.tau, tau_hat)
    overall = np.sqrt(np.sum(np.square(je["error_rel"]) * np.sum(noisy.tau**2, axis=0))) / np.sqrt(ls.tau_sq)
    assert overall == pytest.approx(va.errors(ls, setup.bp.K @ pi.reshape(-1), setup.bp.base_idx)["error_rel"],
                                    rel=1e-9)
    with pytest.raises(ValueError, match=r"tau and tau_hat must both have shape \(T, n\)"):
        va.joint_errors(noisy.tau, tau_hat[:, :6])


def test_cross_summary_counts_by_hand():
    from jaxclutter.identification.toolbox import cross_summary

    cross = {"CAD": [[0.2, 0.3], [0.3, 0.2]], "ULS": [[0.01, 0.05], [0.06, 0.01]],
             "CLS-3": [[0.02, 0.04], [0.07, 0.02]], "CLS-3-LC": [[0.03, 0.045], [0.05, 0.03]],
             "CLS-2": [[None, None], [0.9, 0.9]]}
    s = cross_summary(cross)
    assert s["ULS"]["diagonal_mean"] == pytest.approx(0.01) and s["ULS"]["off_diagonal_mean"] == pytest.approx(0.055)
    # cell (0, 1): CLS-3 (0.04) best of all; cell (1, 0): CLS-3-LC (0.05) of all, ULS (0.06) of the thesis's five.
    assert (s["CLS-3"]["best_of_all"], s["CLS-3-LC"]["best_of_all"], s["ULS"]["best_of_all"]) == (1, 1, 0)
    assert (s["CLS-3"]["best_of_thesis_methods"], s["ULS"]["best_of_thesis_methods"]) == (1, 1)
    assert s["CLS-3-LC"]["best_of_thesis_methods"] is None and s["CLS-2"]["off_diagonal_mean"] == np.inf


def test_torque_figure_draws_every_joint():
    from jaxclutter.identification import report

    rng = np.random.default_rng(0)
    t = np.arange(300) / 10.0
    tau, tau_hat = rng.normal(size=(300, 7)), rng.normal(size=(300, 7))
    fig, ax = report.draw_torques(t, tau, tau_hat, "CLS-3", "val", joint_error_rel=[0.1] * 7)
    assert ax.shape == (7, 2)
    for j in range(7):
        whole, zoom = ax[j, 0].get_lines(), ax[j, 1].get_lines()
        np.testing.assert_array_equal(whole[0].get_ydata(), tau[:, j])
        np.testing.assert_array_equal(whole[1].get_ydata(), tau_hat[:, j])
        np.testing.assert_array_equal(zoom[1].get_ydata(), tau_hat[t < report.WINDOW_S, j])
    import matplotlib.pyplot as plt

    plt.close(fig)
    with pytest.raises(ValueError, match="t \\(T,\\), tau and tau_hat \\(T, n\\) must match"):
        report.draw_torques(t, tau, tau_hat[:, :6], "CLS-3", "val")


def test_cli_bad_file_is_one_line_exit_2(tmp_path, capsys):
    from jaxclutter.cli import main

    path = _write_csv(tmp_path / "bad.csv", ["t", "q1"], [[0.0, 1.0]])
    assert main(["identify", "--data", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.csv" in err[0] and "row 1" in err[0]
    assert main(["identification", "--val-data", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "val_data needs data" in err[0]
