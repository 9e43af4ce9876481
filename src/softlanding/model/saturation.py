"""Core saturation after Fröhlich-Kennelly, (2.34)-(2.38).

The core magnetomotive force of RAM-FK is F_c(φ) = R_c(φ) φ with R_c(φ) = R_c0 / (1 − |φ|/φ_sat)
(2.37). It is odd in φ and diverges at |φ| = φ_sat. Inside numerical integrators a trial stage may
step past φ_sat; the denominator is then floored at 1e-12 so that the value is huge (and the step
is rejected by the error control) instead of changing sign.

The denominator 1 − |φ|/φ_sat is written once, in :func:`saturation_margin_inv` (from 1/φ_sat,
which the compiled integrator precomputes); the scalar
functions are compiled with numba (also callable from Python with floats) and
:func:`core_reluctance_fk_array` evaluates the same source with numpy on arrays. The reduced
model's core term R_c0#/(1 − |λ|/λ_sat) (Table 2.1(a), (6.40)) is the same law in λ = N φ: pass
the reduced constants.
"""

import math

import numpy as np
from numba import njit

_FLOOR = 1e-12


@njit(cache=True, error_model="numpy", inline="always")
def saturation_margin_inv(phi, inv_phi_sat):
    """Denominator 1 − |φ|/φ_sat of (2.37) [-] from 1/φ_sat, the single written form.

    1 at zero flux, 0 at saturation, negative beyond. numba compiles it into its callers
    (``inline="always"``, so a caller's compiler flags apply and no separate overload is kept);
    ``saturation_margin_inv.py_func`` runs it with numpy on arrays. The compiled integrator passes
    1/φ_sat precomputed once per run; the other callers go through :func:`saturation_margin`.
    """
    return 1.0 - np.abs(phi) * inv_phi_sat


@njit(cache=True, error_model="numpy", inline="always")
def saturation_margin(phi, phi_sat):
    """Denominator 1 − |φ|/φ_sat of (2.37) [-] (:func:`saturation_margin_inv` with 1/φ_sat)."""
    return saturation_margin_inv(phi, 1.0 / phi_sat)


def _margin_array(phi, phi_sat):
    """:func:`saturation_margin` on an array (the same source evaluated with numpy)."""
    return saturation_margin_inv.py_func(phi, 1.0 / phi_sat)


@njit(cache=True, error_model="numpy", inline="always")
def _floored_margin_inv(phi, inv_phi_sat):
    """:func:`saturation_margin_inv` floored at 1e-12 (the integrator guard of the module docstring)."""
    d = saturation_margin_inv(phi, inv_phi_sat)
    if d < _FLOOR:
        d = _FLOOR
    return d


@njit(cache=True, error_model="numpy", inline="always")
def _floored_margin(phi, phi_sat):
    """:func:`saturation_margin` floored at 1e-12 (the integrator guard of the module docstring)."""
    return _floored_margin_inv(phi, 1.0 / phi_sat)


@njit(cache=True, error_model="numpy")
def core_mmf_fk(phi, R_c0, phi_sat):
    """Core magnetomotive force F_c(φ) = R_c0 φ / (1 − |φ|/φ_sat) [A], (2.37)."""
    return R_c0 * phi / _floored_margin(phi, phi_sat)


@njit(cache=True, error_model="numpy")
def core_mmf_fk_dphi(phi, R_c0, phi_sat):
    """Differential core reluctance dF_c/dφ = R_c0 / (1 − |φ|/φ_sat)² [1/H], from (2.37)."""
    d = _floored_margin(phi, phi_sat)
    return R_c0 / (d * d)


@njit(cache=True, error_model="numpy")
def core_energy_fk(phi, R_c0, phi_sat):
    """Magnetic energy stored in the saturable core, W_c(φ) = ∫₀^φ F_c dφ [J].

    From (2.37), with u = |φ|/φ_sat: W_c = R_c0 φ_sat² (−u − ln(1 − u)); a series is used for
    u < 1e-4 to avoid cancellation.
    """
    u = abs(phi) / phi_sat
    if u >= 1.0:
        return math.inf
    if u < 1e-4:
        w = u * u * (0.5 + u * (1.0 / 3.0 + u * 0.25))
    else:
        w = -u - math.log1p(-u)
    return R_c0 * phi_sat * phi_sat * w


