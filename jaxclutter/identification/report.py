"""Markdown tables (Tables 2.4-2.6 analogues) and figures (Figs. 2.4-2.10 analogues) of a run.

Host-side; matplotlib with the Agg backend, imported only when figures are drawn.
"""

from __future__ import annotations

from pathlib import Path

CHECK_NAMES = (("eq2_45", "Eq. (2.45) m > 0, C > 0"), ("eq2_47", "Eq. (2.47) triangle ineq. (E > 0)"),
               ("eq2_49", "Eq. (2.49) first-moment box"), ("eq2_50", "Eq. (2.50) COM in E_i"),
               ("eq2_58", "Eq. (2.58) mass in S_i"))


def _pct(x) -> str:
    return "failed" if x is None else f"{100 * x:.2f}"


def summary_table(metrics: dict) -> str:
    """Method | id / val error (Eq. 2.59, %) | M(q) > 0 | constraints | error to truth | solve time."""
    sim = any("param_error_to_truth" in r for r in metrics["methods"].values())
    head = "| method | id varsigma_r [%] | val varsigma_r [%] | M(q) > 0 | constraints | " + \
        ("base error to truth [%] | " if sim else "") + "solve [s] |"
    lines = [head, "|---" * (head.count("|") - 1) + "|"]
    for m, r in metrics["methods"].items():
        if r.get("id_error_rel") is None:
            lines.append(f"| {m} | {r['status']} |" + " |" * (head.count("|") - 3))
            continue
        cons = "n/a" if r["constraints_ok"] is None else ("all" if r["constraints_ok"] else "violated")
        row = (f"| {m} | {_pct(r['id_error_rel'])} | {_pct(r['val_error_rel'])} | {100 * r['pd_fraction']:.1f} % | "
               f"{cons} | ")
        if sim:
            row += f"{_pct(r['param_error_to_truth'])} | "
        lines.append(row + f"{r['solve_s']:.3f} |")
    return "\n".join(lines)


