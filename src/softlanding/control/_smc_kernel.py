"""Compiled kernels of the sampled-data sliding-mode loop (Chapter 5): array in, array out, no I/O.

* :func:`switching_law` - the hybrid law (5.19)-(5.20) with the expert rules (5.31);
* :func:`sampled_closed_loop` - the zero-order-hold loop of Fig. 5.1: the decision is taken at the
  sampling instants only, from the state there, and held while the compiled event-driven
  integrator :func:`softlanding.sim.kernel.integrate` advances the RAM-FK automaton to the next
  sampling instant (impacts, lift-offs and diode switching located exactly inside the interval).
  The whole loop runs inside numba: no Python call per sample.

The user-facing API (validation, trajectories, result objects) is
:mod:`softlanding.control.sliding_mode`.
"""

import numpy as np
from numba import njit

from ..model.forces import magnetic_force, passive_force
from ..model.reluctance import gap_reluctance_and_d1
from ..model.saturation import core_mmf_fk
from ..sim import kernel as K

# final-stop codes passed to the compiled law: z_f of the operation in progress
STOP_NONE = 0
STOP_LOWER = K.MECH_LOWER  # z_f = z_min (making)
STOP_UPPER = K.MECH_UPPER  # z_f = z_max (breaking)


@njit(cache=True)
def switching_law(s, phi, q_mech, final_stop, u_max, use_flux_sign):
    """Voltage [V] of the hybrid sliding-mode law (5.19)-(5.20) with the expert rules (5.31).

    Parameters
    ----------
    s : float
        Sliding variable (5.4) [m/s³].
    phi : float
        Magnetic flux [Wb]; only its sign is used. sgn(0) is taken as +1, so that a de-energized
        coil can be energized (with sgn(0) = 0 the law could never leave φ = 0).
    q_mech : int
        Mechanical mode of Fig. 5.1: 1 at rest on z_min, 2 in motion, 3 at rest on z_max.
    final_stop : int
        Final position z_f of the operation in progress: 1 (z_f = z_min, making), 3 (z_f = z_max,
        breaking) or 0 (none: no expert rule).
    u_max : float
        Switching amplitude [V], > 0.
    use_flux_sign : bool
        False when the current is non-negative (diode), so that φ ≥ 0 and sgn(φ) = +1.

    Returns
    -------
    float
        u_max sgn(φ) if the armature rests on z_f = z_min; 0 if it rests on z_f = z_max;
        otherwise u_max sgn_q(s) sgn(φ) with sgn_q(s) = −1 if s < 0 or (s = 0 and q = 1), else +1.
    """
    sphi = 1.0
    if use_flux_sign and phi < 0.0:
        sphi = -1.0
    if q_mech == 1 and final_stop == 1:
        return u_max * sphi
    if q_mech == 3 and final_stop == 3:
        return 0.0
    if s < 0.0 or (s == 0.0 and q_mech == 1):
        sq = -1.0
    else:
        sq = 1.0
    return u_max * sq * sphi


@njit(cache=True)
def measured_acceleration(p, mech, z, v, phi):
    """Acceleration a [m/s²] the controller reads: f_v(x) (5.3a) in motion, 0 at rest on a stop."""
    if mech != K.MECH_MOTION:
        return 0.0
    Rg, dRg = gap_reluctance_and_d1(z, p[K.P_RG0], p[K.P_DRG0], p[K.P_K1], p[K.P_K2])
    return (passive_force(z, v, p[K.P_KSP], p[K.P_ZSP], p[K.P_CF], p[K.P_FC]) + magnetic_force(dRg, phi)) / p[K.P_M]


