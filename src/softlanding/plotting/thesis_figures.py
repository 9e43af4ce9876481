"""Figures of the reproduction report that have no study command of their own: Fig. 2.7 (gap fit),
Fig. 3.3 (EOS against POS), Fig. 3.6 (full-cycle signals), Fig. 4.1 (run-to-run references and
nominal currents) and Figs. C.1-C.6 (sensitivities and replacement errors of Algorithm 4.4).

Every function takes computed results (no solving here) and returns a matplotlib Figure.
"""

from __future__ import annotations

import numpy as np

from .figures import _mpl

OPERATIONS = ("making", "breaking")


def plot_gap_fit(table, fit):
    """Fig. 2.7: R_g and R_g' of the (FEM-like) table as markers, the fitted (2.30) as lines."""
    from ..identification.gap import gap_model

    plt = _mpl()
    z = np.asarray(table.position)
    zz = np.linspace(z.min(), z.max(), 400)
    Rs, dRs = gap_model(zz, **fit.parameters)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    for ax, data, model, label, scale in ((axes[0], table.reluctance, Rs, r"$\mathcal{R}_g$ [1/µH]", 1e-6),
                                          (axes[1], table.derivative, dRs, r"$\mathcal{R}_g'$ [1/(µH mm)]", 1e-9)):
        ax.plot(1e3 * z, scale * np.asarray(data), "o", ms=4, mfc="none", label="table (generated geometry)")
        ax.plot(1e3 * zz, scale * model, "-", label="fit (2.30)")
        ax.set_xlabel("z [mm]")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title(f"NRMSE {100 * fit.nrmse_reluctance:.3f} %", fontsize=9)
    axes[1].set_title(f"NRMSE {100 * fit.nrmse_derivative:.3f} %", fontsize=9)
    fig.tight_layout()
    return fig


def plot_eos_pos(trajectories: dict):
    """Fig. 3.3: position, velocity, flux, voltage and current of EOS and POS, making and breaking.

    ``trajectories[operation][method]`` is an :class:`~softlanding.design.optimal.OptimalTrajectory`.
    """
    plt = _mpl()
    rows = (("z", 1e3, "z [mm]"), ("v", 1.0, "v [m/s]"), ("phi", 1e6, "φ [µWb]"), ("u", 1.0, "u [V]"),
            ("i", 1.0, "ι [A]"))
    fig, axes = plt.subplots(len(rows), 2, figsize=(10, 11), sharex="col")
    for c, op in enumerate(OPERATIONS):
        for method, tr in trajectories[op].items():
            for r, (name, scale, label) in enumerate(rows):
                axes[r, c].plot(1e3 * tr.time, scale * np.asarray(getattr(tr, name)), lw=1.2, label=method.upper())
                axes[r, c].set_ylabel(label)
                axes[r, c].grid(True, alpha=0.3)
        axes[0, c].set_title(op)
        axes[0, c].legend(fontsize=8)
        axes[-1, c].set_xlabel("t [ms]")
    fig.tight_layout()
    return fig


def plot_full_cycles(cycles: dict):
    """Fig. 3.6: full-cycle open-loop voltage and current signals, ``cycles[method][operation]``
    (:class:`~softlanding.design.fullcycle.FullCycle`), with the optimized interval shaded."""
    plt = _mpl()
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex="col")
    for c, op in enumerate(OPERATIONS):
        for method, by_op in cycles.items():
            cy = by_op[op]
            axes[0, c].plot(1e3 * cy.time, cy.voltage, lw=1.1, label=method.upper())
            axes[1, c].plot(1e3 * cy.time, cy.current, lw=1.1, label=method.upper())
        first = next(iter(cycles.values()))[op]
        for ax in axes[:, c]:
            ax.axvspan(1e3 * first.t_takeoff, 1e3 * first.t_optimized_end, color="0.85", zorder=0)
            ax.grid(True, alpha=0.3)
        axes[0, c].set_title(f"{op} cycle (optimized interval shaded)")
        axes[0, c].set_ylabel("u [V]")
        axes[1, c].set_ylabel("ι [A]")
        axes[1, c].set_xlabel("t [ms]")
        axes[0, c].legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_references_and_currents(parametrizations: dict):
    """Fig. 4.1: desired position trajectories and nominal (χ = 0) current signals of the
    run-to-run input function, ``parametrizations[operation]``
    (:class:`~softlanding.control.flatness.CurrentParametrization`)."""
    plt = _mpl()
    fig, axes = plt.subplots(2, 2, figsize=(10, 5.5), sharex="col")
    for c, op in enumerate(OPERATIONS):
        p = parametrizations[op]
        ref = p.reference
        t, cur, _ = p.motion_current(np.zeros(p.dim), warn=False)
        axes[0, c].plot(1e3 * ref.time, 1e3 * ref.z, lw=1.3)
        axes[1, c].plot(1e3 * t, cur, lw=1.3)
        axes[0, c].set_title(op)
        axes[0, c].set_ylabel("z_ref [mm]")
        axes[1, c].set_ylabel("nominal ι [A]")
        axes[1, c].set_xlabel("t [ms]")
        for ax in axes[:, c]:
            ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def plot_sensitivities(histories: dict, which: str = "G"):
    """Figs. C.1, C.3, C.5 (``which="G"``: sensitivities ∇U(t) before each removal) or C.2, C.4,
    C.6 (``which="error"``: ∇U_j − ∇U χ_\\j of each removed variable, with ±χ_tol).

    ``histories[operation] = (times, passes)`` from
    :func:`~softlanding.control.reduction.sensitivity_history`; ``histories["tolerance"]`` [A].
    """
    plt = _mpl()
    tol = histories.get("tolerance")
    n = max(len(h[1]) - (1 if which == "error" else 0) for k, h in histories.items() if k in OPERATIONS)
    n = min(n, 3)
    fig, axes = plt.subplots(n, 2, figsize=(11, 3.0 * n), squeeze=False, sharex="col")
    for c, op in enumerate(OPERATIONS):
        t, passes = histories[op]
        for r in range(n):
            ax = axes[r, c]
            if r >= len(passes) or (which == "error" and passes[r]["error"] is None):
                ax.set_visible(False)
                continue
            ps = passes[r]
            if which == "G":
                for k, name in enumerate(ps["names"]):
                    ax.plot(1e3 * t, 1e3 * ps["G"][:, k], lw=1.0, label=name)
                ax.set_ylabel(f"∇U, d = {len(ps['names'])} [mA]")
                lim = np.percentile(np.abs(1e3 * ps["G"]), 99)
                ax.set_ylim(-1.1 * lim, 1.1 * lim)
                ax.legend(fontsize=6, ncol=3)
            else:
                ax.plot(1e3 * t, 1e3 * ps["error"], lw=1.0, label=f"removed {ps['removed']}")
                if tol:
                    for s in (-1, 1):
                        ax.axhline(1e3 * s * tol, color="k", ls="--", lw=0.8)
                ax.set_ylabel("error [mA]")
                ax.legend(fontsize=7)
            ax.grid(True, alpha=0.3)
        axes[0, c].set_title(op)
        axes[-1, c].set_xlabel("t [ms]")
    fig.tight_layout()
    return fig