def constraint_table(metrics: dict) -> str:
    """Table 2.6 analogue: each constraint checked on each output (worst link's slack in brackets)."""
    ms = list(metrics["methods"])
    lines = ["| constraint | " + " | ".join(ms) + " |", "|---" * (len(ms) + 1) + "|"]
    for key, label in CHECK_NAMES:
        cells = []
        for m in ms:
            c = metrics["methods"][m].get("constraints")
            if not c or key not in c:
                cells.append("n/a")
            else:
                cells.append(f"{'yes' if c[key]['ok'] else 'no'} ({c[key]['worst']:.2g})")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    cells = []
    for m in ms:
        r = metrics["methods"][m]
        cells.append("failed" if r.get("pd_fraction") is None else f"{100 * r['pd_fraction']:.1f} % (min eig {r['min_eig_M']:.2g})")
    lines.append(f"| M(q) > 0 on {metrics['config']['n_pd']} samples | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def cross_tables(metrics: dict) -> str:
    """Table 2.5 analogue: varsigma_r [%] for every identification (row) / validation (column) pair."""
    out = []
    names = [t["name"] for t in metrics["trajectories"]]
    for m, table in metrics.get("cross", {}).items():
        lines = [f"**{m}** (rows: identification, columns: validation; varsigma_r in %)", "",
                 "| id \\ val | " + " | ".join(str(k + 1) for k in range(len(names))) + " |",
                 "|---" * (len(names) + 1) + "|"]
        for i, row in enumerate(table):
            lines.append(f"| {i + 1} | " + " | ".join(_pct(x) for x in row) + " |")
        out.append("\n".join(lines))
    return "\n\n".join(out)


def base_table(metrics: dict, setup, estimates: dict, stds: dict, pib_true) -> str:
    """Table 2.4 analogue: base parameters (combinations first) with std (Eq. 2.60) per method."""
    ms = list(estimates)
    head = "| base parameter | " + ("truth | " if pib_true is not None else "") + \
        " | ".join(f"{m} | sigma" if m != "CAD" else "CAD" for m in ms) + " |"
    ncol = head.count("|") - 1
    lines = [head, "|---" * ncol + "|"]
    for k, lab in enumerate(setup.bp.labels):
        row = f"| {lab} | " + (f"{pib_true[k]:.6f} | " if pib_true is not None else "")
        cells = []
        for m in ms:
            v = estimates[m].pi_b[k]
            cells.append(f"{v:.6f}" if m == "CAD" else f"{v:.6f} | {stds[m][k]:.1e}")
        lines.append(row + " | ".join(cells) + " |")
    return "\n".join(lines)


def trajectory_table(metrics: dict) -> str:
    """Condition number and smallest singular value of each data set's stacked base regressor."""
    lines = ["| data set | samples | cond(Y_b) | sigma_min(Y_b) | sigma_max(Y_b) |", "|---|---|---|---|---|"]
    for t in metrics["trajectories"]:
        lines.append(f"| {t['name']} | {t['samples']} | {t['cond']:.1f} | {t['sigma_min']:.2f} | {t['sigma_max']:.1f} |")
    return "\n".join(lines)


def tables_markdown(metrics: dict, setup, estimates: dict, stds: dict, pib_true) -> str:
    """All tables of a run as one Markdown document."""
    parts = [
        f"# Identification: {metrics['data']} data, identification on {metrics['id_set']}, validation on "
        f"{metrics['val_set']}, solver {metrics['solver']}",
        "## Summary", summary_table(metrics),
        "## Exciting trajectories (stacked base regressor)", trajectory_table(metrics),
        "## Constraints checked on each output (Table 2.6)", constraint_table(metrics),
    ]
    if metrics.get("cross"):
        parts += ["## Identification / validation cross table (Table 2.5)", cross_tables(metrics)]
    parts += [f"## Base parameters with standard deviations, Eq. (2.60) (Table 2.4; {metrics['n_b']} = "
              f"{metrics['n_combinations']} combinations + {metrics['n_b'] - metrics['n_combinations']} singles)",
              base_table(metrics, setup, estimates, stds, pib_true)]
    return "\n\n".join(parts) + "\n"


def figures(outdir: Path, setup, raws, sets, i_id: int, i_val: int, names, estimates: dict, cfg,
            window_s: float = 20.0) -> list[str]:
    """Writes the figures; returns their paths relative to ``outdir.parent``.

    * ``trajectory.png``: q, qd, qdd of the identification set, first ``window_s`` (Fig. 2.4);
    * ``filter.png``: raw vs filtered torque of joint 2 with a zoom (Fig. 2.5);
    * ``torques_<METHOD>.png``: measured vs reconstructed torques per joint on the validation set
      (Figs. 2.6-2.10).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jaxclutter.identification.regressors import stacked_regressor

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    n = setup.robot.n
    s = sets[i_id]
    w = s.t < s.t[0] + window_s
    fig, ax = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for arr, a, lab in ((s.q, ax[0], "q [rad]"), (s.qd, ax[1], "qd [rad/s]"), (s.qdd, ax[2], "qdd [rad/s^2]")):
        a.plot(s.t[w], arr[w])
        a.set_ylabel(lab)
    ax[0].legend([f"joint {j + 1}" for j in range(n)], ncol=4, fontsize=7)
    ax[2].set_xlabel("t [s]")
    fig.suptitle(f"{names[i_id]}: first {window_s:.0f} s (filtered, differentiated)")
    fig.tight_layout()
    fig.savefig(outdir / "trajectory.png", dpi=110)
    plt.close(fig)
    paths.append("figures/trajectory.png")

    raw = raws[i_id]
    j = 1
    t0 = s.t[0] + 4.4
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    for a, lim in ((ax[0], (s.t[0], s.t[0] + window_s)), (ax[1], (t0, t0 + 0.6))):
        mr = (raw.t >= lim[0]) & (raw.t <= lim[1])
        mf = (s.t >= lim[0]) & (s.t <= lim[1])
        a.plot(raw.t[mr], raw.tau[mr, j], ".", ms=2, label="measured")
        a.plot(s.t[mf], s.tau[mf, j], label=f"Butterworth {cfg.cutoff_hz} Hz, zero phase")
        a.set_xlabel("t [s]")
    ax[0].set_ylabel("tau_2 [N m]")
    ax[0].legend(fontsize=7)
    ax[1].set_title("zoom")
    fig.tight_layout()
    fig.savefig(outdir / "filter.png", dpi=110)
    plt.close(fig)
    paths.append("figures/filter.png")

    v = sets[i_val]
    wv = v.t < v.t[0] + window_s
    Yb = stacked_regressor(setup.robot, v.q[wv], v.qd[wv], v.qdd[wv])[:, setup.bp.base_idx]
    for m, e in estimates.items():
        tau_hat = (Yb @ e.pi_b).reshape(-1, n)
        fig, ax = plt.subplots(n, 1, figsize=(8, 1.4 * n), sharex=True)
        for jj in range(n):
            ax[jj].plot(v.t[wv], v.tau[wv, jj], lw=1, label="measured (filtered)")
            ax[jj].plot(v.t[wv], tau_hat[:, jj], lw=1, label=m)
            ax[jj].set_ylabel(f"tau_{jj + 1}", fontsize=7)
        ax[0].legend(fontsize=7, ncol=2)
        ax[-1].set_xlabel("t [s]")
        fig.suptitle(f"{m}: torques on {names[i_val]} [N m]", fontsize=9)
        fig.tight_layout()
        fig.savefig(outdir / f"torques_{m}.png", dpi=100)
        plt.close(fig)
        paths.append(f"figures/torques_{m}.png")
    return paths
