"""Generalized Preisach model of the core: the hysteresis of the reference model RAM-GP.

The thesis compares RAM-FK and RAM-JA against the generalized-Preisach reluctance actuator model of
its reference [42] (Section 2.5), whose equations are not in the text. This module rebuilds a
generalized Preisach core model from the literature; the choices are documented in
``docs/ram-gp.md``:

* **Preisach distribution**: a factorized Lorentzian (Bertotti's form)

  μ(α, β) = K f(α) g(β),  f(α) = 1 / (1 + ((α − H_c)/σ)²),  g(β) = 1 / (1 + ((β + H_c)/σ)²),

  on the half plane α ≥ β of relay thresholds (α: switch-up field, β: switch-down field), with K
  fixed by the saturation magnetization M_s = ∬_{α≥β} μ (one quadrature at set-up). A factorized
  Gaussian, f = exp(−((α − H_c)/σ)²/2) and g likewise, is the other choice
  (``distribution="gaussian"``, antiderivatives with erf): not RAM-GP, but a core that none of the
  fitted models contains, for the model comparison (:data:`VALVE_GAUSSIAN_CORE`). The third choice,
  ``distribution="coercive-interaction"``, does not factorize in α and β (a Lorentzian in the coercive
  field (α − β)/2 times a Gaussian in the interaction field (α + β)/2); its branch integrals are
  evaluated by quadrature at every evaluation (:func:`coercive_interaction_inner`), the per-step
  cost the thesis names for its GPM (:data:`VALVE_COERCIVE_INTERACTION`).
* **Closed-form branch integrals**: along an ascending branch that started at the reversal minimum
  β_r, the irreversible susceptibility is dM_irr/dH_e = 2 ∫_{β_r}^{H_e} μ(H_e, b) db
  = 2 K f(H_e) (G(H_e) − G(β_r)); along a descending branch from the maximum α_r it is
  2 K g(H_e) (F(α_r) − F(H_e)), with the antiderivatives F(a) = σ atan((a − H_c)/σ),
  G(b) = σ atan((b + H_c)/σ). The demagnetized (virgin) state is the anti-diagonal α = −β, for which
  the reference is the mirror field −H_e.
* **Reversible component** M_rev (2/π) atan(H_e/H_rev) and a **mean-field (moving) feedback**
  H_e = H + α_mf M (the "generalized" part); with them χ = dM/dH = χ_e / (1 − α_mf χ_e).
* **Memory**: a stack of reversal points of H_e with the wiping-out property (kept by the compiled
  integrator :mod:`softlanding.sim.kernel`; the direction of magnetization and the stack are the
  discrete state of the hybrid automaton).
* **Explicit dynamics** through the incremental permeability μ_inc = μ0 (1 + χ): with the states φ
  and F_c = H l_c, Ḟ_c = l_c φ̇ / (A_c μ_inc), the same structure as RAM-JA's (2.53), so no model
  inversion is needed.

The compiled functions (``njit``) are the kernel building blocks; :class:`PreisachParameters` is the
validated user-facing parameter object, and :class:`HysteronGrid` is an independent discrete
relay implementation used as a second algorithm in the tests.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np
from numba import njit

from ..errors import ParameterError
from .constants import MU0

# layout of the compiled GP parameter vector (see :meth:`PreisachParameters.pack`)
G_K, G_HC, G_SIGMA, G_MREV, G_HREV, G_ALPHA, G_LC, G_AC, G_SHAPE, G_SIGU = range(10)
N_GP = 10

#: codes of the Preisach density's shape in the compiled vector (``G_SHAPE``)
SHAPE_LORENTZIAN, SHAPE_GAUSSIAN, SHAPE_COERCIVE_INTERACTION = 0.0, 1.0, 2.0
DISTRIBUTIONS = {
    "lorentzian": SHAPE_LORENTZIAN,
    "gaussian": SHAPE_GAUSSIAN,
    "coercive-interaction": SHAPE_COERCIVE_INTERACTION,
}
#: composite Gauss-Legendre rule of the coercive-interaction branch integral: 4 nodes per panel,
#: panels no wider than a quarter of the narrower width, the interaction factor cut at 9 σ_u
_GL_X1, _GL_X2 = 0.3399810435848563, 0.8611363115940526
_GL_W1, _GL_W2 = 0.6521451548625461, 0.3478548451374538
_CI_PANEL_FRACTION = 0.25
_CI_CUT = 9.0
_CI_MAX_PANELS = 1500  # reached at σ_u = 20 σ, the largest ratio PreisachParameters accepts
_SQRT_HALF = math.sqrt(0.5)
_SQRT_HALF_PI = math.sqrt(0.5 * math.pi)

_TWO_OVER_PI = 2.0 / math.pi


# ----------------------------------------------------------------------------- compiled kernels
@njit(cache=True, error_model="numpy")
def _profile(x, shape):
    """Unit profile of the factorized density in the scaled variable x: 1/(1 + x²) (Lorentzian,
    ``shape`` 0) or exp(−x²/2) (Gaussian, ``shape`` 1). Written once: ``_profile.py_func`` evaluates
    it with numpy on arrays (:meth:`PreisachParameters.density`)."""
    if shape == SHAPE_GAUSSIAN:
        return np.exp(-0.5 * x * x)
    return 1.0 / (1.0 + x * x)


@njit(cache=True, error_model="numpy")
def _primitive(x, shape):
    """Antiderivative of :func:`_profile` in x: atan(x) or √(π/2) erf(x/√2)."""
    if shape == SHAPE_GAUSSIAN:
        return _SQRT_HALF_PI * math.erf(x * _SQRT_HALF)
    return math.atan(x)


@njit(cache=True, error_model="numpy", inline="always")
def _coercive_interaction_profile(scale, x, y):
    """``scale`` times the unit coercive-interaction density, exp(−y²/2) / (1 + x²), in the scaled
    coercive field x = (h_c − H_c)/σ and interaction field y = h_u/σ_u. Written once: the quadrature
    of :func:`coercive_interaction_inner` and, through ``py_func`` with numpy arrays,
    :meth:`PreisachParameters.density`."""
    return scale * np.exp(-0.5 * y * y) / (1.0 + x * x)


@njit(cache=True, error_model="numpy")
def coercive_interaction_inner(He, length, direction, Hc, sigma, sigma_u):
    """∫ μ̂ along the switching line of the coercive-interaction density (no closed form).

    μ̂(α, β) = f_c(h_c) g_u(h_u) with h_c = (α − β)/2 ≥ 0, h_u = (α + β)/2,
    f_c = 1/(1 + ((h_c − H_c)/σ)²) and g_u = exp(−h_u²/(2 σ_u²)). On an ascending branch the relays
    switching at α = H_e have β from the last minimum up to H_e, i.e. h_c ∈ [0, ``length``] with
    h_u = H_e − h_c, and dβ = 2 dh_c; on a descending one h_u = H_e + h_c. Composite 4-point
    Gauss-Legendre over a fixed number of panels, each at most a quarter of min(σ, σ_u) wide, on the
    range where g_u > e^(−40.5).
    """
    if length <= 0.0:
        return 0.0
    # g_u(H_e ∓ h) is non-negligible for |H_e ∓ h| < 9 σ_u only
    if direction > 0.0:
        lo, hi = He - _CI_CUT * sigma_u, He + _CI_CUT * sigma_u
    else:
        lo, hi = -He - _CI_CUT * sigma_u, -He + _CI_CUT * sigma_u
    lo = max(lo, 0.0)
    hi = min(hi, length)
    if hi <= lo:
        return 0.0
    # a fixed number of panels over the (clipped) range keeps χ smooth in H_e for the step control
    n = int(math.ceil(2.0 * _CI_CUT * sigma_u / (_CI_PANEL_FRACTION * min(sigma, sigma_u))))
    n = max(1, min(n, _CI_MAX_PANELS))
    h = (hi - lo) / n
    total = 0.0
    sign = -1.0 if direction > 0.0 else 1.0  # h_u = H_e ∓ h_c
    for k in range(n):
        mid = lo + (k + 0.5) * h
        for node, weight in ((-_GL_X2, _GL_W2), (-_GL_X1, _GL_W1), (_GL_X1, _GL_W1), (_GL_X2, _GL_W2)):
            hc = mid + 0.5 * h * node
            x = (hc - Hc) / sigma
            y = (He + sign * hc) / sigma_u
            total += _coercive_interaction_profile(weight, x, y)
    return h * total  # (h/2) Σ w f per panel, times dβ = 2 dh_c


@njit(cache=True, error_model="numpy")
def branch_susceptibility(He, direction, ref, virgin, K, Hc, sigma, shape=0.0, sigma_u=1.0):
    """Irreversible susceptibility dM_irr/dH_e on the current branch (closed form).

    Parameters
    ----------
    He : float
        Effective field H_e = H + α_mf M [A/m].
    direction : float
        +1 on an ascending branch, −1 on a descending one.
    ref : float
        The branch's last reversal point: a minimum β_r (ascending) or maximum α_r (descending) [A/m].
    virgin : bool
        No reversal in memory: the demagnetized state, whose staircase is α = −β (ref = −H_e).
    K, Hc, sigma : float
        Density amplitude [A/m per (A/m)²], centre H_c [A/m], width σ [A/m].
    shape : float
        0 for the factorized Lorentzian, 1 for the factorized Gaussian, 2 for the coercive-interaction
        density (``SHAPE_*``; the last by quadrature, :func:`coercive_interaction_inner`).
    sigma_u : float
        Interaction-field width σ_u [A/m] of the coercive-interaction density (unused otherwise).
    """
    if shape == SHAPE_COERCIVE_INTERACTION:
        if direction > 0.0:
            length = 0.5 * (He - (-abs(He) if virgin else ref))
        else:
            length = 0.5 * ((abs(He) if virgin else ref) - He)
        chi = 2.0 * K * coercive_interaction_inner(He, length, direction, Hc, sigma, sigma_u)
        return chi if chi > 0.0 else 0.0
    if direction > 0.0:
        b0 = -abs(He) if virgin else ref
        inner = _primitive((He + Hc) / sigma, shape) - _primitive((b0 + Hc) / sigma, shape)
        chi = 2.0 * K * sigma * inner * _profile((He - Hc) / sigma, shape)
    else:
        a0 = abs(He) if virgin else ref
        inner = _primitive((a0 - Hc) / sigma, shape) - _primitive((He - Hc) / sigma, shape)
        chi = 2.0 * K * sigma * inner * _profile((He + Hc) / sigma, shape)
    return chi if chi > 0.0 else 0.0


@njit(cache=True, error_model="numpy")
def reversible_susceptibility(He, M_rev, H_rev):
    """dM_rev/dH_e of the reversible part M_rev (2/π) atan(H_e/H_rev)."""
    if M_rev == 0.0:
        return 0.0
    return M_rev * _TWO_OVER_PI * H_rev / (H_rev * H_rev + He * He)


@njit(cache=True, error_model="numpy")
def reversible_magnetization(He, M_rev, H_rev):
    """Reversible magnetization M_rev (2/π) atan(H_e/H_rev) [A/m]."""
    if M_rev == 0.0:
        return 0.0
    return M_rev * _TWO_OVER_PI * math.atan(He / H_rev)


@njit(cache=True, error_model="numpy")
def gp_state(phi, F_c, gp):
    """(H, M, H_e) of the core from the states φ [Wb] and F_c [A]: H = F_c/l_c,
    M = φ/(μ0 A_c) − H (as (2.54)), H_e = H + α_mf M."""
    H = F_c / gp[G_LC]
    M = phi / (MU0 * gp[G_AC]) - H
    return H, M, H + gp[G_ALPHA] * M


@njit(cache=True, error_model="numpy")
def gp_susceptibility(He, direction, ref, virgin, gp):
    """Differential susceptibility χ = dM/dH = χ_e / (1 − α_mf χ_e), χ_e = dM/dH_e."""
    chi_e = branch_susceptibility(
        He, direction, ref, virgin, gp[G_K], gp[G_HC], gp[G_SIGMA], gp[G_SHAPE], gp[G_SIGU]
    ) + reversible_susceptibility(He, gp[G_MREV], gp[G_HREV])
    return chi_e / (1.0 - gp[G_ALPHA] * chi_e)


@njit(cache=True, error_model="numpy")
def gp_core_mmf_rate(phi, F_c, direction, ref, virgin, gp):
    """dF_c/dφ [1/H] of the RAM-GP core, so that Ḟ_c = (dF_c/dφ) φ̇ (explicit, no inversion).

    B = φ/A_c, dB/dH = μ_inc = μ0 (1 + χ) and F_c = H l_c give dF_c/dφ = l_c / (A_c μ0 (1 + χ)).
    """
    H, M, He = gp_state(phi, F_c, gp)
    chi = gp_susceptibility(He, direction, ref, virgin, gp)
    return gp[G_LC] / (gp[G_AC] * MU0 * (1.0 + chi))


# ----------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class PreisachParameters:
    """Validated parameters of the generalized Preisach core (SI units).

    Attributes
    ----------
    M_s : float
        Saturation magnetization of the irreversible (Preisach) part [A/m].
    H_c : float
        Centre of the Lorentzian, ≈ the coercive field [A/m].
    sigma : float
        Width of the Lorentzian [A/m].
    M_rev : float
        Saturation magnetization of the reversible part [A/m] (0 for none).
    H_rev : float
        Field scale of the reversible part [A/m].
    alpha : float
        Mean-field coupling α_mf [-] of H_e = H + α_mf M (0 for the classical model).
    name : str
        Label.
    distribution : {"lorentzian", "gaussian", "coercive-interaction"}
        Shape of the density: RAM-GP's factorized Lorentzian 1/(1 + x²) (the default), or a factorized
        Gaussian exp(−x²/2), in x = (α − H_c)/σ and (β + H_c)/σ. The Gaussian core is not a RAM-GP: it
        stands in for a measured core that none of the fitted models contains (docs/ram-gp.md).
        ``"coercive-interaction"`` is the non-factorized density of the coercive field
        h_c = (α − β)/2 and the interaction field h_u = (α + β)/2, a Lorentzian of centre H_c and width
        σ in h_c times a Gaussian of width σ_u in h_u; its branch integrals have no closed form and
        are evaluated by quadrature at every evaluation of the dynamics, as a general generalized
        Preisach model must (thesis Section 2.1: "it requires numerical integration in each time step").
    sigma_interaction : float, optional
        σ_u [A/m] of the coercive-interaction density (default: ``sigma``); ignored by the others.
    """

    M_s: float
    H_c: float
    sigma: float
    M_rev: float = 0.0
    H_rev: float = 100.0
    alpha: float = 0.0
    name: str = "preisach"
    distribution: str = "lorentzian"
    sigma_interaction: float | None = None

    FIELDS = ("M_s", "H_c", "sigma", "M_rev", "H_rev", "alpha")
    UNITS = {"M_s": "A/m", "H_c": "A/m", "sigma": "A/m", "M_rev": "A/m", "H_rev": "A/m", "alpha": "-"}

    def __post_init__(self):
        if self.distribution not in DISTRIBUTIONS:
            raise ParameterError(
                f"Preisach distribution = {self.distribution!r} is not known; use one of "
                f"{', '.join(repr(d) for d in DISTRIBUTIONS)}"
            )
        for f in self.FIELDS:
            v = getattr(self, f)
            if not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(float(v)):
                raise ParameterError(f"Preisach parameter {f} = {v!r} must be a finite number [{self.UNITS[f]}]")
        su = self.sigma_interaction
        if su is not None and (
            not isinstance(su, (int, float, np.floating, np.integer)) or not math.isfinite(float(su)) or su <= 0
        ):
            raise ParameterError(
                f"Preisach parameter sigma_interaction = {su!r} A/m must be a positive number (or None for sigma)"
            )
        if su is not None and self.distribution == "coercive-interaction" and su > 20.0 * self.sigma:
            raise ParameterError(
                f"Preisach parameter sigma_interaction = {su!r} A/m is more than 20 times sigma = "
                f"{self.sigma!r} A/m: the branch quadrature cannot resolve the coercive factor; "
                "widen sigma or narrow sigma_interaction"
            )
        if self.M_s <= 0:
            raise ParameterError(f"Preisach parameter M_s = {self.M_s!r} A/m must be positive")
        if self.H_c < 0:
            raise ParameterError(f"Preisach parameter H_c = {self.H_c!r} A/m must be >= 0")
        if self.sigma <= 0:
            raise ParameterError(f"Preisach parameter sigma = {self.sigma!r} A/m must be positive")
        if self.M_rev < 0:
            raise ParameterError(f"Preisach parameter M_rev = {self.M_rev!r} A/m must be >= 0")
        if self.H_rev <= 0:
            raise ParameterError(f"Preisach parameter H_rev = {self.H_rev!r} A/m must be positive")
        if self.alpha < 0:
            raise ParameterError(f"Preisach parameter alpha = {self.alpha!r} must be >= 0")
        if self.alpha * self.max_susceptibility() >= 0.95:
            raise ParameterError(
                f"Preisach parameter alpha = {self.alpha:g} is too large: alpha times the largest "
                f"susceptibility ({self.max_susceptibility():.4g}) must stay below 0.95, or the mean-field "
                "feedback makes dM/dH infinite; lower alpha or widen sigma"
            )

    # ------------------------------------------------------------------ derived
    @property
    def amplitude(self) -> float:
        """K of μ = K f g such that ∬_{α≥β} μ = M_s [A/m / (A/m)²]."""
        return self.M_s / _unit_mass(self.H_c, self.sigma, self.distribution, self.interaction_width)

    @property
    def interaction_width(self) -> float:
        """σ_u [A/m] of the coercive-interaction density (``sigma_interaction`` or ``sigma``)."""
        return float(self.sigma if self.sigma_interaction is None else self.sigma_interaction)

    @property
    def shape(self) -> float:
        """Code of :attr:`distribution` in the compiled vector (``SHAPE_*``)."""
        return DISTRIBUTIONS[self.distribution]

    def density(self, alpha, beta):
        """Preisach density μ(α, β) [A/m per (A/m)²] on α ≥ β (array in, array out): K f(α) g(β), or
        K f_c(h_c) g_u(h_u) for the coercive-interaction density."""
        if self.distribution == "coercive-interaction":
            hc = 0.5 * (np.asarray(alpha, dtype=float) - np.asarray(beta, dtype=float))
            hu = 0.5 * (np.asarray(alpha, dtype=float) + np.asarray(beta, dtype=float))
            x = (hc - self.H_c) / self.sigma
            y = hu / self.interaction_width
            return _coercive_interaction_profile.py_func(self.amplitude, x, y)
        a = (np.asarray(alpha, dtype=float) - self.H_c) / self.sigma
        b = (np.asarray(beta, dtype=float) + self.H_c) / self.sigma
        return self.amplitude * _profile.py_func(a, self.shape) * _profile.py_func(b, self.shape)

    def max_susceptibility(self) -> float:
        """Upper bound of χ_e = dM/dH_e (2 K σ times the range of the primitive, π or √(2π), plus the
        reversible slope at 0; for the coercive-interaction density 2 K times 2 ∫_0^∞ f_c)."""
        if self.distribution == "coercive-interaction":
            return (
                2.0 * self.amplitude * _coercive_line_mass(self.H_c, self.sigma)
                + self.M_rev * _TWO_OVER_PI / self.H_rev
            )
        span = math.pi if self.distribution == "lorentzian" else math.sqrt(2.0 * math.pi)
        return 2.0 * self.amplitude * self.sigma * span + self.M_rev * _TWO_OVER_PI / self.H_rev

    def pack(self, l_c: float, A_c: float) -> np.ndarray:
        """Vector for the compiled kernels (indices ``G_*``), with the core length and area."""
        if not (l_c and l_c > 0 and A_c and A_c > 0):
            raise ParameterError(
                f"RAM-GP needs the core length l_c > 0 [m] and area A_c > 0 [m^2] of the "
                f"actuator (got l_c = {l_c!r}, A_c = {A_c!r})"
            )
        out = np.zeros(N_GP)
        out[G_K] = self.amplitude
        out[G_HC] = self.H_c
        out[G_SIGMA] = self.sigma
        out[G_MREV] = self.M_rev
        out[G_HREV] = self.H_rev
        out[G_ALPHA] = self.alpha
        out[G_LC] = l_c
        out[G_AC] = A_c
        out[G_SHAPE] = self.shape
        out[G_SIGU] = self.interaction_width
        return out

    def as_dict(self) -> dict:
        return {k: v if k in ("name", "distribution") or v is None else float(v) for k, v in asdict(self).items()}

    def with_overrides(self, **kw) -> PreisachParameters:
        unknown = set(kw) - set(self.FIELDS) - {"name", "distribution", "sigma_interaction"}
        if unknown:
            raise ParameterError(f"unknown Preisach parameter(s) {sorted(unknown)}; allowed: {', '.join(self.FIELDS)}")
        return replace(self, **kw)

    # ------------------------------------------------------------------ reference evaluations
    def everett(self, alpha: float, beta: float) -> float:
        """Everett integral E(α, β) = ∬_{β ≤ b ≤ a ≤ α} μ(a, b) [A/m] (one quadrature of the closed-form
        inner integral)."""
        from scipy.integrate import quad

        if alpha <= beta:
            return 0.0
        if self.distribution == "coercive-interaction":
            from scipy.integrate import dblquad

            val, _ = dblquad(
                lambda b, a: float(self.density(a, b)),
                beta,
                alpha,
                lambda a: beta,
                lambda a: a,
                epsabs=0.0,
                epsrel=1e-10,
            )
            return val
        Hc, s, shape = self.H_c, self.sigma, self.shape
        Gb = s * _primitive((beta + Hc) / s, shape)
        # break points at the peaks of f and g so that narrow densities are not stepped over
        peaks = sorted({x for x in (Hc - 3 * s, Hc, Hc + 3 * s, -Hc) if beta < x < alpha}) or None
        val, _ = quad(
            lambda a: (s * _primitive((a + Hc) / s, shape) - Gb) * _profile((a - Hc) / s, shape),
            beta,
            alpha,
            limit=400,
            epsabs=0.0,
            epsrel=1e-11,
            points=peaks,
        )
        return self.amplitude * val

    def major_loop(self, H_max: float, n: int = 200) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ascending and descending branches M(H) [A/m] of the symmetric loop between ±H_max, for
        α_mf = 0 (the Everett-function formulas M = −M_s' + 2E(H, −H_max) on the ascending branch);
        returns (H, M_ascending, M_descending). Used for plots and checks."""
        if self.alpha != 0.0:
            raise ParameterError("major_loop evaluates the classical model: set alpha = 0")
        H = np.linspace(-H_max, H_max, n)
        E_full = self.everett(H_max, -H_max)
        up = np.array([-E_full + 2.0 * self.everett(h, -H_max) for h in H])
        down = -up[::-1]
        rev = np.array([reversible_magnetization(h, self.M_rev, self.H_rev) for h in H])
        return H, up + rev, down + rev


