"""Figures of open-loop designs (Chapter 3): optimal trajectories (EOS, POS), full-cycle signals,
the σ_z sweep and the phase portraits near the expected contact position."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from .base import axes_for, save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

OPERATIONS = ("making", "breaking")


def plot_optimal_trajectories(trajectories: Sequence[Any], path=None, title: str | None = None, ax=None) -> Figure:
    """Fig. 3.3-style figure: u, ι and h# ((3.44), (3.43)), a_b,sat, v, z against time, one line
    per trajectory (:class:`~softlanding.design.optimal.OptimalTrajectory`); saved to ``path`` if given.

    ``ax``: draw in these axes instead of a new figure (see
    :func:`~softlanding.plotting.base.axes_for`); their figure is returned."""
    fig, axes = axes_for(5, 1, figsize=(7, 10), sharex=True, ax=ax)
    for tr in trajectories:
        lab = f"{tr.method.upper()} {tr.operation}"
        tm = tr.time * 1e3
        axes[0].plot(tm, tr.u, label=lab)
        (ln,) = axes[1].plot(tm, tr.i, label=f"{lab} ι (3.44)")
        axes[1].plot(tm, tr.h_aux, "--", color=ln.get_color(), lw=0.8, label=f"{lab} h# (3.43)")
        axes[2].plot(tm, tr.bounced_acceleration, label=lab)
        axes[3].plot(tm, tr.v, label=lab)
        axes[4].plot(tm, tr.z * 1e3, label=lab)
    for ax, lab in zip(axes, ("u [V]", "ι, h# [A]", "a_b,sat [m/s²]", "v [m/s]", "z [mm]")):
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[1].legend(fontsize=7)
    axes[-1].set_xlabel("t [ms]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_full_cycle_signal(cycle: Any, path=None, title: str | None = None, ax=None) -> Figure:
    """Fig. 3.6-style figure of one full-cycle signal: voltage and current with the interval
    boundaries (take-off, end of the optimized interval), and the nominal position
    (``cycle``: a :class:`~softlanding.design.fullcycle.FullCycleSignal`).

    ``ax``: draw in these axes instead of a new figure (see
    :func:`~softlanding.plotting.base.axes_for`); their figure is returned."""
    fig, axes = axes_for(3, 1, figsize=(7, 7), sharex=True, ax=ax)
    tm = cycle.time * 1e3
    axes[0].plot(tm, cycle.voltage)
    axes[1].plot(tm, cycle.current)
    sim = cycle.simulation
    axes[2].plot(sim.time * 1e3, sim.position * 1e3)
    for ax, lab in zip(axes, ("voltage [V]", "current [A]", "z [mm]")):
        for tb in (cycle.t_takeoff, cycle.t_optimized_end):
            ax.axvline(tb * 1e3, color="k", lw=0.6, ls=":")
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [ms]")
    fig.suptitle(title or f"{cycle.method.upper()} {cycle.operation}: full-cycle signals")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_eos_pos(trajectories: Mapping[str, Mapping[str, Any]], path=None, ax=None) -> Figure:
    """Fig. 3.3: position, velocity, flux, voltage and current of EOS and POS, making and breaking.

    ``trajectories[operation][method]`` is an :class:`~softlanding.design.optimal.OptimalTrajectory`.

    ``ax``: draw in these axes instead of a new figure (see
    :func:`~softlanding.plotting.base.axes_for`); their figure is returned.
    """
    rows = (
        ("z", 1e3, "z [mm]"),
        ("v", 1.0, "v [m/s]"),
        ("phi", 1e6, "φ [µWb]"),
        ("u", 1.0, "u [V]"),
        ("i", 1.0, "ι [A]"),
    )
    fig, axes = axes_for(len(rows), 2, figsize=(10, 11), sharex="col", ax=ax)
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
    return save_figure(fig, path)


def plot_full_cycles(cycles: Mapping[str, Mapping[str, Any]], path=None, ax=None) -> Figure:
    """Fig. 3.6: full-cycle open-loop voltage and current signals, ``cycles[method][operation]``
    (:class:`~softlanding.design.fullcycle.FullCycleSignal`), with the optimized interval shaded.

    ``ax``: draw in these axes instead of a new figure (see
    :func:`~softlanding.plotting.base.axes_for`); their figure is returned."""
    fig, axes = axes_for(2, 2, figsize=(10, 6), sharex="col", ax=ax)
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
    return save_figure(fig, path)


def plot_sigma_z_sweep(sweep: Mapping, path=None, ax=None) -> Figure:
    """Fig. 3.5: E[|V_c|] (top) and E[|A_b|] (bottom) of EOS and POS against σ_z.

    ``sweep`` as returned by :func:`softlanding.thesis.chapter3.sigma_z_sweep`: ``sigma_z`` [m]
    and, per operation and method, the lists ``expected_contact_velocity`` [m/s] and
    ``expected_bounced_acceleration`` [m/s²].

    ``ax``: draw in these axes instead of a new figure (see
    :func:`~softlanding.plotting.base.axes_for`); their figure is returned.
    """
    ops = [op for op in OPERATIONS if op in sweep]
    fig, axes = axes_for(2, len(ops), figsize=(5 * len(ops), 6.5), squeeze=False, ax=ax)
    s = np.asarray(sweep["sigma_z"])
    for j, op in enumerate(ops):
        for m, style in (("eos", "s--"), ("pos", "o-")):
            if m not in sweep[op]:
                continue
            rec = sweep[op][m]
            axes[0, j].loglog(s, rec["expected_contact_velocity"], style, label=m.upper())
            axes[1, j].semilogx(s, rec["expected_bounced_acceleration"], style, label=m.upper())
        axes[0, j].set_title(op)
        axes[0, j].set_ylabel("E[|V_c|] [m/s]")
        axes[1, j].set_ylabel("E[|A_b|] [m/s²]")
        for ax in axes[:, j]:
            ax.set_xlabel("σ_z [m]")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_phase_portraits(portraits: Mapping, path=None, ax=None) -> Figure:
    """Fig. 3.4: v(z) (top), a_b,sat(z) (middle) and the contact-position density ρ_Zc(z)
    (3.57) (bottom) around μ_z, making left, breaking right.

    ``portraits`` as returned by :func:`softlanding.thesis.chapter3.phase_portraits`.

    ``ax``: draw in these axes instead of a new figure (see
    :func:`~softlanding.plotting.base.axes_for`); their figure is returned.
    """
    fig, axes = axes_for(3, 2, figsize=(10, 8.5), sharex="col", ax=ax)
    for j, op in enumerate(OPERATIONS):
        d = portraits[op]
        mu = d["mu_z"]
        for m, style in (("eos", "--"), ("pos", "-")):
            z = (np.asarray(d[m]["z"]) - mu) * 1e6
            for i, key in ((0, "v"), (1, "a_b_sat")):
                y = np.asarray(d[m][key])
                (ln,) = axes[i, j].plot(z, y, style, label=m.upper())
                if len(z) > 8:  # arrows: direction of motion in time
                    k = len(z) // 2
                    axes[i, j].annotate(
                        "",
                        xy=(z[k + 1], y[k + 1]),
                        xytext=(z[k - 1], y[k - 1]),
                        arrowprops={"arrowstyle": "->", "color": ln.get_color()},
                    )
        axes[2, j].plot((np.asarray(d["z_density"]) - mu) * 1e6, d["density"], "k-")
        axes[0, j].set_title(f"{op} (μ_z = {mu * 1e3:.3f} mm)")
        axes[0, j].set_ylabel("v [m/s]")
        axes[1, j].set_ylabel("a_b,sat [m/s²]")
        axes[2, j].set_ylabel("ρ_Zc [1/m]")
        axes[2, j].set_xlabel("z − μ_z [µm]")
        for ax in axes[:, j]:
            ax.grid(True, alpha=0.3)
        axes[0, j].legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)
