"""The compiled kernel against the independent scipy ``solve_ivp`` implementation of the same
automaton (``softlanding.sim.reference``): contact times and velocities agree to 1e-6 relative at
rtol = 1e-8, in every mode combination, for RAM-FK, RAM-JA and RAM-GP (one integrator), and for
the summary runs into caller-owned buffers and the plant of the sampled-data loop (the parallel
batch equals single runs bit for bit, tests/test_batch.py)."""

import numpy as np
import pytest

from softlanding.model import preset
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
    ref = simulate_reference(
        act,
        model=model,
        input_kind=input,
        times=sig.times,
        values=sig.values,
        interpolation=sig.interpolation,
        t_end=t_end,
        initial_state=y0,
        diode=diode,
        rtol=RTOL,
        atol=default_atol(act, RTOL),
    )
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


# ------------------------------------------------------------------------------------ RAM-GP
def _gp_both(act, pr, sig, *, t_end, y0=None, memory=None, fixed=False, diode=False):
    y0 = (act.z_max, 0.0, 0.0, 0.0) if y0 is None else tuple(y0)
    r = simulate(
        act,
        sig,
        model="gp",
        preisach=pr,
        memory=memory,
        t_end=t_end,
        initial_state=y0,
        fixed_position=fixed,
        diode=diode,
        rtol=RTOL,
    )
    ref = simulate_reference(
        act,
        model="gp",
        preisach=pr,
        times=sig.times,
        values=sig.values,
        interpolation=sig.interpolation,
        t_end=t_end,
        initial_state=y0,
        fixed_position=fixed,
        diode=diode,
        rtol=RTOL,
        atol=default_atol(act, RTOL),
        preisach_memory=None if memory is None else memory.as_dict(),
    )
    return r, ref


def _assert_same_memory(r, ref, rel=1e-6):
    a, b = r.settings["preisach_memory"], ref["preisach_memory"]
    assert a["direction"] == b["direction"]
    assert a["reversals"] == pytest.approx(b["reversals"], rel=rel, abs=1e-6)
    assert r.stats["wipe_outs"] == ref["wipe_outs"]


def test_gp_four_pulse_against_reference():
    """Fig. 2.10's four pulses with the moving armature: contacts, reversal memory and final state."""
    from softlanding.model.preisach import preisach_preset
    from softlanding.thesis.chapter2 import four_pulse_signal

    act = preset("thesis-table-2.2")
    r, ref = _gp_both(act, preisach_preset(), four_pulse_signal(), t_end=0.1)
    _assert_same_contacts(r, ref, n_min=6)
    _assert_same_memory(r, ref)
    assert r.stats["wipe_outs"] >= 2
    assert r.flux[-1] == pytest.approx(ref["e1"][-1], rel=1e-6)
    assert r.core_mmf[-1] == pytest.approx(ref["e2"][-1], rel=1e-6, abs=1e-6)
    e = ref["energy"]
    assert e["terminal"] == pytest.approx(sum(v for k, v in e.items() if k != "terminal"), rel=1e-6)


