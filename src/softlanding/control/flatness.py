"""Flatness-based current feedforward of the run-to-run control, Section 4.4.1 of the thesis.

The motion dynamics of RAM-FK (4.42) is flat with the position as flat output (4.43): the flux
and the coil current follow algebraically from a reference position y(t) and its derivatives up to
the jerk, (4.44)-(4.46). With the auxiliary variables of Section 4.5.1 (φ# = φ/√m_mov, (4.57)-(4.59))
the current depends on the nine parameters (4.60)

    θ = [y0, yf, k_sp#, z_sp, c_f#, N#, R_c0, φ_sat#, k_eddy],

with k_sp# = k_sp/m_mov, c_f# = c_f/m_mov, N# = N/√m_mov, φ_sat# = φ_sat/√m_mov, and the nominal
position trajectory z(t) is stretched onto [y0, yf] by the linear transformation (4.48)-(4.49).
The parameters are normalized to decision variables χ ∈ [−1, 1] by (4.51) with the bounds
(4.61)-(4.62).

Where the required magnetic force has the wrong sign (flatness condition (4.47) violated) the
flux and its derivative are set to zero (4.50); :func:`flatness_current` reports the failing
time intervals and warns (:class:`FlatnessWarning`).

* :class:`MotionReference` — a nominal motion z, v, a, jerk on a time grid (from an optimal POS
  trajectory, a polynomial reference, or any samples).
* :func:`flatness_current` — the feedforward (4.42)-(4.50) for a full actuator parameter set.
* :class:`CurrentParametrization` — the input function U(χ, t) of (4.4): θ from χ, the motion
  current (4.57)-(4.59) and the complete commutation signal with steady holding currents and
  feasible transitions (end of Section 4.4.1).

The numerics kernel :func:`_flat_kernel` is compiled with numba (array in, array out).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from numba import njit

from ..design.polynomial import quintic_motion
from ..errors import ParameterError, SignalError
from ..model.forces import flux_for_force
from ..model.reluctance import gap_reluctance_all
from ..model.saturation import core_reluctance_fk, saturation_margin
from ..sim.signals import LINEAR, Signal

__all__ = [
    "THETA_NAMES",
    "FlatnessWarning",
    "FlatnessReport",
    "MotionReference",
    "CurrentParametrization",
    "theta_nominal",
    "theta_of",
    "theta_bounds",
    "normalize",
    "denormalize",
    "flatness_current",
    "flatness_current_theta",
]

#: The parameters of the reduced input function, (4.60), in the thesis' order.
THETA_NAMES = ("y0", "yf", "k_sp_r", "z_sp", "c_f_r", "N_r", "R_c0", "phi_sat_r", "k_eddy")
#: Their thesis symbols (for tables and plots).
THETA_SYMBOLS = ("y_0", "y_f", "k_sp#", "z_sp", "c_f#", "N#", "R_c,0", "phi_sat#", "k_eddy")


class FlatnessWarning(UserWarning):
    """The flatness condition (4.47) fails somewhere; the zero-flux fallback (4.50) was used."""


# ----------------------------------------------------------------------------------- kernel
@njit(cache=True, error_model="numpy")
def _flat_kernel(theta, gap, z0, zf, z, v, a, jerk, cur, phi_r, dphi_r, ok):
    """Feedforward current of (4.57)-(4.59) with the transformation (4.48)-(4.49).

    Parameters
    ----------
    theta : float64[9]
        y0, yf [m], k_sp# [N/(m kg)], z_sp [m], c_f# [N s/(m kg)], N# [kg^-1/2], R_c0 [1/H],
        φ_sat# [Wb kg^-1/2], k_eddy [1/Ohm], (4.60).
    gap : float64[4]
        R_g0, dR_g0, k1, k2 of (2.30).
    z0, zf : float
        Start and end of the nominal motion [m].
    z, v, a, jerk : float64[n]
        Nominal position, velocity, acceleration and jerk.
    cur, phi_r, dphi_r : float64[n]
        Output: coil current ι [A], φ# and dφ#/dt.
    ok : bool[n]
        Output: flatness condition (4.47) holds (and the core is below saturation).
    """
    y0, yf, ksp, zsp, cf, Nr, Rc0, phis, keddy = (
        theta[0],
        theta[1],
        theta[2],
        theta[3],
        theta[4],
        theta[5],
        theta[6],
        theta[7],
        theta[8],
    )
    yp = (yf - y0) / (zf - z0)  # (4.48)
    for n in range(z.shape[0]):
        y = yp * (z[n] - z0) + y0
        yd = yp * v[n]  # (4.49)
        ydd = yp * a[n]
        yddd = yp * jerk[n]
        Rg, d1, d2 = gap_reluctance_all(y, gap[0], gap[1], gap[2], gap[3])
        g = ksp * (zsp - y) - cf * yd - ydd  # −F_mag# per unit mass, (4.58)
        if y > 0.0 and d1 > 0.0 and g > 0.0:
            p = flux_for_force(d1, -g)  # (4.58), (2.19)
            if saturation_margin(p, phis) > 0.0:
                dp = -(ksp * yd + cf * ydd + yddd + 0.5 * d2 * yd * p * p) / (d1 * p)  # (4.59)
                cur[n] = (core_reluctance_fk(p, Rc0, phis) + Rg) / Nr * p + keddy / Nr * dp  # (4.57), (2.37)
                phi_r[n] = p
                dphi_r[n] = dp
                ok[n] = True
                continue
        cur[n] = 0.0  # (4.50): zero flux where the flatness condition fails
        phi_r[n] = 0.0
        dphi_r[n] = 0.0
        ok[n] = False


# ------------------------------------------------------------------------------- reference
@dataclass(frozen=True)
class MotionReference:
    """Nominal position trajectory of one operation, motion only (t0 ≤ t ≤ t_f).

    Attributes
    ----------
    time : ndarray
        Strictly increasing times [s], starting at the motion start t0 = time[0].
    z, v, a, jerk : ndarray
        Position [m], velocity [m/s], acceleration [m/s²] and jerk [m/s³] (the derivatives up
        to the jerk that (4.46) needs).
    operation : {"making", "breaking"}
    source : str
        Where it came from (for reports).
    """

    time: np.ndarray = field(repr=False)
    z: np.ndarray = field(repr=False)
    v: np.ndarray = field(repr=False)
    a: np.ndarray = field(repr=False)
    jerk: np.ndarray = field(repr=False)
    operation: str
    source: str = ""

    def __post_init__(self):
        arrs = {}
        for nm in ("time", "z", "v", "a", "jerk"):
            x = np.ascontiguousarray(np.asarray(getattr(self, nm), dtype=float).ravel())
            if x.size < 6:
                raise ParameterError(f"MotionReference.{nm}: need at least 6 samples, got {x.size}")
            if not np.all(np.isfinite(x)):
                raise ParameterError(f"MotionReference.{nm} contains NaN or inf")
            arrs[nm] = x
        n = arrs["time"].size
        for nm, x in arrs.items():
            if x.size != n:
                raise ParameterError(f"MotionReference.{nm} has {x.size} samples, time has {n}")
            object.__setattr__(self, nm, x)
        if np.any(np.diff(arrs["time"]) <= 0):
            raise ParameterError("MotionReference.time must be strictly increasing")
        if self.operation not in ("making", "breaking"):
            raise ParameterError(f"MotionReference.operation = {self.operation!r}: use 'making' or 'breaking'")
        z0, zf = arrs["z"][0], arrs["z"][-1]
        if self.operation == "making" and not zf < z0:
            raise ParameterError(f"making reference must move down (z0 = {z0:g} m, zf = {zf:g} m)")
        if self.operation == "breaking" and not zf > z0:
            raise ParameterError(f"breaking reference must move up (z0 = {z0:g} m, zf = {zf:g} m)")
        if np.min(arrs["z"]) <= 0:
            raise ParameterError("MotionReference.z must stay positive (it is the gap length)")

    @property
    def z0(self) -> float:
        return float(self.z[0])

    @property
    def zf(self) -> float:
        return float(self.z[-1])

    @property
    def duration(self) -> float:
        return float(self.time[-1] - self.time[0])

    @classmethod
    def from_arrays(cls, time, z, v=None, a=None, jerk=None, *, operation: str, source: str = "samples"):
        """From position samples; missing derivatives come from an interpolating quintic spline."""
        from scipy.interpolate import make_interp_spline

        t = np.asarray(time, float)
        zz = np.asarray(z, float)
        if t.shape != zz.shape or t.ndim != 1 or t.size < 6:
            raise ParameterError("time and z must be 1-D arrays of equal length >= 6")
        spl = make_interp_spline(t, zz, k=5)
        v = spl.derivative(1)(t) if v is None else v
        a = spl.derivative(2)(t) if a is None else a
        if jerk is None:
            # jerk from the supplied (or spline) acceleration, second-order differences
            jerk = np.gradient(np.asarray(a, float), t)
        return cls(t - t[0], zz, v, a, jerk, operation, source)

    @classmethod
    def from_optimal(cls, trajectory, *, sample_period: float | None = None):
        """From an :class:`~softlanding.design.optimal.OptimalTrajectory` (POS or EOS).

        z, v and the acceleration are taken from the solution; the jerk, which (4.46) needs, is
        the time derivative of its acceleration by second-order differences on the solution grid.
        """
        t = np.asarray(trajectory.time, float)
        acc = np.asarray(trajectory.acceleration, float)
        ref = cls(
            t - t[0],
            trajectory.z,
            trajectory.v,
            acc,
            np.gradient(acc, t),
            trajectory.operation,
            f"{trajectory.method.upper()} optimal trajectory",
        )
        return ref if sample_period is None else ref.resampled(sample_period)

    @classmethod
    def from_polynomial(cls, reference, operation_index: int = 0, n: int = 2001):
        """Motion of one operation of a :class:`~softlanding.design.polynomial.ReferenceTrajectory`."""
        ops = reference.operations
        if not (0 <= operation_index < len(ops)):
            raise ParameterError(f"operation_index = {operation_index}: the reference has {len(ops)} operations")
        op = ops[operation_index]
        t = np.linspace(op.t0, op.tf, int(n))
        z, v, a, j = reference.evaluate(t)
        return cls(t - op.t0, z, v, a, j, op.kind, f"{type(reference).__name__} operation {operation_index}")

    @classmethod
    def quintic(cls, operation: str, z_min: float, z_max: float, duration: float, n: int = 2001):
        """Rest-to-rest fifth-degree polynomial motion (5.32) between z_min and z_max."""
        if not (duration > 0 and z_max > z_min > 0):
            raise ParameterError("quintic reference needs duration > 0 and z_max > z_min > 0")
        z0, zf = (z_max, z_min) if operation == "making" else (z_min, z_max)
        t = np.linspace(0.0, duration, int(n))
        z, v, a, j = quintic_motion(t / duration, zf - z0, duration)
        return cls(t, z0 + np.asarray(z), v, a, j, operation, f"quintic {duration:g} s")

    def resampled(self, sample_period: float) -> "MotionReference":
        """Linear resampling onto a uniform grid (endpoints kept)."""
        if not (sample_period > 0):
            raise ParameterError(f"sample_period = {sample_period!r} s must be positive")
        n = max(int(round(self.duration / sample_period)) + 1, 6)
        t = np.linspace(self.time[0], self.time[-1], n)
        return MotionReference(
            t,
            *(np.interp(t, self.time, getattr(self, k)) for k in ("z", "v", "a", "jerk")),
            operation=self.operation,
            source=self.source,
        )


# ---------------------------------------------------------------------------------- theta
def theta_nominal(actuator, reference: MotionReference) -> np.ndarray:
    """Nominal θ of (4.60) from an actuator (RAM-FK parameters) and the reference's z0, zf."""
    return theta_of(actuator, reference.z0, reference.zf)


