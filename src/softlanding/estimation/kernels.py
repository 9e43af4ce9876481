"""Compiled kernels of the Chapter 6 estimators: forward EKF, extended RTS smoother, batch study.

Array in, array out, no I/O (the user-facing API is :mod:`softlanding.estimation.filters`).
State x = (z#_k, z#_{k−1}, λ_k, e_ι,k, e_F,k) (6.6); the model functions and Jacobians are the
generated code of :mod:`softlanding.estimation._model_generated`.

* :func:`ekf_step` - one step of that EKF (the filter of a sampled-data loop calls it per sample);
* :func:`forward_pass` - the EKF of Section 6.3.1: prediction (6.19)-(6.21), update (6.22)-(6.25)
  with the output vector (6.15)-(6.17) and covariance (6.50), constrained projection
  (6.26)-(6.30). The measurement noise covariance (6.50) is diag(σ_ι², 0): the two rows are
  processed one after the other (exactly the joint update for a diagonal R, and the only form
  that stays defined when the exactly observed position already has zero variance, as after the
  initial state (6.51) with P = 0: that row is then skipped). :func:`forward_pass_scheduled`
  takes one Q per operation of the record, selected per sample.
* :func:`smooth_interval` - the backward recursion (6.32)-(6.34) with the projection (6.35)-(6.36)
  (P A_kᵀ (A_k P A_kᵀ)⁻¹, docs/thesis-corrections.md#c-6-35-projection). The gain (6.34) needs
  P_{k+1|k}⁻¹; states whose predicted
  variance is exactly zero (e_ι in ERTSS\\e_ι, e_F in ERTSS\\e_F, the position right after an exact
  contact observation) are excluded from the solve (pseudo-inverse), by a Cholesky factorization
  of the diagonally scaled matrix that drops vanishing pivots.
* :func:`study_batch` - Monte Carlo runs of the four estimators of Section 6.4.2 in parallel
  (``prange``), returning the NRMSE (6.52) of position and velocity per operation.

Landing step. With ``landing = LANDING_RESET`` the transition into x_k uses the case of q_k as
printed in (6.10): the landing sample (q_k ≠ 2 after q_{k−1} = 2) resets z#_k to the stop, and the
smoothed interval ends at the last motion sample. With ``landing = LANDING_MOTION`` (default of the
API) the step that ends in the landing is propagated with the motion law of (6.10) and the landing
sample's exact position output (6.15) then corrects it; the smoothed interval ends at the landing
sample, so the backward recursion carries the "position correction at the contact instant" of
Section 6.4.4 back into the motion. Take-off steps are identical in both (the motion law from rest
on a stop equals the contact law).
"""

import math

import numpy as np
from numba import njit, prange

from . import _model_generated as G

NX = 5

# fast-math flags that keep IEEE semantics for NaN/inf (the divergence checks must survive)
_FM = {"contract", "arcp", "reassoc", "nsz"}

VARIANT_FULL = 0
VARIANT_NO_EI = 1
VARIANT_NO_EF = 2

LANDING_RESET = 0
LANDING_MOTION = 1

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_FLUX_SATURATION = 2
STATUS_GAP = 3

#: Estimators of Section 6.4.2 in the batch kernel: (variant, smoothed)
ESTIMATOR_VARIANT = np.array([VARIANT_FULL, VARIANT_FULL, VARIANT_NO_EI, VARIANT_NO_EF], dtype=np.int64)
ESTIMATOR_SMOOTHED = np.array([0, 1, 1, 1], dtype=np.int64)

# a normalized-position variance below this counts as exactly known (std 1e-12 of l_z)
_VAR_TINY = 1e-24
# relative pivot below which a direction counts as singular in the smoother gain (6.34)
_PIVOT_TOL = 1e-13
_P_PACK_ZMIN = 12
_P_PACK_LZ = 13
_P_PACK_LSAT = 5
_P_PACK_TS = 7