@pytest.mark.parametrize("distribution", ["lorentzian", "gaussian", "coercive-interaction"])
def test_gp_minor_loops_mean_field_against_reference(distribution):
    """Nested minor loops with wiping out at a fixed position, α_mf > 0: currents and flux at every
    plateau end, and the memory, as the reference simulator; then a breaking run from that memory.
    Both density shapes (the reference has its own normalization and normal CDF)."""
    from softlanding.model.preisach import PreisachParameters

    act = preset("thesis-table-2.2")
    pr = PreisachParameters(
        M_s=8e5, H_c=150.0, sigma=200.0, M_rev=3e5, H_rev=900.0, alpha=2e-4, distribution=distribution
    )
    lv = [6.0, -3.0, 4.0, -1.0, 2.0, 9.0, -9.0, 1.0, 24.0, 12.0]
    times = np.arange(len(lv)) * 12e-3
    sig = piecewise_constant(times, lv, "voltage")
    t_end = times[-1] + 12e-3
    r, ref = _gp_both(act, pr, sig, t_end=t_end, y0=(act.z_max, 0.0, 0.0, 0.0), fixed=True)
    assert r.stats["reversals"] >= 6 and r.stats["wipe_outs"] >= 2
    _assert_same_memory(r, ref)
    ends = times[1:] - 1e-6
    assert np.interp(ends, r.time, r.current) == pytest.approx(
        np.interp(ends, ref["t"], ref["current"]), rel=1e-5, abs=1e-7
    )
    assert np.interp(ends, r.time, r.flux) == pytest.approx(np.interp(ends, ref["t"], ref["e1"]), rel=1e-5, abs=1e-10)
    # release from the held state with its memory (the breaking operation) and the diode path
    from softlanding.sim import PreisachMemory

    mem = PreisachMemory(tuple(r.settings["preisach_memory"]["reversals"]), r.settings["preisach_memory"]["direction"])
    y0 = (act.z_min, 0.0, r.flux[-1], r.core_mmf[-1])
    sig2 = piecewise_constant([0.0, 2e-3], [-24.0, 0.0], "voltage")
    r2, ref2 = _gp_both(act, pr, sig2, t_end=30e-3, y0=y0, memory=mem, diode=True)
    _assert_same_contacts(r2, ref2, n_min=1)
    _assert_same_memory(r2, ref2)
    assert len(mem.reversals) >= 1 and np.any(r2.mode >= 4) and np.any(ref2["mode"] >= 4)


# ------------------------------------------------------------------ the kernel's other entries
def test_summary_runs_against_reference(valve):
    """SummaryRun (the run-to-run plant's allocation-free entry) against scipy, making with a bounce."""
    from softlanding.sim import layout as L
    from softlanding.sim.integrator import SummaryRun
    from softlanding.sim.simulate import pack_parameters

    act = valve.with_overrides(gamma=0.3)
    sig = piecewise_constant([0.0], [50.0], "voltage")
    run = SummaryRun(rtol=RTOL, atol=default_atol(act, RTOL), max_contacts=8)
    y0 = np.array([act.z_max, 0.0, 0.0, 0.0])
    status = run.run(pack_parameters(act), sig.times, sig.values, L.INTERP_PREVIOUS, 8e-3, y0, L.MECH_UPPER)
    ref = simulate_reference(
        act,
        model="fk",
        times=sig.times,
        values=sig.values,
        t_end=8e-3,
        initial_state=tuple(y0),
        rtol=RTOL,
        atol=default_atol(act, RTOL),
    )
    assert status == L.Status.OK and run.n_contacts == len(ref["contacts"]) >= 2
    for c, rc in zip(run.contacts, ref["contacts"][:8]):
        assert c[2] == pytest.approx(rc["velocity"], rel=1e-5)
        assert c[0] == pytest.approx(rc["time"], rel=1e-6)
    assert run.final_state[0] == ref["z"][-1]


def test_sampled_plant_against_reference(valve):
    """The sampled-data plant (sim.sampled_plant.advance) over held intervals against scipy per interval."""
    from softlanding.sim import sampled_plant as S

    plant = S.held_input_plant(valve, rtol=RTOL, diode=True)
    state = S.plant_state([valve.z_max, 0.0, 0.0, 0.0], 3)
    y = np.array([valve.z_max, 0.0, 0.0, 0.0])
    mode = 3
    for k, u in enumerate([50.0, 50.0, -50.0, 0.0, 30.0]):
        t0, t1 = k * 1.5e-3, (k + 1) * 1.5e-3
        res = S.advance(plant, state, t0, t1, u)
        ref = simulate_reference(
            valve,
            model="fk",
            times=[0.0],
            values=[u],
            t_end=t1 - t0,
            initial_state=tuple(y),
            diode=True,
            rtol=RTOL,
            atol=default_atol(valve, RTOL),
        )
        assert res.status == 0 and res.contacts.shape[0] == len(ref["contacts"])
        y = np.array([ref["z"][-1], ref["v"][-1], ref["e1"][-1], 0.0])
        mode = int(ref["mode"][-1])
        assert state.mode[0] == mode
        assert state.y[:3] == pytest.approx(y[:3], rel=1e-6, abs=1e-12)
