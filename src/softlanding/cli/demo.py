"""``softlanding demo``: the uncontrolled cycle and the optimal open-loop signals of the thesis valve."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import _echo_json, friendly


@friendly
def demo(
    out: Path = typer.Option(Path("out/demo"), "--out", help="Folder for the figures."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
):
    """Uncontrolled 50 V / 0 V cycle of the thesis-table-3.1 valve (z_max = 1.4 mm), with figures."""
    from ..thesis.demo import run_demo

    summary = run_demo(out)
    if as_json:
        _echo_json(summary)
        return
    for line in summary["lines"]:
        typer.echo(line)
