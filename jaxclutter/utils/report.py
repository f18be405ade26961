"""The host reporting layer: progress, metrics JSON, Markdown tables, figures and the run report.

Every chapter, experiment and CLI reports through these few names, so all run folders look alike:

* :class:`Progress`: the one progress callback, ``progress(stage, done=0, total=0)``; ``total == 0``
  is a status line without a count. Library code only calls it; :data:`silent` is the no-op one and
  :func:`tqdm_progress` (for CLIs) turns it into one tqdm bar per counted stage.
* :func:`write_metrics`: a metrics JSON, ``{"machine": machine(), "config": ..., **metrics}``, atomic;
  ``pathlib.Path`` values are written relative to the JSON's folder (:func:`relpath`), so a run
  folder can be moved.
* :func:`markdown_table`: the one Markdown table builder.
* :func:`figure` / :func:`save_figure`: matplotlib on the Agg backend (selected here and nowhere
  else), an atomic PNG write that closes the figure.
* :func:`write_report`: ``report.md`` and a self-contained ``report.html`` (every image embedded as
  a ``data:`` URI, inline CSS, nothing fetched when it is opened) from the same Markdown.

Host-side only; never traced.
"""

from __future__ import annotations

import base64
import contextlib
import dataclasses
import html
import io
import math
import numbers
import os
import re
import sys
from pathlib import Path
from typing import Any, Callable, Iterator, Protocol, Sequence
from urllib.parse import unquote

from jaxclutter.utils.bench import machine
from jaxclutter.utils.io import atomic_write_bytes, atomic_write_json, atomic_write_text

__all__ = [
    "Progress", "silent", "tqdm_progress", "write_metrics", "relpath", "markdown_table", "figure",
    "save_figure", "write_report",
]


# ----------------------------------------------------------------------------------------- progress
class Progress(Protocol):
    """The progress callback of every long job: ``progress(stage, done=0, total=0) -> None``.

    Args:
      stage: what is running ("label train", "epoch", ...); with ``total == 0`` the whole status line.
      done: units of ``stage`` finished so far (0 <= done <= total).
      total: units in ``stage``; 0 means a status line without a count.
    """

    def __call__(self, stage: str, done: int = 0, total: int = 0) -> None: ...


def silent(stage: str, done: int = 0, total: int = 0) -> None:
    """The no-op :class:`Progress` (the default of every library function that takes one)."""


def _check_progress_args(stage: Any, done: Any, total: Any) -> None:
    if not isinstance(stage, str):
        raise ValueError(f"progress: stage must be a str, got {type(stage).__name__}")
    for name, v in (("done", done), ("total", total)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < 0:
            raise ValueError(f"progress: {name} must be an int >= 0, got {v!r} (stage {stage!r})")


@contextlib.contextmanager
def tqdm_progress(file: Any = None, *, leave: bool = True) -> Iterator[Progress]:
    """A :class:`Progress` for command-line tools: one tqdm bar per stage with a total, status lines.

    A call with ``total > 0`` creates or advances the bar of ``stage`` (to ``done``); the bar closes
    when ``done >= total`` (a later call of the same stage opens a new one). A call with ``total == 0``
    writes ``stage`` as a line above the bars. Every bar still open is closed on exit.

    Args:
      file: the stream (default ``sys.stderr``, so stdout stays for results).
      leave: keep finished bars on screen.

    Yields:
      the progress callback.
    """
    from tqdm import tqdm

    stream = sys.stderr if file is None else file
    bars: dict[str, Any] = {}

    def progress(stage: str, done: int = 0, total: int = 0) -> None:
        _check_progress_args(stage, done, total)
        if total == 0:
            tqdm.write(stage, file=stream)
            return
        bar = bars.get(stage)
        if bar is None:
            bar = bars[stage] = tqdm(total=total, desc=stage, file=stream, leave=leave, dynamic_ncols=True)
        bar.total = total
        bar.update(min(done, total) - bar.n)
        if done >= total:
            bar.close()
            del bars[stage]

    try:
        yield progress
    finally:
        for bar in bars.values():
            bar.close()
        bars.clear()


# ------------------------------------------------------------------------------------------ metrics
def relpath(path: str | os.PathLike, folder: str | os.PathLike) -> str:
    """``path`` relative to ``folder`` with ``/`` separators (``..`` where it lies outside).

    Both are taken relative to the current folder when they are relative.
    """
    rel = os.path.relpath(os.path.abspath(path), os.path.abspath(folder))
    return Path(rel).as_posix()


def _relative_paths(x: Any, folder: Path) -> Any:
    """Deep copy of ``x`` with every Path made relative to ``folder`` and dataclasses as dicts."""
    if isinstance(x, Path):
        return relpath(x, folder)
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: _relative_paths(getattr(x, f.name), folder) for f in dataclasses.fields(x)}
    if isinstance(x, dict):
        return {k: _relative_paths(v, folder) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_relative_paths(v, folder) for v in x]
    return x


