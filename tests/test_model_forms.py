"""The forms of each model equation agree: compiled scalar (numba), numpy array and symbolic.

Every law is written once (``softlanding.model``); these tests check that its evaluations agree
with each other and with independent formulas typed here. Tolerances: pure arithmetic is exact
between numba and numpy (IEEE operations in the same order); where a logarithm is involved the
array form uses numpy's logarithm, which differs from libm's (numba, ``math``) by one unit in the
last place at 239 of 10⁶ random positions. Propagated through (2.30)-(2.32), the largest relative
differences measured over 2·10⁵ random positions in (0, 2 mm] are 4.2e-16 (R_g), 7.7e-16 (R_g')
and 3.6e-14 (R_g'', which cancels in k1 D − 2 (1 + k1 z) D'); the tests allow 1e-15, 2e-15 and
1e-13. Sympy expressions evaluated with ``math`` follow another operation order: 1e-13.
"""

import math

import numpy as np
import pytest
import sympy as sp

from softlanding.model import (
    MU0,
    core_mmf_fk,
    core_mmf_fk_array,
    core_reluctance_fk,
    core_reluctance_fk_array,
    flux_for_force,
    flux_for_force_array,
    gap_denominator,
    gap_reluctance,
    gap_reluctance_all,
    gap_reluctance_all_array,
    ja_dM_dB,
    ja_reduced_dMc_dlambda,
    magnetic_force,
    magnetic_force_array,
    preset,
    reduce_fk,
    reduce_gap,
    saturation_margin,
    symbolic,
)
from softlanding.model.preisach import preisach_preset

GAP = (5.594e6, 1.105e11, 1318.0, 9.735e-3)  # Table 2.3
RNG = np.random.default_rng(7)
Z = np.concatenate([RNG.uniform(1e-7, 2e-3, 4000), [1e-12, 1e-9, 9.735e-3]])


def test_gap_array_matches_scalar_and_an_independent_formula():
    Rg, d1, d2 = gap_reluctance_all_array(Z, *GAP)
    R_g0, dR_g0, k1, k2 = GAP
    for k, z in enumerate(Z.tolist()):
        s = gap_reluctance_all(z, *GAP)
        assert Rg[k] == pytest.approx(s[0], rel=1e-15, abs=0)
        assert d1[k] == pytest.approx(s[1], rel=2e-15, abs=0)
        assert d2[k] == pytest.approx(s[2], rel=1e-13, abs=0)
        D = 1.0 + k1 * z * math.log(k2 / z)  # the printed form: equal within rounding
        assert s[0] == pytest.approx(R_g0 + dR_g0 * z / D, rel=1e-15, abs=0)
        assert gap_denominator(z, k1, k2) == pytest.approx(D, rel=1e-15, abs=0)
    # subnormal positions: ln k2 - ln z stays finite where k2 / z overflows (D -> 1, the limit (2.33))
    assert gap_denominator(5e-324, 0.0, 1.0) == 1.0
    assert gap_reluctance_all(5e-324, *GAP)[:2] == pytest.approx((GAP[0], GAP[1]), rel=1e-12)
    # (2.33): the limits at z <= 0, elementwise, also mixed with positive positions
    Rg, d1, d2 = gap_reluctance_all_array(np.array([0.0, -1e-3, 1e-4]), *GAP)
    assert Rg[:2].tolist() == [GAP[0], GAP[0]] and d1[:2].tolist() == [GAP[1], GAP[1]]
    assert d2[:2].tolist() == [-math.inf, -math.inf]
    assert (Rg[2], d1[2]) == pytest.approx(gap_reluctance_all(1e-4, *GAP)[:2], rel=2e-15)
    assert gap_denominator(0.0, k1, k2) == 1.0


