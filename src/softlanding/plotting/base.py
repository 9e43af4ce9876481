"""Figure creation and saving shared by the plotting modules.

Figures are plain :class:`matplotlib.figure.Figure` objects, not pyplot figures: making one
neither selects nor switches a backend and leaves no global state behind, so the functions work
headless and in a notebook alike (a returned figure displays itself in Jupyter), and a figure
needs no closing. Saving picks the renderer from the file's suffix (PNG, SVG, PDF), whatever the
backend. matplotlib is imported when the first figure is made (it is slow to import).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def subplots(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float] | None = None, **kwargs):
    """A new figure and its grid of axes, as :func:`matplotlib.pyplot.subplots` makes them but
    without pyplot (keyword arguments such as ``sharex`` and ``squeeze`` go to
    :meth:`matplotlib.figure.Figure.subplots`). Returns ``(figure, axes)``."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def axes_for(
    nrows: int = 1,
    ncols: int = 1,
    *,
    ax=None,
    figsize: tuple[float, float] | None = None,
    squeeze: bool = True,
    **kwargs,
):
    """The figure and axes a plot function draws in: a new figure (as :func:`subplots`), or the
    caller's ``ax`` so that figures compose.

    ``ax`` is one :class:`matplotlib.axes.Axes` for a one-panel plot, or a sequence (or array) of
    ``nrows * ncols`` axes, filled row by row; the figure they belong to is returned (layout
    keywords such as ``sharex`` apply only to a new figure). Returns ``(figure, axes)`` shaped as
    :func:`subplots` shapes them.
    """
    if ax is None:
        return subplots(nrows, ncols, figsize=figsize, squeeze=squeeze, **kwargs)
    import numpy as np

    from ..errors import ParameterError

    flat = np.empty(1, dtype=object)
    flat[0] = ax
    if isinstance(ax, (list, tuple, np.ndarray)):
        flat = np.empty(len(np.ravel(np.asarray(ax, dtype=object))), dtype=object)
        flat[:] = list(np.ravel(np.asarray(ax, dtype=object)))
    if flat.size != nrows * ncols or not all(hasattr(a, "figure") and hasattr(a, "plot") for a in flat):
        raise ParameterError(
            f"ax: this plot draws {nrows} x {ncols} panel(s); give {nrows * ncols} matplotlib "
            f"Axes (got {flat.size} object(s)), or none for a new figure"
        )
    grid = flat.reshape(nrows, ncols)
    fig = grid[0, 0].figure
    if squeeze:
        if nrows * ncols == 1:
            return fig, grid[0, 0]
        if nrows == 1 or ncols == 1:
            return fig, grid.ravel()
    return fig, grid


def save_figure(fig: Figure, path=None, dpi: float | None = 120) -> Figure:
    """Write ``fig`` to ``path`` (folders created; the format follows the suffix) and return it.

    ``path=None`` only returns the figure. ``dpi=None`` is matplotlib's ``savefig.dpi`` (by
    default the figure's own, 100). A figure that pyplot manages (made by the caller with pyplot)
    is closed after saving, so that pyplot does not keep it alive.
    """
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=dpi)
        pyplot = sys.modules.get("matplotlib.pyplot")
        if pyplot is not None and getattr(fig.canvas, "manager", None) is not None:
            pyplot.close(fig)
    return fig


def plot_image(path, path_out=None, figsize: tuple[float, float] = (10, 6), dpi: float | None = None) -> Figure:
    """Figure showing the raster image file ``path`` (axes hidden), e.g. to write a PNG figure
    again as SVG; saved to ``path_out`` if given."""
    import matplotlib.image

    fig, ax = subplots(figsize=figsize)
    ax.imshow(matplotlib.image.imread(path))
    ax.axis("off")
    return save_figure(fig, path_out, dpi=dpi)
