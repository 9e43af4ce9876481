"""``softlanding reproduce``: run the thesis' simulated studies and write one report.

The studies are registered in :mod:`softlanding.thesis.report_studies` (one entry per published table,
number or figure group). :func:`reproduce` runs the selected ones, caches each finished study under
``OUT/cache`` so that an interrupted run resumes, and writes

* ``OUT/report.html`` - one self-contained page (figures embedded), every published number beside
  ours with the relative difference and whether it is within the stated tolerance, every figure
  beside a one-line description of what the thesis' figure shows and whether the same conclusion
  holds, and the list of studies that failed, with their messages;
* ``OUT/figures/*.png`` and ``*.svg``;
* ``OUT/data/*.csv`` - the raw results behind the numbers and figures;
* ``OUT/results.json`` - everything in the report, for scripts.

A study that raises is recorded as failed (with its message) and the others still run; the report is
always written for what finished, and :func:`reproduce` reports failure through ``ReproduceRun.ok``
(the CLI turns it into exit code 1).
"""

from __future__ import annotations

import functools
import json
import os
import time
import traceback
from pathlib import Path
from typing import Callable, Iterable

from ..errors import ParameterError

from . import report_studies
from .report import (
    CACHE_VERSION,
    SIZES,
    Comparison,
    FigureEntry,
    ReproduceRun,
    Study,
    StudyContext,
    StudyOutcome,
    _plain,
    write_report,
)

__all__ = [
    "Comparison",
    "FigureEntry",
    "ReproduceRun",
    "Study",
    "StudyContext",
    "StudyOutcome",
    "SIZES",
    "chapters_available",
    "code_stamp",
    "reproduce",
    "select_studies",
    "write_report",
]


def chapters_available() -> list[str]:
    out = []
    for s in report_studies.STUDIES:
        if s.chapter not in out:
            out.append(s.chapter)
    return out


def select_studies(only: Iterable[str] | None):
    """The registered studies of the chapters in ``only`` (all when empty)."""
    only = [str(c).strip() for c in (only or []) if str(c).strip()]
    known = chapters_available()
    norm = {c.lower(): c for c in known}
    chosen = []
    for c in only:
        key = c.lower().replace("chapter", "").replace("appendix", "").strip()
        if key not in norm:
            raise ParameterError(f"--only {c!r}: unknown chapter; choose from {', '.join(known)}")
        chosen.append(norm[key])
    return [s for s in report_studies.STUDIES if not chosen or s.chapter in chosen]


def _cache_path(out_dir: Path, key: str) -> Path:
    return Path(out_dir) / "cache" / f"{key}.json"


@functools.lru_cache(maxsize=1)
def code_stamp() -> str:
    """SHA-256 (first 16 hex digits) of the package's Python sources and presets: a finished study
    is reused only by the code that computed it, so an upgraded or edited toolkit recomputes it
    (the Monte Carlo stores in ``cache/`` are matched by their own study fingerprint and resumed)."""
    from .._disk_cache import source_stamp

    return source_stamp()


def _load_cached(out_dir: Path, key: str, size: str) -> StudyOutcome | None:
    p = _cache_path(out_dir, key)
    if not p.exists():
        return None
    try:
        d = json.loads(p.read_text())
    except (OSError, ValueError):
        return None
    if d.get("cache_version") != CACHE_VERSION or d.get("size") != size or d.get("status") != "ok":
        return None
    if d.get("code") != code_stamp():
        return None
    files = [f.get("png") for f in d.get("figures", [])] + list(d.get("tables", {}).values())
    if not all((Path(out_dir) / f).exists() for f in files if f):
        return None
    return StudyOutcome.from_dict(d)


def _save_cache(out_dir: Path, outcome: StudyOutcome) -> None:
    d = outcome.as_dict()
    d["cache_version"] = CACHE_VERSION
    d["code"] = code_stamp()
    p = _cache_path(out_dir, outcome.key)
    tmp = p.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(d, indent=1, default=_plain))
    os.replace(tmp, p)


# ----------------------------------------------------------------------------------- driver


def reproduce(
    out_dir: str | Path = "out/reproduce",
    *,
    size: str = "quick",
    only: Iterable[str] | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    force: bool = False,
    progress: bool = True,
    echo: Callable[[str], None] | None = None,
) -> ReproduceRun:
    """Run the registered studies and write the report.

    Parameters
    ----------
    out_dir : path
        Output folder (created). Finished studies are cached in ``out_dir/cache`` and reused by a
        later run of the same ``size`` unless ``force``.
    size : {"smoke", "quick", "full"}
        Monte Carlo and sweep sizes.
    only : iterable of str, optional
        Chapters to run ("2", "3", "4", "5", "6", "B", "C", and "X": results beyond the thesis); default all.
    scheduler, workers : optional
        dask.distributed scheduler address, or a local cluster of ``workers`` processes, for the
        Monte Carlo studies.
    """
    if size not in SIZES:
        raise ParameterError(f"size = {size!r}: choose one of {', '.join(SIZES)}")
    out_dir = Path(out_dir)
    studies = select_studies(only)
    echo = echo or (lambda s: None)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParameterError(f"--out {out_dir}: cannot create the folder ({exc})") from None
    if scheduler:
        _check_scheduler(scheduler)
    t_all = time.perf_counter()
    outcomes: list[StudyOutcome] = []
    for k, study in enumerate(studies, 1):
        cached = None if force else _load_cached(out_dir, study.key, size)
        if cached is not None:
            echo(f"[{k}/{len(studies)}] {study.key}: cached ({cached.wall_time:.1f} s when run)")
            outcomes.append(cached)
            continue
        echo(f"[{k}/{len(studies)}] {study.key}: {study.title} ...")
        ctx = StudyContext(out_dir, size, scheduler, workers, study.key, progress)
        t0 = time.perf_counter()
        outcome = StudyOutcome(study.key, study.chapter, study.title, size=size)
        try:
            study.run(ctx)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # a failing study is reported, the others still run
            outcome.status = "failed"
            outcome.message = f"{type(exc).__name__}: {exc}"
            tb = traceback.format_exc(limit=6)
            outcome.message += "\n" + tb[-2000:]
        outcome.comparisons = ctx.comparisons
        outcome.figures = ctx.figures
        outcome.tables = ctx.tables
        outcome.wall_time = time.perf_counter() - t0
        if outcome.status == "ok":
            try:
                _save_cache(out_dir, outcome)
            except OSError as exc:  # e.g. a full disk: keep going, say so in the report
                outcome.status = "failed"
                outcome.message = f"could not write the cache ({exc})"
        echo(
            f"      {outcome.status} in {outcome.wall_time:.1f} s"
            + (f": {outcome.message.splitlines()[0]}" if outcome.status != "ok" else "")
        )
        outcomes.append(outcome)
    wall = time.perf_counter() - t_all
    report = out_dir / "report.html"
    run = ReproduceRun(out_dir, size, outcomes, report, wall)
    write_report(run)
    return run


def _check_scheduler(address: str) -> None:
    try:
        from distributed import Client
    except ImportError:
        raise ParameterError("--scheduler needs dask.distributed: pip install 'softlanding[distributed]'") from None
    try:
        c = Client(address, timeout=10)
        c.close()
    except Exception as exc:  # OSError, TimeoutError, ValueError
        raise ParameterError(
            f"--scheduler {address!r}: cannot connect ({type(exc).__name__}: {exc}); "
            "start one with `dask scheduler` or drop the option"
        ) from None
