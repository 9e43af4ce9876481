"""The compiled sensorless sampled-data loop: the sliding-mode law of Chapter 5 on a real-time EKF estimate.

At every sampling instant t_k the controller receives only what a real board measures: the coil
current ι(t_k) (plus probe noise and ADC quantization), the voltage it held over [t_k−1, t_k] and,
optionally, the contact state q_k (6.9). One step of the EKF with projection of Section 6.3.1
(:func:`softlanding.estimation.kernels.ekf_step`, the very step the offline filter
:func:`softlanding.estimation.kernels.forward_pass` calls per sample) turns them into x̂_k|k; the
law (5.4), (5.19)-(5.20), (5.31) (:func:`softlanding.control._sampled_loop.switching_law`) acts on

* ẑ = z_min + l_z ẑ#_k, v̂ = l_z (ẑ#_k − ẑ#_k−1)/T_s (6.11) (+ l_z â# T_s/2 with ``lag_compensation``:
  the mean velocity over the last period is T_s/2 old),
* â = l_z f_v#(x̂_k) (the acceleration of the estimator's model (6.10), e_F included; 0 at rest),
* sgn(λ̂) for sgn(φ), and the rest mode from the contact signal (or, without it, from ẑ# on a limit).

Eddy currents: the estimator's current output (6.2) has no eddy-current term, while the RAM-FK
current (2.15) ι = (N θ + k_eddy u)/(N² + R k_eddy) jumps with every switching of the law. With
g = k_eddy/N² and κ = R g, (2.15) and (2.1) give exactly ι = (h + g u)/(1 + κ) and
λ̇ = (u − R h)/(1 + κ) with h = θ/N the current of (6.2); so the filter of (6.2), (6.13) is exact
for the eddy-current model when it receives h = (1 + κ) ι − g u, the voltage u/(1 + κ) and the
resistance R/(1 + κ) (``eddy_gain`` g, ``eddy_kappa`` κ; 0 switches the compensation off).

With ``feedback = FEEDBACK_EXACT`` the law uses the true state instead (the loop of
:func:`softlanding.control._sampled_loop.sampled_closed_loop`) while the estimator runs beside it
on the same measurements. The plant is advanced by :func:`softlanding.sim.sampled_plant.advance`.
"""

import math

import numpy as np
from numba import njit, prange

from ..estimation.kernels import NX as EX
from ..estimation.kernels import STATUS_OK as EST_OK
from ..estimation.kernels import VARIANT_FULL, ekf_step, transition, transition_case
from ..sim import layout as L
from ..sim.sampled_plant import OK, advance, append_contacts, coil_current, plant_state_arrays, plant_with_row
from ._sampled_loop import measured_acceleration, switching_law

FEEDBACK_EXACT = 0
FEEDBACK_ESTIMATE = 1

#: estimator outcome codes beyond those of :mod:`softlanding.estimation.kernels` (1..3)
EST_OUTSIDE = 4  # z# before the projection more than one stroke outside [0, 1]

_P_TS = 7
_P_ZMIN = 12
_P_LZ = 13


@njit(cache=True, error_model="numpy")
def estimate_signals(est_p, x, lag_compensation, xo, F):
    """(ẑ [m], v̂ [m/s], â [m/s²]) of the estimate ``x`` (module docstring); â in the motion law."""
    Ts = est_p[_P_TS]
    lz = est_p[_P_LZ]
    transition(VARIANT_FULL, 2, x, 0.0, est_p, xo, F)
    a_s = (xo[0] - 2.0 * x[0] + x[1]) / (Ts * Ts)
    v_s = (x[0] - x[1]) / Ts
    if lag_compensation:
        v_s += 0.5 * Ts * a_s
    return est_p[_P_ZMIN] + lz * x[0], lz * v_s, lz * a_s


