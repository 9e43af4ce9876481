"""Full-cycle open-loop signals (Section 3.5.2, Fig. 3.6) built from optimal trajectories.

References: the compiled hybrid simulator (take-off instant, states over the optimized interval,
current output (3.44)), an ideal current source, Proposition 3.3 applied end to end with the
coil resistance at both ends of its range, and the CSV reader.
"""

from __future__ import annotations

import numpy as np
import pytest

from softlanding.model import preset
from softlanding.design.fullcycle import full_cycle, pre_takeoff_time
from softlanding.design.optimal import solve_optimal
from softlanding.errors import ParameterError
from softlanding.plotting import plot_full_cycle_signal, plot_optimal_trajectories
from softlanding.sim import read_signal_csv, simulate

VALVE = preset("thesis-table-3.1")


@pytest.fixture(scope="module")
def cycles():
    out = {}
    for op in ("making", "breaking"):
        for m in ("eos", "pos"):
            tr = solve_optimal(VALVE, op, m)
            out[(op, m)] = (tr, full_cycle(VALVE, op, tr))
    return out


def _on(t, sim, name):
    ts, idx = np.unique(sim.time, return_index=True)
    return np.interp(t, ts, getattr(sim, name)[idx])


@pytest.mark.parametrize("op", ["making", "breaking"])
def test_takeoff_happens_at_the_end_of_the_constant_interval(cycles, op):
    tr, fc = cycles[(op, "pos")]
    sim = fc.simulation
    moving = np.flatnonzero((sim.mode == 2) | (sim.mode == 5))
    assert sim.time[moving[0]] == pytest.approx(fc.t_takeoff, abs=1e-8)
    assert _on(fc.t_takeoff, sim, "flux") == pytest.approx(tr.phi[0], rel=1e-6)
    # the constant interval before take-off uses the bound of the motion direction (Fig. 3.6)
    pre = fc.time < fc.t_takeoff
    assert np.all(fc.voltage[pre] == (45.0 if op == "making" else -45.0))
    post = fc.time > fc.t_optimized_end + 1e-8
    assert np.all(fc.voltage[post] == (45.0 if op == "making" else 0.0))


def test_pre_takeoff_time_matches_a_fixed_position_simulation():
    """The flux at fixed z_max under u_ub reaches the take-off flux at pre_takeoff_time (3.40b)."""
    from softlanding.design.optimal import takeoff_flux

    phi0 = takeoff_flux(VALVE, VALVE.z_max)
    t_pre = pre_takeoff_time(VALVE, VALVE.z_max, 0.0, phi0, 45.0)
    r = simulate(VALVE, 45.0, fixed_position=True, t_end=t_pre, rtol=1e-11, initial_state=[VALVE.z_max, 0, 0, 0])
    assert r.flux[-1] == pytest.approx(phi0, rel=1e-8)
    with pytest.raises(ParameterError, match="never take off"):
        pre_takeoff_time(VALVE, VALVE.z_max, 0.0, phi0, 2.0)


@pytest.mark.parametrize("op, method", [("making", "eos"), ("making", "pos"), ("breaking", "eos")])
def test_voltage_open_loop_follows_the_optimal_trajectory(cycles, op, method):
    """Nominal simulation with the full-cycle voltage = the optimal states, and ι = (3.44)."""
    tr, fc = cycles[(op, method)]
    t = tr.time[1:-20] + fc.t_takeoff
    z = _on(t, fc.simulation, "position")
    assert np.max(np.abs(z - tr.z[1:-20])) < 1e-7
    i = np.interp(t, fc.time, fc.current)
    assert np.max(np.abs(i - tr.i[1:-20])) < 2e-3
    assert np.all(fc.current >= 0.0)


def test_breaking_pos_diode_cuts_negative_current(cycles):
    """The optimization has no diode: where (3.44) turns negative the automaton blocks (Fig. 3.2)."""
    tr, fc = cycles[("breaking", "pos")]
    assert tr.i.min() < 0.0
    assert np.any(fc.simulation.mode >= 4)
    assert fc.current.min() == 0.0
    z = _on(tr.time[:-20] + fc.t_takeoff, fc.simulation, "position")
    assert np.max(np.abs(z - tr.z[:-20])) < 0.02 * (VALVE.z_max - VALVE.z_min)


