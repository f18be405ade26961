"""The simulated stand-in for a real Jaco2 recording (there is no arm here; see the module's data file).

Host-side at the edge: the arm is assumed to track a :class:`FourierTrajectory` exactly; the joint
torques are those of the "true" robot (:func:`jaco2_truth`: rigid bodies differing from the URDF
prior, plus link-side viscous and Coulomb friction and a torque-sensor offset the rigid-body model
does not have), sampled at ``fs`` with Gaussian sensor noise on q and tau. Only q and tau are
"measured"; qd and qdd are left to :func:`jaxclutter.identification.recordings.preprocess`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxclutter.identification.geometry import jaco2_true_inertial_dh
from jaxclutter.identification.recordings import Recording
from jaxclutter.identification.trajectories import FourierTrajectory, evaluate
from jaxclutter.identification.validation import predicted_torques
from jaxclutter.utils.data import read_json


@dataclasses.dataclass(frozen=True)
class TrueRobot:
    """What the simulated arm really is.

    Attributes:
      inertial: (n, 10) rigid-body parameters in the model's link frames. viscous: (n,) [N m s/rad].
      coulomb: (n,) [N m]; coulomb_width: tanh smoothing [rad/s] (nan: not a tanh, e.g. MuJoCo's
        dry friction). sensor_offset: (n,) [N m]. torque_noise_std: (n,) [N m]. position_noise_std: [rad].
      armature: (n,) rotor inertias [kg m^2] (None: none).
    """

    inertial: np.ndarray
    viscous: np.ndarray
    coulomb: np.ndarray
    coulomb_width: float
    sensor_offset: np.ndarray
    torque_noise_std: np.ndarray
    position_noise_std: float
    armature: np.ndarray | None = None

    def ideal(self) -> "TrueRobot":
        """The same rigid bodies without friction, offset or noise (known-answer tests)."""
        z = np.zeros_like(self.viscous)
        return TrueRobot(self.inertial, z, z, self.coulomb_width, z, z, 0.0)

    def joint_vector(self, terms) -> np.ndarray:
        """(n, k) the true joint-side parameters of ``terms`` (:mod:`jaxclutter.dynamics.friction`
        order): viscous, Coulomb, the sensor offset, the rotor inertia (0 where the arm has none)."""
        from jaxclutter.dynamics.friction import check_terms

        n = self.inertial.shape[0]
        vals = {"viscous": self.viscous, "coulomb": self.coulomb, "offset": self.sensor_offset,
                "armature": np.zeros(n) if self.armature is None else self.armature}
        cols = [np.asarray(vals[t], float) for t in check_terms(terms)]
        return np.stack(cols, axis=1) if cols else np.zeros((n, 0))

    def to_json(self) -> dict:
        """The truth as JSON values (:func:`truth_from_json` reads it back)."""
        f = lambda x: None if x is None else np.asarray(x, float).tolist()  # noqa: E731
        return {"inertial": f(self.inertial), "viscous": f(self.viscous), "coulomb": f(self.coulomb),
                "coulomb_width": None if not np.isfinite(self.coulomb_width) else float(self.coulomb_width),
                "sensor_offset": f(self.sensor_offset), "torque_noise_std": f(self.torque_noise_std),
                "position_noise_std": float(self.position_noise_std), "armature": f(self.armature)}


def truth_from_json(d: dict, n: int, source: str = "truth") -> TrueRobot:
    """A :class:`TrueRobot` from :meth:`TrueRobot.to_json` values (ValueError naming ``source`` and the field)."""
    def arr(key, shape, default=None):
        if d.get(key) is None:
            if default is None:
                raise ValueError(f"{source}: missing field {key!r}")
            return default
        a = np.asarray(d[key], float)
        if a.shape != shape or not np.all(np.isfinite(a)):
            raise ValueError(f"{source}: {key} must be finite with shape {shape}, got {a.shape}")
        return a

    z = np.zeros(n)
    width = d.get("coulomb_width")
    return TrueRobot(arr("inertial", (n, 10)), arr("viscous", (n,), z), arr("coulomb", (n,), z),
                     float("nan") if width is None else float(width), arr("sensor_offset", (n,), z),
                     arr("torque_noise_std", (n,), z), float(d.get("position_noise_std") or 0.0),
                     arr("armature", (n,), z))


def jaco2_truth() -> TrueRobot:
    """The documented "true" Jaco2 of ``data/identification/jaco2.json`` (``simulated_truth``)."""
    st = read_json("identification", "jaco2.json")["simulated_truth"]
    f = lambda k: np.asarray(st[k], float)  # noqa: E731
    return TrueRobot(jaco2_true_inertial_dh(), f("viscous"), f("coulomb"), float(st["coulomb_width"]),
                     f("sensor_offset"), f("torque_noise_std"), float(st["position_noise_std"]))


def true_torques(robot, truth: TrueRobot, q, qd, qdd) -> np.ndarray:
    """(T, n) noise-free sensor torques of the true arm: rigid bodies + friction + offset [N m]."""
    tau = predicted_torques(robot, truth.inertial, q, qd, qdd)
    friction = truth.viscous * qd + truth.coulomb * np.tanh(qd / truth.coulomb_width)
    return tau + friction + truth.sensor_offset


def simulate_recording(robot, truth: TrueRobot, traj: FourierTrajectory, duration_s: float, seed: int,
             fs: float = 100.0, exact_rates: bool = False) -> Recording:
    """A "measured" recording of the true arm following ``traj``.

    Args:
      robot: concrete float64 robot model (kinematics). truth: the true arm. traj: the trajectory.
      duration_s: length [s]. seed: NumPy seed of the sensor noise. fs: sampling rate [Hz].
      exact_rates: also hand back the exact qd, qdd (known-answer tests; a real arm has none).

    Returns:
      :class:`Recording` with noisy q and tau (and exact qd, qdd if asked).
    """
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration_s * fs))) / fs
    q, qd, qdd = evaluate(traj, t)
    tau = true_torques(robot, truth, q, qd, qdd)
    q_meas = q + truth.position_noise_std * rng.standard_normal(q.shape)
    tau_meas = tau + truth.torque_noise_std * rng.standard_normal(tau.shape)
    return Recording(t, q_meas, tau_meas, qd if exact_rates else None, qdd if exact_rates else None,
                     source=f"simulated (seed {seed})")
