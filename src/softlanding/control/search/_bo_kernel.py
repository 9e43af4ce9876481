"""Compiled kernels of R2R-BO: Gaussian-process posterior (4.16)-(4.21) and the acquisition
(4.38)/(4.41) with its gradient, and a multi-start projected-gradient maximizer over a box.

Array in, array out, no I/O. ``inv_l2`` are the inverse squared length scales 1/l², ``Ainv`` the
inverse of K + Σ and ``alpha`` = (K + Σ)⁻¹ (Ψ − m).
"""

import math

import numpy as np
from numba import njit

_SQRT2 = math.sqrt(2.0)
_INV_SQRT2PI = 1.0 / math.sqrt(2.0 * math.pi)


@njit(cache=True)
def kernel_matrix(A, B, sf2, inv_l2):
    """Squared-exponential kernel (4.16) between the rows of A (n × d) and B (m × d)."""
    n, m, d = A.shape[0], B.shape[0], A.shape[1]
    K = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for q in range(d):
                t = A[i, q] - B[j, q]
                s += t * t * inv_l2[q]
            K[i, j] = sf2 * math.exp(-0.5 * s)
    return K


@njit(cache=True)
def _pdf(x):
    return _INV_SQRT2PI * math.exp(-0.5 * x * x)


@njit(cache=True)
def _cdf(x):
    return 0.5 * math.erfc(-x / _SQRT2)


@njit(cache=True)
def acquisition_grad(x, X, Ainv, alpha, m0, sf2, inv_l2, mu_min, dj, saturated, grad, kbuf, wbuf):
    """Acquisition at x and its gradient (written into ``grad``).

    ``saturated`` selects (4.41) (expected net improvement of max(f, 0)); otherwise (4.38).
    Returns the value. With g(σ, a) = σ (ρ(a/σ) + (a/σ) P(a/σ)): ∂g/∂a = P(a/σ), ∂g/∂σ = ρ(a/σ).
    """
    n, d = X.shape[0], X.shape[1]
    for i in range(n):
        s = 0.0
        for q in range(d):
            t = x[q] - X[i, q]
            s += t * t * inv_l2[q]
        kbuf[i] = sf2 * math.exp(-0.5 * s)
    mu = m0
    for i in range(n):
        # (4.20) with the kernel vector k: docs/thesis-corrections.md#c-4-20-kernel-vector
        mu += kbuf[i] * alpha[i]
    var = sf2
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += Ainv[i, j] * kbuf[j]
        wbuf[i] = acc
        var -= kbuf[i] * acc  # (4.21)
    if var < 1e-300:
        var = 1e-300
    sig = math.sqrt(var)
    a = (mu_min - mu) / sig
    ei = sig * (_pdf(a) + a * _cdf(a))  # (4.34)
    f = mu_min - mu + (dj - 1.0) * ei  # (4.38)
    dfdmu = -1.0 - (dj - 1.0) * _cdf(a)
    dfdsig = (dj - 1.0) * _pdf(a)
    if saturated:
        b = -mu / sig
        f -= dj * sig * (_pdf(b) + b * _cdf(b))  # (4.41)
        dfdmu += dj * _cdf(b)
        dfdsig -= dj * _pdf(b)
    for q in range(d):
        gm = 0.0
        gv = 0.0
        for i in range(n):
            dk = -kbuf[i] * (x[q] - X[i, q]) * inv_l2[q]
            gm += alpha[i] * dk
            gv += wbuf[i] * dk
        grad[q] = dfdmu * gm + dfdsig * (-2.0 * gv) / (2.0 * sig)
    return f


@njit(cache=True)
def acquisition_batch(C, X, Ainv, alpha, m0, sf2, inv_l2, mu_min, dj, saturated):
    n = X.shape[0]
    out = np.empty(C.shape[0])
    g = np.empty(C.shape[1])
    kb = np.empty(n)
    wb = np.empty(n)
    for r in range(C.shape[0]):
        out[r] = acquisition_grad(C[r], X, Ainv, alpha, m0, sf2, inv_l2, mu_min, dj, saturated, g, kb, wb)
    return out


