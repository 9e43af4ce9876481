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
