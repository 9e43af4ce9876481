"""R2R-NM: Nelder-Mead simplex search of Appendix A.2, one evaluation per call.

The listing of Algorithm A.2 ends after the switch on the step s; it is completed from the prose
of A.2 (docs/thesis-corrections.md#c-a-2-nelder-mead): after the simplex update the vertices are
sorted by cost, the
centroid of the best d is computed and the next point is proposed —

* s = 1, reflection: χ_ref = c + c_ref (c − X_{d+1});
* s = 2, expansion: χ_exp = c + c_exp (c − X_{d+1}) (X_{d+1} holds the accepted reflection,
  so the centroid is the one of the reflection step);
* s = 3, contraction: χ_con = c + c_con (X_{d+1} − c);
* s = 4, renewal: the next vertex of a regular simplex of the current volume centred at the best
  vertex, randomly rotated; its d + 1 vertices are evaluated one per call.

The volume V is tracked multiplicatively relative to the initial simplex (V = 1 at start): ×c_ref
for an accepted reflection, ×c_exp/c_ref for an accepted expansion, ×c_con for an accepted
contraction. A contraction that would bring V below V_min is replaced by a renewal (the simplex
is never contracted below V_min; the method never terminates). Proposals are saturated to the
search bounds.
"""

from __future__ import annotations

import numpy as np

from .base import Search, SearchError, decode_array, encode_array

__all__ = ["NelderMeadSearch", "regular_simplex"]


def regular_simplex(center, radius: float, rng: np.random.Generator) -> np.ndarray:
    """Vertices ((d+1) × d) of a randomly rotated regular simplex with circumradius ``radius``."""
    c = np.asarray(center, float)
    d = c.size
    E = np.eye(d + 1) - 1.0 / (d + 1)  # the d+1 unit vectors of R^{d+1}, centred
    # orthonormal basis of the hyperplane sum(x) = 0
    Q, _ = np.linalg.qr(E[:, :d])
    V = E @ Q  # (d+1) × d coordinates, circumradius sqrt(d/(d+1))
    V *= radius / np.linalg.norm(V[0])
    G = rng.standard_normal((d, d))
    R, T = np.linalg.qr(G)
    R = R * np.sign(np.diag(T))  # Haar-distributed rotation
    return c + V @ R.T


class NelderMeadSearch(Search):
    """Nelder-Mead search for R2R, Appendix A.2.

    Parameters
    ----------
    center : array_like, optional
        Centre of the initial regular simplex (default the centre of the bounds).
    radius : float
        Distance of the initial vertices from the centre (1 for the current input, 0.5 for (B.6)).
    v_min : float, optional
        Minimum relative volume V_min (default 0.005^d, (4.67)).
    c_ref, c_exp, c_con : float
        Reflection, expansion and contraction coefficients, (A.2): c_exp > 1, 0 < c_ref < c_exp,
        0 < c_con < 1; (1, 2, 0.5) in (4.67).
    """

    name = "nm"

    def __init__(
        self,
        dim,
        lower,
        upper,
        *,
        horizon=200,
        seed=0,
        center=None,
        radius=1.0,
        v_min=None,
        c_ref=1.0,
        c_exp=2.0,
        c_con=0.5,
    ):
        super().__init__(dim, lower, upper, horizon=horizon, seed=seed)
        if not (c_exp > 1.0 and 0.0 < c_ref < c_exp and 0.0 < c_con < 1.0):
            raise SearchError(f"c_ref = {c_ref}, c_exp = {c_exp}, c_con = {c_con} violate (A.2)")
        if not radius > 0:
            raise SearchError(f"radius = {radius!r} must be positive")
        self.c_ref, self.c_exp, self.c_con = float(c_ref), float(c_exp), float(c_con)
        self.radius0 = float(radius)
        self.v_min = float(0.005**self.dim if v_min is None else v_min)
        c = 0.5 * (self.lower + self.upper) if center is None else np.asarray(center, float)
        if c.shape != (self.dim,):
            raise SearchError(f"center must have {self.dim} entries")
        self.center0 = c.copy()
        self.X = np.clip(regular_simplex(c, self.radius0, self.rng), self.lower, self.upper)
        self.Psi = np.full(self.dim + 1, np.inf)
        self.s = 4
        self.k = 0
        self.V = 1.0
        self.c = c.copy()

    def _options(self):
        return {
            "center": self.center0.tolist(),
            "radius": self.radius0,
            "v_min": self.v_min,
            "c_ref": self.c_ref,
            "c_exp": self.c_exp,
            "c_con": self.c_con,
        }

    def _sort(self):
        o = np.argsort(self.Psi, kind="stable")
        self.X, self.Psi = self.X[o], self.Psi[o]
        self.c = self.X[:-1].mean(axis=0)

    def _renew(self):
        r = self.radius0 * self.V ** (1.0 / self.dim)
        self.X = np.clip(regular_simplex(self.X[0], r, self.rng), self.lower, self.upper)
        self.Psi[:] = np.inf
        self.s, self.k = 4, 0

    def _propose(self):
        d = self.dim
        if self.s == 4:
            return self.X[self.k]
        if self.s == 1:
            return self.c + self.c_ref * (self.c - self.X[d])
        if self.s == 2:
            return self.c + self.c_exp / self.c_ref * (self.X[d] - self.c)
        return self.c + self.c_con * (self.X[d] - self.c)

    def _learn(self, chi, psi):
        d = self.dim
        if self.s == 1:  # reflect
            if psi <= self.Psi[d]:
                self.X[d], self.Psi[d] = chi, psi
                self.V *= self.c_ref
            if psi < self.Psi[0]:
                self.s = 2
            elif psi > self.Psi[d - 1] if d >= 1 else False:
                self.s = 3
            # else: reflection accepted, reflect again
        elif self.s == 2:  # expand (X[d] holds the accepted reflection)
            if psi < self.Psi[d]:
                self.X[d], self.Psi[d] = chi, psi
                self.V *= self.c_exp / self.c_ref
            self.s = 1
        elif self.s == 3:  # contract
            if psi < self.Psi[d]:
                self.X[d], self.Psi[d] = chi, psi
                self.V *= self.c_con
                self.s = 1
            else:
                self._renew()
                return
        else:  # evaluating the vertices of a (renewed) simplex
            self.Psi[self.k] = psi
            self.k += 1
            if self.k <= d:
                return
            self.s, self.k = 1, 0
        if self.s == 2:
            # keep the centroid of the reflection step: X[d] is the reflected point, do not re-sort
            return
        self._sort()
        if self.s == 3 and self.V * self.c_con < self.v_min:
            self._renew()  # never contract below V_min

    def best(self):
        i = int(np.argmin(self.Psi))
        return self.X[i].copy(), float(self.Psi[i])

    def _get_internal(self):
        return {
            "X": encode_array(self.X),
            "Psi": [None if not np.isfinite(p) else float(p) for p in self.Psi],
            "s": self.s,
            "k": self.k,
            "V": self.V,
            "c": encode_array(self.c),
        }

    def _set_internal(self, d):
        self.X = decode_array(d["X"])
        self.Psi = np.array([np.inf if p is None else p for p in d["Psi"]], float)
        self.s, self.k, self.V = int(d["s"]), int(d["k"]), float(d["V"])
        self.c = decode_array(d["c"])