def write_metrics(path: str | os.PathLike, metrics: dict[str, Any], *, config: Any = None) -> Path:
    """Writes a metrics JSON atomically: ``{"machine": machine(), "config": config, **metrics}``.

    Args:
      path: the ``.json`` file (its folder is created).
      metrics: the measured numbers, a dict with str keys other than "machine" and "config"; NumPy/JAX
        scalars and arrays become numbers and lists; every ``pathlib.Path`` (at any depth) is
        written relative to ``path``'s folder.
      config: the run's configuration: a dataclass (written as a dict, its Paths made relative
        too), a dict, or None.

    Returns:
      ``path``.
    """
    path = Path(path)
    if path.suffix != ".json":
        raise ValueError(f"write_metrics: path must name a .json file, got {str(path)!r}")
    if not isinstance(metrics, dict):
        raise ValueError(f"write_metrics: metrics must be a dict, got {type(metrics).__name__}")
    bad = [k for k in metrics if not isinstance(k, str)]
    if bad:
        raise ValueError(f"write_metrics: metrics keys must be str, got {bad[:3]!r}")
    taken = sorted({"machine", "config"} & set(metrics))
    if taken:
        raise ValueError(f"write_metrics: metrics may not hold the key(s) {taken}: write_metrics sets them")
    folder = path.parent
    doc = {"machine": machine(), "config": _relative_paths(config, folder), **_relative_paths(metrics, folder)}
    return atomic_write_json(path, doc)


# ------------------------------------------------------------------------------------------- tables
_Fmt = str | Callable[[Any], str] | None