@njit(cache=True)
def _acq(x, X, P, PT, alpha, m0, sf2, inv_l2, mu_min, dj, saturated, chol, with_grad, grad, kbuf, vbuf, wbuf):
    """The acquisition from A⁻¹ = P (``chol`` False, gradient always computed) or from L⁻¹ = P,
    its transpose PT (``chol`` True)."""
    if chol:
        return acquisition_chol(
            x, X, P, PT, alpha, m0, sf2, inv_l2, mu_min, dj, saturated, with_grad, grad, kbuf, vbuf, wbuf
        )
    return acquisition_grad(x, X, P, alpha, m0, sf2, inv_l2, mu_min, dj, saturated, grad, kbuf, wbuf)


@njit(cache=True)
def maximize_box(C, n_starts, lb, ub, X, Ainv, alpha, m0, sf2, inv_l2, mu_min, dj, saturated, max_iter):
    """Multi-start projected-gradient ascent (Barzilai-Borwein steps with backtracking) of the
    acquisition over the box [lb, ub], started from the best ``n_starts`` candidate rows of C
    (posterior given by A⁻¹; :func:`_maximize`).

    Returns (x_best, f_best, evaluations).
    """
    return _maximize(C, n_starts, lb, ub, X, Ainv, Ainv, alpha, m0, sf2, inv_l2, mu_min, dj, saturated, max_iter, False)


@njit(cache=True)
def _maximize(C, n_starts, lb, ub, X, P, PT, alpha, m0, sf2, inv_l2, mu_min, dj, saturated, max_iter, chol):
    """Multi-start projected-gradient ascent of the acquisition (:func:`_acq`) over the box
    [lb, ub], started from the best ``n_starts`` candidate rows of C. Returns (x, f, evaluations)."""
    d = C.shape[1]
    n = X.shape[0]
    kb = np.empty(n)
    vb = np.empty(n)
    wb = np.empty(n)
    g = np.empty(d)
    gn = np.empty(d)
    xn = np.empty(d)
    vals = np.empty(C.shape[0])
    for r in range(C.shape[0]):
        vals[r] = _acq(C[r], X, P, PT, alpha, m0, sf2, inv_l2, mu_min, dj, saturated, chol, False, g, kb, vb, wb)
    order = np.argsort(-vals)
    w = ub - lb
    best_x = C[order[0]].copy()
    best_f = vals[order[0]]
    evals = C.shape[0]
    for s in range(min(n_starts, C.shape[0])):
        x = C[order[s]].copy()
        f = _acq(x, X, P, PT, alpha, m0, sf2, inv_l2, mu_min, dj, saturated, chol, True, g, kb, vb, wb)
        evals += 1
        gnorm = 0.0
        for q in range(d):
            gnorm += (g[q] * w[q]) ** 2
        gnorm = math.sqrt(gnorm) + 1e-300
        step = 0.05 / gnorm  # first move: 5 % of the box
        for it in range(max_iter):
            # ascent step in box-normalized coordinates: dx = step * w² g (gradient w.r.t. u = x/w)
            moved = 0.0
            for q in range(d):
                xq = x[q] + step * w[q] * w[q] * g[q]
                if xq < lb[q]:
                    xq = lb[q]
                elif xq > ub[q]:
                    xq = ub[q]
                xn[q] = xq
                moved += ((xq - x[q]) / w[q]) ** 2 if w[q] > 0 else 0.0
            if moved < 1e-20:
                break
            fn = _acq(xn, X, P, PT, alpha, m0, sf2, inv_l2, mu_min, dj, saturated, chol, True, gn, kb, vb, wb)
            evals += 1
            if fn > f:
                # Barzilai-Borwein step length in normalized coordinates
                ss = 0.0
                sy = 0.0
                for q in range(d):
                    if w[q] > 0:
                        du = (xn[q] - x[q]) / w[q]
                        dg = (gn[q] - g[q]) * w[q]
                        ss += du * du
                        sy += du * dg
                improved = fn - f
                for q in range(d):
                    x[q] = xn[q]
                    g[q] = gn[q]
                f = fn
                gnorm = 0.0
                for q in range(d):
                    gnorm += (g[q] * w[q]) ** 2
                gnorm = math.sqrt(gnorm) + 1e-300
                if sy < 0.0:
                    step = min(ss / (-sy), 0.5 / gnorm)
                else:
                    step = min(step * 2.0, 0.5 / gnorm)
                if improved <= 1e-12 * (abs(f) + 1e-300):
                    break
            else:
                step *= 0.25
                if step < 1e-10:
                    break
        if f > best_f:
            best_f = f
            best_x = x.copy()
    return best_x, best_f, evals