def test_saturation_array_matches_scalar_inside_and_is_infinite_beyond():
    R_c0, phi_sat = 2.3e6, 1.7e-4
    phi = RNG.uniform(-0.999 * phi_sat, 0.999 * phi_sat, 2000)
    Rc = core_reluctance_fk_array(phi, R_c0, phi_sat)
    Fc = core_mmf_fk_array(phi, R_c0, phi_sat)
    for k, p in enumerate(phi.tolist()):
        # the array and scalar forms evaluate one source (equal); the printed form, with a division by
        # phi_sat instead of a product with 1/phi_sat, differs by rounding: the margin by at most two
        # units in the last place of 1 (4.4e-16, absolute), hence R_c relatively by 4.4e-16 / margin
        assert Rc[k] == core_reluctance_fk(p, R_c0, phi_sat)
        printed_margin = 1.0 - abs(p) / phi_sat
        assert saturation_margin(p, phi_sat) == pytest.approx(printed_margin, rel=0, abs=4.5e-16)
        assert Rc[k] == pytest.approx(R_c0 / printed_margin, rel=4.5e-16 / printed_margin, abs=0)
        assert Fc[k] == core_mmf_fk(p, R_c0, phi_sat)
    # at and beyond saturation: no physical value in the array forms, a huge floor in the scalar
    beyond = np.array([phi_sat, -phi_sat, 2 * phi_sat, 0.5 * phi_sat])
    assert core_reluctance_fk_array(beyond, R_c0, phi_sat)[:3].tolist() == [math.inf] * 3
    assert core_mmf_fk_array(beyond, R_c0, phi_sat)[:3].tolist() == [math.inf, -math.inf, math.inf]
    assert core_reluctance_fk(2 * phi_sat, R_c0, phi_sat) == R_c0 / 1e-12
    # floored (what a simulation result reports): the scalar form bit for bit, also at, beyond and NaN
    edge = np.concatenate([phi, beyond, [-2 * phi_sat, 0.0, -0.0, math.nan, np.nextafter(phi_sat, 0.0)]])
    floored = core_mmf_fk_array(edge, R_c0, phi_sat, floored=True)
    scalar = np.array([core_mmf_fk(p, R_c0, phi_sat) for p in edge.tolist()])
    assert np.array_equal(floored, scalar, equal_nan=True)
    assert np.array_equal(np.signbit(floored), np.signbit(scalar))


def test_force_forms_and_the_inverse_of_2_19():
    d1 = RNG.uniform(1e9, 2e11, 500)
    phi = RNG.uniform(-2e-4, 2e-4, 500)
    F = magnetic_force_array(d1, phi)
    assert np.array_equal(F, -0.5 * d1 * phi * phi)
    for k in range(0, 500, 25):
        # the scalar may carry the fast-math flags of a kernel compiled before it: 2 ulp
        assert magnetic_force(d1[k], phi[k]) == pytest.approx(F[k], rel=4.5e-16)
    back = flux_for_force_array(d1, F)
    assert back == pytest.approx(np.abs(phi), rel=1e-15)
    assert flux_for_force(d1[0], F[0]) == back[0]
    # a repelling force has no flux: NaN, without a warning in the array form
    with np.errstate(all="raise"):
        assert np.isnan(flux_for_force_array(d1[:2], np.array([1.0, 2.0]))).all()
    assert math.isnan(flux_for_force(1e10, 1.0))


def _lam(expr, *syms):
    return sp.lambdify(syms, expr, modules="math")


def test_symbolic_forms_match_the_numerics():
    z, R_g0, dR_g0, k1, k2 = sp.symbols("z R_g0 dR_g0 k1 k2", positive=True)
    Rg = symbolic.gap_reluctance(z, R_g0, dR_g0, k1, k2)
    f0, f1, f2 = (_lam(e, z, R_g0, dR_g0, k1, k2) for e in (Rg, sp.diff(Rg, z), sp.diff(Rg, z, 2)))
    for zz in Z[::97].tolist():
        num = gap_reluctance_all(zz, *GAP)
        assert (f0(zz, *GAP), f1(zz, *GAP), f2(zz, *GAP)) == pytest.approx(num, rel=1e-13)
    phi, R_c0, phi_sat = sp.symbols("phi R_c0 phi_sat", real=True)
    rc = _lam(symbolic.core_reluctance_fk(sp.Abs(phi), R_c0, phi_sat), phi, R_c0, phi_sat)
    assert rc(-1e-4, 2e6, 1.7e-4) == pytest.approx(core_reluctance_fk(-1e-4, 2e6, 1.7e-4), rel=1e-15)
    dRg, flux = sp.symbols("dRg flux", real=True)
    assert _lam(symbolic.magnetic_force(dRg, flux), dRg, flux)(3e10, 1e-4) == pytest.approx(
        magnetic_force_array(3e10, 1e-4), rel=1e-15
    )
    # the circuit (2.13), (2.15) with numbers
    u, mmf, R, N, k = 12.0, 250.0, 3.1, 700.0, 2e-3
    assert symbolic.flux_rate(u, mmf, R, N, k) == pytest.approx((N * u - R * mmf) / (N * N + R * k), rel=1e-15)
    assert symbolic.coil_current(u, mmf, R, N, k) == pytest.approx((N * mmf + k * u) / (N * N + R * k), rel=1e-15)
    # the CasADi-style namespace: any log works
    assert symbolic.gap_reluctance(1e-4, *GAP, log=math.log) == pytest.approx(gap_reluctance(1e-4, *GAP), rel=1e-15)


