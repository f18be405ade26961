"""Recordings made by a simulator we did not write: MuJoCo, on a model of the arm that differs from its file.

Host-side (``mujoco``). The point is a test of identification on data that our own regressor did not
make: MuJoCo's compiler reads the arm's URDF (or MJCF) itself, its integrator, joint armature, joint
damping and dry friction (``frictionloss``, resolved in its constraint solver) make the torques.

* :func:`perturb_inertials`: the "true" arm. Each link of the file's prior is changed by stated,
  seeded amounts (:class:`Perturbation`): mass x (1 + u), u ~ U[-mass, mass]; centre of mass moved by
  ``com_shift_m`` in a random direction; principal moments of inertia about the COM x (1 + u) with
  u ~ U[-inertia, inertia] (kept within the triangle inequality) and the principal axes turned by up
  to ``rot_deg``. The result is physically consistent by construction.
* :func:`mujoco_model`: the compiled ``MjModel``: the file through ``mujoco.MjSpec`` (mesh geoms
  dropped: mesh files are not needed), joints off the chain welded (gripper fingers), contacts and
  joint limits off, every chain body's inertial set to the true link (bodies welded to it massless),
  and the chain joints' ``armature``, ``damping`` and ``frictionloss`` set (:class:`JointDynamics`).
  The link frames of our model and MuJoCo's bodies are matched numerically
  (:func:`body_from_link`: a constant transform per link, identity for a URDF read by both;
  :func:`frame_mismatch` measures it over configurations).
* :func:`simulate` runs it: forward simulation (``mj_step``, Euler with implicit damping) of the arm
  following an exciting trajectory under a tracking controller (feed-forward ``mj_inverse`` of the
  desired motion plus joint PD), logging the joint positions and the applied joint torques with sensor
  noise, jittered stamps, dropped and repeated rows (:class:`SimConfig`).

What the joint terms of our model see (:mod:`jaxclutter.dynamics.friction`): the applied torque is
``M(q) qdd + c + g + armature qdd + damping qd - f_dry``. ``damping`` is our viscous term and
``armature`` our rotor inertia exactly. MuJoCo's dry friction is a constraint force bounded by
``frictionloss``: while the joint slides it is ``frictionloss`` against the motion, and near zero
speed it is whatever in ``[-frictionloss, frictionloss]`` the soft solver finds (a regularised
stiction, not a function of the speed alone). Our Coulomb term ``fc tanh(qd / width)`` is a smooth
model of the same force; identified ``fc`` should come close to ``frictionloss`` when the speed is
mostly well above ``width``, and the difference near reversals stays as model error.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxclutter.identification.recordings import Recording
from jaxclutter.identification.simulate import TrueRobot


@dataclasses.dataclass(frozen=True)
class Perturbation:
    """How the true arm differs from the file's prior (module docstring). Amounts are relative except
    ``com_shift_m`` [m] and ``rot_deg`` [deg]."""

    mass: float = 0.15
    com_shift_m: float = 0.01
    inertia: float = 0.25
    rot_deg: float = 10.0
    seed: int = 0


@dataclasses.dataclass(frozen=True)
class JointDynamics:
    """MuJoCo's joint dynamics per chain joint, each (n,): ``armature`` [kg m^2], ``damping``
    [N m s/rad], ``frictionloss`` [N m]."""

    armature: np.ndarray
    damping: np.ndarray
    frictionloss: np.ndarray

    @staticmethod
    def typical(n: int) -> "JointDynamics":
        """Plausible values for a 7-kg-payload class arm: the first joints with larger drives."""
        w = np.linspace(1.0, 0.4, n)
        return JointDynamics(0.2 * w, 0.5 * w, 0.4 * w)


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Simulation and logging.

    Attributes:
      dt: MuJoCo time step [s]. log_every: steps per logged row. bandwidth_hz: tracking-controller
        bandwidth (PD with natural frequency 2 pi bandwidth, damping ratio 1, per joint inertia).
      torque_noise_std: [N m]. position_noise_std: [rad]. stamp_jitter_s: logged stamps = true
        time + U[-jitter, jitter]. drop_prob: probability a row is missing. repeat_prob: probability a
        row repeats the previous row's values under its own stamp. seed: noise seed.
    """

    dt: float = 1e-3
    log_every: int = 1
    bandwidth_hz: float = 5.0
    torque_noise_std: float = 0.05
    position_noise_std: float = 2e-5
    stamp_jitter_s: float = 5e-5
    drop_prob: float = 0.01
    repeat_prob: float = 0.02
    seed: int = 0