# ------------------------------------------------------------------ the whole decision, compiled
# The posterior is held as the lower Cholesky factor's inverse Li = L⁻¹ of A = K + Σ (+ jitter)
# and its transpose LiT (both row-major): the variance (4.21) is σ_f² − ‖Li k‖² and its gradient
# needs w = A⁻¹ k = Liᵀ (Li k); both products run as column updates (contiguous, in the order of
# the dot products they replace), half the work of A⁻¹ k for a candidate without gradient.


@njit(cache=True)
def cholesky_inverse(A, Li):
    """Lower Cholesky factor L of the symmetric positive-definite A (n × n), and Li = L⁻¹ written
    into ``Li``. Returns (L, ok); ``ok`` is False if A is not positive definite."""
    n = A.shape[0]
    Lc = np.zeros((n, n))
    for j in range(n):
        s = A[j, j]
        for q in range(j):
            s -= Lc[j, q] * Lc[j, q]
        if not s > 0.0:
            return Lc, False
        djj = math.sqrt(s)
        Lc[j, j] = djj
        for i in range(j + 1, n):
            t = A[i, j]
            for q in range(j):
                t -= Lc[i, q] * Lc[j, q]
            Lc[i, j] = t / djj
    for i in range(n):
        for j in range(n):
            Li[i, j] = 0.0
    for j in range(n):
        Li[j, j] = 1.0 / Lc[j, j]
        for i in range(j + 1, n):
            t = 0.0
            for q in range(j, i):
                t -= Lc[i, q] * Li[q, j]
            Li[i, j] = t / Lc[i, i]
    return Lc, True


@njit(cache=True)
def _fit_chol(X, Psi, Sig, K, m0, sf2, Li, LiT):
    """Posterior (4.19)-(4.20) at the stored points from the kernel matrix K: fills Li = L⁻¹ and
    LiT, returns (alpha, mu, ok) with alpha = A⁻¹ (Ψ − m), A = K + Σ + 1e-12 σ_f² I."""
    n = Psi.shape[0]
    A = K.copy()
    for i in range(n):
        A[i, i] = (K[i, i] + Sig[i]) + 1e-12 * sf2
    _, ok = cholesky_inverse(A, Li)
    for i in range(n):
        for j in range(n):
            LiT[i, j] = Li[j, i]
    r = np.zeros(n)
    for i in range(n):  # r = Li (Ψ − m)
        t = 0.0
        for j in range(i + 1):
            t += Li[i, j] * (Psi[j] - m0)
        r[i] = t
    alpha = np.zeros(n)
    for j in range(n):  # alpha = Liᵀ r
        t = 0.0
        for i in range(j, n):
            t += Li[i, j] * r[i]
        alpha[j] = t
    mu = np.empty(n)
    for i in range(n):
        t = 0.0
        for j in range(n):
            t += K[i, j] * alpha[j]
        mu[i] = m0 + t  # (4.20) at the stored points
    return alpha, mu, ok