def theta_of(actuator, start: float, end: float) -> np.ndarray:
    """θ of (4.60) of an actuator (RAM-FK parameters) between the positions ``start`` (y0) and
    ``end`` (yf) [m]: (y0, yf, k_sp/m, z_sp, c_f/m, N/√m, R_c0, φ_sat/√m, k_eddy) with its own mass m."""
    actuator.require("fk")
    m = actuator.m_mov
    sm = math.sqrt(m)
    return np.array(
        [
            float(start),
            float(end),
            actuator.k_sp / m,
            actuator.z_sp,
            actuator.c_f / m,
            actuator.N / sm,
            actuator.R_c0,
            actuator.phi_sat / sm,
            actuator.k_eddy,
        ]
    )


def theta_bounds(theta_nom, travel: float, rel: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (4.61)-(4.62): y0, yf ± rel·l_z; the others ± rel·|θ_nom|."""
    th = np.asarray(theta_nom, float)
    if th.shape != (9,):
        raise ParameterError("theta_nom must have the 9 entries of (4.60)")
    if not (travel > 0):
        raise ParameterError(f"travel = {travel!r} m must be positive")
    half = rel * np.abs(th)
    half[0] = half[1] = rel * travel
    # a parameter that is nominally 0 (e.g. c_f = 0) gets no room: it stays 0
    return th - half, th + half


def normalize(theta, lb, ub) -> np.ndarray:
    """χ = (2θ − θ_ub − θ_lb)/(θ_ub − θ_lb), (4.51)."""
    theta, lb, ub = (np.asarray(x, float) for x in (theta, lb, ub))
    return (2.0 * theta - ub - lb) / (ub - lb)


def denormalize(chi, lb, ub) -> np.ndarray:
    """Inverse of (4.51): θ = (θ_lb + θ_ub)/2 + χ (θ_ub − θ_lb)/2."""
    chi, lb, ub = (np.asarray(x, float) for x in (chi, lb, ub))
    return 0.5 * (lb + ub) + 0.5 * chi * (ub - lb)


# ------------------------------------------------------------------------------- feedforward
@dataclass(frozen=True)
class FlatnessReport:
    """Outcome of the flatness condition (4.47) check over the motion.

    Attributes
    ----------
    feasible : bool
        (4.47) holds at every sample.
    intervals : list of (t_start, t_end)
        Time intervals [s] (reference time, motion start = 0) where it fails; the current is the
        zero-flux fallback (4.50) there.
    fraction : float
        Fraction of the samples that fail.
    """

    feasible: bool
    intervals: list
    fraction: float

    def describe(self) -> str:
        if self.feasible:
            return "flatness condition (4.47) holds on the whole motion"
        iv = ", ".join(f"[{a * 1e3:.4g}, {b * 1e3:.4g}] ms" for a, b in self.intervals[:5])
        more = "" if len(self.intervals) <= 5 else f" and {len(self.intervals) - 5} more"
        return (
            f"flatness condition (4.47) fails on {iv}{more} ({100 * self.fraction:.3g} % of the motion): "
            "the required magnetic force has the wrong sign there (or the core would saturate); "
            "zero flux is used there, (4.50)"
        )


def _intervals(t, ok) -> list:
    bad = ~ok
    if not bad.any():
        return []
    idx = np.flatnonzero(np.diff(np.concatenate([[0], bad.astype(np.int8), [0]])))
    return [(float(t[s]), float(t[e - 1])) for s, e in zip(idx[::2], idx[1::2])]


def flatness_current_theta(theta, gap, reference: MotionReference, *, warn: bool = True):
    """Feedforward current (4.57)-(4.59) on the reference grid for a reduced parameter vector θ.

    Returns
    -------
    current : ndarray [A]
    phi_r, dphi_r : ndarray
        φ# [Wb kg^-1/2] and its time derivative.
    report : FlatnessReport
    """
    th = np.ascontiguousarray(np.asarray(theta, float))
    if th.shape != (9,) or not np.all(np.isfinite(th)):
        raise ParameterError("theta must be 9 finite numbers, (4.60): " + ", ".join(THETA_NAMES))
    if th[1] == th[0]:
        raise ParameterError("theta: y0 = yf would make the transformation (4.48) degenerate")
    if th[5] <= 0 or th[7] <= 0:
        raise ParameterError("theta: N# and phi_sat# must be positive")
    n = reference.time.size
    cur, pr, dpr = np.empty(n), np.empty(n), np.empty(n)
    ok = np.empty(n, dtype=np.bool_)
    _flat_kernel(
        th,
        np.ascontiguousarray(gap, dtype=float),
        reference.z0,
        reference.zf,
        reference.z,
        reference.v,
        reference.a,
        reference.jerk,
        cur,
        pr,
        dpr,
        ok,
    )
    iv = _intervals(reference.time, ok)
    rep = FlatnessReport(not iv, iv, float(np.mean(~ok)))
    if iv and warn:
        warnings.warn(rep.describe(), FlatnessWarning, stacklevel=2)
    return cur, pr, dpr, rep


def flatness_current(
    actuator, reference: MotionReference, *, y0: float | None = None, yf: float | None = None, warn: bool = True
):
    """Current feedforward (4.42)-(4.50) of an actuator along a reference motion.

    Parameters
    ----------
    actuator : ActuatorParameters
        RAM-FK parameters (m_mov, k_sp, z_sp, c_f, N, R_c0, φ_sat, k_eddy and the gap).
    reference : MotionReference
        Nominal motion z, v, a, jerk.
    y0, yf : float, optional
        Initial and final positions of the transformed output (4.48); default the reference's.

    Returns
    -------
    dict
        ``time`` [s], ``y``, ``y_dot``, ``y_ddot``, ``y_dddot`` (transformed output), ``phi`` [Wb],
        ``phi_dot`` [Wb/s], ``current`` [A] and ``report`` (:class:`FlatnessReport`).
    """
    th = theta_nominal(actuator, reference)
    if y0 is not None:
        th[0] = float(y0)
    if yf is not None:
        th[1] = float(yf)
    gap = np.array([actuator.R_g0, actuator.dR_g0, actuator.k1, actuator.k2])
    cur, pr, dpr, rep = flatness_current_theta(th, gap, reference, warn=warn)
    yp = (th[1] - th[0]) / (reference.zf - reference.z0)
    sm = math.sqrt(actuator.m_mov)
    return {
        "time": reference.time,
        "y": yp * (reference.z - reference.z0) + th[0],
        "y_dot": yp * reference.v,
        "y_ddot": yp * reference.a,
        "y_dddot": yp * reference.jerk,
        "phi": pr * sm,
        "phi_dot": dpr * sm,
        "current": cur,
        "report": rep,
    }


# ------------------------------------------------------------------------- parametrization
@dataclass
class CurrentParametrization:
    """Input function U(χ, t) of (4.4) for the current-input run-to-run control (Section 4.4).

    Parameters
    ----------
    reference : MotionReference
        Nominal motion of the operation.
    theta_nom : array (9,)
        Nominal θ (4.60), e.g. :func:`theta_nominal`.
    theta_lb, theta_ub : array (9,)
        Bounds (4.61)-(4.62), possibly augmented by the dimension reduction (Algorithm 4.4).
    gap : array (4,)
        Fixed gap parameters R_g0, dR_g0, k1, k2.
    active : sequence of int
        Indices into θ of the decision variables χ (the others are held at θ_nom). Default: all 9.
    hold_current : float
        Steady current that holds the armature on z_min [A] (after making, before breaking).
    transition_time : float
        Length of the linear current ramps between steady and operation currents [s].
    settle_time : float
        Time the take-off current is held before the motion, so that the flux settles [s].
    post_time : float
        Time simulated after the motion (the final ramp, landing and bounces) [s].
    sample_period : float
        Knot spacing of the motion part of the signal [s] (linear interpolation).
    """

    reference: MotionReference
    theta_nom: np.ndarray
    theta_lb: np.ndarray
    theta_ub: np.ndarray
    gap: np.ndarray
    active: Sequence[int] = tuple(range(9))
    hold_current: float = 0.9
    transition_time: float = 2e-4
    settle_time: float = 1e-3
    post_time: float = 4e-3
    sample_period: float = 1e-5
    _grid: MotionReference = field(init=False, repr=False)

    def __post_init__(self):
        self.theta_nom = np.asarray(self.theta_nom, float).copy()
        self.theta_lb = np.asarray(self.theta_lb, float).copy()
        self.theta_ub = np.asarray(self.theta_ub, float).copy()
        self.gap = np.asarray(self.gap, float).copy()
        for nm in ("theta_nom", "theta_lb", "theta_ub"):
            if getattr(self, nm).shape != (9,):
                raise ParameterError(f"{nm} must have the 9 entries of (4.60)")
        self.active = tuple(int(i) for i in self.active)
        if len(set(self.active)) != len(self.active) or any(not 0 <= i < 9 for i in self.active):
            raise ParameterError(f"active = {self.active}: give distinct indices 0..8 of {THETA_NAMES}")
        if any(self.theta_ub[i] <= self.theta_lb[i] for i in self.active):
            bad = [THETA_NAMES[i] for i in self.active if self.theta_ub[i] <= self.theta_lb[i]]
            raise ParameterError(
                f"decision parameters {bad} have empty bounds (a nominal value of 0?); leave them out of `active`"
            )
        for nm in ("hold_current", "transition_time", "settle_time", "post_time", "sample_period"):
            val = getattr(self, nm)
            if not (math.isfinite(val) and val > 0):
                raise ParameterError(f"{nm} = {val!r} must be a positive number")
        self._grid = self.reference.resampled(self.sample_period)

    @classmethod
    def for_actuator(cls, actuator, reference: MotionReference, *, rel_bound: float = 0.1, **kw):
        """Nominal θ from the actuator, bounds (4.61)-(4.62) with l_z = z_max − z_min."""
        th = theta_nominal(actuator, reference)
        lb, ub = theta_bounds(th, actuator.z_max - actuator.z_min, rel_bound)
        gap = np.array([actuator.R_g0, actuator.dR_g0, actuator.k1, actuator.k2])
        active = kw.pop("active", None)
        if active is None:
            active = tuple(i for i in range(9) if ub[i] > lb[i])
        return cls(reference, th, lb, ub, gap, active, **kw)

    @property
    def operation(self) -> str:
        return self.reference.operation

    @property
    def dim(self) -> int:
        return len(self.active)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(THETA_NAMES[i] for i in self.active)

    def reduced(self, active: Sequence[int], theta_lb=None, theta_ub=None) -> "CurrentParametrization":
        """A copy with other decision variables (and optionally augmented bounds)."""
        return CurrentParametrization(
            self.reference,
            self.theta_nom,
            self.theta_lb if theta_lb is None else theta_lb,
            self.theta_ub if theta_ub is None else theta_ub,
            self.gap,
            active,
            self.hold_current,
            self.transition_time,
            self.settle_time,
            self.post_time,
            self.sample_period,
        )

    def theta(self, chi) -> np.ndarray:
        """Full θ (4.60) of a decision vector χ (inactive entries at their nominal values)."""
        chi = np.asarray(chi, float).ravel()
        if chi.shape != (self.dim,) or not np.all(np.isfinite(chi)):
            raise ParameterError(f"decision vector must have {self.dim} finite entries ({', '.join(self.names)})")
        th = self.theta_nom.copy()
        idx = list(self.active)
        th[idx] = denormalize(chi, self.theta_lb[idx], self.theta_ub[idx])
        return th

    def chi_of_theta(self, theta) -> np.ndarray:
        """χ of a full θ (the inactive entries are ignored)."""
        idx = list(self.active)
        return normalize(np.asarray(theta, float)[idx], self.theta_lb[idx], self.theta_ub[idx])

    def motion_current(self, chi, *, warn: bool = True, fine: bool = False):
        """Feedforward current of the motion (4.57) on the signal grid (or the reference grid)."""
        ref = self.reference if fine else self._grid
        cur, _, _, rep = flatness_current_theta(self.theta(chi), self.gap, ref, warn=warn)
        return ref.time, cur, rep

    def static_current(self, chi, at: str = "start") -> float:
        """Steady current that carries the flux φ(t0) (``at="start"``) or φ(t_f) at rest, without
        the eddy-current term k_eddy φ̇/N of (4.45): holding it lets the flux settle exactly at the
        take-off value, where the motion current (with its eddy term) takes over."""
        if at not in ("start", "end"):
            raise ParameterError(f"at = {at!r}: use 'start' or 'end'")
        th = self.theta(chi)
        _, pr, _, _ = flatness_current_theta(th, self.gap, self._grid, warn=False)
        return self._static_current(th, pr, at)

    def _static_current(self, th, phi_r, at: str) -> float:
        """:meth:`static_current` from θ and the φ# of its motion on the signal grid."""
        p = phi_r[0] if at == "start" else phi_r[-1]
        if p <= 0.0:
            return 0.0
        Rg, _, _ = gap_reluctance_all(th[0] if at == "start" else th[1], *self.gap)
        return float((core_reluctance_fk(p, th[6], th[7]) + Rg) / th[5] * p)  # (4.57) without the eddy term

    def signal_knots(self, chi, *, warn: bool = True):
        """Knots (times, currents) of the complete commutation signal, linear interpolation.

        Making: 0 A at rest on z_max, linear ramp to the steady take-off current (the current
        that carries φ(t0) at rest, :meth:`static_current`), held for ``settle_time`` so that the
        flux settles, the motion current (4.57) (a current step adds the eddy term at t0), then a
        ramp to the holding current. Breaking: the holding current, a ramp down to the steady
        take-off current, held, the motion current, then a ramp to 0 A. Returns (times, currents, t_motion_start, report).
        """
        return self._knots(self.theta(chi), warn)

    def signal_knots_rows(self, chis, *, warn: bool = True) -> list:
        """:meth:`signal_knots` of every row of ``chis`` (n × dim), the same numbers as one call per row.

        θ (4.60) of all rows is computed at once; each row's motion current (4.57) and take-off
        current come from one evaluation of the feedforward. Returns a list of (times, currents,
        t_motion_start, report).
        """
        c = np.asarray(chis, dtype=float)
        if c.ndim != 2 or c.shape[1] != self.dim or not np.all(np.isfinite(c)):
            raise ParameterError(
                f"decision vectors must be an (n, {self.dim}) array of finite numbers ({', '.join(self.names)})"
            )
        th = np.tile(self.theta_nom, (c.shape[0], 1))
        idx = list(self.active)
        th[:, idx] = denormalize(c, self.theta_lb[idx], self.theta_ub[idx])
        return [self._knots(row, warn) for row in th]

    def _knots(self, th, warn: bool):
        """:meth:`signal_knots` of a full θ (4.60)."""
        ref = self._grid
        cur, pr, _, rep = flatness_current_theta(th, self.gap, ref, warn=warn)
        t_m = ref.time
        cur = np.maximum(cur, 0.0)
        i_takeoff = self._static_current(th, pr, "start")
        tr, st = self.transition_time, self.settle_time
        start = 0.0 if self.operation == "making" else self.hold_current
        end = self.hold_current if self.operation == "making" else 0.0
        t_on = tr + st
        step = 1e-8  # the current step at t0 that adds the eddy term (an ideal current source)
        times = np.concatenate(
            [[0.0, tr, t_on - step], t_on + t_m, [t_on + t_m[-1] + tr, t_on + t_m[-1] + tr + self.post_time]]
        )
        vals = np.concatenate([[start, i_takeoff, i_takeoff], cur, [end, end]])
        return times, vals, t_on, rep

    def t_end(self) -> float:
        """Length of the complete commutation signal [s]."""
        return self.transition_time * 2 + self.settle_time + self.reference.duration + self.post_time

    def signal(self, chi, *, warn: bool = True):
        """The complete commutation as a current :class:`~softlanding.sim.signals.Signal`."""
        times, vals, _, rep = self.signal_knots(chi, warn=warn)
        if not np.all(np.isfinite(vals)):
            raise SignalError("feedforward current is not finite; check the decision vector and bounds")
        return Signal(times, vals, LINEAR, "current", f"flatness feedforward {self.operation}")

    def as_dict(self) -> dict:
        return {
            "operation": self.operation,
            "active": list(self.active),
            "names": list(self.names),
            "theta_nom": self.theta_nom.tolist(),
            "theta_lb": self.theta_lb.tolist(),
            "theta_ub": self.theta_ub.tolist(),
            "gap": self.gap.tolist(),
            "hold_current": self.hold_current,
            "transition_time": self.transition_time,
            "settle_time": self.settle_time,
            "post_time": self.post_time,
            "sample_period": self.sample_period,
            "reference": {
                "source": self.reference.source,
                "duration": self.reference.duration,
                "z0": self.reference.z0,
                "zf": self.reference.zf,
            },
        }
