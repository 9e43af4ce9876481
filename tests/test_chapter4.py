"""Chapter 4 studies at reduced size, and the dimension reduction (Algorithm 4.4)."""

import numpy as np
import pytest

from softlanding.model import preset
from softlanding.control.flatness import CurrentParametrization, MotionReference
from softlanding.control.r2r import running_average
from softlanding.control.reduction import min_norm_replacement, reduce_dimension, sensitivities
from softlanding.thesis.chapter4 import r2r_study, summarize, voltage_setup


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
    res = r2r_study(
        "bo",
        input="voltage",
        runs=2,
        commutations=12,
        sigma_z=1e-6,
        seed=1,
        local="inline",
        progress=False,
        setup=voltage_setup(),
    )
    sm = summarize(res)
    for op in ("making", "breaking"):
        c = res[f"{op}_cost"]
        assert c.shape == (2, 12) and np.all(np.isfinite(c)) and np.all(c >= 0)
        ra = running_average(c)
        assert np.allclose(ra[:, -1], c.mean(axis=1))
        assert np.allclose(sm[op]["mean"], ra.mean(axis=0))
        assert np.all(np.asarray(sm[op]["p25"]) <= np.asarray(sm[op]["p75"]) + 1e-15)
    # the engine's seeding: the same study gives the same numbers
    res2 = r2r_study(
        "bo",
        input="voltage",
        runs=2,
        commutations=12,
        sigma_z=1e-6,
        seed=1,
        local="inline",
        progress=False,
        setup=voltage_setup(),
    )
    assert np.array_equal(res["making_cost"], res2["making_cost"])


@pytest.fixture(scope="module")
def voltage_plant():
    from softlanding.control.r2r import BangBangParametrization, SimulatedPlant
    from softlanding.thesis.chapter4 import nominal_actuator

    a = nominal_actuator("thesis-table-B.1")
    return (
        a,
        SimulatedPlant(a, sigma_z=0.0, unit_spread=0.0),
        {op: BangBangParametrization(op) for op in ("making", "breaking")},
    )


@pytest.mark.parametrize("op", ["making", "breaking"])
def test_bang_bang_nominal_commutation_lands_softly(voltage_plant, op):
    """(B.1) on the nominal Table B.1 valve: a dense search finds a soft landing (|v_c| far below
    the uncontrolled 0/50 V square wave), near the nominal decision, and every decision lands."""
    from scipy.optimize import minimize

    from softlanding.control.r2r import CommutationInput, generate_input
    from softlanding.sim import piecewise_constant, simulate

    a, plant, param = voltage_plant
    u = 50.0 if op == "making" else 0.0  # uncontrolled square wave
    unc = plant.evaluate(
        0,
        CommutationInput(
            op, "voltage", np.array([0.0, 0.01]), np.array([u, u]), "previous", 0.01, 50.0 if op == "breaking" else 0.0
        ),
    )
    v_unc = abs(unc.info["first_velocity"])
    assert unc.info["landed"] and v_unc > 0.8  # the uncontrolled impact is hard (about 1.6 / 1.1 m/s)

    def cost(x):
        return plant.evaluate(0, generate_input(param[op], x)).cost

    g = np.linspace(0.0, 1.0, 21)
    E = [[plant.evaluate(0, generate_input(param[op], [x, y])) for y in g] for x in g]
    C = np.array([[e.cost for e in row] for row in E])
    assert all(e.info["landed"] for row in E for e in row)  # every decision of [0, 1]^2 lands
    i, k = np.unravel_index(np.argmin(C), C.shape)
    r = minimize(cost, [g[i], g[k]], method="Nelder-Mead", options={"xatol": 1e-5, "fatol": 1e-10})
    ev = plant.evaluate(0, generate_input(param[op], np.clip(r.x, 0, 1)))
    assert ev.info["landed"] and abs(ev.info["first_velocity"]) < 0.01 * v_unc
    assert np.all(np.abs(np.clip(r.x, 0, 1) - 0.5) < 0.35)  # near the nominal decision (0.5, 0.5)
    # the reference path of the same automaton agrees on the contact velocity of the optimum
    inp = generate_input(param[op], np.clip(r.x, 0, 1))
    ref = simulate(
        a,
        piecewise_constant(inp.times, inp.values),
        model="fk",
        input="voltage",
        operation=op,
        t_end=inp.t_end,
        hold_voltage=50.0,
        diode=True,
    )
    assert abs(ref.contacts[0].velocity) < 0.01 * v_unc


