"""``jaxclutter reproduce``: runs every chapter's experiment and writes one report.

Each chapter registers a function ``reproduce(outdir: Path, quick: bool, progress) -> ChapterResult``,
always in the module ``jaxclutter/<package>/experiment.py``, in :data:`CHAPTERS`. The chapter writes
its own ``metrics.json`` and figures into ``outdir`` (``<out>/<key>/``); this module writes

* ``<out>/<key>/report.md`` + ``report.html`` from the chapter's section (unless the chapter wrote its
  own page there during the run, which is kept),
* ``<out>/report.md`` + ``report.html``: every section on one page (:func:`jaxclutter.utils.report.write_report`),
* ``<out>/summary.json``: wall times and summary lines (:func:`jaxclutter.utils.report.write_metrics`).

A section's links (figures, tables) may be relative to the chapter's folder or to ``<out>``; each
page gets them relative to its own folder.
"""

from __future__ import annotations

import dataclasses
import importlib
import re
from pathlib import Path
from typing import Any

from jaxclutter.utils.bench import machine, timed
from jaxclutter.utils.report import Progress, relpath, silent, write_metrics, write_report


@dataclasses.dataclass
class ChapterResult:
    """What a chapter hands back to the report.

    Attributes:
      title: section title, e.g. "Kinematics and CLIK (thesis ch. 2.1.1)".
      markdown: body of the section (tables, figure links relative to the chapter's folder, or to the
        report folder).
      summary: a few one-line results for the console.
      metrics: the chapter's metrics (also written by the chapter as metrics.json).
    """

    title: str
    markdown: str
    summary: list[str]
    metrics: dict[str, Any]


# (key, "module:function"): order = order in the report. Each later chapter adds its line.
CHAPTERS: list[tuple[str, str]] = [
    ("kinematics", "jaxclutter.ik.experiment:reproduce"),
    ("dynamics", "jaxclutter.dynamics.experiment:reproduce"),
    ("collision_data", "jaxclutter.collision.experiment:reproduce"),
    ("collision_models", "jaxclutter.collision.experiment:reproduce_models"),
    ("workspace", "jaxclutter.workspace.experiment:reproduce"),
    ("planning", "jaxclutter.planning.experiment:reproduce"),
    ("identification", "jaxclutter.identification.experiment:reproduce"),
]

TITLE = "jaxclutter reproduction report"

# [text](target) and ![alt](target "title"): the target is rewritten when it names a local file.
_LINK = re.compile(r"(!?\[[^\]]*\]\()([^)\s]+)((?:\s+\"[^\"]*\")?\))")
_NOT_LOCAL = re.compile(r"^(?:[a-z][a-z0-9+.-]*:|/|#)", re.IGNORECASE)


def _links_for(markdown: str, bases: list[Path], page_dir: Path) -> str:
    """``markdown`` with each local link that names a file under one of ``bases`` (tried in order)
    rewritten relative to ``page_dir``; other links are left as they are."""

    def rebase(m: re.Match) -> str:
        target = m.group(2)
        if _NOT_LOCAL.match(target):
            return m.group(0)
        for base in bases:
            if (base / target).exists():
                return f"{m.group(1)}{relpath(base / target, page_dir)}{m.group(3)}"
        return m.group(0)

    return _LINK.sub(rebase, markdown)


def _mtime(path: Path) -> int | None:
    return path.stat().st_mtime_ns if path.exists() else None


def run(out: Path, quick: bool = True, only: list[str] | None = None, progress: Progress = silent) -> Path:
    """Runs the registered chapters and writes the report pages and ``summary.json``.

    Args:
      out: output folder.
      quick: small sizes (minutes on 2 CPU cores) instead of full size.
      only: chapter keys to run (default all).
      progress: status lines ("[key] running ...") and each chapter's own progress, its stage
        prefixed with ``[key]``.

    Returns:
      the path of ``out/report.html`` (``report.md`` beside it).
    """
    progress = silent if progress is None else progress
    keys = [k for k, _ in CHAPTERS]
    if only:
        unknown = sorted(set(only) - set(keys))
        if unknown:
            raise ValueError(f"unknown chapter(s) {unknown}; known: {keys}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    meta = machine()
    mode = "quick" if quick else "full"
    sections = []
    summary = {}
    for key, target in CHAPTERS:
        if only and key not in only:
            continue
        mod_name, fn_name = target.split(":")
        fn = getattr(importlib.import_module(mod_name), fn_name)
        folder = out / key

        def chapter_progress(stage: str, done: int = 0, total: int = 0, _key: str = key) -> None:
            progress(f"[{_key}] {stage}", done, total)

        progress(f"[{key}] running ({mode}) ...")
        own_page = _mtime(folder / "report.html")
        res, dt = timed(fn, folder, quick=quick, progress=chapter_progress)
        progress(f"[{key}] done in {dt:.1f} s")
        for line in res.summary:
            progress(f"[{key}]   {line}")
        wall = f"_Wall time {dt:.1f} s ({mode})._"
        if _mtime(folder / "report.html") in (None, own_page):  # the chapter wrote no page of its own
            write_report(folder, res.title, f"{wall}\n\n{_links_for(res.markdown, [folder, out], folder)}")
        sections.append(f"## {res.title}\n\n{wall} Chapter page: [{key}/report.html]({key}/report.html).\n\n"
                        f"{_links_for(res.markdown, [folder, out], out)}\n")
        summary[key] = {"seconds": dt, "summary": res.summary, "report": folder / "report.html"}
        if (folder / "metrics.json").exists():
            summary[key]["metrics"] = folder / "metrics.json"
    header = (
        f"Mode: {mode}. Device: {meta['device_kind']} ({meta['backend']}), "
        f"jax {meta['versions']['jax']}, {meta['cpu_count']} CPU cores.\n\n"
        "All results come from simulation: there is no real robot, camera or recorded thesis data "
        "here; see README.md for what each simulated stand-in replaces.\n\n"
    )
    write_metrics(out / "summary.json", {"quick": quick, "chapters": summary}, config={"quick": quick, "only": only})
    return write_report(out, TITLE, header + "\n".join(sections))
