"""Flatness feedforward (4.42)-(4.59): independent checks by simulation, finite differences, the
optimal trajectory's own current, and the infeasible case (4.47)/(4.50)."""

import numpy as np
import pytest

from softlanding.model import preset
from softlanding.control.flatness import (
    CurrentParametrization,
    FlatnessWarning,
    MotionReference,
    THETA_NAMES,
    denormalize,
    flatness_current,
    flatness_current_theta,
    normalize,
    theta_bounds,
    theta_nominal,
)
from softlanding.errors import ParameterError
from softlanding.sim import simulate


@pytest.fixture(scope="module")
def valve():
    return preset("thesis-table-3.1").with_overrides(z_max=1.4e-3)


@pytest.fixture(scope="module")
def pos(valve):
    from softlanding.design import solve_optimal

    return {op: solve_optimal(valve, op, "pos") for op in ("making", "breaking")}


@pytest.mark.parametrize("op", ["making", "breaking"])
def test_nominal_plant_tracks_reference(valve, pos, op):
    ref = MotionReference.from_optimal(pos[op])
    cp = CurrentParametrization.for_actuator(valve, ref, sample_period=5e-6)
    sig = cp.signal(np.zeros(cp.dim))
    r = simulate(
        valve, sig, input="current", operation=op, hold_voltage=cp.hold_current * valve.R, t_end=cp.t_end(), rtol=1e-9
    )
    t_on = cp.transition_time + cp.settle_time
    m = (r.time > t_on) & (r.time < t_on + 0.95 * ref.duration)
    err = np.abs(r.position[m] - np.interp(r.time[m] - t_on, ref.time, ref.z))
    assert err.max() < 2e-6  # open loop, exact model: the armature follows the flat output
    # the landing is the reference's (POS arrives at z_min with |v| of a few cm/s, << ~1.5 m/s open loop)
    assert abs(r.contacts[0].velocity) == pytest.approx(abs(ref.v[-1]), rel=0.05)


def test_phi_dot_is_time_derivative_of_phi(valve):
    ref = MotionReference.quintic("making", valve.z_min, valve.z_max, 3e-3, n=20001)
    out = flatness_current(valve, ref)
    fd = np.gradient(out["phi"], ref.time)
    sl = slice(100, -100)
    assert np.allclose(out["phi_dot"][sl], fd[sl], rtol=1e-3, atol=1e-3 * np.abs(out["phi_dot"]).max())
    # force balance (4.42b) with the sign of (2.19): m y'' = F_pas - R_g' phi^2 / 2
    # (docs/thesis-corrections.md#c-4-42b-force-sign)
    from softlanding.model.reluctance import gap_reluctance_d1

    y = out["y"]
    d1 = np.array([gap_reluctance_d1(z, valve.R_g0, valve.dR_g0, valve.k1, valve.k2) for z in y])
    lhs = valve.m_mov * out["y_ddot"]
    rhs = valve.k_sp * (valve.z_sp - y) - valve.c_f * out["y_dot"] - 0.5 * d1 * out["phi"] ** 2
    assert np.allclose(lhs, rhs, atol=1e-9)


def test_matches_pos_current(valve, pos):
    tr = pos["making"]
    ref = MotionReference.from_optimal(tr)
    out = flatness_current(valve, ref)
    assert out["report"].feasible
    assert np.max(np.abs(out["current"] - tr.i)) < 2e-3 * np.max(tr.i)


def test_linear_transformation(valve):
    ref = MotionReference.quintic("making", valve.z_min, valve.z_max, 3e-3)
    out = flatness_current(valve, ref, y0=1.3e-3, yf=0.5e-3)
    assert out["y"][0] == pytest.approx(1.3e-3) and out["y"][-1] == pytest.approx(0.5e-3)
    yp = (0.5e-3 - 1.3e-3) / (ref.zf - ref.z0)
    assert np.allclose(out["y_dot"], yp * ref.v) and np.allclose(out["y_dddot"], yp * ref.jerk)


