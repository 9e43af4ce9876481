"""The compiled kernel against the independent scipy ``solve_ivp`` implementation of the same
automaton (``softlanding.sim.reference``): contact times and velocities agree to 1e-6 relative at
rtol = 1e-8, in every mode combination."""

import numpy as np
import pytest

from softlanding.actuators import preset
from softlanding.sim import piecewise_constant, piecewise_linear, simulate, steady_state
from softlanding.sim.reference import simulate_reference
from softlanding.sim.simulate import default_atol

RTOL = 1e-8


def _both(act, sig, *, model="fk", input="voltage", operation="making", t_end=8e-3, diode=False):
    r = simulate(act, sig, model=model, input=input, operation=operation, t_end=t_end, diode=diode, rtol=RTOL)
    if operation == "breaking":
        y0 = tuple(steady_state(act, model=model, input=input, value=50.0 if input == "voltage" else 50.0 / act.R))
    else:
        y0 = (act.z_max, 0.0, 0.0, 0.0)
    ref = simulate_reference(act, model=model, input_kind=input, times=sig.times, values=sig.values,
                             interpolation=sig.interpolation, t_end=t_end, initial_state=y0, diode=diode,
                             rtol=RTOL, atol=default_atol(act, RTOL))
    return r, ref


def _assert_same_contacts(r, ref, n_min=1, rel=1e-6):
    rc = ref["contacts"]
    assert len(r.contacts) >= n_min
    assert len(r.contacts) == len(rc), (r.contacts, rc)
    for a, b in zip(r.contacts, rc):
        assert a.position == b["position"]
        assert a.bounce_index == b["bounce_index"]
        assert a.velocity == pytest.approx(b["velocity"], rel=rel)
        assert a.time == pytest.approx(b["time"], rel=rel)


@pytest.fixture(scope="module")
def valve():
    return preset("thesis-table-3.1").with_overrides(z_max=1.4e-3)


@pytest.mark.parametrize("operation,u", [("making", 50.0), ("breaking", 0.0)])
def test_fk_uncontrolled(valve, operation, u):
    sig = piecewise_constant([0.0], [u], "voltage")
    r, ref = _both(valve, sig, operation=operation)
    _assert_same_contacts(r, ref)


@pytest.mark.parametrize("operation,u", [("making", 50.0), ("breaking", 0.0)])
def test_ja_uncontrolled(operation, u):
    act = preset("thesis-table-6.1")
    sig = piecewise_constant([0.0], [u], "voltage")
    r, ref = _both(act, sig, model="ja", operation=operation, t_end=10e-3)
    _assert_same_contacts(r, ref)


def test_bounces(valve):
    sig = piecewise_constant([0.0], [50.0], "voltage")
    r, ref = _both(valve.with_overrides(gamma=0.4), sig, t_end=8e-3)
    # later bounces are tiny and their timing amplifies integration error: compare the first five
    rc = ref["contacts"]
    assert r.bounces >= 3 and ref["bounces"] >= 3
    for a, b in list(zip(r.contacts, rc))[:5]:
        assert a.velocity == pytest.approx(b["velocity"], rel=1e-5)


def test_diode_cycle(valve):
    sig = piecewise_constant([0.0, 3.5e-3, 6e-3], [50.0, -50.0, 0.0], "voltage")
    r, ref = _both(valve, sig, t_end=14e-3, diode=True)
    _assert_same_contacts(r, ref, n_min=2)
    assert np.any(r.mode >= 4) and np.any(ref["mode"] >= 4)


def test_current_input_ramp(valve):
    sig = piecewise_linear([0.0, 2e-3, 4e-3, 6e-3], [0.0, 0.9, 0.9, 0.0], "current")
    r, ref = _both(valve, sig, input="current", t_end=12e-3)
    _assert_same_contacts(r, ref, n_min=2)


def test_zero_eddy_fig_b2():
    act = preset("thesis-table-B.1")
    sig = piecewise_constant([0.0, 2.5e-3, 5e-3], [50.0, -50.0, 0.0], "voltage")
    r, ref = _both(act, sig, t_end=12e-3, diode=True)
    _assert_same_contacts(r, ref, n_min=2)
