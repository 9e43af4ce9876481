"""Compiled event-driven integrator of RAM-GP, the generalized-Preisach reference model.

A separate module so that the RAM-FK/RAM-JA hot paths of :mod:`softlanding.sim.kernel` stay
untouched: it imports the kernel's Dormand-Prince tableau, dense output, error norm, input
segments, parameter preparation and the mechanical helpers (rest force, diode metric) and adds the
Preisach flow map, guards and resets. The model (docs/ram-gp.md):

* continuous state (z, v, φ, F_c) as RAM-JA (2.59); φ̇ from (2.12)/(2.13) with Θ = R_g(z) φ + F_c,
  Ḟ_c = l_c φ̇ / (A_c μ_inc) with the Preisach incremental permeability
  (:func:`softlanding.model.preisach.gp_core_mmf_rate`, whose density shape, Lorentzian,
  Gaussian or coercive-interaction (integrated by quadrature), is an entry of the packed vector);
* discrete state: the mechanical/diode mode of Fig. 2.3/3.2, the direction δ of magnetization and the
  stack of reversal points of H_e (wiping-out memory);
* guards 0-3 as in the kernel, 4: reversal (δ φ̇ falls through 0) → push H_e, flip δ;
  5: wiping out (H_e passes the stack's previous extremum of the same kind) → pop two points
  (one when only the first reversal from the demagnetized state is left).
"""

import math

import numpy as np
from numba import njit

from ..model.forces import magnetic_force
from ..model.preisach import gp_core_mmf_rate, gp_state
from . import kernel as _k
from .kernel import (
    _A, _CC, _EE, _FM, _dense, _diode_metric, _input_at, _net_rest_force, _norm, _prepare,
    BOUNCE_REST_SPEED, I_ECORE, I_EDAMP, I_EEDDY, I_EFRIC, I_ERES, I_ETERM, INPUT_CURRENT,
    INPUT_VOLTAGE, MECH_LOWER, MECH_MOTION, MECH_UPPER, MODEL_JA, N_ENERGY, NX, NY, P_CF, P_FC,
    P_GAMMA, P_INV_DEN, P_INV_KEDDY, P_INV_M, P_K1, P_KEDDY, P_KSP, P_LNK2, P_M, P_MAG_DIRECTION,
    P_N, P_R, P_RG0, P_DRG0, P_ZMAX, P_ZMIN, P_ZSP, STATUS_MAX_STEPS, STATUS_NONFINITE, STATUS_OK,
    STATUS_STEP_UNDERFLOW,
)