def test_infeasible_reported_with_interval_and_zero_flux(valve):
    # a breaking motion that accelerates faster than the spring can push: needs a repelling force
    ref = MotionReference.quintic("breaking", valve.z_min, valve.z_max, 0.6e-3)
    with pytest.warns(FlatnessWarning, match=r"fails on \[") as w:
        out = flatness_current(valve, ref)
    rep = out["report"]
    assert not rep.feasible and rep.intervals
    a, b = rep.intervals[0]
    inside = (ref.time >= a) & (ref.time <= b)
    assert np.all(out["current"][inside] == 0.0) and np.all(out["phi"][inside] == 0.0)  # (4.50)
    # outside the intervals the condition holds: a positive flux
    bad = np.zeros(ref.time.size, bool)
    for a, b in rep.intervals:
        bad |= (ref.time >= a) & (ref.time <= b)
    assert np.all(out["phi"][~bad] > 0)
    assert "ms" in str(w[0].message)


def test_normalization_and_bounds(valve):
    ref = MotionReference.quintic("making", valve.z_min, valve.z_max, 3e-3)
    th = theta_nominal(valve, ref)
    lb, ub = theta_bounds(th, valve.z_max - valve.z_min)
    lz = valve.z_max - valve.z_min
    assert ub[0] - th[0] == pytest.approx(0.1 * lz) and ub[2] == pytest.approx(1.1 * th[2])  # (4.61), (4.62)
    assert np.allclose(normalize(th, lb, ub), 0.0)
    assert np.allclose(normalize(lb, lb, ub), -1.0) and np.allclose(normalize(ub, lb, ub), 1.0)  # (4.51)
    x = np.linspace(-1, 1, 9)
    assert np.allclose(normalize(denormalize(x, lb, ub), lb, ub), x)
    assert th[THETA_NAMES.index("k_sp_r")] == pytest.approx(valve.k_sp / valve.m_mov)


def test_bad_input(valve):
    ref = MotionReference.quintic("making", valve.z_min, valve.z_max, 3e-3)
    cp = CurrentParametrization.for_actuator(valve, ref)
    with pytest.raises(ParameterError, match="9 finite entries|entries"):
        cp.signal(np.zeros(3))
    with pytest.raises(ParameterError, match="strictly increasing"):
        MotionReference(
            np.r_[0, 0, 1, 2, 3, 4.0], np.linspace(1, 0.5, 6), np.zeros(6), np.zeros(6), np.zeros(6), "making"
        )
    with pytest.raises(ParameterError, match="move down"):
        MotionReference.quintic("breaking", valve.z_min, valve.z_max, 3e-3).__class__(
            ref.time, ref.z[::-1], ref.v, ref.a, ref.jerk, "making"
        )
    with pytest.raises(ParameterError, match="theta"):
        flatness_current_theta(np.full(9, np.nan), np.ones(4), ref)


def test_full_cycle_holding_currents(valve):
    ref = MotionReference.quintic("making", valve.z_min, valve.z_max, 3e-3)
    cp = CurrentParametrization.for_actuator(valve, ref, hold_current=0.9)
    t, v, t_on, _ = cp.signal_knots(np.zeros(cp.dim))
    assert v[0] == 0.0 and v[-1] == pytest.approx(0.9)  # de-energized before, held closed after
    assert np.all(np.diff(t) > 0) and np.all(v >= 0)
    ref_b = MotionReference.quintic("breaking", valve.z_min, valve.z_max, 3e-3)
    cb = CurrentParametrization.for_actuator(valve, ref_b, hold_current=0.9)
    # a quintic breaking motion asks for a negative magnetic force while the spring accelerates the
    # armature: reported, with the zero-flux fallback (4.50) there
    with pytest.warns(FlatnessWarning, match="fails on"):
        t, v, _, _ = cb.signal_knots(np.zeros(cb.dim))
    assert v[0] == pytest.approx(0.9) and v[-1] == 0.0