@njit(cache=True, error_model="numpy", fastmath=_FM)
def transition(variant, case, x, vc, p, xo, F):
    """x_k = f(x_{k−1}, u_k) and F_k = ∂f/∂x (6.21) for ``case`` = 1, 2, 3 of (6.10)/(6.43)."""
    slam = 1.0 if x[2] >= 0.0 else -1.0
    z = x[0]
    zp = x[1]
    lam = x[2]
    ei = x[3]
    eF = x[4]
    if variant == VARIANT_FULL:
        if case == 1:
            G.transition_full_lower(z, zp, lam, ei, eF, vc, slam, p, xo, F)
        elif case == 2:
            G.transition_full_motion(z, zp, lam, ei, eF, vc, slam, p, xo, F)
        else:
            G.transition_full_upper(z, zp, lam, ei, eF, vc, slam, p, xo, F)
    elif variant == VARIANT_NO_EI:
        if case == 1:
            G.transition_no_ei_lower(z, zp, lam, ei, eF, vc, slam, p, xo, F)
        elif case == 2:
            G.transition_no_ei_motion(z, zp, lam, ei, eF, vc, slam, p, xo, F)
        else:
            G.transition_no_ei_upper(z, zp, lam, ei, eF, vc, slam, p, xo, F)
    else:
        if case == 1:
            G.transition_no_ef_lower(z, zp, lam, ei, eF, vc, slam, p, xo, F)
        elif case == 2:
            G.transition_no_ef_motion(z, zp, lam, ei, eF, vc, slam, p, xo, F)
        else:
            G.transition_no_ef_upper(z, zp, lam, ei, eF, vc, slam, p, xo, F)


@njit(cache=True, error_model="numpy", fastmath=_FM)
def current_output(x, p, hv, H):
    """h#(x_k) (6.2) into ``hv[0]`` and its gradient H (6.24) into ``H``."""
    slam = 1.0 if x[2] >= 0.0 else -1.0
    G.current_output(x[0], x[1], x[2], x[3], x[4], 0.0, slam, p, hv, H)


@njit(cache=True, error_model="numpy", fastmath=_FM)
def transition_case(q, k, landing):
    """Case of (6.10) used for the step k−1 → k (see the module docstring on the landing step)."""
    qk = q[k]
    if landing == LANDING_MOTION and qk != 2 and k > 0 and q[k - 1] == 2:
        return 2
    return qk


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _state_status(x, p):
    """STATUS_OK, or why the state cannot be evaluated by the model."""
    for i in range(NX):
        if not math.isfinite(x[i]):
            return STATUS_NONFINITE
    if abs(x[2]) >= p[_P_PACK_LSAT]:
        return STATUS_FLUX_SATURATION
    if p[_P_PACK_ZMIN] + p[_P_PACK_LZ] * x[0] <= 0.0:
        return STATUS_GAP
    return STATUS_OK


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _cov_status(P):
    for i in range(NX):
        for j in range(NX):
            if not math.isfinite(P[i, j]):
                return STATUS_NONFINITE
    return STATUS_OK


@njit(cache=True, error_model="numpy", fastmath=_FM)
def project(x, P):
    """Constrained projection (6.26)-(6.30) / (6.35)-(6.36) of the mean onto 0 ≤ z# ≤ 1."""
    if x[0] < 0.0:
        b = 0.0
    elif x[0] > 1.0:
        b = 1.0
    else:
        return
    d = b - x[0]
    p00 = P[0, 0]
    if p00 > _VAR_TINY:
        for i in range(NX):
            x[i] += P[i, 0] / p00 * d
    x[0] = b


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _single_q(Q):
    """(1, 5, 5) copy of one process noise covariance: the schedule of a record with a single Q."""
    Qs = np.empty((1, NX, NX))
    Qs[0] = Q
    return Qs


@njit(cache=True, error_model="numpy", fastmath=_FM)
def forward_pass(variant, landing, p, Q, r_current, vc, cur, q, x0, P0, xf, Pf, xp, Pp, Fs, store):
    """Extended Kalman filter with one process noise covariance ``Q`` (5, 5) for the whole record.

    :func:`forward_pass_scheduled` with a single Q; see there for the arguments.
    """
    return forward_pass_scheduled(
        variant,
        landing,
        p,
        _single_q(Q),
        np.zeros(vc.shape[0], dtype=np.int64),
        r_current,
        vc,
        cur,
        q,
        x0,
        P0,
        xf,
        Pf,
        xp,
        Pp,
        Fs,
        store,
    )


