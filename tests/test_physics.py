"""Magnetics and forces against finite differences, analytic limits and independent formulas."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softlanding.model import (
    MU0,
    core_energy_fk,
    core_mmf_fk,
    core_mmf_fk_dphi,
    flux_from_current_fk,
    gap_reluctance,
    gap_reluctance_all,
    gap_reluctance_d1,
    gap_reluctance_d2,
    ja_core_mmf_rate,
    ja_dM_dB,
    langevin,
    langevin_d1,
    magnetic_force,
    passive_force,
)
from softlanding.model.reluctance import gap_reluctance_and_d1

GAP = (5.594e6, 1.105e11, 1318.0, 9.735e-3)  # Table 2.3
JA = (1.45e6, 2.45e-3, 0.736, 942.0, 3.66e-3)  # Table 6.1
LC, AC = 0.055, 1.26e-5


def central(f, x, h):
    return (f(x + h) - f(x - h)) / (2 * h)


@pytest.mark.parametrize("z", [1e-5, 4e-4, 9e-4, 1.4e-3, 1.6e-3])
def test_gap_derivatives_match_finite_differences(z):
    h = z * 1e-5
    d1 = central(lambda x: gap_reluctance(x, *GAP), z, h)
    d2 = central(lambda x: gap_reluctance_d1(x, *GAP), z, h)
    assert gap_reluctance_d1(z, *GAP) == pytest.approx(d1, rel=1e-7)
    assert gap_reluctance_d2(z, *GAP) == pytest.approx(d2, rel=1e-6)
    Rg, a, b = gap_reluctance_all(z, *GAP)
    assert (Rg, a, b) == pytest.approx(
        (gap_reluctance(z, *GAP), gap_reluctance_d1(z, *GAP), gap_reluctance_d2(z, *GAP))
    )
    assert gap_reluctance_and_d1(z, *GAP) == pytest.approx((Rg, a))


def test_gap_limits_at_zero():
    """(2.33): R_g → R_g0 and R_g' → R'_g0 as z → 0⁺; R_g'' diverges logarithmically."""
    assert gap_reluctance(0.0, *GAP) == GAP[0]
    assert gap_reluctance_d1(0.0, *GAP) == GAP[1]
    for z in (1e-9, 1e-12, 1e-15):
        assert (gap_reluctance(z, *GAP) - GAP[0]) / z == pytest.approx(GAP[1], rel=1e-4)
        assert gap_reluctance_d1(z, *GAP) == pytest.approx(GAP[1], rel=1e-4)
    assert gap_reluctance_d2(0.0, *GAP) == -math.inf
    assert gap_reluctance_d2(1e-12, *GAP) < gap_reluctance_d2(1e-9, *GAP) < 0


def test_gap_matches_mclyman_geometry():
    """(2.29)-(2.31): the compact form equals the sum of McLyman-fringed identical gaps.

    Units require R'_g0 = n_g l'_g / (μ0 A_g0) [1/(H m)]; the printed (2.29) and (2.31) drop A_g0
    (docs/thesis-corrections.md#c-2-29-gap-area).
    """
    n_g, l_g_prime, A_g0, l_w, R0 = 2, 0.8, 2e-5, 8e-3, 3e6
    Rp = n_g * l_g_prime / (MU0 * A_g0)
    k1 = l_g_prime / math.sqrt(A_g0)
    k2 = 2 * l_w / l_g_prime
    for z in (1e-4, 5e-4, 1e-3):
        lg = l_g_prime * z
        Ag = A_g0 * (1 + lg / math.sqrt(A_g0) * math.log(2 * l_w / lg))
        direct = R0 + n_g * lg / (MU0 * Ag)
        assert gap_reluctance(z, R0, Rp, k1, k2) == pytest.approx(direct, rel=1e-12)


@settings(deadline=None)  # the first example compiles the numba laws
@given(st.floats(-0.999, 0.999))
def test_core_mmf_is_odd_and_derivative_consistent(u):
    phi_sat, R_c0 = 2.63e-5, 4.41e6
    phi = u * phi_sat
    assert core_mmf_fk(-phi, R_c0, phi_sat) == pytest.approx(-core_mmf_fk(phi, R_c0, phi_sat))
    h = 1e-7 * phi_sat
    if abs(u) < 0.99:
        fd = central(lambda x: core_mmf_fk(x, R_c0, phi_sat), phi, h)
        assert core_mmf_fk_dphi(phi, R_c0, phi_sat) == pytest.approx(fd, rel=1e-5)


def test_core_energy_is_integral_of_mmf():
    from scipy.integrate import quad

    phi_sat, R_c0 = 2.63e-5, 4.41e6
    for phi in (1e-9, 1e-6, 1.5e-5, -2.5e-5):
        ref, _ = quad(lambda x: core_mmf_fk(x, R_c0, phi_sat), 0.0, phi, epsabs=0, epsrel=1e-13)
        assert core_energy_fk(phi, R_c0, phi_sat) == pytest.approx(ref, rel=1e-10)


@settings(deadline=None)  # the first example compiles the numba laws
@given(st.floats(-5.0, 5.0), st.floats(1e6, 1e8))
def test_flux_from_current_solves_the_circuit(i, Rg):
    R_c0, phi_sat, N = 4.41e6, 2.63e-5, 1200.0
    phi = flux_from_current_fk(i, N, Rg, R_c0, phi_sat)
    assert abs(phi) < phi_sat
    lhs = (Rg + R_c0 / (1 - abs(phi) / phi_sat)) * phi
    assert lhs == pytest.approx(N * i, rel=1e-9, abs=1e-12)


def test_langevin_limits_and_precision():
    """(2.46) limits; series and closed form agree across the switch at |x| = 0.1."""
    assert langevin(0.0) == 0.0
    assert langevin_d1(0.0) == pytest.approx(1 / 3, rel=1e-15)
    from mpmath import mp, coth, mpf  # mpmath ships with sympy; skip if absent

    mp.dps = 40
    for x in (1e-12, 1e-6, 1e-3, 0.0999, 0.1001, 0.5, 3.0, 25.0, -0.05):
        ref = coth(mpf(x)) - 1 / mpf(x)
        dref = 1 - coth(mpf(x)) ** 2 + 1 / mpf(x) ** 2
        assert langevin(x) == pytest.approx(float(ref), rel=1e-13)
        assert langevin_d1(x) == pytest.approx(float(dref), rel=1e-11)


def test_ja_susceptibility_positive_after_reversal():
    """With the δ guard of (2.47), dM/dB stays positive just after a field reversal."""
    B = 0.5
    M_an_like = 3e5
    for M in (M_an_like * 0.5, M_an_like, M_an_like * 1.5):
        for d in (1.0, -1.0):
            assert ja_dM_dB(B, M, d, *JA) > 0


def test_ja_initial_susceptibility_matches_linearization():
    """Near the demagnetized state, dM/dB from (2.49) equals the closed-form small-signal value."""
    M_sat, b, c, kappa, alpha = JA
    chi_an = M_sat / (3 * b)  # dM_an/dB_e at 0, (2.46)
    # at B = M = 0 with δ = +1 the irreversible part is inactive (M_an - M_irr = 0)
    dM_dBe = c * chi_an
    expect = dM_dBe / (1 + MU0 * (1 - alpha) * dM_dBe)
    assert ja_dM_dB(0.0, 0.0, 1.0, *JA) == pytest.approx(expect, rel=1e-12)
    rate = ja_core_mmf_rate(0.0, 0.0, 1.0, *JA, LC, AC)
    assert rate == pytest.approx((1 / MU0 - expect) * LC / AC, rel=1e-12)


def test_forces():
    assert magnetic_force(2.0, 3.0) == -9.0
    assert passive_force(1e-3, 0.0, 60.0, 0.02, 0.8, 0.0) == pytest.approx(60 * 0.019)
    assert passive_force(1e-3, 1.0, 60.0, 0.02, 0.8, 0.1) == pytest.approx(60 * 0.019 - 0.8 - 0.1)
    assert passive_force(1e-3, -1.0, 60.0, 0.02, 0.8, 0.1) == pytest.approx(60 * 0.019 + 0.8 + 0.1)


def test_magnetic_force_is_coenergy_derivative():
    """(2.19): at constant flux, F = −∂W/∂z with W = ½ R_g(z) φ²."""
    phi = 2e-5
    for z in (4e-4, 1e-3):
        W = lambda x: 0.5 * gap_reluctance(x, *GAP) * phi**2
        assert magnetic_force(gap_reluctance_d1(z, *GAP), phi) == pytest.approx(-central(W, z, 1e-9), rel=1e-6)
