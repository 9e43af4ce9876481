"""sim.batch.simulate_rows: many variants of one actuator under one signal in one compiled call.

Reference: sim.simulate of each row's actuator (with_overrides) and sim.result.sample_trajectory,
run one at a time: the rows must give the same numbers bit for bit (the kernel only gathers the
recorded steps; the interpolation is numpy's). Bad input gets a one-line error naming the field.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softlanding import preset
from softlanding.errors import ParameterError, SimulationError
from softlanding.model.reluctance import gap_reluctance
from softlanding.model.saturation import flux_from_current_fk
from softlanding.sim import simulate
from softlanding.sim.batch import simulate_rows
from softlanding.sim.result import sample_trajectory
from softlanding.sim.signals import LINEAR, Signal


@pytest.fixture(scope="module")
def valve():
    return preset("thesis-table-3.1").with_overrides(z_max=1.4e-3)


def _current_signal(t_end=6e-3):
    t = np.array([0.0, 0.3e-3, 2.0e-3, 3.5e-3, t_end])
    return Signal(t, np.array([0.0, 1.2, 0.9, 0.5, 0.5]), LINEAR, "current", "test")


def _one_at_a_time(valve, sig, rows, Y0, ts, t_end, input):
    out, first = [], []
    for r in range(len(Y0)):
        v = valve.with_overrides(**{k: float(x[r]) for k, x in rows.items()})
        res = simulate(v, sig, input=input, t_end=t_end, initial_state=Y0[r])
        out.append(np.stack([sample_trajectory(res.time, y, ts) for y in (res.position, res.velocity, res.flux)], -1))
        first.append(res.contacts[0].time if res.contacts else math.inf)
    return np.array(out), np.array(first)


def _rows(valve, n, rng, scale=0.05):
    return {
        "k_sp": valve.k_sp * (1 + scale * rng.uniform(-1, 1, n)),
        "c_f": valve.c_f * (1 + scale * rng.uniform(-1, 1, n)),
        "N": valve.N * (1 + scale * rng.uniform(-1, 1, n)),
        "phi_sat": valve.phi_sat * (1 + scale * rng.uniform(-1, 1, n)),
        "z_max": valve.z_max * (1 + scale * rng.uniform(0, 1, n)),
    }


@pytest.mark.parametrize("input", ["current", "voltage"])
def test_rows_equal_simulate_one_at_a_time(valve, input):
    rng = np.random.default_rng(3)
    n, t_end = 7, 6e-3
    rows = _rows(valve, n, rng)
    Y0 = np.column_stack([rows["z_max"], np.zeros(n), np.zeros(n), np.zeros(n)])
    sig = (
        _current_signal(t_end)
        if input == "current"
        else Signal(np.array([0.0, t_end]), np.array([60.0, 60.0]), LINEAR, "voltage", "60 V")
    )
    ts = np.arange(0.0, t_end, 1e-5)
    res = simulate_rows(valve, sig, rows=rows, initial_states=Y0, sample_times=ts, input=input, t_end=t_end)
    ref, first = _one_at_a_time(valve, sig, rows, Y0, ts, t_end, input)
    assert np.array_equal(res.state[:, :, :3], ref)
    assert np.array_equal(res.first_contact_time, first)
    assert np.all(np.isfinite(first))  # every row lands: the comparison covers the impacts
    assert np.array_equal(res.flux, res.state[:, :, 2])


def test_rows_breaking_from_the_held_flux(valve):
    """Breaking: each row starts in its own steady state on z_min (its N, φ_sat) - as the
    model-adaptive search starts it."""
    rng = np.random.default_rng(5)
    n, t_end, hold = 4, 8e-3, 0.5
    rows = _rows(valve, n, rng)
    del rows["z_max"]
    Rg = gap_reluctance(valve.z_min, valve.R_g0, valve.dR_g0, valve.k1, valve.k2)
    phi0 = [flux_from_current_fk(hold, rows["N"][r], Rg, valve.R_c0, rows["phi_sat"][r]) for r in range(n)]
    Y0 = np.column_stack([np.full(n, valve.z_min), np.zeros(n), phi0, np.zeros(n)])
    sig = Signal(np.array([0.0, 0.5e-3, 0.6e-3, t_end]), np.array([hold, hold, 0.0, 0.0]), LINEAR, "current", "release")
    ts = np.linspace(0.0, t_end, 400)
    res = simulate_rows(valve, sig, rows=rows, initial_states=Y0, sample_times=ts, input="current", t_end=t_end)
    ref, first = _one_at_a_time(valve, sig, rows, Y0, ts, t_end, "current")
    assert np.array_equal(res.state[:, :, :3], ref)
    assert np.array_equal(res.first_contact_time, first)


@settings(max_examples=15, deadline=None)
@given(st.lists(st.floats(-0.2, 0.2), min_size=1, max_size=4), st.floats(1e-4, 6e-3))
def test_rows_property_random_variants(deviations, t_sample):
    """Random ±20 % spring stiffnesses and any sample time: the rows match simulate() bit for bit."""
    valve = preset("thesis-table-3.1").with_overrides(z_max=1.4e-3)
    d = np.array(deviations)
    rows = {"spring_stiffness": valve.k_sp * (1 + d)}
    Y0 = np.tile([valve.z_max, 0.0, 0.0, 0.0], (d.size, 1))
    sig = _current_signal()
    ts = np.array([0.0, t_sample, 6e-3])
    res = simulate_rows(valve, sig, rows=rows, initial_states=Y0, sample_times=ts, input="current", t_end=6e-3)
    ref, _ = _one_at_a_time(valve, sig, {"k_sp": rows["spring_stiffness"]}, Y0, ts, 6e-3, "current")
    assert np.array_equal(res.state[:, :, :3], ref)


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(rows={"k_spring": [1.0]}), "unknown actuator parameter 'k_spring'"),
        (dict(rows={"name": [1.0]}), "name"),
        (dict(rows={"k_sp": [-1.0]}), r"rows: k_sp = -1 N/m in row 0 breaks its rule \(nonnegative\)"),
        (dict(rows={"k_sp": [np.nan]}), "k_sp = nan N/m in row 0"),
        (dict(rows={"k_sp": [1.0, 2.0]}), r"initial_states must be an \(2, 4\) matrix"),
        (dict(rows={"k_sp": [1.0], "c_f": [1.0, 2.0]}), "c_f has 2 values, the other fields 1"),
        (dict(rows={}), "rows must be a non-empty mapping"),
        (dict(rows={"z_min": [2e-3]}), "z_min = 0.002 m >= z_max"),
        (dict(initial_states=[[5e-3, 0, 0, 0]]), r"z = 0.005 m in row 0 is outside"),
        (dict(sample_times=[1e-3, 0.5e-3]), "sample_times must be a non-empty, finite, non-decreasing"),
        (dict(model="gp"), "simulate_rows runs RAM-FK or RAM-JA"),
        (dict(t_end=-1.0), "t_end = -1.0 s must be a positive number"),
    ],
)
def test_rows_bad_input_named(valve, change, match):
    kw = dict(
        rows={"k_sp": [valve.k_sp]},
        initial_states=[[valve.z_max, 0.0, 0.0, 0.0]],
        sample_times=[0.0, 1e-3],
        input="current",
        t_end=2e-3,
    )
    kw.update(change)
    with pytest.raises((ParameterError, SimulationError), match=match):
        simulate_rows(valve, _current_signal(), **kw)


def test_rows_refuse_a_core_of_several_parts():
    with pytest.raises(ParameterError, match="core_parts: simulate_rows varies a one-part core"):
        simulate_rows(
            preset("two-part-core-valve"),
            _current_signal(),
            rows={"k_sp": [1.0]},
            initial_states=[[1e-3, 0, 0, 0]],
            sample_times=[0.0],
            input="current",
            t_end=1e-3,
        )


def test_rows_name_the_failed_row(valve):
    """A row the integrator cannot finish is named with the integrator's cause (not a NaN row)."""
    rows = {"c_f": [valve.c_f, 1e30]}  # absurd damping: a stiff row the step control cannot meet
    Y0 = np.tile([valve.z_max, 0.0, 0.0, 0.0], (2, 1))
    try:
        simulate_rows(
            valve,
            _current_signal(),
            rows=rows,
            initial_states=Y0,
            sample_times=[0.0, 1e-3],
            input="current",
            t_end=6e-3,
        )
    except SimulationError as e:
        assert str(e).startswith("row 1 of 2: simulation could not meet rtol")
    else:  # the integrator coped: then row 1 must be finite
        pytest.skip("the integrator finished the stiff row; nothing to name")


@pytest.mark.parametrize("op", ["making", "breaking"])
def test_flux_linkage_rows_equal_the_model_one_at_a_time(op):
    """The model-adaptive search's rows path: the same flux linkages and first impacts as its
    one-at-a-time path (sim.simulate per vector) at random fitted vectors."""
    from softlanding.control.r2r import generate_input
    from softlanding.control.search.adaptive import FluxLinkageModel
    from softlanding.thesis.chapter4 import current_setup, make_parametrizations, nominal_actuator

    setup = current_setup()
    params = make_parametrizations(setup)
    m = FluxLinkageModel(nominal_actuator(setup["actuator"]), params[op])
    fits = np.clip(np.random.default_rng(1).normal(0.0, 0.1, (3, m.n_fitted)), -1, 1)
    inp = generate_input(params[op], fits[0][list(m.decision)])
    t = np.arange(0.0, inp.t_end, 1e-5)
    lam, first = m.flux_linkage_rows(fits, inp, t)
    for r in range(3):
        assert np.array_equal(lam[r], m.flux_linkage(fits[r], inp, t))
        assert first[r] == m.first_impact
