"""Report pages as a person sees them: each kind is loaded in headless Chromium, offline.

A copy of the page gets, first in its <head>, a Content-Security-Policy that allows only inline styles
and ``data:`` images (so anything the page would fetch is blocked and logged) and a small script that
records script errors, ``console.error`` calls and failed resources, and on ``load`` writes every
image's ``naturalWidth``/``naturalHeight`` into the DOM; ``--dump-dom`` returns that DOM. A page
passes when nothing was logged to the console, no error was recorded and every image decoded with a
size. The checker is itself tested on a page with a broken image and one with a script error.

Chromium is Debian's package (``make test`` installs it); without it the test fails, unless the
machine has no apt-get to install it with, where it is skipped with that reason.
"""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from jaxclutter.utils import report

# Chromium starts in ~1-4 s; a page that takes this long has hung (a second try would not help).
CHROMIUM_TIMEOUT_S = 120
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-extensions", "--enable-logging=stderr", "--v=0", "--dump-dom"]

_PROBE = """<meta http-equiv="Content-Security-Policy"
 content="default-src 'none'; img-src data:; style-src 'unsafe-inline'; script-src 'unsafe-inline'">
<script>
(function () {
  var errors = [];
  window.addEventListener("error", function (e) {
    var t = e.target;
    errors.push(t && t !== window && t.tagName
      ? "resource " + t.tagName + " " + String(t.src || t.href || "").slice(0, 120)
      : "script " + e.message);
  }, true);
  console.error = function () { errors.push("console.error " + Array.prototype.join.call(arguments, " ")); };
  window.addEventListener("load", function () {
    var imgs = Array.prototype.map.call(document.images, function (i) {
      return {src: i.getAttribute("src").slice(0, 40), complete: i.complete, w: i.naturalWidth, h: i.naturalHeight};
    });
    var pre = document.createElement("pre");
    pre.id = "browser-check";
    pre.textContent = JSON.stringify({images: imgs, errors: errors});
    document.body.appendChild(pre);
  });
})();
</script>
"""


@pytest.fixture(scope="module")
def chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe:
        return exe
    if shutil.which("apt-get") is None:
        pytest.skip("chromium is not installed and this machine has no apt-get to install it with: "
                    "report pages are not checked in a browser here")
    pytest.fail("chromium is not installed: `make test` installs it (apt-get install -y chromium)")


def load_page(chromium: str, page: Path, profile: Path) -> dict:
    """Loads a copy of ``page`` (beside it, so relative sources resolve alike) with the probe.

    Returns:
      {"images": [{src, complete, w, h}], "errors": [...], "console": [console lines Chromium logged]}.
    """
    text = page.read_text()
    head = re.search(r"<head[^>]*>", text, re.IGNORECASE)
    assert head is not None, f"{page} has no <head>"
    probe = page.with_name(f".browser-check-{page.name}")
    probe.write_text(text[:head.end()] + _PROBE + text[head.end():])
    try:
        run = subprocess.run([chromium, *FLAGS, f"--user-data-dir={profile}", probe.resolve().as_uri()],
                             capture_output=True, text=True, timeout=CHROMIUM_TIMEOUT_S)
    finally:
        probe.unlink()
    assert run.returncode == 0, f"chromium exited with {run.returncode}: {run.stderr[-2000:]}"
    found = re.search(r'<pre id="browser-check">(.*?)</pre>', run.stdout, re.DOTALL)
    assert found is not None, f"the probe did not run on {page}; chromium said: {run.stderr[-2000:]}"
    result = json.loads(html.unescape(found.group(1)))
    result["console"] = [line for line in run.stderr.splitlines() if ":CONSOLE" in line]
    return result


def problems(result: dict) -> list[str]:
    """What a person would see as wrong: console messages, errors, images that did not decode."""
    bad = [f"console: {c}" for c in result["console"]] + [f"error: {e}" for e in result["errors"]]
    bad += [f"image {i['src']!r} broken (complete={i['complete']}, {i['w']}x{i['h']})"
            for i in result["images"] if not (i["complete"] and i["w"] > 0 and i["h"] > 0)]
    return bad


