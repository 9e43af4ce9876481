"""Model-free sliding-mode position control of single-coil reluctance actuators (Chapter 5).

Controller (Section 5.2)
    Sliding surface (5.4)-(5.5) ``s = ã + (ρ₁+ρ₂) ṽ + ρ₁ρ₂ z̃``, switching law (5.6)
    ``u = u_max sgn(s) sgn(φ)``, its hybrid generalization (5.19)-(5.20) with ``sgn_q`` and the
    expert rules (5.31) that keep the armature on the final stop once it has landed. The law
    uses only z, v, a (measured or estimated), the mechanical mode (which stop, if any, the
    armature rests on: a function of z) and the sign of φ; with ``nonnegative_current=True``
    (a free-wheeling diode keeps ι ≥ 0, Section 5.4) the flux is non-negative and sgn(φ) = +1.
    :func:`simulate_closed_loop` runs it as a sampled-data controller: the decision is taken at
    the sampling instants t_k = k T_s from the state at t_k and held (zero-order hold) while the
    compiled hybrid simulator (:mod:`softlanding.sim.sampled_plant`, Fig. 5.1 / Fig. 2.3 automaton)
    advances the RAM-FK plant to t_k + T_s; the whole loop is compiled
    (:mod:`softlanding.control._sampled_loop`). :func:`simulate_closed_loop_reference` is the same
    loop in plain Python with scipy's solve_ivp per sample (cross-check and benchmark baseline).

Convergence analysis (Section 5.3.1)
    Reference magnetic force (5.34), reference flux (5.36), input gain |B_a(x_ref)| (5.8c),
    reference voltage (5.37), the sufficient bound (5.38)-(5.39) on u_max for given ρ₁, ρ₂, η
    and error bounds (by default (5.40)-(5.41)), detection of infeasible trajectories (the
    required magnetic force must stay strictly attractive, F_mag,ref < 0), and a Monte Carlo
    worst case over perturbed parameters (end of Section 5.3.1).

Corrections of the thesis text (docs/thesis-corrections.md#c-5-3a-force-sign and the two entries after it), all
checked by the tests:

* (5.3a) prints ``f_v = (F_pas + R_g'(z) φ²/2)/m``; the magnetic force (2.19) is −½ R_g' φ², so
  ``f_v = (F_pas − R_g' φ²/2)/m``. (5.8b) and (5.8c) are consistent with the corrected sign.
* (5.36) prints ``φ_ref = ±√(2 F_mag,ref / R_g'(z_ref))``; with the sign convention of (2.19)
  and (5.34) (F_mag,ref < 0 for an attracting force, "F_mag,ref positive ⇒ infeasible" in the
  text) it must read ``φ_ref = ±√(−2 F_mag,ref / R_g'(z_ref))``; the printed form takes the root
  of a negative number on every feasible trajectory.
* (5.39) prints ``(ρ₁+ρ₂) max|ṽ| + ρ₁ρ₂ max|ã|``; from (5.8a) ε = (ρ₁+ρ₂) ã + ρ₁ρ₂ ṽ, so the
  bound is ``(ρ₁+ρ₂) max|ã| + ρ₁ρ₂ max|ṽ|`` (the printed pairing is not even in m/s³).

All quantities in SI units: positions m, velocities m/s, accelerations m/s², jerks m/s³, flux
Wb, voltages V, forces N, times s, ρ 1/s, η m/s³.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import ParameterError, SimulationError
from ..model.forces import flux_for_force_array, magnetic_force_array
from ..model.reluctance import gap_reluctance, gap_reluctance_all_array
from ..model.saturation import core_mmf_fk, core_reluctance_fk_array, flux_from_current_fk
from ..sim.layout import MECH_LOWER, MECH_MOTION, MECH_UPPER, Status
from ..sim.reference import simulate_reference
from ..sim.result import Contact
from ..sim.sampled_plant import held_input_plant, plant_state
from ._sampled_loop import STOP_LOWER, STOP_NONE, STOP_UPPER, sampled_closed_loop, switching_law

__all__ = [
    "SlidingModeController",
    "ClosedLoopResult",
    "ConvergenceBound",
    "switching_law",
    "sliding_surface",
    "simulate_closed_loop",
    "simulate_closed_loop_reference",
    "passive_force_array",
    "motion_acceleration",
    "flux_drift",
    "acceleration_drift",
    "input_gain",
    "reference_magnetic_force",
    "reference_flux",
    "reference_voltage",
    "reference_signals",
    "convergence_bound",
    "monte_carlo_bound",
    "MONTE_CARLO_FIELDS",
]


def _positive(name: str, value, unit: str = "") -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r} is not a number") from None
    if not (math.isfinite(x) and x > 0.0):
        raise ParameterError(f"{name} = {value!r}{(' ' + unit) if unit else ''} must be a positive finite number")
    return x


def _nonnegative(name: str, value, unit: str = "") -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r} is not a number") from None
    if not (math.isfinite(x) and x >= 0.0):
        raise ParameterError(f"{name} = {value!r}{(' ' + unit) if unit else ''} must be a non-negative finite number")
    return x


def sliding_surface(rho1, rho2, z, v, a, z_ref, v_ref, a_ref):
    """Sliding variable s = ã + (ρ₁+ρ₂) ṽ + ρ₁ρ₂ z̃ [m/s³], (5.4)-(5.5) (arrays broadcast)."""
    return (np.asarray(a) - a_ref) + (rho1 + rho2) * (np.asarray(v) - v_ref) + rho1 * rho2 * (np.asarray(z) - z_ref)


@dataclass(frozen=True)
class SlidingModeController:
    """The model-free switching controller of Chapter 5.

    Parameters
    ----------
    u_max : float
        Switching amplitude [V] of (5.6)/(5.19), > 0.
    rho1, rho2 : float
        Poles of the sliding surface (5.4) [1/s], > 0; (5.40) uses 3000 s⁻¹.
    nonnegative_current : bool
        Simulate a diode that keeps ι ≥ 0 (Fig. 3.2 automaton); the law then uses sgn(φ) = +1
        instead of measuring the sign of the flux (Section 5.4).
    land_after_motion : bool
        Extension, not in the thesis (default False): once the motion time of an operation is
        over (t ≥ tf) and the armature has not yet reached z_f, apply the expert rule (5.31) of
        z_f as if it had (u_max sgn(φ) towards z_min, 0 towards z_max).

    Notes
    -----
    Why the extension exists: with a zero-order hold, s_k+1 = s_k + T_s (f_a − B_a u_k) and
    u_k = u_max sgn(s_k) (φ > 0) make s_k a rotation on the interval (−T_s (B_a u_max − f_a),
    T_s (B_a u_max + f_a)], whose uniform invariant measure has the mean T_s f_a (the held
    flux needs f_a = B_a u_eq > 0, u_eq the holding voltage). With ã = ṽ = 0 on average this
    leaves z̃ = T_s f_a / (ρ₁ρ₂) > 0 once z_ref rests on a stop: after a making operation the
    armature hovers that far above z_min (0.15 µm at 1 MHz for thesis-table-3.1) and never
    touches it, while a breaking operation is pushed onto z_max and lands. The tests check the
    gap against this formula.
    """

    u_max: float
    rho1: float = 3000.0
    rho2: float = 3000.0
    nonnegative_current: bool = False
    land_after_motion: bool = False

    def __post_init__(self):
        object.__setattr__(self, "u_max", _positive("u_max", self.u_max, "V"))
        object.__setattr__(self, "rho1", _positive("rho1", self.rho1, "1/s"))
        object.__setattr__(self, "rho2", _positive("rho2", self.rho2, "1/s"))
        object.__setattr__(self, "nonnegative_current", bool(self.nonnegative_current))
        object.__setattr__(self, "land_after_motion", bool(self.land_after_motion))

    def surface(self, z, v, a, z_ref, v_ref, a_ref):
        """Sliding variable (5.4) [m/s³]."""
        return sliding_surface(self.rho1, self.rho2, z, v, a, z_ref, v_ref, a_ref)

    def action(self, s: float, phi: float, q_mech: int, final_stop: int = STOP_NONE) -> float:
        """Voltage [V] of (5.19)-(5.20), (5.31); see :func:`switching_law`."""
        return float(
            switching_law(float(s), float(phi), int(q_mech), int(final_stop), self.u_max, not self.nonnegative_current)
        )

    def as_dict(self) -> dict:
        return {
            "u_max": self.u_max,
            "rho1": self.rho1,
            "rho2": self.rho2,
            "nonnegative_current": self.nonnegative_current,
            "land_after_motion": self.land_after_motion,
        }


@dataclass
class ClosedLoopResult:
    """Sampled-data closed-loop simulation of a reference trajectory.

    Records are taken at the sampling instants (and ``substeps`` − 1 equally spaced instants in
    between), plus the final time; ``voltage`` is the held controller output from each record on.

    Attributes
    ----------
    time, position, velocity, flux, current, voltage, mode : ndarray
        t [s], z [m], v [m/s], φ [Wb], ι [A], u [V], discrete mode q (1..6).
    z_ref, v_ref : ndarray
        Reference position [m] and velocity [m/s] at ``time``.
    sample_time, acceleration, surface : ndarray
        Sampling instants t_k [s], measured acceleration a(t_k) [m/s²] and sliding variable
        s(t_k) [m/s³] the decision was based on.
    contacts : list of Contact
        Every impact (exact event times from the hybrid simulator).
    contact_operation : list of str
        The operation ("making"/"breaking") in whose window each contact happened.
    """

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    flux: np.ndarray
    current: np.ndarray
    voltage: np.ndarray
    mode: np.ndarray
    z_ref: np.ndarray
    v_ref: np.ndarray
    sample_time: np.ndarray
    acceleration: np.ndarray
    surface: np.ndarray
    contacts: list
    contact_operation: list
    sample_period: float
    controller: SlidingModeController
    trajectory: Any
    z_min: float
    z_max: float
    actuator_name: str = ""
    wall_time: float = 0.0
    settings: dict = field(default_factory=dict)

    # ---------------------------------------------------------------- tracking
    @property
    def stroke(self) -> float:
        """z_max − z_min [m]."""
        return self.z_max - self.z_min

    def tracking_error(self) -> np.ndarray:
        """z − z_ref at the records [m]."""
        return self.position - self.z_ref

    @property
    def max_tracking_error(self) -> float:
        """max |z − z_ref| over the records [m]."""
        return float(np.max(np.abs(self.tracking_error())))

    @property
    def max_velocity_error(self) -> float:
        """max |v − v_ref| over the records [m/s]."""
        return float(np.max(np.abs(self.velocity - self.v_ref)))

    # ---------------------------------------------------------------- contacts
    def operation_contacts(self, kind: str) -> list:
        """Contacts that happened in the window of the operation ``kind``."""
        return [c for c, op in zip(self.contacts, self.contact_operation) if op == kind]

    def landing(self, kind: str):
        """First contact on the final stop z_f of operation ``kind`` after its motion started."""
        ops = [op for op in self.trajectory.operations if op.kind == kind]
        if not ops:
            raise ParameterError(f"operation {kind!r}: the trajectory has no such operation")
        op = ops[0]
        for c in self.operation_contacts(kind):
            if c.position == op.zf and c.time >= op.t0:
                return c
        return None

    def contact_velocity(self, kind: str) -> float:
        """Landing velocity of operation ``kind`` [m/s] (NaN if it never landed)."""
        c = self.landing(kind)
        return float("nan") if c is None else float(c.velocity)

    def residual_gap(self, kind: str) -> float:
        """|z − z_f| at the end of the window of operation ``kind`` [m] (0 once landed and held)."""
        op = [o for o in self.trajectory.operations if o.kind == kind][0]
        i = max(int(np.searchsorted(self.time, op.t_end, side="left")) - 1, 0)
        return float(abs(self.position[i] - op.zf))

    def equivalent_contact_velocity(self, kind: str | None = None) -> float:
        """v_c,eq = √(Σ v_ci²) [m/s], (5.42), over the contacts of ``kind`` (all if None).

        An operation without any impact contributes 0 (the empty sum); see :meth:`landing`.
        """
        cs = self.contacts if kind is None else self.operation_contacts(kind)
        return float(math.sqrt(sum(c.velocity**2 for c in cs)))

    def summary(self) -> dict:
        """JSON-ready summary: contacts per operation, v_c, v_c,eq, tracking errors, timing.

        Per operation: ``landed`` (an impact on z_f after the motion started),
        ``contact_velocity`` (that impact's velocity [m/s], None if it did not land),
        ``equivalent_contact_velocity`` (5.42) over all impacts in the window (pre-magnetization
        lift-offs included), ``residual_gap`` [m] and the contact list.
        """
        ops = {}
        for op in self.trajectory.operations:
            cs = self.operation_contacts(op.kind)
            landing = self.landing(op.kind)
            ops[op.kind] = {
                "landed": landing is not None,
                "contact_velocity": None if landing is None else float(landing.velocity),
                "contact_time": None if landing is None else float(landing.time),
                "equivalent_contact_velocity": self.equivalent_contact_velocity(op.kind),
                "n_contacts": len(cs),
                "residual_gap": self.residual_gap(op.kind),
                "contacts": [c.as_dict() for c in cs],
            }
        return {
            "actuator": self.actuator_name,
            "sample_period": self.sample_period,
            "sample_rate": 1.0 / self.sample_period,
            "controller": self.controller.as_dict(),
            "operations": ops,
            "equivalent_contact_velocity": self.equivalent_contact_velocity(),
            "max_tracking_error": self.max_tracking_error,
            "max_tracking_error_relative": self.max_tracking_error / self.stroke,
            "max_velocity_error": self.max_velocity_error,
            "stroke": self.stroke,
            "samples": int(self.sample_time.size),
            "wall_time": self.wall_time,
            "settings": self.settings,
        }


def _initial_state(actuator, z0: float, u_max: float):
    tol = 1e-12 * max(1.0, abs(actuator.z_max))
    if abs(z0 - actuator.z_max) <= tol:
        return np.array([actuator.z_max, 0.0, 0.0]), MECH_UPPER
    if abs(z0 - actuator.z_min) <= tol:
        # held closed before the trajectory starts: steady state of the full supply voltage
        Rg = gap_reluctance(actuator.z_min, actuator.R_g0, actuator.dR_g0, actuator.k1, actuator.k2)
        phi = flux_from_current_fk(u_max / actuator.R, actuator.N, Rg, actuator.R_c0, actuator.phi_sat)
        return np.array([actuator.z_min, 0.0, phi]), MECH_LOWER
    raise ParameterError(
        f"initial_state: the trajectory starts at z = {z0:g} m, not on a stop; give initial_state=(z, v, phi)"
    )


def simulate_closed_loop(
    actuator,
    trajectory,
    controller: SlidingModeController,
    sample_period: float,
    *,
    t_end: float | None = None,
    initial_state: Sequence[float] | None = None,
    rtol: float = 1e-8,
    substeps: int = 1,
    max_steps: int = 1_000_000,
) -> ClosedLoopResult:
    """Sampled-data sliding-mode control of the RAM-FK hybrid automaton (Fig. 5.1).

    At every sampling instant t_k = k T_s the controller reads z, v, a (the true state of the
    simulator; a = f_v(x) in motion and 0 at rest), the rest mode and sgn(φ), evaluates (5.4) and
    (5.19)-(5.20), (5.31) and holds the voltage until t_{k+1}; the compiled event-driven
    integrator (:func:`softlanding.sim.sampled_plant.advance`) advances the plant, impacts included.

    Parameters
    ----------
    actuator : ActuatorParameters
        Needs the RAM-FK fields. Impacts follow its γ.
    trajectory : ReferenceTrajectory
        Reference (for example :func:`softlanding.design.quintic_cycle`); must stay inside
        [z_min, z_max].
    controller : SlidingModeController
    sample_period : float
        T_s [s], > 0 and not longer than any motion of the trajectory.
    t_end : float, optional
        Simulated time [s]; default ``trajectory.t_end``.
    initial_state : (z, v, φ), optional
        Default: at rest on the starting stop, de-energized on z_max or in the steady state of
        u_max on z_min.
    rtol : float
        Relative tolerance of the integrator (absolute tolerances as in
        :func:`softlanding.sim.simulate.default_atol`).
    substeps : int
        Records per sampling period (the held voltage is the same; only the output is denser).
    max_steps : int
        Integrator step budget per sub-interval.

    Returns
    -------
    ClosedLoopResult
    """
    if not (isinstance(substeps, (int, np.integer)) and substeps >= 1):
        raise ParameterError(f"substeps = {substeps!r} must be a positive integer")
    L = _loop_setup(actuator, trajectory, controller, sample_period, t_end, initial_state, rtol)
    plant = held_input_plant(
        actuator,
        model="fk",
        input="voltage",
        diode=controller.nonnegative_current,
        rtol=float(rtol),
        max_steps=int(max_steps),
    )
    state = plant_state(L["y0"], int(L["mech0"]))
    t0 = _time.perf_counter()
    out = sampled_closed_loop(
        plant,
        state,
        L["t_samples"],
        L["z_ref"],
        L["v_ref"],
        L["a_ref"],
        L["final_stop"],
        L["land"],
        controller.u_max,
        controller.rho1,
        controller.rho2,
        not controller.nonnegative_current,
        int(substeps),
    )
    wall = _time.perf_counter() - t0
    status, failed, n_rec, traj, A, S, C = out
    if status != Status.OK:
        raise SimulationError(
            f"closed-loop simulation failed in sampling interval {failed} (t = {L['t_samples'][failed]:.6g} s): "
            f"{Status(status).message}; loosen rtol or check the parameters"
        )
    contacts = [Contact(float(c[0]), float(c[1]), float(c[2]), int(c[3])) for c in C]
    return _make_result(
        actuator,
        trajectory,
        controller,
        L,
        traj.time[:n_rec].copy(),
        traj.state[:n_rec, :3].copy(),
        traj.input[:n_rec].copy(),
        traj.current[:n_rec].copy(),
        traj.mode[:n_rec].copy(),
        A.copy(),
        S.copy(),
        contacts,
        wall,
        {"rtol": rtol, "substeps": int(substeps), "t_end": L["t_end"], "engine": "compiled"},
    )


def _loop_setup(actuator, trajectory, controller, sample_period, t_end, initial_state, rtol) -> dict:
    """Validate the closed-loop arguments and tabulate the reference at the sampling instants."""
    if not isinstance(controller, SlidingModeController):
        raise ParameterError("controller must be a SlidingModeController")
    T_s = _positive("sample_period", sample_period, "s")
    actuator.require("fk")
    trajectory.check_within(actuator.z_min, actuator.z_max)
    durations = trajectory.motion_durations
    if durations and T_s > min(durations):
        raise ParameterError(
            f"sample_period = {T_s:g} s is longer than the motion (tau_mov = {min(durations):g} s); "
            "sample at least once per motion"
        )
    t_end = float(trajectory.t_end) if t_end is None else _positive("t_end", t_end, "s")
    if T_s > t_end:
        raise ParameterError(f"sample_period = {T_s:g} s is longer than the simulated time t_end = {t_end:g} s")
    if not (isinstance(rtol, (int, float)) and 1e-14 <= rtol < 1):
        raise ParameterError(f"rtol = {rtol!r} must lie in [1e-14, 1)")
    if initial_state is None:
        y0, mech0 = _initial_state(actuator, float(trajectory.z_ref(0.0)), controller.u_max)
    else:
        y0 = np.asarray(initial_state, dtype=float)
        if y0.shape != (3,) or not np.all(np.isfinite(y0)):
            raise ParameterError("initial_state must be 3 finite numbers (z [m], v [m/s], phi [Wb])")
        if not (actuator.z_min <= y0[0] <= actuator.z_max):
            raise ParameterError(
                f"initial_state: z = {y0[0]:g} m is outside [z_min, z_max] = [{actuator.z_min:g}, {actuator.z_max:g}] m"
            )
        mech0 = MECH_LOWER if y0[0] <= actuator.z_min else MECH_UPPER if y0[0] >= actuator.z_max else MECH_MOTION
    y0 = np.concatenate([y0, [0.0]])

    n = int(math.ceil(t_end / T_s - 1e-9))
    t_samples = np.arange(n + 1) * T_s
    zr, vr, ar, _ = trajectory.evaluate(t_samples[:-1])
    zf = np.asarray(trajectory.final_position(t_samples[:-1]), dtype=float)
    tol = 1e-12 * max(1.0, abs(actuator.z_max))
    final_stop = np.where(
        np.abs(zf - actuator.z_min) <= tol,
        STOP_LOWER,
        np.where(np.abs(zf - actuator.z_max) <= tol, STOP_UPPER, STOP_NONE),
    ).astype(np.int64)
    land = np.zeros(n, dtype=np.bool_)
    if controller.land_after_motion:
        idx = np.asarray(trajectory.operation_index(t_samples[:-1]))
        tf = np.array([op.tf for op in trajectory.operations] + [np.inf])
        land = t_samples[:-1] >= tf[np.where(idx >= 0, idx, len(trajectory.operations))]
    return {
        "T_s": T_s,
        "t_end": t_end,
        "t_samples": t_samples,
        "z_ref": np.ascontiguousarray(zr, dtype=float),
        "v_ref": np.ascontiguousarray(vr, dtype=float),
        "a_ref": np.ascontiguousarray(ar, dtype=float),
        "final_stop": final_stop,
        "land": land,
        "y0": y0,
        "mech0": int(mech0),
    }


def _make_result(actuator, trajectory, controller, L, T, Y, U, I, Q, A, S, contacts, wall, settings):
    zref_rec, vref_rec, _, _ = trajectory.evaluate(T)
    op_idx = trajectory.operation_index(np.array([c.time for c in contacts])) if contacts else []
    kinds = [trajectory.operations[int(i)].kind if i >= 0 else "" for i in np.atleast_1d(op_idx)] if contacts else []
    return ClosedLoopResult(
        time=T,
        position=Y[:, 0].copy(),
        velocity=Y[:, 1].copy(),
        flux=Y[:, 2].copy(),
        current=I,
        voltage=U,
        mode=Q,
        z_ref=np.asarray(zref_rec),
        v_ref=np.asarray(vref_rec),
        sample_time=L["t_samples"][:-1].copy(),
        acceleration=A,
        surface=S,
        contacts=contacts,
        contact_operation=kinds,
        sample_period=L["T_s"],
        controller=controller,
        trajectory=trajectory,
        z_min=actuator.z_min,
        z_max=actuator.z_max,
        actuator_name=getattr(actuator, "name", ""),
        wall_time=wall,
        settings=settings,
    )


def _law_python(s, phi, q_mech, final_stop, u_max, use_flux_sign):
    """Plain-Python transcription of (5.19)-(5.20), (5.31) (the cross-check of :func:`switching_law`)."""
    sgn_phi = -1.0 if (use_flux_sign and phi < 0.0) else 1.0
    if q_mech == 1 and final_stop == 1:  # resting on z_f = z_min: hold (5.31)
        return u_max * sgn_phi
    if q_mech == 3 and final_stop == 3:  # resting on z_f = z_max: release (5.31)
        return 0.0
    sgn_q = -1.0 if (s < 0.0 or (s == 0.0 and q_mech == 1)) else 1.0  # (5.20)
    return u_max * sgn_q * sgn_phi


def simulate_closed_loop_reference(
    actuator,
    trajectory,
    controller: SlidingModeController,
    sample_period: float,
    *,
    t_end: float | None = None,
    initial_state: Sequence[float] | None = None,
    rtol: float = 1e-8,
) -> ClosedLoopResult:
    """The same sampled-data loop as :func:`simulate_closed_loop`, in plain Python with scipy.

    Slow (one :func:`softlanding.sim.reference.simulate_reference` / ``solve_ivp`` run per
    sampling interval, the controller evaluated in Python from the numpy model functions of this
    module): the independent cross-check of the compiled loop in the tests and the "obvious
    alternative" of ``benchmarks/bench_smc.py``. Records at the sampling instants only; the
    arguments are those of :func:`simulate_closed_loop`.
    """
    L = _loop_setup(actuator, trajectory, controller, sample_period, t_end, initial_state, rtol)
    ts = L["t_samples"]
    n = ts.size - 1
    y = L["y0"].copy()
    mech = L["mech0"]
    blocked = False
    use_sign = not controller.nonnegative_current
    den = actuator.N**2 + actuator.R * actuator.k_eddy
    T, Y, U, I, Q = [], [], [], [], []
    A = np.zeros(n)
    S = np.zeros(n)
    contacts = []
    u = 0.0
    t0 = _time.perf_counter()
    for k in range(n):
        a = float(motion_acceleration(actuator, y[0], y[1], y[2])) if mech == MECH_MOTION else 0.0
        s = float(
            sliding_surface(
                controller.rho1, controller.rho2, y[0], y[1], a, L["z_ref"][k], L["v_ref"][k], L["a_ref"][k]
            )
        )
        q_law = L["final_stop"][k] if (L["land"][k] and mech == MECH_MOTION) else mech
        u = _law_python(s, y[2], q_law, L["final_stop"][k], controller.u_max, use_sign)
        A[k], S[k] = a, s
        Rg, _, _ = _gap_all(actuator, y[0])
        theta = float(Rg) * y[2] + float(core_mmf_fk(y[2], actuator.R_c0, actuator.phi_sat))
        T.append(ts[k])
        Y.append(y[:3].copy())
        U.append(u)
        I.append(0.0 if blocked else (actuator.N * theta + actuator.k_eddy * u) / den)
        Q.append(mech + (3 if blocked else 0))
        r = simulate_reference(
            actuator,
            model="fk",
            input_kind="voltage",
            times=[0.0],
            values=[u],
            t_end=ts[k + 1] - ts[k],
            initial_state=y,
            diode=controller.nonnegative_current,
            rtol=rtol,
        )
        for c in r["contacts"]:
            contacts.append(Contact(ts[k] + c["time"], c["position"], c["velocity"], int(c["bounce_index"])))
        y = np.array([r["z"][-1], r["v"][-1], r["e1"][-1], 0.0])
        mode = int(r["mode"][-1])
        blocked = mode > 3
        mech = mode - 3 if blocked else mode
    wall = _time.perf_counter() - t0
    Rg, _, _ = _gap_all(actuator, y[0])
    theta = float(Rg) * y[2] + float(core_mmf_fk(y[2], actuator.R_c0, actuator.phi_sat))
    T.append(ts[n])
    Y.append(y[:3].copy())
    U.append(u)
    I.append(0.0 if blocked else (actuator.N * theta + actuator.k_eddy * u) / den)
    Q.append(mech + (3 if blocked else 0))
    return _make_result(
        actuator,
        trajectory,
        controller,
        L,
        np.array(T),
        np.array(Y),
        np.array(U),
        np.array(I),
        np.array(Q, dtype=np.int64),
        A,
        S,
        contacts,
        wall,
        {"rtol": rtol, "substeps": 1, "t_end": L["t_end"], "engine": "scipy"},
    )


# ============================================================================ model functions
def _gap_all(actuator, z):
    """(R_g, R_g', R_g'') of (2.30)-(2.33) on arrays z [1/H, 1/(H m), 1/(H m²)]."""
    return gap_reluctance_all_array(z, actuator.R_g0, actuator.dR_g0, actuator.k1, actuator.k2)


def _core_reluctance(actuator, phi):
    """R_c(φ) = R_c0 / (1 − |φ|/φ_sat) [1/H], (2.37)/(5.33); inf at or beyond saturation."""
    return core_reluctance_fk_array(phi, actuator.R_c0, actuator.phi_sat)


def passive_force_array(actuator, z, v):
    """F_pas(z, v) = k_sp (z_sp − z) − c_f v − f_coulomb sgn(v) [N], (5.33)/(3.40a)."""
    z = np.asarray(z, dtype=float)
    v = np.asarray(v, dtype=float)
    return actuator.k_sp * (actuator.z_sp - z) - actuator.c_f * v - actuator.f_coulomb * np.sign(v)


def motion_acceleration(actuator, z, v, phi):
    """f_v(x) = (F_pas(z, v) − R_g'(z) φ²/2) / m_mov [m/s²], (5.3a) with the sign of (2.19):
    docs/thesis-corrections.md#c-5-3a-force-sign."""
    _, d1, _ = _gap_all(actuator, z)
    return (passive_force_array(actuator, z, v) + magnetic_force_array(d1, phi)) / actuator.m_mov


def flux_drift(actuator, z, phi):
    """f_φ(x) = −R (R_g(z) + R_c(φ)) φ / (N² + R k_eddy) [Wb/s], (5.3b)."""
    Rg, _, _ = _gap_all(actuator, z)
    phi = np.asarray(phi, dtype=float)
    return -actuator.R * (Rg + _core_reluctance(actuator, phi)) * phi / (actuator.N**2 + actuator.R * actuator.k_eddy)


def acceleration_drift(actuator, z, v, phi):
    """f_a(x) = (∂f_v/∂x) f(x) [m/s³], (5.8b).

    (1/m) (∂F_pas/∂z v + ∂F_pas/∂v f_v − ½ R_g'' φ² v − R_g' φ f_φ), with ∂F_pas/∂z = −k_sp and
    ∂F_pas/∂v = −c_f (the Coulomb term has zero derivative away from v = 0).
    """
    z = np.asarray(z, dtype=float)
    v = np.asarray(v, dtype=float)
    phi = np.asarray(phi, dtype=float)
    _, d1, d2 = _gap_all(actuator, z)
    fv = motion_acceleration(actuator, z, v, phi)
    fphi = flux_drift(actuator, z, phi)
    return (-actuator.k_sp * v - actuator.c_f * fv - 0.5 * d2 * phi**2 * v - d1 * phi * fphi) / actuator.m_mov


def input_gain(actuator, z, phi):
    """B_a(x) = N R_g'(z) φ / (m_mov (N² + R k_eddy)) [m/(s³ V)], (5.8c): ȧ = f_a − B_a u (5.12)."""
    _, d1, _ = _gap_all(actuator, z)
    return (
        actuator.N
        * d1
        * np.asarray(phi, dtype=float)
        / (actuator.m_mov * (actuator.N**2 + actuator.R * actuator.k_eddy))
    )


def reference_magnetic_force(actuator, z_ref, v_ref, a_ref):
    """F_mag,ref = m_mov a_ref − F_pas(z_ref, v_ref) [N], (5.34); < 0 means attraction (feasible)."""
    return actuator.m_mov * np.asarray(a_ref, dtype=float) - passive_force_array(actuator, z_ref, v_ref)


def reference_flux(actuator, z_ref, F_mag_ref, sign: float = 1.0):
    """φ_ref = ±√(−2 F_mag,ref / R_g'(z_ref)) [Wb], (5.36) with the sign of (2.19).

    (The thesis prints +2 F_mag,ref under the root; with F_mag,ref < 0 for an attracting
    force that is the root of a negative number: docs/thesis-corrections.md#c-5-36-reference-flux.)
    NaN where F_mag,ref > 0, i.e. where no flux produces the required force.
    """
    _, d1, _ = _gap_all(actuator, z_ref)
    return np.sign(sign) * flux_for_force_array(d1, F_mag_ref)


def reference_voltage(actuator, z_ref, v_ref, phi_ref, jerk_ref):
    """u_ref = (f_a(x_ref) − ȧ_ref) / B_a(x_ref) [V], (5.37); ±inf where φ_ref = 0."""
    fa = acceleration_drift(actuator, z_ref, v_ref, phi_ref)
    Ba = input_gain(actuator, z_ref, phi_ref)
    with np.errstate(divide="ignore", invalid="ignore"):
        return (fa - np.asarray(jerk_ref, dtype=float)) / Ba


def reference_signals(actuator, trajectory, times=None, n_points: int = 20001) -> dict:
    """Reference signals of Fig. 5.2 on a time grid.

    Parameters
    ----------
    actuator : ActuatorParameters
    trajectory : ReferenceTrajectory
    times : array_like, optional
        Grid [s]; default ``trajectory.grid(n_points)``.

    Returns
    -------
    dict of ndarray
        ``time`` [s], ``z_ref`` [m], ``v_ref`` [m/s], ``a_ref`` [m/s²], ``jerk_ref`` [m/s³],
        ``F_mag_ref`` [N] (5.34), ``phi_ref`` [Wb] (5.36, positive root; NaN where infeasible),
        ``B_a`` [m/(s³ V)] (5.8c, |B_a(x_ref)|), ``f_a`` [m/s³] (5.8b), ``u_ref`` [V] (5.37, for the
        positive root; |u_ref| is the same for both roots).
    """
    t = trajectory.grid(n_points) if times is None else np.asarray(times, dtype=float)
    z, v, a, j = trajectory.evaluate(t)
    F = reference_magnetic_force(actuator, z, v, a)
    phi = reference_flux(actuator, z, F)
    with np.errstate(invalid="ignore"):
        Ba = input_gain(actuator, z, phi)
        fa = acceleration_drift(actuator, z, v, phi)
        u = reference_voltage(actuator, z, v, phi, j)
    return {
        "time": t,
        "z_ref": np.asarray(z),
        "v_ref": np.asarray(v),
        "a_ref": np.asarray(a),
        "jerk_ref": np.asarray(j),
        "F_mag_ref": F,
        "phi_ref": phi,
        "B_a": np.abs(Ba),
        "f_a": fa,
        "u_ref": u,
    }


# ============================================================================ convergence bound
@dataclass
class ConvergenceBound:
    """Result of :func:`convergence_bound` (Section 5.3.1).

    Attributes
    ----------
    u_max_required : float
        Sufficient amplitude (5.38) [V]; inf for an infeasible trajectory.
    feasible : bool
        F_mag,ref < 0 (attracting) and |φ_ref| < φ_sat everywhere.
    max_abs_u_ref : float
        max |u_ref| (5.37) [V] (necessary condition u_max > max |u_ref|).
    min_abs_Ba : float
        min |B_a(x_ref)| (5.8c) [m/(s³ V)].
    eps_max : float
        Bound (5.39) on |ε| [m/s³], pairing corrected (docs/thesis-corrections.md#c-5-39-error-bound).
    """

    u_max_required: float
    feasible: bool
    max_abs_u_ref: float
    min_abs_Ba: float
    eps_max: float
    rho1: float
    rho2: float
    eta: float
    v_err_max: float
    a_err_max: float
    max_abs_v_ref: float
    max_abs_a_ref: float
    t_max_abs_u_ref: float
    t_min_abs_Ba: float
    max_F_mag_ref: float
    operations: list
    infeasible_intervals: list
    infeasible_operations: list
    parameters: dict

    def as_dict(self) -> dict:
        return dict(self.__dict__)


#: Parameters perturbed by default in :func:`monte_carlo_bound` (the model, not the stops: the
#: trajectory is designed between the stops).
MONTE_CARLO_FIELDS = ("m_mov", "k_sp", "z_sp", "c_f", "R", "k_eddy", "R_g0", "dR_g0", "k1", "k2", "R_c0", "phi_sat")

_BOUND_PARAMETERS = (
    "m_mov",
    "k_sp",
    "z_sp",
    "c_f",
    "f_coulomb",
    "z_min",
    "z_max",
    "R",
    "N",
    "k_eddy",
    "R_g0",
    "dR_g0",
    "k1",
    "k2",
    "R_c0",
    "phi_sat",
)


def _intervals(t, mask):
    """Contiguous runs of ``mask`` as (t_start, t_end) pairs."""
    out = []
    if not np.any(mask):
        return out
    m = mask.astype(np.int8)
    d = np.diff(np.concatenate([[0], m, [0]]))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    for a, b in zip(starts, ends):
        out.append((float(t[a]), float(t[b])))
    return out


def _refine(fun, t, i, sense):
    """Refine an extremum of ``fun`` found at grid index ``i`` on [t[i-1], t[i+1]]."""
    from scipy.optimize import minimize_scalar

    lo = t[max(i - 1, 0)]
    hi = t[min(i + 1, t.size - 1)]
    best_t, best = float(t[i]), float(fun(t[i]))
    if hi <= lo:
        return best_t, best
    r = minimize_scalar(lambda x: -sense * float(fun(x)), bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
    val = -sense * r.fun
    if np.isfinite(val) and sense * val > sense * best:
        return float(r.x), float(val)
    return best_t, best


def convergence_bound(
    actuator,
    trajectory,
    *,
    rho1: float = 3000.0,
    rho2: float = 3000.0,
    eta: float = 1e5,
    v_err_max: float | None = None,
    a_err_max: float | None = None,
    v_err_rel: float = 0.1,
    a_err_rel: float = 0.1,
    n_points: int = 20001,
    refine: bool = True,
) -> ConvergenceBound:
    """Sufficient switching amplitude u_max for a trajectory, (5.38)-(5.39).

    u_max ≥ max|u_ref| + (max|ε| + η) / min|B_a(x_ref)| with
    max|ε| ≤ (ρ₁+ρ₂) max|ã| + ρ₁ρ₂ max|ṽ| ((5.39) with the pairing of
    docs/thesis-corrections.md#c-5-39-error-bound). The maxima and minima are
    taken over the whole trajectory (rests included) on ``trajectory.grid(n_points)``, refined by
    a bounded scalar search around the grid extrema when ``refine``.

    Parameters
    ----------
    actuator : ActuatorParameters
        RAM-FK parameter set; the bound depends on it (see ``parameters`` of the result).
    trajectory : ReferenceTrajectory
        Must stay inside [z_min, z_max].
    rho1, rho2 : float
        Sliding-surface poles [1/s], > 0 ((5.40): 3000).
    eta : float
        Convergence rate η [m/s³], > 0 ((5.40): 1e5).
    v_err_max, a_err_max : float, optional
        Error bounds max|ṽ| [m/s], max|ã| [m/s²]; default (5.41): ``v_err_rel`` max|v_ref| and
        ``a_err_rel`` max|a_ref|.
    n_points : int
        Grid size.

    Returns
    -------
    ConvergenceBound
        ``feasible`` is False (and ``u_max_required`` inf) when the required magnetic force
        (5.34) is not strictly attractive somewhere (F_mag,ref ≥ 0: no flux can produce it, |u_ref|
        → ∞ as F_mag,ref → 0⁻) or the required flux reaches φ_sat; ``infeasible_intervals`` and
        ``infeasible_operations`` say where.
    """
    actuator.require("fk")
    rho1 = _positive("rho1", rho1, "1/s")
    rho2 = _positive("rho2", rho2, "1/s")
    eta = _positive("eta", eta, "m/s^3")
    v_err_rel = _nonnegative("v_err_rel", v_err_rel)
    a_err_rel = _nonnegative("a_err_rel", a_err_rel)
    if not (isinstance(n_points, (int, np.integer)) and n_points >= 3):
        raise ParameterError(f"n_points = {n_points!r} must be an integer >= 3")
    trajectory.check_within(actuator.z_min, actuator.z_max)
    if actuator.z_min <= 0.0:
        raise ParameterError(f"z_min = {actuator.z_min:g} m: the bound needs z_min > 0 (R_g'' diverges at z = 0)")

    t = trajectory.grid(n_points)
    sig = reference_signals(actuator, trajectory, t)
    v, a = sig["v_ref"], sig["a_ref"]
    F, phi, Ba, u = sig["F_mag_ref"], sig["phi_ref"], sig["B_a"], sig["u_ref"]
    vmax = float(np.max(np.abs(v)))
    amax = float(np.max(np.abs(a)))
    v_err = vmax * v_err_rel if v_err_max is None else _nonnegative("v_err_max", v_err_max, "m/s")
    a_err = amax * a_err_rel if a_err_max is None else _nonnegative("a_err_max", a_err_max, "m/s^2")
    eps_max = (rho1 + rho2) * a_err + rho1 * rho2 * v_err  # (5.39), corrected pairing

    def F_of(x):
        zz, vv, aa, _ = trajectory.evaluate(x)
        return reference_magnetic_force(actuator, zz, vv, aa)

    def Ba_of(x):
        zz, vv, aa, _ = trajectory.evaluate(x)
        return np.abs(
            input_gain(actuator, zz, reference_flux(actuator, zz, reference_magnetic_force(actuator, zz, vv, aa)))
        )

    def u_of(x):
        zz, vv, aa, jj = trajectory.evaluate(x)
        ph = reference_flux(actuator, zz, reference_magnetic_force(actuator, zz, vv, aa))
        return np.abs(reference_voltage(actuator, zz, vv, ph, jj))

    op_idx = np.asarray(trajectory.operation_index(t))
    bad = (F >= 0.0) | (np.nan_to_num(np.abs(phi), nan=np.inf) >= actuator.phi_sat)
    per_op = []
    infeasible_ops = []
    intervals = []
    F_max_all = -np.inf
    for j, op in enumerate(trajectory.operations):
        sel = op_idx == j
        if not np.any(sel):
            continue
        tj = t[sel]
        Fj = F[sel]
        i = int(np.argmax(Fj))
        tF, Fmax = _refine(F_of, tj, i, +1) if refine else (float(tj[i]), float(Fj[i]))
        F_max_all = max(F_max_all, Fmax)
        bad_j = bad[sel].copy()
        if Fmax >= 0.0 and not np.any(bad_j):
            bad_j[i] = True  # a positive peak between grid points
        entry = {
            "kind": op.kind,
            "tau_mov": op.duration,
            "max_F_mag_ref": Fmax,
            "t_max_F_mag_ref": tF,
            "feasible": not np.any(bad_j),
        }
        if np.any(bad_j):
            infeasible_ops.append(op.kind)
            for a0, b0 in _intervals(tj, bad_j):
                intervals.append({"operation": op.kind, "t_start": a0, "t_end": b0})
            entry.update({"max_abs_u_ref": math.inf, "min_abs_Ba": 0.0})
        else:
            uj = np.abs(u[sel])
            Bj = Ba[sel]
            iu = int(np.argmax(uj))
            ib = int(np.argmin(Bj))
            entry["t_max_abs_u_ref"], entry["max_abs_u_ref"] = (
                _refine(u_of, tj, iu, +1) if refine else (float(tj[iu]), float(uj[iu]))
            )
            entry["t_min_abs_Ba"], entry["min_abs_Ba"] = (
                _refine(Ba_of, tj, ib, -1) if refine else (float(tj[ib]), float(Bj[ib]))
            )
        per_op.append(entry)
    feasible = not infeasible_ops
    if feasible:
        ju = max(range(len(per_op)), key=lambda q: per_op[q]["max_abs_u_ref"])
        jb = min(range(len(per_op)), key=lambda q: per_op[q]["min_abs_Ba"])
        max_u = per_op[ju]["max_abs_u_ref"]
        t_u = per_op[ju]["t_max_abs_u_ref"]
        min_B = per_op[jb]["min_abs_Ba"]
        t_B = per_op[jb]["t_min_abs_Ba"]
        u_req = max_u + (eps_max + eta) / min_B  # (5.38)
    else:
        max_u, t_u, min_B, t_B, u_req = math.inf, math.nan, 0.0, math.nan, math.inf
    return ConvergenceBound(
        u_max_required=float(u_req),
        feasible=feasible,
        max_abs_u_ref=float(max_u),
        min_abs_Ba=float(min_B),
        eps_max=float(eps_max),
        rho1=rho1,
        rho2=rho2,
        eta=eta,
        v_err_max=float(v_err),
        a_err_max=float(a_err),
        max_abs_v_ref=vmax,
        max_abs_a_ref=amax,
        t_max_abs_u_ref=float(t_u),
        t_min_abs_Ba=float(t_B),
        max_F_mag_ref=float(F_max_all),
        operations=per_op,
        infeasible_intervals=intervals,
        infeasible_operations=infeasible_ops,
        parameters={k: getattr(actuator, k) for k in _BOUND_PARAMETERS} | {"name": getattr(actuator, "name", "")},
    )


def monte_carlo_bound(
    actuator,
    trajectory,
    *,
    n_samples: int = 200,
    spread: float | Mapping[str, float] = 0.05,
    fields: Sequence[str] = MONTE_CARLO_FIELDS,
    seed: int | None = 0,
    n_points: int = 4001,
    **bound_kw,
) -> dict:
    """Worst case of (5.38) over randomly perturbed parameters (end of Section 5.3.1).

    Each sample sets p = p_nom (1 + ε) with ε ~ U(−Δ, +Δ) independently for every field in
    ``fields`` (Δ = ``spread``, or ``spread[field]``), evaluates :func:`convergence_bound` for the
    same trajectory and error bounds, and the required amplitude is the maximum over the samples
    (inf if any sample makes the trajectory infeasible).

    Parameters
    ----------
    actuator : ActuatorParameters
        Nominal parameters.
    trajectory : ReferenceTrajectory
    n_samples : int
        Number of perturbed parameter sets, ≥ 1.
    spread : float or mapping
        Relative half-width Δ of the uniform perturbation, in [0, 1).
    fields : sequence of str
        Parameters to perturb (default :data:`MONTE_CARLO_FIELDS`).
    seed : int, optional
        Seed of the random generator.
    n_points : int
        Grid size of each evaluation (no refinement; the nominal case is refined).
    **bound_kw
        ρ₁, ρ₂, η and error bounds for :func:`convergence_bound`. Error bounds given relative to
        the reference ((5.41)) depend only on the trajectory, so they are the same in every sample.

    Returns
    -------
    dict
        ``u_max_required`` (worst case) [V], ``nominal`` (the nominal :class:`ConvergenceBound` as
        a dict), ``feasible_fraction``, ``quantiles`` (50/90/99 %) of the finite bounds [V],
        ``worst_parameters`` (the perturbed values of the worst sample), ``n_samples``, ``spread``,
        ``fields``.
    """
    if not (isinstance(n_samples, (int, np.integer)) and n_samples >= 1):
        raise ParameterError(f"n_samples = {n_samples!r} must be a positive integer")
    fields = tuple(fields)
    for f in fields:
        if not hasattr(actuator, f):
            raise ParameterError(f"fields: {f!r} is not an actuator parameter")
    if isinstance(spread, Mapping):
        spreads = {f: float(spread.get(f, 0.0)) for f in fields}
    else:
        spreads = {f: float(spread) for f in fields}
    for f, d in spreads.items():
        if not (math.isfinite(d) and 0.0 <= d < 1.0):
            raise ParameterError(f"spread[{f}] = {d!r} must lie in [0, 1)")
    nominal = convergence_bound(actuator, trajectory, **bound_kw)
    # fix the error bounds to the nominal ones (they only depend on the trajectory)
    kw = dict(bound_kw)
    kw.setdefault("v_err_max", nominal.v_err_max)
    kw.setdefault("a_err_max", nominal.a_err_max)
    rng = np.random.default_rng(seed)
    values = np.empty(n_samples)
    worst = -math.inf
    worst_params = {}
    for k in range(n_samples):
        over = {f: getattr(actuator, f) * (1.0 + rng.uniform(-spreads[f], spreads[f])) for f in fields}
        try:
            pk = actuator.with_overrides(**over)
        except ParameterError as exc:
            raise ParameterError(
                f"Monte Carlo sample {k}: the perturbed parameters are invalid ({exc}); reduce spread"
            ) from None
        val = convergence_bound(pk, trajectory, n_points=n_points, refine=False, **kw).u_max_required
        values[k] = val
        if val > worst:
            worst = val
            worst_params = over
    finite = values[np.isfinite(values)]
    q = {f"{int(p * 100)}%": (float(np.quantile(finite, p)) if finite.size else math.inf) for p in (0.5, 0.9, 0.99)}
    return {
        "u_max_required": float(max(worst, nominal.u_max_required)),
        "nominal": nominal.as_dict(),
        "feasible_fraction": float(finite.size / n_samples),
        "quantiles": q,
        "worst_parameters": worst_params,
        "n_samples": int(n_samples),
        "spread": spreads,
        "fields": list(fields),
        "seed": seed,
    }
