"""Simulation results: trajectory, contact log, energy balance, plots."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

MODE_NAMES = {
    1: "at z_min",
    2: "in motion",
    3: "at z_max",
    4: "at z_min, diode blocking",
    5: "in motion, diode blocking",
    6: "at z_max, diode blocking",
}


@dataclass(frozen=True)
class Contact:
    """One impact of the armature on a stop.

    Attributes
    ----------
    time : float
        Instant of the impact [s].
    position : float
        The stop hit, z_min or z_max [m].
    velocity : float
        Velocity just before the impact [m/s] (negative when closing onto z_min).
    bounce_index : int
        0 for the first impact of a landing, 1, 2, … for the bounces that follow it.
    """

    time: float
    position: float
    velocity: float
    bounce_index: int

    def as_dict(self) -> dict:
        return {"time": self.time, "position": self.position, "velocity": self.velocity,
                "bounce_index": self.bounce_index}


@dataclass
class SimulationResult:
    """Trajectory of one simulation of the hybrid automaton.

    Arrays hold every accepted integrator step plus every event and input knot (so steps of the
    input appear as two points at the same time).

    Attributes
    ----------
    time : ndarray [s]
    position : ndarray, z [m]
    velocity : ndarray, v [m/s]
    flux : ndarray, φ [Wb] (λ = Nφ [Wb] for the reduced forms)
    core_mmf : ndarray, F_c [A] (RAM-FK: F_c(φ) of (2.37); RAM-JA: the state; reduced RAM-JA: M_c# [A])
    current : ndarray, coil current ι [A]
    voltage : ndarray, coil voltage v_coil [V]
    mode : ndarray of int, discrete state q ∈ 1..6 (Fig. 3.2)
    contacts : list of Contact
    energy : dict of float [J], see :meth:`energy_balance`
    """

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    flux: np.ndarray
    core_mmf: np.ndarray
    current: np.ndarray
    voltage: np.ndarray
    mode: np.ndarray
    contacts: list
    energy: dict
    model: str
    input: str
    reduced: bool
    actuator_name: str
    settings: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)

    # ----------------------------------------------------------------- contacts
    @property
    def contact_velocities(self) -> np.ndarray:
        """Velocities just before every impact [m/s] (bounces included)."""
        return np.array([c.velocity for c in self.contacts])

    @property
    def bounces(self) -> int:
        """Number of impacts that are bounces (bounce_index ≥ 1)."""
        return sum(1 for c in self.contacts if c.bounce_index >= 1)

    @property
    def first_contact(self) -> Contact | None:
        return self.contacts[0] if self.contacts else None

    def equivalent_contact_velocity(self) -> float:
        """v_c,eq = sqrt(Σ v_ci²) over all impacts [m/s], (3.68)/(5.42)."""
        v = self.contact_velocities
        return float(math.sqrt(np.sum(v * v))) if v.size else 0.0

    # ----------------------------------------------------------------- energy
    def energy_balance(self) -> dict:
        """Energy bookkeeping [J] (docs/automaton.md).

        Returns a dict with ``terminal`` (∫ v_coil ι dt), the sinks ``resistive``, ``eddy``,
        ``damping``, ``friction``, ``impact``, the storage changes ``gap_field_change``,
        ``core_change`` (RAM-FK: closed-form stored core energy; RAM-JA: ∫ F_c dφ, stored change
        plus hysteresis loss), ``kinetic_change``, ``spring_change``, and ``residual`` =
        terminal − Σ(rest), ``relative_residual`` = residual / max(|terminal|, Σ|terms|).
        """
        e = dict(self.energy)
        terms = ["resistive", "eddy", "damping", "friction", "impact", "gap_field_change", "core_change",
                 "kinetic_change", "spring_change"]
        total = sum(e[k] for k in terms)
        scale = max(abs(e["terminal"]), sum(abs(e[k]) for k in terms), 1e-300)
        e["residual"] = e["terminal"] - total
        e["relative_residual"] = e["residual"] / scale
        return e

    # ----------------------------------------------------------------- export
    def summary(self) -> dict[str, Any]:
        """JSON-ready summary: contacts, bounce count, equivalent contact velocity, energy."""
        eb = self.energy_balance()
        return {
            "actuator": self.actuator_name,
            "model": self.model,
            "input": self.input,
            "contacts": [{"time": c.time, "position": c.position, "velocity": c.velocity,
                          "bounce_index": c.bounce_index} for c in self.contacts],
            "bounces": self.bounces,
            "equivalent_contact_velocity": self.equivalent_contact_velocity(),
            "final_position": float(self.position[-1]),
            "final_mode": int(self.mode[-1]),
            "energy": {k: float(v) for k, v in eb.items()},
            "steps": self.stats,
            "settings": self.settings,
        }

    def to_csv(self, path) -> None:
        """Write the trajectory as CSV with SI units in the header."""
        header = "time [s],position [m],velocity [m/s],flux [Wb],core_mmf [A],current [A],voltage [V],mode"
        data = np.column_stack([self.time, self.position, self.velocity, self.flux, self.core_mmf,
                                self.current, self.voltage, self.mode])
        np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.10g")

    def resample(self, times) -> dict:
        """Linear interpolation of the continuous signals on ``times`` [s]."""
        t = np.asarray(times, float)
        out = {"time": t}
        for name in ("position", "velocity", "flux", "core_mmf", "current", "voltage"):
            out[name] = np.interp(t, self.time, getattr(self, name))
        return out

    def plot(self, path=None, title: str | None = None):
        """Figure of u, ι, φ, z and v against time with the contacts marked; saved if ``path``.

        Returns a :class:`matplotlib.figure.Figure` (:func:`softlanding.plotting.plot_simulation`);
        the matplotlib backend is left as it is.
        """
        from ..plotting.simulation import plot_simulation

        return plot_simulation([self], path=path, title=title)