def test_bang_bang_fall_back_onto_start_stop_still_lands(voltage_plant):
    """A making profile whose braking comes too early drops the armature back onto z_max; the
    final u_max still closes the valve: the plant reports that impact, not the failure penalty."""
    from softlanding.control.r2r import generate_input
    from softlanding.sim import piecewise_constant, simulate

    a, plant, param = voltage_plant
    inp = generate_input(param["making"], [0.2, 0.5])
    ev = plant.evaluate(0, inp)
    ref = simulate(
        a,
        piecewise_constant(inp.times, inp.values),
        model="fk",
        input="voltage",
        operation="making",
        t_end=inp.t_end,
        hold_voltage=50.0,
        diode=True,
    )
    assert ev.info["landed"] and ref.contacts[0].position == pytest.approx(a.z_max)
    assert ev.cost == pytest.approx(sum(c.velocity**2 for c in ref.contacts), rel=1e-3)


# (C.1), (C.2): χ_\7 of the first removal (R_c0) in Appendix C.1, ×1e-3
C1_MAKING = np.array([108, 31, 25, 23, 26, -111, 0, 106, -7]) * 1e-3
C2_BREAKING = np.array([43, 103, 23, 29, -15, -115, 0, 81, -22]) * 1e-3


@pytest.fixture(scope="module")
def pos_parametrizations():
    from softlanding.thesis.chapter4 import nominal_parametrization

    return {op: nominal_parametrization(op) for op in ("making", "breaking")}


def test_reduction_reproduces_appendix_c1(pos_parametrizations):
    """Algorithm 4.4 on the Section 4.5.1 setting (every sample, χ_tol = 1 mA) against Appendix C.1.

    With the run-to-run reference weights (1e6, 1, 30) the algorithm removes R_c0, k_eddy, k_sp#
    in the thesis' order for both operations, each within the tolerance, and the first
    replacement vectors agree with (C.1)-(C.2) within 0.02 in y0 … N#. The φ_sat# entry has the
    thesis' magnitude with the opposite sign (a sign convention of that decision variable: it is
    flipped in every printed vector (C.1)-(C.6)). Unlike the thesis the algorithm then also finds
    y0 (making) / y_f (breaking) removable: d = 5.
    """
    for op, ref in (("making", C1_MAKING), ("breaking", C2_BREAKING)):
        r = reduce_dimension(pos_parametrizations[op], 1e-3)
        assert r.removed[:3] == ["R_c0", "k_eddy", "k_sp_r"], op
        assert r.removed[3:] == (["y0"] if op == "making" else ["yf"])
        assert all(st.max_error <= 1e-3 * (1 + 1e-6) for st in r.steps)  # nothing relaxed
        chi = np.array(r.steps[0].chi)
        assert r.steps[0].removed_index == 6 and chi[6] == 0.0
        assert np.max(np.abs(chi[:6] - ref[:6])) < 0.02, (op, chi)
        assert abs(abs(chi[7]) - abs(ref[7])) < 0.01 and np.sign(chi[7]) == -np.sign(ref[7])
        # the removed variable's sensitivity is replicated within χ_tol at every sample (4.55)
        G, _ = sensitivities(pos_parametrizations[op])
        assert np.max(np.abs(G[:, 6] - G @ chi)) <= 1e-3 * (1 + 1e-6)


def test_thesis_mode_stops_at_d6_and_forced_order_agrees(pos_parametrizations):
    from softlanding.thesis.chapter4 import current_setup
    from softlanding.thesis.published import THESIS_REMOVAL_ORDER

    setup = current_setup()
    for op, p in pos_parametrizations.items():
        r = reduce_dimension(p, 1e-3, order=THESIS_REMOVAL_ORDER)
        assert r.removed == list(THESIS_REMOVAL_ORDER) and len(r.kept) == 6
        assert all(s.max_error <= 1e-3 * (1 + 1e-6) for s in r.steps)  # forced order needs no relaxation
        steps = setup["operations"][op]["reduction"]
        assert [s["removed"] for s in steps] == list(THESIS_REMOVAL_ORDER)
        np.testing.assert_allclose(setup["operations"][op]["theta_ub"], r.parametrization.theta_ub, rtol=1e-9)


