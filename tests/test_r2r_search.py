"""Search functions of the R2R control: GP posterior, merge, acquisition and its maximization,
pattern search, Nelder-Mead, the baseline, and state round trips."""

import math

import numpy as np
import pytest

from softlanding.control.search import (
    BayesianSearch,
    NelderMeadSearch,
    PatternSearch,
    SearchError,
    make_search,
    merge_observations,
    regular_simplex,
)
from softlanding.control.search import _bo_kernel as BK


def quad(x):
    return float(np.sum((np.asarray(x) - 0.3) ** 2) + 0.01)


def test_merge_is_bayesian_product():
    psi, var = merge_observations(1.0, 0.5, 2.0, 0.25)
    # product of two Gaussian densities, numerically
    g = np.linspace(-5, 8, 200001)
    dens = np.exp(-((g - 1) ** 2) / (2 * 0.5) - (g - 2) ** 2 / (2 * 0.25))
    dens /= dens.sum()
    m = (g * dens).sum()
    assert psi == pytest.approx(m, rel=1e-6)
    assert var == pytest.approx(((g - m) ** 2 * dens).sum(), rel=1e-5)


def _trained(dim=2, n=14, seed=3, **kw):
    s = BayesianSearch(dim, -np.ones(dim), np.ones(dim), horizon=50, seed=seed, **kw)
    for _ in range(n):
        x = s.ask()
        s.tell(x, quad(x))
    return s


def test_posterior_matches_direct_formula():
    s = _trained()
    m0, sf2, sn2 = s.hyper
    X, Psi = s.X, s.Psi
    l2 = s.length_scale**2
    k = lambda A, B: sf2 * np.exp(-0.5 * (((A[:, None, :] - B[None, :, :]) ** 2) / l2).sum(-1))
    P = np.random.default_rng(0).uniform(-1, 1, (7, 2))
    A = k(X, X) + np.diag(s.Sig)
    kv = k(P, X)
    mu = m0 + kv @ np.linalg.solve(A, Psi - m0)  # (4.20) with the kernel vector
    var = sf2 - np.einsum("ij,ji->i", kv, np.linalg.solve(A, kv.T))
    mu2, var2 = s.posterior(P)
    assert np.allclose(mu, mu2, rtol=1e-8) and np.allclose(var, var2, rtol=1e-6, atol=1e-12)


def test_acquisition_matches_monte_carlo_and_gradient():
    s = _trained()
    P = np.array([[0.2, -0.4]])
    mu, var = s.posterior(P)
    _, _, mu_X = s._fit()
    mu_min, dj = mu_X.min(), float(s.remaining)
    f = np.random.default_rng(1).normal(mu[0], math.sqrt(var[0]), 2_000_000)
    fs = np.maximum(f, 0)
    inet = np.where(fs <= mu_min, dj * (mu_min - fs), mu_min - fs)  # (4.37) with f_sat (4.39)-(4.40)
    acq = s.acquisition(P)[0]
    assert acq == pytest.approx(inet.mean(), abs=4 * inet.std() / math.sqrt(f.size))
    # gradient against central differences
    m0, sf2, _ = s.hyper
    Ainv, alpha, _ = s._fit()
    g = np.zeros(2)
    x = P[0].copy()
    BK.acquisition_grad(
        x, s.X, Ainv, alpha, m0, sf2, s.inv_l2, mu_min, dj, True, g, np.empty(len(alpha)), np.empty(len(alpha))
    )
    h = 1e-6
    fd = [(s.acquisition([x + h * e])[0] - s.acquisition([x - h * e])[0]) / (2 * h) for e in np.eye(2)]
    assert np.allclose(g, fd, rtol=1e-4, atol=1e-8)


