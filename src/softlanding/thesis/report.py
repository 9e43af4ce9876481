"""Records of a reproduction run and its report: published-number comparisons, figure entries,
study outcomes and contexts, and the HTML page and ``results.json`` written for a run.

The engine that runs the studies is :mod:`softlanding.thesis.reproduce`; the studies themselves are
registered in :mod:`softlanding.thesis.report_studies`.
"""

from __future__ import annotations

import base64
import csv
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
            "key": self.key,
            "chapter": self.chapter,
            "title": self.title,
            "status": self.status,
            "comparisons": [c.as_dict() for c in self.comparisons],
            "figures": [asdict(f) for f in self.figures],
            "tables": dict(self.tables),
            "message": self.message,
            "wall_time": self.wall_time,
            "size": self.size,
            "cached": self.cached,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "StudyOutcome":
        comps = []
        for c in d.get("comparisons", []):
            c = {k: v for k, v in c.items() if k not in ("relative_difference", "within")}
            comps.append(Comparison(**c))
        return cls(
            key=d["key"],
            chapter=d["chapter"],
            title=d["title"],
            status=d["status"],
            comparisons=comps,
            figures=[FigureEntry(**f) for f in d.get("figures", [])],
            tables=dict(d.get("tables", {})),
            message=d.get("message", ""),
            wall_time=float(d.get("wall_time", 0.0)),
            size=d.get("size", "quick"),
            cached=True,
        )


class StudyContext:
    """What a study receives: the run size, the output folders and the Monte Carlo settings."""

    def __init__(self, out_dir: Path, size: str, scheduler: str | None, workers: int | None, key: str, progress: bool):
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

    def figure(
        self, fig, name: str, thesis_figure: str, thesis_shows: str, conclusion_holds: bool | None, note: str = ""
    ) -> FigureEntry:
        """Save a matplotlib figure as PNG (110 dpi) and SVG and register it."""
        stem = f"{self.key}_{name}"
        png = self.out_dir / "figures" / f"{stem}.png"
        svg = self.out_dir / "figures" / f"{stem}.svg"
        fig.savefig(png, dpi=110)
        save_figure(fig, svg, dpi=None)
        entry = FigureEntry(
            name,
            thesis_figure,
            thesis_shows,
            None if conclusion_holds is None else bool(conclusion_holds),
            note,
            str(png.relative_to(self.out_dir)),
            str(svg.relative_to(self.out_dir)),
        )
        self.figures.append(entry)
        return entry

    def figure_written_by(
        self,
        writer: Callable[[Path], object],
        name: str,
        thesis_figure: str,
        thesis_shows: str,
        conclusion_holds: bool | None,
        note: str = "",
    ) -> FigureEntry:
        """Register a figure that a study's own plot function writes: ``writer(path)`` writes the
        PNG; the figure it returns is saved again as SVG (drawn once), and a writer that returns no
        figure is called again for the SVG path."""
        from matplotlib.figure import Figure

        stem = f"{self.key}_{name}"
        png = self.out_dir / "figures" / f"{stem}.png"
        svg = self.out_dir / "figures" / f"{stem}.svg"
        fig = writer(png)
        if isinstance(fig, Figure):
            save_figure(fig, svg, dpi=None)
        else:
            writer(svg)
        entry = FigureEntry(
            name,
            thesis_figure,
            thesis_shows,
            None if conclusion_holds is None else bool(conclusion_holds),
            note,
            str(png.relative_to(self.out_dir)),
            str(svg.relative_to(self.out_dir)),
        )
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
    """A number of the report's tables as text (the template escapes it)."""
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, str):
        return x
    if isinstance(x, int):
        return f"{x}"
    a = abs(x)
    s = f"{x:.4g}" if (a == 0 or 1e-3 <= a < 1e5) else f"{x:.3e}"
    return s


#: verdict of a comparison: (CSS class of its cell, text)
_VERDICTS = {True: ("ok", "within"), False: ("miss", "MISS"), None: ("na", "no tolerance")}


