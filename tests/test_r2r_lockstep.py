"""Run-to-run runs advanced in lockstep: the same decisions and costs as the runs one after the other.

The lockstep path (``control.r2r.run_lockstep``, ``evaluate_lockstep``, ``sim.integrator.SummaryRows``,
``CurrentParametrization.signal_knots_rows``) must reproduce the sequential path bit for bit: the
same compiled integration per row, the same draws per (seed, run, j), the same inputs. Every
comparison here is exact equality.
"""

import numpy as np
import pytest

from softlanding.control.r2r import (
    OPERATIONS,
    BangBangParametrization,
    R2RLoop,
    SimulatedPlant,
    evaluate_lockstep,
    generate_input,
    generate_inputs,
    run_lockstep,
)
from softlanding.errors import ParameterError, SimulationError
from softlanding.model import preset
from softlanding.sim import layout as L
from softlanding.sim.integrator import SummaryRows, SummaryRun
from softlanding.sim.perturbation import cycle_to_cycle
from softlanding.thesis import chapter4 as C


@pytest.fixture(scope="module")
def setup():
    return C.current_setup()


def _same(a, b):
    assert a.cost == b.cost or (np.isnan(a.cost) and np.isnan(b.cost))
    assert a.info.keys() == b.info.keys()
    for k in a.info:
        x, y = a.info[k], b.info[k]
        assert x == y or (isinstance(x, float) and np.isnan(x) and np.isnan(y)), k


def test_study_lockstep_equals_sequential_current_input(setup):
    """Fig. 4.2 task (R2R-BO, current input), 3 runs x 30 commutations: every cost identical."""
    kw = dict(setup=setup, search="bo", commutations=30)
    idx, seeds = [0, 1, 2], [[0, 0], [0, 1], [0, 2]]
    seq = C.r2r_task(idx, seeds, lockstep=False, **kw)
    lock = C.r2r_task(idx, seeds, lockstep=True, **kw)
    for op in OPERATIONS:
        assert np.array_equal(seq[f"{op}_cost"], lock[f"{op}_cost"]), op
        assert np.all(np.isfinite(lock[f"{op}_cost"]))


def test_study_lockstep_equals_sequential_voltage_input_with_noise():
    """Appendix B (bang-bang voltage, σ_z, pattern search) with observation noise: the noise draws
    come from the same streams, the decisions stay identical (3 runs x 20 commutations)."""
    setup = C.voltage_setup()
    kw = dict(setup=setup, search="ps", commutations=20, sigma_z=2e-5, observation_noise=0.05)
    idx, seeds = [4, 5, 6], [[1, 4], [1, 5], [1, 6]]
    seq = C.r2r_task(idx, seeds, lockstep=False, **kw)
    lock = C.r2r_task(idx, seeds, lockstep=True, **kw)
    for op in OPERATIONS:
        assert np.array_equal(seq[f"{op}_cost"], lock[f"{op}_cost"]), op


def test_evaluate_lockstep_equals_evaluate_plant_by_plant(monkeypatch):
    """Mixed plants (a record-returning one falls back to its own evaluate), bang-bang decisions
    over the whole box, including those whose armature falls back onto its starting stop (the
    plant's rerun to t_end: (0.2, 0.5) making, (0.1, 0.5) breaking)."""
    from softlanding.control.sensorless import Measurement

    reruns = []
    rerun = SimulatedPlant._rerun_to_end

    def counted(self, *args):
        reruns.append(1)
        return rerun(self, *args)

    monkeypatch.setattr(SimulatedPlant, "_rerun_to_end", counted)

    a = preset("thesis-table-B.1")
    rng = np.random.default_rng(7)
    for op in OPERATIONS:
        param = BangBangParametrization(op, a.u_min, a.u_max)
        chis = np.vstack([rng.uniform(0, 1, (10, 2)), [[0.0, 0.0], [1.0, 1.0], [0.2, 0.5], [0.1, 0.5], [0.02, 0.9]]])
        make = [
            lambda k: SimulatedPlant(a, sigma_z=2e-5, unit_spread=0.0, seed=3, run=k, observation_noise=0.1)
            for _ in chis
        ]
        make[-1] = lambda k: SimulatedPlant(
            a, sigma_z=2e-5, unit_spread=0.0, seed=3, run=k, measurement=Measurement(sigma_current=2e-3)
        )
        inputs = [generate_input(param, c) for c in chis]
        for j in (0, 17):
            n_before = len(reruns)
            ref = [make[k](k).evaluate(j, inp) for k, inp in enumerate(inputs)]
            n_ref = len(reruns)
            got = evaluate_lockstep([make[k](k) for k in range(len(chis))], j, inputs)
            for x, y in zip(ref, got):
                _same(x, y)
            assert got[-1].record is not None and ref[0].record is None
            assert len(reruns) - n_ref == n_ref - n_before > 0  # the rerun branch, on both paths


