"""Records of a reproduction run and its report: published-number comparisons, figure entries,
study outcomes and contexts, and the HTML page and ``results.json`` written for a run.

The engine that runs the studies is :mod:`softlanding.thesis.reproduce`; the studies themselves are
registered in :mod:`softlanding.thesis.report_studies`.
"""

from __future__ import annotations

import base64
import csv
import html
import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from ..plotting.base import save_figure

#: Sizes of a run: ``smoke`` (tiny, part of ``make test``), ``quick`` (reduced Monte Carlo sizes,
#: under 15 min on 2 cores) and ``full`` (the thesis' sizes).
SIZES = ("smoke", "quick", "full")
CACHE_VERSION = 1

# ----------------------------------------------------------------------------------- records


@dataclass
class Comparison:
    """One published number beside ours.

    ``criterion`` says how ``within`` is decided: ``"relative"`` (|ours − thesis| ≤ tolerance ×
    |thesis|), ``"at_most"`` (ours ≤ thesis, e.g. run times against MATLAB), ``"at_least"`` (ours ≥
    thesis, e.g. a required ratio), ``"equal"`` (a yes/no
    finding such as "infeasible") or ``"none"`` (shown, no tolerance stated).
    """

    quantity: str
    thesis: float | str | None
    ours: float | str | None
    unit: str = ""
    tolerance: float | None = None
    criterion: str = "relative"
    source: str = ""
    note: str = ""

    @property
    def relative_difference(self) -> float | None:
        if _is_number(self.thesis) and _is_number(self.ours) and self.thesis != 0:
            return (float(self.ours) - float(self.thesis)) / abs(float(self.thesis))
        return None

    @property
    def within(self) -> bool | None:
        if self.ours is None:
            return False
        if self.criterion == "relative":
            d = self.relative_difference
            return None if d is None or self.tolerance is None else abs(d) <= self.tolerance
        if self.criterion == "at_most":
            return _is_number(self.ours) and _is_number(self.thesis) and float(self.ours) <= float(self.thesis)
        if self.criterion == "at_least":
            return _is_number(self.ours) and _is_number(self.thesis) and float(self.ours) >= float(self.thesis)
        if self.criterion == "equal":
            return self.ours == self.thesis
        return None

    def as_dict(self) -> dict:
        d = asdict(self)
        d["relative_difference"] = self.relative_difference
        d["within"] = self.within
        return d


@dataclass
class FigureEntry:
    """One of our figures beside the thesis figure it corresponds to."""

    key: str
    thesis_figure: str
    thesis_shows: str
    conclusion_holds: bool | None
    note: str = ""
    png: str = ""
    svg: str = ""


