"""The identification chapter's settings: one frozen dataclass for the CLI, ``reproduce`` and the Python API.

``IdentificationConfig()`` is the full run (the thesis's choice: trajectory 4 identifies, trajectory 3
validates, every method, 300 s per simulated trajectory, M(q) > 0 on 10,000 configurations).
``IdentificationConfig.quick()`` is the same run on 60 s trajectories (6,000 samples each instead of
30,000); nothing else changes, so the quick and full runs differ only by the amount of data. Both
``jaxclutter identification --quick`` (alias ``identify``) and ``jaxclutter reproduce --quick`` use it.
"""

from __future__ import annotations

import dataclasses

from jaxclutter.dynamics.friction import JOINT_TERMS, check_terms
from jaxclutter.identification import methods as M
from jaxclutter.identification.model import COULOMB_WIDTH

LOGCHOL = "CLS-3-LC"
ALL_METHODS = (*M.METHODS, LOGCHOL)
ROBOTS = ("jaco2",)
N_TRAJECTORIES = 5
# Length of each simulated recording of the quick run [s] (the full run: the dataclass default).
QUICK_DURATION_S = 60.0


@dataclasses.dataclass(frozen=True)
class IdentificationConfig:
    """Settings of one identification run (defaults: the full run, module docstring).

    Attributes:
      robot: built-in robot model name (:data:`ROBOTS`; ignored when ``urdf`` is given).
      urdf: a URDF file of the arm to identify (its inertials are the CAD prior); needs ``data``.
      base_link, tip_link: the URDF links the chain runs between (None: the file's root / single tip).
      data: a user recording to identify on (CSV/NPZ, :mod:`~jaxclutter.identification.recordings`);
        None: the simulated robot on the stored exciting trajectories.
      val_data: a user recording to validate on (None: ``data`` itself).
      id_traj, val_traj: 1-based stored trajectories that identify / validate (simulated data).
      methods: subset of :data:`ALL_METHODS`. solver: "clarabel" or "scs".
      duration_s: length of each simulated recording [s] (300 s = 30,000 samples at 100 Hz).
      fs: simulated sampling rate [Hz]. cutoff_hz: Butterworth cut-off [Hz] (None: no filter).
      n_pd: configurations of the M(q) > 0 test. cross: all 5 x 5 id/val pairs (simulated data).
      seed: noise and sampling seed. convention: joint convention of user files ("dh" / "kinova").
      lc_steps: L-BFGS steps of the log-Cholesky CLS-3. figures: draw the figures.
      cache_dir: regressor cache (None: ``out/cache``). reg: regularisation weights.
      joint_terms: joint-side terms identified with the links (subset of
        :data:`~jaxclutter.dynamics.friction.JOINT_TERMS`); None: the robot's default
        (:meth:`model_terms`: none for the built-in Jaco2, whose thesis model is link-side only; all
        four for a URDF arm).
      coulomb_width: smooth-sign width of the Coulomb term, ``tanh(qd / coulomb_width)`` [rad/s].
      truth: a ``truth.json`` of a simulated recording (its true parameters), for the error to the truth.
    """

    robot: str = "jaco2"
    data: str | None = None
    val_data: str | None = None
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
    urdf: str | None = None
    base_link: str | None = None
    tip_link: str | None = None
    joint_terms: tuple[str, ...] | None = None
    coulomb_width: float = COULOMB_WIDTH
    truth: str | None = None

    @classmethod
    def quick(cls, **overrides) -> "IdentificationConfig":
        """The quick run: 60 s simulated trajectories, everything else as the full run (then ``overrides``)."""
        return dataclasses.replace(cls(duration_s=QUICK_DURATION_S), **overrides)

    @property
    def simulated(self) -> bool:
        """True when the data come from the simulated robot (no ``data`` file)."""
        return self.data is None

    def model_terms(self) -> tuple[str, ...]:
        """The joint-side terms of the model: ``joint_terms``, or the robot's default (attribute docs)."""
        if self.joint_terms is not None:
            return check_terms(self.joint_terms)
        return JOINT_TERMS if self.urdf is not None else ()

    def check(self) -> None:
        """Raises ``ValueError`` naming the first bad field."""
        if self.urdf is None and self.robot not in ROBOTS:
            raise ValueError(f"robot must be one of {ROBOTS}, got {self.robot!r}")
        if self.urdf is not None and self.data is None:
            raise ValueError("urdf needs data (a recording of that arm to identify on)")
        if self.urdf is None and (self.base_link or self.tip_link):
            raise ValueError("base_link and tip_link pick a chain of a URDF: give urdf too")
        if self.truth is not None and self.data is None:
            raise ValueError("truth belongs to a recording: give data too (simulated runs know their truth)")
        self.model_terms()
        if not self.coulomb_width > 0:
            raise ValueError(f"coulomb_width must be > 0 [rad/s], got {self.coulomb_width}")
        for name in ("id_traj", "val_traj"):
            k = getattr(self, name)
            if not 1 <= k <= N_TRAJECTORIES:
                raise ValueError(f"{name} must be in 1..{N_TRAJECTORIES}, got {k}")
        bad = [m for m in self.methods if m not in ALL_METHODS]
        if bad or not self.methods:
            raise ValueError(f"methods must be a non-empty subset of {ALL_METHODS}, got {list(self.methods)}")
        if self.solver not in M.SOLVERS:
            raise ValueError(f"solver must be one of {M.SOLVERS}, got {self.solver!r}")
        if self.val_data is not None and self.data is None:
            raise ValueError("val_data needs data (a recording to identify on); simulated runs validate on "
                             "val_traj")
        if not self.duration_s > 0 or not self.fs > 0:
            raise ValueError(f"duration_s and fs must be positive, got {self.duration_s}, {self.fs}")
        if self.n_pd < 1 or self.lc_steps < 1:
            raise ValueError(f"n_pd and lc_steps must be at least 1, got {self.n_pd}, {self.lc_steps}")

    def to_json(self) -> dict:
        """The settings as JSON values (``methods`` a list, ``reg`` a dict)."""
        d = dataclasses.asdict(self)
        d["methods"] = list(self.methods)
        d["joint_terms"] = list(self.model_terms())
        return d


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
