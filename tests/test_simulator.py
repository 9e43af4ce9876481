"""The compiled hybrid simulator: physics checks (energy, limits, invariants) and bad input."""

import numpy as np
import pytest

import math

from softlanding.errors import ParameterError, SignalError, SimulationError
from softlanding.model import gap_reluctance_and_d1, preset
from softlanding.model.reluctance import gap_reluctance_and_d1_inline
from softlanding.sim import piecewise_constant, piecewise_linear, sampled, simulate, steady_state

THESIS_MAKING, THESIS_BREAKING = -1.572, 0.873  # Section 5.3.2, m/s


@pytest.fixture(scope="module")
def valve():
    return preset("thesis-table-3.1").with_overrides(z_max=1.4e-3)


@pytest.fixture(scope="module")
def ja_valve():
    return preset("thesis-table-6.1")


def test_kernel_gap_form_equals_the_reference_form(valve):
    """The kernel's (2.30)/(2.32) with ln k2 precomputed and one division, against the direct form."""
    for z in (0.0, 1e-6, 4e-4, 1e-3, 1.4e-3):
        assert gap_reluctance_and_d1_inline(z, valve.R_g0, valve.dR_g0, valve.k1, math.log(valve.k2)) == pytest.approx(
            gap_reluctance_and_d1(z, valve.R_g0, valve.dR_g0, valve.k1, valve.k2), rel=1e-13
        )


# --------------------------------------------------------------- one validated path for every model
MODEL_CASES = [("fk", "thesis-table-3.1"), ("ja", "thesis-table-6.1"), ("gp", "thesis-table-2.2")]


@pytest.mark.parametrize("model,name", MODEL_CASES)
@pytest.mark.parametrize(
    "kwargs,error,message",
    [
        ({"input": "Voltage"}, SignalError, "input = 'Voltage' is not known; use 'voltage' or 'current'"),
        ({"input": "amps"}, SignalError, "input = 'amps' is not known; use 'voltage' or 'current'"),
        ({"operation": "Breaking"}, ParameterError, "operation = 'Breaking' is not known; use 'making' or 'breaking'"),
    ],
)
def test_bad_spellings_refused_alike_by_every_model(model, name, kwargs, error, message):
    """RAM-GP used to run "Voltage" as a 5 A current and "Breaking" as a making operation."""
    with pytest.raises(error) as info:
        simulate(preset(name), 5.0, model=model, t_end=1e-3, **kwargs)
    assert str(info.value) == message


@pytest.mark.parametrize("model", ["GP", "ram-fk", "FK", "preisach"])
def test_bad_model_spelling_lists_every_model(model):
    with pytest.raises(ParameterError) as info:
        simulate(preset("thesis-table-2.2"), 5.0, model=model, t_end=1e-3)
    assert str(info.value) == f"model = {model!r} is not known; use one of fk, ja, gp"


@pytest.mark.parametrize("model,name", MODEL_CASES)
def test_steady_state_of_every_model_is_at_rest_and_settled(model, name):
    """steady_state covers RAM-GP too (with its Preisach memory): the state does not move when held."""
    act = preset(name)
    y, memory = steady_state(act, model=model, value=24.0, with_memory=True)
    assert (memory is None) == (model != "gp")
    r = simulate(act, 24.0, model=model, initial_state=y, fixed_position=True, t_end=2e-3, memory=memory, rtol=1e-10)
    assert r.flux[-1] == pytest.approx(y[2], rel=1e-6)
    assert r.current[-1] == pytest.approx(24.0 / act.R, rel=1e-6)


