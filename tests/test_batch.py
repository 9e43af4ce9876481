"""Parallel batches: same numbers as one-by-one simulation, reproducible draws."""

import numpy as np
import pytest

from softlanding.errors import ParameterError
from softlanding.model import preset
from softlanding.sim import layout as L
from softlanding.sim import simulate
from softlanding.sim.batch import PERTURBABLE, perturbed_parameters, run_batch, steady_states_fk


@pytest.fixture(scope="module")
def valve():
    return preset("thesis-table-3.1").with_overrides(z_max=1.4e-3)


def _as_actuator(valve, row):
    names = (
        "m_mov",
        "k_sp",
        "z_sp",
        "c_f",
        "z_min",
        "z_max",
        "R",
        "k_eddy",
        "R_g0",
        "dR_g0",
        "k1",
        "k2",
        "R_c0",
        "phi_sat",
    )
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


def test_perturbed_parameters_rows_are_those_of_version_0_1(valve):
    """Rows 0 and 4 of perturbed_parameters(valve, 5, 0.01, seed=3), computed once with the code
    before the perturbation model was shared (the pre-move checkout) and pinned: bit for bit."""
    old = [
        [
            0.0016632669816785783,
            60.22059901064783,
            0.01928027497857135,
            0.8014237769746089,
            0.0,
            0.00039719392932447935,
            0.0013969816397167434,
            0.0,
            48.99000693542637,
            1200.0,
            1626.2195022443998,
            5545599.98051318,
            114171914465.8926,
            1320.9758675623439,
            0.009700671392170847,
            4397595.224859525,
            2.6124303810973343e-05,
        ]
        + [0.0] * 7,
        [
            0.0015948245123039429,
            61.49221137594369,
            0.019262979857768175,
            0.801089717928124,
            0.0,
            0.00040534665452297933,
            0.0013833228264573509,
            0.0,
            50.177265973143456,
            1200.0,
            1612.9109900477245,
            5672649.567038965,
            110476075391.8936,
            1313.0937375664719,
            0.009567734695143531,
            4484168.506537441,
            2.649798076987941e-05,
        ]
        + [0.0] * 7,
    ]
    P = perturbed_parameters(valve, 5, 0.01, seed=3)
    # 0.1's packed vector had 24 entries; 0.3 appended gamma_yield_speed (0: constant γ, as before)
    assert P[[0, 4], :24].tolist() == old and not P[:, 24:].any()


def test_perturbed_parameters_refuse_unphysical_rows(valve):
    """A draw that is not physical is refused, naming the row (neither redrawn nor reset to nominal)."""
    # rel_sigma = 0.29 on 15 parameters of 2,000 rows: some 1 + 0.29 ε fall below 0 (ε < -3.45, p = 2.8e-4)
    names = [n for n in PERTURBABLE if n not in ("z_min", "z_max")]
    with pytest.raises(
        ParameterError, match=r"row \d+ of perturbed_parameters is not physical .* <= 0\); lower rel_sigma"
    ):
        perturbed_parameters(valve, 2000, 0.29, seed=0, names=names)
    # only z_min and z_max perturbed: with a 7 % spread, z_min = 0.4 mm meets z_max = 1.4 mm in some row
    close = valve.with_overrides(z_min=1.2e-3)
    with pytest.raises(ParameterError, match="z_min = .* >= z_max"):
        perturbed_parameters(close, 2000, 0.07, seed=0, names=["z_min", "z_max"])
    with pytest.raises(ParameterError, match="not a perturbable parameter"):
        perturbed_parameters(valve, 3, names=["N"])


@pytest.mark.parametrize("operation,u", [("making", 50.0), ("breaking", 0.0)])
def test_batch_equals_single_runs(valve, operation, u):
    P = perturbed_parameters(valve, 12, 0.01, seed=7)
    atol = 1e-8 * np.array([valve.z_max, 1.0, 1e-4, 100.0])
    res = run_batch(P, u, operation=operation, t_end=10e-3, atol=atol)
    assert np.all(res.status == 0)
    for r in range(0, 12, 4):
        act = _as_actuator(valve, P[r])
        single = simulate(act, u, operation=operation, t_end=10e-3, stop_at_rest=True, atol=atol)
        # the same compiled integrator: measured bitwise equal for making, 1 ulp (2.2e-16) for breaking
        # (the batch starts from steady_states_fk, simulate from steady_state); 1e-12 leaves 4500x
        assert res.first_contact_velocity[r] == pytest.approx(single.first_contact.velocity, rel=1e-12)
        assert res.n_contacts[r] == len(single.contacts)


def test_steady_states_match_scalar(valve):
    from softlanding.sim import steady_state

    P = perturbed_parameters(valve, 5, 0.02, seed=1)
    Y = steady_states_fk(P, 50.0 / P[:, L.P_R])
    for r in range(5):
        y = steady_state(_as_actuator(valve, P[r]), value=50.0)
        assert Y[r, 2] == pytest.approx(y[2], rel=1e-12)