@njit(cache=True, error_model="numpy", fastmath=_FM)
def ekf_step(variant, case, p, Qs, q_index, r_current, vc_k, cur_k, q_k, x, P, xb, Pb, F, T, W):
    """One step k − 1 → k of the EKF with projection, Section 6.3.1, in place.

    The step of :func:`forward_pass_scheduled` (which calls it once per sample) and of a filter
    running inside a sampled-data loop (:mod:`softlanding.control._sensorless_loop`): the same
    compiled code, so both give the same estimates on the same samples.

    Parameters
    ----------
    variant, case : int
        Model variant and case of (6.10) for this step (:func:`transition_case`).
    p : (16,) float
        Packed model parameters.
    Qs : (n_q, 5, 5) float, q_index : int
        Process noise covariances (6.20); this step uses ``Qs[q_index]``.
    r_current : float
        σ_ι² [A²], (6.50).
    vc_k, cur_k : float
        Coil voltage [V] over the step and measured current [A] at sample k.
    q_k : int
        Contact state 1, 2, 3 at sample k (6.9).
    x, P : (5,), (5, 5)
        In: x̂_k−1|k−1, P_k−1|k−1; out: the projected x̂_k|k, P_k|k (undefined when the step fails).
    xb, Pb, F : (5,), (5, 5), (5, 5)
        Out: the prediction x̄_k|k−1, P_k|k−1 (6.19)-(6.20) and the Jacobian F_k (6.21).
    T, W : (5, 5), (4, 5)
        Work arrays.

    Returns
    -------
    (status, prior, z_unprojected) : (int, bool, float)
        STATUS_OK, or the failure code with ``prior`` True when x̂_k−1|k−1 itself was not valid;
        ``z_unprojected`` is z# of the update before the projection (6.26)-(6.30) (NaN if the
        step failed before it).
    """
    H = W[0]
    PH = W[1]
    col = W[2]
    hv = W[3, :1]
    st = _state_status(x, p)
    if st != STATUS_OK:
        return st, True, np.nan
    # ---- 1. prediction (6.19)-(6.21)
    transition(variant, case, x, vc_k, p, xb, F)
    # P = F P Fᵀ + Q, skipping the structural zeros of F (rows 1, 3, 4 are unit rows or zero)
    for i in range(NX):
        for j in range(NX):
            T[i, j] = 0.0
        for l in range(NX):
            f = F[i, l]
            if f != 0.0:
                for j in range(NX):
                    T[i, j] += f * P[l, j]
    for i in range(NX):
        for j in range(i, NX):
            s = Qs[q_index, i, j]
            for l in range(NX):
                f = F[j, l]
                if f != 0.0:
                    s += T[i, l] * f
            Pb[i, j] = s
            Pb[j, i] = s
    for i in range(NX):
        x[i] = xb[i]
        for j in range(NX):
            T[i, j] = Pb[i, j]
    st = _state_status(xb, p)
    if st == STATUS_OK:
        st = _cov_status(Pb)
    if st != STATUS_OK:
        return st, False, np.nan
    # the update works on x (a copy of the prediction) and T (a copy of its covariance)
    # ---- 2. update (6.22)-(6.25): current row ...
    current_output(x, p, hv, H)
    innov = cur_k - hv[0]
    s = r_current
    for i in range(NX):
        acc = 0.0
        for j in range(NX):
            acc += T[i, j] * H[j]
        PH[i] = acc
        s += H[i] * acc
    for i in range(NX):
        x[i] += PH[i] / s * innov
    for i in range(NX):
        for j in range(NX):
            T[i, j] -= PH[i] * PH[j] / s
    # ... and the exactly observed position on a stop (6.15)-(6.17), (6.50)
    if q_k != 2:
        target = 0.0 if q_k == 1 else 1.0
        s2 = T[0, 0]
        if s2 > _VAR_TINY:
            innov = target - x[0]
            for i in range(NX):
                col[i] = T[i, 0]
            for i in range(NX):
                x[i] += col[i] / s2 * innov
            for i in range(NX):
                for j in range(NX):
                    T[i, j] -= col[i] * col[j] / s2
            x[0] = target
            for i in range(NX):
                T[0, i] = 0.0
                T[i, 0] = 0.0
    for i in range(NX):
        for j in range(i + 1, NX):
            m = 0.5 * (T[i, j] + T[j, i])
            T[i, j] = m
            T[j, i] = m
    z_unprojected = x[0]
    # ---- 3. projection (6.26)-(6.30)
    project(x, T)
    st = _state_status(x, p)
    if st == STATUS_OK:
        st = _cov_status(T)
    for i in range(NX):
        for j in range(NX):
            P[i, j] = T[i, j]
    return st, False, z_unprojected