def test_summary_rows_equal_summary_runs():
    """Each row of one SummaryRows call equals a SummaryRun of the same arguments, bit for bit."""
    from softlanding.sim.simulate import default_atol, pack_parameters

    a = C.nominal_actuator()
    base = pack_parameters(a, "fk")
    pert = cycle_to_cycle(base, base[list(pert_cols())], a.z_max - a.z_min, 5e-3)
    rng = np.random.default_rng(1)
    P = pert.rows(rng.standard_normal((6, len(pert.columns))))
    atol = default_atol(a, 1e-6)
    signals = [
        (np.array([0.0, 1e-3, 2e-3 + 1e-4 * r, 8e-3]), np.array([0.0, 1.2, 0.6 + 0.05 * r, 0.9])) for r in range(6)
    ]
    t_end = np.array([8e-3, 6e-3, 8e-3, 7e-3, 8e-3, 5e-3])
    Y0 = np.zeros((6, 4))
    Y0[:, 0] = P[:, L.P_ZMAX]
    rows = SummaryRows(model=L.MODEL_FK, rtol=1e-6, atol=atol)
    one = SummaryRun(model=L.MODEL_FK, rtol=1e-6, atol=atol)
    for stop in (True, False):
        status = rows.run(
            P, signals, t_end, Y0, L.MECH_UPPER, interp=L.INTERP_LINEAR, input_kind=L.INPUT_CURRENT, stop_at_rest=stop
        ).copy()
        for r in range(6):
            st = one.run(
                P[r],
                *signals[r],
                L.INTERP_LINEAR,
                t_end[r],
                Y0[r],
                L.MECH_UPPER,
                input_kind=L.INPUT_CURRENT,
                stop_at_rest=stop,
            )
            assert st == status[r]
            assert rows.n_contacts[r] == one.n_contacts
            assert np.array_equal(rows.contacts(r), one.contacts)
            assert np.array_equal(rows.final_state[r], one.final_state)
        assert rows.n_contacts.max() > 0


def pert_cols():
    return [
        L.PARAMETER_INDEX[n]
        for n in ("z_min", "z_max", "k_sp", "z_sp", "c_f", "N", "R_c0", "phi_sat", "k_eddy", "m_mov")
    ]


def test_signal_knots_rows_and_generate_inputs_equal_one_call_per_row(setup):
    params = C.make_parametrizations(setup)
    rng = np.random.default_rng(2)
    for op in OPERATIONS:
        p = params[op]
        chis = rng.uniform(-1, 1, (4, p.dim))
        for (t, v, t0, _), chi in zip(p.signal_knots_rows(chis, warn=False), chis):
            t1, v1, t01, _ = p.signal_knots(chi, warn=False)
            assert np.array_equal(t, t1) and np.array_equal(v, v1) and t0 == t01
        for a, b in zip(generate_inputs(p, chis), (generate_input(p, c) for c in chis)):
            assert np.array_equal(a.times, b.times) and np.array_equal(a.values, b.values)
            assert (a.operation, a.quantity, a.interpolation, a.t_end, a.hold) == (
                b.operation,
                b.quantity,
                b.interpolation,
                b.t_end,
                b.hold,
            )
        with pytest.raises(ParameterError, match="decision vectors"):
            p.signal_knots_rows(chis[:, :-1])
        with pytest.raises(ParameterError, match="finite"):
            p.signal_knots_rows(np.full((1, p.dim), np.nan))


