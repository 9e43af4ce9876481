"""Sliding-mode position control of Chapter 5: trajectories, convergence bound, sampled-data loop, CLI.

The reference quantities (5.34), (5.36), (5.8b), (5.8c), (5.37) are checked against independent
computations built from the physics functions: finite differences of the trajectory, root finding
on the force balance, finite differences of f_v in φ and of φ_ref in time.
"""

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq
from typer.testing import CliRunner

from softlanding.model import preset
from softlanding.control import (
    SlidingModeController,
    acceleration_drift,
    convergence_bound,
    input_gain,
    monte_carlo_bound,
    reference_flux,
    reference_magnetic_force,
    reference_signals,
    reference_voltage,
    simulate_closed_loop,
    simulate_closed_loop_reference,
    switching_law,
)
from softlanding.design import (
    Operation,
    PiecewiseQuinticTrajectory,
    TabulatedTrajectory,
    quintic_coefficients,
    quintic_cycle,
)
from softlanding.errors import ParameterError
from softlanding.model import core_mmf_fk, gap_reluctance, gap_reluctance_d1, magnetic_force, passive_force
from softlanding.sim import simulate

VALVE = preset("thesis-table-3.1").with_overrides(z_max=1.4e-3)
STROKE = VALVE.z_max - VALVE.z_min


# ----------------------------------------------------------------------------- independent model
def f_v(a, z, v, phi):
    """Acceleration in motion from the physics functions, (2.18)/(2.19)/(3.40a)."""
    dRg = gap_reluctance_d1(z, a.R_g0, a.dR_g0, a.k1, a.k2)
    return (passive_force(z, v, a.k_sp, a.z_sp, a.c_f, a.f_coulomb) + magnetic_force(dRg, phi)) / a.m_mov


def f_phi(a, z, phi):
    """Flux drift of (2.13) with u = 0: −R Θ / (N² + R k_eddy), Θ = R_g φ + F_c(φ)."""
    th = gap_reluctance(z, a.R_g0, a.dR_g0, a.k1, a.k2) * phi + core_mmf_fk(phi, a.R_c0, a.phi_sat)
    return -a.R * th / (a.N**2 + a.R * a.k_eddy)


def phi_by_root(a, z, v, acc):
    """φ ≥ 0 with f_v(z, v, φ) = acc, by Brent's method."""
    return brentq(lambda p: f_v(a, z, v, p) - acc, 0.0, a.phi_sat * 0.999, xtol=1e-18, rtol=1e-14)


# ----------------------------------------------------------------------------- trajectories
def test_quintic_boundary_conditions():
    t0, tf, z0, zf = 1e-3, 5e-3, 1.4e-3, 0.399e-3
    c = quintic_coefficients(t0, tf, z0, zf)
    P = np.polynomial.Polynomial(c)
    tau = tf - t0
    for der, (at0, atf) in enumerate(((z0, zf), (0.0, 0.0), (0.0, 0.0))):
        Pd = P.deriv(der) if der else P
        assert Pd(0.0) == pytest.approx(at0, abs=1e-12)
        assert Pd(tau) == pytest.approx(atf, abs=1e-9 * 10 ** (3 * der))
    # the cycle uses the same polynomial
    traj = PiecewiseQuinticTrajectory([Operation("making", 0.0, t0, tf, tf + 1e-3, z0, zf)])
    t = np.linspace(t0, tf, 7)
    assert np.allclose(traj.z_ref(t), P(t - t0), rtol=0, atol=1e-15)
    assert np.allclose(traj.jerk_ref(t), P.deriv(3)(t - t0), rtol=1e-9)


