"""The compiled sampled-data sliding-mode loop of Chapter 5: the control law at the sampling instants.

* :func:`switching_law` - the hybrid law (5.19)-(5.20) with the expert rules (5.31);
* :func:`measured_acceleration` - the acceleration the controller reads, f_v(x) (5.3a);
* :func:`sampled_closed_loop` - the zero-order-hold loop of Fig. 5.1: the decision is taken at the
  sampling instants only, from the state there, and held while the plant
  (:func:`softlanding.sim.sampled_plant.advance`, the compiled event-driven RAM-FK automaton) is advanced
  to the next sampling instant (impacts, lift-offs and diode switching located exactly inside the
  interval). The whole loop runs inside numba: no Python call per sample.

The user-facing API (validation, trajectories, result objects) is
:mod:`softlanding.control.sliding_mode`.
"""

import numpy as np
from numba import njit

from ..model.forces import magnetic_force, passive_force
from ..model.reluctance import gap_reluctance_and_d1
from ..sim import layout as L
from ..sim.sampled_plant import OK, advance, append_contacts, record, trajectory_buffers

# final-stop codes passed to the compiled law: z_f of the operation in progress
STOP_NONE = 0
STOP_LOWER = L.MECH_LOWER  # z_f = z_min (making)
STOP_UPPER = L.MECH_UPPER  # z_f = z_max (breaking)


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
    if mech != L.MECH_MOTION:
        return 0.0
    Rg, dRg = gap_reluctance_and_d1(z, p[L.P_RG0], p[L.P_DRG0], p[L.P_K1], p[L.P_K2])
    return (passive_force(z, v, p[L.P_KSP], p[L.P_ZSP], p[L.P_CF], p[L.P_FC]) + magnetic_force(dRg, phi)) / p[L.P_M]


@njit(cache=True)
def sampled_closed_loop(
    plant, state, t_samples, z_ref, v_ref, a_ref, final_stop, land, u_max, rho1, rho2, use_flux_sign, substeps
):
    """Sampled-data closed loop: decide u at every t_k, hold it, advance the plant to t_k+1.

    Parameters
    ----------
    plant : HeldInputPlant
        The RAM-FK plant (:func:`softlanding.sim.sampled_plant.held_input_plant`, voltage input, with or
        without the diode automaton of Fig. 3.2; its tolerances apply per sub-interval).
    state : PlantState
        Initial state (z, v, φ, 0) and mode (:func:`softlanding.sim.sampled_plant.plant_state`); advanced
        in place.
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
    substeps : int
        Records per sampling period (the held voltage is the same).

    Returns
    -------
    tuple
        (status, failed_sample, trajectory, A, S, contacts[m, 4]): ``trajectory`` a
        SampledTrajectory with records at every sub-instant t_k + j T_s/substeps and at the final
        time, the voltage held from that instant on; A and S are the measured acceleration and the
        sliding variable (5.4) at each sampling instant; contact rows are (time, position, velocity
        before impact, bounce index).
    """
    n = z_ref.shape[0]
    traj = trajectory_buffers(n * substeps + 1)
    A = np.zeros(n)
    S = np.zeros(n)
    contacts = np.empty((16, 4))
    nc = 0
    status = OK
    failed = -1
    r = 0
    u = 0.0
    y = state.y
    for k in range(n):
        t_k = t_samples[k]
        q = state.mode[0]
        mech = q - 3 if q > 3 else q
        a = measured_acceleration(plant.p, mech, y[0], y[1], y[2])
        s = (a - a_ref[k]) + (rho1 + rho2) * (y[1] - v_ref[k]) + rho1 * rho2 * (y[0] - z_ref[k])
        q_law = mech
        if land[k] and mech == L.MECH_MOTION:
            q_law = final_stop[k]
        u = switching_law(s, y[2], q_law, final_stop[k], u_max, use_flux_sign)
        A[k] = a
        S[k] = s
        dt = (t_samples[k + 1] - t_k) / substeps
        for j in range(substeps):
            ts = t_k + j * dt
            te = t_samples[k + 1] if j == substeps - 1 else t_k + (j + 1) * dt
            record(traj, r, ts, plant, state, u)
            r += 1
            res = advance(plant, state, ts, te, u)
            if res.status != OK:
                status = res.status
                failed = k
                break
            contacts, nc = append_contacts(contacts, nc, res.contacts)
        if status != OK:
            break
    if status == OK:
        record(traj, r, t_samples[n], plant, state, u)
        r += 1
    return status, failed, r, traj, A, S, contacts[:nc]
