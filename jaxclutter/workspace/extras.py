"""Beyond the thesis's planar study: the Jaco2, the margin network, the gain sweeps.

:func:`run_extras` runs, at the sizes of :class:`ExtrasConfig`:

* ``jaco2``: a labelled uniform Jaco2 dataset (timed: pairs/s), a classifier on it with validation and
  a uniform test set from their own seeds, maps of the :data:`~jaxclutter.workspace.jaco2.SLICES` for
  both :data:`~jaxclutter.workspace.jaco2.Q0_MAPS` (rollouts beside the network) and the Table 5.2
  analogue as volume fractions, with the union gain over the best single algorithm.
* ``margins``: planar3 margins (:mod:`~jaxclutter.workspace.margins`) of fresh training, validation
  and uniform test pairs; a 3-output network regressing them and an 8-class network of the same
  size, encoding, data and epochs; calibration and the class accuracy of both on the test pairs.
* ``gains``: Table 5.2 areas of the q0 = [pi/4, pi/3, pi/3] map as functions of the null-space gain
  k0 of F2 and of F3 and of the CLIK gain K (figures ``gains_*.png``), the setting of largest union
  gain and the thesis's 7.5 % beside it.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxclutter import learn, robots
from jaxclutter.parallel import map_batched
from jaxclutter.utils.report import Progress, figure, save_figure, silent
from jaxclutter.workspace import jaco2 as j2
from jaxclutter.workspace.dataset import features, sample_planar3_pairs
from jaxclutter.workspace.evaluation import Candidate, predict_u, report
from jaxclutter.workspace.labels import LabelConfig, classes_from_zeta, label_pairs, rollout_ok
from jaxclutter.workspace.maps import MAP_Q0, areas, grid_goals, plot_maps
from jaxclutter.workspace.margins import calibration, classes_from_margins, margin_loss, margin_pairs, plot_calibration
from jaxclutter.workspace.networks import Net, n_parameters

THESIS_UNION_GAIN = 1 / 0.93 - 1
"""The thesis's union gain over its best single algorithm (Table 5.2: union 1.00, F2 0.93): 7.5 %."""

K0_MANIPULABILITY_RANGE = (0.0, 0.3, 1.0, 3.0, 10.0, 30.0)
"""k0 of F2 swept (default 3): from no null-space motion to 10x the default."""
K0_JOINT_LIMITS_RANGE = (0.0, 15.0, 50.0, 150.0, 500.0, 1500.0)
"""k0 of F3 swept (default 150): from none to 10x the default."""
GAIN_RANGE = (2.5, 5.0, 10.0, 20.0, 40.0)
"""CLIK gain K [1/s] swept (default 10; K dt = 0.4 at the top, still below the deadbeat 1)."""


@dataclasses.dataclass(frozen=True)
class ExtrasConfig:
    """Sizes of the extras (0 / empty skips a part).

    Attributes:
      jaco2_pairs: uniform Jaco2 training pairs (the same count again is split into validation and test).
      jaco2_net: the Jaco2 classifier.
      jaco2_map: goals per side of each Jaco2 slice map. jaco2_volume_goals: Monte Carlo goals per q0.
      margin_pairs: planar3 training pairs of the margin comparison (a tenth as validation, as many as
        test). margin_net: hidden widths, encoding and epochs shared by both compared networks.
      gains_map: goals per side of the gain-sweep maps (0: no sweep).
    """

    jaco2_pairs: int = 1_000_000
    jaco2_net: Candidate = Candidate("jaco2", "kinematic_jaco2", (512, 512, 512), "adam", 2e-3, 30, 4096)
    jaco2_map: int = 200
    jaco2_volume_goals: int = 400_000
    margin_pairs: int = 2_000_000
    margin_net: Candidate = Candidate("margin", "segment", (256, 256, 256), "adam", 2e-3, 30, 4096)
    gains_map: int = 200

    @staticmethod
    def cpu() -> "ExtrasConfig":
        """Sizes for a 2-core CPU (minutes): 30k Jaco2 pairs, 100k margin pairs, 60 x 60 sweeps."""
        return ExtrasConfig(jaco2_pairs=30_000,
                            jaco2_net=Candidate("jaco2", "kinematic_jaco2", (128, 128, 128), epochs=10, batch_size=512),
                            jaco2_map=40, jaco2_volume_goals=20_000, margin_pairs=100_000,
                            margin_net=Candidate("margin", "segment", (128, 128, 128), epochs=10, batch_size=512),
                            gains_map=60)

    @staticmethod
    def smoke() -> "ExtrasConfig":
        """Seconds-scale sizes (CPU smoke test)."""
        return ExtrasConfig(jaco2_pairs=2_000, jaco2_net=Candidate("jaco2", "kinematic_jaco2", (16, 16, 16), epochs=1,
                                                                      batch_size=256),
                            jaco2_map=8, jaco2_volume_goals=500, margin_pairs=3_000,
                            margin_net=Candidate("margin", "segment", (16, 16, 16), epochs=1, batch_size=256),
                            gains_map=10)

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d["jaco2_net"], d["margin_net"] = self.jaco2_net.to_json(), self.margin_net.to_json()
        return d


