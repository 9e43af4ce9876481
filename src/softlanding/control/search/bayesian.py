"""R2R-BO: the Bayesian-optimization search of Algorithm 4.2 (Section 4.3), one decision per call.

Per call (tell of χ^j, ψ^j, then ask of χ^{j+1}):

1. Learning: the point, its cost and the noise variance σ_n² are appended to X, Ψ, Σ.
2. Data size constraining (Section 4.3.4): Merge (4.22) of points equal after rounding to
   ``merge_decimals``; adaptive Bounds (Algorithm 4.3: EWMA of the moves of the best point by
   posterior mean, shrinking/expanding box lengths L ∈ [L_min, L_max]); if k > k_max, Remove:
   the points outside [χ_lb − 3l, χ_ub + 3l] (4.26), then the points of least
   σ²(X_i)/Σ_ii (4.31) until k ≤ k_max.
3. Acquisition: χ^{j+1} maximizes f_acqn (4.41) — the expected net improvement of the
   saturated cost max(f, 0) with Δj remaining commutations — over the box [χ_lb, χ_ub]
   (random candidates, then multi-start projected-gradient ascent, compiled).

The Gaussian process has a constant prior mean m and the squared-exponential kernel (4.16);
posterior (4.19)-(4.21) with the kernel vector k in (4.20)
(docs/thesis-corrections.md#c-4-20-kernel-vector). ``preliminary=True`` gives
the version of Appendix B.2: fixed bounds (no Algorithm 4.3), no (4.26), acquisition (4.38).

The first points are a preset design (by default (4.63): χ = 0 and ±e_i, 2d + 1 points). Prior
mean, signal and noise standard deviations left as ``None`` are set once from the costs of that
design (m = their mean, σ_f = their standard deviation, σ_n = ``noise_fraction`` σ_f) and then
kept fixed; the thesis specifies them per case without giving values.
"""

from __future__ import annotations

import math

import numpy as np

from . import _bo_kernel as BK
from .base import Search, SearchError, decode_array, encode_array
from .pattern import pattern_offsets

__all__ = ["BayesianSearch", "merge_observations", "ENGINES"]

#: Ways of computing a decision (the same decisions up to rounding, see :class:`BayesianSearch`).
ENGINES = ("compiled", "numpy")


def merge_observations(psi_i, var_i, psi_k, var_k):
    """Merge two observations of the same point, (4.22): precision-weighted mean and variance."""
    s = var_i + var_k
    return (var_k * psi_i + var_i * psi_k) / s, var_i * var_k / s


