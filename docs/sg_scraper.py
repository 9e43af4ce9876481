"""An image scraper for the example gallery: figures made without pyplot.

softlanding's plot functions build :class:`matplotlib.figure.Figure` objects directly (the library
never touches pyplot or selects a backend), so sphinx-gallery's matplotlib scraper, which asks
pyplot for its figures, does not see them. This scraper saves every figure bound to a name of the
example's namespace that it has not saved before, in the order they were made.
"""

from __future__ import annotations

import weakref


def _get_sg_image_scraper():
    """Entry point sphinx-gallery looks up for ``image_scrapers = ("sg_scraper",)``."""
    return scrape


_saved: weakref.WeakSet = weakref.WeakSet()


def scrape(block, block_vars, gallery_conf, **kwargs):
    from matplotlib.figure import Figure
    from sphinx_gallery.scrapers import figure_rst

    figures = [
        v
        for k, v in block_vars["example_globals"].items()
        if isinstance(v, Figure) and not k.startswith("_") and v not in _saved
    ]
    figures.sort(key=lambda f: f.number if getattr(f, "number", None) is not None else id(f))
    paths = []
    iterator = block_vars["image_path_iterator"]
    for fig in figures:
        path = next(iterator)
        fig.savefig(path, dpi=100)
        _saved.add(fig)
        paths.append(path)
    return figure_rst(paths, gallery_conf["src_dir"])
