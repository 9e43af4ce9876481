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
def maximize_box(C, n_starts, lb, ub, X, Ainv, alpha, m0, sf2, inv_l2, mu_min, dj, saturated, max_iter):
    """Multi-start projected-gradient ascent (Barzilai-Borwein steps with backtracking) of the
    acquisition over the box [lb, ub], started from the best ``n_starts`` candidate rows of C.

    Returns (x_best, f_best, evaluations).
    """
    d = X.shape[1]
    n = X.shape[0]
    vals = acquisition_batch(C, X, Ainv, alpha, m0, sf2, inv_l2, mu_min, dj, saturated)
    order = np.argsort(-vals)
    w = ub - lb
    kb = np.empty(n)
    wb = np.empty(n)
    g = np.empty(d)
    gn = np.empty(d)
    xn = np.empty(d)
    best_x = C[order[0]].copy()
    best_f = vals[order[0]]
    evals = C.shape[0]
    for s in range(min(n_starts, C.shape[0])):
        x = C[order[s]].copy()
        f = acquisition_grad(x, X, Ainv, alpha, m0, sf2, inv_l2, mu_min, dj, saturated, g, kb, wb)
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
            fn = acquisition_grad(xn, X, Ainv, alpha, m0, sf2, inv_l2, mu_min, dj, saturated, gn, kb, wb)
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
