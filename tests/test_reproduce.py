"""``softlanding reproduce``: the smoke-size run of every registered study, the report, the cache,
failures and bad input. The report is opened in headless Chromium when it is installed (``.ci/run``
installs it)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import pytest
from typer.testing import CliRunner

from softlanding.cli import app
from softlanding.errors import ParameterError
from softlanding.thesis import report_studies
from softlanding.thesis.reproduce import Comparison, Study, reproduce


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    run = reproduce(out, size="smoke", progress=False)
    return run


def test_smoke_run_covers_every_study(smoke_run):
    assert [o.key for o in smoke_run.outcomes] == [s.key for s in report_studies.STUDIES]
    failed = {o.key: o.message.splitlines()[0] for o in smoke_run.failed}
    assert not failed, failed
    assert smoke_run.report.exists()
    res = json.loads((smoke_run.out_dir / "results.json").read_text())
    assert res["ok"] and len(res["studies"]) == len(report_studies.STUDIES)
    # every figure exists as PNG and SVG, every table as CSV
    for o in smoke_run.outcomes:
        for f in o.figures:
            assert (smoke_run.out_dir / f.png).stat().st_size > 1000
            assert (smoke_run.out_dir / f.svg).read_text().lstrip().startswith("<?xml")
        for p in o.tables.values():
            assert (smoke_run.out_dir / p).read_text().count("\n") >= 2


def test_report_links_resolve(smoke_run):
    text = smoke_run.report.read_text()
    assert text.count("<img ") == sum(len(o.figures) for o in smoke_run.outcomes)
    for href in re.findall(r"href='([^']+)'", text):
        if href.startswith("#"):
            assert f"id='{href[1:]}'" in text, href
        else:
            assert (smoke_run.out_dir / href).exists(), href


def test_published_numbers_are_compared(smoke_run):
    comps = {c.quantity: c for c in smoke_run.comparisons()}
    c = comps["uncontrolled making contact velocity"]
    assert c.thesis == -1.572 and c.within  # within the 5 % of issue 2
    assert abs(c.relative_difference) < 0.05


#: Published numbers the smoke run misses, measured (main at 4645c8b and this change): Algorithm 4.4
#: run to its own end removes more than the thesis' d = 6 (see docs/reproduction.md); the printed
#: replacement vectors (C.3), (C.4), (C.6) are 1.31, 0.90, 0.37 from ours (relative; judged at 0.25:
#: the second pass is ill-determined, the printed vector replicates our sensitivity to 1.2-1.7 mA
#: against chi_tol = 1 mA); and the four-pulse current of RAM-JA is no closer to RAM-GP's than
#: RAM-FK's is (rms 0.024 against 0.019 of the range; flux and position hold). Every other judged,
#: deterministic comparison is within its tolerance.
KNOWN_MISS = {
    ("appC_reduction", "making: d where Algorithm 4.4 stops by itself"),
    ("appC_reduction", "breaking: d where Algorithm 4.4 stops by itself"),
    ("appC_reduction", "making: replacement vector (C.3) of pass 2, relative distance"),
    ("appC_reduction", "breaking: replacement vector (C.4) of pass 2, relative distance"),
    ("appC_reduction", "breaking: replacement vector (C.6) of pass 3, relative distance"),
    ("ch2_four_pulse", "four-pulse current: RAM-JA and RAM-GP closer to each other than either to RAM-FK"),
}


def _timed(c) -> bool:
    """Run-time comparisons depend on the machine and its load: reported, not judged here."""
    return any(w in c.quantity for w in ("run time", "run-time", "solve time", "slower", "faster", "wall time"))


def test_every_deterministic_comparison(smoke_run):
    """Each judged comparison that does not measure time is within its tolerance, except the known
    misses above (a new miss fails, and so does a known miss that is now within: update the list)."""
    judged = [(o.key, c) for o in smoke_run.outcomes for c in o.comparisons if c.within is not None and not _timed(c)]
    misses = {(key, c.quantity) for key, c in judged if c.within is False}
    assert misses == KNOWN_MISS, sorted(misses ^ KNOWN_MISS)
    assert len(judged) >= 30  # measured: 32 judged, 30 within, at smoke size


def test_second_run_uses_the_cache(smoke_run, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(smoke_run.out_dir, out)  # keep the module's report intact for the other tests
    run = reproduce(out, size="smoke", only=["5"], progress=False)
    assert run.ok and all(o.cached for o in run.outcomes)  # nothing recomputed (no wall-clock assert)


def test_cache_of_other_code_is_recomputed(tmp_path, monkeypatch):
    """A finished study is reused only by the code that computed it: after an upgrade or an edit
    (another code stamp) it runs again instead of showing the old numbers."""
    calls = []

    def fine(ctx):
        calls.append(1)
        ctx.compare("another number", 2.0, 2.02, "m", 0.05)

    from softlanding.thesis import reproduce as R

    monkeypatch.setattr(report_studies, "STUDIES", [Study("x_fine", "9", "Fine study", fine)])
    reproduce(tmp_path, size="smoke", progress=False)
    assert [o.cached for o in reproduce(tmp_path, size="smoke", progress=False).outcomes] == [True]
    monkeypatch.setattr(R, "code_stamp", lambda: "another-version")
    run = reproduce(tmp_path, size="smoke", progress=False)
    assert [o.cached for o in run.outcomes] == [False] and len(calls) == 2


def test_failing_study_is_reported_and_others_still_run(tmp_path, monkeypatch):
    def broken(ctx):
        ctx.compare("a number", 1.0, 1.5, "m", 0.1)
        raise RuntimeError("solver exploded at t = 3 ms")

    def fine(ctx):
        ctx.compare("another number", 2.0, 2.02, "m", 0.05)

    monkeypatch.setattr(
        report_studies,
        "STUDIES",
        [Study("x_broken", "9", "Broken study", broken), Study("x_fine", "9", "Fine study", fine)],
    )
    run = reproduce(tmp_path, size="smoke", progress=False)
    assert not run.ok and [o.key for o in run.failed] == ["x_broken"]
    text = run.report.read_text()
    assert "solver exploded at t = 3 ms" in text and "Failures" in text
    assert "MISS" in text  # 1.5 against 1.0 ± 10 % is shown as a miss, not hidden
    # failed studies are not cached: a rerun tries again, the finished one is reused
    run2 = reproduce(tmp_path, size="smoke", progress=False)
    assert [o.cached for o in run2.outcomes] == [False, True]
    result = CliRunner().invoke(app, ["reproduce", "--smoke", "--out", str(tmp_path)])
    assert result.exit_code == 1 and "FAILED x_broken" in result.output


def test_report_escapes_what_studies_write(tmp_path, monkeypatch):
    """The report is a Jinja2 template with autoescaping: text from a study (a title, a note, an
    error message) is shown as text, never read as markup."""

    def marked_up(ctx):
        ctx.compare("a <b>bold</b> quantity", 1.0, 1.0, "m & s", 0.1)
        raise RuntimeError("<script>alert('x')</script>")

    monkeypatch.setattr(report_studies, "STUDIES", [Study("x_markup", "9", "Study <i>with</i> markup", marked_up)])
    run = reproduce(tmp_path, size="smoke", progress=False)
    text = run.report.read_text()
    assert "<script>alert" not in text and "&lt;script&gt;alert(&#39;x&#39;)&lt;/script&gt;" in text
    assert "a &lt;b&gt;bold&lt;/b&gt; quantity" in text and "m &amp; s" in text
    assert "Study &lt;i&gt;with&lt;/i&gt; markup" in text and "<i>" not in text
    assert "<td class='ok'>within</td>" in text  # the verdict cell keeps its class


def test_full_disk_is_reported(tmp_path, monkeypatch):
    """A full disk while a study saves its figure or its cache entry: the study is listed as failed
    with the OS message, the others are kept, the report is still written and the exit code is 1."""
    import errno

    from softlanding.thesis import reproduce as R

    def fine(ctx):
        ctx.compare("a number", 2.0, 2.02, "m", 0.05)

    def plots(ctx):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        ctx.figure(plt.figure(), "empty", "Fig. 0.0", "nothing", None)

    def no_space(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(
        report_studies,
        "STUDIES",
        [Study("x_fine", "9", "Fine study", fine), Study("x_plots", "9", "Study with a figure", plots)],
    )
    real_save = R._save_cache
    monkeypatch.setattr(R, "_save_cache", lambda out, o: no_space() if o.key == "x_fine" else real_save(out, o))
    import matplotlib.figure

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", no_space)
    run = reproduce(tmp_path, size="smoke", progress=False)
    assert [o.status for o in run.outcomes] == ["failed", "failed"]
    text = run.report.read_text()
    assert text.count("No space left on device") >= 2 and "Failures" in text
    assert "a number" in text  # what the study computed is still shown
    result = CliRunner().invoke(app, ["reproduce", "--smoke", "--out", str(tmp_path)])
    assert result.exit_code == 1


def test_comparison_criteria():
    assert Comparison("t", 14.37, 0.6, "ms", criterion="at_most").within
    assert not Comparison("t", 14.37, 20.0, "ms", criterion="at_most").within
    assert Comparison("f", "no", "no", criterion="equal").within
    assert Comparison("v", 0.873, 0.85, "m/s", 0.05).within
    assert not Comparison("v", 0.873, 0.70, "m/s", 0.05).within
    assert Comparison("v", 0.873, None, "m/s", 0.05).within is False
    assert Comparison("v", None, 0.3, criterion="none").within is None


def test_bad_input(tmp_path):
    with pytest.raises(ParameterError, match="unknown chapter"):
        reproduce(tmp_path, only=["12"])
    with pytest.raises(ParameterError, match="size"):
        reproduce(tmp_path, size="huge")
    r = CliRunner().invoke(app, ["reproduce", "--only", "12", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "unknown chapter" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(
        app, ["reproduce", "--only", "5", "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path)]
    )
    assert r.exit_code == 2 and "cannot connect" in r.output


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed (.ci/run installs it)")
def test_report_renders_in_headless_chromium(smoke_run):
    cmd = [
        CHROMIUM,
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--virtual-time-budget=10000",
        "--dump-dom",
        smoke_run.report.resolve().as_uri(),
    ]
    dom = subprocess.run(cmd, capture_output=True, text=True, timeout=120).stdout
    m = re.search(r'<div id="render-check"([^>]*)>', dom)
    assert m, "the report's check script did not run"
    attrs = dict(re.findall(r'data-([a-z-]+)="([^"]*)"', m.group(1)))
    assert attrs["done"] == "1"
    assert int(attrs["images"]) == sum(len(o.figures) for o in smoke_run.outcomes) > 0
    assert attrs["bad-images"] == "", f"figures that did not render: {attrs['bad-images']}"
    assert attrs["broken-anchors"] == ""


def test_figure_written_by_draws_once(tmp_path):
    """A study's plot function writes the PNG; the figure it returns is saved again as SVG instead
    of being drawn a second time. A writer that returns nothing is called for the SVG too."""
    from matplotlib.figure import Figure

    from softlanding.plotting.base import save_figure
    from softlanding.thesis.report import StudyContext

    (tmp_path / "figures").mkdir()
    ctx = StudyContext(tmp_path, "smoke", None, None, "x_test", False)
    calls = []

    def plot(path):
        calls.append(path.suffix)
        fig = Figure()
        fig.add_subplot().plot([0, 1], [1, 0])
        return save_figure(fig, path)

    e = ctx.figure_written_by(plot, "line", "Fig. 0", "a line", None)
    assert calls == [".png"]
    assert (tmp_path / e.png).stat().st_size > 1000 and (tmp_path / e.svg).read_text().lstrip().startswith("<?xml")

    def no_return(path):
        calls.append(path.suffix)
        plot(path)

    ctx.figure_written_by(no_return, "again", "Fig. 0", "a line", None)
    assert calls[1:] == [".png", ".png", ".svg", ".svg"]
