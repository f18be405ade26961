"""``jaxclutter reproduce``: the report pages and summary on a stand-in chapter, the kinematics and
dynamics chapters, and the CLI's error handling."""

import base64
import json
import re

import numpy as np
import pytest

from jaxclutter import reproduce
from jaxclutter.cli import main
from jaxclutter.ik.experiment import KinematicsConfig, run
from jaxclutter.utils import report

CALLS = []


def _chapter(outdir, quick, progress):
    """A stand-in chapter: a figure linked the old way (``<outdir.name>/...``, from the report folder) and
    one linked from its own folder, a table, metrics, and both progress forms (a bare status string)."""
    progress("status only")
    progress("steps", 1, 2)
    for name, n in (("old.png", 3), ("sub/new.png", 4)):
        fig, ax = report.figure(figsize=(1.5, 1.5))
        ax.imshow(np.eye(n))
        report.save_figure(fig, outdir / name, dpi=30)
    report.write_metrics(outdir / "metrics.json", {"quick": quick, "value": 0.5})
    md = (report.markdown_table(["case", "value"], [["a", 0.5]]) +
          f"\n\n![old]({outdir.name}/old.png)\n\n![new](sub/new.png)\n\n[metrics](metrics.json)\n")
    return reproduce.ChapterResult("Stand-in chapter", md, ["value 0.5"], {"value": 0.5})


def _own_page_chapter(outdir, quick, progress):
    """A chapter that writes its own page (kept by reproduce) and hands back a short section."""
    report.write_report(outdir, "Own page", "The chapter's own, longer page.")
    return reproduce.ChapterResult("Own", "Short section.", [], {})


def _recording(stage, done=0, total=0):
    CALLS.append((stage, done, total))


def _embedded_images(page):
    srcs = re.findall(r'<img [^>]*src="([^"]+)"', page.read_text())
    return [base64.b64decode(s.split(",", 1)[1]) for s in srcs if s.startswith("data:image/png;base64,")], srcs


def test_run_writes_both_report_pages_and_the_summary(tmp_path, monkeypatch):
    monkeypatch.setattr(reproduce, "CHAPTERS", [("alpha", f"{__name__}:_chapter"),
                                                ("own", f"{__name__}:_own_page_chapter")])
    CALLS.clear()
    page = reproduce.run(tmp_path / "out", quick=True, progress=_recording)
    out = tmp_path / "out"
    assert page == out / "report.html" and (out / "report.md").read_text().startswith(f"# {reproduce.TITLE}")
    assert ("[alpha] status only", 0, 0) in CALLS and ("[alpha] steps", 1, 2) in CALLS
    assert ("[alpha] running (quick) ...", 0, 0) in CALLS
    pngs = {(out / "alpha" / n).read_bytes() for n in ("old.png", "sub/new.png")}
    for p in (out / "report.html", out / "alpha" / "report.html"):
        images, srcs = _embedded_images(p)
        assert set(images) == pngs and len(srcs) == 2, p
    top_md, chapter_md = (out / "report.md").read_text(), (out / "alpha" / "report.md").read_text()
    assert "](alpha/old.png)" in top_md and "](alpha/sub/new.png)" in top_md and "](alpha/metrics.json)" in top_md
    assert "](old.png)" in chapter_md and "](sub/new.png)" in chapter_md and "](metrics.json)" in chapter_md
    assert "The chapter's own, longer page." in (out / "own" / "report.html").read_text()  # kept
    assert "Short section." in (out / "report.html").read_text()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["machine"]["backend"] == "cpu" and "meta" not in summary
    assert summary["chapters"]["alpha"]["report"] == "alpha/report.html"
    assert summary["chapters"]["alpha"]["metrics"] == "alpha/metrics.json"
    assert summary["chapters"]["alpha"]["summary"] == ["value 0.5"] and summary["config"]["quick"] is True


def _chapter_with_missing_figure(outdir, quick, progress):
    return reproduce.ChapterResult("Broken", "![gone](gone.png)", [], {})


def test_a_missing_figure_stops_the_run_and_is_named(tmp_path, monkeypatch):
    monkeypatch.setattr(reproduce, "CHAPTERS", [("broken", f"{__name__}:_chapter_with_missing_figure"),
                                                ("alpha", f"{__name__}:_chapter")])
    with pytest.raises(ValueError, match="gone.png"):
        reproduce.run(tmp_path, quick=True)
    assert not (tmp_path / "alpha").exists()  # stopped before the next chapter


