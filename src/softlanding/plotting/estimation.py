"""Figures of position estimation (Chapter 6): the estimates of one record, the core fit of
(6.40), the RAM-JA reference cycle (Fig. 6.2), the Monte Carlo sweep (Fig. 6.3) and the worst
case (Fig. 6.4)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from .base import axes_for, save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

OPERATIONS = ("making", "breaking")


def plot_estimate(result: Any, path=None, title: str | None = None, ax=None) -> Figure:
    """Estimated position (±2σ band, the forward EKF pass of a smoother, the true position if
    the record has it), velocity and the contact state q against time; saved at 120 dpi
    (``result``: an :class:`~softlanding.estimation.filters.EstimationResult`).

    ``ax``: draw in these axes instead of a new figure (see
    :func:`~softlanding.plotting.base.axes_for`); their figure is returned."""
    t = result.time * 1e3
    fig, ax = axes_for(3, 1, figsize=(9, 8), sharex=True, ax=ax)
    ax[0].fill_between(
        t,
        (result.position - 2 * result.position_std) * 1e3,
        (result.position + 2 * result.position_std) * 1e3,
        color="C0",
        alpha=0.25,
        lw=0,
        label="±2σ",
    )
    ax[0].plot(t, result.position * 1e3, "C0", label=result.estimator.upper())
    if result.estimator != "ekf":
        m = result.model
        ax[0].plot(
            t, (m.z_min + m.travel * result.filtered_state[:, 0]) * 1e3, "C1--", lw=1, label="EKF (forward pass)"
        )
    if result.reference_position is not None:
        ax[0].plot(t, result.reference_position * 1e3, "k:", lw=1.2, label="true")
    ax[0].set_ylabel("position [mm]")
    ax[0].legend(fontsize=8)
    ax[1].fill_between(
        t,
        result.velocity - 2 * result.velocity_std,
        result.velocity + 2 * result.velocity_std,
        color="C0",
        alpha=0.25,
        lw=0,
    )
    ax[1].plot(t, result.velocity, "C0")
    if result.reference_position is not None:
        vr = np.zeros_like(result.reference_position)
        vr[1:] = np.diff(result.reference_position) / np.diff(result.time)
        ax[1].plot(t, vr, "k:", lw=1.2)
    ax[1].set_ylabel("velocity [m/s]")
    ax[2].step(t, result.contact, where="post", color="k")
    ax[2].set_ylabel("contact q")
    ax[2].set_yticks([1, 2, 3])
    ax[2].set_xlabel("time [ms]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_core_fit(fit: Any, model: Any, z_norm, flux_linkage, current, path=None, time=None, ax=None) -> Figure:
    """Figure of the core fit (6.40): core current ι − R_g# λ against λ (reference loop and the
    fitted R_c# λ), and the current of the reference against h#(z#_ref, λ_ref, 0) (6.2) with the
    fitted constants; saved at 120 dpi.

    Parameters
    ----------
    fit : EstimatorCoreFit
        Of :func:`softlanding.estimation.fit_core_reluctance`; ``fit.apply(model)`` gives the
        fitted model whose ``core_reluctance`` and ``current`` are drawn.
    model : EstimatorModel
        Supplies R_g# (``gap_reluctance``).
    z_norm, flux_linkage, current : array_like
        Reference normalized position z#, flux linkage λ [Wb] and current [A].
    time : array_like, optional
        Sample times [s]; the abscissa of the right panel is the sample index without it.
    ax : matplotlib Axes or sequence of Axes, optional
        Draw in these axes instead of a new figure (see
        :func:`~softlanding.plotting.base.axes_for`); their figure is returned.
    """
    zs = np.asarray(z_norm, dtype=float)
    lam = np.asarray(flux_linkage, dtype=float)
    cur = np.asarray(current, dtype=float)
    m = fit.apply(model)
    fig, ax = axes_for(1, 2, figsize=(10, 4), ax=ax)
    ax[0].plot(lam * 1e3, (cur - model.gap_reluctance(zs) * lam) * 1e3, ".", ms=2, label="reference (RAM-JA)")
    grid = np.linspace(0.0, float(np.max(np.abs(lam))), 200)
    ax[0].plot(
        grid * 1e3,
        m.core_reluctance(grid) * grid * 1e3,
        "-",
        label=f"fit: R_c0# = {fit.R_c0:.3g} 1/H, λ_sat = {fit.lambda_sat:.4g} Wb",
    )
    ax[0].set_xlabel("flux linkage λ [mWb]")
    ax[0].set_ylabel("ι − R_g#(z#) λ [mA]")
    ax[0].set_title("core term of h# (6.2), (6.40)")
    ax[0].legend(fontsize=8)
    t = np.arange(cur.size) if time is None else np.asarray(time, dtype=float) * 1e3
    ax[1].plot(t, cur * 1e3, label="reference current")
    ax[1].plot(t, m.current(zs, lam) * 1e3, "--", label="h#(z#_ref, λ_ref, 0), fitted")
    ax[1].set_xlabel("time [ms]" if time is not None else "sample")
    ax[1].set_ylabel("current [mA]")
    ax[1].set_title(f"rms residual {fit.rms_residual * 1e3:.2f} mA")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_reference_cycle(reference, path=None, ax=None) -> Figure:
    """Fig. 6.2: position, current, velocity, contact state, φ-F_c loop and voltage of the
    RAM-JA reference cycle (the ``dense`` signals of a
    :class:`softlanding.thesis.chapter6.ReferenceCycle`); saved at 120 dpi.

    ``ax``: draw in these axes instead of a new figure (see
    :func:`~softlanding.plotting.base.axes_for`); their figure is returned."""
    D = reference.dense
    t = D["time"] * 1e3
    fig, ax = axes_for(3, 2, figsize=(11, 8), ax=ax)
    motion = D["contact"] == 2
    ax[0, 0].plot(t, D["position"] * 1e3, "C0", lw=1)
    ax[0, 0].plot(t[motion], D["position"][motion] * 1e3, "C0.", ms=1.5)
    ax[0, 0].set_ylabel("(a) position [mm]")
    ax[0, 1].plot(t, D["current"] * 1e3, "C1")
    ax[0, 1].set_ylabel("(b) current [mA]")
    ax[1, 0].plot(t, D["velocity"], "C0")
    ax[1, 0].set_ylabel("(c) velocity [m/s]")
    ax[1, 1].step(t, D["contact"], "k", where="post")
    ax[1, 1].set_yticks([1, 2, 3])
    ax[1, 1].set_ylabel("(d) contact state q")
    ax[2, 0].plot(D["core_mmf"], D["flux"] * 1e6, "C2")
    ax[2, 0].set_xlabel("core MMF F_c [A]")
    ax[2, 0].set_ylabel("(e) flux φ [µWb]")
    ax[2, 1].plot(t, D["voltage"], "C3")
    ax[2, 1].set_ylabel("(f) voltage [V]")
    for a in (ax[0, 0], ax[0, 1], ax[1, 0], ax[1, 1], ax[2, 1]):
        a.set_xlabel("time [ms]")
    fig.suptitle("RAM-JA reference (Table 6.1), quintic motions of 4 ms (Section 6.4.1, Fig. 6.2)")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_estimation_sweep(results: Sequence, path=None, ax=None) -> Figure:
    """Fig. 6.3: mean NRMSE (6.52) of position and velocity against Δε, per operation and
    estimator, from each result's ``delta_eps`` and ``summary()`` (estimators in its order;
    :class:`softlanding.thesis.chapter6.MonteCarloResult`); saved at 120 dpi.

    ``ax``: draw in these axes instead of a new figure (see
    :func:`~softlanding.plotting.base.axes_for`); their figure is returned."""
    fig, ax = axes_for(2, 2, figsize=(10, 7), sharex=True, ax=ax)
    de = [r.delta_eps for r in results]
    summaries = [r.summary() for r in results]
    for qi, qn in enumerate(("position", "velocity")):
        for o, op in enumerate(OPERATIONS):
            a = ax[qi, o]
            for e in summaries[0]:
                a.plot(
                    de,
                    [s[e][op][f"mean_nrmse_{qn}"] for s in summaries],
                    "o-",
                    label=e.upper().replace("-NO-EI", "\\e_ι").replace("-NO-EF", "\\e_F"),
                )
            a.set_xscale("log")
            a.set_yscale("log")
            a.set_title(f"({'abcd'[2 * qi + o]}) {op}: NRMSE of {qn}")
            a.grid(True, which="both", alpha=0.3)
            if qi == 1:
                a.set_xlabel("Δε")
    ax[0, 0].legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_worst_case(worst: Mapping, path=None, ax=None) -> Figure:
    """Fig. 6.4: position of the worst ERTSS run - reference, EKF and ERTSS; ``worst`` as returned
    by :func:`softlanding.thesis.chapter6.worst_case_estimates`. Saved at 120 dpi.

    ``ax``: draw in these axes instead of a new figure (see
    :func:`~softlanding.plotting.base.axes_for`); their figure is returned."""
    rec = worst["record"]
    t = rec.time * 1e3
    fig, ax = axes_for(1, 1, figsize=(9, 4), ax=ax)
    ax.plot(t, rec.position * 1e3, "k", lw=1.5, label="reference")
    ax.plot(t, worst["ekf"].position * 1e3, "C1", lw=1, label="EKF")
    ax.plot(t, worst["ertss"].position * 1e3, "C0--", lw=1, label="ERTSS")
    w = worst["worst_case"]
    ax.set_title(f"worst ERTSS run {w['run']} ({w['operation']}, NRMSE_z = {w['nrmse_position']:.3g})")
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("position [mm]")
    ax.legend()
    fig.tight_layout()
    return save_figure(fig, path)
