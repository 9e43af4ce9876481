"""Parallel batches: same numbers as one-by-one simulation, reproducible draws."""

import numpy as np
import pytest

from softlanding.errors import ParameterError
from softlanding.model import preset
from softlanding.sim import layout as L
from softlanding.sim import simulate
from softlanding.sim.batch import perturbed_parameters, run_batch, steady_states_fk


@pytest.fixture(scope="module")
def valve():
    return preset("thesis-table-3.1").with_overrides(z_max=1.4e-3)


def _as_actuator(valve, row):
    names = ("m_mov", "k_sp", "z_sp", "c_f", "z_min", "z_max", "R", "k_eddy", "R_g0", "dR_g0", "k1", "k2", "R_c0",
             "phi_sat")
    return valve.with_overrides(**{k: float(row[L.PARAMETER_INDEX[k]]) for k in names})


def test_perturbed_parameters_reproducible(valve):
    a = perturbed_parameters(valve, 50, 0.01, seed=3)
    b = perturbed_parameters(valve, 50, 0.01, seed=3)
    c = perturbed_parameters(valve, 50, 0.01, seed=4)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    rel = a[:, L.P_R] / valve.R - 1
    assert 0.004 < rel.std() < 0.02
    with pytest.raises(ParameterError):
        perturbed_parameters(valve, 0)


@pytest.mark.parametrize("operation,u", [("making", 50.0), ("breaking", 0.0)])
def test_batch_equals_single_runs(valve, operation, u):
    P = perturbed_parameters(valve, 12, 0.01, seed=7)
    atol = 1e-8 * np.array([valve.z_max, 1.0, 1e-4, 100.0])
    res = run_batch(P, u, operation=operation, t_end=10e-3, atol=atol)
    assert np.all(res.status == 0)
    for r in range(0, 12, 4):
        act = _as_actuator(valve, P[r])
        single = simulate(act, u, operation=operation, t_end=10e-3, stop_at_rest=True, atol=atol)
        assert res.first_contact_velocity[r] == pytest.approx(single.first_contact.velocity, rel=1e-12)
        assert res.n_contacts[r] == len(single.contacts)


def test_steady_states_match_scalar(valve):
    from softlanding.sim import steady_state

    P = perturbed_parameters(valve, 5, 0.02, seed=1)
    Y = steady_states_fk(P, 50.0 / P[:, L.P_R])
    for r in range(5):
        y = steady_state(_as_actuator(valve, P[r]), value=50.0)
        assert Y[r, 2] == pytest.approx(y[2], rel=1e-12)
