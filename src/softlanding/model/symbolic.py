"""Symbolic form of the model equations: the one source of code generation and symbolic analysis.

The generated numerics (:mod:`softlanding.design._optimal_generated`,
:mod:`softlanding.estimation._model_generated`), the CasADi transcription of
:mod:`softlanding.design.collocation` and the rank tests of
:mod:`softlanding.identification.identifiability` build their problem-specific expressions from
the functions below, so each model equation is written once for them:

* gap reluctance (2.30) (:func:`gap_reluctance`; differentiate the result for (2.32));
* Fröhlich-Kennelly core reluctance (2.37) (:func:`core_reluctance_fk`);
* magnetic force (2.19) and passive force (3.40a) (:func:`magnetic_force`, :func:`passive_force`);
* the electric circuit with eddy currents (2.12)-(2.16): flux rate (2.13) and coil current (2.15)
  from the total magnetomotive force Θ = R_g φ + F_c (:func:`flux_rate`, :func:`coil_current`);
* the inverse Jiles-Atherton slope (2.42)-(2.51) / (2.74a)-(2.74h) (:func:`langevin`,
  :func:`langevin_d1`, :func:`ja_slope`).

Every function only combines its arguments with arithmetic and, where needed, one elementary
function passed as a keyword (``log``, ``coth``), so the same text builds sympy expressions (the
default: sympy is imported when the function is called), CasADi expressions (``log=casadi.log``)
or plain numbers. Importing this module imports no symbolic package. The scalar numba functions and
numpy evaluations of the numerics are in :mod:`~softlanding.model.reluctance`,
:mod:`~softlanding.model.saturation`, :mod:`~softlanding.model.forces` and
:mod:`~softlanding.model.jiles_atherton`; the tests check both against each other.
"""

from __future__ import annotations

__all__ = [
    "coil_current",
    "core_reluctance_fk",
    "flux_rate",
    "gap_reluctance",
    "ja_slope",
    "langevin",
    "langevin_d1",
    "magnetic_force",
    "passive_force",
]


def _sympy_function(name: str):
    import sympy

    return getattr(sympy, name)


def gap_reluctance(z, R_g0, dR_g0, k1, k2, *, log=None):
    """Gap reluctance R_g(z) = R_g0 + R'_g0 z / (1 + k1 z ln(k2/z)) [1/H], (2.30).

    Parameters
    ----------
    z : expression
        Armature position (gap length) [m], z > 0.
    R_g0, dR_g0, k1, k2 : expression
        Gap parameters [1/H], [1/(H m)], [1/m], [m] (or the reduced R_g0#, R'_g0# of Table 2.1).
    log : callable, optional
        Natural logarithm of the namespace of the expressions; default ``sympy.log``.
    """
    log = _sympy_function("log") if log is None else log
    return R_g0 + dR_g0 * z / (1 + k1 * z * log(k2 / z))


def core_reluctance_fk(abs_flux, R_c0, phi_sat):
    """Core reluctance R_c = R_c0 / (1 − |φ|/φ_sat) [1/H], (2.37).

    ``abs_flux`` is |φ| in the form the caller's expression needs: ``sympy.Abs(phi)``, ``s * lam``
    with the sign s of λ as a separate symbol (6.40), or the flux itself on a domain φ ≥ 0. With
    λ, R_c0# and λ_sat it is the reduced core term (2.65).
    """
    return R_c0 / (1 - abs_flux / phi_sat)


def magnetic_force(dRg, flux):
    """Magnetic force F_mag = −½ R_g'(z) φ² [N], (2.19) (with R_g'# and λ: (2.67)).

    Written as −(R_g' φ²/2), the form that keeps the generated code of the model as it was.
    """
    return -(dRg * flux**2 / 2)


def passive_force(z, v, k_sp, z_sp, c_f):
    """Passive force F_pas = k_sp (z_sp − z) − c_f v [N], (3.40a) without Coulomb friction."""
    return k_sp * (z_sp - z) - c_f * v


def flux_rate(u, mmf, R, N, k_eddy):
    """Flux rate dφ/dt = (N u − R Θ) / (N² + R k_eddy) [Wb/s], (2.13).

    ``mmf`` is the total magnetomotive force Θ = R_g φ + F_c [A] of (2.12); with N = 1 and the
    reduced parameters it is the flux-linkage rate (2.64).
    """
    return (N * u - R * mmf) / (N**2 + R * k_eddy)


def coil_current(u, mmf, R, N, k_eddy):
    """Coil current ι = (N Θ + k_eddy u) / (N² + R k_eddy) [A], (2.15) (reduced: (2.69))."""
    return (N * mmf + k_eddy * u) / (N**2 + R * k_eddy)


def langevin(x, *, coth=None):
    """Langevin function L(x) = coth(x) − 1/x, (2.44)."""
    coth = _sympy_function("coth") if coth is None else coth
    return coth(x) - 1 / x


def langevin_d1(x, *, coth=None):
    """Its derivative L'(x) = 1 − coth²(x) + 1/x², (2.45)."""
    coth = _sympy_function("coth") if coth is None else coth
    return 1 - coth(x) ** 2 + 1 / x**2


def ja_slope(x, m, direction, m_sat, b, c, kappa, coupling, mu0, *, coth=None):
    """Inverse Jiles-Atherton slope dm/dx, (2.42)-(2.51), on a branch where (2.47) is active.

    The symbolic counterpart of :func:`softlanding.model.jiles_atherton._ja_slope` (same
    arguments): ``x`` is B (or λ), ``m`` is M (or M_c#), ``coupling`` is 1 − α (or α#), and the
    irreversible slope is δ (M_an − M_irr)/(μ0 κ) without the guard (it applies where that is
    positive). ``mu0`` is passed so that a rank test may use a convenient positive constant.
    """
    xe = x - mu0 * coupling * m  # (2.43) / (2.74a)
    s = xe / b
    m_an = m_sat * langevin(s, coth=coth)  # (2.44) / (2.74b)
    dm_an = m_sat / b * langevin_d1(s, coth=coth)  # (2.45) / (2.74c)
    m_irr = (m - c * m_an) / (1 - c)  # (2.48) / (2.74d)
    dm_irr = (m_an - m_irr) / (mu0 * kappa) * direction  # (2.47) / (2.74e)
    dm_dxe = (1 - c) * dm_irr + c * dm_an  # (2.50) / (2.74f)
    dx_dxe = 1 + mu0 * coupling * dm_dxe  # (2.51) / (2.74g)
    return dm_dxe / dx_dxe  # (2.49) / (2.74h)