def perturb_inertials(P, pert: Perturbation = Perturbation()) -> np.ndarray:
    """(n, 10) true link parameters: the prior ``P`` (n, 10, link frames) changed by ``pert`` (module docstring)."""
    from scipy.spatial.transform import Rotation

    from jaxclutter.dynamics import inertial_from_com, inertial_to_com

    rng = np.random.default_rng(pert.seed)
    out = []
    for p in np.asarray(P, float):
        m, c, I_c = inertial_to_com(p)
        m2 = m * (1.0 + rng.uniform(-pert.mass, pert.mass))
        d = rng.normal(size=3)
        c2 = c + pert.com_shift_m * d / np.linalg.norm(d)
        lam, V = np.linalg.eigh(0.5 * (I_c + I_c.T))
        lam = np.maximum(lam, 1e-8) * (1.0 + rng.uniform(-pert.inertia, pert.inertia, 3))
        for _ in range(50):  # triangle inequality: each principal moment at most the sum of the others
            big = int(np.argmax(lam))
            if lam[big] <= lam.sum() - lam[big]:
                break
            lam[big] = 0.99 * (lam.sum() - lam[big])
        ax = rng.normal(size=3)
        R = Rotation.from_rotvec(np.deg2rad(rng.uniform(0.0, pert.rot_deg)) * ax / np.linalg.norm(ax)).as_matrix() @ V
        out.append(inertial_from_com(m2, c2, R @ np.diag(lam) @ R.T))
    return np.stack(out)


def chain_names(robot) -> tuple[list[str], list[str]]:
    """(joint names, child-link / body names) of the chain in the file: the model's own names, or those
    of :func:`jaxclutter.urdf.to_urdf` (``joint_i``, ``link_i``) for a model without names."""
    n = robot.n
    joints = list(getattr(robot, "joint_names", ()) or ()) or [f"joint_{i + 1}" for i in range(n)]
    links = list(getattr(robot, "link_names", ()) or ())[1:] or [f"link_{i + 1}" for i in range(n)]
    return joints, links


def _spec(text: str):
    import mujoco

    try:
        spec = mujoco.MjSpec.from_string(text)
    except Exception as err:  # noqa: BLE001 - MuJoCo's parser errors, one line
        raise ValueError(f"MuJoCo cannot read the model: {str(err).strip().splitlines()[0]}") from None
    for g in list(spec.geoms):
        if g.type == mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(g)
    for mesh in list(spec.meshes):
        spec.delete(mesh)
    return spec


def _welded_to_chain(spec, chain_bodies: list[str]) -> dict[str, int]:
    """Body name -> chain link index of every body at or below a chain body (nearest chain ancestor)."""
    idx = {b: i for i, b in enumerate(chain_bodies)}
    out = {}
    for body in spec.bodies:
        b, owner = body, None
        while b is not None and b.name != "world":
            if b.name in idx:
                owner = idx[b.name]
                break
            b = b.parent
        if owner is not None:
            out[body.name] = owner
    return out


def body_from_link(robot, text: str) -> np.ndarray:
    """(n, 4, 4) ``T_body_link``: pose of our link frame i in MuJoCo's body frame of chain link i (constant)."""
    model, data, _ = _compiled(text, robot)
    return _body_from_link(robot, model, data)


def _body_poses(model, data, q, jidx, bidx) -> np.ndarray:
    import mujoco

    data.qpos[:] = 0.0
    data.qpos[jidx] = q
    mujoco.mj_kinematics(model, data)
    T = np.tile(np.eye(4), (len(bidx), 1, 1))
    T[:, :3, :3] = data.xmat[bidx].reshape(-1, 3, 3)
    T[:, :3, 3] = data.xpos[bidx]
    return T