def _default_cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        v = float(v)
        return "-" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def _cell(v: Any, fmt: _Fmt) -> str:
    if fmt is None:
        s = _default_cell(v)
    elif callable(fmt):
        s = str(fmt(v))
    elif isinstance(v, numbers.Number) and not isinstance(v, bool):
        s = "-" if isinstance(v, numbers.Real) and math.isnan(float(v)) else format(v, fmt)
    else:
        s = _default_cell(v)
    return s.replace("\n", " ").replace("|", "\\|")


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]], *,
                   fmt: _Fmt | Sequence[_Fmt] = None) -> str:
    """A GitHub/Python-Markdown pipe table.

    Args:
      header: the column titles (non-empty).
      rows: the rows, each with one cell per column.
      fmt: how cells become text: None (ints as ints, other numbers with 4 significant digits, NaN
        as "-", None as empty, anything else ``str``), a format spec applied to numbers (".3f"), a
        callable of the cell, or a sequence of those, one per column. ``|`` in a cell is escaped.

    Returns:
      the table (no trailing newline).
    """
    if isinstance(header, str) or not isinstance(header, Sequence) or len(header) == 0:
        raise ValueError(f"markdown_table: header must be a non-empty sequence of column titles, got {header!r}")
    n = len(header)
    if isinstance(fmt, (str, type(None))) or callable(fmt):
        fmts: list[_Fmt] = [fmt] * n
    else:
        fmts = list(fmt)
        if len(fmts) != n:
            raise ValueError(f"markdown_table: fmt has {len(fmts)} entries for {n} columns")
    if isinstance(rows, (str, bytes)) or not isinstance(rows, Sequence):
        raise ValueError(f"markdown_table: rows must be a sequence of rows, got {type(rows).__name__}")
    lines = ["| " + " | ".join(_cell(h, None) for h in header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for i, row in enumerate(rows):
        if isinstance(row, (str, bytes)) or not isinstance(row, Sequence):
            raise ValueError(f"markdown_table: row {i} must be a sequence of cells, got {type(row).__name__}")
        if len(row) != n:
            raise ValueError(f"markdown_table: row {i} has {len(row)} cells, the header {n}")
        lines.append("| " + " | ".join(_cell(v, f) for v, f in zip(row, fmts)) + " |")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------ figures
def _pyplot():
    """matplotlib.pyplot on the Agg backend (the one place that selects it: no display needed)."""
    import matplotlib

    if matplotlib.get_backend().lower() != "agg":
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure(nrows: int = 1, ncols: int = 1, **kw: Any) -> tuple[Any, Any]:
    """A new matplotlib figure and its axes on the Agg backend: ``plt.subplots(nrows, ncols, **kw)``.

    Args:
      nrows, ncols: the axes grid.
      **kw: passed on (``figsize``, ``sharex``, ``subplot_kw={"projection": "3d"}``, ``layout``, ...).

    Returns:
      (fig, axes); save it with :func:`save_figure`, which closes it.
    """
    for name, v in (("nrows", nrows), ("ncols", ncols)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < 1:
            raise ValueError(f"figure: {name} must be an int >= 1, got {v!r}")
    return _pyplot().subplots(nrows, ncols, **kw)


def save_figure(fig: Any, path: str | os.PathLike, *, dpi: int = 110) -> Path:
    """Writes ``fig`` as a PNG to ``path`` atomically and closes it.

    Args:
      fig: a matplotlib figure (from :func:`figure`).
      path: the ``.png`` file (its folder is created).
      dpi: resolution.

    Returns:
      ``path``.
    """
    plt = _pyplot()
    try:
        path = Path(path)
        if path.suffix.lower() != ".png":
            raise ValueError(f"save_figure: path must name a .png file, got {str(path)!r}")
        if not hasattr(fig, "savefig"):
            raise ValueError(f"save_figure: fig must be a matplotlib figure, got {type(fig).__name__}")
        if isinstance(dpi, bool) or not isinstance(dpi, numbers.Real) or not dpi > 0:
            raise ValueError(f"save_figure: dpi must be > 0, got {dpi!r}")
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi)
        return atomic_write_bytes(path, buf.getvalue())
    finally:
        if hasattr(fig, "savefig"):
            plt.close(fig)


# ------------------------------------------------------------------------------------------- report
_MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".gif": "image/gif",
         ".svg": "image/svg+xml", ".webp": "image/webp"}

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; line-height: 1.45;
       max-width: 72rem; margin: 2rem auto; padding: 0 1rem; color: #1b1b1b; background: #fff; }
h1, h2, h3 { line-height: 1.2; }
h2 { border-bottom: 1px solid #ddd; padding-bottom: .2rem; margin-top: 2.2rem; }
table { border-collapse: collapse; margin: 1rem 0; font-size: .9rem; display: block; overflow-x: auto; }
th, td { border: 1px solid #ccc; padding: .25rem .55rem; text-align: right; white-space: nowrap; }
th { background: #f3f3f3; }
td:first-child, th:first-child { text-align: left; }
tr:nth-child(even) td { background: #fafafa; }
img { max-width: 100%; height: auto; display: block; margin: .6rem 0; }
code, pre { font-family: ui-monospace, SFMono-Regular, Menlo, Consolas, monospace; font-size: .88em; }
pre { background: #f6f6f6; padding: .6rem; overflow-x: auto; }
"""

# src="..." of any element (an <img> from ![](..) or raw HTML); markdown writes double quotes.
_SRC = re.compile(r"""(<[a-zA-Z][^<>]*?\ssrc=)(["'])(.*?)\2""", re.IGNORECASE | re.DOTALL)
_REMOTE = re.compile(r"^(?:[a-z][a-z0-9+.-]*:)?//", re.IGNORECASE)


def _embed_sources(body: str, base: Path, where: Path) -> str:
    """Replaces every ``src`` of ``body`` by a ``data:`` URI of the file it names (relative to ``base``)."""

    def embed(m: re.Match) -> str:
        src = html.unescape(m.group(3)).strip()
        if src.startswith("data:"):
            return m.group(0)
        if _REMOTE.match(src):
            raise ValueError(f"write_report {where}: {src!r} would be fetched at view time; "
                             "reference a local file (it is embedded) instead")
        if src.startswith("file:"):
            raise ValueError(f"write_report {where}: {src!r}: give the file relative to the report folder")
        file = base / unquote(src.split("#", 1)[0].split("?", 1)[0])
        mime = _MIME.get(file.suffix.lower())
        if mime is None:
            raise ValueError(f"write_report {where}: cannot embed {src!r}: not an image file "
                             f"(known: {sorted(_MIME)})")
        if not file.is_file():
            raise ValueError(f"write_report {where}: image {src!r} not found (looked for {file})")
        data = base64.b64encode(file.read_bytes()).decode("ascii")
        return f'{m.group(1)}{m.group(2)}data:{mime};base64,{data}{m.group(2)}'

    return _SRC.sub(embed, body)


def _page_html(title: str, markdown: str, base: str | os.PathLike) -> str:
    """The self-contained HTML page of ``markdown`` (tables; images relative to ``base`` embedded)."""
    import markdown as md

    base = Path(base)
    body = md.markdown(markdown, extensions=["tables", "fenced_code", "sane_lists"], output_format="html")
    body = _embed_sources(body, base, base / "report.html")
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
            "<link rel=\"icon\" href=\"data:,\">\n"
            f"<title>{html.escape(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n<main>\n"
            f"{body}\n</main>\n</body>\n</html>\n")


def write_report(out_dir: str | os.PathLike, title: str, markdown: str) -> Path:
    """Writes ``out_dir/report.md`` and the self-contained ``out_dir/report.html`` from one Markdown text.

    The Markdown file is ``# title`` followed by ``markdown``; the HTML page renders the same text
    (tables included) with every image it references (``![..](fig.png)`` relative to ``out_dir``)
    embedded as a ``data:`` URI and inline CSS, so it opens offline and fetches nothing. An image that
    does not exist, or a remote one, is a ValueError naming it (checked before anything is written).

    Args:
      out_dir: the run folder (created).
      title: the page title.
      markdown: the body (Python-Markdown with the tables extension; links relative to ``out_dir``).

    Returns:
      the path of ``report.html``.
    """
    out_dir = Path(out_dir)
    if not isinstance(title, str) or not title.strip():
        raise ValueError(f"write_report: title must be a non-empty str, got {title!r}")
    if not isinstance(markdown, str):
        raise ValueError(f"write_report: markdown must be a str, got {type(markdown).__name__}")
    text = f"# {title}\n\n{markdown.strip()}\n"
    page = _page_html(title, text, out_dir)
    atomic_write_text(out_dir / "report.md", text)
    return atomic_write_text(out_dir / "report.html", page)