@njit(cache=True, error_model="numpy")
def flux_from_current_fk(current, turns, Rg, R_c0, phi_sat):
    """Magnetic flux φ [Wb] that carries `current` [A] through gap and core with no eddy currents.

    Solves (R_g + R_c0/(1 − |φ|/φ_sat)) φ = N ι, i.e. (2.12) with k_eddy = 0, for the root with
    |φ| < φ_sat. With x = N|ι| it is the smaller root of
    (R_g/φ_sat) φ² − (R_g + R_c0 + x/φ_sat) φ + x = 0, computed in the cancellation-free form.
    Also the steady state of (2.13) under a constant voltage V with ι = V/R.
    """
    x = turns * abs(current)
    if x == 0.0:
        return 0.0
    a = Rg / phi_sat
    bq = Rg + R_c0 + x / phi_sat
    disc = bq * bq - 4.0 * a * x
    if disc < 0.0:
        disc = 0.0
    phi = 2.0 * x / (bq + math.sqrt(disc))
    return phi if current > 0.0 else -phi


@njit(cache=True, error_model="numpy")
def core_reluctance_fk(phi, R_c0, phi_sat):
    """Core reluctance R_c(φ) = R_c0 / (1 − |φ|/φ_sat) [1/H], (2.37).

    The denominator is floored at 1e-12 as in :func:`core_mmf_fk` (a huge value instead of a sign
    change beyond saturation, for integrators).
    """
    return R_c0 / _floored_margin(phi, phi_sat)


def core_reluctance_fk_array(phi, R_c0, phi_sat):
    """Core reluctance R_c(φ) = R_c0 / (1 − |φ|/φ_sat) [1/H] of (2.37) on an array of fluxes.

    The numpy evaluation of the source of :func:`core_reluctance_fk`; where the core would be at or
    beyond saturation (|φ| ≥ φ_sat) there is no physical value and the result is +inf (no floor).

    Parameters
    ----------
    phi : array_like
        Magnetic flux [Wb] (or flux linkage λ [Wb] with the reduced constants).
    R_c0, phi_sat : float
        Core reluctance at zero flux [1/H] and saturation flux [Wb] (or R_c0#, λ_sat).
    """
    d = _margin_array(np.asarray(phi, dtype=float), phi_sat)
    inside = d > 0.0
    if np.all(inside):
        return R_c0 / d
    return np.where(inside, R_c0 / np.where(inside, d, 1.0), np.inf)


def core_mmf_fk_array(phi, R_c0, phi_sat, *, floored: bool = False):
    """Core magnetomotive force F_c(φ) = R_c0 φ / (1 − |φ|/φ_sat) [A] of (2.37) on an array of fluxes.

    The numpy evaluation of the source of :func:`core_mmf_fk`; ±inf (the sign of φ) at or beyond
    saturation, where there is no physical value (no floor). ``floored=True`` floors the denominator
    at 1e-12 as the integrator does: then the values are those of :func:`core_mmf_fk` element by
    element, bit for bit.
    """
    phi = np.asarray(phi, dtype=float)
    d = _margin_array(phi, phi_sat)
    if floored:
        return R_c0 * phi / np.where(d < _FLOOR, _FLOOR, d)
    inside = d > 0.0
    if np.all(inside):
        return R_c0 * phi / d
    return np.where(inside, R_c0 * phi / np.where(inside, d, 1.0), np.copysign(np.inf, phi))


@njit(cache=True, error_model="numpy", inline="always")
def core_mmf_fk_inline(phi, R_c0, inv_phi_sat):
    """F_c(φ) of (2.37) for compiled integrators, as :func:`core_mmf_fk` with 1/φ_sat precomputed;
    inlined into the compiled caller (numba ``inline="always"``)."""
    return R_c0 * phi / _floored_margin_inv(phi, inv_phi_sat)


@njit(cache=True, error_model="numpy", inline="always")
def core_mmf_fk_dphi_inline(phi, R_c0, inv_phi_sat):
    """dF_c/dφ of (2.37) for compiled integrators, as :func:`core_mmf_fk_dphi` with 1/φ_sat
    precomputed; inlined into the compiled caller (numba ``inline="always"``)."""
    d = _floored_margin_inv(phi, inv_phi_sat)
    return R_c0 / (d * d)