#: the reversal stack overflowed (more nested minor loops than ``stack.shape[0]``)
STATUS_STACK_FULL = 4
NG = 6
# extended work vector: kernel's prepared parameters, then the branch cache
Q_REF = _k.N_PARAMS_EXT          # last reversal point of H_e (the branch reference)
Q_THR = _k.N_PARAMS_EXT + 1      # wiping-out threshold of the branch
Q_VIRGIN = _k.N_PARAMS_EXT + 2   # 1.0: demagnetized state, no reversal in memory
N_Q = _k.N_PARAMS_EXT + 3


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _set_branch(q, stack, n):
    """Cache the branch reference and wiping-out threshold of the stack top in ``q``."""
    if n == 0:
        q[Q_VIRGIN] = 1.0
        q[Q_REF] = 0.0
        q[Q_THR] = math.inf if q[P_MAG_DIRECTION] > 0.0 else -math.inf
    else:
        q[Q_VIRGIN] = 0.0
        q[Q_REF] = stack[n - 1]
        q[Q_THR] = stack[n - 2] if n >= 2 else -stack[0]


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _electrical_gp(q, gp, input_kind, blocked, z, v, e1, e2, u):
    """(φ̇, Ḟ_c, ι, v_coil, R_g, R_g') of RAM-GP, (2.12)/(2.13), (2.15)/(2.16) with Θ = R_g φ + F_c."""
    N = q[P_N]
    R = q[P_R]
    k = q[P_KEDDY]
    if z <= 0.0:
        Rg = q[P_RG0]
        dRg = q[P_DRG0]
    else:
        k1z = q[P_K1] * z
        invD = 1.0 / (1.0 + k1z * (q[P_LNK2] - math.log(z)))
        Rg = q[P_RG0] + q[P_DRG0] * z * invD
        dRg = q[P_DRG0] * (1.0 + k1z) * invD * invD
    th = Rg * e1 + e2
    de1 = 0.0
    i = 0.0
    vc = 0.0
    if input_kind == INPUT_CURRENT:
        i = u
        de1 = (N * i - th) * q[P_INV_KEDDY]
        vc = R * i + N * de1
    elif blocked:
        if k > 0.0:
            de1 = -th * q[P_INV_KEDDY]
            vc = N * de1
    else:
        de1 = (N * u - R * th) * q[P_INV_DEN]
        i = (N * th + k * u) * q[P_INV_DEN]
        vc = u
    de2 = gp_core_mmf_rate(e1, e2, q[P_MAG_DIRECTION], q[Q_REF], q[Q_VIRGIN] > 0.0, gp) * de1
    return de1, de2, i, vc, Rg, dRg


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _flow_gp(q, gp, input_kind, mech, blocked, stuck, fixed, t, y, u0, slope, t0, dy):
    """RAM-GP flow map of the current mode with the energy accumulators (as kernel._rhs)."""
    z = y[0]
    v = y[1]
    u = u0 + slope * (t - t0)
    de1, de2, i, vc, Rg, dRg = _electrical_gp(q, gp, input_kind, blocked, z, v, y[2], y[3], u)
    dy[2] = de1
    dy[3] = de2
    if mech == MECH_MOTION and not stuck and not fixed:
        fmag = magnetic_force(dRg, y[2])
        fsp = q[P_KSP] * (q[P_ZSP] - z)
        if v > 0.0:
            ffric = -q[P_FC]
        elif v < 0.0:
            ffric = q[P_FC]
        else:
            ffric = -q[P_FC] if fsp + fmag > 0.0 else q[P_FC]
        dy[0] = v
        dy[1] = (fsp - q[P_CF] * v + ffric + fmag) * q[P_INV_M]
        dy[I_EDAMP] = q[P_CF] * v * v
        dy[I_EFRIC] = q[P_FC] * abs(v)
    else:
        dy[0] = 0.0
        dy[1] = 0.0
        dy[I_EDAMP] = 0.0
        dy[I_EFRIC] = 0.0
    dy[I_ETERM] = vc * i
    dy[I_ERES] = q[P_R] * i * i
    dy[I_EEDDY] = q[P_KEDDY] * de1 * de1
    dy[I_ECORE] = y[3] * de1


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _guards_gp(q, gp, input_kind, mech, blocked, stuck, fixed, diode, vsign, t, y, u0, slope, t0, g):
    """Guards (fire when falling through 0): 0-3 as :func:`softlanding.sim.kernel._guards`,
    4 reversal δ φ̇, 5 wiping out."""
    for j in range(NG):
        g[j] = 1.0
    u = u0 + slope * (t - t0)
    z = y[0]
    v = y[1]
    if not fixed:
        if mech == MECH_MOTION:
            if stuck:
                f = _net_rest_force(MODEL_JA, q, input_kind, z, y[2], y[3], u)
                g[2] = q[P_FC] - abs(f)
            else:
                g[0] = z - q[P_ZMIN]
                g[1] = q[P_ZMAX] - z
                if q[P_FC] > 0.0:
                    g[2] = v * vsign
        elif mech == MECH_LOWER:
            g[0] = -(_net_rest_force(MODEL_JA, q, input_kind, q[P_ZMIN], y[2], y[3], u) - q[P_FC])
        else:
            g[0] = -(-_net_rest_force(MODEL_JA, q, input_kind, q[P_ZMAX], y[2], y[3], u) - q[P_FC])
    if diode and input_kind == INPUT_VOLTAGE:
        m = _diode_metric(MODEL_JA, q, input_kind, blocked, z, y[2], y[3], u)
        g[3] = -m if blocked else m
    de1, de2, i, vc, Rg, dRg = _electrical_gp(q, gp, input_kind, blocked, z, v, y[2], y[3], u)
    g[4] = de1 * q[P_MAG_DIRECTION]
    if q[Q_VIRGIN] == 0.0:
        H, M, He = gp_state(y[2], y[3], gp)
        if q[P_MAG_DIRECTION] > 0.0:
            g[5] = q[Q_THR] - He
        else:
            g[5] = He - q[Q_THR]


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _locate_gp(q, gp, input_kind, mech, blocked, stuck, fixed, diode, vsign, t_old, yold, K, h, u0, slope, t0,
               gold, gnew, which, ytmp, gtmp):
    """Earliest guard root in (t_old, t_old + h] (same bracketing + Illinois scheme as kernel._locate)."""
    best_theta = 2.0
    best_j = -1
    nsamp = 8
    for j in range(NG):
        if not which[j]:
            continue
        a = 0.0
        ga = gold[j]
        b = 1.0
        gb = gnew[j]
        if ga <= 0.0 or gb >= 0.0:
            found = False
            a = 0.0
            ga = max(gold[j], 0.0)
            for s in range(1, nsamp + 1):
                th = s / nsamp
                _dense(yold, K, h, th, ytmp)
                _guards_gp(q, gp, input_kind, mech, blocked, stuck, fixed, diode, vsign, t_old + th * h, ytmp,
                           u0, slope, t0, gtmp)
                if gtmp[j] < 0.0:
                    b = th
                    gb = gtmp[j]
                    found = True
                    break
                a = th
                ga = gtmp[j]
            if not found:
                continue
        side = 0
        for it in range(200):
            if (b - a) * h <= 1e-15 + 4e-16 * abs(t_old):
                break
            c = (a * gb - b * ga) / (gb - ga)
            if not (c > a and c < b):
                c = 0.5 * (a + b)
            _dense(yold, K, h, c, ytmp)
            _guards_gp(q, gp, input_kind, mech, blocked, stuck, fixed, diode, vsign, t_old + c * h, ytmp,
                       u0, slope, t0, gtmp)
            gc = gtmp[j]
            if gc < 0.0:
                b = c
                gb = gc
                if side == -1:
                    ga *= 0.5
                side = -1
            else:
                a = c
                ga = gc
                if side == 1:
                    gb *= 0.5
                side = 1
        if b < best_theta:
            best_theta = b
            best_j = j
    return best_theta, best_j


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _reverse(q, gp, y, stack, n):
    """Reset of the reversal guard: push H_e (not at the demagnetized origin) and flip δ.
    Returns the new stack size, or -1 if the stack is full."""
    H, M, He = gp_state(y[2], y[3], gp)
    if not (n == 0 and He == 0.0):
        if n >= stack.shape[0]:
            return -1
        stack[n] = He
        n += 1
    q[P_MAG_DIRECTION] = -q[P_MAG_DIRECTION]
    _set_branch(q, stack, n)
    return n


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _wipe(q, stack, n):
    """Reset of the wiping-out guard: forget the innermost minor loop."""
    n = n - 2 if n >= 2 else 0
    _set_branch(q, stack, n)
    return n


