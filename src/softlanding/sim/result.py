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


def sample_trajectory(tr, yr, ts):
    """Values of a recorded trajectory ``(tr, yr)`` at times ``ts``: linear inside the integrator's
    steps, the post-event value at a duplicated time (an event or a step of the input)."""
    idx = np.clip(np.searchsorted(tr, ts, side="right") - 1, 0, tr.size - 2)
    t0 = tr[idx]
    t1 = tr[idx + 1]
    w = np.where(t1 > t0, (ts - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0)
    w = np.clip(w, 0.0, 1.0)
    return yr[idx] + w * (yr[idx + 1] - yr[idx])


#: Default sample period [s] of :meth:`SimulationResult.to_record`: 100 kHz, the rate of the
#: Section 2.5.2 identification records.
RECORD_SAMPLE_PERIOD = 1e-5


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
        return {
            "time": self.time,
            "position": self.position,
            "velocity": self.velocity,
            "bounce_index": self.bounce_index,
        }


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
        terms = [
            "resistive",
            "eddy",
            "damping",
            "friction",
            "impact",
            "gap_field_change",
            "core_change",
            "kinetic_change",
            "spring_change",
        ]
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
            "contacts": [
                {"time": c.time, "position": c.position, "velocity": c.velocity, "bounce_index": c.bounce_index}
                for c in self.contacts
            ],
            "bounces": self.bounces,
            "equivalent_contact_velocity": self.equivalent_contact_velocity(),
            "final_position": float(self.position[-1]),
            "final_mode": int(self.mode[-1]),
            "energy": {k: float(v) for k, v in eb.items()},
            "steps": self.stats,
            "settings": self.settings,
        }

    def to_record(self, sample_period: float = RECORD_SAMPLE_PERIOD):
        """The trajectory sampled every ``sample_period`` [s] as a :class:`~softlanding.records.Record`.

        Samples t_k = t_0 + k T_s up to the end of the simulation; the continuous signals are
        interpolated linearly inside the integrator's steps (:func:`sample_trajectory`), the
        discrete state is the one in force at t_k (after an event at t_k). Columns: time, voltage,
        current, position and the contact state q (6.9) from the mechanical part of the mode
        (1 z_min, 2 motion, 3 z_max; a fixed-position simulation has no contact column and its
        position in the metadata); extra columns velocity [m/s], flux [Wb] (``flux_linkage`` λ of
        a reduced form), core_mmf [A] and mode [-] (Fig. 3.2).
        """
        from ..errors import SignalError
        from ..records import Record

        if not (isinstance(sample_period, (int, float)) and math.isfinite(sample_period) and sample_period > 0):
            raise SignalError(f"sample_period = {sample_period!r} s must be a positive number")
        if self.time.size < 2:
            raise SignalError("to_record: the simulation kept no trajectory (record=False); simulate with record=True")
        t0, t1 = float(self.time[0]), float(self.time[-1])
        n = int(math.floor((t1 - t0) / sample_period * (1.0 + 1e-12))) + 1
        if n < 2:
            raise SignalError(
                f"sample_period = {sample_period:g} s is longer than the simulated time "
                f"{t1 - t0:g} s; choose a shorter one"
            )
        ts = t0 + np.arange(n) * sample_period
        k = np.clip(np.searchsorted(self.time, ts, side="right") - 1, 0, self.time.size - 1)
        mode = self.mode[k].astype(np.int64)
        fixed = bool(self.settings.get("fixed_position", False))
        position = sample_trajectory(self.time, self.position, ts)
        meta = {
            "description": f"simulated: {self.actuator_name}, RAM-{self.model.upper()}"
            f"{' (reduced form)' if self.reduced else ''}, {self.input} input",
            "actuator": self.actuator_name,
            "model": self.model,
            "input": self.input,
            "sample_period": float(sample_period),
        }
        if self.settings.get("operation"):
            meta["operation"] = self.settings["operation"]
        if fixed:
            meta["position"] = float(self.position[0])
        extra = {
            "velocity": sample_trajectory(self.time, self.velocity, ts),
            ("flux_linkage" if self.reduced else "flux"): sample_trajectory(self.time, self.flux, ts),
            "core_mmf": sample_trajectory(self.time, self.core_mmf, ts),
            "mode": mode,
        }
        return Record(
            time=ts,
            voltage=sample_trajectory(self.time, self.voltage, ts),
            current=sample_trajectory(self.time, self.current, ts),
            position=position,
            contact=None if fixed else (mode - 1) % 3 + 1,
            metadata=meta,
            extra=extra,
            source=f"simulation of {self.actuator_name}",
        )

    def to_csv(self, path, sample_period: float = RECORD_SAMPLE_PERIOD):
        """Write :meth:`to_record` as a record CSV (docs/records.md); returns the path."""
        from ..records import write_record_csv

        return write_record_csv(path, self.to_record(sample_period))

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