def _template():
    """The report's Jinja2 template (``thesis/templates/report.html``), escaping every value."""
    from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape

    env = Environment(
        loader=PackageLoader("softlanding.thesis", "templates"),
        autoescape=select_autoescape(["html"]),
        undefined=StrictUndefined,
        keep_trailing_newline=True,
    )
    return env.get_template("report.html")


def _study_context(o: StudyOutcome, out: Path) -> dict:
    """What the template shows of one study: its comparison rows, figures and tables."""
    rows = []
    for c in o.comparisons:
        d = c.relative_difference
        tol = {
            "relative": f"±{c.tolerance * 100:g} %" if c.tolerance is not None else "—",
            "at_most": "ours ≤ thesis",
            "at_least": "ours ≥ thesis",
            "equal": "same finding",
            "none": "—",
        }.get(c.criterion, "—")
        verdict_class, verdict = _VERDICTS[c.within if isinstance(c.within, bool) else None]
        rows.append(
            {
                "quantity": c.quantity,
                "thesis": _fmt(c.thesis),
                "ours": _fmt(c.ours),
                "unit": c.unit,
                "difference": "—" if d is None else f"{d * 100:+.1f} %",
                "tolerance": tol,
                "verdict_class": verdict_class,
                "verdict": verdict,
                "note": c.note,
            }
        )
    figures = []
    for f in o.figures:
        try:
            data = base64.b64encode((out / f.png).read_bytes()).decode("ascii")
        except OSError:
            data = None
        verdict = {
            True: "the same conclusion holds",
            False: "the conclusion does NOT hold",
            None: "no conclusion to compare",
        }[f.conclusion_holds]
        figures.append(
            {
                "data": data,
                "alt": o.key + "/" + f.key,
                "png": f.png,
                "svg": f.svg,
                "thesis_figure": f.thesis_figure,
                "thesis_shows": f.thesis_shows,
                "verdict": verdict,
                "note": f.note,
            }
        )
    return {"outcome": o, "rows": rows, "figures": figures, "tables": list(o.tables.items())}


#: Report sections that are not chapters of the thesis, by their code.
SECTION_TITLES = {"X": "Results beyond the thesis"}


def section_title(chapter: str) -> str:
    """Heading of a report section: "Chapter 5", or the title of a section beyond the thesis."""
    return SECTION_TITLES.get(chapter, f"Chapter {chapter}")


def write_report(run: ReproduceRun) -> Path:
    """Write ``report.html`` (the Jinja2 template ``thesis/templates/report.html``, every value
    escaped) and ``results.json`` for a finished (or partly finished) run."""
    out = run.out_dir
    comps = run.comparisons()
    n_within = sum(1 for c in comps if c.within is True)
    n_miss = sum(1 for c in comps if c.within is False)
    figs = [(o, f) for o in run.outcomes for f in o.figures]
    n_hold = sum(1 for _, f in figs if f.conclusion_holds is True)
    n_not = sum(1 for _, f in figs if f.conclusion_holds is False)
    chapters: list[dict] = []
    for o in run.outcomes:
        if not chapters or all(ch["name"] != o.chapter for ch in chapters):
            chapters.append({"name": o.chapter, "title": section_title(o.chapter), "studies": []})
        next(ch for ch in chapters if ch["name"] == o.chapter)["studies"].append(_study_context(o, out))
    text = _template().render(
        run=run,
        generated=time.strftime("%Y-%m-%d %H:%M:%S"),
        n_within=n_within,
        n_miss=n_miss,
        n_none=len(comps) - n_within - n_miss,
        n_hold=n_hold,
        n_not=n_not,
        chapters=chapters,
    )
    report = out / "report.html"
    tmp = report.with_suffix(".html.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, report)
    results = {
        "size": run.size,
        "wall_time": run.wall_time,
        "ok": run.ok,
        "studies": [o.as_dict() for o in run.outcomes],
    }
    (out / "results.json").write_text(json.dumps(results, indent=1, default=_plain))
    return report
