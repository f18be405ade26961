"""The host reporting layer (``jaxclutter.utils.report``): tables, metrics JSON, progress, figures, report pages.

Tables are checked by rendering them with Python-Markdown (an independent parser) and reading the cells
back; report pages by parsing the HTML with the standard library's parser.
"""

import base64
import dataclasses
import html.parser
import io
import json
import re
from pathlib import Path

import markdown as md
import numpy as np
import pytest

from jaxclutter.utils import report
from jaxclutter.utils.bench import machine

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


class _Page(html.parser.HTMLParser):
    """Collects table cells, every src/href attribute and the <img> sources of an HTML page."""

    def __init__(self):
        super().__init__()
        self.cells, self.imgs, self.refs, self._cell = [], [], [], None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.imgs.append(a.get("src"))
        self.refs += [v for k, v in attrs if k in ("src", "href") and v is not None]
        if tag in ("td", "th"):
            self._cell = ""

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self.cells.append(self._cell.strip())
            self._cell = None


def _cells(table_md: str) -> list[str]:
    page = _Page()
    page.feed(md.markdown(table_md, extensions=["tables"]))
    return page.cells


# ------------------------------------------------------------------------------------------- tables
def test_markdown_table_renders_as_a_table_with_the_default_formats():
    t = report.markdown_table(["name", "n", "rate", "missing", "none"],
                              [["a|b", 3, 0.123456, float("nan"), None], ["c", np.int64(12), np.float32(2.5), 1e9, True]])
    assert not t.endswith("\n") and len(t.splitlines()) == 4
    assert _cells(t) == ["name", "n", "rate", "missing", "none",
                         "a|b", "3", "0.1235", "-", "",
                         "c", "12", "2.5", "1e+09", "True"]


def test_markdown_table_fmt_spec_callable_and_per_column():
    rows = [["x", 1.0, 0.5], ["y", 2.25, 0.125]]
    assert _cells(report.markdown_table(["k", "a", "b"], rows, fmt=".2f"))[3:] == ["x", "1.00", "0.50", "y", "2.25", "0.12"]
    per_col = report.markdown_table(["k", "a", "b"], rows, fmt=[str.upper, None, lambda v: f"{100 * v:.0f} %"])
    assert _cells(per_col)[3:] == ["X", "1", "50 %", "Y", "2.25", "12 %"]
    assert _cells(report.markdown_table(["only"], []))[0] == "only"


@pytest.mark.parametrize("header, rows, fmt, match", [
    (["a", "b"], [[1, 2], [3]], None, "row 1 has 1 cells, the header 2"),
    ([], [], None, "header"),
    ("ab", [["x", "y"]], None, "header"),
    (["a"], [[1]], [None, None], "fmt has 2 entries for 1 columns"),
    (["a"], [5], None, "row 0 must be a sequence"),
    (["a"], "rows", None, "rows must be a sequence"),
])
def test_markdown_table_rejects_bad_input(header, rows, fmt, match):
    with pytest.raises(ValueError, match=match):
        report.markdown_table(header, rows, fmt=fmt)


# ------------------------------------------------------------------------------------------ metrics
@dataclasses.dataclass(frozen=True)
class _Cfg:
    steps: int = 3
    data: Path = Path("in/data.npz")


