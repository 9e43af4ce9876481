"""Tests of the Chapter 6 estimation model, the EKF and the extended RTS smoother.

Independent references: finite differences for the sympy-derived Jacobians, the exact Kalman
filter / RTS smoother of a linear Gaussian model computed in closed form (Gaussian conditioning of
the whole trajectory) and with filterpy, the KKT solution of the projection problem (6.28), a
dense pseudo-inverse for the smoother gain, and the Table 6.2 values of the thesis (as corrected in
docs/thesis-corrections.md).
"""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from softlanding.model import preset
from softlanding.errors import ParameterError, SignalError, SimulationError
from softlanding.estimation import (
    EstimatorModel,
    ProcessNoise,
    estimate,
    perturbation_draws,
    process_noise_matrix,
    smoothing_intervals,
)
from softlanding.records import Record, RecordError, read_record, write_record
from softlanding.estimation import kernels as K

TS = 20e-6


@pytest.fixture(scope="module")
def model():
    return EstimatorModel.from_actuator(preset("thesis-table-6.1"), R_c0=1.75, lambda_sat=0.0238)


# ----------------------------------------------------------------------------- model / Table 6.2
def test_reduced_parameters_match_table_6_2(model):
    # Table 6.2 with k_sp# = 6.18e-5 N m (= k_sp l_z^2, (6.39)), docs/thesis-corrections.md#c-t6-2-spring
    assert model.m_mov == pytest.approx(1.6e-9, rel=1e-12)
    assert model.k_sp == pytest.approx(6.18e-5, rel=1e-12)
    assert model.z_sp == pytest.approx(18.8, rel=1e-12)
    assert model.c_f == pytest.approx(8e-7, rel=1e-12)
    assert model.travel == pytest.approx(1e-3)


def test_gap_functions_scale_and_derivative(model):
    a = preset("thesis-table-6.1")
    from softlanding.model import gap_reluctance, gap_reluctance_d1

    for zs in (0.0, 0.3, 1.0):
        z = a.z_min + zs * model.travel
        assert model.gap_reluctance(zs) == pytest.approx(
            gap_reluctance(z, a.R_g0, a.dR_g0, a.k1, a.k2) / a.N**2, rel=1e-12
        )
        # (6.4): R'_g# = R'_g l_z / N^2
        assert model.gap_reluctance_d1(zs) == pytest.approx(
            gap_reluctance_d1(z, a.R_g0, a.dR_g0, a.k1, a.k2) * model.travel / a.N**2, rel=1e-12
        )


def test_perturbation_6_48_6_49_consistent(model):
    eps = np.array([0.01, -0.02, 0.03, 0.04, -0.05, 0.06, 0.1, -0.15])
    mp = model.perturbed(eps)
    assert mp.m_mov == pytest.approx(model.m_mov * 1.01)
    assert mp.lambda_sat == pytest.approx(model.lambda_sat * 1.06)
    # mean(R_g#) and mean(R'_g#) move by eps7, eps8 (6.45)-(6.49)
    assert mp.mean_gap_reluctance() == pytest.approx(model.mean_gap_reluctance() * 1.1, rel=1e-9)
    assert mp.mean_gap_reluctance_d1() == pytest.approx(model.mean_gap_reluctance_d1() * 0.85, rel=1e-9)
    # mean of the derivative by quadrature equals the closed form R_g#(1) - R_g#(0)
    from scipy.integrate import quad

    q = quad(lambda s: float(mp.gap_reluctance_d1(s)), 0, 1, epsrel=1e-12)[0]
    assert q == pytest.approx(mp.mean_gap_reluctance_d1(), rel=1e-9)
    # R'_g# is the derivative of R_g# for the perturbed model too (finite differences)
    for s in (0.1, 0.5, 0.9):
        h = 1e-6
        fd = (mp.gap_reluctance(s + h) - mp.gap_reluctance(s - h)) / (2 * h)
        assert fd == pytest.approx(mp.gap_reluctance_d1(s), rel=1e-7)