@njit(cache=True)
def acquisition_chol(x, X, Li, LiT, alpha, m0, sf2, inv_l2, mu_min, dj, saturated, with_grad, grad, kbuf, vbuf, wbuf):
    """Acquisition (4.41) (or (4.38)) at x from the factored posterior, and its gradient into
    ``grad`` if ``with_grad`` (the same formulas as :func:`acquisition_grad`)."""
    n, d = X.shape[0], X.shape[1]
    for i in range(n):
        s = 0.0
        for q in range(d):
            t = x[q] - X[i, q]
            s += t * t * inv_l2[q]
        kbuf[i] = sf2 * math.exp(-0.5 * s)
    mu = m0
    for i in range(n):
        # (4.20) with the kernel vector k: docs/thesis-corrections.md#c-4-20-kernel-vector
        mu += kbuf[i] * alpha[i]
    for i in range(n):
        vbuf[i] = 0.0
    for j in range(n):  # v = Li k, column by column; the zeros of LiT below its diagonal add +0.0
        kj = kbuf[j]  # exactly, and a loop of fixed length vectorizes (measured 2.6x the triangular one)
        for i in range(n):
            vbuf[i] += LiT[j, i] * kj
    var = sf2
    for i in range(n):
        var -= vbuf[i] * vbuf[i]  # (4.21)
    if var < 1e-300:
        var = 1e-300
    sig = math.sqrt(var)
    a = (mu_min - mu) / sig
    ei = sig * (_pdf(a) + a * _cdf(a))  # (4.34)
    f = mu_min - mu + (dj - 1.0) * ei  # (4.38)
    if not with_grad:
        if saturated:
            b = -mu / sig
            f -= dj * sig * (_pdf(b) + b * _cdf(b))  # (4.41)
        return f
    dfdmu = -1.0 - (dj - 1.0) * _cdf(a)
    dfdsig = (dj - 1.0) * _pdf(a)
    if saturated:
        b = -mu / sig
        f -= dj * sig * (_pdf(b) + b * _cdf(b))  # (4.41)
        dfdmu += dj * _cdf(b)
        dfdsig -= dj * _pdf(b)
    for j in range(n):
        wbuf[j] = 0.0
    for i in range(n):  # w = Liᵀ v = A⁻¹ k, row by row of Li (full rows: see v)
        vi = vbuf[i]
        for j in range(n):
            wbuf[j] += Li[i, j] * vi
    gv = np.zeros(d)
    for q in range(d):
        grad[q] = 0.0
    for i in range(n):  # the sums over the stored points in their order, all d at once
        for q in range(d):
            dk = -kbuf[i] * (x[q] - X[i, q]) * inv_l2[q]
            grad[q] += alpha[i] * dk
            gv[q] += wbuf[i] * dk
    for q in range(d):
        grad[q] = dfdmu * grad[q] + dfdsig * (-2.0 * gv[q]) / (2.0 * sig)
    return f


@njit(cache=True)
def _delete(X, Psi, Sig, K, keep):
    idx = np.flatnonzero(keep)
    n = idx.shape[0]
    X2 = np.empty((n, X.shape[1]))
    K2 = np.empty((n, n))
    for a in range(n):
        X2[a] = X[idx[a]]
        for b in range(n):
            K2[a, b] = K[idx[a], idx[b]]
    return X2, Psi[idx].copy(), Sig[idx].copy(), K2


