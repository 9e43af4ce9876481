"""RAM-JA flatness feedforward (control/feedforward.py): independent checks.

The feedforward is checked on an actuator other than the Chapter 6 one (the Chapter 2 valve of
Table 2.2 with its Table 2.4b core): the force balance (2.19)/(2.24) by the physics functions,
φ̇ by finite differences, and the compiled RAM-JA simulator driven by the feedforward voltage
(its position must follow the prescribed motion). The Chapter 6 reference built from it is pinned
in tests/test_chapter6.py.
"""

import numpy as np
import pytest

from softlanding.control.feedforward import RamJaFeedforward
from softlanding.design.polynomial import quintic_motion
from softlanding.errors import ParameterError, SimulationError
from softlanding.model import gap_reluctance_d1, preset

VALVE = preset("thesis-table-2.2")
Z0, ZF, TAU, T_RAMP = VALVE.z_max, 2e-4, 3e-3, 1e-3


def motion(t):
    dz, v, a, j = quintic_motion((t - T_RAMP) / TAU, ZF - Z0, TAU)
    return Z0 + float(dz), float(v), float(a), float(j)


@pytest.fixture(scope="module")
def ff():
    return RamJaFeedforward(VALVE)


def test_motion_flux_balances_the_forces(ff):
    a = VALVE
    for t in np.linspace(T_RAMP, T_RAMP + TAU, 13)[1:-1]:
        z, v, acc, jerk = motion(t)
        phi, dphi = ff.motion_flux(z, v, acc, jerk)
        f_mag = -0.5 * gap_reluctance_d1(z, a.R_g0, a.dR_g0, a.k1, a.k2) * phi**2
        assert a.m_mov * acc == pytest.approx(a.k_sp * (a.z_sp - z) - a.c_f * v + f_mag, rel=1e-10, abs=1e-12)
        # φ̇ by central differences along the motion (step 1e-7 s: truncation ~1e-9 relative)
        h = 1e-7
        num = (ff.motion_flux(*motion(t + h))[0] - ff.motion_flux(*motion(t - h))[0]) / (2 * h)
        assert dphi == pytest.approx(num, rel=1e-6)


def test_feedforward_voltage_moves_the_simulated_actuator(ff):
    """Energize at rest on z_max along a quintic flux ramp, then a 3 ms motion to 0.2 mm: the compiled
    RAM-JA simulator with that voltage follows the motion (position error < 1e-7 m, 0.014 % of the
    0.7 mm travel; measured 2.9e-9 m with the voltage sampled every 1 µs)."""
    from softlanding.sim import simulate
    from softlanding.sim.signals import piecewise_linear

    phi_rest = ff.rest_flux(Z0)

    def ramp(t):
        phi, dphi, _, _ = quintic_motion(t / T_RAMP, phi_rest, T_RAMP)
        return float(phi), float(dphi), Z0, 0.0

    sol1 = ff.core_along_flux(ramp, 0.0, T_RAMP, 0.0)
    path = ff.motion_path(motion)
    sol2 = ff.core_along_flux(path, T_RAMP, T_RAMP + TAU, float(sol1.y[0, -1]))
    ev1, ev2 = ff.flux_driven(ramp, sol1), ff.flux_driven(path, sol2)
    # the voltage jumps at the motion start (φ̇ does: the jerk starts); sample its left limit 1 ns early
    t1 = np.linspace(0.0, T_RAMP, 1001)
    t1[-1] -= 1e-9
    t2 = np.linspace(T_RAMP, T_RAMP + TAU, 3001)
    t = np.concatenate([t1, t2])
    out = np.array([ev1(x) for x in t1] + [ev2(x) for x in t2])
    z_ref, u = out[:, 0], out[:, 5]
    assert np.all(np.isfinite(u))
    res = simulate(
        VALVE,
        piecewise_linear(t, u, "voltage"),
        model="ja",
        t_end=T_RAMP + 0.95 * TAU,
        initial_state=[Z0, 0.0, 0.0, 0.0],
        rtol=1e-10,
        max_step=1e-6,
    )
    err = np.abs(res.position - np.interp(res.time, t, z_ref))
    assert err.max() < 1e-7
    # the simulated current is the feedforward's (2.12)
    assert np.max(np.abs(res.current - np.interp(res.time, t, out[:, 4]))) < 1e-3 * np.max(np.abs(out[:, 4]))


def test_constant_voltage_segment_reaches_the_static_flux(ff):
    """At rest under a constant voltage the flux settles where R ι = u, ι from (2.15)."""
    u = 5.0
    sol = ff.constant_voltage(u, Z0, 0.0, 0.05, (0.0, 0.0))
    ev = ff.voltage_driven(sol, u, Z0)
    z, v, _, _, i, uu = ev(0.05)
    assert (z, v, uu) == (Z0, 0.0, u)
    assert VALVE.R * i == pytest.approx(u, rel=1e-6)


def test_repelling_force_and_missing_core_are_rejected(ff):
    with pytest.raises(SimulationError, match="repelling magnetic force"):
        ff.motion_flux(Z0, 0.0, 1e4, 0.0)  # accelerating away from the magnet faster than the spring
    with pytest.raises(ParameterError, match="M_sat"):
        RamJaFeedforward(preset("thesis-table-3.1"))