def test_perturbation_draws_interval_6_47():
    rng = np.random.default_rng(0)
    e = perturbation_draws(20000, 0.2, rng)
    assert e.shape == (20000, 8)
    assert e.min() >= -0.1 and e.max() <= 0.1
    assert abs(e.mean()) < 2e-3  # unif(-Δε/2, Δε/2), not centred on 1 (6.47)
    with pytest.raises(ParameterError, match="delta_eps"):
        perturbation_draws(3, -0.1, rng)


def test_generated_module_is_up_to_date():
    pytest.importorskip("sympy")
    from softlanding.estimation import _model_sym

    assert _model_sym.GENERATED_PATH.read_text() == _model_sym.generate_source(), (
        "regenerate with python -m softlanding.estimation._model_sym"
    )


# ----------------------------------------------------------------------------- Jacobians
_SCALES = np.array([1.0, 1.0, 0.01, 0.01, 1e-3])


def _transition_py(variant, case, x, vc, p):
    xo = np.empty(5)
    F = np.empty((5, 5))
    K.transition(variant, case, x, vc, p, xo, F)
    return xo, F


@pytest.mark.parametrize("variant", [0, 1, 2])
@pytest.mark.parametrize("case", [1, 2, 3])
def test_transition_jacobian_against_finite_differences(model, variant, case):
    rng = np.random.default_rng(10 * variant + case)
    p = model.perturbed(rng.uniform(-0.1, 0.1, 8)).pack(TS)
    for _ in range(5):
        z = rng.uniform(0.05, 0.95)
        x = np.array(
            [
                z,
                z - rng.uniform(-0.02, 0.02),
                rng.uniform(0.002, 0.018),
                rng.uniform(-0.02, 0.02),
                rng.uniform(-1e-3, 1e-3),
            ]
        )
        vc = rng.uniform(-5, 40)
        _, F = _transition_py(variant, case, x, vc, p)
        for j in range(5):
            h = 1e-6 * _SCALES[j]
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            fd = (_transition_py(variant, case, xp, vc, p)[0] - _transition_py(variant, case, xm, vc, p)[0]) / (2 * h)
            np.testing.assert_allclose(F[:, j], fd, rtol=1e-6, atol=1e-9 * np.abs(F).max())


def test_transition_values_follow_the_equations(model):
    """f of (6.10)-(6.14) computed directly from the model functions ((6.13) corrected,
    docs/thesis-corrections.md#c-6-13-flux-sign)."""
    p = model.pack(TS)
    x = np.array([0.4, 0.41, 0.012, 0.003, 2e-4])
    vc = 20.0
    xo, _ = _transition_py(0, 2, x, vc, p)
    v = (x[0] - x[1]) / TS
    z_new = 2 * x[0] - x[1] + TS**2 * model.acceleration(x[0], v, x[2], x[4])
    lam_new = x[2] + TS * (vc - model.R * model.current(x[0], x[2], x[3]))
    np.testing.assert_allclose(xo, [z_new, x[0], lam_new, x[3], x[4]], rtol=1e-12)
    xo, _ = _transition_py(0, 1, x, vc, p)
    assert xo[0] == pytest.approx(TS**2 * model.acceleration(0.0, 0.0, x[2], x[4]), rel=1e-12)
    xo, _ = _transition_py(0, 3, x, vc, p)
    assert xo[0] == pytest.approx(1.0 + TS**2 * model.acceleration(1.0, 0.0, x[2], x[4]), rel=1e-12)
    # ablations (6.41)-(6.43)
    xo, _ = _transition_py(1, 2, x, vc, p)
    assert xo[3] == 0.0
    xo, _ = _transition_py(2, 1, x, vc, p)
    assert xo[0] == 0.0 and xo[4] == 0.0
    xo, _ = _transition_py(2, 3, x, vc, p)
    assert xo[0] == 1.0
    xo, _ = _transition_py(2, 2, x, vc, p)
    assert xo[0] == pytest.approx(2 * x[0] - x[1] + TS**2 * model.acceleration(x[0], v, x[2], 0.0), rel=1e-12)


