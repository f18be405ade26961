"""Reproduction chapter ``identification`` (thesis 2.1.5-2.1.10): the toolbox on simulated Jaco2 data.

The quick path uses 60 s recordings (6,000 samples per trajectory) instead of the 300 s (30,000
samples) of the full run; both run every method on all five trajectories (the 5 x 5 table) and the
M(q) > 0 test on 10,000 configurations.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable


def reproduce(outdir: Path, quick: bool = True, progress: Callable[[str], None] | None = None):
    """Runs :func:`~jaxclutter.identification.toolbox.run_identification` and summarises it.

    Returns:
      :class:`jaxclutter.reproduce.ChapterResult`.
    """
    from jaxclutter.identification.report import constraint_table, summary_table, trajectory_table
    from jaxclutter.identification.toolbox import Config, run_identification
    from jaxclutter.reproduce import ChapterResult

    say = progress or (lambda s: None)

    def stage(name: str, done: int, total: int) -> None:
        if done == total:
            say(f"  {name}: {total}/{total}")

    cfg = Config(duration_s=60.0 if quick else 300.0)
    outdir = Path(outdir)
    m = run_identification(outdir, cfg, progress=stage)
    rows = m["methods"]
    summary = [f"{k}: val error {100 * r['val_error_rel']:.2f} %, base error to truth {100 * r['param_error_to_truth']:.1f} %, "
               f"M(q) > 0 {100 * r['pd_fraction']:.0f} %" for k, r in rows.items() if r.get("val_error_rel") is not None]
    figs = "\n".join(f"![{p}]({outdir.name}/{p})" for p in m.get("figures", [])[:3])
    md = (f"Simulated Jaco2 (there is no arm here): the URDF prior ({m['truth']['cad_total_mass']:.2f} kg) against a "
          f"documented 'true' arm of {m['truth']['total_mass']:.2f} kg with friction, a torque-sensor offset and "
          f"sensor noise; {cfg.duration_s:.0f} s per trajectory at 100 Hz, identification on {m['id_set']}, "
          f"validation on {m['val_set']}, solver {m['solver']}. Full tables: `{outdir.name}/tables.md`.\n\n"
          f"{summary_table(m)}\n\n{trajectory_table(m)}\n\n{constraint_table(m)}\n\n{figs}\n")
    return ChapterResult(title="Dynamic identification (thesis 2.1.5-2.1.10, ch. 7)", markdown=md,
                         summary=summary, metrics=m)