def test_uncontrolled_velocities_match_thesis(valve):
    """Section 5.3.2: 50 V making and 0 V breaking, RAM-FK, Fig. 2.3 automaton, within 5 %."""
    mk = simulate(valve, 50.0, operation="making", t_end=10e-3)
    br = simulate(valve, 0.0, operation="breaking", t_end=10e-3)
    assert len(mk.contacts) == 1 and len(br.contacts) == 1
    assert mk.first_contact.position == valve.z_min and br.first_contact.position == valve.z_max
    assert mk.first_contact.velocity == pytest.approx(THESIS_MAKING, rel=0.05)
    assert br.first_contact.velocity == pytest.approx(THESIS_BREAKING, rel=0.05)
    assert mk.mode[-1] == 1 and br.mode[-1] == 3


@pytest.mark.parametrize("model", ["fk", "ja"])
@pytest.mark.parametrize("operation", ["making", "breaking"])
def test_energy_balance_over_whole_operations(valve, ja_valve, model, operation):
    act = valve if model == "fk" else ja_valve
    u = 50.0 if operation == "making" else 0.0
    r = simulate(act, u, model=model, operation=operation, t_end=12e-3, rtol=1e-10)
    eb = r.energy_balance()
    assert r.contacts, "the armature must land"
    assert eb["impact"] > 0
    assert abs(eb["relative_residual"]) < 1e-6, eb


def test_fk_core_energy_integral_matches_closed_form(valve):
    r = simulate(valve, 50.0, operation="making", t_end=10e-3, rtol=1e-10)
    e = r.energy_balance()
    assert e["core_integral"] == pytest.approx(e["core_change"], rel=1e-7)


def test_bounces_are_logged_and_energy_conserved(valve):
    bouncy = valve.with_overrides(gamma=0.5)
    r = simulate(bouncy, 50.0, operation="making", t_end=12e-3, rtol=1e-10)
    assert r.bounces >= 2
    idx = [c.bounce_index for c in r.contacts]
    assert idx[:3] == [0, 1, 2]
    # each bounce starts at −γ times the impact speed and is slower than the one before
    speeds = np.abs(r.contact_velocities)
    assert np.all(np.diff(speeds) < 0)
    eb = r.energy_balance()
    assert abs(eb["relative_residual"]) < 1e-6
    # impact losses: ½ m v² (1 − γ²) summed, the last impact of a landing loses everything
    assert eb["impact"] > 0.5 * bouncy.m_mov * speeds[0] ** 2 * (1 - 0.25) * 0.999


def test_elastic_bounce_preserves_speed(valve):
    """γ = 1 and no damping: the armature leaves the stop with the speed it arrived with."""
    v = valve.with_overrides(gamma=1.0, c_f=0.0)
    r = simulate(v, 50.0, operation="making", t_end=6e-3, rtol=1e-10)
    assert r.bounces >= 1
    # the recorded state just after the first impact: on the stop, leaving with the arrival speed
    c = r.first_contact
    k = int(np.flatnonzero(r.time >= c.time)[0])
    assert r.time[k] == c.time and r.position[k] == v.z_min
    assert r.velocity[k] == pytest.approx(-c.velocity, rel=1e-12)
    # and it flies off: the next sample is above the stop, moving away
    assert r.position[k + 1] > v.z_min and r.velocity[k + 1] > 0
    eb = r.energy_balance()
    assert abs(eb["relative_residual"]) < 1e-6


def test_diode_keeps_current_non_negative(valve):
    sig = piecewise_constant([0.0, 4e-3], [50.0, -50.0], "voltage")
    r = simulate(valve, sig, operation="making", t_end=12e-3, diode=True, rtol=1e-10)
    assert r.current.min() > -1e-9
    assert set(np.unique(r.mode)) & {4, 5, 6}, "blocking modes must be visited"
    assert abs(r.energy_balance()["relative_residual"]) < 1e-6
    # without the diode the current reverses
    r2 = simulate(valve, sig, operation="making", t_end=12e-3, diode=False)
    assert r2.current.min() < -0.1


def test_zero_eddy_voltage_input_fig_b2():
    b1 = preset("thesis-table-B.1")
    sig = piecewise_constant([0.0, 3e-3], [50.0, -50.0], "voltage")
    r = simulate(b1, sig, operation="making", t_end=10e-3, diode=True, rtol=1e-10)
    assert r.flux.min() >= 0.0
    assert np.any(r.mode >= 4)
    assert r.contacts
    assert abs(r.energy_balance()["relative_residual"]) < 1e-6