def _prepared_spec(text: str, robot):
    """The file as an ``MjSpec``: mesh geoms dropped, joints off the chain and equalities deleted
    (welded), contacts and joint limits disabled."""
    import mujoco

    spec = _spec(text)
    jn, _ = chain_names(robot)
    for j in list(spec.joints):
        if j.name not in jn:
            spec.delete(j)
    for e in list(spec.equalities):
        spec.delete(e)
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_LIMIT)
    return spec


def _compiled(text: str, robot):
    """(model, data, (qpos index per chain joint, body id per chain link)) of the file, welded to the chain."""
    import mujoco

    jn, _ = chain_names(robot)
    model = _prepared_spec(text, robot).compile()
    missing = [name for name in jn if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) < 0]
    if missing or model.nv != robot.n:
        raise ValueError(f"the MuJoCo model lacks chain joint(s) {missing} (it has {model.nv} degrees of freedom, "
                         f"the chain {robot.n})")
    jidx = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)] for name in jn]
    bidx = [model.jnt_bodyid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)] for name in jn]
    return model, mujoco.MjData(model), (np.asarray(jidx), np.asarray(bidx))


def _body_from_link(robot, model, data) -> np.ndarray:
    from jaxclutter.identification.arm import chain_poses

    jidx, bidx = _compiled_indices(model, robot)
    q0 = np.zeros(robot.n)
    Tb = _body_poses(model, data, q0, jidx, bidx)
    _, L, _ = chain_poses(robot, q0)
    return np.stack([np.linalg.inv(B) @ Li for B, Li in zip(Tb, L)])


def _compiled_indices(model, robot):
    import mujoco

    jn, _ = chain_names(robot)
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in jn]
    return np.asarray([model.jnt_qposadr[i] for i in ids]), np.asarray([model.jnt_bodyid[i] for i in ids])


def frame_mismatch(robot, text: str, q_batch) -> float:
    """Largest entry of ``T_world_body(q) T_body_link - T_world_link(q)`` over configurations (B, n) and
    links: 0 up to rounding when MuJoCo and our model read the same frames."""
    from jaxclutter.identification.arm import chain_poses

    model, data, (jidx, bidx) = _compiled(text, robot)
    X = _body_from_link(robot, model, data)
    worst = 0.0
    for q in np.asarray(q_batch, float):
        Tb = _body_poses(model, data, q, jidx, bidx)
        _, L, _ = chain_poses(robot, q)
        worst = max(worst, float(np.max(np.abs(Tb @ X - np.stack(L)))))
    return worst


def mujoco_model(robot, text: str, inertial, joint_dyn: JointDynamics, dt: float = 1e-3):
    """The compiled MuJoCo model of the true arm (module docstring).

    Args:
      robot: our model of the arm (names, frames). text: the URDF or MJCF it was read from.
      inertial: (n, 10) true link parameters in our link frames. joint_dyn: MuJoCo's joint dynamics.
      dt: time step [s].

    Returns:
      (model, (qpos index (n,), body id (n,)) of the chain joints / links).
    """
    import mujoco

    from jaxclutter.dynamics import inertial_to_com, transform_inertial

    model0, data0, _ = _compiled(text, robot)
    X = _body_from_link(robot, model0, data0)
    spec = _prepared_spec(text, robot)
    jn, _ = chain_names(robot)
    spec.option.timestep = dt
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    jbody = {}
    for body in spec.bodies:
        for j in body.joints:
            if j.name in jn:
                i = jn.index(j.name)
                j.armature = float(joint_dyn.armature[i])
                j.damping = [float(joint_dyn.damping[i]), 0.0, 0.0]  # MuJoCo 3.17: damping polynomial, linear term first
                j.frictionloss = float(joint_dyn.frictionloss[i])
                jbody[body.name] = i
    owner = _welded_to_chain(spec, list(jbody))
    P = np.asarray(inertial, float)
    for body in spec.bodies:
        if body.name not in owner:
            continue
        body.explicitinertial = True
        body.iquat = np.array([1.0, 0.0, 0.0, 0.0])
        body.inertia = np.zeros(3)
        if body.name in jbody:
            i = jbody[body.name]
            m, c, I_c = inertial_to_com(transform_inertial(P[i], X[i]))
            body.mass, body.ipos = m, c
            body.fullinertia = [I_c[0, 0], I_c[1, 1], I_c[2, 2], I_c[0, 1], I_c[0, 2], I_c[1, 2]]
        else:  # welded to a chain link whose true inertial already holds it
            body.mass, body.ipos, body.fullinertia = 0.0, np.zeros(3), np.full(6, np.nan)  # nan: not given
    model = spec.compile()
    return model, _compiled_indices(model, robot)