@pytest.mark.parametrize("reduced", [False, True])
def test_symbolic_jiles_atherton_slope_matches_the_compiled_one(reduced):
    """(2.42)-(2.51) / (2.74): sympy (closed-form coth) against the compiled slope (Taylor series
    near zero) where the guard of (2.47) is inactive; tolerance from the series truncation, 1e-9."""
    x, m, d = sp.symbols("x m d", real=True)
    if reduced:
        pars = (80.0, 3e-5, 0.7, 0.01, 1e-7)  # M_sat#, b#, c, kappa#, alpha#
        coupling = pars[4]
        f = lambda xx, mm, dd: ja_reduced_dMc_dlambda(xx, mm, dd, *pars)
        pts = [(1.5e-5, 2.0, 1.0), (-2e-5, -3.0, -1.0), (4e-5, 1.0, 1.0), (1e-5, 40.0, -1.0)]
    else:
        pars = (1.45e6, 2.45e-3, 0.736, 942.0, 0.3)  # M_sat, b, c, kappa, alpha (Table 6.1)
        coupling = 1.0 - pars[4]
        f = lambda xx, mm, dd: ja_dM_dB(xx, mm, dd, *pars)
        pts = [(0.4, 1e5, 1.0), (-0.6, -2e5, -1.0), (1.2, 5e5, 1.0)]
    expr = symbolic.ja_slope(x, m, d, pars[0], pars[1], pars[2], pars[3], coupling, MU0)
    g = _lam(expr, x, m, d)
    m_sat, b, c = pars[:3]
    checked = 0
    for xx, mm, dd in pts:
        # the branch where (2.47) is active: δ (M_an − M_irr) > 0
        s = (xx - MU0 * coupling * mm) / b
        m_an = m_sat * (1.0 / math.tanh(s) - 1.0 / s)
        if dd * (m_an - (mm - c * m_an) / (1.0 - c)) <= 0.0:
            continue
        assert g(xx, mm, dd) == pytest.approx(f(xx, mm, dd), rel=1e-9)
        checked += 1
    assert checked >= 2


def test_reduced_gap_rows_of_table_2_1a():
    a = preset("thesis-table-3.1")
    fk = reduce_fk(a)
    assert reduce_gap(a) == (fk.R_g0_r, fk.dR_g0_r, fk.k1, fk.k2)
    assert reduce_gap(a) == (a.R_g0 / a.N**2, a.dR_g0 / a.N**2, a.k1, a.k2)


@pytest.mark.parametrize(
    "name", ["synthetic-valve", "synthetic-valve-gaussian", "synthetic-valve-coercive-interaction"]
)
def test_preisach_density_matches_an_independent_formula(name):
    p = preisach_preset(name)
    A, B = np.meshgrid(np.linspace(-1500, 1500, 31), np.linspace(-1500, 1500, 31))
    if p.distribution == "coercive-interaction":
        x = ((A - B) / 2 - p.H_c) / p.sigma
        y = (A + B) / 2 / p.interaction_width
        ref = p.amplitude * np.exp(-y * y / 2) / (1 + x * x)
    else:
        a, b = (A - p.H_c) / p.sigma, (B + p.H_c) / p.sigma
        prof = (lambda t: np.exp(-t * t / 2)) if p.distribution == "gaussian" else (lambda t: 1 / (1 + t * t))
        ref = p.amplitude * prof(a) * prof(b)
    assert p.density(A, B) == pytest.approx(ref, rel=1e-14)