def test_output_gradient_against_finite_differences(model):
    p = model.pack(TS)
    rng = np.random.default_rng(5)
    hv, H = np.empty(1), np.empty(5)
    for lam in (-0.01, 0.0005, 0.015):
        x = np.array([rng.uniform(0.1, 0.9), 0.3, lam, 0.004, 1e-4])
        K.current_output(x, p, hv, H)
        assert hv[0] == pytest.approx(float(model.current(x[0], x[2], x[3])), rel=1e-12)
        for j in range(5):
            h = 1e-7 * _SCALES[j]
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            K.current_output(xp, p, hv, np.empty(5))
            fp = hv[0]
            K.current_output(xm, p, hv, np.empty(5))
            assert H[j] == pytest.approx((fp - hv[0]) / (2 * h), rel=1e-6, abs=1e-12)


# ----------------------------------------------------------------------------- linear algebra pieces
def test_projection_is_the_kkt_solution_of_6_28():
    rng = np.random.default_rng(3)
    B = rng.normal(size=(5, 5))
    P = B @ B.T + 0.1 * np.eye(5)
    for z in (-0.3, 1.4):
        xbar = np.array([z, 0.2, 0.01, 0.0, 1e-4])
        x = xbar.copy()
        K.project(x, P)
        # KKT of min (x - xbar)' P^-1 (x - xbar) s.t. x0 = b
        b = 0.0 if z < 0 else 1.0
        n = 5
        KKT = np.zeros((n + 1, n + 1))
        KKT[:n, :n] = 2 * np.linalg.inv(P)
        KKT[:n, n] = KKT[n, :n] = np.eye(n)[0]
        rhs = np.concatenate([2 * np.linalg.inv(P) @ xbar, [b]])
        sol = np.linalg.solve(KKT, rhs)[:n]
        np.testing.assert_allclose(x, sol, rtol=1e-10, atol=1e-12)
    x = np.array([0.5, 0.2, 0.01, 0.0, 1e-4])
    x0 = x.copy()
    K.project(x, P)
    np.testing.assert_array_equal(x, x0)  # inside the bounds: unchanged


def test_solve_psd_matches_dense_and_pseudo_inverse():
    rng = np.random.default_rng(4)
    S, L, act = np.empty((5, 5)), np.empty((5, 5)), np.empty(5, dtype=np.bool_)
    B = rng.normal(size=(5, 5))
    A = B @ B.T * np.diag([1, 1e-6, 1e-4, 1e2, 1e-8]).diagonal()[:, None] ** 0.5
    A = A @ A.T + np.diag([1e-3, 1e-9, 1e-6, 1.0, 1e-12])
    R = rng.normal(size=(5, 5))
    X = np.empty((5, 5))
    K.solve_psd(A, R, X, S, L, act)
    np.testing.assert_allclose(X, np.linalg.solve(A, R), rtol=1e-8, atol=1e-8 * np.abs(np.linalg.solve(A, R)).max())
    # a state with exactly zero variance (ERTSS\e_iota) is excluded: pseudo-inverse on the range
    A0 = A.copy()
    A0[3, :] = A0[:, 3] = 0.0
    K.solve_psd(A0, R, X, S, L, act)
    np.testing.assert_allclose(
        X, np.linalg.pinv(A0, rcond=1e-14) @ R, rtol=1e-7, atol=1e-7 * np.abs(np.linalg.pinv(A0) @ R).max()
    )
    assert not act[3]


# ----------------------------------------------------------------------------- linear Gaussian model
def _close(a, b, rtol, atol):
    """|a − b| ≤ atol + rtol |b| elementwise, with an array-valued atol (per-component scales)."""
    a, b = np.asarray(a), np.asarray(b)
    err = np.abs(a - b) - (atol + rtol * np.abs(b))
    assert np.all(err <= 0), f"max excess {err.max():.3g}; max |a-b| = {np.abs(a - b).max():.3g}"


# A well-conditioned linear Gaussian setting (unit sample period): with the realistic T_s = 20 µs
# the (z, z_prev) block of P is nearly singular (condition ~1e10) and even the exact closed forms
# then disagree with each other at the 1e-7 level, so they could not check the kernel to 1e-10.
TS_LIN = 1.0


