"""Chapter 4 studies at reduced size, and the dimension reduction (Algorithm 4.4)."""

import numpy as np
import pytest

from softlanding.actuators import preset
from softlanding.control.flatness import CurrentParametrization, MotionReference
from softlanding.control.r2r import running_average
from softlanding.control.reduction import min_norm_replacement, reduce_dimension, sensitivities
from softlanding.studies.chapter4 import r2r_study, summarize, voltage_setup


def test_min_norm_replacement_against_exact_cases():
    rng = np.random.default_rng(0)
    G = rng.standard_normal((50, 3))
    G[:, 2] = 0.5 * G[:, 0] - 0.25 * G[:, 1]  # exactly dependent
    chi, err = min_norm_replacement(G, 2, 1e-9)
    assert np.allclose(chi, [0.5, -0.25, 0.0], atol=1e-6) and err <= 1e-9 * (1 + 1e-6)
    # with a loose tolerance the minimum-norm member is shorter and still feasible (4.55)-(4.56)
    chi2, err2 = min_norm_replacement(G, 2, 0.2)
    assert err2 <= 0.2 * (1 + 1e-6) and np.linalg.norm(chi2) < np.linalg.norm(chi)
    # and no point of smaller norm is feasible: scaling it down breaks a constraint
    assert np.max(np.abs(G[:, 2] - G @ (0.98 * chi2))) > 0.2
    G2 = rng.standard_normal((50, 3))  # independent columns: the set (4.55) is empty
    none, e_min = min_norm_replacement(G2, 0, 1e-3)
    assert none is None and e_min > 1e-3


def test_reduction_removes_redundant_and_augments_bounds():
    valve = preset("thesis-table-3.1").with_overrides(z_max=1.4e-3)
    ref = MotionReference.quintic("making", valve.z_min, valve.z_max, 3e-3, n=601)
    p = CurrentParametrization.for_actuator(valve, ref)
    r = reduce_dimension(p, 1e-3)
    assert r.removed and len(r.kept) == 9 - len(r.removed)
    q = r.parametrization
    for i in q.active:  # bounds only grow, symmetrically about the nominal value
        assert q.theta_ub[i] - q.theta_lb[i] >= p.theta_ub[i] - p.theta_lb[i] - 1e-15
        assert 0.5 * (q.theta_ub[i] + q.theta_lb[i]) == pytest.approx(p.theta_nom[i])
    # the removed variable's effect is replicated within the tolerance by the others (4.55)
    G, _ = sensitivities(p)
    s = r.steps[0]
    j = s.removed_index
    assert np.max(np.abs(G[:, j] - G @ np.array(s.chi))) <= 1e-3 * (1 + 1e-6)


def test_voltage_study_reduced_size():
    res = r2r_study("bo", input="voltage", runs=2, commutations=12, sigma_z=1e-6, seed=1, local="inline",
                    progress=False, setup=voltage_setup())
    sm = summarize(res)
    for op in ("making", "breaking"):
        c = res[f"{op}_cost"]
        assert c.shape == (2, 12) and np.all(np.isfinite(c)) and np.all(c >= 0)
        ra = running_average(c)
        assert np.allclose(ra[:, -1], c.mean(axis=1))
        assert np.allclose(sm[op]["mean"], ra.mean(axis=0))
        assert np.all(np.asarray(sm[op]["p25"]) <= np.asarray(sm[op]["p75"]) + 1e-15)
    # the engine's seeding: the same study gives the same numbers
    res2 = r2r_study("bo", input="voltage", runs=2, commutations=12, sigma_z=1e-6, seed=1, local="inline",
                     progress=False, setup=voltage_setup())
    assert np.array_equal(res["making_cost"], res2["making_cost"])
