"""R2R-PS: pattern search of Algorithm A.1 (Appendix A.1), one evaluation per call.

The mesh has 2d + 1 points: the best point so far and the centres of the faces of an orthotope
around it. After the last mesh point is evaluated the mesh contracts (best point unchanged) or
moves to the new best point and expands; offsets are saturated between ΔX_min and ΔX_max and the
points to the search bounds. A mesh point equal to an earlier point of the same mesh is skipped
(Ψ_k = ∞), the improvement of Algorithm A.1 over [78].
"""

from __future__ import annotations

import numpy as np

from .base import Search, SearchError, decode_array, encode_array

__all__ = ["PatternSearch", "pattern_offsets"]


def pattern_offsets(dim: int, scale) -> np.ndarray:
    """Offsets [0, I, −I]·scale as rows ((2d+1) × d), (4.63)-(4.64)."""
    s = np.broadcast_to(np.asarray(scale, float), (dim,))
    e = np.diag(s)
    return np.vstack([np.zeros(dim), e, -e])


class PatternSearch(Search):
    """Pattern search, Algorithm A.1.

    Parameters
    ----------
    center : array_like, optional
        χ_best at start (default the centre of the bounds), (4.64)/(B.3).
    step, step_min, step_max : float
        Initial, minimal and maximal offsets ΔX, ΔX_min, ΔX_max (thesis: 1, 1e-3, 2 for the
        current input (4.64)-(4.66); 0.25, 1e-3, 1 for the voltage input (B.3)-(B.5)).
    c_exp, c_con : float
        Expansion (> 1) and contraction (0 < c_con < 1) coefficients (A.1); 2 and 0.5 in (4.65).
    """

    name = "ps"

    def __init__(
        self,
        dim,
        lower,
        upper,
        *,
        horizon=200,
        seed=0,
        center=None,
        step=1.0,
        step_min=1e-3,
        step_max=2.0,
        c_exp=2.0,
        c_con=0.5,
    ):
        super().__init__(dim, lower, upper, horizon=horizon, seed=seed)
        if not (c_exp > 1.0 and 0.0 < c_con < 1.0):
            raise SearchError(f"c_exp = {c_exp}, c_con = {c_con}: need c_exp > 1 and 0 < c_con < 1, (A.1)")
        if not (0 < step_min <= step <= step_max):
            raise SearchError(
                f"step = {step}, step_min = {step_min}, step_max = {step_max}: need 0 < min <= step <= max"
            )
        self.c_exp, self.c_con = float(c_exp), float(c_con)
        self.step0, self.step_min, self.step_max = float(step), float(step_min), float(step_max)
        c = 0.5 * (self.lower + self.upper) if center is None else np.asarray(center, float)
        if c.shape != (self.dim,):
            raise SearchError(f"center must have {self.dim} entries")
        self.center0 = c.copy()
        self.best_point = c.copy()
        self.dX = pattern_offsets(self.dim, self.step0)
        self.X = np.clip(self.best_point + self.dX, self.lower, self.upper)
        self.Psi = np.full(2 * self.dim + 1, np.inf)
        self.k = 0  # 0-based mesh index of the point being evaluated (thesis k = 1)

    def _options(self):
        return {
            "center": self.center0.tolist(),
            "step": self.step0,
            "step_min": self.step_min,
            "step_max": self.step_max,
            "c_exp": self.c_exp,
            "c_con": self.c_con,
        }

    def _sat_offsets(self, dX):
        mag = np.clip(np.abs(dX), self.step_min, self.step_max)
        return np.where(dX == 0, 0.0, np.sign(dX) * mag)

    def _propose(self):
        return self.X[self.k]

    def _learn(self, chi, psi):
        n = 2 * self.dim + 1
        self.Psi[self.k] = psi
        while True:
            self.k += 1
            if self.k >= n:
                i = int(np.argmin(self.Psi))
                self.best_point = self.X[i].copy()
                self.dX = self._sat_offsets((self.c_con if i == 0 else self.c_exp) * self.dX)
                self.k = 0
            self.X[self.k] = np.clip(self.best_point + self.dX[self.k], self.lower, self.upper)
            if not any(np.array_equal(self.X[self.k], self.X[i]) for i in range(self.k)):
                return
            self.Psi[self.k] = np.inf  # skip the evaluation of a repeated mesh point

    def best(self):
        i = int(np.argmin(self.Psi))
        return (self.X[i].copy(), float(self.Psi[i])) if np.isfinite(self.Psi[i]) else (self.best_point.copy(), np.inf)

    def _get_internal(self):
        return {
            "best": encode_array(self.best_point),
            "dX": encode_array(self.dX),
            "X": encode_array(self.X),
            "Psi": [None if not np.isfinite(p) else float(p) for p in self.Psi],
            "k": self.k,
        }

    def _set_internal(self, d):
        self.best_point = decode_array(d["best"])
        self.dX = decode_array(d["dX"])
        self.X = decode_array(d["X"])
        self.Psi = np.array([np.inf if p is None else p for p in d["Psi"]], float)
        self.k = int(d["k"])