def _timed_labels(q0, goal, cfg, robot, chunk=250_000) -> tuple[np.ndarray, float, float]:
    """(classes, seconds of a first call incl. compilation on 1 chunk, seconds of the labelling)."""
    t0 = time.perf_counter()
    label_pairs(q0[:min(len(q0), chunk)], goal[:min(len(q0), chunk)], cfg, robot=robot, chunk=chunk)
    t1 = time.perf_counter()
    c = label_pairs(q0, goal, cfg, robot=robot, chunk=chunk)
    return c, t1 - t0, time.perf_counter() - t1


def run_jaco2(cfg: ExtrasConfig, outdir: Path, say: Progress) -> dict[str, Any]:
    """The Jaco2 part of :func:`run_extras`."""
    robot, lcfg = robots.jaco2(), j2.jaco2_label_config()
    n = cfg.jaco2_pairs
    q0, goal = j2.sample_jaco2_pairs(np.random.default_rng([0, 70]), n, robot)
    classes, first_s, label_s = _timed_labels(q0, goal, lcfg, robot)
    say("jaco2 label", n, n)
    n_h = max(n // 10, 1)
    held = {}
    for name, off in (("val", 71), ("uniform", 72)):
        hq, hg = j2.sample_jaco2_pairs(np.random.default_rng([0, off]), n_h, robot)
        held[name] = {"q0": hq, "goal": hg, "classes": label_pairs(hq, hg, lcfg, robot=robot, chunk=250_000)}
    c = cfg.jaco2_net
    r = learn.fit(c.make_model, learn.ArrayData(features(q0, goal), classes - 1),
                  learn.ArrayData(features(held["val"]["q0"], held["val"]["goal"]), held["val"]["classes"] - 1),
                  c.train_config(), ckpt_dir=outdir / "eval" / "ckpt_jaco2", meta=c.to_json(),
                  progress=lambda h: say("train jaco2", h.epoch, c.epochs))
    model = r.best_model
    u = held["uniform"]
    rep = report(u["classes"], predict_u(model, features(u["q0"], u["goal"])))
    net = lambda Q, G: predict_u(model, features(Q, G))  # noqa: E731
    vols, maps, agree = {}, {}, {}
    for key, q in j2.Q0_MAPS.items():
        vols[f"{key} rollouts"] = j2.volume_fractions(q, cfg.jaco2_volume_goals, seed=1, config=lcfg, robot=robot,
                                                      chunk=250_000)
        vols[f"{key} network"] = j2.volume_fractions(q, cfg.jaco2_volume_goals, seed=1, label=net)
        panels = {}
        for sl in j2.SLICES:
            m = j2.label_slice(q, cfg.jaco2_map, sl, lcfg, robot, chunk=250_000)
            g = j2.slice_goals(cfg.jaco2_map, sl)
            mn = net(np.broadcast_to(np.asarray(q, np.float32), (len(g), 7)), g).reshape(m.shape)
            maps[f"{key}_{sl}_rollout"], maps[f"{key}_{sl}_network"] = m, mn
            agree[f"{key}_{sl}"] = float(np.mean(m == mn))
            panels[f"{key} {sl}: rollouts"] = m
            panels[f"{key} {sl}: network"] = mn
        plot_maps(panels, outdir / f"jaco2_maps_{key}.png", extent=j2.REACH)
        say(f"jaco2 maps {key}", 1, 1)
    return {"pairs": n, "labels_seconds": label_s, "first_call_seconds": first_s, "pairs_per_s": n / label_s,
            "class_counts": np.bincount(classes, minlength=9)[1:].tolist(),
            "dataset_areas": areas(classes), "uniform_test": rep, "network": c.to_json(),
            "train_seconds": r.seconds, "best_epoch": r.best_epoch, "volume_fractions": vols,
            "map_agreement": agree, "label_config": dataclasses.asdict(lcfg)}


def run_margins(cfg: ExtrasConfig, outdir: Path, say: Progress) -> dict[str, Any]:
    """The margin part of :func:`run_extras` (planar3)."""
    n = cfg.margin_pairs
    sets = {}
    for name, off, size in (("train", 80, n), ("val", 81, max(n // 10, 1)), ("test", 82, n)):
        q0, goal = sample_planar3_pairs(np.random.default_rng([0, off]), size)
        m = margin_pairs(q0, goal, chunk=250_000)
        sets[name] = {"u": features(q0, goal), "margins": m, "classes": classes_from_margins(m)}
        say(f"margins {name}", size, size)
    c = cfg.margin_net
    reg_cfg = dataclasses.replace(c.train_config(), loss=margin_loss, monitor="val_loss")
    reg = learn.fit(lambda rngs: Net(c.hidden, c.encoding, 3, rngs=rngs),
                    learn.ArrayData(sets["train"]["u"], sets["train"]["margins"]),
                    learn.ArrayData(sets["val"]["u"], sets["val"]["margins"]), reg_cfg,
                    progress=lambda h: say("train margins", h.epoch, c.epochs))
    cls = learn.fit(c.make_model, learn.ArrayData(sets["train"]["u"], sets["train"]["classes"] - 1),
                    learn.ArrayData(sets["val"]["u"], sets["val"]["classes"] - 1), c.train_config(),
                    progress=lambda h: say("train 8-class", h.epoch, c.epochs))
    te = sets["test"]
    pred_m = np.asarray(learn.predict(reg.best_model, te["u"]))
    cal = calibration(pred_m, te["margins"])
    plot_calibration(cal, outdir / "margins_calibration.png")
    return {"pairs": n, "network": c.to_json(), "parameters_regressor": n_parameters(reg.best_model),
            "parameters_classifier": n_parameters(cls.best_model),
            "calibration": cal, "margin_classes": report(te["classes"], classes_from_margins(pred_m)),
            "eight_class": report(te["classes"], predict_u(cls.best_model, te["u"])),
            "train_seconds": {"margins": reg.seconds, "eight_class": cls.seconds}}


@functools.lru_cache(maxsize=4)
def _sweep_labeler(horizon: int, w_min: float, dtype: Any):
    """Jitted planar3 labeller with the CLIK settings as *traced* arguments, so a whole gain sweep
    compiles once: (q0 (B, 3), goal (B, 2), cfgs (3 CLIKConfig)) -> (B,) classes."""
    robot = robots.planar3(dtype)

    def f(q, g, cfgs):
        return classes_from_zeta(jax.vmap(lambda qq, gg: rollout_ok(robot, qq, gg, cfgs, w_min))(q, g))

    return jax.jit(f)


def sweep_map(q0, n: int, config: LabelConfig) -> np.ndarray:
    """(n, n) classes of the planar goal grid for q0 (3,) under ``config`` (one compilation per horizon)."""
    goals = grid_goals(n)
    Q = np.broadcast_to(np.asarray(q0, np.float32), (len(goals), 3))
    cfgs = tuple(dataclasses.replace(c, **{f: jnp.float32(getattr(c, f)) for f in _TRACED})
                 for c in config.clik_configs())
    fn = functools.partial(_sweep_labeler(config.horizon, config.w_min, np.dtype(np.float32)), cfgs=cfgs)
    return map_batched(lambda q, g: fn(q, g), Q, goals, chunk=65_536).reshape(n, n)


_TRACED = ("dt", "gain", "gain_ori", "damping", "k0", "tol_pos", "tol_ori", "max_joint_step")


def run_gains(cfg: ExtrasConfig, outdir: Path, say: Progress) -> dict[str, Any]:
    """The gain sweeps of :func:`run_extras` (planar3, q0 = [pi/4, pi/3, pi/3])."""
    q0 = MAP_Q0["q0_pos"]
    base = LabelConfig()
    cell = (6.0 / cfg.gains_map) ** 2

    def sweep_areas(c: LabelConfig) -> dict:  # union_m2 too: a small union (low K) makes shares meaningless
        return areas(sweep_map(q0, cfg.gains_map, c), cell)
    sweeps = {"k0_manipulability": K0_MANIPULABILITY_RANGE, "k0_joint_limits": K0_JOINT_LIMITS_RANGE,
              "gain": GAIN_RANGE}
    out: dict[str, Any] = {"q0": list(q0), "map_size": cfg.gains_map, "sweeps": {}}
    best = None
    for field, values in sweeps.items():
        rows = []
        for v in values:
            a = sweep_areas(dataclasses.replace(base, **{field: v}))
            rows.append({"value": v, **a})
            if best is None or a["union_gain_over_best"] > best["union_gain_over_best"]:
                best = {"parameter": field, "value": v, **a}
        out["sweeps"][field] = rows
        say(f"gains {field}", len(values), len(values))
    # The two null-space gains jointly (the default K): the grid of both single sweeps.
    joint = []
    for k2 in K0_MANIPULABILITY_RANGE[1:]:
        for k3 in K0_JOINT_LIMITS_RANGE[1:]:
            a = sweep_areas(dataclasses.replace(base, k0_manipulability=k2, k0_joint_limits=k3))
            joint.append({"k0_manipulability": k2, "k0_joint_limits": k3, **a})
    say("gains joint", 1, 1)
    best_joint = max(joint, key=lambda r: r["union_gain_over_best"])
    out.update(joint=joint, best_single_sweep=best, best_joint=best_joint, thesis_union_gain=THESIS_UNION_GAIN,
               thesis_gain_reached=bool(max(best["union_gain_over_best"], best_joint["union_gain_over_best"])
                                        >= THESIS_UNION_GAIN))
    plot_gains(out, outdir)
    return out


def plot_gains(g: dict, outdir: Path) -> None:
    """One PNG per sweep: region areas (Table 5.2) and the union gain against the swept setting."""
    labels = {"k0_manipulability": "k0 of F2 (manipulability)", "k0_joint_limits": "k0 of F3 (joint limits)",
              "gain": "CLIK gain K [1/s]"}
    for field, rows in g["sweeps"].items():
        fig, (a, b) = figure(1, 2, figsize=(10, 3.6))
        x = [r["value"] for r in rows]
        for k, name in (("no_optimization", "F1"), ("manipulability", "F2"), ("joint_limits", "F3")):
            a.plot(x, [r[k] for r in rows], marker="o", label=name)
        b.plot(x, [100 * r["union_gain_over_best"] for r in rows], marker="o", color="k")
        b.axhline(100 * THESIS_UNION_GAIN, color="r", ls="--", label="thesis 7.5 %")
        for ax in (a, b):
            ax.set_xscale("symlog", linthresh=min(v for v in x if v > 0))
            ax.set_xlabel(labels[field])
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        a.set_ylabel("area / union area")
        b.set_ylabel("union gain over best single [%]")
        fig.tight_layout()
        save_figure(fig, Path(outdir) / f"gains_{field}.png")


def run_extras(cfg: ExtrasConfig, outdir: str | Path, progress: Progress = silent,
               planar_areas: dict | None = None) -> dict[str, Any]:
    """Runs the parts of :class:`ExtrasConfig` whose sizes are non-zero; returns their metrics.

    ``planar_areas``: the chapter's planar Table 5.2 rows, for the union-gain comparison of both robots.
    """
    outdir = Path(outdir)
    say = progress or silent
    out: dict[str, Any] = {}
    t = time.perf_counter()
    if cfg.jaco2_pairs:
        out["jaco2"] = run_jaco2(cfg, outdir, say)
    if cfg.margin_pairs:
        out["margins"] = run_margins(cfg, outdir, say)
    if cfg.gains_map:
        out["gains"] = run_gains(cfg, outdir, say)
    gains = {}
    if planar_areas:
        gains["planar3"] = {k: v["union_gain_over_best"] for k, v in planar_areas.items() if "rollouts" in k}
    if "jaco2" in out:
        gains["jaco2"] = {k: v["union_gain_over_best"] for k, v in out["jaco2"]["volume_fractions"].items()
                          if "rollouts" in k}
    out["union_gain_over_best"] = gains
    out["seconds"] = time.perf_counter() - t
    return out
