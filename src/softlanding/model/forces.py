"""Forces on the armature, (2.19) and (3.40a)."""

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


#: :func:`magnetic_force` (2.19), the same source, inlined into compiled integrators (numba
#: ``inline="always"``), where it takes the caller's floating-point flags.
magnetic_force_inline = njit(error_model="numpy", inline="always")(magnetic_force.py_func)
