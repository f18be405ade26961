"""The identification chapter (thesis 2.1.5-2.1.10, ch. 7) as one run: :func:`run` and :func:`reproduce`.

:func:`run` takes an :class:`~jaxclutter.identification.config.IdentificationConfig` (the simulated
robot on the five stored exciting trajectories, or a user's recording) and writes into ``out``:

* ``params/<METHOD>.json``: ``frame`` ("DH" for the built-in Jaco2, the URDF child-link frames for a
  URDF arm), ``order`` (the 10 names of pi_i), ``inertial`` (n x 10, all but ULS), ``base`` (names,
  values, std), ``joint_terms`` (terms, Coulomb width, values n x k), ``joint_names``;
* ``predictions/<METHOD>_val.csv``: the torques each method predicts on the validation recording,
  header ``t,tau1..taun``, one row per input row the preprocessing kept (its time stamp ``t``), so
  anyone can score them against the recording;
* ``metrics.json``: ``{"machine", "config", "methods": {M: {id_error_rel, val_error_rel,
  val_joint_error_rel, pd_fraction, constraints (per link), constraints_ok, solve_s,
  param_error_to_truth (simulated only), ...}}, "cross": ..., "trajectories": ...}``;
* ``tables.md`` (every table), ``figures/*.png`` and the report page ``report.md`` / ``report.html``
  (:mod:`~jaxclutter.identification.report`);
* ``cache/`` (the regressor cache, unless ``config.cache_dir`` names another folder).

:func:`reproduce` is the chapter of ``jaxclutter reproduce``: :func:`run` with
``IdentificationConfig.quick()`` or ``IdentificationConfig()`` (:func:`reproduce_config`), the same
configs as ``jaxclutter identification [--quick]``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from jaxclutter.identification import methods as M
from jaxclutter.identification import report
from jaxclutter.identification import toolbox as tb
from jaxclutter.identification.config import IdentificationConfig
from jaxclutter.utils.io import atomic_write_json, atomic_write_text
from jaxclutter.utils.report import Progress, silent, write_metrics, write_report

TITLE = "Dynamic identification (thesis 2.1.5-2.1.10, ch. 7)"


def run(config: IdentificationConfig, out: str | Path, progress: Progress = silent,
        setup: tb.Setup | None = None) -> dict:
    """Runs the workflow (module docstring) and writes its outputs into ``out``.

    Args:
      config: the run's settings. out: output folder. progress: ``progress(stage, done, total)``.
      setup: reuse a :class:`~jaxclutter.identification.toolbox.Setup` (default: ``make_setup(config)``).

    Returns:
      the metrics (as written to ``out/metrics.json``).

    Raises:
      ValueError / FileNotFoundError: bad settings or files (naming them).
    """
    config.check()
    out = Path(out)
    setup = setup or tb.make_setup(config)
    bp = setup.bp
    data = tb.load_data(setup, config, progress)
    lss, built = tb.build_factors(setup, data, Path(config.cache_dir) if config.cache_dir else out / "cache", progress)

    cross_ids = list(range(len(data.sets))) if (config.simulated and config.cross) else [data.i_id]
    results = {k: tb.estimate_all(lss[k], setup, config, progress=progress, tag=f"solve on {data.names[k]}")
               for k in cross_ids}
    main = results[data.i_id]

    q_pd = tb.configurations(setup, config)
    truth = data.truth
    metrics: dict = {"data": "simulated" if config.simulated else str(config.data),
                     "validation_data": "simulated" if config.simulated else str(config.val_data or config.data),
                     "id_set": data.names[data.i_id], "val_set": data.names[data.i_val], "solver": config.solver,
                     "n_b": int(bp.n_b), "n_combinations": int(bp.n_combinations), "methods": {}, "cross": {},
                     "trajectories": tb.trajectory_stats(data, lss, setup), "config": config.to_json(),
                     "cache_built": built}
    evals: dict[str, tb.Evaluation] = {}
    estimates: dict[str, M.Estimate] = {}
    for k, (m, e) in enumerate(main.items()):
        if isinstance(e, M.SolveError):
            metrics["methods"][m] = tb.failed_row(e)
        else:
            ev = tb.evaluate(e, setup, lss[data.i_id], lss[data.i_val], data.sets[data.i_val], q_pd, truth)
            evals[m], estimates[m] = ev, e
            metrics["methods"][m] = ev.row
            atomic_write_json(out / "params" / f"{m}.json", tb.param_json(e, setup, ev.std))
            write_predictions(out / "predictions" / f"{m}_val.csv", data.sets[data.i_val].t, ev.tau_val)
        progress("validate", k + 1, len(main))
    metrics["model"] = {"joint_terms": list(setup.joint.terms), "coulomb_width": setup.joint.width,
                        "frame": setup.frame, "joint_names": list(setup.joint_names), "regions": list(setup.notes),
                        "merged_joint_terms": list(getattr(bp, "merged", []))}
    pib_true = None
    if truth is not None:
        pib_true = tb.truth_pi_b(setup, truth)
        metrics["truth"] = {"total_mass": float(truth.inertial[:, 0].sum()), "masses": truth.inertial[:, 0].tolist(),
                            "cad_total_mass": float(setup.prior.pi_cad[:, 0].sum())}
    if len(cross_ids) > 1:
        metrics["cross"] = tb.cross_table(results, lss, setup, config.methods)
        metrics["cross_summary"] = tb.cross_summary(metrics["cross"])
        metrics["cross_solve_s"] = {m: [None if isinstance(results[k][m], M.SolveError) else results[k][m].solve_s
                                        for k in cross_ids] for m in config.methods}
    metrics["failed"] = [m for m, e in main.items() if isinstance(e, M.SolveError)]

    t0 = time.perf_counter()
    stds = {m: ev.std for m, ev in evals.items()}
    atomic_write_text(out / "tables.md", report.tables_markdown(metrics, bp.labels, estimates, stds, pib_true))
    figs = report.figures(out / "figures", data, evals, config) if config.figures else {}
    metrics["figures"] = [f"figures/{f}" for f in figs.values()]  # relative to out
    page = report.page_markdown(metrics, figs, report.base_table(bp.labels, estimates, stds, pib_true))
    write_report(out, TITLE, page)
    metrics["report_s"] = time.perf_counter() - t0
    write_metrics(out / "metrics.json", {k: v for k, v in metrics.items() if k != "config"}, config=metrics["config"])
    return metrics


def write_predictions(path: Path, t: np.ndarray, tau_hat: np.ndarray) -> Path:
    """Writes ``t,tau1..taun`` rows (t (T,) [s], tau_hat (T, n) [N m]) atomically as CSV."""
    import io

    n = tau_hat.shape[1]
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack([t, tau_hat]), delimiter=",", fmt=["%.17g"] + ["%.10g"] * n,
               header=",".join(["t"] + [f"tau{j + 1}" for j in range(n)]), comments="")
    return atomic_write_text(path, buf.getvalue())


def reproduce_config(quick: bool) -> IdentificationConfig:
    """The config of ``jaxclutter reproduce [--quick]``: the same as ``jaxclutter identification [--quick]``."""
    return IdentificationConfig.quick() if quick else IdentificationConfig()


def reproduce(outdir: str | Path, quick: bool = True, progress: Progress = silent):
    """The chapter of ``jaxclutter reproduce``: :func:`run` on :func:`reproduce_config`, summarised.

    Returns:
      :class:`jaxclutter.reproduce.ChapterResult`.
    """
    from jaxclutter.reproduce import ChapterResult

    cfg = reproduce_config(quick)
    outdir = Path(outdir)
    m = run(cfg, outdir, progress)
    summary = [f"{k}: val error {100 * r['val_error_rel']:.2f} %, base error to truth {100 * r['param_error_to_truth']:.1f} %, "
               f"M(q) > 0 {100 * r['pd_fraction']:.0f} %" for k, r in m["methods"].items() if r.get("val_error_rel") is not None]
    figs = "\n".join(f"![{p}]({p})" for p in m["figures"] if "torques_CLS-3." in p or "mass_matrix" in p)
    md = (f"Simulated Jaco2 (there is no arm here): the URDF prior ({m['truth']['cad_total_mass']:.2f} kg) against a "
          f"documented 'true' arm of {m['truth']['total_mass']:.2f} kg with friction, a torque-sensor offset and "
          f"sensor noise; {cfg.duration_s:.0f} s per trajectory at 100 Hz, identification on {m['id_set']}, "
          f"validation on {m['val_set']}, solver {m['solver']}. The chapter's page holds every method's torques, "
          f"errors, constraint checks and M(q) test; all tables: [tables.md](tables.md).\n\n"
          f"{report.summary_table(m)}\n\n{report.trajectory_table(m)}\n\n{report.constraint_table(m)}\n\n{figs}\n")
    return ChapterResult(title=TITLE, markdown=md, summary=summary, metrics=m)