def test_acquisition_maximized_over_box():
    s = _trained(n=20)
    m0, sf2, _ = s.hyper
    Ainv, alpha, mu = s._fit()
    lb, ub = np.array([-1.0, -0.5]), np.array([0.6, 1.0])
    g = np.linspace(0, 1, 401)
    G = np.array(np.meshgrid(lb[0] + g * (ub[0] - lb[0]), lb[1] + g * (ub[1] - lb[1]))).reshape(2, -1).T
    dense = BK.acquisition_batch(
        np.ascontiguousarray(G), s.X, Ainv, alpha, m0, sf2, s.inv_l2, mu.min(), float(s.remaining), True
    ).max()
    C = lb + (ub - lb) * np.random.default_rng(5).random((64, 2))
    x, f, _ = BK.maximize_box(C, 4, lb, ub, s.X, Ainv, alpha, m0, sf2, s.inv_l2, mu.min(), float(s.remaining), True, 60)
    assert np.all(x >= lb) and np.all(x <= ub)
    assert f >= dense - 1e-6 * abs(dense)


def test_bo_bounds_shrink_and_kmax_respected():
    s = BayesianSearch(3, -np.ones(3), np.ones(3), horizon=120, seed=0, k_max=20)
    for _ in range(120):
        x = s.ask()
        assert np.all(x >= s.lb - 1e-12) and np.all(x <= s.ub + 1e-12)
        s.tell(x, quad(x))
        assert s.n_stored <= 20
    assert np.all(s.L < 1.0)  # Algorithm 4.3 closes around a stable best point
    best, _ = s.best()
    assert np.linalg.norm(best - 0.3) < 0.15


def test_bo_initial_design_is_pattern():
    s = BayesianSearch(3, -np.ones(3), np.ones(3), seed=0)
    pts = []
    for _ in range(7):
        x = s.ask()
        pts.append(x)
        s.tell(x, quad(x))
    assert np.allclose(pts, np.vstack([np.zeros(3), np.eye(3), -np.eye(3)]))  # (4.63)


def test_pattern_search_skips_repeated_points_and_follows_algorithm():
    # best point on the corner: saturation makes several mesh points coincide with the centre
    s = PatternSearch(2, [0, 0], [1, 1], center=[1.0, 1.0], step=0.5, step_min=1e-3, step_max=1.0)
    seen = []
    for _ in range(30):
        x = s.ask()
        k = s.k
        assert not any(np.array_equal(x, s.X[i]) for i in range(k))  # never a repeated mesh point
        seen.append(x)
        s.tell(x, quad(x))
    assert np.linalg.norm(s.best()[0] - 0.3) < 0.3


