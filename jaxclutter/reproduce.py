"""``jaxclutter reproduce``: runs every chapter's experiment and writes one Markdown report.

Each chapter registers a function ``reproduce(outdir: Path, quick: bool, progress) -> ChapterResult``
in :data:`CHAPTERS`. The chapter writes its own ``metrics.json`` and figures into ``outdir``
(``<out>/<key>/``); this module collects the Markdown sections into ``<out>/report.md``.
"""

from __future__ import annotations

import dataclasses
import importlib
import time
from pathlib import Path
from typing import Any, Callable

from jaxclutter.utils.io import atomic_write_json, atomic_write_text, run_metadata


@dataclasses.dataclass
class ChapterResult:
    """What a chapter hands back to the report.

    Attributes:
      title: section title, e.g. "Kinematics and CLIK (thesis ch. 2.1.1)".
      markdown: body of the section (tables, figure links relative to the report folder).
      summary: a few one-line results for the console.
      metrics: the chapter's metrics (also written by the chapter as metrics.json).
    """

    title: str
    markdown: str
    summary: list[str]
    metrics: dict[str, Any]


# (key, "module:function"): order = order in the report. Each later chapter adds its line.
CHAPTERS: list[tuple[str, str]] = [
    ("kinematics", "jaxclutter.ik.demo:reproduce"),
    ("dynamics", "jaxclutter.dynamics.demo:reproduce"),
    ("collision_data", "jaxclutter.collision.experiment:reproduce"),
    ("workspace", "jaxclutter.priority.experiment:reproduce"),
    ("planning", "jaxclutter.planning.experiment:reproduce"),
]


def run(out: Path, quick: bool = True, only: list[str] | None = None,
        progress: Callable[[str], None] | None = None) -> Path:
    """Runs the registered chapters and writes ``out/report.md``.

    Args:
      out: output folder.
      quick: small sizes (minutes on 2 CPU cores) instead of full size.
      only: chapter keys to run (default all).
      progress: called with status lines (the CLI prints them).

    Returns:
      path of the report.
    """
    say = progress or (lambda s: None)
    keys = [k for k, _ in CHAPTERS]
    if only:
        unknown = sorted(set(only) - set(keys))
        if unknown:
            raise ValueError(f"unknown chapter(s) {unknown}; known: {keys}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    meta = run_metadata()
    sections = []
    summary = {}
    for key, target in CHAPTERS:
        if only and key not in only:
            continue
        mod_name, fn_name = target.split(":")
        fn = getattr(importlib.import_module(mod_name), fn_name)
        say(f"[{key}] running ({'quick' if quick else 'full'}) ...")
        t0 = time.perf_counter()
        res: ChapterResult = fn(out / key, quick=quick, progress=say)
        dt = time.perf_counter() - t0
        say(f"[{key}] done in {dt:.1f} s")
        for line in res.summary:
            say(f"[{key}]   {line}")
        sections.append(f"## {res.title}\n\n_Wall time {dt:.1f} s._\n\n{res.markdown}\n")
        summary[key] = {"seconds": dt, "summary": res.summary}
    header = (
        "# jaxclutter reproduction report\n\n"
        f"Mode: {'quick' if quick else 'full'}. Device: {meta['device_kind']} ({meta['backend']}), "
        f"jax {meta['jax']}, {meta['cpu_count']} CPU cores.\n\n"
        "All results come from simulation: there is no real robot, camera or recorded thesis data "
        "here; see README.md for what each simulated stand-in replaces.\n\n"
    )
    report = out / "report.md"
    atomic_write_text(report, header + "\n".join(sections))
    atomic_write_json(out / "summary.json", {"meta": meta, "quick": quick, "chapters": summary})
    return report