@pytest.mark.parametrize("op", ["making", "breaking"])
def test_ideal_current_input_reproduces_the_motion(cycles, op):
    tr, fc = cycles[(op, "pos")]
    rv = fc.simulation
    rc = fc.simulate(input="current")
    t = np.linspace(0, fc.t_optimized_end, 500)
    assert np.max(np.abs(_on(t, rc, "position") - _on(t, rv, "position"))) < 1e-7
    assert rc.contacts and rc.contacts[0].velocity == pytest.approx(rv.contacts[0].velocity, rel=1e-3)
    # the simulator's initial state for breaking is the held state of the first current sample
    if op == "breaking":
        assert rc.current[0] == pytest.approx(fc.current[0], rel=1e-9)


def test_designed_current_is_feasible_over_the_resistance_range():
    """(3.48) end to end: with bounds tightened for R in [0.9 R, 1.1 R] the current source needs a
    coil voltage within the ±45 V supply at both resistance extremes; without tightening it does not."""
    R = VALVE.R
    needed = {}
    for label, rng in (("tight", (0.9 * R, 1.1 * R)), ("nominal", None)):
        tr = solve_optimal(VALVE, "making", "pos", resistance_range=rng)
        fc = full_cycle(VALVE, "making", tr)
        worst = 0.0
        for r_real in (0.9 * R, 1.1 * R):
            res = fc.simulate(VALVE.with_overrides(R=r_real), input="current")
            worst = max(worst, float(np.max(np.abs(res.voltage))))
        needed[label] = worst
    assert needed["tight"] <= 45.0 + 0.5
    assert needed["nominal"] > 46.0


def test_csv_round_trip(cycles, tmp_path):
    _, fc = cycles[("making", "pos")]
    path = tmp_path / "cycle.csv"
    fc.to_csv(path)
    header = path.read_text().splitlines()[0]
    assert header == "time [s],voltage [V],current [A]"
    v = read_signal_csv(path, quantity="voltage")
    i = read_signal_csv(path, quantity="current")
    np.testing.assert_allclose(v.values, fc.voltage, rtol=1e-11)
    np.testing.assert_allclose(i.values, fc.current, rtol=1e-11, atol=1e-15)
    assert v.times[-1] == pytest.approx(fc.t_end)


def test_intervals_and_simulate_options(cycles):
    _, fc = cycles[("breaking", "eos")]
    iv = fc.intervals
    assert iv["pre_takeoff"][1] == iv["optimized"][0] == fc.t_takeoff
    assert iv["optimized"][1] == pytest.approx(fc.t_takeoff + 3.5e-3)
    opt = fc.simulate_options("voltage")
    assert opt["operation"] == "breaking" and opt["diode"] and opt["hold_voltage"] == 45.0
    # the simulator's held initial state is the cycle's
    r = simulate(VALVE, fc.voltage_signal(), input="voltage", record=True, **{**opt, "t_end": 1e-5})
    np.testing.assert_allclose([r.position[0], r.flux[0]], fc.initial_state[[0, 2]], rtol=1e-12)


def test_bad_requests(cycles):
    tr, _ = cycles[("making", "pos")]
    with pytest.raises(ParameterError, match="making solution"):
        full_cycle(VALVE, "breaking", tr)
    with pytest.raises(ParameterError, match="operation"):
        full_cycle(VALVE, "closing", tr)
    with pytest.raises(ParameterError, match="hold_time"):
        full_cycle(VALVE, "making", tr, hold_time=-1.0)
    bad = solve_optimal(VALVE, "making", "pos", max_nodes=150, raise_on_failure=False)
    with pytest.raises(ParameterError, match="did not converge"):
        full_cycle(VALVE, "making", bad)


def test_figures_are_written(cycles, tmp_path):
    tr_pos, fc = cycles[("making", "pos")]
    tr_eos, _ = cycles[("making", "eos")]
    plot_optimal_trajectories([tr_pos, tr_eos], tmp_path / "traj.png")
    plot_full_cycle_signal(fc, tmp_path / "cycle.png")
    assert (tmp_path / "traj.png").stat().st_size > 10_000
    assert (tmp_path / "cycle.png").stat().st_size > 10_000