def test_quintic_cycle_timeline_and_derivatives():
    tau = 4e-3
    traj = quintic_cycle(tau, actuator=VALVE)
    mk, br = traj.operations
    assert (mk.kind, br.kind) == ("making", "breaking")
    assert (mk.t0, mk.tf, mk.t_end) == pytest.approx((tau / 4, 5 * tau / 4, 3 * tau / 2))
    assert (br.t_begin, br.t0, br.tf, br.t_end) == pytest.approx((3 * tau / 2, 7 * tau / 4, 11 * tau / 4, 3 * tau))
    assert traj.t_end == pytest.approx(3 * tau)
    # rests are exact, both ends of each motion have v = a = 0 (5.32)
    for t, z in (
        (0.0, VALVE.z_max),
        (mk.t0, VALVE.z_max),
        (mk.tf, VALVE.z_min),
        (br.t0, VALVE.z_min),
        (br.tf, VALVE.z_max),
        (3 * tau, VALVE.z_max),
    ):
        zz, vv, aa, _ = traj.evaluate(t)
        assert isinstance(zz, float)
        assert zz == z and abs(vv) < 1e-12 and abs(aa) < 1e-9
    # v, a, jerk are the derivatives of z (central differences)
    t = np.linspace(0.1e-3, 11.9e-3, 301)
    h = 1e-7
    z = lambda x: traj.z_ref(x)
    assert np.allclose((z(t + h) - z(t - h)) / (2 * h), traj.v_ref(t), atol=1e-6)
    assert np.allclose((traj.v_ref(t + h) - traj.v_ref(t - h)) / (2 * h), traj.a_ref(t), atol=1e-3)
    inside = np.array([(mk.t0 + h < x < mk.tf - h) or (br.t0 + h < x < br.tf - h) for x in t])
    fd_j = (traj.a_ref(t + h) - traj.a_ref(t - h)) / (2 * h)
    assert np.allclose(fd_j[inside], traj.jerk_ref(t)[inside], rtol=1e-5, atol=1.0)
    assert np.all(traj.jerk_ref(t)[~inside & ((t < mk.t0) | (t > br.tf))] == 0.0)
    # z_f of the operation in progress
    assert traj.final_position(1e-3) == VALVE.z_min and traj.final_position(8e-3) == VALVE.z_max
    assert list(traj.final_position(np.array([0.0, 5.9e-3, 6.1e-3]))) == [VALVE.z_min, VALVE.z_min, VALVE.z_max]


def test_tabulated_trajectory_through_the_same_interface():
    ref = quintic_cycle(4e-3, actuator=VALVE)
    t = np.linspace(0.0, ref.t_end, 2401)
    tab = TabulatedTrajectory(t, ref.z_ref(t), ref.operations)
    tt = np.linspace(0.2e-3, 11.8e-3, 97)
    assert np.allclose(tab.z_ref(tt), ref.z_ref(tt), atol=1e-9)
    assert np.allclose(tab.v_ref(tt), ref.v_ref(tt), atol=1e-4)
    b = convergence_bound(VALVE, tab)
    assert b.feasible and b.u_max_required == pytest.approx(convergence_bound(VALVE, ref).u_max_required, rel=0.05)


# ----------------------------------------------------------------------------- reference signals
TIMES = np.array([0.5e-3, 1.3e-3, 2.2e-3, 3.1e-3, 4.6e-3, 5.5e-3, 7.3e-3, 8.2e-3, 9.0e-3, 10.4e-3, 11.5e-3])


def test_reference_magnetic_force_matches_finite_differences():
    traj = quintic_cycle(4e-3, actuator=VALVE)
    h = 2e-7
    z = traj.z_ref(TIMES)
    zp, zm = traj.z_ref(TIMES + h), traj.z_ref(TIMES - h)
    acc = (zp - 2 * z + zm) / h**2
    vel = (zp - zm) / (2 * h)
    expected = VALVE.m_mov * acc - (VALVE.k_sp * (VALVE.z_sp - z) - VALVE.c_f * vel)
    F = reference_magnetic_force(VALVE, z, traj.v_ref(TIMES), traj.a_ref(TIMES))
    assert np.allclose(F, expected, rtol=1e-6, atol=1e-6)
    assert np.all(F < 0)  # attracting everywhere for 4 ms


def test_reference_flux_solves_the_force_balance():
    traj = quintic_cycle(4e-3, actuator=VALVE)
    z, v, a, _ = traj.evaluate(TIMES)
    phi = reference_flux(VALVE, z, reference_magnetic_force(VALVE, z, v, a))
    phi_root = np.array([phi_by_root(VALVE, zi, vi, ai) for zi, vi, ai in zip(z, v, a)])
    assert np.allclose(phi, phi_root, rtol=1e-9)
    assert np.allclose(
        reference_flux(VALVE, z, reference_magnetic_force(VALVE, z, v, a), sign=-1), -phi_root, rtol=1e-9
    )
    # no flux produces a repelling force
    assert np.isnan(reference_flux(VALVE, np.array([1e-3]), np.array([0.1]))).all()


