"""Progress bars of the long commands, through ``rich`` (on stderr).

The library reports progress through a callback ``progress(done, total)`` and never prints; the
commands pass the callback of :func:`progress_bar`, which draws a rich bar with the count, the rate
and the remaining time. The bar stays quiet when stderr is not a terminal (a log file, a pipe, CI)
or when the command is given ``--quiet``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import typer

#: ``progress(done, total)``: units of work finished so far (those loaded from a store included)
ProgressCallback = Callable[[int, int], None]


def quiet_option():
    """``--quiet`` / ``-q``: no progress bar (the bar is also off when stderr is not a terminal)."""
    return typer.Option(
        False, "--quiet", "-q", help="No progress bar (there is none either when stderr is not a terminal)."
    )


def _stderr_is_terminal() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


@contextmanager
def progress_bar(description: str, *, unit: str = "runs", quiet: bool = False) -> Iterator[ProgressCallback | None]:
    """A rich progress bar on stderr for the ``with`` block; yields its callback, or None when quiet.

    Parameters
    ----------
    description : str
        What is counted, shown left of the bar (e.g. ``"open-loop runs"``).
    unit : str
        Unit of the rate column (``"runs"``: "1,234 runs/s").
    quiet : bool
        No bar (None is yielded); there is none either when stderr is not a terminal.
    """
    if quiet or not _stderr_is_terminal():
        yield None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        ProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )
    from rich.table import Column
    from rich.text import Text

    class RateColumn(ProgressColumn):
        def get_table_column(self) -> Column:
            return Column(no_wrap=True)

        def render(self, task) -> Text:
            speed = task.finished_speed or task.speed
            return Text(f"{speed:,.1f} {unit}/s" if speed else f"- {unit}/s", style="progress.data.speed")

    columns = (
        TextColumn("{task.description}"),
        BarColumn(bar_width=None),
        MofNCompleteColumn(),
        RateColumn(),
        TimeElapsedColumn(),
        TextColumn("left"),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=Console(stderr=True), transient=False) as bar:
        task = bar.add_task(description, total=None)
        started = False

        def update(done: int, total: int) -> None:
            nonlocal started
            if not started:  # work loaded from a store does not count into the rate
                bar.reset(task, total=total, completed=done)
                started = True
            else:
                bar.update(task, completed=done, total=total)

        yield update