def test_cli_reproduce_reports_progress_on_stderr_and_the_pages_on_stdout(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(reproduce, "CHAPTERS", [("alpha", f"{__name__}:_chapter")])
    assert main(["reproduce", "--quick", "--only", "alpha", "--out", str(tmp_path)]) == 0
    cap = capsys.readouterr()
    assert f"report written to {tmp_path / 'report.html'} and {tmp_path / 'report.md'}" in cap.out
    assert "[alpha] running (quick) ..." in cap.err and "[alpha] status only" in cap.err


def test_kinematics_chapter_writes_metrics_and_figures(tmp_path):
    cfg = KinematicsConfig(n_planar=64, n_jaco=16, n_unreachable=32, horizon=300, seed=1)
    m = run(cfg, tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["planar3"]["none"]["success_rate"] == m["planar3"]["none"]["success_rate"]
    for name in ("planar3", "jaco2"):
        for sec in ("none", "manipulability", "joint_limits"):
            s = m[name][sec]
            # Reachable goals (FK images of joint vectors inside the limits) are reached.
            assert s["success_rate"] >= 0.9, (name, sec, s)
            assert s["iterations_per_s"] > 0
    # Every goal 3.2-4 m away is beyond the 3 m reach and must be reported as a failure.
    assert m["planar3"]["unreachable_reported_failed_rate"] == 1.0
    assert m["planar3"]["manipulability"]["w_m_final_mean"] > m["planar3"]["none"]["w_m_final_mean"]
    assert (tmp_path / "clik_convergence.png").stat().st_size > 0
    assert (tmp_path / "planar3_example.png").stat().st_size > 0
    assert "| jaco2 | pose | none |" in (tmp_path / "report.md").read_text()
    images, _ = _embedded_images(tmp_path / "report.html")  # the chapter's own page, figures embedded
    assert set(images) == {(tmp_path / n).read_bytes() for n in ("clik_convergence.png", "planar3_example.png")}
    assert saved["config"]["n_planar"] == 64 and "backend" in saved["machine"] and "meta" not in saved


def test_dynamics_chapter_writes_metrics_and_tables(tmp_path):
    """planar3 (3 revolute joints, z-axes parallel to gravity): n_b = 3 n - 2 = 7; Y pi equals rnea."""
    from jaxclutter.dynamics.experiment import DynamicsConfig, run as run_dynamics

    cfg = DynamicsConfig(robot="planar3", samples=200, n_check=20, n_stack=50)
    m = run_dynamics(cfg, tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["planar3"]["n_b"] == m["planar3"]["n_b"] == 7
    assert saved["config"]["samples"] == 200
    assert m["regressor_check"]["max_abs_Ypi_minus_rnea_Nm"] < 1e-9 * max(1.0, m["regressor_check"]["max_abs_tau_Nm"])
    assert "n_b = 7" in (tmp_path / "base_parameters_planar3.md").read_text()
    assert "Regressor check" in (tmp_path / "report.md").read_text()
    assert "<td>beta_1</td>" in (tmp_path / "report.html").read_text()  # the table rendered on the page
    assert "backend" in saved["machine"] and "meta" not in saved
    with pytest.raises(ValueError, match="robot must be one of"):
        run_dynamics(DynamicsConfig(robot="ur5"), tmp_path / "bad")
    assert not (tmp_path / "bad").exists()


def test_cli_rejects_unknown_chapter(tmp_path, capsys):
    assert main(["reproduce", "--quick", "--only", "no_such_chapter", "--out", str(tmp_path)]) == 2
    assert "unknown chapter" in capsys.readouterr().err


def test_cli_help_lists_subcommands(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for cmd in ("reproduce", "workspace", "dynamics", "collision"):
        assert cmd in out


def test_npz_bytes_round_trip_stored_and_deflated(tmp_path):
    import numpy as np

    from jaxclutter.utils.io import atomic_write_bytes, npz_bytes

    arrays = {"a": np.arange(1000, dtype=np.int16), "b": np.linspace(0, 1, 7), "s": np.asarray('{"k": 1}')}
    sizes = {}
    for level in (None, 1, 6):
        path = atomic_write_bytes(tmp_path / f"x{level}.npz", npz_bytes(arrays, level))
        sizes[level] = path.stat().st_size
        with np.load(path) as z:
            assert set(z.files) == set(arrays)
            for k, v in arrays.items():
                np.testing.assert_array_equal(z[k], v)
    assert sizes[6] < sizes[None] and sizes[1] < sizes[None]