def test_perturbation_rows_with_row_means():
    a = C.nominal_actuator()
    from softlanding.sim.simulate import pack_parameters

    base = pack_parameters(a, "fk")
    rng = np.random.default_rng(3)
    means = base[pert_cols()] * (1 + 0.05 * rng.uniform(-1, 1, (3, 10)))
    eps = rng.standard_normal((3, 10))
    ps = [cycle_to_cycle(base, m, a.z_max - a.z_min, 1e-3) for m in means]
    together = ps[0].rows(eps, mean=means)
    for k in range(3):
        assert np.array_equal(together[k], ps[k].rows(eps[k]))
    with pytest.raises(ParameterError, match="mean must have one row"):
        ps[0].rows(eps, mean=means[:2])


def test_bad_input_is_refused_naming_the_field():
    a = C.nominal_actuator()
    from softlanding.sim.simulate import default_atol, pack_parameters

    P = np.tile(pack_parameters(a, "fk"), (2, 1))
    sig = (np.array([0.0, 1e-3]), np.array([0.0, 1.0]))
    Y0 = np.zeros((2, 4))
    Y0[:, 0] = P[:, L.P_ZMAX]
    rows = SummaryRows(model=L.MODEL_FK, rtol=1e-6, atol=default_atol(a, 1e-6))
    run = dict(interp=L.INTERP_LINEAR, input_kind=L.INPUT_CURRENT)
    with pytest.raises(ParameterError, match="P must be"):
        rows.run(P[:, :-1], [sig, sig], 1e-3, Y0, L.MECH_UPPER, **run)
    with pytest.raises(SimulationError, match="signals: give one"):
        rows.run(P, [sig], 1e-3, Y0, L.MECH_UPPER, **run)
    with pytest.raises(SimulationError, match="row 1 must have increasing times"):
        rows.run(P, [sig, (np.array([0.0, 0.0]), np.array([0.0, 1.0]))], 1e-3, Y0, L.MECH_UPPER, **run)
    with pytest.raises(SimulationError, match="row 0 has a value that is not finite"):
        rows.run(P, [(sig[0], np.array([0.0, np.nan])), sig], 1e-3, Y0, L.MECH_UPPER, **run)
    with pytest.raises(SimulationError, match="row 1 must be a pair"):
        rows.run(P, [sig, (sig[0], sig[1][:1])], 1e-3, Y0, L.MECH_UPPER, **run)
    with pytest.raises(SimulationError, match="t_end: row 1"):
        rows.run(P, [sig, sig], [1e-3, 0.0], Y0, L.MECH_UPPER, **run)
    with pytest.raises(SimulationError, match="Y0 must be"):
        rows.run(P, [sig, sig], 1e-3, Y0[:1], L.MECH_UPPER, **run)
    with pytest.raises(SimulationError, match="mech0"):
        rows.run(P, [sig, sig], 1e-3, Y0, 7, **run)
    with pytest.raises(SimulationError, match="interp"):
        rows.run(P, [sig, sig], 1e-3, Y0, L.MECH_UPPER, interp=9)
    with pytest.raises(SimulationError, match="max_contacts"):
        SummaryRows(model=L.MODEL_FK, rtol=1e-6, atol=1e-9, max_contacts=0)
    plant = SimulatedPlant(a, seed=0, run=0)
    with pytest.raises(ParameterError, match="one input per plant"):
        evaluate_lockstep([plant], 0, [])
    params = {op: BangBangParametrization(op) for op in OPERATIONS}
    from softlanding.control.search import make_search

    loops = [
        R2RLoop(params, {op: make_search("ps", 2, np.zeros(2), np.ones(2), seed=k) for op in OPERATIONS}, plant)
        for k in range(2)
    ]
    with pytest.raises(ParameterError, match="its own plant"):
        run_lockstep(loops, 1)
    with pytest.raises(ParameterError, match="R2RLoop"):
        run_lockstep([object()], 1)