def _linear_model():
    # R_g# constant (dR_g0 = k1 = 0) and no core term (R_c0# = 0): f and h are affine
    return EstimatorModel(
        m_mov=1.0,
        k_sp=0.2,
        z_sp=0.5,
        c_f=0.6,
        R_c0=0.0,
        lambda_sat=1e3,
        R=0.5,
        R_g0=1.0,
        dR_g0=0.0,
        k1=0.0,
        k2=1e-2,
        z_min=4e-4,
        z_max=1.4e-3,
    )


def _linear_matrices(m, Ts):
    g = Ts**2 / m.m_mov
    A = np.zeros((5, 5))
    A[0] = [2 - g * m.k_sp - g * m.c_f / Ts, -1 + g * m.c_f / Ts, 0, 0, g]
    A[1, 0] = 1
    A[2] = [0, 0, 1 - Ts * m.R * m.R_g0, -Ts * m.R, 0]
    A[3, 3] = A[4, 4] = 1
    C = np.array([[0, 0, m.R_g0, 1.0, 0]])
    return A, C, g


def _linear_data(n=120, seed=0):
    m = _linear_model()
    A, C, g = _linear_matrices(m, TS_LIN)
    rng = np.random.default_rng(seed)
    vc = 1.0 + 0.5 * np.sin(np.arange(n) / 9.0)
    b = np.zeros((n, 5))
    b[:, 0] = g * m.k_sp * m.z_sp
    b[:, 2] = TS_LIN * vc
    Q = np.diag([0.0, 0.0, 1e-3, 1e-4, 1e-5])
    Bm = rng.normal(size=(5, 5))
    P0 = Bm @ Bm.T * 1e-3
    m0 = np.array([0.5, 0.5, 2.0, 0.0, 0.0])
    x = rng.multivariate_normal(m0, P0)
    y = np.zeros(n)
    for k in range(1, n):
        x = A @ x + b[k] + rng.multivariate_normal(np.zeros(5), Q)
        y[k] = (C @ x)[0] + rng.normal(0, 0.1)
    return m, A, C, b, Q, P0, m0, vc, y


R_LIN = 0.01


def _batch_posterior(A, C, b, Q, P0, m0, y, r, upto):
    """Exact posterior of x_0..x_{n-1} given y_1..y_upto by Gaussian conditioning of the trajectory."""
    n = b.shape[0]
    mu = np.zeros((n, 5))
    mu[0] = m0
    Pkk = [P0]
    for k in range(1, n):
        mu[k] = A @ mu[k - 1] + b[k]
        Pkk.append(A @ Pkk[-1] @ A.T + Q)
    S = np.zeros((5 * n, 5 * n))
    for j in range(n):
        S[5 * j : 5 * j + 5, 5 * j : 5 * j + 5] = Pkk[j]
        M = Pkk[j]
        for k in range(j + 1, n):
            M = A @ M  # cov(x_k, x_j) = A^{k-j} P_j
            S[5 * k : 5 * k + 5, 5 * j : 5 * j + 5] = M
            S[5 * j : 5 * j + 5, 5 * k : 5 * k + 5] = M.T
    obs = list(range(1, upto + 1))
    Hbig = np.zeros((len(obs), 5 * n))
    for i, k in enumerate(obs):
        Hbig[i, 5 * k : 5 * k + 5] = C[0]
    Syy = Hbig @ S @ Hbig.T + r * np.eye(len(obs))
    Kg = np.linalg.solve(Syy, Hbig @ S).T
    mean = mu.ravel() + Kg @ (y[obs] - Hbig @ mu.ravel())
    cov = S - Kg @ Hbig @ S
    return mean.reshape(n, 5), cov


def _run_linear(m, vc, y, Q, P0, m0, smoothed=True):
    n = y.size
    q = np.full(n, 2, dtype=np.int64)
    arrs = [
        np.empty((n, 5)),
        np.empty((n, 5, 5)),
        np.empty((n, 5)),
        np.empty((n, 5, 5)),
        np.empty((n, 5, 5)),
        np.empty((n, 5)),
        np.empty((n, 5, 5)),
    ]
    iv = smoothing_intervals(q, "motion")
    st, k, stage = K.run_one(
        0, smoothed, K.LANDING_MOTION, m.pack(TS_LIN), Q, R_LIN, vc, y, q, m0, P0, iv, *arrs, K.store_mask(n, iv, True)
    )
    assert st == K.STATUS_OK
    return arrs


