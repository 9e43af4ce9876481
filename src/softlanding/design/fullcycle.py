"""Full-cycle open-loop input signals built from an optimal trajectory (Section 3.5.2, Fig. 3.6).

A switching operation driven open loop by an optimal solution has three intervals:

1. **before take-off**: a constant voltage (``u_ub`` for making, ``u_lb`` for breaking) changes
   the flux from its resting value until the magnetic force balances the spring, the take-off
   condition (3.8) of the optimal trajectory. Making starts de-energized at z_max (3.63);
   breaking starts at rest on z_min in the steady state of the holding voltage (``u_ub``, the
   voltage that ends a making operation). The length of the interval has no closed form and is
   found by integrating the flux equation (3.40b) at fixed position, with the diode of Fig. 3.2
   (the flux follows (3.45) if the current would turn negative);
2. **optimized**: the optimal voltage u*(t − t_takeoff) over [0, t_f];
3. **after**: a constant voltage (``u_ub`` for making, 0 for breaking) long enough for the
   armature to reach and stay on the stop.

The current signal is obtained as in the thesis: the nominal actuator is simulated with the
voltage signal on the six-mode hybrid automaton of Fig. 3.2 (diode) and the current is its output
(3.44). Both signals can be applied open loop (voltage input, or an ideal current source) to any
actuator with :meth:`FullCycleSignal.simulate`, and exported as CSV for an arbitrary waveform
generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..model.reluctance import gap_reluctance
from ..model.saturation import core_mmf_fk, core_reluctance_fk, flux_from_current_fk
from ..sim.signals import LINEAR, Signal, write_signal_csv
from ..sim.simulate import simulate

__all__ = ["FullCycleSignal", "full_cycle", "pre_takeoff_time"]

_STEP = 1e-9  # s: width of the linear ramp that represents a voltage step between two intervals


def _gap(actuator, z):
    return gap_reluctance(float(z), actuator.R_g0, actuator.dR_g0, actuator.k1, actuator.k2)


def pre_takeoff_time(
    actuator, z: float, phi_start: float, phi_takeoff: float, voltage: float, t_max: float = 0.1
) -> float:
    """Time [s] for the flux to go from ``phi_start`` to ``phi_takeoff`` at fixed position ``z``.

    Integrates (3.40b) under the constant ``voltage`` with the diode of Fig. 3.2: when the
    current (3.44) would be negative the flux follows (3.45), ``dφ/dt = −(R_g + R_c) φ / k_eddy``
    (the two expressions agree at zero current, so the switch is continuous).

    Raises
    ------
    ParameterError
        If the take-off flux is not reached within ``t_max`` (the voltage cannot move the flux
        there, e.g. a holding voltage too low to lift the armature).
    """
    from scipy.integrate import solve_ivp

    a = actuator
    Rg = _gap(a, z)
    N, R, k = a.N, a.R, a.k_eddy
    den = N * N + R * k

    def rhs(t, y):
        phi = y[0]
        th = (Rg + core_reluctance_fk(phi, a.R_c0, a.phi_sat)) * phi  # (2.12), (2.37)
        current = (N * th + k * voltage) / den
        if current < 0.0 and k > 0.0:
            return [-th / k]
        return [(N * voltage - R * th) / den]

    if phi_start == phi_takeoff:
        return 0.0

    def reach(t, y):
        return y[0] - phi_takeoff

    reach.terminal = True
    sol = solve_ivp(rhs, (0.0, t_max), [phi_start], events=reach, rtol=1e-11, atol=1e-16, method="LSODA")
    if not sol.t_events[0].size:
        raise ParameterError(
            f"the constant voltage {voltage:g} V does not bring the flux from {phi_start:.4g} Wb to the take-off flux "
            f"{phi_takeoff:.4g} Wb at z = {z:g} m within {t_max:g} s; the armature would never take off — use a "
            "voltage bound of larger magnitude"
        )
    return float(sol.t_events[0][0])


@dataclass
class FullCycleSignal:
    """Open-loop voltage and current signals of one operation (Fig. 3.6).

    Attributes
    ----------
    operation : {"making", "breaking"}
    method : {"pos", "eos"}
    time, voltage, current : ndarray
        Uniformly sampled signals [s], [V], [A] (the CSV export).
    t_takeoff : float
        End of the constant interval before take-off = start of the optimized interval [s].
    t_optimized_end : float
        End of the optimized interval, ``t_takeoff + t_f`` [s].
    t_end : float
        End of the signal [s]; the last value is held after it.
    pre_voltage, post_voltage : float
        Constant voltages before take-off and after the optimized interval [V].
    hold_voltage : float
        Breaking: steady voltage that holds the armature on z_min before t = 0 (``u_ub``) [V].
    initial_state : ndarray
        (z, v, φ, F_c) at t = 0 of the nominal actuator (3.63) or the held state.
    simulation : SimulationResult
        Nominal simulation with the voltage signal (diode) that produced :attr:`current`.
    trajectory : OptimalTrajectory
    """

    operation: str
    method: str
    time: np.ndarray = field(repr=False)
    voltage: np.ndarray = field(repr=False)
    current: np.ndarray = field(repr=False)
    t_takeoff: float
    t_optimized_end: float
    t_end: float
    pre_voltage: float
    post_voltage: float
    hold_voltage: float
    initial_state: np.ndarray = field(repr=False)
    simulation: Any = field(repr=False)
    trajectory: Any = field(repr=False)
    actuator: Any = field(repr=False)
    _voltage_knots: tuple = field(repr=False, default=())

    @property
    def intervals(self) -> dict[str, tuple[float, float]]:
        """The three intervals of Fig. 3.6: ``pre_takeoff``, ``optimized``, ``hold`` [s]."""
        return {
            "pre_takeoff": (0.0, self.t_takeoff),
            "optimized": (self.t_takeoff, self.t_optimized_end),
            "hold": (self.t_optimized_end, self.t_end),
        }

    def voltage_signal(self):
        """The voltage as a :class:`softlanding.sim.Signal` (exact optimal samples, linear).

        Steps between intervals are ramps of 1 ns. Apply with
        ``simulate(actuator, sig, input="voltage", **self.simulate_options("voltage"))``.
        """
        t, v = self._voltage_knots
        return Signal(t, v, LINEAR, "voltage", f"{self.method.upper()} {self.operation} full-cycle voltage")

    def current_signal(self):
        """The current as a :class:`softlanding.sim.Signal` (uniform samples, linear).

        Apply with ``simulate(actuator, sig, input="current", **self.simulate_options("current", actuator))``.
        """
        return Signal(
            self.time, self.current, LINEAR, "current", f"{self.method.upper()} {self.operation} full-cycle current"
        )

    def simulate_options(self, input: str = "voltage", actuator=None) -> dict:
        """Keyword arguments of :func:`softlanding.sim.simulate` that reproduce the cycle's setup.

        ``operation`` sets the initial state (making: de-energized on z_max, (3.63); breaking: held
        on z_min). For breaking, ``hold_voltage`` is the voltage whose steady state is the holding
        state before t = 0: ``u_ub`` for voltage input; for current input, the current source
        holds the first current sample, so ``hold_voltage = current[0] × R`` of ``actuator``
        (the simulator holds ``hold_voltage / R``). Voltage input uses the diode of Fig. 3.2.
        """
        if input not in ("voltage", "current"):
            raise ParameterError(f"input = {input!r}: use 'voltage' or 'current'")
        opts: dict[str, Any] = {"operation": self.operation, "t_end": self.t_end}
        if input == "voltage":
            opts["diode"] = True
            opts["hold_voltage"] = self.hold_voltage
        else:
            R = (actuator or self.actuator).R
            opts["hold_voltage"] = float(self.current[0]) * R if self.operation == "breaking" else self.hold_voltage
        return opts

    def simulate(self, actuator=None, input: str = "voltage", **kwargs):
        """Apply the signal open loop to ``actuator`` (default: the nominal one).

        ``input="voltage"`` applies :meth:`voltage_signal` through the diode automaton;
        ``input="current"`` applies :meth:`current_signal` as an ideal current source. Extra
        keyword arguments go to :func:`softlanding.sim.simulate` (e.g. ``t_end``, ``record``).
        """
        act = self.actuator if actuator is None else actuator
        sig = self.voltage_signal() if input == "voltage" else self.current_signal()
        opts = self.simulate_options(input, act)
        opts.update(kwargs)
        return simulate(act, sig, input=input, **opts)

    def to_csv(self, path) -> None:
        """Write ``time [s], voltage [V], current [A]`` (uniform samples) for a waveform generator."""
        write_signal_csv(path, self.time, voltage=self.voltage, current=self.current)


def full_cycle(
    actuator,
    operation: str,
    trajectory,
    *,
    hold_time: float | None = None,
    sample_period: float = 1e-6,
    rtol: float = 1e-9,
) -> FullCycleSignal:
    """Build the full-cycle voltage and current signals of one operation (Fig. 3.6).

    Parameters
    ----------
    actuator : ActuatorParameters
        Nominal actuator (the one the trajectory was designed for).
    operation : {"making", "breaking"}
        Must match ``trajectory.operation``.
    trajectory : OptimalTrajectory
        From :func:`softlanding.design.optimal.solve_optimal`.
    hold_time : float, optional
        Length of the constant interval after the optimized one [s]; default ``2 t_f``.
    sample_period : float
        Spacing of the uniformly sampled output (CSV) [s].
    rtol : float
        Tolerance of the nominal simulation that gives the current.

    Returns
    -------
    FullCycleSignal
    """
    if operation not in ("making", "breaking"):
        raise ParameterError(f"operation = {operation!r}: use 'making' or 'breaking'")
    if getattr(trajectory, "operation", None) != operation:
        raise ParameterError(
            f"the trajectory is a {getattr(trajectory, 'operation', '?')} solution but operation = {operation!r}; "
            "solve the trajectory for the same operation"
        )
    if not getattr(trajectory, "converged", False):
        raise ParameterError("the trajectory did not converge; a full-cycle signal needs a converged optimal solution")
    if not (sample_period > 0 and math.isfinite(sample_period)):
        raise ParameterError(f"sample_period = {sample_period!r} s must be a positive number")
    a = actuator
    u_lb, u_ub = trajectory.settings["voltage_bounds"]
    T = trajectory.t_final - trajectory.t0
    hold = 2.0 * T if hold_time is None else float(hold_time)
    if not (hold > 0 and math.isfinite(hold)):
        raise ParameterError(f"hold_time = {hold_time!r} s must be a positive number")
    phi_takeoff = float(trajectory.phi[0])
    if operation == "making":
        z_rest, pre_v, post_v = a.z_max, u_ub, u_ub
        phi_rest = 0.0
        y0 = np.array([a.z_max, 0.0, 0.0, 0.0])
    else:
        z_rest, pre_v, post_v = a.z_min, u_lb, 0.0
        phi_rest = flux_from_current_fk(u_ub / a.R, a.N, _gap(a, a.z_min), a.R_c0, a.phi_sat)
        y0 = np.array([a.z_min, 0.0, phi_rest, core_mmf_fk(phi_rest, a.R_c0, a.phi_sat)])
    t_pre = pre_takeoff_time(a, z_rest, phi_rest, phi_takeoff, pre_v)
    t_opt_end = t_pre + T
    t_end = t_opt_end + hold

    # voltage knots: constant, optimal samples, constant (1 ns ramps at the joins)
    tt = trajectory.time - trajectory.t0 + t_pre
    uu = trajectory.u
    kt = [0.0]
    kv = [pre_v]
    if t_pre > _STEP:
        kt.append(t_pre)
        kv.append(pre_v)
        tt = tt.copy()
        tt[0] = t_pre + _STEP
    kt.extend(tt.tolist())
    kv.extend(uu.tolist())
    kt.extend([t_opt_end + _STEP, t_end])
    kv.extend([post_v, post_v])
    kt = np.asarray(kt)
    kv = np.asarray(kv)
    keep = np.concatenate([[True], np.diff(kt) > 0])
    kt, kv = kt[keep], kv[keep]
    vsig = Signal(kt, kv, LINEAR, "voltage")
    # steps no longer than the output spacing: linear interpolation of longer (smooth-stretch) steps
    # would miss the curvature of the current by milliamperes
    sim = simulate(
        a,
        vsig,
        input="voltage",
        operation=operation,
        hold_voltage=u_ub,
        diode=True,
        t_end=t_end,
        rtol=rtol,
        max_step=sample_period,
    )
    n = int(math.floor(t_end / sample_period + 1e-9)) + 1
    t_grid = np.arange(n) * sample_period
    if t_end - t_grid[-1] > 1e-12:
        t_grid = np.append(t_grid, t_end)
    volt = vsig(t_grid)
    # current: the simulation's output (3.44) on the grid; duplicate event times are averaged away
    ts, idx = np.unique(sim.time, return_index=True)
    cur = np.interp(t_grid, ts, sim.current[idx])
    cur = np.maximum(cur, 0.0)  # the diode: exact zeros instead of round-off negatives
    return FullCycleSignal(
        operation=operation,
        method=trajectory.method,
        time=t_grid,
        voltage=volt,
        current=cur,
        t_takeoff=t_pre,
        t_optimized_end=t_opt_end,
        t_end=t_end,
        pre_voltage=pre_v,
        post_voltage=post_v,
        hold_voltage=u_ub,
        initial_state=y0,
        simulation=sim,
        trajectory=trajectory,
        actuator=a,
        _voltage_knots=(kt, kv),
    )
