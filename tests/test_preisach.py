"""RAM-GP: generalized Preisach core (physics/preisach.py) and its compiled integrator (sim/kernel_gp.py)."""


import numpy as np
import pytest

from softlanding.actuators import preset
from softlanding.errors import ParameterError
from softlanding.physics.constants import MU0
from softlanding.physics.preisach import (HysteronGrid, PreisachParameters, branch_susceptibility,
                                          preisach_preset)
from softlanding.sim import piecewise_constant, simulate

PR = PreisachParameters(M_s=1.0e6, H_c=150.0, sigma=100.0, M_rev=1e5, H_rev=800.0)


def test_normalization_total_mass():
    # Everett integral over a huge triangle approaches M_s
    assert PR.everett(1e6, -1e6) == pytest.approx(PR.M_s, rel=2e-3)


@pytest.mark.parametrize("H", [-200.0, 0.0, 150.0, 400.0])
def test_branch_susceptibility_matches_everett_derivative(H):
    # ascending major branch from -Hm: M = -E + 2E(H, -Hm), dM/dH = 2 dE/dalpha
    Hm = 1500.0
    d = 1e-3
    fd = 2.0 * (PR.everett(H + d, -Hm) - PR.everett(H - d, -Hm)) / (2 * d)
    chi = branch_susceptibility(H, 1.0, -Hm, False, PR.amplitude, PR.H_c, PR.sigma)
    assert chi == pytest.approx(fd, rel=1e-5)
    # descending branch from +Hm, by the symmetry mu(a, b) = mu(-b, -a)
    chi_d = branch_susceptibility(-H, -1.0, Hm, False, PR.amplitude, PR.H_c, PR.sigma)
    assert chi_d == pytest.approx(chi, rel=1e-10)


def test_virgin_and_reversal_limits():
    K, Hc, s = PR.amplitude, PR.H_c, PR.sigma
    assert branch_susceptibility(0.0, 1.0, 0.0, True, K, Hc, s) == 0.0
    assert branch_susceptibility(300.0, 1.0, 300.0, False, K, Hc, s) == 0.0  # just after a reversal


def test_gp_trajectory_matches_hysteron_grid():
    """Second algorithm: a grid of relay hysterons driven by the simulated H(t) (minor loops, wiping out)."""
    valve = preset("thesis-table-2.2")
    lv = [6.0, -3.0, 4.0, -1.0, 2.0, 9.0, -9.0, 1.0]
    times = np.arange(len(lv)) * 15e-3
    sig = piecewise_constant(times, lv, "voltage")
    r = simulate(valve, sig, model="gp", preisach=PR, t_end=times[-1] + 15e-3, initial_state=[0, 0, 0, 0],
                 fixed_position=True, rtol=1e-10, max_step=2e-5)
    H = r.core_mmf / valve.l_c
    M = r.flux / (MU0 * valve.A_c) - H
    assert r.stats["reversals"] >= 6 and r.stats["wipe_outs"] >= 2
    # relay states depend only on the extrema: feed the local extrema and a subsample, in time order
    dH = np.diff(H)
    ext = np.flatnonzero(np.sign(dH[1:]) != np.sign(dH[:-1])) + 1
    idx = np.unique(np.concatenate([ext, np.linspace(0, H.size - 1, 300).astype(int)]))
    errs = {}
    Ms = {}
    for n in (400, 1200):
        grid = HysteronGrid(PR, H_max=1.05 * np.abs(H).max(), n=n)
        Ms[n] = np.array([grid.magnetization(h) for h in H[idx]])
        errs[n] = np.abs(Ms[n] - M[idx]).max()
    # the relay grid converges at first order in the cell size towards the kernel's trajectory
    assert errs[1200] < 0.45 * errs[400]
    assert errs[1200] < 0.02 * np.abs(M).max()


def test_gp_energy_balance_and_making():
    valve = preset("thesis-table-2.2")
    r = simulate(valve, 24.0, model="gp", operation="making", t_end=20e-3)
    assert r.contacts and r.contacts[0].velocity < 0
    assert abs(r.energy_balance()["relative_residual"]) < 1e-5
    b = simulate(valve, 0.0, model="gp", operation="breaking", hold_voltage=24.0, t_end=30e-3)
    assert b.contacts and b.contacts[0].velocity > 0
    assert b.settings["preisach_memory"]["reversals"] is not None


def test_bad_input():
    with pytest.raises(ParameterError, match="sigma"):
        PreisachParameters(M_s=1e6, H_c=100.0, sigma=0.0)
    with pytest.raises(ParameterError, match="alpha"):
        PreisachParameters(M_s=1e6, H_c=100.0, sigma=10.0, alpha=1.0)
    with pytest.raises(ParameterError, match="reduced"):
        simulate(preset("thesis-table-2.2"), 1.0, model="gp", reduced=True)
    with pytest.raises(ParameterError, match="model = 'gp'"):
        simulate(preset("thesis-table-2.2"), 1.0, model="ja", preisach=PR)
    with pytest.raises(ParameterError):
        preisach_preset("nope")
