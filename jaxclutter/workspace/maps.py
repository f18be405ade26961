"""Workspace maps (thesis Fig. 5.3, 5.6) and the area table (Table 5.2).

A map labels a square grid of goals over [-3, 3]^2 for one fixed q0, by rollouts
(:func:`jaxclutter.workspace.label_pairs`) or by a classifier. Host-side plotting lives here too
(:func:`jaxclutter.utils.report.figure` / :func:`~jaxclutter.utils.report.save_figure`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from jaxclutter.utils.bench import timed
from jaxclutter.utils.report import Progress, figure, markdown_table, save_figure
from jaxclutter.workspace.labels import N_CLASSES, LabelConfig, label_pairs

MAP_Q0 = {
    "q0_pos": (np.pi / 4, np.pi / 3, np.pi / 3),   # Fig. 5.3
    "q0_neg": (np.pi / 4, np.pi / 3, -np.pi / 3),  # Fig. 5.6
}
"""The two start configurations of the thesis maps [rad]."""

# Table 5.1's colour swatches did not survive in the thesis text; these eight are ours, fixed
# project-wide so every map and legend agrees (c1 = nothing works is dark grey).
CLASS_COLOURS = (
    "#3b3b3b", "#e6550d", "#3182bd", "#756bb1", "#31a354", "#fdae6b", "#9ecae1", "#f7f7a1",
)

REGIONS = {
    "no_optimization": (5, 6, 7, 8),
    "manipulability": (3, 4, 7, 8),
    "joint_limits": (2, 4, 6, 8),
    "union": (2, 3, 4, 5, 6, 7, 8),
}
"""Table 5.2: the classes in which F1, F2, F3 (and any of them) succeed."""
THESIS_AREAS = {"no_optimization": 0.80, "manipulability": 0.93, "joint_limits": 0.82, "union": 1.00}


def grid_goals(n: int, extent: float = 3.0) -> np.ndarray:
    """(n * n, 2) goals on an n x n grid of cell centres over [-extent, extent]^2 [m], row-major in y.

    Row ``i`` of the reshaped (n, n) map has y = ys[i] (increasing), column ``j`` x = xs[j].
    """
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise ValueError(f"grid size n must be a positive int, got {n!r}")
    h = 2 * extent / n
    xs = -extent + h * (np.arange(n) + 0.5)
    X, Y = np.meshgrid(xs, xs)
    return np.stack([X.ravel(), Y.ravel()], axis=1).astype(np.float32)


def label_map(q0, n: int, config: LabelConfig | None = None, chunk: int | None = None,
              progress: Callable[[int], None] | None = None) -> np.ndarray:
    """(n, n) Table 5.1 classes of the goal grid for one start q0 (3,) [rad], by rollouts."""
    q0 = np.asarray(q0, np.float32)
    if q0.shape != (3,):
        raise ValueError(f"q0 must have shape (3,) [rad], got {q0.shape}")
    goals = grid_goals(n)
    Q = np.broadcast_to(q0, (len(goals), 3))
    return label_pairs(Q, goals, config, chunk=chunk, progress=progress).reshape(n, n)


def predict_map(predict: Callable[[np.ndarray], np.ndarray], q0, n: int) -> np.ndarray:
    """(n, n) classes predicted by ``predict`` ((N, 5) u -> (N,) classes) on the goal grid."""
    q0 = np.asarray(q0, np.float32)
    if q0.shape != (3,):
        raise ValueError(f"q0 must have shape (3,) [rad], got {q0.shape}")
    goals = grid_goals(n)
    u = np.concatenate([np.broadcast_to(q0, (len(goals), 3)), goals], axis=1)
    return np.asarray(predict(u)).reshape(n, n)


def draw_thesis_maps(n: int, config: LabelConfig | None, outdir: str | Path,
                     predict: Callable[[np.ndarray], np.ndarray] | None = None, net_name: str = "network",
                     chunk: int | None = None, progress: Progress | None = None) -> dict:
    """Maps for both thesis start configurations (:data:`MAP_Q0`), by rollouts and (optionally) a
    classifier, with their Table 5.2 areas; writes ``outdir/maps_<key>.png``.

    Args:
      n: grid points per side. config: rollout settings. outdir: folder for the figures.
      predict: (N, 5) u -> (N,) classes, or None for rollout maps only.
      net_name: the classifier's name in the figure titles.
      chunk: pairs per labelling call. progress: ``(stage, done, total)`` per labelled chunk.

    Returns:
      dict with ``maps`` ({"<key>_rollout" | "<key>_network": (n, n)}), ``areas`` ({"<key> rollouts" |
      "<key> network": areas dict}), ``agreement`` ({key: fraction of equal cells}) and
      ``rollout_seconds`` (time spent labelling by rollouts).
    """
    out = {"maps": {}, "areas": {}, "agreement": {}, "rollout_seconds": 0.0}
    cell = (6.0 / n) ** 2
    for key, q0 in MAP_Q0.items():
        tick = None if progress is None else (lambda d, k=key: progress(f"map {k}", d, n * n))
        m, seconds = timed(label_map, q0, n, config, chunk=chunk, progress=tick)
        out["rollout_seconds"] += seconds
        q_txt = "[pi/4, pi/3, " + ("pi/3]" if q0[2] > 0 else "-pi/3]")
        out["maps"][f"{key}_rollout"] = m
        out["areas"][f"{key} rollouts"] = areas(m, cell)
        panels = {f"rollouts, q0 = {q_txt}": m}
        if predict is not None:
            mn = predict_map(predict, q0, n)
            out["maps"][f"{key}_network"] = mn
            out["areas"][f"{key} network"] = areas(mn, cell)
            out["agreement"][key] = float(np.mean(m == mn))
            panels[f"{net_name}, q0 = {q_txt}"] = mn
        plot_maps(panels, Path(outdir) / f"maps_{key}.png")
    return out


def areas(classes: np.ndarray, cell_area: float | None = None) -> dict[str, float]:
    """Table 5.2 from a labelled grid: the area of each region normalised by the union's.

    Args:
      classes: (...) classes 1..8 on a uniform grid.
      cell_area: area of one cell [m^2]; when given, the absolute union area is returned too.

    Returns:
      dict with no_optimization, manipulability, joint_limits, union (= 1 unless the union is
      empty, then all NaN), union_gain_over_best (union / best single region - 1) and, with
      ``cell_area``, union_m2.
    """
    c = np.asarray(classes)
    if c.size == 0 or c.min() < 1 or c.max() > N_CLASSES:
        raise ValueError(f"classes must be a non-empty array of values 1..{N_CLASSES}")
    counts = {k: int(np.isin(c, v).sum()) for k, v in REGIONS.items()}
    u = counts["union"]
    out = {k: (v / u if u else float("nan")) for k, v in counts.items()}
    best = max(out["no_optimization"], out["manipulability"], out["joint_limits"])
    out["union_gain_over_best"] = (1.0 / best - 1.0) if u and best > 0 else float("nan")
    if cell_area is not None:
        out["union_m2"] = u * cell_area
    return out


def area_table_markdown(rows: dict[str, dict[str, float]]) -> str:
    """Markdown Table 5.2: one column per map (name -> areas), with the thesis column.

    Areas may also come back from a metrics JSON, where NaN (an empty union) is the string "nan".
    """
    names = list(rows)
    header = ["region", "classes", "thesis (q0 = [pi/4, pi/3, pi/3])", *names]
    body = [[k, ", ".join(f"c{c}" for c in cls), f"{THESIS_AREAS[k]:.2f}",
             *(f"{float(rows[n][k]):.3f}" for n in names)] for k, cls in REGIONS.items()]
    body.append(["union gain over best single", "", f"{100 * (1 / 0.93 - 1):.1f} %",
                 *(f"{100 * float(rows[n]['union_gain_over_best']):.1f} %" for n in names)])
    return markdown_table(header, body)


def plot_maps(maps: dict[str, np.ndarray], path: str | Path, extent: float = 3.0, ncols: int = 2) -> Path:
    """Draws class maps side by side in the Table 5.1 colours and saves a PNG.

    Args:
      maps: title -> (n, n) classes (row index = y, increasing).
      path: output file.
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    k = len(maps)
    nrows = -(-k // ncols)
    fig, axes = figure(nrows, ncols, figsize=(5.2 * ncols, 5.0 * nrows), squeeze=False)
    cmap = ListedColormap(CLASS_COLOURS)
    for ax, (title, m) in zip(axes.ravel(), maps.items()):
        ax.imshow(m, origin="lower", extent=(-extent, extent, -extent, extent), cmap=cmap, vmin=0.5,
                  vmax=N_CLASSES + 0.5, interpolation="nearest")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    for ax in axes.ravel()[k:]:
        ax.axis("off")
    handles = [Patch(color=CLASS_COLOURS[i], label=f"c{i + 1} ({(i >> 2) & 1}{(i >> 1) & 1}{i & 1})")
               for i in range(N_CLASSES)]
    fig.legend(handles=handles, loc="lower center", ncol=8, fontsize=8, title="class (zeta_1 zeta_2 zeta_3)")
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return save_figure(fig, path)


def plot_confusion(row_normalised: np.ndarray, path: str | Path, title: str = "") -> Path:
    """Row-normalised confusion matrix (Fig. 5.4) as a PNG."""
    C = np.asarray(row_normalised)
    fig, ax = figure(figsize=(5.6, 5))
    im = ax.imshow(C, cmap="Blues", vmin=0, vmax=1)
    for i in range(C.shape[0]):
        for j in range(C.shape[1]):
            ax.text(j, i, f"{C[i, j]:.2f}", ha="center", va="center", fontsize=7,
                    color="white" if C[i, j] > 0.5 else "black")
    labels = [f"c{i + 1}" for i in range(C.shape[0])]
    ax.set_xticks(range(len(labels)), labels)
    ax.set_yticks(range(len(labels)), labels)
    ax.set_xlabel("predicted class")
    ax.set_ylabel("true class")
    ax.set_title(title or "confusion matrix (row-normalised)", fontsize=10)
    fig.colorbar(im, ax=ax, fraction=0.046)
    fig.tight_layout()
    return save_figure(fig, path)
