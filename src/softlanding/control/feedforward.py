"""Flatness-based voltage feedforward of a RAM-JA actuator (hysteretic Jiles-Atherton core).

The motion of RAM-JA is flat with the position as flat output, as that of RAM-FK (Section 4.4.1),
but its core magnetomotive force has memory, so the feedforward is built in two steps:

1. the motion fixes the flux: the magnetic force must be F_mag = m_mov a − F_pas (2.24), and (2.19)
   gives φ = √(2 (F_pas − m_mov a) / R_g'(z)) with its time derivative
   φ̇ = (Ġ R_g' − G R_g'' v) / (R_g'² φ), G = F_pas − m_mov a, F_pas = k_sp (z_sp − z) − c_f v
   (:meth:`RamJaFeedforward.motion_flux`); at rest the flux is free (any path, e.g. a ramp);
2. the Jiles-Atherton core MMF F_c follows by integrating dF_c/dφ (2.52)-(2.54) along φ(t)
   (:meth:`RamJaFeedforward.core_along_flux`); then the coil current is
   ι = (R_g φ + F_c + k_eddy φ̇)/N ((2.12), with the factor 1/N of (3.42), docs/thesis-corrections.md#c-3-42-current) and the voltage
   v = R ι + N φ̇ (2.1) (:meth:`RamJaFeedforward.flux_driven`).

Under a constant voltage at a fixed position (holding on a stop, or a de-energized coil) the flux
and the core MMF follow the circuit (2.13) instead (:meth:`RamJaFeedforward.constant_voltage`), and
the current is (2.15). A feedforward is a sequence of such segments; the Chapter 6 reference cycle
(:func:`softlanding.thesis.chapter6.reference_cycle`) is one, with the thesis' motions and rests.

Every segment evaluator maps a time t [s] to ``(z, v, φ, F_c, ι, u)`` in SI units.
"""

from __future__ import annotations

from ..design.optimal import takeoff_flux
from ..errors import SimulationError
from ..model import symbolic
from ..model.forces import flux_for_force
from ..model.jiles_atherton import ja_core_mmf_rate
from ..model.reluctance import gap_reluctance_all

__all__ = ["RamJaFeedforward"]