def _coercive_line_mass(Hc: float, sigma: float) -> float:
    """2 ∫_0^∞ f_c(h_c) dh_c = 2 σ (π/2 + atan(H_c/σ)) of the unit coercive factor
    f_c = 1/(1 + ((h_c − H_c)/σ)²) [A/m]."""
    return 2.0 * sigma * (0.5 * math.pi + math.atan(Hc / sigma))


def _unit_mass(Hc: float, sigma: float, distribution: str = "lorentzian", sigma_u: float = 1.0) -> float:
    """∬_{α≥β} f(α) g(β) dα dβ of the unit-amplitude density (one quadrature of the closed-form inner
    integral ∫ f(a) (G(a) − G(−∞)) da over the real line, in the scaled variable x = (a − H_c)/σ).
    The coercive-interaction density separates in (h_c, h_u), dα dβ = 2 dh_c dh_u:
    2 σ (π/2 + atan(H_c/σ)) σ_u √(2π)."""
    from scipy.integrate import quad

    if distribution == "coercive-interaction":
        return _coercive_line_mass(Hc, sigma) * sigma_u * math.sqrt(2.0 * math.pi)

    s = sigma
    shape = DISTRIBUTIONS[distribution]
    low = _primitive(-np.inf, shape)
    val, _ = quad(
        lambda x: (_primitive(x + 2.0 * Hc / s, shape) - low) * _profile(x, shape),
        -np.inf,
        np.inf,
        limit=400,
        epsabs=0.0,
        epsrel=1e-12,
    )
    return s * s * val