def test_input_gain_and_drift_match_finite_differences():
    traj = quintic_cycle(4e-3, actuator=VALVE)
    z, v, a, _ = traj.evaluate(TIMES)
    phi = np.array([phi_by_root(VALVE, zi, vi, ai) for zi, vi, ai in zip(z, v, a)])
    B_phi = VALVE.N / (VALVE.N**2 + VALVE.R * VALVE.k_eddy)
    for zi, vi, pi, Ba, fa in zip(z, v, phi, input_gain(VALVE, z, phi), acceleration_drift(VALVE, z, v, phi)):
        hp, hz, hv = 1e-12, 1e-10, 1e-7
        dfdphi = (f_v(VALVE, zi, vi, pi + hp) - f_v(VALVE, zi, vi, pi - hp)) / (2 * hp)
        dfdz = (f_v(VALVE, zi + hz, vi, pi) - f_v(VALVE, zi - hz, vi, pi)) / (2 * hz)
        dfdv = (f_v(VALVE, zi, vi + hv, pi) - f_v(VALVE, zi, vi - hv, pi)) / (2 * hv)
        # (5.8c): B_a = −(∂f_v/∂φ) B_φ ; (5.8b): f_a = ∂f_v/∂x · f(x)
        assert Ba == pytest.approx(-dfdphi * B_phi, rel=1e-6)
        assert fa == pytest.approx(
            dfdz * vi + dfdv * f_v(VALVE, zi, vi, pi) + dfdphi * f_phi(VALVE, zi, pi), rel=1e-5, abs=1e-3
        )


def test_reference_voltage_drives_the_reference_flux():
    """u_ref (5.37) equals (dφ_ref/dt − f_φ(x_ref)) / B_φ from the flux equation (2.13)."""
    traj = quintic_cycle(4e-3, actuator=VALVE)
    z, v, a, j = traj.evaluate(TIMES)
    phi = reference_flux(VALVE, z, reference_magnetic_force(VALVE, z, v, a))
    u = reference_voltage(VALVE, z, v, phi, j)
    h = 1e-8
    B_phi = VALVE.N / (VALVE.N**2 + VALVE.R * VALVE.k_eddy)
    for t, ui, zi, pi in zip(TIMES, u, z, phi):
        ph = [phi_by_root(VALVE, *traj.evaluate(t + s * h)[:3]) for s in (-1, 1)]
        dphi = (ph[1] - ph[0]) / (2 * h)
        assert ui == pytest.approx((dphi - f_phi(VALVE, zi, pi)) / B_phi, rel=1e-4, abs=1e-4)
    # at rest: the steady-state voltage R ι of the holding flux
    zr, _, _, _ = traj.evaluate(0.0)
    sig = reference_signals(VALVE, traj, times=np.array([0.0]))
    th = gap_reluctance(zr, VALVE.R_g0, VALVE.dR_g0, VALVE.k1, VALVE.k2) * sig["phi_ref"][0] + core_mmf_fk(
        sig["phi_ref"][0], VALVE.R_c0, VALVE.phi_sat
    )
    assert sig["u_ref"][0] == pytest.approx(VALVE.R * th / VALVE.N, rel=1e-9)


@pytest.mark.parametrize("kind", ["making", "breaking"])
def test_reference_voltage_reproduces_the_trajectory_in_open_loop(kind):
    """u_ref (5.37) applied open loop by the hybrid simulator from x_ref(t0) retraces z_ref (5.32)."""
    from softlanding.sim import piecewise_linear

    traj = quintic_cycle(4e-3, actuator=VALVE)
    op = [o for o in traj.operations if o.kind == kind][0]
    t = np.linspace(op.t0, op.tf, 4001)
    sig = reference_signals(VALVE, traj, times=t)
    r = simulate(
        VALVE,
        piecewise_linear(t - op.t0, sig["u_ref"]),
        initial_state=(op.z0, 0.0, sig["phi_ref"][0], 0.0),
        t_end=op.tf - op.t0,
        rtol=1e-10,
    )
    err = np.abs(r.position - traj.z_ref(r.time + op.t0))
    assert err.max() < 1e-4 * STROKE
    assert abs(r.position[-1] - op.zf) < 1e-4 * STROKE


