"""What a run shows: the tables (Tables 2.4-2.6 analogues), the figures (Figs. 2.4-2.10 analogues) and
the run's report page, the counterpart of the thesis's identification GUI (ch. 7).

The page (:func:`page_markdown`) holds, per method (CAD, ULS, CLS-1, CLS-2, CLS-3, the log-Cholesky
CLS-3), the measured vs predicted torques of every joint on the validation set, its errors (Eq. 2.59
overall and per joint, the base parameters' standard deviations of Eq. 2.60 in the base table), the
constraint checks per link (physical consistency, Eq. 2.45/2.47; the region constraints, Eq. 2.49,
2.50, 2.58) and the M(q) > 0 test on sampled configurations.

Host-side; tables through :func:`jaxclutter.utils.report.markdown_table`, figures through
:func:`~jaxclutter.utils.report.figure` / :func:`~jaxclutter.utils.report.save_figure`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxclutter.utils.report import figure, markdown_table, save_figure

# (key of check_constraints, column label, what it checks).
CHECKS = (("eq2_45", "Eq. (2.45)", "m > 0, C > 0 (min eig Z_i)"),
          ("eq2_47", "Eq. (2.47)", "physical consistency, triangle ineq. (min eig E_i)"),
          ("eq2_49", "Eq. (2.49)", "first moment in its box (slack)"),
          ("eq2_50", "Eq. (2.50)", "COM in the ellipsoid E_i (1 - level)"),
          ("eq2_58", "Eq. (2.58)", "mass inside the link ellipsoid S_i (tr(E_i Q_i))"))
# Length of the zoomed window of the time-history figures [s] (one period of the exciting trajectories).
WINDOW_S = 20.0


def _pct(x) -> str:
    return "failed" if x is None else f"{100 * x:.2f}"


def _ok(methods_row) -> bool:
    return methods_row.get("id_error_rel") is not None


def summary_table(metrics: dict) -> str:
    """Method | id / val error (Eq. 2.59, %) | M(q) > 0 | constraints | error to truth | solve time."""
    sim = any("param_error_to_truth" in r for r in metrics["methods"].values())
    header = ["method", "id varsigma_r [%]", "val varsigma_r [%]", "M(q) > 0", "constraints"]
    header += ["base error to truth [%]"] if sim else []
    header += ["solve [s]"]
    rows = []
    for m, r in metrics["methods"].items():
        if not _ok(r):
            rows.append([m, r["status"]] + [""] * (len(header) - 2))
            continue
        cons = "n/a" if r["constraints_ok"] is None else ("all" if r["constraints_ok"] else "violated")
        row = [m, _pct(r["id_error_rel"]), _pct(r["val_error_rel"]), f"{100 * r['pd_fraction']:.1f} %", cons]
        row += [_pct(r["param_error_to_truth"])] if sim else []
        rows.append(row + [f"{r['solve_s']:.3f}"])
    return markdown_table(header, rows)


def error_table(metrics: dict) -> str:
    """Eq. (2.59) on the identification and validation sets: varsigma [N m] and varsigma_r [%]."""
    header = ["method", f"id varsigma [N m] ({metrics['id_set']})", "id varsigma_r [%]",
              f"val varsigma [N m] ({metrics['val_set']})", "val varsigma_r [%]"]
    rows = [[m, f"{r['id_error']:.3g}", _pct(r["id_error_rel"]), f"{r['val_error']:.3g}", _pct(r["val_error_rel"])]
            if _ok(r) else [m, r["status"], "", "", ""] for m, r in metrics["methods"].items()]
    return markdown_table(header, rows)


def joint_error_table(metrics: dict) -> str:
    """Relative torque error of each joint on the validation set, ``||tau_j - tau_hat_j|| / ||tau_j||`` [%]."""
    n = next((len(r["val_joint_error_rel"]) for r in metrics["methods"].values() if _ok(r)), None)
    if n is None:
        return "No method produced an estimate."
    header = ["method"] + [f"joint {j + 1} [%]" for j in range(n)]
    rows = [[m] + ([_pct(x) for x in r["val_joint_error_rel"]] if _ok(r) else ["failed"] * n)
            for m, r in metrics["methods"].items()]
    return markdown_table(header, rows)


def mass_matrix_table(metrics: dict) -> str:
    """The M(q) > 0 test: share of the sampled configurations, smallest and median min eigenvalue."""
    n_pd = metrics["config"]["n_pd"]
    header = ["method", f"M(q) > 0 on {n_pd} q", "min eig M(q) [kg m^2]", "median min eig [kg m^2]"]
    rows = [[m, f"{100 * r['pd_fraction']:.1f} %", f"{r['min_eig_M']:.3g}", f"{r['median_min_eig_M']:.3g}"]
            if _ok(r) else [m, "failed", "", ""] for m, r in metrics["methods"].items()]
    return markdown_table(header, rows)


def constraint_table(metrics: dict) -> str:
    """Table 2.6 analogue: each constraint checked on each output (worst link's value in brackets)."""
    ms = list(metrics["methods"])
    rows = []
    for key, label, what in CHECKS:
        cells = []
        for m in ms:
            c = metrics["methods"][m].get("constraints")
            cells.append("n/a" if not c or key not in c else f"{'yes' if c[key]['ok'] else 'no'} ({c[key]['worst']:.2g})")
        rows.append([f"{label} {what}"] + cells)
    cells = []
    for m in ms:
        r = metrics["methods"][m]
        cells.append("failed" if r.get("pd_fraction") is None
                     else f"{100 * r['pd_fraction']:.1f} % (min eig {r['min_eig_M']:.2g})")
    rows.append([f"M(q) > 0 on {metrics['config']['n_pd']} samples"] + cells)
    return markdown_table(["constraint"] + ms, rows)


def link_constraint_table(row: dict) -> str:
    """One method's constraint checks link by link (value, and whether it passes); '' for ULS."""
    c = row.get("constraints")
    if not c:
        return ""
    keys = [k for k, _, _ in CHECKS if k in c]
    n = len(c[keys[0]]["per_link"])
    labels = {k: lab for k, lab, _ in CHECKS}
    rows = []
    for i in range(n):
        cells = []
        for k in keys:
            v = c[k]["per_link"][i]
            ok = v >= 0 if k == "eq2_49" else v > -1e-9
            cells.append(f"{v:.3g} {'yes' if ok else '**no**'}")
        rows.append([f"link {i + 1}"] + cells)
    return markdown_table(["link"] + [labels[k] for k in keys], rows)


def cross_tables(metrics: dict) -> str:
    """Table 2.5 analogue: varsigma_r [%] for every identification (row) / validation (column) pair."""
    out = []
    names = [t["name"] for t in metrics["trajectories"]]
    for m, table in metrics.get("cross", {}).items():
        body = markdown_table(["id \\ val"] + [str(k + 1) for k in range(len(names))],
                      [[str(i + 1)] + [_pct(x) for x in row] for i, row in enumerate(table)])
        out.append(f"**{m}** (rows: identification, columns: validation; varsigma_r in %)\n\n{body}")
    return "\n\n".join(out)


def cross_summary_table(metrics: dict) -> str:
    """The cross table in one line per method: diagonal and off-diagonal means, cells where it is best."""
    cs = metrics.get("cross_summary") or {}
    rows = [[m, _pct(r["diagonal_mean"]), _pct(r["off_diagonal_mean"]),
             "-" if r["best_of_thesis_methods"] is None else r["best_of_thesis_methods"], r["best_of_all"]]
            for m, r in cs.items()]
    k = len(metrics["trajectories"])
    return markdown_table(["method", "diagonal mean [%]", "off-diagonal mean [%]",
                   f"smallest in off-diagonal cells (of {k * (k - 1)}; thesis's 5 methods)", "(all methods)"], rows)


def base_table(labels, estimates: dict, stds: dict, pib_true) -> str:
    """Table 2.4 analogue: base parameters (combinations first) with std (Eq. 2.60) per method."""
    ms = list(estimates)
    header = ["base parameter"] + (["truth"] if pib_true is not None else [])
    for m in ms:
        header += ["CAD"] if m == "CAD" else [m, "sigma"]
    rows = []
    for k, lab in enumerate(labels):
        row = [lab] + ([f"{pib_true[k]:.6f}"] if pib_true is not None else [])
        for m in ms:
            v = estimates[m].pi_b[k]
            row += [f"{v:.6f}"] if m == "CAD" else [f"{v:.6f}", f"{stds[m][k]:.1e}"]
        rows.append(row)
    return markdown_table(header, rows)


def trajectory_table(metrics: dict) -> str:
    """Condition number and extreme singular values of each data set's stacked base regressor."""
    return markdown_table(["data set", "samples", "cond(Y_b)", "sigma_min(Y_b)", "sigma_max(Y_b)"],
                  [[t["name"], t["samples"], f"{t['cond']:.1f}", f"{t['sigma_min']:.2f}", f"{t['sigma_max']:.1f}"]
                   for t in metrics["trajectories"]])


def _title(metrics: dict) -> str:
    return (f"{metrics['data']} data, identification on {metrics['id_set']}, validation on {metrics['val_set']}, "
            f"solver {metrics['solver']}")


def tables_markdown(metrics: dict, labels, estimates: dict, stds: dict, pib_true) -> str:
    """All tables of a run as one Markdown document (``tables.md``)."""
    parts = [
        f"# Identification: {_title(metrics)}",
        "## Summary", summary_table(metrics),
        "## Errors, Eq. (2.59)", error_table(metrics),
        "## Relative error per joint on the validation set", joint_error_table(metrics),
        "## M(q) > 0 on sampled configurations", mass_matrix_table(metrics),
        "## Exciting trajectories (stacked base regressor)", trajectory_table(metrics),
        "## Constraints checked on each output (Table 2.6)", constraint_table(metrics),
    ]
    if metrics.get("cross"):
        parts += ["## Identification / validation cross table (Table 2.5)", cross_summary_table(metrics),
                  cross_tables(metrics)]
    parts += [f"## {base_heading(metrics)}", base_table(labels, estimates, stds, pib_true)]
    return "\n\n".join(parts) + "\n"


def trajectory_figure(path: Path, s, name: str, window_s: float = WINDOW_S) -> Path:
    """q, qd, qdd of the samples ``s`` over the first ``window_s`` (Fig. 2.4)."""
    w = s.t < s.t[0] + window_s
    fig, ax = figure(3, 1, figsize=(8, 7), sharex=True)
    for arr, a, lab in ((s.q, ax[0], "q [rad]"), (s.qd, ax[1], "qd [rad/s]"), (s.qdd, ax[2], "qdd [rad/s^2]")):
        a.plot(s.t[w], arr[w])
        a.set_ylabel(lab)
    ax[0].legend([f"joint {j + 1}" for j in range(s.q.shape[1])], ncol=4, fontsize=7)
    ax[2].set_xlabel("t [s]")
    fig.suptitle(f"{name}: first {window_s:.0f} s (filtered, differentiated)")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def filter_figure(path: Path, raw, s, cutoff_hz, joint: int = 1, window_s: float = WINDOW_S) -> Path:
    """Measured vs filtered torque of one joint (0-based ``joint``), with a 0.6 s zoom (Fig. 2.5)."""
    t0 = s.t[0] + 4.4
    fig, ax = figure(1, 2, figsize=(10, 3.5))
    for a, lim in ((ax[0], (s.t[0], s.t[0] + window_s)), (ax[1], (t0, t0 + 0.6))):
        mr = (raw.t >= lim[0]) & (raw.t <= lim[1])
        mf = (s.t >= lim[0]) & (s.t <= lim[1])
        a.plot(raw.t[mr], raw.tau[mr, joint], ".", ms=2, label="measured")
        a.plot(s.t[mf], s.tau[mf, joint], label=f"Butterworth {cutoff_hz} Hz, zero phase")
        a.set_xlabel("t [s]")
    ax[0].set_ylabel(f"tau_{joint + 1} [N m]")
    ax[0].legend(fontsize=7)
    ax[1].set_title("zoom")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def draw_torques(t: np.ndarray, tau: np.ndarray, tau_hat: np.ndarray, method: str, name: str,
                 joint_error_rel=None, window_s: float = WINDOW_S):
    """The figure of :func:`torque_figure` (not saved): axes ``(n, 2)``, row j = joint j, each with the
    measured line first and the predicted second.

    Raises:
      ValueError: t, tau, tau_hat of unequal lengths or joint counts.
    """
    t, tau, tau_hat = np.asarray(t, float), np.asarray(tau, float), np.asarray(tau_hat, float)
    if tau.ndim != 2 or tau.shape != tau_hat.shape or t.shape != tau.shape[:1]:
        raise ValueError(f"t (T,), tau and tau_hat (T, n) must match, got {t.shape}, {tau.shape}, {tau_hat.shape}")
    n = tau.shape[1]
    w = t < t[0] + window_s
    fig, ax = figure(n, 2, figsize=(11, 1.35 * n + 0.8), sharex="col", squeeze=False,
                        gridspec_kw={"width_ratios": [2, 1]})
    for j in range(n):
        for a, m in ((ax[j, 0], slice(None)), (ax[j, 1], w)):
            a.plot(t[m], tau[m, j], lw=0.7, label="measured (filtered)")
            a.plot(t[m], tau_hat[m, j], lw=0.7, label=method)
            a.tick_params(labelsize=7)
        lab = f"tau_{j + 1}" + ("" if joint_error_rel is None else f"\n{100 * joint_error_rel[j]:.1f} %")
        ax[j, 0].set_ylabel(lab, fontsize=7)
    ax[0, 0].legend(fontsize=7, ncol=2, loc="upper right")
    ax[0, 1].set_title(f"first {window_s:.0f} s", fontsize=8)
    ax[-1, 0].set_xlabel("t [s]")
    ax[-1, 1].set_xlabel("t [s]")
    fig.suptitle(f"{method}: measured vs predicted torques on {name} [N m] (relative error per joint at left)",
                 fontsize=9)
    fig.tight_layout()
    return fig, ax


def torque_figure(path: Path, t: np.ndarray, tau: np.ndarray, tau_hat: np.ndarray, method: str, name: str,
                  joint_error_rel=None, window_s: float = WINDOW_S) -> Path:
    """Measured vs predicted torques of every joint (rows) over the whole set (left) and its first
    ``window_s`` (right) (Figs. 2.6-2.10). t: (T,) [s]; tau, tau_hat: (T, n) [N m]."""
    fig, _ = draw_torques(t, tau, tau_hat, method, name, joint_error_rel, window_s)
    return save_figure(fig, path, dpi=90)


def mass_matrix_figure(path: Path, min_eigs: dict[str, np.ndarray]) -> Path:
    """Sorted smallest eigenvalue of M(q) over the sampled configurations, one curve per method."""
    fig, ax = figure(1, 1, figsize=(8, 3.5))
    for m, lam in min_eigs.items():
        lam = np.sort(np.asarray(lam))
        ax.plot(np.linspace(0, 100, lam.size), lam, lw=1.2, label=m)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_yscale("symlog", linthresh=1e-4)
    ax.set_xlabel("configurations, sorted [%]")
    ax.set_ylabel("min eig M(q) [kg m^2]")
    ax.legend(fontsize=7, ncol=3, loc="center right")
    ax.set_title("M(q) > 0 test: a curve below 0 is a configuration with M(q) not positive definite", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path, dpi=100)


def figures(outdir: Path, data, evals: dict, cfg) -> dict[str, str]:
    """Writes every figure of a run under ``outdir`` (``figures/`` of the run folder).

    Args:
      outdir: folder of the figures. data: the run's :class:`~jaxclutter.identification.toolbox.DataSets`.
      evals: ``{method: Evaluation}`` of the methods that solved. cfg: the run's config.

    Returns:
      ``{name: file name}``: ``trajectory`` (Fig. 2.4), ``filter`` (Fig. 2.5), ``mass_matrix``, and
      ``torques_<METHOD>`` per method (Figs. 2.6-2.10).
    """
    outdir = Path(outdir)
    s, v = data.sets[data.i_id], data.sets[data.i_val]
    out = {"trajectory": trajectory_figure(outdir / "trajectory.png", s, data.names[data.i_id]),
           "filter": filter_figure(outdir / "filter.png", data.raws[data.i_id], s, cfg.cutoff_hz)}
    for m, ev in evals.items():
        out[f"torques_{m}"] = torque_figure(outdir / f"torques_{m}.png", v.t, v.tau, ev.tau_val, m,
                                            data.names[data.i_val], ev.row["val_joint_error_rel"])
    if evals:
        out["mass_matrix"] = mass_matrix_figure(outdir / "mass_matrix.png", {m: ev.min_eig for m, ev in evals.items()})
    return {k: p.name for k, p in out.items()}


def joint_terms_text(metrics: dict) -> str:
    """What the joint-side model is and which of its terms each data set identifies."""
    md = metrics["model"]
    lines = [f"Identified with the links, per joint: {', '.join(md['joint_terms'])}; "
             f"`tau_j = fv qd + fc tanh(qd / {md['coulomb_width']:g} rad/s) + off + Ia qdd`."]
    if md.get("merged_joint_terms"):
        lines.append(f"Merged into link base parameters (same regressor column): {', '.join(md['merged_joint_terms'])}.")
    for t in metrics["trajectories"]:
        bad = [k for k, ok in t.get("joint_terms_identifiable", {}).items() if not ok]
        lines.append(f"- {t['name']}: " + ("every joint term of its own is identifiable" if not bad else
                                            f"not identifiable here: {', '.join(bad)}"))
    return "\n".join(lines)


def joint_terms_table(metrics: dict) -> str:
    """The joint-side parameters of each method (rows: method and term; columns: joints)."""
    rows = []
    n = None
    for m, r in metrics["methods"].items():
        for term, vals in (r.get("joint_terms") or {}).items():
            n = len(vals)
            rows.append([m, term] + [f"{v:.4g}" for v in vals])
    if not rows:
        return ""
    return markdown_table(["method", "term"] + [f"joint {j + 1}" for j in range(n)], rows)


def base_heading(metrics: dict) -> str:
    """Heading of the base-parameter table (how many combinations and singles)."""
    return (f"Base parameters with standard deviations, Eq. (2.60) (Table 2.4; {metrics['n_b']} = "
            f"{metrics['n_combinations']} combinations + {metrics['n_b'] - metrics['n_combinations']} singles)")


def page_markdown(metrics: dict, figs: dict[str, str], base_md: str, fig_dir: str = "figures") -> str:
    """The run's report page (module docstring): Markdown with figure links relative to the run folder.

    Args:
      metrics: the run's metrics. figs: :func:`figures`' answer (empty: no figures drawn).
      base_md: :func:`base_table` of the run (it needs the estimates, which the metrics do not hold).
      fig_dir: the figures' folder relative to the run folder.
    """
    def img(key: str, alt: str) -> str:
        return f"![{alt}]({fig_dir}/{figs[key]})" if key in figs else ""

    cfg = metrics["config"]
    if "truth" in metrics and cfg.get("data") is None:
        data = ("Simulated robot (no arm here): the CAD prior against a documented 'true' arm "
                f"({metrics['truth']['cad_total_mass']:.2f} kg vs {metrics['truth']['total_mass']:.2f} kg) with friction, "
                f"a torque-sensor offset and sensor noise; {cfg['duration_s']:.0f} s per trajectory at {cfg['fs']:.0f} Hz.")
    else:
        data = f"Recording {metrics['data']} (validation: {metrics['validation_data']})."
        if "truth" in metrics:
            data += (f" Its true arm is known ({cfg.get('truth')}): {metrics['truth']['total_mass']:.2f} kg against the "
                     f"prior's {metrics['truth']['cad_total_mass']:.2f} kg.")
    parts = [
        f"{data} Identification on **{metrics['id_set']}**, validation on **{metrics['val_set']}**, solver "
        f"{metrics['solver']}, Butterworth cut-off {cfg['cutoff_hz']} Hz.",
        "## Summary", summary_table(metrics),
        "## Errors, Eq. (2.59)",
        "`varsigma = sqrt(chi^2) / N_s` and `varsigma_r = sqrt(chi^2) / norm(tau_bar)` on each set.", error_table(metrics),
        "Relative error of each joint on the validation set:", joint_error_table(metrics),
        "## M(q) > 0 on sampled configurations", mass_matrix_table(metrics), img("mass_matrix", "M(q) test"),
        "## Constraints (Table 2.6)", constraint_table(metrics),
    ]
    for m, r in metrics["methods"].items():
        parts.append(f"## {m}")
        if not _ok(r):
            parts.append(f"No estimate: {r['status']}.")
            continue
        line = (f"Validation varsigma_r {_pct(r['val_error_rel'])} % (identification {_pct(r['id_error_rel'])} %), "
                f"M(q) > 0 on {100 * r['pd_fraction']:.1f} % of {cfg['n_pd']} configurations, solve {r['solve_s']:.3f} s")
        if "param_error_to_truth" in r:
            line += f", base parameters {_pct(r['param_error_to_truth'])} % from the truth"
        parts.append(line + ".")
        parts.append(img(f"torques_{m}", f"{m} torques"))
        lct = link_constraint_table(r)
        parts.append("Constraint checks per link (value; yes = satisfied):\n\n" + lct if lct
                     else "No full parameters (base parameters only): the per-link constraints cannot be checked; "
                          "M(q) is tested on the base parameters.")
    parts += ["## Data", trajectory_table(metrics), img("trajectory", "trajectory"), img("filter", "filter")]
    if metrics.get("model", {}).get("joint_terms"):
        parts += ["## Joint-side terms", joint_terms_text(metrics), joint_terms_table(metrics)]
    if metrics.get("model", {}).get("regions"):
        parts += ["## Regions of the constrained methods", "\n".join(f"- {r}" for r in metrics["model"]["regions"])]
    if metrics.get("cross"):
        parts += ["## Identification / validation cross table (Table 2.5)", cross_summary_table(metrics),
                  cross_tables(metrics)]
    parts += [f"## {base_heading(metrics)}", base_md]
    return "\n\n".join(p for p in parts if p) + "\n"