#: Names of the module's Preisach parameter sets, built on first use (:func:`_presets`): their
#: validation evaluates the density (quadrature), which importing the simulator should not pay.
_PRESET_NAMES = {
    "VALVE_PREISACH": "synthetic-valve",
    "VALVE_GAUSSIAN_CORE": "synthetic-valve-gaussian",
    "VALVE_COERCIVE_INTERACTION": "synthetic-valve-coercive-interaction",
}
_PRESET_CACHE: dict = {}


def _presets() -> dict:
    """The named Preisach parameter sets (``PRESETS``), built once."""
    if _PRESET_CACHE:
        return _PRESET_CACHE
    # Synthetic "true" core of the Chapter 2 valve used to generate RAM-GP records: the RAM-GP closest to
    # the thesis' identified core, i.e. fitted (:func:`softlanding.thesis.chapter2.derive_valve_preisach`,
    # bounded multi-start least squares (2.98)-(2.100), all six parameters, the mean-field coupling α_mf
    # included) to a record of the full Section 2.5.2 protocol simulated with RAM-JA and Table 2.4b (the
    # ``thesis-table-2.2`` valve), values rounded to four digits. The thesis fitted both models to the same
    # measured core; with no measured core the RAM-JA of Table 2.4b stands in for it (docs/ram-gp.md). An
    # input of the synthetic world.
    valve = PreisachParameters(
        M_s=4.985e5, H_c=220.5, sigma=441.8, M_rev=7.179e5, H_rev=1326.0, alpha=4.456e-4, name="synthetic-valve"
    )

    # A core that none of the fitted models contains: a Preisach core with a factorized *Gaussian*
    # density, obtained the same way as :data:`VALVE_PREISACH` (``derive_valve_preisach(distribution=
    # "gaussian")``, values rounded to four digits). Records made with it stand in for a measured core in
    # the model comparison (``compare_models(preisach="synthetic-valve-gaussian")``): RAM-GP's
    # Lorentzian refit no longer contains the truth. An input of the synthetic world.
    gaussian = PreisachParameters(
        M_s=3.030e5,
        H_c=33.99,
        sigma=832.7,
        M_rev=9.520e5,
        H_rev=2121.0,
        alpha=1.113e-3,
        name="synthetic-valve-gaussian",
        distribution="gaussian",
    )

    # RAM-GP with a density whose branch integrals need quadrature: the coercive-interaction density
    # (Lorentzian in h_c = (α − β)/2, Gaussian in h_u = (α + β)/2, σ_u = σ), fitted the same way as
    # :data:`VALVE_PREISACH` (``derive_valve_preisach(distribution="coercive-interaction")``, values
    # rounded to four digits). The thesis' GPM "requires numerical integration in each time step"; this
    # core times that cost (``four_pulse_timing``). An input of the synthetic world.
    coercive = PreisachParameters(
        M_s=4.088e5,
        H_c=193.0,
        sigma=343.9,
        M_rev=7.897e5,
        H_rev=1520.0,
        alpha=5.103e-4,
        name="synthetic-valve-coercive-interaction",
        distribution="coercive-interaction",
    )
    for p in (valve, gaussian, coercive):
        _PRESET_CACHE[p.name] = p
    return _PRESET_CACHE