# ----------------------------------------------------------------------------- the bound
def test_bound_reproduces_the_thesis():
    b4 = convergence_bound(VALVE, quintic_cycle(4e-3, actuator=VALVE))
    b5 = convergence_bound(VALVE, quintic_cycle(5e-3, actuator=VALVE))
    assert b4.feasible and b5.feasible
    assert b4.u_max_required == pytest.approx(45.56, rel=0.10)
    assert b5.u_max_required == pytest.approx(35.82, rel=0.10)
    assert b4.u_max_required > b5.u_max_required
    # (5.38)-(5.41) by hand: max|v_ref| = 15/8 h/τ, max|a_ref| = 10/√3 h/τ², corrected pairing of (5.39)
    h, tau = STROKE, 4e-3
    eps = 6000.0 * 0.1 * (10 / math.sqrt(3) * h / tau**2) + 9e6 * 0.1 * (15 / 8 * h / tau)
    assert b4.eps_max == pytest.approx(eps, rel=1e-6)
    assert b4.u_max_required == pytest.approx(b4.max_abs_u_ref + (b4.eps_max + 1e5) / b4.min_abs_Ba, rel=1e-12)
    # the extrema agree with a dense evaluation of the reference signals
    sig = reference_signals(VALVE, quintic_cycle(4e-3, actuator=VALVE), n_points=60001)
    assert b4.max_abs_u_ref == pytest.approx(np.max(np.abs(sig["u_ref"])), rel=1e-4)
    assert b4.min_abs_Ba == pytest.approx(np.min(sig["B_a"]), rel=1e-4)
    assert b4.parameters["z_max"] == 1.4e-3 and b4.parameters["m_mov"] == VALVE.m_mov


def test_three_ms_is_infeasible_in_breaking():
    b = convergence_bound(VALVE, quintic_cycle(3e-3, actuator=VALVE))
    assert not b.feasible and math.isinf(b.u_max_required)
    assert b.infeasible_operations == ["breaking"]
    assert b.max_F_mag_ref > 0
    iv = b.infeasible_intervals[0]
    assert iv["operation"] == "breaking" and 1.75 < iv["t_start"] / 3e-3 < 2.0 < iv["t_end"] / 3e-3 < 2.25


def test_monte_carlo_worst_case():
    traj = quintic_cycle(5e-3, actuator=VALVE)
    mc = monte_carlo_bound(VALVE, traj, n_samples=12, spread=0.05, seed=1, n_points=2001)
    nominal = mc["nominal"]["u_max_required"]
    assert mc["u_max_required"] >= nominal and mc["feasible_fraction"] == 1.0
    # measured: the worst of 12 draws at 5 % spread needs 3.3 % more than the nominal (40.03 V against
    # 38.73 V); bound 15 %
    assert mc["u_max_required"] <= 1.15 * nominal
    zero = monte_carlo_bound(VALVE, traj, n_samples=2, spread=0.0, n_points=20001)
    assert zero["u_max_required"] == pytest.approx(nominal, rel=1e-6)
    # the worst sample is reproduced by a direct evaluation with its parameters, all within ±5 %
    worst = mc["worst_parameters"]
    assert set(worst) == set(mc["fields"])
    assert all(abs(worst[f] / getattr(VALVE, f) - 1.0) <= 0.05 for f in worst)
    direct = convergence_bound(
        VALVE.with_overrides(**worst),
        traj,
        n_points=2001,
        refine=False,
        v_err_max=mc["nominal"]["v_err_max"],
        a_err_max=mc["nominal"]["a_err_max"],
    ).u_max_required
    assert max(direct, nominal) == pytest.approx(mc["u_max_required"], rel=1e-12)
    assert mc["quantiles"]["50%"] <= mc["quantiles"]["99%"] <= mc["u_max_required"]
    with pytest.raises(ParameterError, match="n_samples"):
        monte_carlo_bound(VALVE, traj, n_samples=0)
    with pytest.raises(ParameterError, match="spread"):
        monte_carlo_bound(VALVE, traj, n_samples=2, spread=1.5)