@njit(cache=True)
def sampled_closed_loop(p, t_samples, z_ref, v_ref, a_ref, final_stop, land, u_max, rho1, rho2, use_flux_sign,
                        diode, substeps, y0, mech0, blocked0, rtol, atol, max_steps):
    """Sampled-data closed loop: decide u at every t_k, hold it, advance the plant with the kernel.

    Parameters
    ----------
    p : float64[N_PARAMS]
        Packed RAM-FK parameters (:func:`softlanding.sim.simulate.pack_parameters`).
    t_samples : float64[n + 1]
        Sampling instants t_0 < ... < t_n; the loop ends at t_n.
    z_ref, v_ref, a_ref : float64[n]
        Reference at t_0 .. t_{n-1} [m, m/s, m/s²].
    final_stop : int64[n]
        z_f of the operation in progress at t_k (STOP_LOWER, STOP_UPPER or STOP_NONE).
    land : bool[n]
        Treat an armature in motion as if it rested on ``final_stop`` (optional extension, applied
        after the motion time); all False for the law of the thesis.
    u_max, rho1, rho2 : float
        Amplitude [V] and poles [1/s] of (5.4), (5.19).
    use_flux_sign : bool
        Use sgn(φ) in the law (False with a non-negative current).
    diode : bool
        Six-mode automaton with the diode (Fig. 3.2).
    substeps : int
        Records per sampling period (the held voltage is the same).
    y0 : float64[4], mech0 : int, blocked0 : bool
        Initial state z, v, φ, 0 and discrete mode.
    rtol, atol, max_steps
        Integrator settings of :func:`softlanding.sim.kernel.integrate` (per sub-interval).

    Returns
    -------
    tuple
        (status, failed_sample, T, Y[:, 3] (z, v, φ), U, I, Q, A, S, contacts[m, 4]): records at every
        sub-instant t_k + j T_s/substeps and at the final time, with the voltage held from that
        instant on; A and S are the measured acceleration and the sliding variable (5.4) at each
        sampling instant; contact rows are (time, position, velocity before impact, bounce index).
    """
    n = z_ref.shape[0]
    n_rec = n * substeps + 1
    T = np.empty(n_rec)
    Y = np.empty((n_rec, 3))
    U = np.empty(n_rec)
    I = np.empty(n_rec)
    Q = np.empty(n_rec, dtype=np.int64)
    A = np.zeros(n)
    S = np.zeros(n)
    ccap = 16
    contacts = np.empty((ccap, 4))
    nc = 0
    times = np.zeros(1)
    values = np.zeros(1)
    gp = np.zeros(10)  # RAM-GP arguments, unused by RAM-FK
    stack = np.zeros(0)
    y = np.zeros(4)
    for q in range(3):
        y[q] = y0[q]
    mech = mech0
    blocked = blocked0
    den = p[K.P_N] * p[K.P_N] + p[K.P_R] * p[K.P_KEDDY]
    status = 0
    failed = -1
    r = 0
    u = 0.0
    for k in range(n):
        t_k = t_samples[k]
        z = y[0]
        v = y[1]
        phi = y[2]
        a = measured_acceleration(p, mech, z, v, phi)
        s = (a - a_ref[k]) + (rho1 + rho2) * (v - v_ref[k]) + rho1 * rho2 * (z - z_ref[k])
        q_law = mech
        if land[k] and mech == K.MECH_MOTION:
            q_law = final_stop[k]
        u = switching_law(s, phi, q_law, final_stop[k], u_max, use_flux_sign)
        A[k] = a
        S[k] = s
        dt = (t_samples[k + 1] - t_k) / substeps
        for j in range(substeps):
            ts = t_k + j * dt
            te = t_samples[k + 1] if j == substeps - 1 else t_k + (j + 1) * dt
            T[r] = ts
            Y[r, 0] = y[0]
            Y[r, 1] = y[1]
            Y[r, 2] = y[2]
            U[r] = u
            Rg, dRg = gap_reluctance_and_d1(y[0], p[K.P_RG0], p[K.P_DRG0], p[K.P_K1], p[K.P_K2])
            th = Rg * y[2] + core_mmf_fk(y[2], p[K.P_RC0], p[K.P_PHISAT])
            I[r] = 0.0 if blocked else (p[K.P_N] * th + p[K.P_KEDDY] * u) / den
            Q[r] = mech + (3 if blocked else 0)
            r += 1
            times[0] = ts
            values[0] = u
            res = K.integrate(K.MODEL_FK, K.INPUT_VOLTAGE, p, gp, times, values, K.INTERP_PREVIOUS, ts, te, y, mech,
                              blocked, False, diode, False, rtol, atol, np.inf, max_steps, False, 1, stack, 0, 1.0)
            if res.status != 0:
                status = res.status
                failed = k
                break
            cts = res.contacts
            for c in range(cts.shape[0]):
                if nc >= ccap:
                    c2 = np.empty((2 * ccap, 4))
                    c2[:nc] = contacts[:nc]
                    contacts = c2
                    ccap *= 2
                for q in range(4):
                    contacts[nc, q] = cts[c, q]
                nc += 1
            yf = res.final_state
            for q in range(4):
                y[q] = yf[q]
            qf = res.final_mode
            blocked = qf > 3
            mech = qf - 3 if blocked else qf
        if status != 0:
            break
    if status == 0:
        T[r] = t_samples[n]
        Y[r, 0] = y[0]
        Y[r, 1] = y[1]
        Y[r, 2] = y[2]
        U[r] = u
        Rg, dRg = gap_reluctance_and_d1(y[0], p[K.P_RG0], p[K.P_DRG0], p[K.P_K1], p[K.P_K2])
        th = Rg * y[2] + core_mmf_fk(y[2], p[K.P_RC0], p[K.P_PHISAT])
        I[r] = 0.0 if blocked else (p[K.P_N] * th + p[K.P_KEDDY] * u) / den
        Q[r] = mech + (3 if blocked else 0)
        r += 1
    return status, failed, T[:r], Y[:r], U[:r], I[:r], Q[:r], A, S, contacts[:nc]