@njit(cache=True)
def bo_decision(
    X,
    Psi,
    Sig,
    m0,
    sf2,
    inv_l2,
    length_scale,
    lower,
    upper,
    best_point,
    D,
    L,
    lb,
    ub,
    bounds,
    w_ewma,
    c_shrink,
    L_min,
    L_max,
    k_max,
    learn,
    U,
    Z,
    n_starts,
    max_iter,
    dj,
):
    """One decision of Algorithm 4.2 after Learning and Merge, in one call: the adaptive Bounds
    (Algorithm 4.3, if ``bounds``), Remove ((4.26) if ``bounds``, then (4.31)) down to ``k_max``
    points (both only if ``learn``), and the acquisition (4.41) (``bounds``) or (4.38) maximized
    over [lb, ub] from the candidates lb + (ub − lb) U, the stored points inside, the best stored
    point plus 0.1 (ub − lb) Z (clipped) and the best point itself.

    ``best_point``, ``D``, ``L``, ``lb``, ``ub`` are updated in place. Returns
    (X, Ψ, Σ, x, f_acq, ok): the data kept, the maximizer (unrounded) and its acquisition; ``ok``
    is False if K + Σ was not positive definite.
    """
    n, d = X.shape[0], X.shape[1]
    K = kernel_matrix(X, X, sf2, inv_l2)
    Li = np.empty((n, n))
    LiT = np.empty((n, n))
    alpha, mu, ok = _fit_chol(X, Psi, Sig, K, m0, sf2, Li, LiT)
    if not ok:
        return X, Psi, Sig, np.zeros(d), math.nan, False
    if learn:
        if bounds:  # Algorithm 4.3
            ib = int(np.argmin(mu))
            for q in range(d):
                prev = best_point[q]
                best_point[q] = X[ib, q]
                D[q] = (1.0 - w_ewma) * D[q] + w_ewma * (best_point[q] - prev)
                L[q] = min(max(c_shrink * (L[q] + abs(D[q])), L_min), L_max)
                lb[q] = max(lower[q], best_point[q] - L[q])
                ub[q] = min(upper[q], best_point[q] + L[q])
        if n > k_max:
            refit = False
            if bounds:  # (4.26)
                keep = np.ones(n, dtype=np.bool_)
                for i in range(n):
                    for q in range(d):
                        far = 3.0 * length_scale[q]
                        if not (X[i, q] >= lb[q] - far and X[i, q] <= ub[q] + far):
                            keep[i] = False
                if not keep.all():
                    X, Psi, Sig, K = _delete(X, Psi, Sig, K, keep)
                    refit = True
            while X.shape[0] > k_max:  # (4.31)
                n = X.shape[0]
                if refit:
                    Li = np.empty((n, n))
                    LiT = np.empty((n, n))
                    alpha, mu, ok = _fit_chol(X, Psi, Sig, K, m0, sf2, Li, LiT)
                    if not ok:
                        return X, Psi, Sig, np.zeros(d), math.nan, False
                # ‖Li K[:, i]‖² = K_i A⁻¹ K_i for all i: rows of V = Li K by row updates
                V = np.zeros(n)
                ssq = np.zeros(n)
                for a in range(n):
                    for c in range(n):
                        V[c] = 0.0
                    for b in range(a + 1):
                        lab = Li[a, b]
                        for c in range(n):
                            V[c] += lab * K[b, c]
                    for c in range(n):
                        ssq[c] += V[c] * V[c]
                best_ratio = math.inf
                i_min = 0
                for i in range(n):
                    var = max(sf2 - ssq[i], 1e-300)  # (4.21)
                    ratio = var / Sig[i]
                    if ratio < best_ratio:
                        best_ratio = ratio
                        i_min = i
                keep = np.ones(n, dtype=np.bool_)
                keep[i_min] = False
                X, Psi, Sig, K = _delete(X, Psi, Sig, K, keep)
                refit = True
            if refit:
                n = X.shape[0]
                Li = np.empty((n, n))
                LiT = np.empty((n, n))
                alpha, mu, ok = _fit_chol(X, Psi, Sig, K, m0, sf2, Li, LiT)
                if not ok:
                    return X, Psi, Sig, np.zeros(d), math.nan, False
    # acquisition: candidates, then multi-start ascent
    n = X.shape[0]
    ib = int(np.argmin(mu))
    mu_min = mu[ib]  # (4.33)
    n_inside = 0
    inside = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        ok_i = True
        for q in range(d):
            if not (X[i, q] >= lb[q] and X[i, q] <= ub[q]):
                ok_i = False
        inside[i] = ok_i
        if ok_i:
            n_inside += 1
    n_u, n_z = U.shape[0], Z.shape[0]
    C = np.empty((n_u + n_inside + n_z + 1, d))
    r = 0
    for i in range(n_u):
        for q in range(d):
            C[r, q] = lb[q] + (ub[q] - lb[q]) * U[i, q]
        r += 1
    for i in range(n):
        if inside[i]:
            C[r] = X[i]
            r += 1
    for i in range(n_z):
        for q in range(d):
            C[r, q] = min(max(X[ib, q] + 0.1 * (ub[q] - lb[q]) * Z[i, q], lb[q]), ub[q])
        r += 1
    for q in range(d):
        C[r, q] = min(max(X[ib, q], lb[q]), ub[q])
    x, f, _ = _maximize(C, n_starts, lb, ub, X, Li, LiT, alpha, m0, sf2, inv_l2, mu_min, dj, bounds, max_iter, True)
    return X, Psi, Sig, x, f, True