class BayesianSearch(Search):
    """Bayesian-optimization search of Algorithm 4.2.

    Parameters
    ----------
    dim, lower, upper, horizon, seed
        See :class:`~softlanding.control.search.base.Search`.
    length_scale : float or array (d,)
        Length scales l of (4.16) in decision units.
    prior_mean, signal_std, noise_std : float, optional
        m, σ_f and σ_n; ``None`` = set from the initial design (see the module notes).
    noise_fraction : float
        σ_n/σ_f when ``noise_std`` is None.
    k_max : int
        Maximum number of stored points (4.70).
    c_shrink, w : float
        Shrinkage coefficient and EWMA factor of Algorithm 4.3, (4.69).
    L_min, L_max : float
        Bounds of the box half-lengths L (4.70); L starts at 1 (4.68).
    merge_decimals : int
        Decimals to which decision vectors are rounded for Merge (4.22).
    initial_points : array (n × d), optional
        Preset first points; default the pattern (4.63) around the centre of the bounds with
        offsets of half the bound width.
    preliminary : bool
        Appendix B.2 variant (fixed bounds, no (4.26), acquisition (4.38)).
    n_candidates, n_starts, max_iter : int
        Random candidates per acquisition, gradient-ascent starts and iterations per start.
    engine : {"compiled", "numpy"}
        How a decision is computed, not what it is (not part of the configuration, so a state
        saved by either resumes on either): ``"compiled"`` runs Bounds, Remove and the
        acquisition of a decision in one compiled call (:func:`._bo_kernel.bo_decision`, posterior
        through L⁻¹ of the Cholesky factor); ``"numpy"`` is the earlier path (numpy factorization
        and A⁻¹, one compiled call for the acquisition), kept as the reference the compiled one
        is measured against (``benchmarks/bench_r2r.py``).
    """

    name = "bo"

    def __init__(
        self,
        dim,
        lower,
        upper,
        *,
        horizon=200,
        seed=0,
        length_scale=0.5,
        prior_mean=None,
        signal_std=None,
        noise_std=None,
        noise_fraction=0.05,
        k_max=50,
        c_shrink=0.98,
        w=0.1,
        L_min=1e-3,
        L_max=2.0,
        merge_decimals=4,
        initial_points=None,
        preliminary=False,
        n_candidates=256,
        n_starts=4,
        max_iter=40,
        engine="compiled",
    ):
        super().__init__(dim, lower, upper, horizon=horizon, seed=seed)
        if engine not in ENGINES:
            raise SearchError(f"engine = {engine!r}: use one of {', '.join(ENGINES)}")
        self.engine = engine
        d = self.dim
        self.length_scale = np.broadcast_to(np.asarray(length_scale, float), (d,)).copy()
        if not np.all(self.length_scale > 0):
            raise SearchError(f"length_scale = {length_scale!r}: must be positive")
        for nm, v in (("prior_mean", prior_mean), ("signal_std", signal_std), ("noise_std", noise_std)):
            if v is not None and not math.isfinite(float(v)):
                raise SearchError(f"{nm} = {v!r} must be finite")
        if signal_std is not None and signal_std <= 0 or noise_std is not None and noise_std <= 0:
            raise SearchError("signal_std and noise_std must be positive")
        if not (isinstance(k_max, (int, np.integer)) and k_max >= 2):
            raise SearchError(f"k_max = {k_max!r}: give an integer >= 2")
        if not (0 < c_shrink < 1 and 0 < w < 1):
            raise SearchError(f"c_shrink = {c_shrink}, w = {w}: both must lie in (0, 1), (4.69)")
        if not (0 < L_min <= L_max):
            raise SearchError(f"L_min = {L_min}, L_max = {L_max}: need 0 < L_min <= L_max")
        if not (noise_fraction > 0):
            raise SearchError("noise_fraction must be positive")
        self.opts = dict(
            length_scale=self.length_scale.tolist(),
            prior_mean=prior_mean,
            signal_std=signal_std,
            noise_std=noise_std,
            noise_fraction=float(noise_fraction),
            k_max=int(k_max),
            c_shrink=float(c_shrink),
            w=float(w),
            L_min=float(L_min),
            L_max=float(L_max),
            merge_decimals=int(merge_decimals),
            preliminary=bool(preliminary),
            n_candidates=int(n_candidates),
            n_starts=int(n_starts),
            max_iter=int(max_iter),
        )
        if initial_points is None:
            c = 0.5 * (self.lower + self.upper)
            initial_points = c + pattern_offsets(d, 0.5 * (self.upper - self.lower))
        P = np.atleast_2d(np.asarray(initial_points, float))
        if P.shape[1] != d or P.shape[0] < 1:
            raise SearchError(f"initial_points must be an (n × {d}) array")
        self.initial = np.round(np.clip(P, self.lower, self.upper), self.opts["merge_decimals"])
        self.opts["initial_points"] = self.initial.tolist()
        self.inv_l2 = 1.0 / self.length_scale**2
        self.X = np.zeros((0, d))
        self.Psi = np.zeros(0)
        self.Sig = np.zeros(0)
        self.hyper = None  # (m, σ_f², σ_n²) once fixed
        self.init_costs: list[float] = []
        self.L = np.ones(d)  # (4.68)
        self.D = np.zeros(d)
        self.best_point = self.initial[0].copy()
        self.lb, self.ub = self.lower.copy(), self.upper.copy()
        self.last_acq = math.nan

    def _options(self):
        return dict(self.opts)

    # ----------------------------------------------------------------------- GP
    def _fit(self):
        """Posterior at the stored points: (A⁻¹, α, μ). Memoized on the exact data (X, Ψ, Σ and the
        hyperparameters): a decision refits the data that the preceding observation left (measured: 3
        fits per decision, 8.5 ms each at k_max = 50 on the loaded machine), with the same result."""
        key = (self.X.tobytes(), self.Psi.tobytes(), self.Sig.tobytes(), self.hyper)
        memo = getattr(self, "_fit_memo", None)
        if memo is not None and memo[0] == key:
            return memo[1][:3]
        out = self._fit_uncached()
        self._fit_memo = (key, out)
        return out[:3]

    def _fit_uncached(self):
        m0, sf2, _ = self.hyper
        K = BK.kernel_matrix(self.X, self.X, sf2, self.inv_l2)
        A = K + np.diag(self.Sig) + 1e-12 * sf2 * np.eye(len(self.Psi))
        Lc = np.linalg.cholesky(A)
        Li = np.linalg.solve(Lc, np.eye(len(self.Psi)))
        Ainv = Li.T @ Li
        alpha = Ainv @ (self.Psi - m0)
        mu = m0 + K @ alpha  # (4.20) at the stored points
        return Ainv, alpha, mu, K

    def _stored_variance(self):
        """Posterior variance (4.21) at the stored points (only the Remove step needs it)."""
        self._fit()
        Ainv, _, _, K = self._fit_memo[1]
        var = self.hyper[1] - np.einsum("ij,jk,ik->i", K, Ainv, K)  # (4.21)
        return np.maximum(var, 1e-300)

    def _set_hyper(self):
        o = self.opts
        c = np.asarray(self.init_costs, float)
        m0 = float(np.mean(c)) if o["prior_mean"] is None else float(o["prior_mean"])
        sf = o["signal_std"]
        if sf is None:
            sf = float(np.std(c)) if c.size > 1 else abs(float(c[0]))
            sf = max(sf, 1e-6 * (abs(m0) + 1e-12), 1e-300)
        sn = o["noise_std"] if o["noise_std"] is not None else o["noise_fraction"] * sf
        self.hyper = (m0, float(sf) ** 2, float(sn) ** 2)
        self.Sig[:] = self.hyper[2]

    # ----------------------------------------------------------------------- Algorithm 4.2
    def _learn(self, chi, psi):
        o = self.opts
        x = np.round(chi, o["merge_decimals"])
        if self.hyper is None:
            self.init_costs.append(psi)
        sn2 = self.hyper[2] if self.hyper is not None else 1.0
        # Learning + Merge (4.22)
        same = np.flatnonzero(np.all(self.X == x, axis=1)) if len(self.Psi) else np.zeros(0, int)
        if same.size:
            i = int(same[0])
            self.Psi[i], self.Sig[i] = merge_observations(self.Psi[i], self.Sig[i], psi, sn2)
        else:
            self.X = np.vstack([self.X, x])
            self.Psi = np.append(self.Psi, psi)
            self.Sig = np.append(self.Sig, sn2)
        if self.hyper is None:
            if self.n_told < len(self.initial):
                return
            # the initial design is complete: fix the hyperparameters, re-merge with the real σ_n²
            X = self.X
            counts = np.array([len(np.flatnonzero(np.all(self.initial[: self.n_told] == r, axis=1))) for r in X])
            self._set_hyper()
            self.Sig = self.hyper[2] / np.maximum(counts, 1)
        if self.engine == "compiled":
            # Bounds, Remove and the next proposal in one call; the proposal becomes the pending
            # point (as ask() would set it), so a state saved now resumes with it
            x = self._decide(learn=True)
            self._pending = np.clip(x, self.lower, self.upper)
            return
        # Bounds (Algorithm 4.3)
        Ainv, alpha, mu = self._fit()
        if not o["preliminary"]:
            prev = self.best_point.copy()
            self.best_point = self.X[int(np.argmin(mu))].copy()
            self.D = (1 - o["w"]) * self.D + o["w"] * (self.best_point - prev)
            self.L = np.clip(o["c_shrink"] * (self.L + np.abs(self.D)), o["L_min"], o["L_max"])
            self.lb = np.maximum(self.lower, self.best_point - self.L)
            self.ub = np.minimum(self.upper, self.best_point + self.L)
        # Remove (4.26), (4.31)
        if len(self.Psi) > o["k_max"]:
            if not o["preliminary"]:
                far = 3.0 * self.length_scale
                keep = np.all((self.X >= self.lb - far) & (self.X <= self.ub + far), axis=1)
                if not keep.all():
                    self.X, self.Psi, self.Sig = self.X[keep], self.Psi[keep], self.Sig[keep]
            while len(self.Psi) > o["k_max"]:
                var = self._stored_variance()
                i = int(np.argmin(var / self.Sig))
                keep = np.arange(len(self.Psi)) != i
                self.X, self.Psi, self.Sig = self.X[keep], self.Psi[keep], self.Sig[keep]

    def _decide(self, learn: bool) -> np.ndarray:
        """Bounds + Remove (if ``learn``) and the acquisition's maximizer, rounded, in one compiled call."""
        o = self.opts
        n_c = o["n_candidates"]
        U = self.rng.random((n_c, self.dim))
        Z = self.rng.standard_normal((max(n_c // 8, 1), self.dim))
        m0, sf2, _ = self.hyper
        X, Psi, Sig, x, f, ok = BK.bo_decision(
            np.ascontiguousarray(self.X),
            self.Psi,
            self.Sig,
            m0,
            sf2,
            self.inv_l2,
            self.length_scale,
            self.lower,
            self.upper,
            self.best_point,
            self.D,
            self.L,
            self.lb,
            self.ub,
            not o["preliminary"],
            o["w"],
            o["c_shrink"],
            o["L_min"],
            o["L_max"],
            o["k_max"],
            learn,
            U,
            Z,
            o["n_starts"],
            o["max_iter"],
            float(self.remaining),
        )
        if not ok:
            raise SearchError(
                "the Gaussian-process covariance K + Σ is not positive definite; increase noise_std or noise_fraction"
            )
        self.X, self.Psi, self.Sig = X, Psi, Sig
        self.last_acq = float(f)
        return np.round(x, o["merge_decimals"])

    def _propose(self):
        o = self.opts
        if self.n_told < len(self.initial):
            return self.initial[self.n_told]
        if self.engine == "compiled":
            return self._decide(learn=False)
        m0, sf2, _ = self.hyper
        Ainv, alpha, mu = self._fit()
        mu_min = float(np.min(mu))  # (4.33)
        lb, ub = self.lb, self.ub
        n_c = o["n_candidates"]
        C = lb + (ub - lb) * self.rng.random((n_c, self.dim))
        inside = np.all((self.X >= lb) & (self.X <= ub), axis=1)
        best = self.X[int(np.argmin(mu))]
        local = np.clip(best + 0.1 * (ub - lb) * self.rng.standard_normal((max(n_c // 8, 1), self.dim)), lb, ub)
        C = np.ascontiguousarray(np.vstack([C, self.X[inside], local, np.clip(best, lb, ub)[None, :]]))
        x, f, _ = BK.maximize_box(
            C,
            o["n_starts"],
            lb,
            ub,
            self.X,
            Ainv,
            alpha,
            m0,
            sf2,
            self.inv_l2,
            mu_min,
            float(self.remaining),
            not o["preliminary"],
            o["max_iter"],
        )
        self.last_acq = float(f)
        return np.round(x, o["merge_decimals"])

    # ----------------------------------------------------------------------- inspection
    def posterior(self, points):
        """Posterior mean and variance (4.20)-(4.21) at ``points`` (n × d)."""
        if self.hyper is None:
            raise SearchError("the posterior exists once the initial design has been evaluated")
        m0, sf2, _ = self.hyper
        Ainv, alpha, _ = self._fit()
        P = np.atleast_2d(np.asarray(points, float))
        k = BK.kernel_matrix(P, self.X, sf2, self.inv_l2)
        return m0 + k @ alpha, np.maximum(sf2 - np.einsum("ij,jk,ik->i", k, Ainv, k), 0.0)

    def acquisition(self, points):
        """f_acqn (4.41) (or (4.38) if preliminary) at ``points`` for the current data."""
        m0, sf2, _ = self.hyper
        Ainv, alpha, mu = self._fit()
        P = np.ascontiguousarray(np.atleast_2d(np.asarray(points, float)))
        return BK.acquisition_batch(
            P,
            self.X,
            Ainv,
            alpha,
            m0,
            sf2,
            self.inv_l2,
            float(np.min(mu)),
            float(self.remaining),
            not self.opts["preliminary"],
        )

    def best(self):
        if self.hyper is None:
            i = int(np.argmin(self.Psi))
            return self.X[i].copy(), float(self.Psi[i])
        _, _, mu = self._fit()
        i = int(np.argmin(mu))
        return self.X[i].copy(), float(mu[i])

    @property
    def n_stored(self) -> int:
        return len(self.Psi)

    def _get_internal(self):
        return {
            "X": encode_array(self.X),
            "Psi": encode_array(self.Psi),
            "Sig": encode_array(self.Sig),
            "hyper": None if self.hyper is None else list(self.hyper),
            "init_costs": list(self.init_costs),
            "L": encode_array(self.L),
            "D": encode_array(self.D),
            "best": encode_array(self.best_point),
            "lb": encode_array(self.lb),
            "ub": encode_array(self.ub),
        }

    def _set_internal(self, d):
        self.X = decode_array(d["X"]).reshape(-1, self.dim)
        self.Psi, self.Sig = decode_array(d["Psi"]), decode_array(d["Sig"])
        self.hyper = None if d["hyper"] is None else tuple(float(v) for v in d["hyper"])
        self.init_costs = [float(v) for v in d["init_costs"]]
        self.L, self.D, self.best_point = decode_array(d["L"]), decode_array(d["D"]), decode_array(d["best"])
        self.lb, self.ub = decode_array(d["lb"]), decode_array(d["ub"])
