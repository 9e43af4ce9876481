"""Forces on the armature, (2.19) and (3.40a).

Each law is written once, as a numba-compiled scalar function (also callable from Python with
floats); the ``*_array`` functions run the same source (``py_func``) with numpy on arrays.
"""

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def magnetic_force(dRg, flux):
    """Magnetic force F_mag = −½ R_g'(z) φ² [N], (2.19); negative = towards the minimum gap.

    For the reduced models (2.67) pass R_g'#(z) and the flux linkage λ instead.
    """
    return -0.5 * dRg * flux * flux


@njit(cache=True, error_model="numpy")
def passive_force(z, v, k_sp, z_sp, c_f, f_coulomb):
    """Passive force F_pas = k_sp (z_sp − z) − c_f v − f_coulomb sgn(v) [N], (3.40a).

    The spring (stiffness k_sp, rest position z_sp) pushes the armature towards larger gaps; c_f is
    the viscous damping of (3.40a) and f_coulomb an optional Coulomb friction force (Section 2.2.3).
    At v = 0 the Coulomb term is zero here; the simulator handles sticking as a discrete mode.
    """
    f = k_sp * (z_sp - z) - c_f * v
    if v > 0.0:
        f -= f_coulomb
    elif v < 0.0:
        f += f_coulomb
    return f


@njit(cache=True, error_model="numpy")
def restitution_coefficient(gamma, speed, yield_speed):
    """Coefficient of restitution γ(v) [-] of the impact reset (2.25), v⁺ = −γ(v) v.

    ``yield_speed`` = 0 keeps γ constant (the thesis' models). Above a positive ``yield_speed`` v_y
    [m/s] the impact deforms the contact plastically and γ falls as γ (|v|/v_y)^(−1/4), the law of
    elastic-plastic impact of K. L. Johnson, *Contact Mechanics*, Cambridge University Press, 1985,
    Section 11.4; below it γ is the elastic value ``gamma``.
    """
    if yield_speed > 0.0 and speed > yield_speed:
        return gamma * (speed / yield_speed) ** -0.25
    return gamma


@njit(cache=True, error_model="numpy")
def flux_for_force(dRg, force):
    """Flux magnitude φ = √(−2 F_mag / R_g') [Wb] whose magnetic force (2.19) is ``force`` [N].

    (2.19) solved for φ ≥ 0; NaN where no flux produces the force (F_mag > 0 with R_g' > 0, a
    repelling force). With the reduced quantities of (2.67) it gives the flux linkage λ.
    """
    return np.sqrt(-2.0 * force / dRg)


def magnetic_force_array(dRg, flux):
    """:func:`magnetic_force` (2.19) on arrays (numpy evaluation of the same source) [N]."""
    return magnetic_force.py_func(np.asarray(dRg, dtype=float), np.asarray(flux, dtype=float))


def flux_for_force_array(dRg, force):
    """:func:`flux_for_force` on arrays [Wb]: NaN (without a warning) where no flux gives the force."""
    with np.errstate(invalid="ignore"):
        return flux_for_force.py_func(np.asarray(dRg, dtype=float), np.asarray(force, dtype=float))


#: :func:`magnetic_force` (2.19), the same source, inlined into compiled integrators (numba
#: ``inline="always"``), where it takes the caller's floating-point flags.
magnetic_force_inline = njit(error_model="numpy", inline="always")(magnetic_force.py_func)
