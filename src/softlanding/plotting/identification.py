"""Figures of identification (Chapter 2): the gap-reluctance fit (Fig. 2.7) and the ι-φ
hysteresis loops of fitted core models (Fig. 2.9)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from .base import axes_for, save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def plot_gap_fit(table: Any, fit: Any, path=None, ax=None) -> Figure:
    """Fig. 2.7: R_g and R_g' of the (FEM-like) table as markers, the fitted (2.30), (2.32) as
    lines (``fit.evaluate`` on 400 positions spanning the table); saved at 120 dpi. ``table`` is a
    :class:`~softlanding.identification.synthetic.GapTable`, ``fit`` a
    :class:`~softlanding.identification.gap.GapFit`.

    ``ax``: draw in these axes instead of a new figure (see
    :func:`~softlanding.plotting.base.axes_for`); their figure is returned."""
    z = np.asarray(table.position)
    zz = np.linspace(z.min(), z.max(), 400)
    Rs, dRs = fit.evaluate(zz)
    fig, axes = axes_for(1, 2, figsize=(9, 3.6), ax=ax)
    for ax, data, model, label, scale in (
        (axes[0], table.reluctance, Rs, r"$\mathcal{R}_g$ [1/µH]", 1e-6),
        (axes[1], table.derivative, dRs, r"$\mathcal{R}_g'$ [1/(µH mm)]", 1e-9),
    ):
        ax.plot(1e3 * z, scale * np.asarray(data), "o", ms=4, mfc="none", label="table (generated geometry)")
        ax.plot(1e3 * zz, scale * model, "-", label="fit (2.30)")
        ax.set_xlabel("z [mm]")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title(f"NRMSE {100 * fit.nrmse_reluctance:.3f} %", fontsize=9)
    axes[1].set_title(f"NRMSE {100 * fit.nrmse_derivative:.3f} %", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_hysteresis_loops(
    fits: Mapping[str, Any], loops: Mapping[str, Mapping], path=None, title: str | None = None, ax=None
) -> Figure:
    """Fig. 2.9-style ι-φ curves, one panel per fitted model: the record (flux estimate against
    current) and the fitted model, with the weighted NRMSE (2.100) of the fit; saved at 130 dpi.

    Parameters
    ----------
    fits : mapping of model name ("fk", "ja", "gp") to CoreFit
        Of :func:`softlanding.identification.core.fit_core` (its ``errors`` head the panels).
    loops : mapping of model name to the curves of a fit
        Of :meth:`CoreFit.loop <softlanding.identification.core.CoreFit.loop>`: ``record_current``
        [A], ``record_flux`` [Wb], ``model_current``, ``model_flux``.
    title : str, optional
        Heading of the figure (e.g. the records' true core).
    ax : matplotlib Axes or sequence of Axes, optional
        Draw in these axes instead of a new figure (see
        :func:`~softlanding.plotting.base.axes_for`); their figure is returned.
    """
    fig, axes = axes_for(1, len(fits), figsize=(4.2 * len(fits), 3.6), sharey=True, ax=ax)
    axes = np.atleast_1d(axes)
    for ax, (m, f) in zip(axes, fits.items()):
        loop = loops[m]
        ax.plot(loop["record_current"], 1e6 * loop["record_flux"], ".", ms=1, color="0.6", label="record (estimated φ)")
        ax.plot(loop["model_current"], 1e6 * loop["model_flux"], "-", lw=0.8, label=f"RAM-{m.upper()} fit")
        ax.set_xlabel("ι [A]")
        ax.set_title(
            f"RAM-{m.upper()}: wNRMSE φ {100 * f.errors['wNRMSE_flux']:.2f} %, ι "
            f"{100 * f.errors['wNRMSE_current']:.2f} %",
            fontsize=8,
        )
        ax.legend(fontsize=7)
    axes[0].set_ylabel("φ [µWb]")
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path, dpi=130)