@njit(cache=True, error_model="numpy", fastmath=_FM)
def forward_pass_scheduled(variant, landing, p, Qs, q_select, r_current, vc, cur, q, x0, P0, xf, Pf, xp, Pp, Fs, store):
    """Extended Kalman filter with projection over a whole record, Section 6.3.1.

    Parameters
    ----------
    variant : int
        VARIANT_FULL, VARIANT_NO_EI (6.41) or VARIANT_NO_EF (6.42)-(6.43).
    landing : int
        LANDING_RESET or LANDING_MOTION (module docstring).
    p : (16,) float
        Packed model parameters (:data:`softlanding.estimation.model.PACKED_NAMES`).
    Qs : (n_q, 5, 5) float
        Process noise covariances (6.20); the prediction into sample k uses ``Qs[q_select[k]]``.
    q_select : (n,) int
        Which covariance each sample's process noise w_k has (one per operation of the record,
        :func:`softlanding.estimation.filters.operation_index`; all zeros for a single Q).
    r_current : float
        σ_ι² [A²], (6.50).
    vc, cur : (n,) float
        Coil voltage [V] and measured current [A] per sample.
    q : (n,) int
        Contact state 1, 2, 3 per sample (6.9).
    x0, P0 : (5,), (5, 5)
        x̂_1|1 and P_1|1 (6.51), for sample 0.
    xf, Pf : (n, 5), (n, 5, 5)
        Out: projected a posteriori estimates x̂_k|k, P_k|k.
    xp, Pp, Fs : (n, 5), (n, 5, 5), (n, 5, 5)
        Out: predictions x̄_k|k−1, P_k|k−1 and Jacobians F_k (row 0 unused), for the smoother.
    store : (n,) bool
        Samples whose P_k|k, x̄_k|k−1, P_k|k−1 and F_k are written (the smoothed intervals; the
        means x̂_k|k are always written). Unwritten entries are left as they are.

    Returns
    -------
    (status, k) : (int, int)
        STATUS_OK and −1, or the failure code and the sample index where the state or the
        covariance stopped being valid (non-finite, |λ| ≥ λ_sat, gap ≤ 0).
    """
    n = vc.shape[0]
    x = np.empty(NX)
    xb = np.empty(NX)
    P = np.empty((NX, NX))
    Pb = np.empty((NX, NX))
    T = np.empty((NX, NX))
    F = np.empty((NX, NX))
    W = np.empty((4, NX))
    for i in range(NX):
        x[i] = x0[i]
        xf[0, i] = x0[i]
        xp[0, i] = x0[i]
        for j in range(NX):
            P[i, j] = P0[i, j]
            Pf[0, i, j] = P0[i, j]
            Pp[0, i, j] = P0[i, j]
            Fs[0, i, j] = 1.0 if i == j else 0.0
    for k in range(1, n):
        st, prior, _ = ekf_step(
            variant,
            transition_case(q, k, landing),
            p,
            Qs,
            q_select[k],
            r_current,
            vc[k],
            cur[k],
            q[k],
            x,
            P,
            xb,
            Pb,
            F,
            T,
            W,
        )
        if prior:
            return st, k - 1
        if store[k]:
            for i in range(NX):
                xp[k, i] = xb[i]
                for j in range(NX):
                    Pp[k, i, j] = Pb[i, j]
                    Fs[k, i, j] = F[i, j]
        if st != STATUS_OK:
            return st, k
        for i in range(NX):
            xf[k, i] = x[i]
        if store[k]:
            for i in range(NX):
                for j in range(NX):
                    Pf[k, i, j] = P[i, j]
    return STATUS_OK, -1