def test_algebraic_flux_is_limit_of_small_eddy(valve):
    """k_eddy = 0 under current input (flux algebraic) is the k_eddy → 0 limit of (2.12)."""
    ramp = piecewise_linear([0.0, 3e-3, 20e-3], [0.0, 1.0, 1.0], "current")
    r0 = simulate(valve.with_overrides(k_eddy=0.0), ramp, input="current", operation="making", t_end=8e-3)
    r1 = simulate(valve.with_overrides(k_eddy=0.5), ramp, input="current", operation="making", t_end=8e-3)
    assert r0.contacts and r1.contacts
    assert r0.first_contact.velocity == pytest.approx(r1.first_contact.velocity, rel=2e-3)
    assert r0.first_contact.time == pytest.approx(r1.first_contact.time, rel=2e-3)


def test_current_input_output_voltage(valve):
    """Under current input the output voltage satisfies (2.16): v = R ι + N φ̇."""
    r = simulate(
        valve,
        piecewise_linear([0, 2e-3, 1.0], [0, 0.8, 0.8]),
        input="current",
        operation="making",
        t_end=8e-3,
        rtol=1e-10,
    )
    t, phi = r.time, r.flux
    keep = np.flatnonzero(np.diff(t) > 0)
    dphi = np.gradient(phi[keep], t[keep])
    v_expected = valve.R * r.current[keep] + valve.N * dphi
    mid = slice(5, -5)
    assert np.allclose(r.voltage[keep][mid], v_expected[mid], rtol=2e-2, atol=0.5)


def test_steady_state_breaking_start(valve):
    y = steady_state(valve, value=50.0)
    Rg, _ = gap_reluctance_and_d1(valve.z_min, valve.R_g0, valve.dR_g0, valve.k1, valve.k2)
    Rc = valve.R_c0 / (1 - y[2] / valve.phi_sat)
    assert (Rg + Rc) * y[2] == pytest.approx(valve.N * 50.0 / valve.R, rel=1e-10)


def _sine_record(act, f, n_cycles, ts, rtol, reduced=False, amplitude=6.0):
    t = np.arange(0.0, n_cycles / f, ts)
    sig = sampled(amplitude * np.sin(2 * np.pi * f * t), ts, hold=True)
    r = simulate(
        act,
        sig,
        model="ja",
        initial_state=(act.z_min, 0.0, 0.0, 0.0),
        fixed_position=True,
        t_end=n_cycles / f,
        rtol=rtol,
        reduced=reduced,
    )
    idx = np.searchsorted(r.time, t, side="right") - 1  # the post-knot point of every knot
    return t, r, idx


def test_ja_reduced_form_gives_the_same_current(ja_valve):
    """The reduced RAM-JA (2.70)-(2.78) and the original give the same current to 5e-9 relative.

    Both are integrated at rtol = 1e-14, where the difference is the integrators' round-off, not a
    modelling difference (it shrinks with rtol: 1.9e-8 at 1e-12, 1.3e-9 at 1e-13), and it moves with
    the compile. Measured over 33 runs (rtol 1.0, 1.1, 1.25, 1.5 and 2.0e-14, the sine amplitude
    changed by ±1e-9 relative, numba's optimization levels 0-3, and the code before and after the
    integrators were merged): current 3.9e-10 to 1.6e-9, λ and M_c# 1.7e-10 to 7.1e-10. The bounds
    are about three times the largest of them (a modelling difference, e.g. a wrong reduced
    parameter, is above 1e-6)."""
    t, full, i1 = _sine_record(ja_valve, 50.0, 1, 50e-6, 1e-14)
    _, red, i2 = _sine_record(ja_valve, 50.0, 1, 50e-6, 1e-14, reduced=True)
    a, b = full.current[i1], red.current[i2]
    assert np.max(np.abs(a - b)) / np.max(np.abs(a)) < 5e-9
    # the states map onto each other through (2.62), (2.70)
    from softlanding.model.reduced import reduce_state_ja

    lam, Mc = reduce_state_ja(ja_valve, full.flux[i1], full.core_mmf[i1])
    assert np.max(np.abs(lam - red.flux[i2])) / np.max(np.abs(lam)) < 2.5e-9
    assert np.max(np.abs(Mc - red.core_mmf[i2])) / np.max(np.abs(Mc)) < 2.5e-9


