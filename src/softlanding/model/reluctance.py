"""Gap reluctance of the air gaps, (2.26)-(2.33).

The total gap reluctance (2.30) is

    R_g(z) = R_g0 + dR_g0 z / D(z),     D(z) = 1 + k1 z ln(k2 / z),

with R_g0 [1/H] the position-independent gaps, dR_g0 [1/(H m)] the thesis' R'_g,0, k1 [1/m] and
k2 [m] the fringing constants (2.31). Floats in SI throughout.

The formula is written once, in :func:`_gap_terms` (plain arithmetic and ``np.log``). The
scalar functions below are that source compiled with numba (``njit``, also callable from Python
with floats; the logarithm is libm's); :func:`gap_reluctance_all_array` evaluates the same
source with numpy on arrays (numpy's logarithm, which can differ from libm's in the last bit).
"""

import math

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def _gap_terms(z, R_g0, dR_g0, k1, ln_k2):
    """(D, R_g, R_g', R_g'') at z > 0 from ln k2: the denominator, (2.30), (2.32) and its derivative.

    With L = ln(k2/z) = ln k2 − ln z (finite where k2/z would overflow, at subnormal z),
    D = 1 + k1 z L and D' = k1 (L − 1): R_g = R_g0 + dR_g0 z / D (2.30),
    R_g' = dR_g0 (1 + k1 z) / D² (2.32) and R_g'' = dR_g0 (k1 D − 2 (1 + k1 z) D') / D³, with 1/D
    formed once. The single written form of these expressions: numba compiles it into its callers
    (``inline="always"``: a caller's compiler flags apply, no separate overload is kept, and the
    terms a caller does not use are dropped), ``_gap_terms.py_func`` runs it with numpy on arrays.
    The compiled integrator passes ln k2 precomputed once per run.
    """
    k1z = k1 * z
    L = ln_k2 - np.log(z)
    D = 1.0 + k1z * L
    inv_D = 1.0 / D
    Rg = R_g0 + dR_g0 * z * inv_D
    d1 = dR_g0 * (1.0 + k1z) * inv_D * inv_D
    d2 = dR_g0 * (k1 * D - 2.0 * (1.0 + k1z) * (k1 * (L - 1.0))) * inv_D * inv_D * inv_D
    return D, Rg, d1, d2


@njit(cache=True, error_model="numpy", inline="always")
def _gap_expressions(z, R_g0, dR_g0, k1, k2):
    """(D, R_g, R_g', R_g'') at z > 0: :func:`_gap_terms` with ln k2."""
    return _gap_terms(z, R_g0, dR_g0, k1, np.log(k2))


@njit(cache=True, error_model="numpy")
def gap_reluctance(z, R_g0, dR_g0, k1, k2):
    """Gap reluctance R_g(z) [1/H], (2.30), with the z→0⁺ limit R_g0 of (2.33).

    Parameters
    ----------
    z : float
        Armature position (gap length) [m], z ≥ 0.
    R_g0, dR_g0, k1, k2 : float
        Gap parameters [1/H], [1/(H m)], [1/m], [m].
    """
    if z <= 0.0:
        return R_g0
    return _gap_expressions(z, R_g0, dR_g0, k1, k2)[1]


@njit(cache=True, error_model="numpy")
def gap_reluctance_d1(z, R_g0, dR_g0, k1, k2):
    """First derivative dR_g/dz [1/(H m)], (2.32), with the z→0⁺ limit dR_g0 of (2.33)."""
    if z <= 0.0:
        return dR_g0
    return _gap_expressions(z, R_g0, dR_g0, k1, k2)[2]


@njit(cache=True, error_model="numpy")
def gap_reluctance_d2(z, R_g0, dR_g0, k1, k2):
    """Second derivative d²R_g/dz² [1/(H m²)], by differentiating (2.32).

    With D = 1 + k1 z ln(k2/z) and D' = k1 (ln(k2/z) − 1),

        R_g''(z) = dR_g0 (k1 D − 2 (1 + k1 z) D') / D³.

    Needed by the flatness feedforward (4.46) and the sliding-mode term (5.8b). As z→0⁺ it diverges
    like −2 dR_g0 k1 ln(k2/z); at z = 0 exactly it returns −inf.
    """
    if z <= 0.0:
        return -math.inf
    return _gap_expressions(z, R_g0, dR_g0, k1, k2)[3]


@njit(cache=True, error_model="numpy")
def gap_reluctance_all(z, R_g0, dR_g0, k1, k2):
    """Return (R_g, R_g', R_g'') at z in one pass; see the three functions above."""
    if z <= 0.0:
        return R_g0, dR_g0, -math.inf
    _, Rg, d1, d2 = _gap_expressions(z, R_g0, dR_g0, k1, k2)
    return Rg, d1, d2


@njit(cache=True, error_model="numpy")
def gap_reluctance_and_d1(z, R_g0, dR_g0, k1, k2):
    """Return (R_g, R_g') at z with a single logarithm, (2.30), (2.32), (2.33)."""
    if z <= 0.0:
        return R_g0, dR_g0
    _, Rg, d1, _ = _gap_expressions(z, R_g0, dR_g0, k1, k2)
    return Rg, d1


@njit(cache=True, error_model="numpy")
def gap_denominator(z, k1, k2):
    """Denominator D(z) = 1 + k1 z ln(k2/z) of (2.30) [-], with D(0) = 1 (the limit (2.33)).

    (2.30) is defined where D > 0; D is concave in z (D'' = −k1/z), so on an interval it is
    smallest at an end point.
    """
    if z <= 0.0:
        return 1.0
    return _gap_expressions(z, 0.0, 0.0, k1, k2)[0]


def gap_reluctance_all_array(z, R_g0, dR_g0, k1, k2):
    """(R_g, R_g', R_g'') of (2.30), (2.32) on an array of positions [1/H, 1/(H m), 1/(H m²)].

    The numpy evaluation of :func:`_gap_expressions` (the source of the scalar functions), element
    by element equal to what numpy computes for the written formula. Positions z ≤ 0 get the limits
    of (2.33): R_g0, dR_g0 and −inf.

    Parameters
    ----------
    z : array_like
        Armature positions (gap lengths) [m].
    R_g0, dR_g0, k1, k2 : float
        Gap parameters [1/H], [1/(H m)], [1/m], [m].

    Returns
    -------
    tuple of ndarray
        R_g, R_g', R_g'' with the shape of ``z``.
    """
    z = np.asarray(z, dtype=float)
    inside = z > 0.0
    if inside.all():
        _, Rg, d1, d2 = _gap_terms.py_func(z, R_g0, dR_g0, k1, np.log(k2))
        return Rg, d1, d2
    _, Rg, d1, d2 = _gap_terms.py_func(np.where(inside, z, 1.0), R_g0, dR_g0, k1, np.log(k2))
    return np.where(inside, Rg, R_g0), np.where(inside, d1, dR_g0), np.where(inside, d2, -np.inf)


@njit(cache=True, error_model="numpy", inline="always")
def gap_reluctance_and_d1_inline(z, R_g0, dR_g0, k1, ln_k2):
    """(R_g, R_g') of (2.30), (2.32), (2.33) for compiled integrators, from ln k2 precomputed.

    :func:`gap_reluctance_and_d1` with ``ln_k2`` = ln(k2); inlined (numba ``inline="always"``) into
    the compiled caller, whose floating-point flags it then takes.
    """
    if z <= 0.0:
        return R_g0, dR_g0
    _, Rg, d1, _ = _gap_terms(z, R_g0, dR_g0, k1, ln_k2)
    return Rg, d1