@njit(cache=True, error_model="numpy", fastmath=_FM)
def solve_psd(A, B, X, S, L, active):
    """X = A⁺ B for a symmetric positive semi-definite 5 × 5 ``A`` (pseudo-inverse on its range).

    Cholesky factorization of the diagonally scaled A; directions with a zero diagonal or a
    relative pivot below 1e-13 are excluded (their rows of X are zero).
    """
    d = np.empty(NX)
    for i in range(NX):
        a = A[i, i]
        active[i] = a > 1e-280 and math.isfinite(a)
        d[i] = math.sqrt(a) if active[i] else 1.0
    for i in range(NX):
        for j in range(NX):
            S[i, j] = A[i, j] / (d[i] * d[j])
            L[i, j] = 0.0
    for j in range(NX):
        if not active[j]:
            continue
        s = S[j, j]
        for k in range(j):
            if active[k]:
                s -= L[j, k] * L[j, k]
        if s <= _PIVOT_TOL:
            active[j] = False
            continue
        ljj = math.sqrt(s)
        L[j, j] = ljj
        for i in range(j + 1, NX):
            if not active[i]:
                continue
            t = S[i, j]
            for k in range(j):
                if active[k]:
                    t -= L[i, k] * L[j, k]
            L[i, j] = t / ljj
    y = np.empty(NX)
    for c in range(B.shape[1]):
        for i in range(NX):
            if not active[i]:
                y[i] = 0.0
                continue
            t = B[i, c] / d[i]
            for k in range(i):
                if active[k]:
                    t -= L[i, k] * y[k]
            y[i] = t / L[i, i]
        for i in range(NX - 1, -1, -1):
            if not active[i]:
                X[i, c] = 0.0
                continue
            t = y[i]
            for k in range(i + 1, NX):
                if active[k]:
                    t -= L[k, i] * X[k, c] * d[k]
            X[i, c] = t / L[i, i] / d[i]
    return X


@njit(cache=True, error_model="numpy", fastmath=_FM)
def smooth_interval(k0, kf, xf, Pf, xp, Pp, Fs, xs, Ps):
    """Extended RTS backward recursion (6.32)-(6.36) from k_f = ``kf`` down to ``k0``.

    Writes x̂_k|kf, P_k|kf into ``xs``, ``Ps`` for k0 ≤ k ≤ kf. Returns (status, k).
    """
    A = np.empty((NX, NX))
    X = np.empty((NX, NX))
    S = np.empty((NX, NX))
    L = np.empty((NX, NX))
    D = np.empty((NX, NX))
    T = np.empty((NX, NX))
    dx = np.empty(NX)
    xk = np.empty(NX)
    Pk = np.empty((NX, NX))
    active = np.empty(NX, dtype=np.bool_)
    for i in range(NX):
        xs[kf, i] = xf[kf, i]
        for j in range(NX):
            Ps[kf, i, j] = Pf[kf, i, j]
    for k in range(kf - 1, k0 - 1, -1):
        # A = F_{k+1} P_k|k ; X = P_{k+1|k}^+ A ; G_k = Xᵀ   (6.34)
        for i in range(NX):
            for j in range(NX):
                A[i, j] = 0.0
            for l in range(NX):
                f = Fs[k + 1, i, l]
                if f != 0.0:
                    for j in range(NX):
                        A[i, j] += f * Pf[k, l, j]
        solve_psd(Pp[k + 1], A, X, S, L, active)
        for i in range(NX):
            dx[i] = xs[k + 1, i] - xp[k + 1, i]
            for j in range(NX):
                D[i, j] = Ps[k + 1, i, j] - Pp[k + 1, i, j]
        # (6.32): x̄ = x̂_k|k + G dx ; (6.33): P = P_k|k + G D Gᵀ
        for i in range(NX):
            s = xf[k, i]
            for l in range(NX):
                s += X[l, i] * dx[l]
            xk[i] = s
        for i in range(NX):
            for j in range(NX):
                s = 0.0
                for l in range(NX):
                    s += X[l, i] * D[l, j]
                T[i, j] = s
        for i in range(NX):
            for j in range(i, NX):
                s = Pf[k, i, j]
                for l in range(NX):
                    s += T[i, l] * X[l, j]
                Pk[i, j] = s
                Pk[j, i] = s
        project(xk, Pk)  # (6.35)-(6.36)
        for i in range(NX):
            if not math.isfinite(xk[i]):
                return STATUS_NONFINITE, k
            xs[k, i] = xk[i]
            for j in range(NX):
                if not math.isfinite(Pk[i, j]):
                    return STATUS_NONFINITE, k
                Ps[k, i, j] = Pk[i, j]
    return STATUS_OK, -1


