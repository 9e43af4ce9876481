"""Histograms of Monte Carlo studies: the equivalent contact velocity (3.68) of open-loop
commutations of perturbed valves (Figs. 3.7-3.8)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from ..errors import ParameterError
from .base import axes_for, save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

OPERATIONS = ("making", "breaking")


def plot_open_loop_histograms(
    cases: Sequence[Mapping], operation: str = "making", path=None, bins: int = 60, v_max: float | None = None, ax=None
) -> Figure:
    """Figs. 3.7/3.8: relative-frequency histograms of v_c,eq (3.68), one panel per case.

    Rows are the (input, σ_T) cases, columns the methods (EOS left, POS right), as in the thesis.
    Each histogram is stacked: commutations with bounces (dark) on those without (light); the
    bar heights are fractions of all runs of the case. All panels of a figure share the bins.

    Parameters
    ----------
    cases : sequence of mappings
        Studies of :func:`softlanding.thesis.chapter3.open_loop_study`: ``settings`` (``method``,
        ``input``, ``sigma_temperature``, ``n_runs``), ``summary`` per operation and ``result``
        with the per-run ``<operation>_equivalent_velocity`` [m/s], ``_status`` and ``_bounced``.
    operation : {"making", "breaking"}
    path : str or Path, optional
        Where to save the figure (120 dpi for raster formats).
    bins : int
        Number of bins from 0 to ``v_max``.
    v_max : float, optional
        Upper edge [m/s]; default 1.02 × the largest finite v_c,eq of all cases.
    ax : matplotlib Axes or sequence of Axes, optional
        Draw in these axes instead of a new figure (see
        :func:`~softlanding.plotting.base.axes_for`); their figure is returned.
    """
    if operation not in OPERATIONS:
        raise ParameterError(f"operation = {operation!r}: use making or breaking")
    rows = []
    for c in cases:
        s = c["settings"]
        r = (s["input"], s["sigma_temperature"])
        if r not in rows:
            rows.append(r)
    methods = []
    for c in cases:
        if c["settings"]["method"] not in methods:
            methods.append(c["settings"]["method"])
    vals = []
    for c in cases:
        v = np.asarray(c["result"][f"{operation}_equivalent_velocity"])
        vals.append(v[np.isfinite(v)])
    hi = v_max if v_max is not None else 1.02 * max(float(v.max()) if v.size else 1.0 for v in vals)
    edges = np.linspace(0.0, hi, bins + 1)
    fig, axes = axes_for(
        len(rows), len(methods), figsize=(4.2 * len(methods), 2.3 * len(rows)), squeeze=False, sharex=True, ax=ax
    )
    for c, v in zip(cases, vals):
        s = c["settings"]
        ax = axes[rows.index((s["input"], s["sigma_temperature"])), methods.index(s["method"])]
        res = c["result"]
        veq = np.asarray(res[f"{operation}_equivalent_velocity"])
        ok = np.isfinite(veq) & (np.asarray(res[f"{operation}_status"]) == 0)
        b = np.asarray(res[f"{operation}_bounced"])[ok]
        x = np.clip(veq[ok], 0.0, hi)
        w = np.full(x.size, 1.0 / max(veq.size, 1))
        ax.hist(
            [x[b], x[~b]],
            bins=edges,
            weights=[w[b], w[~b]],
            stacked=True,
            color=["#1f4e79", "#9dc3e6"],
            label=["bounce", "no bounce"],
        )
        summ = c["summary"][operation]
        ax.axvline(summ["mean"], color="k", lw=0.8, ls="--")
        inp = "voltage" if s["input"] == "voltage" else "current"
        tlab = f", σ_T = {s['sigma_temperature']:g} °C" if s["input"] == "voltage" else ""
        ax.set_title(
            f"{s['method'].upper()}, {inp}{tlab}: mean {summ['mean']:.3f} m/s, {summ['bounce_fraction']:.0%} bounce",
            fontsize=8,
        )
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("v_c,eq [m/s]")
    for ax in axes[:, 0]:
        ax.set_ylabel("relative frequency")
    axes[0, -1].legend(fontsize=7)
    n_runs = cases[0]["settings"].get("n_runs", "")
    fig.suptitle(f"{operation}: equivalent contact velocity (3.68), {n_runs} runs per case")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_open_loop_case(study: Mapping, path=None, bins: int = 60, ax=None) -> Figure:
    """Histograms of v_c,eq (3.68) of one open-loop study (making left, breaking right), bounce
    (dark) / no bounce (light), the mean as a dashed line; ``study`` as in
    :func:`plot_open_loop_histograms`.

    ``ax``: draw in these axes instead of a new figure (see
    :func:`~softlanding.plotting.base.axes_for`); their figure is returned."""
    res = study["result"]
    s = study["settings"]
    fig, axes = axes_for(1, 2, figsize=(10, 3.6), ax=ax)
    for ax, op in zip(axes, OPERATIONS):
        key = f"{op}_equivalent_velocity"
        if key not in res:
            ax.set_visible(False)
            continue
        veq = np.asarray(res[key])
        ok = np.isfinite(veq) & (np.asarray(res[f"{op}_status"]) == 0)
        b = np.asarray(res[f"{op}_bounced"])[ok]
        x = veq[ok]
        w = np.full(x.size, 1.0 / max(veq.size, 1))
        edges = np.linspace(0.0, 1.02 * float(x.max()) if x.size else 1.0, bins + 1)
        ax.hist(
            [x[b], x[~b]],
            bins=edges,
            weights=[w[b], w[~b]],
            stacked=True,
            color=["#1f4e79", "#9dc3e6"],
            label=["bounce", "no bounce"],
        )
        summ = study["summary"][op]
        ax.axvline(summ["mean"], color="k", lw=0.8, ls="--", label=f"mean {summ['mean']:.3f} m/s")
        ax.set_title(f"{op}: {summ['bounce_fraction']:.0%} with bounces", fontsize=9)
        ax.set_xlabel("v_c,eq [m/s]")
        ax.set_ylabel("relative frequency")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(
        f"{str(s.get('method', '')).upper()} open loop, {s.get('input')} input, "
        f"σ_T = {s.get('sigma_temperature')} K, {s.get('n_runs')} runs",
        fontsize=10,
    )
    fig.tight_layout()
    return save_figure(fig, path)
