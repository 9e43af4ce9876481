"""``softlanding reproduce``: every simulated table and figure of the thesis the toolkit covers, in
one HTML report (see :mod:`softlanding.thesis.reproduce`)."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from .common import _echo_json, friendly, writable_folder


@friendly
def reproduce(
    quick: bool = typer.Option(False, "--quick", help="Reduced Monte Carlo sizes (under 15 min on 2 cores)."),
    smoke: bool = typer.Option(False, "--smoke", help="Tiny sizes (a few minutes), as run by the test suite."),
    only: Optional[List[str]] = typer.Option(None, "--only", help="Chapter to run (2, 3, 4, 5, 6, B, C); repeatable."),
    scheduler: Optional[str] = typer.Option(
        None, "--scheduler", help="dask.distributed scheduler address for the Monte Carlo studies."
    ),
    workers: Optional[int] = typer.Option(None, "--workers", help="Start a local dask cluster of N workers."),
    out: Path = typer.Option(
        Path("out/reproduce"), "--out", help="Output folder: report.html, figures/, data/, cache/."
    ),
    force: bool = typer.Option(False, "--force", help="Ignore finished studies in the cache and run everything again."),
    as_json: bool = typer.Option(False, "--json", help="Print the results as JSON."),
):
    """Run the thesis' simulated studies and write OUT/report.html (resumes from OUT/cache)."""
    from ..thesis.reproduce import reproduce as run_reproduce

    if quick and smoke:
        raise typer.BadParameter("choose one of --quick and --smoke")
    size = "smoke" if smoke else ("quick" if quick else "full")
    writable_folder(out, "--out")
    run = run_reproduce(
        out,
        size=size,
        only=only,
        scheduler=scheduler,
        workers=workers,
        force=force,
        echo=(lambda s: None) if as_json else (lambda s: typer.echo(s, err=True)),
    )
    comps = run.comparisons()
    if as_json:
        _echo_json(
            {
                "report": str(run.report),
                "size": size,
                "ok": run.ok,
                "wall_time": run.wall_time,
                "studies": [o.as_dict() for o in run.outcomes],
            }
        )
    else:
        n_in = sum(c.within is True for c in comps)
        n_miss = sum(c.within is False for c in comps)
        typer.echo(
            f"{len(run.outcomes)} studies in {run.wall_time:.1f} s; {n_in} published numbers within "
            f"tolerance, {n_miss} outside; {len(run.failed)} failed"
        )
        for c in comps:
            if c.within is False:
                unit = f" {c.unit}" if c.unit else ""
                typer.echo(f"  MISS  {c.quantity}: thesis {_short(c.thesis)}{unit}, ours {_short(c.ours)}{unit}")
        for o in run.failed:
            typer.echo(f"  FAILED {o.key}: {o.message.splitlines()[0]}")
        typer.echo(f"report: {run.report}")
    if not run.ok:
        raise typer.Exit(1)


def _short(x):
    """A number to four significant digits (a report line, not the stored value)."""
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)