def __getattr__(name: str):
    """``VALVE_PREISACH``, ``VALVE_GAUSSIAN_CORE``, ``VALVE_COERCIVE_INTERACTION`` and ``PRESETS``,
    built on first access."""
    if name == "PRESETS":
        return _presets()
    if name in _PRESET_NAMES:
        return _presets()[_PRESET_NAMES[name]]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def preisach_preset(name: str = "synthetic-valve") -> PreisachParameters:
    """The named Preisach parameter set: ``"synthetic-valve"`` (:data:`VALVE_PREISACH`, RAM-GP's
    Lorentzian), ``"synthetic-valve-gaussian"`` (:data:`VALVE_GAUSSIAN_CORE`) or
    ``"synthetic-valve-coercive-interaction"`` (:data:`VALVE_COERCIVE_INTERACTION`)."""
    presets = _presets()
    if name not in presets:
        raise ParameterError(f"unknown Preisach preset {name!r}; available: {', '.join(map(repr, presets))}")
    return presets[name]


# ----------------------------------------------------------------------------- second algorithm
class HysteronGrid:
    """Discrete Preisach model: a grid of relay hysterons (an independent check of the kernel).

    The half plane α ≥ β within ±H_max is split into ``n × n`` cells; each cell is one relay with
    weight μ(α, β) × cell area, starting from the demagnetized state (up iff α < −β). Relays outside
    the grid never switch while |H_e| < H_max, so changes of M are exact up to the grid resolution.
    """

    def __init__(self, params: PreisachParameters, H_max: float, n: int = 600):
        h = 2.0 * H_max / n
        c = -H_max + h * (np.arange(n) + 0.5)
        A, B = np.meshgrid(c, c, indexing="ij")
        mask = A >= B
        w = params.density(A, B)
        self.alpha = A[mask]
        self.beta = B[mask]
        self.weight = w[mask] * h * h
        # demagnetized state; cells on the anti-diagonal split evenly
        s = np.where(self.alpha < -self.beta, 1.0, -1.0)
        s[np.isclose(self.alpha, -self.beta)] = 0.0
        self.state = s
        self.params = params
        self.H_max = H_max
        self._M0 = float(np.sum(self.weight * self.state))

    def apply(self, He: float) -> float:
        """Move the input to ``He`` (monotonically from the previous value) and return M_irr − M_irr(demag)."""
        if abs(He) >= self.H_max:
            raise ParameterError(f"H_e = {He:g} A/m is outside the hysteron grid (±{self.H_max:g} A/m)")
        self.state[self.alpha <= He] = 1.0
        self.state[self.beta >= He] = -1.0
        return float(np.sum(self.weight * self.state)) - self._M0

    def magnetization(self, He: float) -> float:
        """Total M = (M_irr − M_irr(demag)) + M_rev(H_e) after moving to ``He``."""
        return self.apply(He) + float(reversible_magnetization(He, self.params.M_rev, self.params.H_rev))