def test_ja_settles_to_closed_hysteresis_loop(ja_valve):
    """RAM-JA at fixed position under a periodic voltage: the φ-F_c loop closes and has area."""
    f, ts, n_cycles = 50.0, 50e-6, 6
    t, full, idx = _sine_record(ja_valve, f, n_cycles, ts, 1e-10)
    n = int(round(1 / f / ts))
    phi_k, fc_k = full.flux[idx], full.core_mmf[idx]
    d_last = np.max(np.abs(phi_k[-n:] - phi_k[-2 * n : -n])) / np.max(np.abs(phi_k))
    d_fc = np.max(np.abs(fc_k[-n:] - fc_k[-2 * n : -n])) / np.max(np.abs(fc_k))
    d_first = np.max(np.abs(phi_k[n : 2 * n] - phi_k[:n])) / np.max(np.abs(phi_k))
    assert d_last < 1e-3 and d_fc < 1e-2
    assert d_last < d_first
    seg = slice(np.searchsorted(full.time, t[-n]), None)
    area = np.trapezoid(full.core_mmf[seg], full.flux[seg])  # hysteresis loss per cycle [J]
    assert area > 0
    # over the last cycle the kernel's core energy integral (its accumulator of F_c dphi, taken as
    # the difference of this run and one of a cycle less) equals the loop area by the trapezoidal
    # rule over the recorded steps: measured 3.8e-5 relative (the quadrature of the steps), bound 5e-4
    _, shorter, _ = _sine_record(ja_valve, f, n_cycles - 1, ts, 1e-10)
    last_cycle = full.energy["core_integral"] - shorter.energy["core_integral"]
    assert area == pytest.approx(last_cycle, rel=5e-4)


def test_reduced_fk_equals_original(valve):
    r = simulate(valve, 50.0, operation="making", t_end=8e-3, rtol=1e-11)
    rr = simulate(valve, 50.0, operation="making", t_end=8e-3, rtol=1e-11, reduced=True)
    assert rr.first_contact.velocity == pytest.approx(r.first_contact.velocity, rel=1e-7)
    assert rr.flux[-1] == pytest.approx(valve.N * r.flux[-1], rel=1e-7)


def test_coulomb_friction_sticks_when_force_is_small(valve):
    """A voltage too weak to overcome spring + friction never moves the armature; a strong one
    does, and the friction work shows up in the balance."""
    v = valve.with_overrides(f_coulomb=0.05)
    weak = simulate(v, 10.0, operation="making", t_end=8e-3)
    assert not weak.contacts and np.all(weak.position == v.z_max)
    strong = simulate(v, 50.0, operation="making", t_end=8e-3, rtol=1e-10)
    assert strong.contacts
    eb = strong.energy_balance()
    assert eb["friction"] > 0 and abs(eb["relative_residual"]) < 1e-6


def test_stop_at_rest_ends_after_landing(valve):
    r = simulate(valve, 50.0, operation="making", t_end=50e-3, stop_at_rest=True)
    assert r.time[-1] == pytest.approx(r.first_contact.time)


def test_tolerance_failure_raises(valve):
    with pytest.raises(SimulationError, match="step budget"):
        simulate(valve, 50.0, operation="making", t_end=10e-3, max_steps=5)


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_input_rejected(valve, bad):
    with pytest.raises(SignalError):
        simulate(valve, bad, operation="making")