def assert_page_ok(chromium: str, page: Path, profile: Path, images: int) -> None:
    result = load_page(chromium, page, profile)
    assert problems(result) == [], problems(result)
    assert len(result["images"]) == images, result["images"]


def _chapter_page(folder: Path) -> Path:
    """A chapter-style run folder: a table and two figures (one in a sub-folder) via write_report."""
    fig, ax = report.figure(figsize=(3, 2))
    ax.plot(np.arange(5), np.arange(5) ** 2, marker="o")
    report.save_figure(fig, folder / "figures" / "curve.png", dpi=60)
    fig, ax = report.figure(figsize=(2, 2))
    ax.imshow(np.random.default_rng(0).random((8, 8)))
    report.save_figure(fig, folder / "map.png", dpi=60)
    body = ("Numbers:\n\n" + report.markdown_table(["method", "rmse [Nm]", "ok"], [["OLS", 0.12, True], ["WLS", 0.08, True]])
            + "\n\n![curve](figures/curve.png)\n\n![map](map.png)\n")
    return report.write_report(folder, "Chapter page", body)


def test_a_write_report_page_loads_with_every_image(chromium, tmp_path):
    assert_page_ok(chromium, _chapter_page(tmp_path / "run"), tmp_path / "profile", images=2)


def test_the_checker_catches_a_broken_image(chromium, tmp_path):
    page = _chapter_page(tmp_path / "run")
    text = page.read_text()
    start = text.index("data:image/png;base64,") + len("data:image/png;base64,")
    page.write_text(text[:start] + "iVBORw0KGgoAAAAN" + text[text.index('"', start):])  # a PNG cut short
    result = load_page(chromium, page, tmp_path / "profile")
    assert len(result["images"]) == 2 and [i["w"] for i in result["images"]][0] == 0
    assert any("broken" in p for p in problems(result)), result


def test_the_checker_catches_a_missing_file_and_a_script_error(chromium, tmp_path):
    page = tmp_path / "page.html"
    page.write_text('<!DOCTYPE html><html><head><title>t</title></head><body><img src="gone.png">'
                    '<script>undefinedFunction();</script></body></html>')
    result = load_page(chromium, page, tmp_path / "profile")
    found = problems(result)
    assert any("undefinedFunction" in p and p.startswith("error: script") for p in found), found
    assert any("undefinedFunction" in p and p.startswith("console:") for p in found), found
    assert any("gone.png" in p and "broken" in p for p in found), found
    assert any("gone.png" in p and "Content Security Policy" in p for p in found), found  # a fetch is blocked


def test_the_checker_catches_a_console_error(chromium, tmp_path):
    page = tmp_path / "page.html"
    page.write_text('<!DOCTYPE html><html><head><title>t</title></head><body><p>x</p>'
                    '<script>console.error("something failed");</script></body></html>')
    assert problems(load_page(chromium, page, tmp_path / "profile")) == ["error: console.error something failed"]


def _stand_in_chapter(outdir, quick, progress):
    """A chapter for ``reproduce.run``: its figure and table, linked from its own folder."""
    from jaxclutter.reproduce import ChapterResult

    fig, ax = report.figure(figsize=(2, 2))
    ax.bar(["a", "b"], [1.0, 2.0])
    report.save_figure(fig, outdir / "bars.png", dpi=50)
    body = report.markdown_table(["case", "value"], [["a", 1.0], ["b", 2.0]]) + "\n\n![bars](bars.png)\n"
    return ChapterResult("Stand-in chapter", body, [], {})


def test_the_reproduce_pages_load_with_every_image(chromium, tmp_path, monkeypatch):
    from jaxclutter import reproduce

    monkeypatch.setattr(reproduce, "CHAPTERS", [("one", f"{__name__}:_stand_in_chapter"),
                                                ("two", f"{__name__}:_stand_in_chapter")])
    top = reproduce.run(tmp_path / "out", quick=True)
    assert_page_ok(chromium, top, tmp_path / "profile", images=2)
    assert_page_ok(chromium, tmp_path / "out" / "one" / "report.html", tmp_path / "profile", images=1)