@dataclass
class StudyOutcome:
    key: str
    chapter: str
    title: str
    status: str = "ok"  # ok | failed
    comparisons: list = field(default_factory=list)
    figures: list = field(default_factory=list)
    tables: dict = field(default_factory=dict)  # name -> relative CSV path
    message: str = ""
    wall_time: float = 0.0
    size: str = "quick"
    cached: bool = False

    def as_dict(self) -> dict:
        return {
            "key": self.key, "chapter": self.chapter, "title": self.title, "status": self.status,
            "comparisons": [c.as_dict() for c in self.comparisons],
            "figures": [asdict(f) for f in self.figures], "tables": dict(self.tables),
            "message": self.message, "wall_time": self.wall_time, "size": self.size, "cached": self.cached,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "StudyOutcome":
        comps = []
        for c in d.get("comparisons", []):
            c = {k: v for k, v in c.items() if k not in ("relative_difference", "within")}
            comps.append(Comparison(**c))
        return cls(key=d["key"], chapter=d["chapter"], title=d["title"], status=d["status"], comparisons=comps,
                   figures=[FigureEntry(**f) for f in d.get("figures", [])], tables=dict(d.get("tables", {})),
                   message=d.get("message", ""), wall_time=float(d.get("wall_time", 0.0)),
                   size=d.get("size", "quick"), cached=True)


class StudyContext:
    """What a study receives: the run size, the output folders and the Monte Carlo settings."""

    def __init__(self, out_dir: Path, size: str, scheduler: str | None, workers: int | None, key: str,
                 progress: bool):
        self.out_dir = Path(out_dir)
        self.size = size
        self.scheduler = scheduler
        self.workers = workers
        self.key = key
        self.progress = progress
        self.figures: list[FigureEntry] = []
        self.comparisons: list[Comparison] = []
        self.tables: dict[str, str] = {}
        (self.out_dir / "figures").mkdir(parents=True, exist_ok=True)
        (self.out_dir / "data").mkdir(parents=True, exist_ok=True)
        (self.out_dir / "cache").mkdir(parents=True, exist_ok=True)

    def pick(self, smoke, quick, full):
        """The value for this run's size."""
        return {"smoke": smoke, "quick": quick, "full": full}[self.size]

    def compare(self, quantity, thesis, ours, unit="", tolerance=None, criterion="relative", source="", note=""):
        c = Comparison(quantity, _plain(thesis), _plain(ours), unit, tolerance, criterion, source, note)
        self.comparisons.append(c)
        return c

    def figure(self, fig, name: str, thesis_figure: str, thesis_shows: str, conclusion_holds: bool | None,
               note: str = "") -> FigureEntry:
        """Save a matplotlib figure as PNG (110 dpi) and SVG and register it."""
        stem = f"{self.key}_{name}"
        png = self.out_dir / "figures" / f"{stem}.png"
        svg = self.out_dir / "figures" / f"{stem}.svg"
        fig.savefig(png, dpi=110)
        save_figure(fig, svg, dpi=None)
        entry = FigureEntry(name, thesis_figure, thesis_shows,
                            None if conclusion_holds is None else bool(conclusion_holds), note,
                            str(png.relative_to(self.out_dir)), str(svg.relative_to(self.out_dir)))
        self.figures.append(entry)
        return entry

    def figure_written_by(self, writer: Callable[[Path], None], name: str, thesis_figure: str,
                          thesis_shows: str, conclusion_holds: bool | None, note: str = "") -> FigureEntry:
        """Register a figure that a study's own plot function writes: ``writer(path)`` is called
        for the PNG and the SVG path."""
        stem = f"{self.key}_{name}"
        png = self.out_dir / "figures" / f"{stem}.png"
        svg = self.out_dir / "figures" / f"{stem}.svg"
        writer(png)
        writer(svg)
        entry = FigureEntry(name, thesis_figure, thesis_shows,
                            None if conclusion_holds is None else bool(conclusion_holds), note,
                            str(png.relative_to(self.out_dir)), str(svg.relative_to(self.out_dir)))
        self.figures.append(entry)
        return entry

    def table(self, name: str, rows: Sequence[dict]) -> str:
        """Write rows (dicts with the same keys) as ``data/<key>_<name>.csv``."""
        path = self.out_dir / "data" / f"{self.key}_{name}.csv"
        rows = list(rows)
        keys: list[str] = []
        for r in rows:
            for k in r:
                if k not in keys:
                    keys.append(k)
        tmp = path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            for r in rows:
                w.writerow({k: _plain(r.get(k)) for k in keys})
        os.replace(tmp, path)
        rel = str(path.relative_to(self.out_dir))
        self.tables[name] = rel
        return rel


@dataclass
class Study:
    key: str
    chapter: str
    title: str
    run: Callable[[StudyContext], None]
    uses_monte_carlo: bool = False


@dataclass
class ReproduceRun:
    out_dir: Path
    size: str
    outcomes: list
    report: Path
    wall_time: float

    @property
    def ok(self) -> bool:
        return all(o.status == "ok" for o in self.outcomes)

    @property
    def failed(self) -> list:
        return [o for o in self.outcomes if o.status != "ok"]

    def comparisons(self) -> list:
        return [c for o in self.outcomes for c in o.comparisons]


# ----------------------------------------------------------------------------------- helpers


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(float(x))


def _plain(x):
    """JSON-friendly scalar."""
    if x is None or isinstance(x, (bool, str)):
        return x
    try:
        import numpy as np

        if isinstance(x, np.generic):
            x = x.item()
    except ImportError:  # pragma: no cover
        pass
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


# ----------------------------------------------------------------------------------- report
def _fmt(x, unit=""):
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, str):
        return html.escape(x)
    if isinstance(x, int):
        return f"{x}"
    a = abs(x)
    s = f"{x:.4g}" if (a == 0 or 1e-3 <= a < 1e5) else f"{x:.3e}"
    return s


