"""The integrator's smooth linear input (steps through kinks) and its settled stop.

References: the same kernel ending a step at every knot at a tight tolerance (rtol = 1e-10), and
the run to t_end (for the settled stop, whose outputs must be bit-identical to it).
"""

import numpy as np
import pytest

from softlanding.errors import SimulationError
from softlanding.model import preset
from softlanding.sim import integrator
from softlanding.sim import layout as L
from softlanding.sim import montecarlo as mc
from softlanding.sim.batch import steady_states_fk
from softlanding.sim.simulate import default_atol, pack_parameters


@pytest.fixture(scope="module")
def valve():
    return preset("thesis-table-3.1")


def _kinked_signal(n=300, seed=3):
    """A making voltage with many kinks: a smooth decay from 45 V plus a sampled random walk, then a
    jump (written as a 1 ns ramp) to a 30 V hold."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 3e-3, n)
    v = 45.0 * np.exp(-t / 1.5e-3) + np.cumsum(rng.normal(0.0, 0.3, n))
    t = np.concatenate([t, [3e-3 + 1e-9, 8e-3]])
    v = np.concatenate([v, [30.0, 30.0]])
    return t, v


def _sampled_signal(period=2e-6):
    """A smooth making voltage sampled every ``period`` (as the optimal signals are), then a jump."""
    t = np.arange(0.0, 3e-3, period)
    v = 45.0 * np.exp(-t / 1.5e-3) + 3.0 * np.sin(2 * np.pi * t / 0.7e-3)
    t = np.concatenate([t, [3e-3, 3e-3 + 1e-9, 8e-3]])
    v = np.concatenate([v, [v[-1], 30.0, 30.0]])
    return t, v


def _run(valve, t, v, interp, rtol, atol, stop=L.STOP_NEVER, record=False):
    p = pack_parameters(valve)
    inp = L.kernel_input(
        model=L.MODEL_FK,
        input_kind=L.INPUT_VOLTAGE,
        p=p,
        times=t,
        values=v,
        interp=interp,
        t_end=8e-3,
        y0=np.array([valve.z_max, 0.0, 0.0, 0.0]),
        mech0=L.MECH_UPPER,
        diode=True,
        rtol=rtol,
        atol=atol,
        record=record,
        stop_at_rest=stop,
    )
    return integrator.integrate(inp)


def _first_contact_error(out, ref):
    assert len(out.contacts) == len(ref.contacts) >= 1
    return abs(out.contacts[0, 2] / ref.contacts[0, 2] - 1)


def test_sampled_signal_takes_far_fewer_steps_at_the_same_accuracy(valve):
    t, v = _sampled_signal()
    ref = _run(valve, t, v, L.INTERP_LINEAR, 1e-10, default_atol(valve, 1e-10))
    atol = default_atol(valve, 1e-7)
    knots = _run(valve, t, v, L.INTERP_LINEAR, 1e-7, atol)
    smooth = _run(valve, t, v, L.INTERP_LINEAR_SMOOTH, 1e-7, np.append(atol, 1e-4 * np.ptp(v)))
    # one step per knot (measured 1,534) against the steps the dynamics need (measured 83 + 8 rejected)
    assert knots.accepted_steps > 1500 and smooth.accepted_steps + smooth.rejected_steps < 0.2 * knots.accepted_steps
    e_knots, e_smooth = _first_contact_error(knots, ref), _first_contact_error(smooth, ref)
    # measured 4.1e-7 (knot by knot) and 9.6e-8 (smooth); bound about 10 times the larger
    assert e_knots < 5e-6 and e_smooth < 5e-6


def test_kinks_beyond_the_input_tolerance_end_steps(valve):
    """A random walk has kinks everywhere: the smooth input then costs what knot by knot costs, and
    is as accurate."""
    t, v = _kinked_signal()
    ref = _run(valve, t, v, L.INTERP_LINEAR, 1e-10, default_atol(valve, 1e-10))
    atol = default_atol(valve, 1e-7)
    knots = _run(valve, t, v, L.INTERP_LINEAR, 1e-7, atol)
    smooth = _run(valve, t, v, L.INTERP_LINEAR_SMOOTH, 1e-7, np.append(atol, 1e-5 * np.ptp(v)))
    assert smooth.accepted_steps + smooth.rejected_steps <= 1.1 * (knots.accepted_steps + knots.rejected_steps)
    # measured 9e-8 (knot by knot) and 3e-7 (smooth)
    assert _first_contact_error(knots, ref) < 1e-6 and _first_contact_error(smooth, ref) < 3e-6


def test_collinear_knots_cost_no_steps(valve):
    """Knots on one straight line do not end steps: the same run as with the two end knots."""
    t = np.linspace(0.0, 8e-3, 400)
    v = 20.0 + 3000.0 * t
    atol = np.append(default_atol(valve, 1e-8), 1e-6)
    many = _run(valve, t, v, L.INTERP_LINEAR_SMOOTH, 1e-8, atol)
    two = _run(valve, t[[0, -1]], v[[0, -1]], L.INTERP_LINEAR_SMOOTH, 1e-8, atol)
    assert abs(many.accepted_steps - two.accepted_steps) <= 2
    np.testing.assert_allclose(many.contacts[:, 2], two.contacts[:, 2], rtol=1e-9)


def test_zero_order_hold_and_linear_unchanged_by_the_fifth_tolerance(valve):
    with pytest.raises(SimulationError, match="atol"):
        L.kernel_input(
            model=L.MODEL_FK,
            input_kind=L.INPUT_VOLTAGE,
            p=pack_parameters(valve),
            times=[0.0],
            values=[1.0],
            interp=L.INTERP_LINEAR,
            t_end=1e-3,
            y0=np.zeros(4),
            mech0=L.MECH_UPPER,
            rtol=1e-6,
            atol=np.ones(5),
        )
    with pytest.raises(SimulationError, match="stop_at_rest"):
        L.kernel_input(
            model=L.MODEL_FK,
            input_kind=L.INPUT_VOLTAGE,
            p=pack_parameters(valve),
            times=[0.0],
            values=[1.0],
            interp=L.INTERP_LINEAR,
            t_end=1e-3,
            y0=np.zeros(4),
            mech0=L.MECH_UPPER,
            rtol=1e-6,
            atol=1e-9,
            stop_at_rest=3,
        )


@pytest.mark.parametrize("operation", ["making", "breaking"])
def test_settled_stop_gives_the_outputs_of_the_full_run(valve, operation):
    """Perturbed valves under holding levels on both sides of the holding threshold: where the
    armature would leave the stop again, the settled stop must not end the run."""
    n = 64
    P = mc.draw_parameters(valve, mc.run_seeds(4, np.arange(n)), sigma_temperature=5.0)
    rng = np.random.default_rng(1)
    atol = default_atol(valve, 1e-7)
    for hold in (50.0, 3.0, 1.0, 0.3):
        # a pulse that moves the armature, then the holding level from 2 ms on (held past the last knot)
        if operation == "making":
            t, v = np.array([0.0, 2e-3]), np.array([50.0, hold])
            Y0 = np.zeros((n, 4))
            Y0[:, 0] = P[:, L.P_ZMAX]
            mech0 = np.full(n, L.MECH_UPPER)
        else:
            t, v = np.array([0.0, 1e-3 * rng.uniform(0.5, 1.5)]), np.array([0.0, hold])
            Y0 = steady_states_fk(P, 50.0 / P[:, L.P_R])
            mech0 = np.full(n, L.MECH_LOWER)
        out = {}
        for stop in (L.STOP_NEVER, L.STOP_SETTLED):
            inp = L.kernel_input(
                model=L.MODEL_FK,
                input_kind=L.INPUT_VOLTAGE,
                p=P[0],
                times=t,
                values=v,
                interp=L.INTERP_PREVIOUS,
                t_end=10e-3,
                y0=Y0[0],
                mech0=int(mech0[0]),
                diode=True,
                rtol=1e-7,
                atol=atol,
                record=False,
                stop_at_rest=stop,
            )
            out[stop] = integrator.integrate_rows(inp, P, Y0, mech0, max_contacts=64)
        a, b = out[L.STOP_NEVER], out[L.STOP_SETTLED]
        np.testing.assert_array_equal(a.n_contacts, b.n_contacts)
        np.testing.assert_array_equal(a.contacts, b.contacts)
        np.testing.assert_array_equal(a.final_state[:, :2], b.final_state[:, :2])
        np.testing.assert_array_equal(a.final_mode % 3, b.final_mode % 3)
