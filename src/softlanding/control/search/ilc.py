"""Iterative learning control (ILC) from smoothed position estimates, behind the ask/tell interface.

The flatness feedforward ι_ff(t; χ) of Section 4.4.1 is applied with the decision vector held at
χ = 0 (the nominal model); a correction Δι_j(t) on the knots of its motion part is learned from one
operation to the next from the position tracking error that the extended RTS smoother of Chapter 6
estimates from the record (``estimator(record, operation) -> (time, position)``, e.g.
:meth:`softlanding.estimation.SmootherCost.smooth`; no position sensor):

    e_j(t) = ẑ_j(t) − z_ref(t)                         (estimated tracking error on the motion)
    Δι_{j+1} = Q [Δι_j + L e_j(· + δ)],  ι_{j+1} = max(ι_ff + Δι_{j+1}, 0)

with the learning gain L [A/m], a lead δ [s] (phase-lead ILC) and Q a zero-phase Gaussian
low-pass of standard deviation ``smoothing`` knots (the filter). The sign is the same for both
operations: an armature behind the reference in a making (ẑ > z_ref, still nearer z_max) needs
more current, in a breaking (ẑ < z_ref) less (the current brakes the spring-driven motion).

Convergence condition (lifted form): with G = −∂z(t_k)/∂ι(t_l) the lower-triangular sensitivity of
the valve along its trajectory at the knots (positive: more current moves the armature towards
z_min, in both operations), the correction obeys Δι_{j+1} ≈ Q (I − L G) Δι_j + Q L e⁰_j (e⁰_j the
error without correction, carrying the cycle-to-cycle disturbance), so the learning converges if the
spectral radius ρ(Q (I − L G)) < 1 and monotonically in the 2-norm if ‖Q (I − L G)‖₂ < 1
(:func:`ilc_contraction` evaluates it for a given G; :func:`softlanding.thesis.coil_learning.ilc_convergence`
on the valve of the Fig. 4.2 study). Q trades the bound for tracking accuracy:
it removes the high-frequency part of e that G cannot follow (Q = I needs 0 < L g_kk < 2 on the
diagonal of G, which the current-to-position response - a double integrator with zero direct
gain - does not have).
"""

from __future__ import annotations

import math

import numpy as np

from .base import Search, SearchError, decode_array, encode_array

__all__ = ["ILCSearch", "ILCInput", "ilc_contraction", "ilc_update_matrix"]


def _smooth(x: np.ndarray, sigma: float) -> np.ndarray:
    if sigma <= 0:
        return x
    from scipy.ndimage import gaussian_filter1d

    return gaussian_filter1d(x, sigma, mode="nearest")


def ilc_update_matrix(G, gain: float, smoothing: float) -> np.ndarray:
    """Q (I − L G) of the lifted ILC update (module docstring), G = −∂z/∂ι at the knots [m/A]."""
    G = np.asarray(G, float)
    n = G.shape[0]
    Q = np.column_stack([_smooth(np.eye(n)[:, k], smoothing) for k in range(n)])
    return Q @ (np.eye(n) - gain * G)


def ilc_contraction(G, gain: float, smoothing: float) -> float:
    """‖Q (I − L G)‖₂ of the lifted ILC update (module docstring); < 1: monotone convergence."""
    return float(np.linalg.norm(ilc_update_matrix(G, gain, smoothing), 2))


class ILCInput:
    """The input function of an :class:`ILCSearch`: the flatness feedforward plus the learned correction.

    It has the interface of :class:`softlanding.control.flatness.CurrentParametrization` that the
    loop uses (``operation``, ``hold_current``, ``signal_knots``, ``dim``).
    """

    def __init__(self, parametrization, search: "ILCSearch"):
        self.base, self.search = parametrization, search

    operation = property(lambda self: self.base.operation)
    hold_current = property(lambda self: self.base.hold_current)
    dim = property(lambda self: self.base.dim)

    def motion_times(self) -> np.ndarray:
        """Knot times of the motion part from the start of the signal [s]."""
        _, _, t_on, _ = self.base.signal_knots(np.zeros(self.base.dim), warn=False)
        t_m, _, _ = self.base.motion_current(np.zeros(self.base.dim), warn=False)
        return t_on + t_m

    def signal_knots(self, chi, *, warn: bool = False):
        """Knots of the feedforward of ``chi`` with the correction added on its motion part."""
        times, vals, t_on, rep = self.base.signal_knots(chi, warn=warn)
        c = self.search.correction
        vals = vals.copy()
        vals[3 : 3 + c.size] = np.maximum(vals[3 : 3 + c.size] + c, 0.0)
        return times, vals, t_on, rep

    def reference_position(self, times) -> np.ndarray:
        """z_ref [m] of the nominal feedforward at ``times`` from the start of the signal (NaN outside the motion)."""
        ref = self.base._grid
        th = self.base.theta(np.zeros(self.base.dim))
        yp = (th[1] - th[0]) / (ref.z[-1] - ref.z[0])
        z = yp * (ref.z - ref.z[0]) + th[0]  # (4.48)
        t = self.motion_times()
        return np.interp(times, t, z, left=np.nan, right=np.nan)