def test_linear_gaussian_equals_exact_kalman_filter_and_rts_smoother():
    m, A, C, b, Q, P0, m0, vc, y = _linear_data()
    xf, Pf, xp, Pp, Fs, xs, Ps = _run_linear(m, vc, y, Q, P0, m0)
    n = y.size
    assert np.all((xf[:, 0] > 0) & (xf[:, 0] < 1))  # the projection stays inactive
    # the kernel's Jacobian is the linear model's A
    np.testing.assert_allclose(Fs[5], A, rtol=1e-13, atol=1e-15)
    scale = np.sqrt(np.maximum(np.diag(P0), 1e-30))
    # smoother: condition on all observations
    mean, cov = _batch_posterior(A, C, b, Q, P0, m0, y, R_LIN, n - 1)
    for k in range(n):
        _close(xs[k], mean[k], 1e-10, 1e-10 * scale)
        _close(Ps[k], cov[5 * k : 5 * k + 5, 5 * k : 5 * k + 5], 1e-10, 1e-10 * np.outer(scale, scale))
    # filter: condition on observations up to k
    for k in (1, 7, 40, n - 1):
        mean_k, cov_k = _batch_posterior(A, C, b, Q, P0, m0, y, R_LIN, k)
        _close(xf[k], mean_k[k], 1e-10, 1e-10 * scale)
        _close(Pf[k], cov_k[5 * k : 5 * k + 5, 5 * k : 5 * k + 5], 1e-10, 1e-10 * np.outer(scale, scale))


def test_linear_gaussian_forward_pass_equals_filterpy():
    kalman = pytest.importorskip("filterpy.kalman")
    m, A, C, b, Q, P0, m0, vc, y = _linear_data(seed=1)
    xf, Pf, *_ = _run_linear(m, vc, y, Q, P0, m0, smoothed=False)
    kf = kalman.KalmanFilter(dim_x=5, dim_z=1, dim_u=5)
    kf.x, kf.P, kf.F, kf.B, kf.Q, kf.H, kf.R = m0.copy(), P0.copy(), A, np.eye(5), Q, C, np.array([[R_LIN]])
    scale = np.sqrt(np.diag(P0))
    for k in range(1, y.size):
        kf.predict(u=b[k])
        kf.update(y[k])
        _close(xf[k], kf.x, 1e-10, 1e-10 * scale)
        _close(Pf[k], kf.P, 1e-10, 1e-10 * np.outer(scale, scale))


def test_position_rows_equal_joint_update():
    """Sequential current + exact-position update = the joint update (6.22)-(6.25) with R = diag(σ², 0)."""
    model = EstimatorModel.from_actuator(preset("thesis-table-6.1"), R_c0=1.2, lambda_sat=0.023)
    p = model.pack(TS)
    rng = np.random.default_rng(8)
    Bm = rng.normal(size=(5, 5))
    P0 = Bm @ Bm.T * np.outer(_SCALES, _SCALES) * 1e-6
    x0 = np.array([0.02, 0.03, 0.01, 0.0, 1e-4])
    n = 2
    q = np.array([1, 1], dtype=np.int64)
    vc, y = np.array([0.0, 12.0]), np.array([0.0, 0.1])
    Q = np.diag([0, 0, 1e-12, 1e-8, 1e-12])
    arrs = [np.empty((n, 5)), np.empty((n, 5, 5)), np.empty((n, 5)), np.empty((n, 5, 5)), np.empty((n, 5, 5))]
    st, _ = K.forward_pass(0, K.LANDING_MOTION, p, Q, 4e-6, vc, y, q, x0, P0, *arrs, np.ones(n, dtype=np.bool_))
    assert st == 0
    xf, Pf, xp, Pp, Fs = arrs
    hv, H = np.empty(1), np.empty(5)
    K.current_output(xp[1], p, hv, H)
    Hj = np.vstack([H, np.eye(5)[0]])
    S = Hj @ Pp[1] @ Hj.T + np.diag([4e-6, 0.0])
    Kg = Pp[1] @ Hj.T @ np.linalg.inv(S)
    xj = xp[1] + Kg @ (np.array([y[1], 0.0]) - np.array([hv[0], xp[1, 0]]))
    Pj = Pp[1] - Kg @ Hj @ Pp[1]
    K.project(xj, Pj)
    sc = np.sqrt(np.diag(Pp[1]))
    _close(xf[1], xj, 1e-8, 1e-8 * sc)
    _close(Pf[1], Pj, 1e-6, 1e-8 * np.outer(sc, sc))
    assert xf[1, 0] == 0.0 and Pf[1, 0, 0] == 0.0