class RamJaFeedforward:
    """Flatness-based feedforward pieces of a RAM-JA actuator (module docstring).

    Parameters
    ----------
    actuator : ActuatorParameters
        A parameter set with a RAM-JA core (M_sat, b, c, kappa, alpha, l_c, A_c) and the gap,
        mechanics and coil parameters.
    rtol : float
        Relative tolerance of the ODE integrations of the core MMF (DOP853).
    """

    def __init__(self, actuator, rtol: float = 1e-10):
        actuator.require("ja")
        a = actuator
        self.actuator = a
        self.rtol = rtol
        self._ja = (a.M_sat, a.b, a.c, a.kappa, a.alpha, a.l_c, a.A_c)

    # ---------------------------------------------------------------------------- model pieces
    def gap(self, z):
        """(R_g, R_g', R_g'') at position ``z`` [m], (2.30), (2.32)."""
        a = self.actuator
        return gap_reluctance_all(float(z), a.R_g0, a.dR_g0, a.k1, a.k2)

    def rest_flux(self, z) -> float:
        """Flux [Wb] whose magnetic force balances the spring at rest on ``z`` (take-off flux, (3.8))."""
        return takeoff_flux(self.actuator, z)

    def motion_flux(self, z, v, acc, jerk, t=None):
        """Flux φ [Wb] and its rate φ̇ [Wb/s] that make the armature follow (z, v, a, jerk), (2.19), (2.24).

        Raises
        ------
        SimulationError
            If the motion needs a repelling magnetic force (F_pas − m a ≤ 0), which a reluctance
            actuator cannot produce; ``t`` [s], if given, is named in the message.
        """
        a = self.actuator
        G = a.k_sp * (a.z_sp - z) - a.c_f * v - a.m_mov * acc  # F_pas − m a = −F_mag, (2.24)
        dG = -a.k_sp * v - a.c_f * acc - a.m_mov * jerk
        _, d1, d2 = self.gap(z)
        if G <= 0.0:
            at = "" if t is None else f"at t = {t:.6g} s "
            raise SimulationError(
                f"the motion {at}needs a repelling magnetic force (m a - F_pas = {-G:.3g} N > 0 at z = {z:.6g} m); "
                "a reluctance actuator cannot follow it: slow the motion down"
            )
        phi = float(flux_for_force(d1, -G))  # (2.19)
        dphi = (dG * d1 - G * d2 * v) / (d1 * d1 * phi)  # time derivative of (2.19)
        return phi, dphi

    def core_rate(self, phi, core_mmf, dphi):
        """Ḟ_c = (dF_c/dφ) φ̇ [A/s] of the Jiles-Atherton core, (2.52)-(2.54); δ = sgn(φ̇) (2.41)."""
        direction = 1.0 if dphi >= 0.0 else -1.0
        return ja_core_mmf_rate(phi, core_mmf, direction, *self._ja) * dphi

    def current(self, z, phi, core_mmf, dphi):
        """Coil current ι = (R_g(z) φ + F_c + k_eddy φ̇) / N [A], (2.12) with the 1/N of (3.42) (docs/thesis-corrections.md#c-3-42-current)."""
        a = self.actuator
        return (self.gap(z)[0] * phi + core_mmf + a.k_eddy * dphi) / a.N

    # -------------------------------------------------------------------------------- segments
    def core_along_flux(self, flux_path, t0: float, t1: float, core_mmf0: float):
        """F_c along a prescribed flux on [t0, t1] [s]: the dense solution of Ḟ_c = (dF_c/dφ) φ̇.

        ``flux_path(t)`` returns ``(φ, φ̇, z, v)`` (a motion from :meth:`motion_flux`, or a flux
        path at rest). Returns the :func:`scipy.integrate.solve_ivp` solution (``sol.sol(t)[0]`` is
        F_c [A]).
        """
        from scipy.integrate import solve_ivp

        def rhs(t, y):
            phi, dphi = flux_path(t)[:2]
            return [self.core_rate(phi, y[0], dphi)]

        sol = solve_ivp(
            rhs,
            (t0, t1),
            [core_mmf0],
            method="DOP853",
            rtol=self.rtol,
            atol=1e-9 * 100,
            dense_output=True,
            max_step=(t1 - t0) / 200,
        )
        if not sol.success:
            raise SimulationError(f"feedforward: integration of the core MMF failed on [{t0}, {t1}] s: {sol.message}")
        return sol

    def constant_voltage(self, u: float, z: float, t0: float, t1: float, state0):
        """(φ, F_c) under the constant voltage ``u`` [V] at the fixed position ``z`` [m] on [t0, t1] [s].

        The circuit (2.12)-(2.13) with the Jiles-Atherton core, from ``state0 = (φ, F_c)``. Returns
        the dense :func:`scipy.integrate.solve_ivp` solution of (φ, F_c).
        """
        from scipy.integrate import solve_ivp

        a = self.actuator
        Rg = self.gap(z)[0]

        def rhs(t, y):
            dphi = symbolic.flux_rate(u, Rg * y[0] + y[1], a.R, a.N, a.k_eddy)  # (2.13)
            return [dphi, self.core_rate(y[0], y[1], dphi)]

        sol = solve_ivp(
            rhs,
            (t0, t1),
            list(state0),
            method="DOP853",
            rtol=self.rtol,
            atol=[1e-15, 1e-7],
            dense_output=True,
            max_step=(t1 - t0) / 200,
        )
        if not sol.success:
            raise SimulationError(
                f"feedforward: integration at constant voltage failed on [{t0}, {t1}] s: {sol.message}"
            )
        return sol

    def flux_driven(self, flux_path, core_solution):
        """Evaluator t -> (z, v, φ, F_c, ι, u) of a prescribed-flux segment: ι by (2.12), u = R ι + N φ̇ (2.1)."""
        a = self.actuator

        def evaluate(t):
            phi, dphi, z, v = flux_path(t)
            core_mmf = float(core_solution.sol(t)[0])
            i = self.current(z, phi, core_mmf, dphi)
            return z, v, phi, core_mmf, i, a.R * i + a.N * dphi

        return evaluate

    def voltage_driven(self, solution, u: float, z: float):
        """Evaluator t -> (z, 0, φ, F_c, ι, u) of a constant-voltage segment at rest, ι by (2.15)."""
        a = self.actuator
        Rg = self.gap(z)[0]

        def evaluate(t):
            phi, core_mmf = (float(x) for x in solution.sol(t))
            return z, 0.0, phi, core_mmf, symbolic.coil_current(u, Rg * phi + core_mmf, a.R, a.N, a.k_eddy), u

        return evaluate

    def motion_path(self, motion, t_offset: float = 0.0):
        """Flux path t -> (φ, φ̇, z, v) of a motion ``motion(t) -> (z, v, a, jerk)`` (floats, SI)."""

        def path(t):
            z, v, acc, jerk = (float(x) for x in motion(t))
            phi, dphi = self.motion_flux(z, v, acc, jerk, t=t + t_offset)
            return phi, dphi, z, v

        return path