@njit(cache=True, error_model="numpy", fastmath=_FM)
def smooth_all(intervals, xf, Pf, xp, Pp, Fs, xs, Ps):
    """Copy the filtered estimates and smooth every interval (rows [k0, kf]) of ``intervals``."""
    n = xf.shape[0]
    for k in range(n):
        for i in range(NX):
            xs[k, i] = xf[k, i]
            for j in range(NX):
                Ps[k, i, j] = Pf[k, i, j]
    for m in range(intervals.shape[0]):
        st, k = smooth_interval(intervals[m, 0], intervals[m, 1], xf, Pf, xp, Pp, Fs, xs, Ps)
        if st != STATUS_OK:
            return st, k
    return STATUS_OK, -1


@njit(cache=True, error_model="numpy", fastmath=_FM)
def nrmse(xe, zr, vr, k0, kf, Ts):
    """NRMSE of position (6.52) and of the velocity (z#_k − z#_{k−1})/T_s over samples k0..kf.

    ``zr`` is the normalized reference position (6.53) and ``vr`` the reference average velocity
    (z#_ref(t_k) − z#_ref(t_{k−1}))/T_s that the state difference estimates (6.11).
    """
    nz = 0.0
    dz = 0.0
    nv = 0.0
    dv = 0.0
    for k in range(k0, kf + 1):
        ez = xe[k, 0] - zr[k]
        nz += ez * ez
        dz += zr[k] * zr[k]
        ve = (xe[k, 0] - xe[k, 1]) / Ts
        ev = ve - vr[k]
        nv += ev * ev
        dv += vr[k] * vr[k]
    return math.sqrt(nz / dz), math.sqrt(nv / dv)


@njit(cache=True, error_model="numpy", fastmath=_FM)
def store_mask(n, intervals, all_samples):
    """Samples the smoother needs: k0..kf of every interval (all samples if ``all_samples``)."""
    m = np.zeros(n, dtype=np.bool_)
    if all_samples:
        m[:] = True
        return m
    for r in range(intervals.shape[0]):
        for k in range(intervals[r, 0], intervals[r, 1] + 1):
            m[k] = True
    return m


@njit(cache=True, error_model="numpy", fastmath=_FM)
def run_one(
    variant, smoothed, landing, p, Q, r_current, vc, cur, q, x0, P0, intervals, xf, Pf, xp, Pp, Fs, xs, Ps, store
):
    """Forward pass and (if ``smoothed``) the per-interval smoother; returns (status, k, stage)."""
    return run_one_scheduled(
        variant,
        smoothed,
        landing,
        p,
        _single_q(Q),
        np.zeros(vc.shape[0], dtype=np.int64),
        r_current,
        vc,
        cur,
        q,
        x0,
        P0,
        intervals,
        xf,
        Pf,
        xp,
        Pp,
        Fs,
        xs,
        Ps,
        store,
    )