def test_write_metrics_adds_machine_and_config_and_writes_paths_relative_to_the_json(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    target = tmp_path / "run" / "sub" / "metrics.json"
    metrics = {"rate": np.float32(2.5), "rows": np.arange(3),
               "ckpt": tmp_path / "run" / "sub" / "ckpt" / "best",       # below the JSON's folder
               "nested": {"paths": [Path("run/data.npz")], "s": "run/sub/x"},  # relative to cwd; str untouched
               "outside": tmp_path / "elsewhere" / "f.bin"}
    path = report.write_metrics(target, metrics, config=_Cfg())
    assert path == target
    saved = json.loads(target.read_text())
    assert set(saved["machine"]) == set(machine()) and saved["machine"]["backend"] == "cpu"
    for key in ("versions", "cpu", "cpu_count", "backend", "device_kind", "devices", "x64", "loadavg"):
        assert key in saved["machine"], key
    assert saved["config"] == {"steps": 3, "data": "../../in/data.npz"}
    assert saved["rate"] == 2.5 and saved["rows"] == [0, 1, 2]
    assert saved["ckpt"] == "ckpt/best"
    assert saved["nested"] == {"paths": ["../data.npz"], "s": "run/sub/x"}
    assert saved["outside"] == "../../elsewhere/f.bin"
    # each written path leads back to the original file from the JSON's folder
    assert (target.parent / saved["outside"]).resolve() == (tmp_path / "elsewhere" / "f.bin").resolve()
    assert sorted(p.name for p in target.parent.iterdir()) == ["metrics.json"]  # no temp file left behind
    assert json.loads(report.write_metrics(tmp_path / "m.json", {}, config={"k": 1}).read_text())["config"] == {"k": 1}


@pytest.mark.parametrize("path, metrics, match", [
    ("m.json", [("rate", 1.0)], "metrics must be a dict, got list"),
    ("m.json", None, "metrics must be a dict"),
    ("m.txt", {"a": 1}, "must name a .json file"),
    ("m.json", {"machine": "mine"}, r"may not hold the key\(s\) \['machine'\]"),
    ("m.json", {1: 2}, "keys must be str"),
])
def test_write_metrics_rejects_bad_input(tmp_path, path, metrics, match):
    with pytest.raises(ValueError, match=match):
        report.write_metrics(tmp_path / path, metrics)
    assert list(tmp_path.iterdir()) == []


def test_relpath_uses_slashes_and_dotdot():
    assert report.relpath("/a/b/c.png", "/a") == "b/c.png"
    assert report.relpath("/a/x.png", "/a/b") == "../x.png"


# ----------------------------------------------------------------------------------------- progress
def test_silent_accepts_every_form_of_the_progress_call():
    assert report.silent("status") is None and report.silent("stage", 1, 2) is None
    assert report.silent("stage", done=1, total=2) is None


def test_tqdm_progress_draws_one_bar_per_counted_stage_and_closes_them():
    from tqdm import tqdm

    before = set(tqdm._instances)
    stream = io.StringIO()
    with report.tqdm_progress(file=stream) as progress:
        progress("status line one")
        for i in range(1, 4):
            progress("train", i, 3)
        progress("label", 2, 5)          # left unfinished: closed on exit
        progress("train", 1, 2)          # a finished stage may run again: a new bar
        assert len(set(tqdm._instances) - before) == 2
    assert set(tqdm._instances) - before == set()
    text = stream.getvalue()
    assert "status line one\n" in text
    assert re.search(r"train: 100%.*3/3", text), text
    assert re.search(r"label:  40%.*2/5", text), text
    with report.tqdm_progress(file=io.StringIO()) as progress:
        for bad, match in (((3,), "stage must be a str"), (("s", -1, 2), "done must be an int >= 0"),
                           (("s", 1, 2.5), "total must be an int >= 0")):
            with pytest.raises(ValueError, match=match):
                progress(*bad)


# ------------------------------------------------------------------------------------------ figures
def test_save_figure_writes_a_png_atomically_and_closes_the_figure(tmp_path):
    import matplotlib
    import matplotlib.pyplot as plt

    fig, ax = report.figure(figsize=(2, 1.5))
    assert matplotlib.get_backend().lower() == "agg"
    ax.plot([0, 1], [1, 0])
    path = report.save_figure(fig, tmp_path / "f" / "line.png", dpi=50)
    assert path.read_bytes()[:8] == PNG_MAGIC and fig.number not in plt.get_fignums()
    assert sorted(p.name for p in path.parent.iterdir()) == ["line.png"]
    fig, axes = report.figure(1, 2)
    assert len(axes) == 2
    with pytest.raises(ValueError, match="must name a .png file"):
        report.save_figure(fig, tmp_path / "line.pdf")
    assert fig.number not in plt.get_fignums()  # closed even when the path is refused
    with pytest.raises(ValueError, match="nrows must be an int >= 1"):
        report.figure(0)
    with pytest.raises(ValueError, match="fig must be a matplotlib figure"):
        report.save_figure("not a figure", tmp_path / "x.png")


# ------------------------------------------------------------------------------------------- report
def _small_report(tmp_path):
    fig, ax = report.figure(figsize=(2, 1.5))
    ax.plot([0, 1, 2], [0, 1, 4])
    report.save_figure(fig, tmp_path / "figs" / "curve.png", dpi=40)
    fig, ax = report.figure(figsize=(1.5, 1.5))
    ax.imshow(np.eye(3))
    report.save_figure(fig, tmp_path / "eye.png", dpi=40)
    body = ("Intro with a table.\n\n" + report.markdown_table(["method", "error"], [["A", 0.5], ["B", 0.25]]) +
            "\n\n![curve](figs/curve.png)\n\nSome text, then ![eye](eye.png) inline.\n")
    return report.write_report(tmp_path, "Small <report>", body)


def test_write_report_embeds_every_image_and_fetches_nothing(tmp_path):
    page_path = _small_report(tmp_path)
    assert page_path == tmp_path / "report.html"
    text_md = (tmp_path / "report.md").read_text()
    assert text_md.startswith("# Small <report>\n\n") and "![curve](figs/curve.png)" in text_md
    page_html = page_path.read_text()
    page = _Page()
    page.feed(page_html)
    assert page.cells == ["method", "error", "A", "0.5", "B", "0.25"]
    assert len(page.imgs) == 2
    for src, file in zip(page.imgs, ("figs/curve.png", "eye.png")):
        head, data = src.split(",", 1)
        assert head == "data:image/png;base64"
        assert base64.b64decode(data) == (tmp_path / file).read_bytes()
    assert all(ref.startswith("data:") for ref in page.refs), page.refs
    assert not re.search(r"https?:|//[a-z]", page_html.replace("data:", ""), re.IGNORECASE)
    assert "<title>Small &lt;report&gt;</title>" in page_html
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eye.png", "figs", "report.html", "report.md"]


def test_write_report_names_a_missing_image_and_writes_nothing(tmp_path):
    with pytest.raises(ValueError, match=r"image 'figs/nope\.png' not found.*nope\.png"):
        report.write_report(tmp_path, "t", "![x](figs/nope.png)\n")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("body, match", [
    ("![x](https://example.org/x.png)", "would be fetched at view time"),
    ('<img src="//cdn.example.org/x.png">', "would be fetched at view time"),
    ("![x](data.json)", "not an image file"),
])
def test_write_report_refuses_remote_or_unknown_sources(tmp_path, body, match):
    (tmp_path / "data.json").write_text("{}")
    with pytest.raises(ValueError, match=match):
        report.write_report(tmp_path, "t", body)


def test_write_report_rejects_bad_title_and_markdown(tmp_path):
    with pytest.raises(ValueError, match="title must be a non-empty str"):
        report.write_report(tmp_path, "", "x")
    with pytest.raises(ValueError, match="markdown must be a str"):
        report.write_report(tmp_path, "t", ["x"])


def test_code_blocks_that_mention_src_are_left_alone(tmp_path):
    report.write_report(tmp_path, "t", '```\n<img src="missing.png">\n```\n')
    assert "<code>&lt;img src=&quot;missing.png&quot;&gt;" in (tmp_path / "report.html").read_text()