def simulate(model, idx, traj, duration_s: float, cfg: SimConfig = SimConfig(), source: str = "MuJoCo") -> Recording:
    """A logged run of the MuJoCo arm following ``traj`` (module docstring).

    Args:
      model: :func:`mujoco_model`'s model; idx: its (qpos index, body id) of the chain.
      traj: a :class:`~jaxclutter.identification.trajectories.FourierTrajectory`. duration_s: [s].
      cfg: simulation and logging settings.

    Returns:
      :class:`~jaxclutter.identification.recordings.Recording` of the logged rows: stamps ``t``,
      measured q (noisy) and applied joint torques (noisy); no rates (they are left to the preprocessing).
    """
    import mujoco

    from jaxclutter.identification.trajectories import evaluate

    jidx, _ = idx
    n = jidx.size
    if model.nv != n:
        raise ValueError(f"model has {model.nv} degrees of freedom, the chain {n}")
    steps = int(round(duration_s / model.opt.timestep))
    t = np.arange(steps) * model.opt.timestep
    qd_, vd_, ad_ = evaluate(traj, t)
    inv = mujoco.MjData(model)
    ff = np.zeros((steps, n))
    for k in range(steps):
        inv.qpos[jidx], inv.qvel[:], inv.qacc[:] = qd_[k], vd_[k], ad_[k]
        mujoco.mj_inverse(model, inv)
        ff[k] = inv.qfrc_inverse
    data = mujoco.MjData(model)
    data.qpos[jidx], data.qvel[:] = qd_[0], vd_[0]
    mujoco.mj_forward(model, data)
    Mfull = np.zeros((n, n))
    mujoco.mj_fullM(model, data, Mfull)
    w = 2 * np.pi * cfg.bandwidth_hz
    kp, kd = np.diag(Mfull) * w * w, np.diag(Mfull) * 2.0 * w
    log_q, log_tau, log_t = [], [], []
    for k in range(steps):
        tau = ff[k] + kp * (qd_[k] - data.qpos[jidx]) + kd * (vd_[k] - data.qvel)
        data.qfrc_applied[:] = tau
        if k % cfg.log_every == 0:
            log_t.append(t[k])
            log_q.append(data.qpos[jidx].copy())
            log_tau.append(tau.copy())
        mujoco.mj_step(model, data)
    rng = np.random.default_rng(cfg.seed)
    tl, ql, taul = np.asarray(log_t), np.asarray(log_q), np.asarray(log_tau)
    ql = ql + cfg.position_noise_std * rng.standard_normal(ql.shape)
    taul = taul + cfg.torque_noise_std * rng.standard_normal(taul.shape)
    keep = rng.uniform(size=tl.size) >= cfg.drop_prob
    keep[0] = True
    tl, ql, taul = tl[keep], ql[keep], taul[keep]
    rep = np.nonzero(rng.uniform(size=tl.size) < cfg.repeat_prob)[0]
    for k in rep[rep > 0]:
        ql[k], taul[k] = ql[k - 1], taul[k - 1]
    h = model.opt.timestep * cfg.log_every
    jit = min(cfg.stamp_jitter_s, 0.45 * h)
    tl = tl + rng.uniform(-jit, jit, size=tl.size)
    return Recording(tl, ql, taul, source=source)