@njit(cache=True, error_model="numpy", fastmath=_FM)
def run_one_scheduled(
    variant,
    smoothed,
    landing,
    p,
    Qs,
    q_select,
    r_current,
    vc,
    cur,
    q,
    x0,
    P0,
    intervals,
    xf,
    Pf,
    xp,
    Pp,
    Fs,
    xs,
    Ps,
    store,
):
    """:func:`run_one` with a process noise covariance per operation (``Qs[q_select[k]]``)."""
    st, k = forward_pass_scheduled(
        variant, landing, p, Qs, q_select, r_current, vc, cur, q, x0, P0, xf, Pf, xp, Pp, Fs, store
    )
    if st != STATUS_OK:
        return st, k, 0
    if smoothed:
        st, k = smooth_all(intervals, xf, Pf, xp, Pp, Fs, xs, Ps)
        if st != STATUS_OK:
            return st, k, 1
    return STATUS_OK, -1, 0


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FM)
def study_batch(
    P_runs,
    X0_runs,
    noise,
    vc,
    cur,
    q,
    zr,
    vr,
    ops,
    intervals,
    Qs,
    q_select,
    active,
    r_current,
    landing,
    out_nrmse,
    out_status,
    out_k,
):
    """Monte Carlo runs of the four estimators (6.4.2) on one reference record, in parallel.

    Parameters
    ----------
    P_runs : (n_runs, 16)
        Packed (perturbed) model parameters per run.
    X0_runs : (n_runs, 5)
        Initial means (6.51) per run (P_1|1 = 0).
    noise : (n_runs, n)
        Current measurement noise per run and sample [A], added to ``cur``.
    vc, cur, q, zr, vr : (n,)
        Reference voltage, noise-free current, contact state, normalized position and average
        velocity.
    ops : (n_ops, 2) int
        Motion samples [k0, kf] (q = 2) of each operation, for the NRMSE (6.52).
    intervals : (n_ops, 2) int
        Smoothed intervals [k0, k_f] (depend on the landing convention).
    Qs : (4, n_q, 5, 5)
        Process noise covariances of each estimator (EKF, ERTSS, ERTSS\\e_ι, ERTSS\\e_F), one per
        operation of the record (n_q = 1: one Q for the whole record).
    q_select : (n,) int
        Index into ``Qs[e]`` of every sample (:func:`softlanding.estimation.filters.operation_index`).
    active : (4,) bool
        Which estimators to run.
    out_nrmse : (n_runs, 4, n_ops, 2)
        Out: NRMSE of position and velocity (NaN if the run diverged).
    out_status, out_k : (n_runs, 4) int
        Out: status code and failing sample of each run and estimator.
    """
    n_runs = P_runs.shape[0]
    n = vc.shape[0]
    n_ops = ops.shape[0]
    Ts = P_runs[0, _P_PACK_TS]
    for r in prange(n_runs):
        xf = np.empty((n, NX))
        xp = np.empty((n, NX))
        xs = np.empty((n, NX))
        Pf = np.empty((n, NX, NX))
        Pp = np.empty((n, NX, NX))
        Fs = np.empty((n, NX, NX))
        Ps = np.empty((n, NX, NX))
        P0 = np.zeros((NX, NX))
        y = np.empty(n)
        for k in range(n):
            y[k] = cur[k] + noise[r, k]
        smask = store_mask(n, intervals, False)
        nomask = np.zeros(n, dtype=np.bool_)
        for e in range(4):
            if not active[e]:
                for o in range(n_ops):
                    out_nrmse[r, e, o, 0] = np.nan
                    out_nrmse[r, e, o, 1] = np.nan
                out_status[r, e] = -1
                out_k[r, e] = -1
                continue
            st, k, stage = run_one_scheduled(
                ESTIMATOR_VARIANT[e],
                ESTIMATOR_SMOOTHED[e],
                landing,
                P_runs[r],
                Qs[e],
                q_select,
                r_current,
                vc,
                y,
                q,
                X0_runs[r],
                P0,
                intervals,
                xf,
                Pf,
                xp,
                Pp,
                Fs,
                xs,
                Ps,
                smask if ESTIMATOR_SMOOTHED[e] else nomask,
            )
            out_status[r, e] = st
            out_k[r, e] = k
            for o in range(n_ops):
                if st != STATUS_OK:
                    out_nrmse[r, e, o, 0] = np.nan
                    out_nrmse[r, e, o, 1] = np.nan
                elif ESTIMATOR_SMOOTHED[e]:
                    a, b = nrmse(xs, zr, vr, ops[o, 0], ops[o, 1], Ts)
                    out_nrmse[r, e, o, 0] = a
                    out_nrmse[r, e, o, 1] = b
                else:
                    a, b = nrmse(xf, zr, vr, ops[o, 0], ops[o, 1], Ts)
                    out_nrmse[r, e, o, 0] = a
                    out_nrmse[r, e, o, 1] = b