def test_sensitivity_history_replays_the_reduction(pos_parametrizations):
    from softlanding.control.reduction import sensitivity_history

    p = pos_parametrizations["breaking"]
    r = reduce_dimension(p, 1e-3)
    t, passes = sensitivity_history(p, r)
    assert len(passes) == len(r.steps) + 1 and passes[-1]["names"] == r.kept
    for ps, st in zip(passes, r.steps):
        assert ps["names"] == st.names_before and ps["G"].shape == (t.size, len(st.names_before))
        assert np.max(np.abs(ps["error"])) == pytest.approx(st.max_error, rel=1e-9)
    # the augmentation (1 + |χ_i|) of pass 1 is in the sensitivities of pass 2
    chi = np.abs(np.array(r.steps[0].chi))
    keep = [k for k in range(9) if k != r.steps[0].removed_index]
    np.testing.assert_allclose(passes[1]["G"], passes[0]["G"][:, keep] * (1 + chi[keep]), rtol=1e-12)
    with pytest.raises(Exception, match="does not belong"):
        sensitivity_history(pos_parametrizations["making"], reduce_dimension(p.reduced(p.active[:8]), 1e-3))


def test_chapter3_weights_cannot_remove_k_eddy():
    """With Chapter 3's (1e6, 1, 1) POS weights the making flux falls to < 1 % of its maximum and
    k_eddy is not removable within 1 mA: the conflict between Table 3.3 and Appendix C.1 that
    R2R_REFERENCE_WEIGHTS documents."""
    from softlanding.thesis.chapter4 import nominal_parametrization

    p = nominal_parametrization("making", weights=(1e6, 1.0, 1.0))
    r = reduce_dimension(p, 1e-3)
    assert "k_eddy" not in r.removed and r.removed[0] == "R_c0"


# ------------------------------------------------------------ Section 4.5.4 simulated counterpart
def test_experiment_counterpart_normalization_and_sessions():
    from softlanding.control.r2r import SimulatedPlant
    from softlanding.thesis.chapter4 import (
        nominal_actuator,
        experiment_study,
        improvements,
        uncontrolled_making_input,
    )

    res = experiment_study("nm", units=2, sessions=2, commutations=8, local="inline", progress=False)
    unit, session = np.asarray(res["unit"]), np.asarray(res["session"])
    assert unit.tolist() == [0, 0, 1, 1] and session.tolist() == [0, 1, 0, 1]
    cost, norm, unc = (np.asarray(res[k]) for k in ("making_cost", "making_normalized", "uncontrolled_cost"))
    np.testing.assert_allclose(norm, cost / unc[:, None], rtol=1e-12)
    # the normalizing cost is the unit's own uncontrolled 60 V making: through the plant, and
    # recomputed independently of the plant's compiled loop with simulate() on the same drawn
    # parameters (psi = sum of v_c^2 over the contacts): measured 1.6e-8 relative apart (both at the
    # plant's rtol 1e-6), bound 1e-6; a hard impact with bounces, well above any soft landing
    from softlanding.control.r2r import PERTURBED
    from softlanding.sim import layout as L
    from softlanding.sim import simulate

    plant = SimulatedPlant(nominal_actuator(), sigma_p=1e-3, seed=0, run=1)
    pulse = uncontrolled_making_input(60.0)
    ref = np.mean([plant.evaluate(1_000_000 + c, pulse).cost for c in range(10)])
    assert unc[2] == pytest.approx(ref, rel=1e-12) and unc[2] > 1.5
    independent = []
    for c in range(10):
        p, _ = plant.parameters(1_000_000 + c)
        unit_c = nominal_actuator().with_overrides(**{k: float(p[L.PARAMETER_INDEX[k]]) for k in PERTURBED})
        r = simulate(
            unit_c, 60.0, operation="making", diode=True, t_end=pulse.t_end, stop_at_rest=True, rtol=plant.rtol
        )
        independent.append(sum(x.velocity**2 for x in r.contacts))
    assert unc[2] == pytest.approx(np.mean(independent), rel=1e-6)
    assert unc[0] == unc[1] and unc[0] != unc[2]  # one reference per unit, shared by its sessions
    assert not np.array_equal(cost[0], cost[1])  # sessions differ (fresh cycles, fresh search seed)
    imp = improvements(res, (4, 8, 50))
    assert set(imp) == {4, 8}  # N beyond J is left out
    assert imp[8]["improvement"] == pytest.approx(1 - norm.mean(), rel=1e-12)
    assert imp[4]["improvement"] == pytest.approx(1 - norm[:, :4].mean(), rel=1e-12)


def test_experiment_counterpart_rejects_bad_sizes():
    from softlanding.errors import ParameterError
    from softlanding.thesis.chapter4 import experiment_study, uncontrolled_making_input

    with pytest.raises(ParameterError, match="sessions"):
        experiment_study("bo", sessions=0)
    with pytest.raises(ParameterError, match="voltage"):
        uncontrolled_making_input(-5.0)