@njit(cache=True, error_model="numpy", fastmath=_FM)
def _pick_modes_gp(q, gp, input_kind, fixed, diode, y, u, mech_in, blocked_in, stuck_in, stack, n):
    """Discrete state at the start of a segment: direction (pushing a reversal if φ̇ changed sign),
    diode and mechanical modes (as kernel._pick_modes). Returns (mech, blocked, stuck, n)."""
    blocked = blocked_in
    de1, de2, i, vc, Rg, dRg = _electrical_gp(q, gp, input_kind, blocked, y[0], y[1], y[2], y[3], u)
    if de1 * q[P_MAG_DIRECTION] < 0.0:
        n = _reverse(q, gp, y, stack, n)
        if n < 0:
            return mech_in, blocked_in, stuck_in, n
    mech = mech_in
    stuck = stuck_in
    if diode and input_kind == INPUT_VOLTAGE:
        m = _diode_metric(MODEL_JA, q, input_kind, blocked, y[0], y[2], y[3], u)
        if blocked:
            if m > 0.0:
                blocked = False
        else:
            if m < 0.0 or (q[P_KEDDY] == 0.0 and m <= 0.0 and u < 0.0):
                blocked = True
                if q[P_KEDDY] == 0.0:
                    y[2] = 0.0
    if fixed:
        return mech, blocked, stuck, n
    fc = q[P_FC]
    if mech == MECH_LOWER:
        if _net_rest_force(MODEL_JA, q, input_kind, q[P_ZMIN], y[2], y[3], u) - fc > 0.0:
            mech = MECH_MOTION
    elif mech == MECH_UPPER:
        if -_net_rest_force(MODEL_JA, q, input_kind, q[P_ZMAX], y[2], y[3], u) - fc > 0.0:
            mech = MECH_MOTION
    elif stuck:
        if abs(_net_rest_force(MODEL_JA, q, input_kind, y[0], y[2], y[3], u)) > fc:
            stuck = False
    return mech, blocked, stuck, n