# ----------------------------------------------------------------------------- records and bad input
def _record(n=200, **over):
    t = np.arange(n) * TS
    q = np.full(n, 3)
    q[50:150] = 2
    q[150:] = 1
    d = dict(time=t, voltage=np.full(n, 10.0), current=np.full(n, 0.1), contact=q)
    d.update(over)
    return d


def _checked(**d):
    """A record checked for estimation, as :func:`estimate` checks it."""
    return Record(**d).validate_for_estimation()


def test_record_validation_names_the_column():
    d = _record()
    _checked(**d)
    t = d["time"].copy()
    t[10] = t[9]
    with pytest.raises(RecordError, match="'time' must increase strictly.*row 10"):
        _checked(**{**d, "time": t})
    t = np.delete(d["time"], 77)
    with pytest.raises(RecordError, match="'time' is not sampled at a constant period.*rows 76 and 77"):
        _checked(**{**{k: (np.delete(v, 77) if k != "time" else t) for k, v in d.items()}})
    c = d["current"].copy()
    c[33] = np.nan
    with pytest.raises(RecordError, match="'current'.*row 33"):
        _checked(**{**d, "current": c})
    v = d["voltage"].copy()
    v[4] = np.inf
    with pytest.raises(RecordError, match="'voltage'.*row 4"):
        _checked(**{**d, "voltage": v})
    q = d["contact"].copy()
    q[60] = 4
    with pytest.raises(RecordError, match="'contact' has the value 4 at row 60.*allowed are 1"):
        _checked(**{**d, "contact": q})
    q = d["contact"].astype(float)
    q[61] = 2.5
    with pytest.raises(RecordError, match="'contact' has the value 2.5"):
        _checked(**{**d, "contact": q})
    q = d["contact"].copy()
    q[0] = 2
    with pytest.raises(RecordError, match="starts in motion"):
        _checked(**{**d, "contact": q})
    with pytest.raises(RecordError, match="'current' has 199 rows"):
        _checked(**{**d, "current": d["current"][:-1]})
    with pytest.raises(RecordError, match="'contact' is missing.*add a column 'contact \\[-\\]'"):
        _checked(**{**d, "contact": None})
    # the record error is a SignalError (and a ValueError), as the estimation record's errors were
    assert issubclass(RecordError, SignalError) and issubclass(RecordError, ValueError)


@settings(max_examples=40, deadline=None)
@given(
    st.integers(0, 199),
    st.one_of(
        st.integers(-5, 9).filter(lambda v: v not in (1, 2, 3)),
        st.floats(allow_nan=True, allow_infinity=True).filter(lambda v: v not in (1, 2, 3)),
    ),
)
def test_bad_contact_values_always_rejected(row, value):
    d = _record()
    q = d["contact"].astype(float)
    q[row] = value
    with pytest.raises(RecordError, match="contact"):
        _checked(**{**d, "contact": q})