def test_simulated_plant_draws_are_those_of_version_0_1():
    """Perturbed plants of the run-to-run simulations, (4.72)-(4.75) and (B.7), computed once with the
    code before the perturbation model was shared (the pre-move checkout) and pinned: bit for bit."""
    from softlanding.control.r2r import SimulatedPlant
    from softlanding.model import preset
    from softlanding.thesis.chapter4 import nominal_actuator

    plant = SimulatedPlant(nominal_actuator(), sigma_p=1e-3, seed=0, run=1)
    assert plant.mean.tolist() == [
        0.0004238323675364908,
        0.001363982162940791,
        62.76698036577631,
        0.01899329234255921,
        0.84250303435025,
        1245.4569751442677,
        4446856.6858652495,
        2.695587773692468e-05,
        1615.0992805725716,
        0.0017319010374658669,
    ]
    old = [
        [
            0.0017306612062665072,
            62.778612266069096,
            0.01899132286382399,
            0.8411804982930625,
            0.0,
            0.0004244661985237163,
            0.0013644064082862601,
            0.0,
            50.0,
            1245.5117250799317,
            1614.425540360445,
            5594000.0,
            110500000000.0,
            1318.0,
            0.009735,
            4448068.962296692,
            2.691835312961366e-05,
        ]
        + [0.0] * 7,
        [
            0.00173055589744748,
            62.78679764734994,
            0.01899210565102574,
            0.8433115016191569,
            0.0,
            0.0004244189318685123,
            0.0013658086983530712,
            0.0,
            50.0,
            1246.0728471628488,
            1615.886882893866,
            5594000.0,
            110500000000.0,
            1318.0,
            0.009735,
            4453826.060168084,
            2.6951725029357566e-05,
        ]
        + [0.0] * 7,
    ]
    # 0.1's packed vector had 24 entries; 0.3 appended gamma_yield_speed (0: constant γ, as before)
    rows = [plant.parameters(c)[0] for c in (0, 5)]
    assert [r[:24].tolist() for r in rows] == old and not any(r[24:].any() for r in rows)
    b = SimulatedPlant(preset("thesis-table-B.1"), sigma_z=2e-6, seed=3, run=2)
    old_b = [
        [
            0.0016,
            74.05,
            0.015,
            0.0,
            0.0,
            0.0002981775906898224,
            0.001299986962976951,
            0.0,
            55.0,
            1200.0,
            0.0,
            5594000.0,
            110500000000.0,
            1318.0,
            0.009735,
            2320000.0,
            2e-05,
        ]
        + [0.0] * 7,
        [
            0.0016,
            74.05,
            0.015,
            0.0,
            0.0,
            0.00030154882187598346,
            0.001300028008243989,
            0.0,
            55.0,
            1200.0,
            0.0,
            5594000.0,
            110500000000.0,
            1318.0,
            0.009735,
            2320000.0,
            2e-05,
        ]
        + [0.0] * 7,
    ]
    rows_b = [b.parameters(c)[0] for c in (0, 9)]
    assert [r[:24].tolist() for r in rows_b] == old_b and not any(r[24:].any() for r in rows_b)


def test_simulated_plant_refuses_an_unphysical_draw():
    from softlanding.control.r2r import SimulatedPlant
    from softlanding.errors import ParameterError
    from softlanding.model import preset

    # B.7 noise of 0.5 mm on stops 1 mm apart: some commutation has z_min >= z_max
    plant = SimulatedPlant(preset("thesis-table-B.1"), sigma_z=5e-4, seed=0)
    with pytest.raises(ParameterError, match=r"plant of commutation \d+ is not physical .*; lower sigma_z"):
        for c in range(200):
            plant.parameters(c)


def test_compiled_bo_decisions_give_the_sequential_costs():
    """The Fig. 4.2 task (current input, making and breaking) with the BO decision compiled whole
    against the numpy path it replaced: 2 runs × 20 commutations (13 design points, then BO
    decisions with the adaptive Bounds), the same decisions and hence bit-identical costs."""
    from softlanding.thesis.chapter4 import current_setup, r2r_task

    setup = current_setup()
    out = {
        e: r2r_task([0, 1], [[3, 0], [3, 1]], setup=setup, search="bo", commutations=20, search_extra={"engine": e})
        for e in ("numpy", "compiled")
    }
    for op in ("making", "breaking"):
        a, b = out["numpy"][f"{op}_cost"], out["compiled"][f"{op}_cost"]
        assert a.shape == (2, 20) and np.all(np.isfinite(a))
        np.testing.assert_array_equal(a, b)