def test_bad_signal_tables():
    with pytest.raises(SignalError, match="increase"):
        piecewise_constant([0.0, 1e-3, 1e-3], [1, 2, 3])
    with pytest.raises(SignalError, match="not finite"):
        piecewise_linear([0.0, 1e-3], [1.0, float("nan")])
    with pytest.raises(SignalError, match="one value per time"):
        piecewise_linear([0.0, 1e-3], [1.0])
    # a sub-femtosecond ramp would overflow its slope (found by the reference's property test)
    with pytest.raises(SignalError, match="apart"):
        piecewise_linear([0.0, 1.1e-308, 1e-3], [-50.0, 50.0, 0.0])


def test_initial_state_outside_stroke(valve):
    with pytest.raises(SimulationError, match="outside"):
        simulate(valve, 0.0, initial_state=(2e-3, 0, 0, 0))


def _clapper(radius):
    """A clapper relay (Fig. 2.1c) with a RAM-FK core, its position measured as arc length at ``radius``."""
    from softlanding.model.angular import AngularActuatorParameters

    return AngularActuatorParameters(
        I_mov=1e-7,
        radius=radius,
        k_theta=0.05,
        theta_sp=0.3,
        c_theta=1e-5,
        theta_min=0.0,
        theta_max=0.05,
        R=20.0,
        N=800,
        k_eddy=10.0,
        R_g0=1e6,
        dR_g0_per_rad=1e9,
        k1_per_rad=10.0,
        k2_rad=0.5,
        R_c0=1e6,
        phi_sat=5e-5,
    ).to_linear()


def test_angular_actuator_simulates_as_linear():
    """An angular actuator, (2.21)-(2.22), simulated through its linear equivalent: it closes onto
    theta_min, and the angular motion does not depend on the radius at which the arc length is
    measured (a wrong r-power in any converted parameter would change omega(t) = z(t)/r)."""
    runs = {}
    for r in (5e-3, 2e-2):
        a = _clapper(r)
        res = simulate(a, 12.0, operation="making", t_end=20e-3, rtol=1e-10)
        assert res.contacts and res.first_contact.position == a.z_min == 0.0
        runs[r] = res
    small, large = runs[5e-3], runs[2e-2]
    # measured at rtol = 1e-10: impact time 2.6e-12, angular impact velocity 6.6e-11, final current
    # ~1e-12 relative (the absolute tolerances scale with r); bounds about 15x that
    assert small.first_contact.time == pytest.approx(large.first_contact.time, rel=5e-11)
    assert small.first_contact.velocity / 5e-3 == pytest.approx(large.first_contact.velocity / 2e-2, rel=1e-9)
    assert small.current[-1] == pytest.approx(large.current[-1], rel=1e-9)


@pytest.mark.parametrize("model,name", MODEL_CASES)
@pytest.mark.parametrize("column,input", [("voltage", "current"), ("current", "voltage")])
def test_signal_quantity_must_agree_with_input(tmp_path, model, name, column, input):
    """A voltage CSV used to be driven as amperes under input="current" (and the converse)."""
    from softlanding.sim import read_signal_csv

    path = tmp_path / "signal.csv"
    path.write_text(f"time,{column}\n0,0.5\n1e-3,0.5\n")
    sig = read_signal_csv(path)
    with pytest.raises(SignalError) as info:
        simulate(preset(name), sig, model=model, input=input, t_end=1e-3)
    assert str(info.value) == (
        f"input = {input!r} but the signal is a {column} (from signal.csv); pass input={column!r} or a {input} signal"
    )


def test_batch_refuses_a_signal_of_the_other_quantity(valve):
    from softlanding.sim.batch import perturbed_parameters, run_batch

    with pytest.raises(SignalError, match="input = 'current' but the signal is a voltage"):
        run_batch(
            perturbed_parameters(valve, 2), piecewise_constant([0.0], [5.0], "voltage"), input="current", t_end=1e-3
        )
