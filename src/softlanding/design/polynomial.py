"""Reference position trajectories for position-tracking controllers (Section 5.3.1).

A :class:`ReferenceTrajectory` gives the reference position z_ref [m], velocity v_ref [m/s],
acceleration a_ref [m/s²] and jerk ȧ_ref [m/s³] at any time t [s], for scalars and arrays, and
describes the switching operations it contains (:class:`Operation`: making = closing from z_max
onto z_min, breaking = opening from z_min onto z_max), so that a controller knows the final
position z_f of the operation in progress (the expert rules (5.31) need it).

Two implementations:

* :class:`PiecewiseQuinticTrajectory` - rest, fifth-degree polynomial motion, rest, ... with the
  boundary conditions (5.32) (zero velocity and acceleration at both ends of every motion);
  :func:`quintic_cycle` builds the thesis' making-then-breaking cycle with rests of τ_mov/4
  before and after each operation;
* :class:`TabulatedTrajectory` - any other trajectory given as samples of the position (for
  example an optimal POS trajectory of Chapter 3), interpolated by a smoothing-free spline of
  degree 5 so that jerk_ref exists.

All times in seconds, positions in metres.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import ParameterError

__all__ = [
    "Operation",
    "ReferenceTrajectory",
    "PiecewiseQuinticTrajectory",
    "TabulatedTrajectory",
    "quintic_coefficients",
    "quintic_motion",
    "quintic_cycle",
]

OPERATION_KINDS = ("making", "breaking")


@dataclass(frozen=True)
class Operation:
    """One switching operation of a reference trajectory.

    Attributes
    ----------
    kind : {"making", "breaking"}
        Making closes the actuator (z decreases onto z_min), breaking opens it (onto z_max).
    t_begin, t_end : float
        Window of the operation [s], rests included: the controller treats the operation as in
        progress for t_begin ≤ t < t_end (its expert rules use z_f of this operation).
    t0, tf : float
        Start and end of the motion [s], (5.16): z_ref = z0 for t ≤ t0 and z_ref = zf for t ≥ tf.
    z0, zf : float
        Resting positions before and after the motion [m].
    """

    kind: str
    t_begin: float
    t0: float
    tf: float
    t_end: float
    z0: float
    zf: float

    @property
    def duration(self) -> float:
        """Motion duration τ_mov = tf − t0 [s]."""
        return self.tf - self.t0

    def as_dict(self) -> dict:
        return {
            "kind": self.kind,
            "t_begin": self.t_begin,
            "t0": self.t0,
            "tf": self.tf,
            "t_end": self.t_end,
            "z0": self.z0,
            "zf": self.zf,
        }


def _check_finite(name: str, value: float, *, positive: bool = False, nonnegative: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r} is not a number") from None
    if not math.isfinite(x):
        raise ParameterError(f"{name} = {value!r} must be finite")
    if positive and x <= 0.0:
        raise ParameterError(f"{name} = {x:g} must be positive")
    if nonnegative and x < 0.0:
        raise ParameterError(f"{name} = {x:g} must be non-negative")
    return x


class ReferenceTrajectory(ABC):
    """Interface of a reference position trajectory (Section 5.2.2, (5.16)).

    Subclasses implement :meth:`evaluate` and set ``operations`` (a tuple of :class:`Operation`,
    in time order, with non-overlapping windows) and ``t_end`` [s]. Outside [0, t_end] the
    trajectory is at rest at its first/last position.
    """

    operations: tuple[Operation, ...] = ()
    t_end: float = 0.0

    @abstractmethod
    def evaluate(self, t):
        """Reference (z_ref [m], v_ref [m/s], a_ref [m/s²], jerk_ref [m/s³]) at ``t`` [s].

        Scalars in, floats out; arrays in, arrays of the same shape out.
        """

    # ---------------------------------------------------------------- convenience accessors
    def z_ref(self, t):
        """Reference position z_ref(t) [m]."""
        return self.evaluate(t)[0]

    def v_ref(self, t):
        """Reference velocity v_ref(t) [m/s]."""
        return self.evaluate(t)[1]

    def a_ref(self, t):
        """Reference acceleration a_ref(t) [m/s²]."""
        return self.evaluate(t)[2]

    def jerk_ref(self, t):
        """Reference jerk ȧ_ref(t) [m/s³]."""
        return self.evaluate(t)[3]

    def __call__(self, t):
        return self.evaluate(t)

    # ---------------------------------------------------------------- operations
    def operation_index(self, t):
        """Index into ``operations`` of the operation whose window contains ``t`` (−1: none).

        Times before the first window belong to the first operation and times after the last
        window to the last one.
        """
        t_arr = np.asarray(t, dtype=float)
        idx = np.full(t_arr.shape, -1, dtype=np.int64)
        ops = self.operations
        for j, op in enumerate(ops):
            lo = -np.inf if j == 0 else op.t_begin
            hi = np.inf if j == len(ops) - 1 else op.t_end
            idx[(t_arr >= lo) & (t_arr < hi)] = j
        return int(idx) if idx.ndim == 0 else idx

    def final_position(self, t):
        """Final position z_f [m] of the operation in progress at ``t`` (NaN without operations)."""
        idx = np.asarray(self.operation_index(t))
        zf = np.array([op.zf for op in self.operations] + [np.nan])
        out = zf[np.where(idx >= 0, idx, len(self.operations))]
        return float(out) if out.ndim == 0 else out

    @property
    def motion_durations(self) -> list[float]:
        """Motion durations τ_mov = tf − t0 of every operation [s]."""
        return [op.duration for op in self.operations]

    def breakpoints(self) -> np.ndarray:
        """Sorted times where the trajectory changes piece (window and motion limits) [s]."""
        pts = {0.0, float(self.t_end)}
        for op in self.operations:
            pts.update((op.t_begin, op.t0, op.tf, op.t_end))
        return np.array(sorted(p for p in pts if 0.0 <= p <= self.t_end))

    def grid(self, n: int = 20001) -> np.ndarray:
        """Uniform time grid over [0, t_end] with the breakpoints added [s]."""
        t = np.linspace(0.0, self.t_end, int(n))
        return np.unique(np.concatenate([t, self.breakpoints()]))

    # ---------------------------------------------------------------- validation
    def position_range(self, n: int = 20001) -> tuple[float, float]:
        """(min, max) of z_ref over a dense grid of [0, t_end] [m]."""
        z = np.asarray(self.z_ref(self.grid(n)))
        return float(z.min()), float(z.max())

    def check_within(self, z_min: float, z_max: float, *, name: str = "trajectory", tol: float = 1e-12) -> None:
        """Raise :class:`~softlanding.errors.ParameterError` if z_ref leaves [z_min, z_max].

        ``tol`` [m] absorbs round-off at the stops.
        """
        lo, hi = self.position_range()
        if lo < z_min - tol or hi > z_max + tol:
            raise ParameterError(
                f"{name}: the reference position spans [{lo:.6g}, {hi:.6g}] m, outside "
                f"[z_min, z_max] = [{z_min:.6g}, {z_max:.6g}] m of the actuator"
            )

    def sample(self, times) -> np.ndarray:
        """Reference at ``times`` as an array of shape (n, 4): z, v, a, jerk (SI)."""
        z, v, a, j = self.evaluate(np.asarray(times, dtype=float))
        return np.column_stack([z, v, a, j])

    def as_dict(self) -> dict:
        return {
            "type": type(self).__name__,
            "t_end": self.t_end,
            "operations": [op.as_dict() for op in self.operations],
        }


# ------------------------------------------------------------------------------ quintic pieces
def quintic_coefficients(t0: float, tf: float, z0: float, zf: float) -> np.ndarray:
    """Coefficients c₀..c₅ of z(t) = Σ c_k (t − t0)^k meeting the boundary conditions (5.32).

    Solves the 6 × 6 linear system z(t0) = z0, ż(t0) = 0, z̈(t0) = 0, z(tf) = zf, ż(tf) = 0,
    z̈(tf) = 0. The solution is z0 + (zf − z0)(10 s³ − 15 s⁴ + 6 s⁵), s = (t − t0)/τ.

    Parameters
    ----------
    t0, tf : float
        Start and end of the motion [s], tf > t0.
    z0, zf : float
        Initial and final positions [m].

    Returns
    -------
    ndarray of shape (6,)
        Coefficients in SI units (m/s^k), lowest degree first.
    """
    tau = _check_finite("tau_mov", tf - t0, positive=True)
    M = np.zeros((6, 6))
    rhs = np.array([z0, 0.0, 0.0, zf, 0.0, 0.0], dtype=float)
    for row, (x, der) in enumerate(((0.0, 0), (0.0, 1), (0.0, 2), (tau, 0), (tau, 1), (tau, 2))):
        for k in range(der, 6):
            M[row, k] = math.factorial(k) / math.factorial(k - der) * x ** (k - der)
    return np.linalg.solve(M, rhs)


def quintic_motion(s, h: float, tau: float):
    """Normalized quintic rest-to-rest motion of height ``h`` [m] and duration ``tau`` [s].

    With s = (t − t0)/τ ∈ [0, 1] clipped outside, returns the displacement, velocity,
    acceleration and jerk of z0 + h (10 s³ − 15 s⁴ + 6 s⁵) (the closed-form solution of (5.32)).
    The jerk is that of the polynomial on the closed interval [0, 1] and zero outside.
    """
    s = np.asarray(s, dtype=float)
    inside = (s >= 0.0) & (s <= 1.0)
    sc = np.clip(s, 0.0, 1.0)
    s2 = sc * sc
    s3 = s2 * sc
    dz = h * s3 * (10.0 - 15.0 * sc + 6.0 * s2)
    v = h / tau * 30.0 * s2 * (1.0 - sc) ** 2
    a = h / tau**2 * 60.0 * sc * (1.0 - sc) * (1.0 - 2.0 * sc)
    j = np.where(inside, h / tau**3 * 60.0 * (1.0 - 6.0 * sc + 6.0 * s2), 0.0)
    return dz, v, a, j


class PiecewiseQuinticTrajectory(ReferenceTrajectory):
    """Rests joined by quintic motions satisfying (5.32), one per :class:`Operation`.

    Parameters
    ----------
    operations : sequence of Operation
        In time order; windows may touch but not overlap, each motion lies inside its window,
        and each operation starts where the previous one ended (z0 = previous zf).
    t_end : float, optional
        End of the trajectory [s]; default the end of the last window.
    """

    def __init__(self, operations: Sequence[Operation], t_end: float | None = None):
        ops = tuple(operations)
        if not ops:
            raise ParameterError("operations: a trajectory needs at least one operation")
        prev_end = -math.inf
        prev_zf = None
        for j, op in enumerate(ops):
            if op.kind not in OPERATION_KINDS:
                raise ParameterError(f"operations[{j}].kind = {op.kind!r}: use 'making' or 'breaking'")
            for nm in ("t_begin", "t0", "tf", "t_end", "z0", "zf"):
                _check_finite(f"operations[{j}].{nm}", getattr(op, nm))
            if not (op.t_begin <= op.t0 < op.tf <= op.t_end):
                raise ParameterError(
                    f"operations[{j}]: need t_begin <= t0 < tf <= t_end, got {op.t_begin:g}, {op.t0:g}, "
                    f"{op.tf:g}, {op.t_end:g} s"
                )
            if op.t_begin < prev_end - 1e-15:
                raise ParameterError(
                    f"operations[{j}]: window starts at {op.t_begin:g} s, before the previous one ends ({prev_end:g} s)"
                )
            if prev_zf is not None and op.z0 != prev_zf:
                raise ParameterError(f"operations[{j}].z0 = {op.z0:g} m differs from the previous zf = {prev_zf:g} m")
            if (op.kind == "making") != (op.zf < op.z0):
                raise ParameterError(
                    f"operations[{j}]: a {op.kind} operation must move "
                    f"{'down' if op.kind == 'making' else 'up'} (z0 = {op.z0:g} m, zf = {op.zf:g} m)"
                )
            prev_end = op.t_end
            prev_zf = op.zf
        self.operations = ops
        self.t_end = float(ops[-1].t_end if t_end is None else _check_finite("t_end", t_end, positive=True))
        if self.t_end < ops[-1].tf:
            raise ParameterError(f"t_end = {self.t_end:g} s ends before the last motion ({ops[-1].tf:g} s)")

    def evaluate(self, t):
        """Reference (z_ref [m], v_ref [m/s], a_ref [m/s²], jerk_ref [m/s³]) at ``t`` [s] (see
        :meth:`ReferenceTrajectory.evaluate`)."""
        t_arr = np.asarray(t, dtype=float)
        z = np.full(t_arr.shape, self.operations[0].z0)
        v = np.zeros(t_arr.shape)
        a = np.zeros(t_arr.shape)
        j = np.zeros(t_arr.shape)
        for op in self.operations:
            tau = op.tf - op.t0
            after = t_arr >= op.t0
            s = (t_arr - op.t0) / tau
            dz, dv, da, dj = quintic_motion(s, op.zf - op.z0, tau)
            # rest before t0 keeps the earlier value; from t0 on, this motion (then its end value)
            z = np.where(after, op.z0 + dz, z)
            # at exactly t = tf report the final position bit-exactly (rests are exact constants)
            z = np.where(t_arr >= op.tf, op.zf, z)
            v = np.where(after, dv, v)
            a = np.where(after, da, a)
            inside = after & (t_arr <= op.tf)
            j = np.where(inside, dj, np.where(after, 0.0, j))
        if t_arr.ndim == 0:
            return float(z), float(v), float(a), float(j)
        return z, v, a, j

    def as_dict(self) -> dict:
        d = super().as_dict()
        d["motion"] = "quintic (5.32)"
        return d


def quintic_cycle(
    tau_mov: float, z_min: float | None = None, z_max: float | None = None, *, actuator=None, rest: float | None = None
) -> PiecewiseQuinticTrajectory:
    """The making-then-breaking reference cycle of Section 5.3.1.

    Timeline (rests of ``rest`` = τ_mov/4 before and after each operation, total 3 τ_mov for the
    default rest):

    ======================  ============================================
    [0, r)                  rest at z_max (making window starts)
    [r, r + τ)              quintic making motion z_max → z_min (5.32)
    [r + τ, 2r + τ)         rest at z_min (making window ends)
    [2r + τ, 3r + τ)        rest at z_min (breaking window starts)
    [3r + τ, 3r + 2τ)       quintic breaking motion z_min → z_max
    [3r + 2τ, 4r + 2τ]      rest at z_max
    ======================  ============================================

    Parameters
    ----------
    tau_mov : float
        Motion duration τ_mov = tf − t0 [s] of both operations.
    z_min, z_max : float, optional
        Resting positions [m]; taken from ``actuator`` when not given.
    actuator : ActuatorParameters, optional
        Source of z_min and z_max.
    rest : float, optional
        Rest before and after each operation [s]; default τ_mov/4.
    """
    tau = _check_finite("tau_mov", tau_mov, positive=True)
    if actuator is not None:
        z_min = actuator.z_min if z_min is None else z_min
        z_max = actuator.z_max if z_max is None else z_max
    if z_min is None or z_max is None:
        raise ParameterError("quintic_cycle needs z_min and z_max, or an actuator")
    z_min = _check_finite("z_min", z_min)
    z_max = _check_finite("z_max", z_max)
    if not z_max > z_min:
        raise ParameterError(f"z_max = {z_max:g} m must be larger than z_min = {z_min:g} m")
    r = tau / 4.0 if rest is None else _check_finite("rest", rest, nonnegative=True)
    making = Operation("making", 0.0, r, r + tau, 2 * r + tau, z_max, z_min)
    t1 = 2 * r + tau
    breaking = Operation("breaking", t1, t1 + r, t1 + r + tau, t1 + 2 * r + tau, z_min, z_max)
    return PiecewiseQuinticTrajectory([making, breaking])


class TabulatedTrajectory(ReferenceTrajectory):
    """A reference trajectory given by position samples (e.g. an optimal POS trajectory).

    The position is interpolated by an interpolating B-spline of degree ``degree`` (default 5,
    so that jerk_ref is continuous); v_ref, a_ref and jerk_ref are its derivatives. Before the first
    and after the last sample the trajectory rests at the first/last position.

    Parameters
    ----------
    times : array_like
        Strictly increasing sample times [s], starting at 0.
    position : array_like
        Reference positions z_ref [m] at ``times``.
    operations : sequence of Operation
        The operations the trajectory performs (windows, motion limits, z0, zf).
    degree : int
        Spline degree, 3 to 5.
    """

    def __init__(self, times, position, operations: Sequence[Operation], degree: int = 5):
        from scipy.interpolate import make_interp_spline

        t = np.asarray(times, dtype=float)
        z = np.asarray(position, dtype=float)
        if t.ndim != 1 or t.shape != z.shape or t.size < degree + 1:
            raise ParameterError(f"times and position must be 1-D of equal length >= {degree + 1}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(z))):
            raise ParameterError("times and position must be finite")
        if np.any(np.diff(t) <= 0):
            raise ParameterError("times must be strictly increasing")
        if degree not in (3, 4, 5):
            raise ParameterError(f"degree = {degree!r}: use 3, 4 or 5")
        self._t0, self._t1 = float(t[0]), float(t[-1])
        self._z0, self._z1 = float(z[0]), float(z[-1])
        self._spl = make_interp_spline(t, z, k=degree)
        self._d = [self._spl.derivative(n) for n in (1, 2, 3)]
        ops = tuple(operations)
        tol = 1e-3 * max(float(np.ptp(z)), 1e-9)
        for j, op in enumerate(ops):
            if not isinstance(op, Operation):
                raise ParameterError(f"operations[{j}] must be an Operation, got {type(op).__name__}")
            if op.kind not in OPERATION_KINDS:
                raise ParameterError(f"operations[{j}].kind = {op.kind!r}: use 'making' or 'breaking'")
            if not (self._t0 <= op.t_begin <= op.t0 < op.tf <= op.t_end <= self._t1 + 1e-12):
                raise ParameterError(
                    f"operations[{j}]: need times[0] <= t_begin <= t0 < tf <= t_end <= times[-1], got "
                    f"{op.t_begin:g}, {op.t0:g}, {op.tf:g}, {op.t_end:g} s"
                )
            for nm, tt, zz in (("z0", op.t0, op.z0), ("zf", op.tf, op.zf)):
                zs = float(self._spl(tt))
                if abs(zs - zz) > tol:
                    raise ParameterError(
                        f"operations[{j}].{nm} = {zz:g} m, but the tabulated position at t = {tt:g} s is {zs:g} m"
                    )
        self.operations = ops
        self.t_end = self._t1

    def evaluate(self, t):
        """Reference (z_ref [m], v_ref [m/s], a_ref [m/s²], jerk_ref [m/s³]) at ``t`` [s] (see
        :meth:`ReferenceTrajectory.evaluate`)."""
        t_arr = np.asarray(t, dtype=float)
        tc = np.clip(t_arr, self._t0, self._t1)
        inside = (t_arr >= self._t0) & (t_arr <= self._t1)
        z = np.where(t_arr < self._t0, self._z0, np.where(t_arr > self._t1, self._z1, self._spl(tc)))
        v, a, j = (np.where(inside, d(tc), 0.0) for d in self._d)
        if t_arr.ndim == 0:
            return float(z), float(v), float(a), float(j)
        return z, v, a, j