# ----------------------------------------------------------------------------- the law
def test_switching_law_cases():
    U = 50.0
    assert switching_law(1.0, 1e-6, 2, 0, U, True) == U
    assert switching_law(-1.0, 1e-6, 2, 0, U, True) == -U
    assert switching_law(1.0, -1e-6, 2, 0, U, True) == -U  # sgn(φ)
    assert switching_law(1.0, -1e-6, 2, 0, U, False) == U  # non-negative current: sgn(φ) = +1
    assert switching_law(0.0, 1e-6, 1, 3, U, True) == -U  # sgn_q(0) = −1 at q = 1 (5.20)
    assert switching_law(0.0, 1e-6, 3, 1, U, True) == U  # sgn_q(0) = +1 at q ≠ 1
    assert switching_law(0.0, 0.0, 3, 1, U, True) == U  # sgn(0) = +1: the coil can be energized
    assert switching_law(-5.0, 1e-6, 1, 1, U, True) == U  # (5.31) held on z_f = z_min
    assert switching_law(5.0, 1e-6, 3, 3, U, True) == 0.0  # (5.31) released on z_f = z_max
    c = SlidingModeController(U)
    assert c.action(-1.0, 1e-6, 2) == -U
    assert c.surface(1e-6, 0.0, 0.0, 0.0, 0.0, 0.0) == pytest.approx(9.0)


# ----------------------------------------------------------------------------- closed loop
@pytest.fixture(scope="module")
def baseline():
    mk = simulate(VALVE, 50.0, operation="making", record=False).first_contact.velocity
    br = simulate(VALVE, 0.0, operation="breaking", record=False).first_contact.velocity
    return {"making": mk, "breaking": br}


@pytest.fixture(scope="module")
def loop_1mhz():
    traj = quintic_cycle(4e-3, actuator=VALVE)
    return simulate_closed_loop(VALVE, traj, SlidingModeController(50.0), 1e-6)


def test_closed_loop_1mhz_tracks_and_lands_softly(loop_1mhz):
    r = loop_1mhz
    assert r.max_tracking_error < 0.01 * STROKE
    s = r.summary()
    br = s["operations"]["breaking"]
    mk = s["operations"]["making"]
    assert br["landed"] and abs(br["contact_velocity"]) < 0.05
    for op in (mk, br):
        assert op["equivalent_contact_velocity"] < 0.05
    # the making operation ends on z_min or hovering within a micrometre of it (sampling offset)
    assert (mk["landed"] and abs(mk["contact_velocity"]) < 0.05) or mk["residual_gap"] < 1e-6
    assert s["equivalent_contact_velocity"] < 0.05
    # switching decisions only at the sampling instants: the held voltage is piecewise constant on them
    assert np.all(np.isin(r.voltage, (-50.0, 0.0, 50.0)))
    assert np.allclose(np.diff(r.time[:-1]), 1e-6)


def test_making_hover_gap_matches_the_sampling_analysis(loop_1mhz):
    """Without the landing extension the making ends hovering at z̃ = T_s f_a(x_hold) / (ρ₁ρ₂) above z_min."""
    r = loop_1mhz
    phi_hold = reference_flux(
        VALVE, np.array([VALVE.z_min]), reference_magnetic_force(VALVE, np.array([VALVE.z_min]), 0.0, 0.0)
    )
    f_a = acceleration_drift(VALVE, np.array([VALVE.z_min]), np.array([0.0]), phi_hold)[0]
    mk = r.trajectory.operations[0]
    late = (r.time > mk.tf + 0.25e-3) & (r.time < mk.t_end)
    gap = np.mean(r.position[late]) - VALVE.z_min
    assert r.landing("making") is None
    assert gap == pytest.approx(1e-6 * f_a / 3000.0**2, rel=0.05)
    assert np.mean(r.surface[late[:-1]]) == pytest.approx(1e-6 * f_a, rel=0.05)


def test_closed_loop_1mhz_with_landing_rule():
    traj = quintic_cycle(4e-3, actuator=VALVE)
    r = simulate_closed_loop(VALVE, traj, SlidingModeController(50.0, land_after_motion=True), 1e-6)
    assert r.max_tracking_error < 0.01 * STROKE
    for kind in ("making", "breaking"):
        assert r.landing(kind) is not None and abs(r.contact_velocity(kind)) < 0.05


