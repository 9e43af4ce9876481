"""Inverse Jiles-Atherton hysteresis of the core, (2.39)-(2.54) and its reduced form (2.73)-(2.74).

Corrections of the thesis text applied (docs/thesis-corrections.md#c-2-50-product-rule,
docs/thesis-corrections.md#c-2-47-reversal-guard):

* (2.50) uses ``c dM_an/dB_e`` (product rule on (2.48)), not ``c M_an/B_e``.
* (2.47) is guarded with the usual δ switch: the irreversible susceptibility is
  ``max(δ (M_an − M_irr), 0) / (μ0 κ)`` with δ = sgn(Ḃ) (δ = +1 for Ḃ ≥ 0). Without it the
  differential susceptibility turns negative just after a field reversal.

The modified Langevin function (2.44)-(2.45) and its derivative are evaluated by their Taylor series
for |B_e/b| < 0.1, so the limits (2.46) (M_an → 0, dM_an/dB_e → M_sat/(3b)) hold to full precision.
"""

import math

from numba import njit

from .constants import MU0

_SERIES = 0.1


@njit(cache=True, error_model="numpy")
def langevin(x):
    """Langevin function L(x) = coth(x) − 1/x, with L(0) = 0, (2.44), (2.46)."""
    ax = abs(x)
    if ax < _SERIES:
        x2 = x * x
        # x/3 − x³/45 + 2x⁵/945 − x⁷/4725 + 2x⁹/93555
        return x * (1.0 / 3.0 + x2 * (-1.0 / 45.0 + x2 * (2.0 / 945.0 + x2 * (-1.0 / 4725.0 + x2 * (2.0 / 93555.0)))))
    if ax > 20.0:
        return math.copysign(1.0, x) - 1.0 / x
    return 1.0 / math.tanh(x) - 1.0 / x


@njit(cache=True, error_model="numpy")
def langevin_d1(x):
    """Derivative L'(x) = 1 − coth²(x) + 1/x² = 1/x² − 1/sinh²(x), with L'(0) = 1/3, (2.45)-(2.46)."""
    ax = abs(x)
    if ax < _SERIES:
        x2 = x * x
        # 1/3 − x²/15 + 2x⁴/189 − x⁶/675 + 2x⁸/10395
        return 1.0 / 3.0 + x2 * (-1.0 / 15.0 + x2 * (2.0 / 189.0 + x2 * (-1.0 / 675.0 + x2 * (2.0 / 10395.0))))
    if ax > 350.0:
        return 1.0 / (x * x)
    s = math.sinh(x)
    return 1.0 / (x * x) - 1.0 / (s * s)


@njit(cache=True, error_model="numpy", inline="always")
def _ja_slope(x, m, direction, m_sat, b, c, kappa, coupling):
    """The inverse Jiles-Atherton slope dm/dx, (2.42)-(2.51), written once for both variable sets.

    ``x`` is the driving quantity (B [T], or λ [Wb] in the reduced model), ``m`` the magnetization
    (M [A/m], or M_c# [A]) and ``coupling`` the factor of μ0 m in the effective quantity
    x_e = x − μ0 coupling m: 1 − α for (2.43), α# for (2.74a). The other parameters are those of
    the respective set.
    """
    xe = x - MU0 * coupling * m  # (2.43) / (2.74a)
    s = xe / b
    m_an = m_sat * langevin(s)  # (2.44) / (2.74b)
    dman = m_sat / b * langevin_d1(s)  # (2.45) / (2.74c)
    m_irr = (m - c * m_an) / (1.0 - c)  # from (2.48) / (2.74d)
    g = direction * (m_an - m_irr)
    dmirr = g / (MU0 * kappa) if g > 0.0 else 0.0  # (2.47) / (2.74e), guarded
    dm_dxe = (1.0 - c) * dmirr + c * dman  # (2.50) corrected / (2.74f)
    dx_dxe = 1.0 + MU0 * coupling * dm_dxe  # (2.51) / (2.74g)
    return dm_dxe / dx_dxe  # (2.49) / (2.74h)


@njit(cache=True, error_model="numpy")
def ja_dM_dB(B, M, direction, M_sat, b, c, kappa, alpha):
    """Differential susceptibility dM/dB of the inverse Jiles-Atherton model, (2.42)-(2.51).

    Parameters
    ----------
    B : float
        Flux density in the core [T].
    M : float
        Total magnetization [A/m].
    direction : float
        δ = +1.0 if Ḃ ≥ 0 else −1.0, (2.41).
    M_sat, b, c, kappa, alpha : float
        JA parameters: saturation magnetization [A/m], Langevin scale [T], reversibility [-],
        pinning κ [A/m], interdomain coupling α [-].

    Returns
    -------
    float
        dM/dB [A/(m T)], (2.49).
    """
    return _ja_slope(B, M, direction, M_sat, b, c, kappa, 1.0 - alpha)


@njit(cache=True, error_model="numpy")
def ja_core_mmf_rate(phi, F_c, direction, M_sat, b, c, kappa, alpha, l_c, A_c):
    """dF_c/dφ of the single-part RAM-JA core [1/H], so that Ḟ_c = (dF_c/dφ) φ̇, (2.52)-(2.54).

    With B = φ/A_c and M = φ/(μ0 A_c) − F_c/l_c (2.54),
    Ḟ_c = (1/μ0 − dM/dB) l_c Ḃ (2.53), hence dF_c/dφ = (1/μ0 − dM/dB) l_c / A_c.
    """
    B = phi / A_c
    M = B / MU0 - F_c / l_c
    return (1.0 / MU0 - ja_dM_dB(B, M, direction, M_sat, b, c, kappa, alpha)) * l_c / A_c


@njit(cache=True, error_model="numpy")
def ja_reduced_dMc_dlambda(lam, Mc, direction, M_sat_r, b_r, c, kappa_r, alpha_r):
    """dM_c#/dλ of the reduced RAM-JA, (2.74a)-(2.74h), with the (2.47) guard.

    Parameters are the reduced ones of Table 2.1(b): M_sat# [A], b# [Wb], c [-], κ# [A m]... in the
    units that follow from the map (κ# = N A_c κ [A m], b# = N A_c b [Wb], α# = N² A_c (1−α)/l_c [m]).
    """
    return _ja_slope(lam, Mc, direction, M_sat_r, b_r, c, kappa_r, alpha_r)