def _verdict(v) -> str:
    if v is True:
        return '<td class="ok">within</td>'
    if v is False:
        return '<td class="miss">MISS</td>'
    return '<td class="na">no tolerance</td>'


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1100px;margin:2em auto;
padding:0 1em;color:#222;line-height:1.4}
table{border-collapse:collapse;margin:0.6em 0 1.2em 0;font-size:0.92em}
td,th{border:1px solid #ccc;padding:3px 7px;text-align:left;vertical-align:top}
th{background:#f3f3f3} td.ok{background:#e5f6e5} td.miss{background:#fbe3e3;font-weight:bold}
td.na{color:#777} .failed{background:#fbe3e3;padding:0.6em;border-left:4px solid #c00}
figure{margin:1em 0;border:1px solid #ddd;padding:0.6em} figure img{max-width:100%}
figcaption{font-size:0.92em} pre{white-space:pre-wrap;font-size:0.85em;background:#f7f7f7;padding:0.5em}
nav a{margin-right:1em}
"""

_CHECK_JS = """
<script>
window.addEventListener('load', function () {
  var imgs = document.querySelectorAll('img');
  var bad = [];
  imgs.forEach(function (im) { if (!(im.complete && im.naturalWidth > 0)) bad.push(im.getAttribute('alt')); });
  var anchors = document.querySelectorAll('a[href^="#"]');
  var broken = [];
  anchors.forEach(function (a) { var id = a.getAttribute('href').slice(1); if (!document.getElementById(id)) broken.push(id); });
  var d = document.getElementById('render-check');
  d.setAttribute('data-images', imgs.length);
  d.setAttribute('data-bad-images', bad.join('|'));
  d.setAttribute('data-broken-anchors', broken.join('|'));
  d.setAttribute('data-done', '1');
});
</script>
"""


#: Report sections that are not chapters of the thesis, by their code.
SECTION_TITLES = {"X": "Results beyond the thesis"}


def section_title(chapter: str) -> str:
    """Heading of a report section: "Chapter 5", or the title of a section beyond the thesis."""
    return SECTION_TITLES.get(chapter, f"Chapter {chapter}")


def write_report(run: ReproduceRun) -> Path:
    """Write ``report.html`` and ``results.json`` for a finished (or partly finished) run."""
    out = run.out_dir
    comps = run.comparisons()
    n_within = sum(1 for c in comps if c.within is True)
    n_miss = sum(1 for c in comps if c.within is False)
    figs = [(o, f) for o in run.outcomes for f in o.figures]
    n_hold = sum(1 for _, f in figs if f.conclusion_holds is True)
    n_not = sum(1 for _, f in figs if f.conclusion_holds is False)
    chapters = []
    for o in run.outcomes:
        if o.chapter not in chapters:
            chapters.append(o.chapter)
    h = ["<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
         "<title>softlanding: reproduction of the thesis' simulated results</title>",
         f"<style>{_CSS}</style></head><body>",
         "<h1>Reproduction of the thesis' simulated results</h1>",
         f"<p>Run size <b>{run.size}</b>, {len(run.outcomes)} studies, wall time {run.wall_time:.1f} s "
         f"(cached studies count with the time they took when run). Generated {time.strftime('%Y-%m-%d %H:%M:%S')} "
         f"by <code>softlanding reproduce</code>.</p>",
         f"<p><b>{n_within}</b> published numbers within their tolerance, <b>{n_miss}</b> outside "
         f"(marked MISS), {len(comps) - n_within - n_miss} without a stated tolerance; "
         f"{n_hold} figures reach the thesis' conclusion, {n_not} do not. "
         f"{len(run.failed)} studies failed.</p>",
         "<nav>" + "".join(f"<a href='#ch-{html.escape(c)}'>{html.escape(section_title(c))}</a>" for c in chapters)
         + ("<a href='#failures'>Failures</a>" if run.failed else "") + "</nav>"]
    if run.failed:
        h.append("<h2 id='failures'>Failures</h2>")
        for o in run.failed:
            h.append(f"<div class='failed'><b>{html.escape(o.key)}</b> ({html.escape(o.title)}):"
                     f"<pre>{html.escape(o.message)}</pre></div>")
    for ch in chapters:
        h.append(f"<h2 id='ch-{html.escape(ch)}'>{html.escape(section_title(ch))}</h2>")
        for o in run.outcomes:
            if o.chapter != ch:
                continue
            h.append(f"<h3 id='st-{html.escape(o.key)}'>{html.escape(o.title)}</h3>")
            h.append(f"<p><small>study <code>{html.escape(o.key)}</code>, {o.status}, "
                     f"{o.wall_time:.1f} s{' (cached)' if o.cached else ''}</small></p>")
            if o.status != "ok":
                h.append(f"<div class='failed'>This study failed: <pre>{html.escape(o.message)}</pre></div>")
            if o.comparisons:
                h.append("<table><tr><th>quantity</th><th>thesis</th><th>ours</th><th>unit</th>"
                         "<th>rel. diff.</th><th>tolerance</th><th>verdict</th><th>note</th></tr>")
                for c in o.comparisons:
                    d = c.relative_difference
                    tol = {"relative": f"±{c.tolerance * 100:g} %" if c.tolerance is not None else "—",
                           "at_most": "ours ≤ thesis", "at_least": "ours ≥ thesis", "equal": "same finding",
                           "none": "—"}.get(c.criterion, "—")
                    h.append(f"<tr><td>{html.escape(c.quantity)}</td><td>{_fmt(c.thesis)}</td><td>{_fmt(c.ours)}</td>"
                             f"<td>{html.escape(c.unit)}</td><td>{'—' if d is None else f'{d * 100:+.1f} %'}</td>"
                             f"<td>{tol}</td>{_verdict(c.within)}<td>{html.escape(c.note)}</td></tr>")
                h.append("</table>")
            for f in o.figures:
                src = out / f.png
                try:
                    b64 = base64.b64encode(src.read_bytes()).decode("ascii")
                    img = f"<img alt='{html.escape(o.key + '/' + f.key)}' src='data:image/png;base64,{b64}'>"
                except OSError:
                    img = f"<p class='failed'>figure file {html.escape(f.png)} is missing</p>"
                verdict = {True: "the same conclusion holds", False: "the conclusion does NOT hold",
                           None: "no conclusion to compare"}[f.conclusion_holds]
                h.append(f"<figure>{img}<figcaption><b>{html.escape(f.thesis_figure)}</b> in the thesis shows: "
                         f"{html.escape(f.thesis_shows)} — <b>{verdict}</b>. {html.escape(f.note)} "
                         f"[<a href='{html.escape(f.svg)}'>SVG</a>]</figcaption></figure>")
            if o.tables:
                h.append("<p>Raw results: " + ", ".join(
                    f"<a href='{html.escape(p)}'>{html.escape(n)}.csv</a>" for n, p in o.tables.items()) + "</p>")
    h.append("<div id='render-check'></div>")
    h.append(_CHECK_JS)
    h.append("</body></html>")
    report = out / "report.html"
    tmp = report.with_suffix(".html.tmp")
    tmp.write_text("\n".join(h), encoding="utf-8")
    os.replace(tmp, report)
    results = {"size": run.size, "wall_time": run.wall_time, "ok": run.ok,
               "studies": [o.as_dict() for o in run.outcomes]}
    (out / "results.json").write_text(json.dumps(results, indent=1, default=_plain))
    return report