def true_robot(inertial, joint_dyn: JointDynamics, cfg: SimConfig) -> TrueRobot:
    """The MuJoCo arm as a :class:`~jaxclutter.identification.simulate.TrueRobot` (links in our frames;
    viscous = damping, Coulomb = frictionloss with no tanh width, no offset, armature)."""
    n = np.asarray(inertial).shape[0]
    return TrueRobot(np.asarray(inertial, float), np.asarray(joint_dyn.damping, float),
                     np.asarray(joint_dyn.frictionloss, float), float("nan"), np.zeros(n),
                     np.full(n, cfg.torque_noise_std), cfg.position_noise_std, np.asarray(joint_dyn.armature, float))


def random_trajectory(robot, seed: int, period_s: float = 10.0, harmonics: int = 5):
    """A random finite Fourier trajectory (``period_s``, ``harmonics``) fitted into the robot's joint
    range and speed ratings (:func:`~jaxclutter.identification.trajectories.fit_to_limits`)."""
    from jaxclutter.identification import trajectories as tj

    rng = np.random.default_rng(seed)
    qd_max, _ = tj.joint_rate_limits(robot)
    lo, hi = tj.position_range(robot)
    n = robot.n
    decay = 1.0 / np.arange(1, harmonics + 1)
    raw = tj.FourierTrajectory(rng.normal(size=(n, harmonics)) * decay, rng.normal(size=(n, harmonics)) * decay,
                               0.5 * (lo + hi), 2 * np.pi / period_s)
    return tj.fit_to_limits(raw, robot.lower, robot.upper, qd_max)


def write_simulated_recordings(robot, text: str, out_dir, durations_s=(30.0, 15.0), pert: Perturbation = Perturbation(),
                               joint_dyn: JointDynamics | None = None, cfg: SimConfig = SimConfig(),
                               traj_seeds=(1, 2)) -> dict:
    """Simulates the true arm on one trajectory per duration and writes, into ``out_dir``:
    ``rec_<k>.csv`` (k = 0, 1, ...: ``t`` and joint columns named after the model's joints where it has
    names) and ``truth.json`` (``truth``: :meth:`TrueRobot.to_json`; ``perturbation``,
    ``joint_dynamics``, ``sim``: the stated amounts; ``trajectories``).

    Returns:
      ``{"recordings": [paths], "truth": path, "truth_robot": TrueRobot}``.
    """
    import json
    from pathlib import Path

    from jaxclutter.identification.recordings import save_recording
    from jaxclutter.utils.io import atomic_write_text

    out = Path(out_dir)
    joint_dyn = joint_dyn or JointDynamics.typical(robot.n)
    P = perturb_inertials(np.asarray(robot.inertial, float), pert)
    model, idx = mujoco_model(robot, text, P, joint_dyn, cfg.dt)
    names = list(getattr(robot, "joint_names", ()) or ()) or None
    paths, trajs = [], []
    for k, (dur, seed) in enumerate(zip(durations_s, traj_seeds)):
        traj = random_trajectory(robot, seed)
        rec = simulate(model, idx, traj, dur, dataclasses.replace(cfg, seed=cfg.seed + 1000 * (k + 1)),
                       source=f"MuJoCo recording {k}")
        paths.append(save_recording(out / f"rec_{k}.csv", rec, joint_names=names))
        trajs.append(traj.to_json())
    truth = true_robot(P, joint_dyn, cfg)
    doc = {"truth": truth.to_json(), "perturbation": dataclasses.asdict(pert),
           "joint_dynamics": {k: np.asarray(v, float).tolist() for k, v in dataclasses.asdict(joint_dyn).items()},
           "sim": dataclasses.asdict(cfg), "trajectories": trajs, "durations_s": list(durations_s),
           "notes": "MuJoCo forward simulation (mj_step) of the arm's file with the perturbed inertials and the joint "
                    "dynamics above, tracking each trajectory with mj_inverse feed-forward plus PD; logged q and applied "
                    "joint torques with noise, jittered stamps, dropped and repeated rows (sim)."}
    tpath = atomic_write_text(out / "truth.json", json.dumps(doc, indent=1))
    return {"recordings": paths, "truth": tpath, "truth_robot": truth}
