"""Matplotlib figures of simulation results (imported lazily: matplotlib is slow to import)."""

from __future__ import annotations

from pathlib import Path


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_simulation(results, path=None, title=None, labels=None):
    """Plot coil voltage, current, flux, position and velocity of one or more simulations.

    Parameters
    ----------
    results : list of SimulationResult
        Drawn on shared axes (e.g. a making and a breaking operation placed one after the other,
        or the same operation for several models).
    path : str or Path, optional
        Where to save the figure (PNG, SVG, PDF by extension).
    labels : list of str, optional
        Legend entries, one per result.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = _mpl()
    fig, axes = plt.subplots(5, 1, figsize=(8, 10), sharex=True)
    rows = [
        ("voltage", 1.0, "u = v_coil [V]"),
        ("current", 1.0, "ι [A]"),
        ("flux", 1e6, "φ [µWb]"),
        ("position", 1e3, "z [mm]"),
        ("velocity", 1.0, "v [m/s]"),
    ]
    for k, r in enumerate(results):
        lab = labels[k] if labels else None
        t_ms = r.time * 1e3
        for ax, (name, scale, ylabel) in zip(axes, rows):
            y = getattr(r, name)
            if r.reduced and name == "flux":
                ylabel = "λ [mWb]"
                scale = 1e3
            ax.plot(t_ms, y * scale, lw=1.2, label=lab)
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.3)
        for c in r.contacts:
            axes[3].plot(c.time * 1e3, c.position * 1e3, "kx", ms=7)
            axes[4].plot(c.time * 1e3, c.velocity, "rv" if c.velocity < 0 else "r^", ms=7)
            axes[4].annotate(f"{c.velocity:+.3f} m/s", (c.time * 1e3, c.velocity), textcoords="offset points",
                             xytext=(4, 4), fontsize=8)
    axes[-1].set_xlabel("t [ms]")
    if labels:
        axes[0].legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def save_figure(fig, path=None, dpi: int = 120):
    """Write ``fig`` to ``path`` (folders created; the format follows the suffix) and close it;
    with ``path=None`` leave it open. Returns the figure."""
    if path is not None:
        import matplotlib.pyplot as plt

        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
    return fig