def test_legacy_record_csv_errors(tmp_path):
    """The plain-header CSV that 'estimate reference' wrote before the unit-header format."""
    f = tmp_path / "r.csv"
    f.write_text("time,voltage,current\n0,1,2\n")
    with pytest.raises(RecordError, match="column 'contact' is missing.*legacy format"):
        read_record(f)
    f.write_text("time,voltage,current,contact\n0,1,0.1,3\n2e-5,1,abc,3\n")
    with pytest.raises(RecordError, match="line 3: column 'current' has 'abc', not a number"):
        read_record(f)
    f.write_text("time,voltage,current,contact\n0,1,0.1,3\n2e-5,1,,3\n4e-5,1,0.1,3\n")
    with pytest.raises(RecordError, match="line 3: column 'current' has an empty field"):
        read_record(f)
    rec = Record(**_record())
    write_record(tmp_path / "ok.csv", rec)
    back = read_record(tmp_path / "ok.csv").validate_for_estimation()
    np.testing.assert_array_equal(back.contact, rec.contact)
    np.testing.assert_array_equal(back.time, rec.time)


def test_covariance_validation_names_the_matrix(model):
    rec = Record(**_record())
    with pytest.raises(ParameterError, match="Q .*force_error variance"):
        ProcessNoise(1e-12, 1e-8, -1e-12)
    bad = np.diag([0, 0, 1e-12, 1e-8, 1e-12])
    bad[2, 3] = bad[3, 2] = 1e-9  # |correlation| > 1
    with pytest.raises(ParameterError, match="Q \\(process noise covariance\\) is not positive semi-definite"):
        process_noise_matrix(bad, "ertss")
    asym = np.diag([0, 0, 1e-12, 1e-8, 1e-12])
    asym[2, 3] = 1e-11
    with pytest.raises(ParameterError, match="Q .*not symmetric"):
        process_noise_matrix(asym, "ertss")
    P0 = np.zeros((5, 5))
    P0[0, 0] = -1e-6
    with pytest.raises(ParameterError, match="P0 .*not positive semi-definite"):
        estimate(rec, model, Q=(1e-12, 1e-8, 1e-12), P0=P0, x0=model.initial_state())
    with pytest.raises(ParameterError, match="R \\(measurement noise covariance\\) must be positive definite"):
        estimate(rec, model, Q=(1e-12, 1e-8, 1e-12), sigma_current=0.0)
    with pytest.raises(ParameterError, match="estimator"):
        estimate(rec, model, estimator="ukf", Q=(1e-12, 1e-8, 1e-12))


def test_diverging_filter_reports_the_sample(model):
    d = _record()
    v = d["voltage"].copy()
    # drives the flux linkage through lambda_sat (a ramp: a plateau at the extreme with a constant
    # current would be refused before the filter as a clipped channel)
    v[120:] = np.linspace(1e9, 2e9, v.size - 120)
    rec = Record(**{**d, "voltage": v})
    with pytest.raises(SimulationError, match=r"forward filter diverged at sample 12[01] \(t = "):
        estimate(rec, model, estimator="ekf", Q=(1e-12, 1e-8, 1e-12))


def test_estimation_result_outputs(model, tmp_path):
    rec = Record(**_record(current=np.full(200, 0.0)))
    res = estimate(rec, model, estimator="ertss", Q=(1e-12, 1e-8, 1e-11))
    assert res.position.shape == (200,) and np.all(res.position_std >= 0) and np.all(res.velocity_std >= 0)
    assert res.smoothed_intervals == [(50, 150)]
    assert [i[0] for i in res.intervals] == ["making"]
    out = res.to_csv(tmp_path / "e.csv")
    lines = out.read_text().splitlines()
    assert lines[0].startswith("# estimator = ertss")
    assert lines[1] == "time,position,position_std,velocity,velocity_std,flux_linkage,current_error,force_error,contact"
    with pytest.raises(ParameterError, match="position"):
        res.nrmse()


def test_smoothing_intervals_conventions():
    q = np.array([3, 3, 2, 2, 2, 1, 1, 2, 2, 3, 3])
    np.testing.assert_array_equal(smoothing_intervals(q, "reset"), [[2, 4], [7, 8]])
    np.testing.assert_array_equal(smoothing_intervals(q, "motion"), [[2, 5], [7, 9]])
    np.testing.assert_array_equal(smoothing_intervals(np.array([3, 2, 2]), "motion"), [[1, 2]])