def test_closed_loop_10khz_beats_uncontrolled(baseline):
    traj = quintic_cycle(4e-3, actuator=VALVE)
    r = simulate_closed_loop(VALVE, traj, SlidingModeController(50.0), 1e-4)
    assert baseline["making"] == pytest.approx(-1.572, rel=0.05)
    assert baseline["breaking"] == pytest.approx(0.873, rel=0.05)
    for kind in ("making", "breaking"):
        # it lands (a run that never reaches the stop has no impact and an equivalent velocity of 0,
        # which would beat any baseline); measured at 10 kHz: |v| = 0.025 m/s making, 0.156 breaking
        c = r.landing(kind)
        assert c is not None, f"{kind}: the armature never landed"
        assert 0 < abs(c.velocity) < abs(baseline[kind])
        assert 0 < r.equivalent_contact_velocity(kind) < abs(baseline[kind])
    # coarser sampling is worse than 1 MHz
    assert r.max_tracking_error > 1e-6


def test_compiled_loop_matches_the_scipy_loop():
    """The compiled loop against simulate_closed_loop_reference (solve_ivp per sample, Python law)."""
    traj = quintic_cycle(4e-3, actuator=VALVE)
    ctrl = SlidingModeController(50.0)
    fast = simulate_closed_loop(VALVE, traj, ctrl, 1e-5)
    slow = simulate_closed_loop_reference(VALVE, traj, ctrl, 1e-5)
    assert fast.time.shape == slow.time.shape
    differ = np.flatnonzero(fast.voltage != slow.voltage)
    n = differ[0] if differ.size else fast.time.size
    # a decision can only flip where s is within round-off of 0; it must not happen in the making
    assert n > 0.9 * fast.time.size, f"decisions differ from t = {fast.time[n]:.6g} s"
    assert np.max(np.abs(fast.position[:n] - slow.position[:n])) < 1e-9
    assert np.max(np.abs(fast.flux[:n] - slow.flux[:n])) < 1e-11
    assert np.allclose(fast.surface[: n - 1], slow.surface[: n - 1], rtol=1e-5, atol=1e-2)
    # every operation that lands before the first flipped decision is compared (measured here: no
    # decision flips, equivalent velocities agree to 1.3e-5 making, 1.1e-6 breaking); the making
    # always has its impacts before a flip
    t_flip = fast.time[n] if differ.size else math.inf
    compared = []
    for kind in ("making", "breaking"):
        cs = fast.operation_contacts(kind)
        if cs and max(c.time for c in cs) < t_flip:
            assert fast.equivalent_contact_velocity(kind) == pytest.approx(
                slow.equivalent_contact_velocity(kind), rel=1e-4, abs=1e-6
            )
            compared.append(kind)
    assert "making" in compared


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"u_max": 0.0}, "u_max"),
        ({"u_max": -5.0}, "u_max"),
        ({"u_max": 50.0, "rho1": 0.0}, "rho1"),
        ({"u_max": 50.0, "rho2": -1.0}, "rho2"),
    ],
)
def test_bad_controller_arguments(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        SlidingModeController(**kwargs)


def test_bad_bound_and_loop_arguments():
    traj = quintic_cycle(4e-3, actuator=VALVE)
    with pytest.raises(ParameterError, match="eta"):
        convergence_bound(VALVE, traj, eta=0.0)
    with pytest.raises(ParameterError, match="rho1"):
        convergence_bound(VALVE, traj, rho1=-1.0)
    with pytest.raises(ParameterError, match="tau_mov"):
        quintic_cycle(0.0, actuator=VALVE)
    with pytest.raises(ParameterError, match="sample_period"):
        simulate_closed_loop(VALVE, traj, SlidingModeController(50.0), 5e-3)
    with pytest.raises(ParameterError, match="sample_period"):
        simulate_closed_loop(VALVE, traj, SlidingModeController(50.0), -1e-6)
    outside = quintic_cycle(4e-3, z_min=VALVE.z_min, z_max=1.6e-3)
    with pytest.raises(ParameterError, match="trajectory"):
        convergence_bound(VALVE, outside)
    with pytest.raises(ParameterError, match="trajectory"):
        simulate_closed_loop(VALVE, outside, SlidingModeController(50.0), 1e-5)
    below = quintic_cycle(4e-3, z_min=0.3e-3, z_max=VALVE.z_max)
    with pytest.raises(ParameterError, match=r"trajectory.*z_min"):
        simulate_closed_loop_reference(VALVE, below, SlidingModeController(50.0), 1e-5)
    # a tabulated trajectory that overshoots the stop between its samples
    t = np.linspace(0.0, 4e-3, 41)
    z = VALVE.z_max - 0.5 * STROKE * (1 - np.cos(np.pi * t / 4e-3)) * 1.05
    tab = TabulatedTrajectory(t, z, [Operation("making", 0.0, 0.0, 4e-3, 4e-3, VALVE.z_max, float(z[-1]))])
    with pytest.raises(ParameterError, match="trajectory"):
        convergence_bound(VALVE, tab)
    with pytest.raises(ParameterError, match=r"operations\[0\].zf"):
        TabulatedTrajectory(t, z, [Operation("making", 0.0, 0.0, 4e-3, 4e-3, VALVE.z_max, VALVE.z_min)])
    for bad in (float("nan"), float("inf"), "x"):
        with pytest.raises(ParameterError, match="u_max"):
            SlidingModeController(bad)
    with pytest.raises(ParameterError, match="eta"):
        convergence_bound(VALVE, traj, eta=float("nan"))


# ----------------------------------------------------------------------------- CLI
def _cli():
    from softlanding.cli import app  # registers the smc sub-app (cli.py imports cli_smc at its end)

    return app


def test_cli_convergence_and_simulate(tmp_path):
    runner = CliRunner()
    app = _cli()
    r = runner.invoke(
        app,
        [
            "smc",
            "convergence",
            "--actuator",
            "thesis-table-3.1",
            "--set",
            "z_max=1.4e-3",
            "--tau-mov",
            "4e-3",
            "--json",
        ],
    )
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert {"u_max_required", "feasible", "max_abs_u_ref", "min_abs_Ba"} <= out.keys()
    assert out["feasible"] and out["u_max_required"] == pytest.approx(45.56, rel=0.1)
    r = runner.invoke(app, ["smc", "convergence", "--tau-mov", "3e-3", "--json"])
    assert r.exit_code == 0 and json.loads(r.output)["feasible"] is False
    r = runner.invoke(app, ["smc", "simulate", "--tau-mov", "4e-3", "--u-max", "50", "--sample-rate", "1e5", "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.output)
    assert set(s["operations"]) == {"making", "breaking"} and s["equivalent_contact_velocity"] < 0.1


def test_cli_sweep_json_and_plot(tmp_path):
    fig = tmp_path / "sweep.png"
    r = CliRunner().invoke(_cli(), ["smc", "sweep", "--periods", "2e-6,1e-4", "--json", "--plot", str(fig)])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    rows = out["rows"]
    assert [row["sample_period"] for row in rows] == [2e-6, 1e-4]
    assert rows[0]["max_tracking_error_relative"] < rows[1]["max_tracking_error_relative"] < 1.0
    assert out["baseline"]["making"] < 0 < out["baseline"]["breaking"]
    assert fig.stat().st_size > 1000


@pytest.mark.parametrize(
    "args, word",
    [
        (["simulate", "--u-max", "0"], "--u-max"),
        (["simulate", "--u-max", "-3"], "--u-max"),
        (["simulate", "--sample-rate", "100"], "--sample-rate"),
        (["simulate", "--rho1", "0"], "rho1"),
        (["sweep", "--periods", "1e-6,5e-3"], "--periods"),
        (["sweep", "--periods", "1e-6,abc"], "--periods"),
        (["sweep", "--u-max", "0"], "--u-max"),
        (["convergence", "--tau-mov", "0"], "--tau-mov"),
        (["convergence", "--tau-mov", "4e-3", "--set", "m_mov=-1"], "m_mov"),
        (["convergence", "--tau-mov", "4e-3", "--eta", "-1"], "eta"),
        (["convergence", "--tau-mov", "4e-3", "--rho2", "0"], "rho2"),
    ],
)
def test_cli_bad_input_is_one_line(args, word):
    r = CliRunner().invoke(_cli(), ["smc", *args])
    assert r.exit_code == 2
    assert "error:" in r.output and word in r.output and "Traceback" not in r.output


def test_cli_fresh_process_entry_point():
    """``python -m softlanding.cli smc ...`` imports cleanly (no circular import) and fails with one line."""
    import subprocess
    import sys

    p = subprocess.run(
        [sys.executable, "-m", "softlanding.cli", "smc", "convergence", "--tau-mov", "4e-3", "--eta", "0"],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2, p.stderr
    assert p.stderr.count("\n") == 1 and "eta" in p.stderr and "Traceback" not in p.stderr