def test_pattern_first_mesh_is_4_63():
    s = PatternSearch(2, -np.ones(2), np.ones(2))
    pts = []
    for _ in range(5):
        x = s.ask()
        pts.append(x)
        s.tell(x, 1.0)
    assert np.allclose(pts, [[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])


def test_regular_simplex():
    rng = np.random.default_rng(0)
    V = regular_simplex(np.ones(4), 0.7, rng)
    assert np.allclose(V.mean(0), 1.0)
    assert np.allclose(np.linalg.norm(V - 1.0, axis=1), 0.7)
    D = np.linalg.norm(V[:, None] - V[None], axis=-1)[np.triu_indices(5, 1)]
    assert np.allclose(D, D[0])


def test_nelder_mead_converges_and_respects_vmin():
    s = NelderMeadSearch(2, -np.ones(2), np.ones(2), seed=2)
    for _ in range(150):
        x = s.ask()
        s.tell(x, quad(x))
        assert s.V >= s.v_min * s.c_con - 1e-300
    assert quad(s.best()[0]) < 0.02


@pytest.mark.parametrize("name", ["bo", "nm", "ps", "baseline"])
def test_state_round_trip_gives_identical_decisions(name):
    a = make_search(name, 3, -np.ones(3), np.ones(3), horizon=40, seed=7)
    for _ in range(15):
        x = a.ask()
        a.tell(x, quad(x))
    b = make_search(name, 3, -np.ones(3), np.ones(3), horizon=40, seed=7)
    b.set_state(__import__("json").loads(__import__("json").dumps(a.get_state())))
    for _ in range(10):
        xa, xb = a.ask(), b.ask()
        assert np.array_equal(xa, xb)
        a.tell(xa, quad(xa))
        b.tell(xb, quad(xb))


def test_bad_input():
    with pytest.raises(SearchError, match="search = 'x'"):
        make_search("x", 2, [0, 0], [1, 1])
    with pytest.raises(SearchError, match="bounds"):
        make_search("bo", 2, [0, 0], [0, 1])
    s = make_search("nm", 2, [0, 0], [1, 1])
    with pytest.raises(SearchError, match="not the one ask"):
        s.tell([0.123, 0.456], 1.0)
    x = s.ask()
    with pytest.raises(SearchError, match="not finite"):
        s.tell(x, float("nan"))
    with pytest.raises(SearchError, match="c_shrink"):
        BayesianSearch(2, [0, 0], [1, 1], c_shrink=1.5)


def test_memoized_fit_gives_the_same_decisions(monkeypatch):
    """The posterior is memoized on the exact data; the decisions (ask) with and without the memo
    must be bit-identical, through the Remove step (k_max exceeded)."""

    def run():
        s = BayesianSearch(2, -np.ones(2), np.ones(2), horizon=60, seed=5, k_max=12, engine="numpy")
        asks = []
        for _ in range(40):
            x = s.ask()
            asks.append(x.copy())
            s.tell(x, quad(x) + 1e-3 * math.sin(17 * x[0]))
        return np.array(asks), s.X.copy()

    a, Xa = run()

    def variance(self):
        Ainv, _, _, K = self._fit_uncached()
        return np.maximum(self.hyper[1] - np.einsum("ij,jk,ik->i", K, Ainv, K), 1e-300)

    monkeypatch.setattr(BayesianSearch, "_fit", lambda self: self._fit_uncached()[:3])
    monkeypatch.setattr(BayesianSearch, "_stored_variance", variance)
    b, Xb = run()
    assert len(Xa) <= 12
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(Xa, Xb)


def test_cholesky_inverse_against_numpy():
    rng = np.random.default_rng(4)
    for n in (1, 2, 7, 51):
        B = rng.standard_normal((n, n))
        A = B @ B.T + 1e-3 * np.eye(n)
        Li = np.empty((n, n))
        Lc, ok = BK.cholesky_inverse(A, Li)
        assert ok
        np.testing.assert_allclose(Lc, np.linalg.cholesky(A), rtol=1e-9, atol=1e-12 * np.abs(Lc).max())
        np.testing.assert_allclose(Li @ Lc, np.eye(n), atol=1e-9)
        assert np.all(np.triu(Li, 1) == 0)
    # not positive definite: reported, not a NaN factor
    _, ok = BK.cholesky_inverse(np.array([[1.0, 2.0], [2.0, 1.0]]), np.empty((2, 2)))
    assert not ok


def test_factored_acquisition_equals_inverse_form():
    """The compiled decision's acquisition (from L⁻¹) against the A⁻¹ form, value and gradient,
    and its gradient against central differences."""
    s = _trained(n=20)
    m0, sf2, _ = s.hyper
    Ainv, alpha, mu = s._fit()
    X = np.ascontiguousarray(s.X)
    n = len(alpha)
    K = BK.kernel_matrix(X, X, sf2, s.inv_l2)
    Li, LiT = np.empty((n, n)), np.empty((n, n))
    alpha2, mu2, ok = BK._fit_chol(X, s.Psi, s.Sig, K, m0, sf2, Li, LiT)
    assert ok
    np.testing.assert_allclose(alpha2, alpha, rtol=1e-8, atol=1e-10 * np.abs(alpha).max())
    np.testing.assert_allclose(mu2, mu, rtol=1e-10)
    b = [np.empty(n) for _ in range(3)]
    for x in np.random.default_rng(2).uniform(-1, 1, (5, 2)):
        g1, g2 = np.zeros(2), np.zeros(2)
        f1 = BK.acquisition_grad(x, X, Ainv, alpha, m0, sf2, s.inv_l2, mu.min(), 30.0, True, g1, b[0], b[1])
        f2 = BK.acquisition_chol(x, X, Li, LiT, alpha2, m0, sf2, s.inv_l2, mu.min(), 30.0, True, True, g2, *b)
        f3 = BK.acquisition_chol(x, X, Li, LiT, alpha2, m0, sf2, s.inv_l2, mu.min(), 30.0, True, False, g2 * 0, *b)
        assert f2 == pytest.approx(f1, rel=1e-9, abs=1e-12) and f3 == f2
        np.testing.assert_allclose(g2, g1, rtol=1e-7, atol=1e-10)
        h = 1e-6
        fd = [
            (
                BK.acquisition_chol(
                    x + h * e, X, Li, LiT, alpha2, m0, sf2, s.inv_l2, mu.min(), 30.0, True, False, g2 * 0, *b
                )
                - BK.acquisition_chol(
                    x - h * e, X, Li, LiT, alpha2, m0, sf2, s.inv_l2, mu.min(), 30.0, True, False, g2 * 0, *b
                )
            )
            / (2 * h)
            for e in np.eye(2)
        ]
        np.testing.assert_allclose(g2, fd, rtol=1e-4, atol=1e-8)


@pytest.mark.parametrize("preliminary", [False, True])
def test_compiled_decision_equals_numpy_path(preliminary):
    """The decision compiled whole (engine "compiled") against the numpy path it replaces, through
    Merge, the adaptive Bounds and Remove (k_max exceeded): the same decisions, stored points and
    boxes. Floating-point order differs (a Cholesky in compiled code, L⁻¹ instead of A⁻¹), so a
    decision could in principle round the other way; on this problem none does (an asymmetric cost:
    a symmetric one has tied maxima of the acquisition that the rounding breaks either way)."""
    centre, weight = np.array([0.3, -0.2, 0.1]), np.array([1.0, 0.6, 1.7])

    def run(engine):
        s = BayesianSearch(
            3, -np.ones(3), np.ones(3), horizon=80, seed=11, k_max=15, preliminary=preliminary, engine=engine
        )
        asks = []
        for _ in range(60):
            x = s.ask()
            asks.append(x.copy())
            s.tell(x, float(np.sum(weight * (x - centre) ** 2)) + 1e-3 * math.sin(13 * x[1]))
        return s, np.array(asks)

    a, xa = run("numpy")
    b, xb = run("compiled")
    differ = np.flatnonzero(np.any(xa != xb, axis=1))
    if differ.size == 0:
        np.testing.assert_array_equal(a.X, b.X)
        np.testing.assert_array_equal(a.Psi, b.Psi)
        assert np.array_equal(a.ask(), b.ask())  # the numpy path proposes on ask, the compiled one on tell
        assert b.last_acq == pytest.approx(a.last_acq, rel=1e-8, abs=1e-12)
    else:
        # identical through Merge, Bounds and several Remove steps (7 design points, k_max = 15) …
        assert differ[0] >= 7 + 15 + 5
        # … and the first difference is a decision rounded the other way, one unit of 1e-4
        assert np.max(np.abs(xa[differ[0]] - xb[differ[0]])) <= 1.0001e-4
    assert b.n_stored <= 15


def test_state_resumes_across_engines():
    """A state saved by one engine (the compiled one leaves its next point pending after tell)
    resumes on the other with the same decisions; the engine is not part of the configuration."""
    for first, second in (("compiled", "numpy"), ("numpy", "compiled")):
        a = BayesianSearch(3, -np.ones(3), np.ones(3), horizon=40, seed=7, engine=first)
        for _ in range(15):
            x = a.ask()
            a.tell(x, quad(x))
        b = BayesianSearch(3, -np.ones(3), np.ones(3), horizon=40, seed=7, engine=second)
        b.set_state(__import__("json").loads(__import__("json").dumps(a.get_state())))
        for _ in range(10):
            xa, xb = a.ask(), b.ask()
            assert np.array_equal(xa, xb)
            a.tell(xa, quad(xa))
            b.tell(xb, quad(xb))
    with pytest.raises(SearchError, match="engine"):
        BayesianSearch(2, [0, 0], [1, 1], engine="fortran")