@njit(cache=True, error_model="numpy", fastmath=_FM)
def integrate_gp(input_kind, p, gp, times, values, interp, t_start, t_end, y0, mech0, blocked0, fixed, diode,
                 stop_at_rest, rtol, atol, h_max, max_steps, record, cap, stack0, n_stack0, direction0):
    """Integrate the RAM-GP hybrid automaton from ``t_start`` to ``t_end``.

    Arguments as :func:`softlanding.sim.kernel.integrate` (without ``model``), plus ``gp`` (the
    packed Preisach vector of :meth:`softlanding.model.preisach.PreisachParameters.pack`), the
    reversal memory ``stack0[:n_stack0]`` of H_e [A/m] (its capacity is ``stack0.shape[0]``) and the
    initial direction ``direction0`` (±1.0).

    Returns
    -------
    tuple
        The 11 outputs of kernel.integrate, then (stack, n_stack, direction, n_reversals, n_wipes).
    """
    q = np.zeros(N_Q)
    qp = _prepare(p)
    for j in range(qp.shape[0]):
        q[j] = qp[j]
    stack = stack0.copy()
    n_stack = n_stack0
    q[P_MAG_DIRECTION] = 1.0 if direction0 >= 0.0 else -1.0
    _set_branch(q, stack, n_stack)
    n_rev = 0
    n_wipe = 0

    y = np.zeros(NY)
    for n in range(NX):
        y[n] = y0[n]
    ynew = np.zeros(NY)
    yerr = np.zeros(NY)
    ytmp = np.zeros(NY)
    K = np.zeros((7, NY))
    g_old = np.zeros(NG)
    g_new = np.zeros(NG)
    gtmp = np.zeros(NG)
    which = np.zeros(NG, dtype=np.bool_)
    sc = np.zeros(NX)
    c0 = cap if record else 1
    t_out = np.empty(c0)
    Y_out = np.empty((c0, NX))
    m_out = np.empty(c0, dtype=np.int64)
    i_out = np.empty(c0)
    v_out = np.empty(c0)
    n_out = 0
    ccap = 16
    contacts = np.empty((ccap, 4))
    n_contacts = 0
    impact_energy = 0.0
    bounce_counter = 0

    mech = mech0
    blocked = blocked0
    stuck = False
    t = t_start
    n_knots = times.shape[0]
    k = -1
    while k + 1 < n_knots and times[k + 1] <= t:
        k += 1
    u0, slope, tu0 = _input_at(times, values, interp, t, k)
    status = STATUS_OK
    mech, blocked, stuck, n_stack = _pick_modes_gp(q, gp, input_kind, fixed, diode, y, u0 + slope * (t - tu0),
                                                   mech, blocked, stuck, stack, n_stack)
    if n_stack < 0:
        status = STATUS_STACK_FULL
        n_stack = stack.shape[0]

    n_acc = 0
    n_rej = 0
    n_rhs = 0
    h = -1.0
    h_next = -1.0
    need_k1 = True
    tiny = 1e-13
    do_record = record
    g_valid = False
    stop_now = False
    while status == STATUS_OK:
        if do_record:
            if n_out >= t_out.shape[0]:
                newcap = 2 * t_out.shape[0]
                t2 = np.empty(newcap)
                Y2 = np.empty((newcap, NX))
                m2 = np.empty(newcap, dtype=np.int64)
                i2 = np.empty(newcap)
                v2 = np.empty(newcap)
                t2[:n_out] = t_out[:n_out]
                Y2[:n_out] = Y_out[:n_out]
                m2[:n_out] = m_out[:n_out]
                i2[:n_out] = i_out[:n_out]
                v2[:n_out] = v_out[:n_out]
                t_out, Y_out, m_out, i_out, v_out = t2, Y2, m2, i2, v2
            t_out[n_out] = t
            for n in range(NX):
                Y_out[n_out, n] = y[n]
            m_out[n_out] = mech + (3 if blocked else 0)
            uu = u0 + slope * (t - tu0)
            de1, de2, ii, vc, Rg_, dRg_ = _electrical_gp(q, gp, input_kind, blocked, y[0], y[1], y[2], y[3], uu)
            i_out[n_out] = ii
            v_out[n_out] = vc
            n_out += 1
        do_record = record
        if t >= t_end - tiny or stop_now:
            break
        if k + 1 < n_knots and times[k + 1] <= t + tiny:
            while k + 1 < n_knots and times[k + 1] <= t + tiny:
                k += 1
            u0, slope, tu0 = _input_at(times, values, interp, t, k)
            dir_before = q[P_MAG_DIRECTION]
            mech, blocked, stuck, n_stack = _pick_modes_gp(q, gp, input_kind, fixed, diode, y,
                                                           u0 + slope * (t - tu0), mech, blocked, stuck,
                                                           stack, n_stack)
            if q[P_MAG_DIRECTION] != dir_before:
                n_rev += 1
            if n_stack < 0:
                status = STATUS_STACK_FULL
                n_stack = stack.shape[0]
                break
            need_k1 = True
            g_valid = False
            continue
        t_stop = t_end
        if k + 1 < n_knots and times[k + 1] < t_stop:
            t_stop = times[k + 1]
        if need_k1:
            _flow_gp(q, gp, input_kind, mech, blocked, stuck, fixed, t, y, u0, slope, tu0, K[0])
            n_rhs += 1
            need_k1 = False
        if h <= 0.0:
            for n in range(NX):
                sc[n] = atol[n] + rtol * abs(y[n])
            d0 = _norm(y, sc)
            d1 = _norm(K[0], sc)
            h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
            h0 = min(h0, t_stop - t)
            for n in range(NY):
                ytmp[n] = y[n] + h0 * K[0, n]
            _flow_gp(q, gp, input_kind, mech, blocked, stuck, fixed, t + h0, ytmp, u0, slope, tu0, K[1])
            n_rhs += 1
            for n in range(NX):
                yerr[n] = K[1, n] - K[0, n]
            d2 = _norm(yerr, sc) / h0
            if d1 <= 1e-15 and d2 <= 1e-15:
                h1 = max(1e-6, h0 * 1e-3)
            else:
                h1 = (0.01 / max(d1, d2)) ** 0.2
            h = min(100.0 * h0, h1, h_max)
        hit_stop = False
        while True:
            if n_acc + n_rej >= max_steps:
                status = STATUS_MAX_STEPS
                break
            if h >= t_stop - t:
                h = t_stop - t
                hit_stop = True
            else:
                hit_stop = False
            if h < 1e-15 * max(1e-3, abs(t)) and not hit_stop:
                status = STATUS_STEP_UNDERFLOW
                break
            for st in range(1, 7):
                for n in range(NY):
                    acc = 0.0
                    for j in range(st):
                        acc += _A[st, j] * K[j, n]
                    ytmp[n] = y[n] + h * acc
                if st == 6:
                    for n in range(NY):
                        ynew[n] = ytmp[n]
                _flow_gp(q, gp, input_kind, mech, blocked, stuck, fixed, t + _CC[st] * h, ytmp, u0, slope, tu0,
                         K[st])
            n_rhs += 6
            for n in range(NX):
                acc = 0.0
                for j in range(7):
                    acc += _EE[j] * K[j, n]
                yerr[n] = h * acc
                sc[n] = atol[n] + rtol * max(abs(y[n]), abs(ynew[n]))
            err = _norm(yerr, sc)
            if not (err == err):
                err = 1e10
            if err <= 1.0:
                n_acc += 1
                fac = 10.0 if err == 0.0 else min(10.0, 0.9 * err ** -0.2)
                h_next = min(h * fac, h_max)
                if hit_stop and h_next < h:
                    h_next = h
                break
            n_rej += 1
            h = h * max(0.2, 0.9 * err ** -0.2)
        if status != STATUS_OK:
            break
        for n in range(NY):
            if not math.isfinite(ynew[n]):
                status = STATUS_NONFINITE
        if status != STATUS_OK:
            break
        vsign = 1.0
        if y[1] < 0.0:
            vsign = -1.0
        elif y[1] == 0.0 and K[0, 1] < 0.0:
            vsign = -1.0
        if not g_valid:
            _guards_gp(q, gp, input_kind, mech, blocked, stuck, fixed, diode, vsign, t, y, u0, slope, tu0, g_old)
        _guards_gp(q, gp, input_kind, mech, blocked, stuck, fixed, diode, vsign, t + h, ynew, u0, slope, tu0, g_new)
        any_event = False
        for j in range(NG):
            which[j] = g_new[j] < 0.0 and g_old[j] >= 0.0
            if (not which[j]) and g_old[j] == 0.0 and j < 2 and mech == MECH_MOTION and not stuck:
                which[j] = True
            if which[j]:
                any_event = True
        ev_j = -1
        theta = 1.0
        if any_event:
            theta, ev_j = _locate_gp(q, gp, input_kind, mech, blocked, stuck, fixed, diode, vsign, t, y, K, h,
                                     u0, slope, tu0, g_old, g_new, which, ytmp, gtmp)
        if ev_j >= 0:
            _dense(y, K, h, theta, ytmp)
            t = t + theta * h
            for n in range(NY):
                y[n] = ytmp[n]
            need_k1 = True
            g_valid = False
            h = h_next
            if ev_j == 4:
                n_stack = _reverse(q, gp, y, stack, n_stack)
                n_rev += 1
                if n_stack < 0:
                    status = STATUS_STACK_FULL
                    n_stack = stack.shape[0]
            elif ev_j == 5:
                n_stack = _wipe(q, stack, n_stack)
                n_wipe += 1
            elif ev_j == 3:
                if blocked:
                    blocked = False
                else:
                    blocked = True
                    if q[P_KEDDY] == 0.0:
                        y[2] = 0.0
            elif mech == MECH_MOTION and stuck:
                if ev_j == 2:
                    stuck = False
            elif mech == MECH_MOTION and ev_j == 2:
                y[1] = 0.0
                f = _net_rest_force(MODEL_JA, q, input_kind, y[0], y[2], y[3], u0 + slope * (t - tu0))
                if abs(f) <= q[P_FC]:
                    stuck = True
            elif mech == MECH_MOTION:
                if ev_j == 0:
                    z_c = q[P_ZMIN]
                    rest_mode = MECH_LOWER
                else:
                    z_c = q[P_ZMAX]
                    rest_mode = MECH_UPPER
                v_before = y[1]
                if n_contacts >= ccap:
                    c2 = np.empty((2 * ccap, 4))
                    c2[:n_contacts] = contacts[:n_contacts]
                    contacts = c2
                    ccap = 2 * ccap
                contacts[n_contacts, 0] = t
                contacts[n_contacts, 1] = z_c
                contacts[n_contacts, 2] = v_before
                contacts[n_contacts, 3] = bounce_counter
                n_contacts += 1
                y[0] = z_c
                v_after = -q[P_GAMMA] * v_before
                if q[P_GAMMA] == 0.0 or abs(v_after) < BOUNCE_REST_SPEED:
                    impact_energy += 0.5 * q[P_M] * v_before * v_before
                    y[1] = 0.0
                    mech = rest_mode
                    bounce_counter = 0
                    mech, blocked, stuck, n_stack = _pick_modes_gp(q, gp, input_kind, fixed, diode, y,
                                                                   u0 + slope * (t - tu0), mech, blocked, stuck,
                                                                   stack, n_stack)
                    if n_stack < 0:
                        status = STATUS_STACK_FULL
                        n_stack = stack.shape[0]
                    if stop_at_rest and mech != MECH_MOTION:
                        stop_now = True
                else:
                    impact_energy += 0.5 * q[P_M] * (v_before * v_before - v_after * v_after)
                    y[1] = v_after
                    bounce_counter += 1
            else:
                mech = MECH_MOTION
                y[1] = 0.0
                bounce_counter = 0
            continue
        t = t + h
        if hit_stop:
            t = t_stop
        for n in range(NY):
            y[n] = ynew[n]
            K[0, n] = K[6, n]
        for j in range(NG):
            g_old[j] = g_new[j]
        g_valid = True
        h = h_next

    energy = np.zeros(N_ENERGY)
    energy[0] = y[I_ETERM]
    energy[1] = y[I_ERES]
    energy[2] = y[I_EEDDY]
    energy[3] = y[I_EDAMP]
    energy[4] = y[I_EFRIC]
    energy[5] = y[I_ECORE]
    energy[6] = impact_energy
    yf = np.zeros(NX)
    for n in range(NX):
        yf[n] = y[n]
    stats = np.zeros(3, dtype=np.int64)
    stats[0] = n_acc
    stats[1] = n_rej
    stats[2] = n_rhs
    return (status, t_out[:n_out], Y_out[:n_out], m_out[:n_out], i_out[:n_out], v_out[:n_out],
            contacts[:n_contacts], energy, yf, mech + (3 if blocked else 0), stats,
            stack, n_stack, q[P_MAG_DIRECTION], n_rev, n_wipe)