@njit(cache=True, error_model="numpy")
def sensorless_closed_loop(
    plant,
    state,
    t_samples,
    s_ref,
    ds_ref,
    dds_ref,
    z_low,
    stroke,
    final_stop,
    land,
    u_max,
    rho1,
    rho2,
    use_flux_sign,
    feedback,
    est_p,
    Qs,
    q_select,
    r_current,
    landing,
    x0,
    P0,
    noise,
    adc_step,
    use_contact,
    lag_compensation,
    eddy_gain,
    eddy_kappa,
):
    """Sampled-data sliding-mode loop with the EKF inside; see the module docstring.

    Parameters
    ----------
    plant, state : HeldInputPlant, PlantState
        As in :func:`softlanding.control._sampled_loop.sampled_closed_loop` (state advanced in place).
    t_samples : float64[n + 1]
        Sampling instants.
    s_ref, ds_ref, dds_ref : float64[n]
        The reference normalized to the stroke: z_ref = ``z_low`` + ``stroke`` s_ref, v_ref =
        ``stroke`` ds_ref, a_ref = ``stroke`` dds_ref [m, m/s, m/s²] (one table for every valve).
    final_stop, land : int64[n], bool[n]
        As in the sampled loop.
    u_max, rho1, rho2, use_flux_sign : float, float, float, bool
        The law (5.4), (5.19).
    feedback : int
        FEEDBACK_EXACT or FEEDBACK_ESTIMATE.
    est_p, Qs, q_select, r_current, landing, x0, P0
        The estimator: packed model (16,), Q per operation (n_q, 5, 5) selected per sample, σ_ι²
        of R (6.50), landing convention, initial mean and covariance at t_0.
    noise : float64[n]
        Probe noise added to the current at each sample [A].
    adc_step : float
        Quantization step of the current [A] (0: none): ι_meas = adc_step round(ι/adc_step).
    use_contact : bool
        Whether the contact signal q_k is measured (else q_k = 2 for the filter and the rest mode
        comes from ẑ#).
    lag_compensation : bool
        Add T_s/2 â to the velocity estimate.
    eddy_gain, eddy_kappa : float
        Eddy-current compensation of the filter's inputs (0, 0: none): g = k_eddy/N² [1/Ω·…] and
        κ = R g of (2.15); the filter receives the current h = (1 + κ) ι − g u and the voltage
        u/(1 + κ) (its model's R must then be R/(1 + κ), see
        :class:`softlanding.estimation.RealTimeEstimator`).

    Returns
    -------
    tuple
        (status, failed_sample, est_status, est_sample, contacts[m, 4], X (n, 5) the estimates
        x̂_k|k, vc (n,) and cur (n,) the voltage over [t_k−1, t_k] and the current the filter
        received, q (n,) the contact signal given to the filter, Z (n, 4) the true (z, v, φ, mode)
        at t_k, U (n,) the held voltage from t_k, ZE (n, 3) (ẑ, v̂, â), RAW (n,) the measured
        current (noise and quantization, before the eddy compensation)).
    """
    n = s_ref.shape[0]
    X = np.full((n, EX), np.nan)
    VC = np.zeros(n)
    CUR = np.zeros(n)
    RAW = np.zeros(n)
    QC = np.full(n, 2, dtype=np.int64)
    Z = np.zeros((n, 4))
    U = np.zeros(n)
    ZE = np.full((n, 3), np.nan)
    contacts = np.empty((16, 4))
    nc = 0
    x = x0.copy()
    P = P0.copy()
    xb = np.empty(EX)
    Pb = np.empty((EX, EX))
    F = np.empty((EX, EX))
    T = np.empty((EX, EX))
    W = np.empty((4, EX))
    xo = np.empty(EX)
    status = OK
    failed = -1
    est_status = EST_OK
    est_k = -1
    est_alive = True
    u = 0.0
    y = state.y
    for k in range(n):
        q = state.mode[0]
        mech = q - 3 if q > 3 else q
        # ---- what the board measures at t_k
        cur = coil_current(plant, state, u) + noise[k]
        if adc_step > 0.0:
            cur = adc_step * math.floor(cur / adc_step + 0.5)
        RAW[k] = cur
        VC[k] = u / (1.0 + eddy_kappa)
        CUR[k] = (1.0 + eddy_kappa) * cur - eddy_gain * u
        QC[k] = mech if use_contact else 2
        # ---- the estimator
        if k > 0 and est_alive:
            st, prior, z_un = ekf_step(
                VARIANT_FULL,
                transition_case(QC, k, landing),
                est_p,
                Qs,
                q_select[k],
                r_current,
                VC[k],
                CUR[k],
                QC[k],
                x,
                P,
                xb,
                Pb,
                F,
                T,
                W,
            )
            if st == EST_OK and not (-1.0 <= z_un <= 2.0):
                st = EST_OUTSIDE
            if st != EST_OK:
                est_alive = False
                est_status = st
                est_k = k - 1 if prior else k
        if est_alive:
            for i in range(EX):
                X[k, i] = x[i]
            zh, vh, ah = estimate_signals(est_p, x, lag_compensation, xo, F)
            ZE[k, 0] = zh
            ZE[k, 1] = vh
            ZE[k, 2] = ah
        Z[k, 0] = y[0]
        Z[k, 1] = y[1]
        Z[k, 2] = y[2]
        Z[k, 3] = q
        z_ref = z_low + stroke * s_ref[k]
        v_ref = stroke * ds_ref[k]
        a_ref = stroke * dds_ref[k]
        # ---- the law
        if feedback == FEEDBACK_EXACT:
            zz = y[0]
            vv = y[1]
            aa = measured_acceleration(plant.p, mech, y[0], y[1], y[2])
            phi = y[2]
            q_est = mech
        else:
            if not est_alive:
                status = -1
                failed = k
                break
            if use_contact:
                q_est = mech
            else:
                q_est = L.MECH_LOWER if x[0] <= 0.0 else (L.MECH_UPPER if x[0] >= 1.0 else L.MECH_MOTION)
            zz = ZE[k, 0]
            vv = ZE[k, 1]
            aa = ZE[k, 2] if q_est == L.MECH_MOTION else 0.0
            phi = x[2]
        s = (aa - a_ref) + (rho1 + rho2) * (vv - v_ref) + rho1 * rho2 * (zz - z_ref)
        q_law = q_est
        if land[k] and q_est == L.MECH_MOTION:
            q_law = final_stop[k]
        u = switching_law(s, phi, q_law, final_stop[k], u_max, use_flux_sign)
        U[k] = u
        res = advance(plant, state, t_samples[k], t_samples[k + 1], u)
        if res.status != OK:
            status = res.status
            failed = k
            break
        contacts, nc = append_contacts(contacts, nc, res.contacts)
    return status, failed, est_status, est_k, contacts[:nc], X, VC, CUR, QC, Z, U, ZE, RAW