class ILCSearch(Search):
    """ILC on the flatness-feedforward input from smoothed position estimates (module docstring).

    Parameters
    ----------
    dim, lower, upper, horizon, seed
        As every search; the decision vector stays at χ = 0 (clipped into the bounds).
    gain : float
        Learning gain L [A/m].
    lead : float
        Lead δ of the error [s].
    smoothing : float
        Standard deviation of the Gaussian Q-filter [knots].
    """

    name = "ilc"

    def __init__(self, dim, lower, upper, *, horizon=200, seed=0, gain: float = 30.0, lead: float = 0.0, smoothing=5.0):
        super().__init__(dim, lower, upper, horizon=horizon, seed=seed)
        for nm, v in (("gain", gain), ("lead", lead), ("smoothing", smoothing)):
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise SearchError(f"{nm} = {v!r}: give a non-negative number")
        self.gain, self.lead, self.smoothing = float(gain), float(lead), float(smoothing)
        self.input_function: ILCInput | None = None
        self.estimator = None
        self.correction = np.zeros(0)
        self.best_chi, self.best_cost = np.zeros(self.dim), math.inf
        self.last_rms_error = math.nan

    def bind(self, parametrization, estimator) -> None:
        """Give the search the feedforward it corrects and the position estimator of the records."""
        self.input_function = ILCInput(parametrization, self)
        self.estimator = estimator
        n = self.input_function.motion_times().size
        if self.correction.size != n:
            self.correction = np.zeros(n)

    def _options(self):
        return {"gain": self.gain, "lead": self.lead, "smoothing": self.smoothing}

    def _propose(self):
        return np.clip(np.zeros(self.dim), self.lower, self.upper)

    def _learn(self, chi, psi):
        if psi < self.best_cost:
            self.best_chi, self.best_cost = chi.copy(), float(psi)

    def best(self):
        """The best decision vector χ told so far and its cost [m²/s²] (``inf`` before the first)."""
        return self.best_chi.copy(), float(self.best_cost)

    def observe(self, chi, inp, record) -> dict:
        """One ILC update from the record of the operation just applied."""
        if self.input_function is None or self.estimator is None:
            raise SearchError("ilc search: bind(parametrization, estimator) before the first operation")
        from ...errors import SoftlandingError

        try:
            t_hat, z_hat = self.estimator(record, inp.operation)
        except SoftlandingError as exc:  # no estimate of this record: no update (the next one may give one)
            return {"updated": False, "reason": str(exc)}
        tk = self.input_function.motion_times()
        z_ref = self.input_function.reference_position(tk)
        e = np.interp(tk + self.lead, t_hat, z_hat) - z_ref
        e = np.where(np.isfinite(e), e, 0.0)
        self.correction = _smooth(self.correction + self.gain * e, self.smoothing)
        self.last_rms_error = float(np.sqrt(np.mean(e**2)))
        return {"rms_tracking_error": self.last_rms_error}

    def _get_internal(self):
        return {
            "correction": encode_array(self.correction),
            "best_chi": encode_array(self.best_chi),
            "best_cost": self.best_cost if math.isfinite(self.best_cost) else None,
        }

    def _set_internal(self, d):
        self.correction = decode_array(d["correction"])
        self.best_chi = decode_array(d["best_chi"])
        self.best_cost = math.inf if d["best_cost"] is None else float(d["best_cost"])