@njit(cache=True, parallel=True, error_model="numpy")
def sensorless_batch(
    plant,
    Prow,
    Wrow,
    t_samples,
    s_ref,
    ds_ref,
    dds_ref,
    final_stop,
    land,
    op_index,
    u_max,
    rho1,
    rho2,
    use_flux_sign,
    feedback,
    EP,
    Qs,
    q_select,
    r_current,
    landing,
    X0,
    noise,
    adc_step,
    use_contact,
    lag_compensation,
    eddy_gain,
    eddy_kappa,
    max_contacts,
    out_status,
    out_contacts,
    out_nc,
    out_err,
    out_final_mode,
):
    """:func:`sensorless_closed_loop` for every valve (row of ``Prow``/``Wrow``, estimator row of
    ``EP``, ``X0``, noise row), in parallel; the valve starts at rest on its z_max, de-energized.

    Outputs per valve ``r``: ``out_status[r]`` = (plant status or −1 for a stopped estimate, failed
    sample, estimator status, its sample); ``out_contacts[r, :max_contacts]`` and ``out_nc[r]``
    (all impacts counted, the first ``max_contacts`` stored); ``out_err[r, op]`` = (max |z − z_ref|,
    Σ (z − z_ref)², samples, max |ẑ − z|, Σ (ẑ − z)²) over the samples of operation ``op``
    (``op_index`` ≥ 0); ``out_final_mode[r, op]`` the mechanical mode at the last sample of the
    operation.
    """
    n_valves = Prow.shape[0]
    n = s_ref.shape[0]
    n_ops = out_err.shape[1]
    for r in prange(n_valves):
        pl = plant_with_row(plant, Prow[r], Wrow[r])
        y0 = np.zeros(L.NX)
        y0[0] = Prow[r, L.P_ZMAX]
        st = plant_state_arrays(y0, L.MECH_UPPER, plant.model)
        z_low = Prow[r, L.P_ZMIN]
        stroke = Prow[r, L.P_ZMAX] - Prow[r, L.P_ZMIN]
        P0 = np.zeros((EX, EX))
        out = sensorless_closed_loop(
            pl,
            st,
            t_samples,
            s_ref,
            ds_ref,
            dds_ref,
            z_low,
            stroke,
            final_stop,
            land,
            u_max,
            rho1,
            rho2,
            use_flux_sign,
            feedback,
            EP[r],
            Qs,
            q_select,
            r_current,
            landing,
            X0[r],
            P0,
            noise[r],
            adc_step,
            use_contact,
            lag_compensation,
            eddy_gain,
            eddy_kappa,
        )
        status, failed, est_status, est_k, C, X, VC, CUR, QC, Z, U, ZE, RAW = out
        out_status[r, 0] = status
        out_status[r, 1] = failed
        out_status[r, 2] = est_status
        out_status[r, 3] = est_k
        nc = C.shape[0]
        out_nc[r] = nc
        for c in range(min(nc, max_contacts)):
            for j in range(4):
                out_contacts[r, c, j] = C[c, j]
        for o in range(n_ops):
            for j in range(5):
                out_err[r, o, j] = 0.0
            out_final_mode[r, o] = 0
        n_run = n if status == OK else failed
        for k in range(n_run):
            o = op_index[k]
            if o < 0:
                continue
            e = abs(Z[k, 0] - (z_low + stroke * s_ref[k]))
            if e > out_err[r, o, 0]:
                out_err[r, o, 0] = e
            out_err[r, o, 1] += e * e
            out_err[r, o, 2] += 1.0
            ee = abs(ZE[k, 0] - Z[k, 0])
            if ee > out_err[r, o, 3] or not math.isfinite(ee):
                out_err[r, o, 3] = ee
            out_err[r, o, 4] += ee * ee
            qm = int(Z[k, 3])
            out_final_mode[r, o] = qm - 3 if qm > 3 else qm
