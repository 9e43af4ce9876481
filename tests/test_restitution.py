"""A coefficient of restitution that depends on the impact speed, (2.25) with γ = γ(v): the law,
the compiled kernel against the independent scipy path, the energy balance with the bounces, the
bounce count, and the identity of stores and sessions written before the field existed."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from softlanding.model import preset
from softlanding.model.forces import restitution_coefficient
from softlanding.sim import piecewise_constant, simulate
from softlanding.sim.montecarlo import study_fingerprint
from softlanding.sim.reference import simulate_reference
from softlanding.sim.simulate import default_atol


@given(gamma=st.floats(0.0, 1.0), speed=st.floats(0.0, 10.0), yield_speed=st.floats(1e-3, 5.0))
def test_the_law(gamma, speed, yield_speed):
    g = restitution_coefficient(gamma, speed, yield_speed)
    assert 0.0 <= g <= gamma
    expected = gamma if speed <= yield_speed else gamma * (speed / yield_speed) ** -0.25
    assert g == pytest.approx(expected, rel=1e-14, abs=0.0)
    assert restitution_coefficient(gamma, speed, 0.0) == gamma  # 0: constant γ
    # continuous at the yield speed
    assert restitution_coefficient(gamma, yield_speed * (1 + 1e-12), yield_speed) == pytest.approx(gamma, rel=1e-11)


@pytest.fixture(scope="module")
def valve():
    return preset("thesis-table-3.1").with_overrides(z_max=1.4e-3, gamma=0.6, gamma_yield_speed=0.2)


def test_kernel_against_the_scipy_path(valve):
    sig = piecewise_constant([0.0], [50.0], "voltage")
    r = simulate(valve, sig, operation="making", t_end=8e-3, rtol=1e-8)
    ref = simulate_reference(
        valve,
        model="fk",
        input_kind="voltage",
        times=sig.times,
        values=sig.values,
        interpolation=sig.interpolation,
        t_end=8e-3,
        initial_state=(valve.z_max, 0, 0, 0),
        rtol=1e-8,
        atol=default_atol(valve, 1e-8),
    )
    # the last of the ~25 rebounds are a few mm/s and their count depends on the integration error
    # (measured: 27 compiled, 26 scipy); the first ones are compared as in test_crosscheck.py
    assert r.bounces >= 5 and abs(r.bounces - ref["bounces"]) <= 1
    for a, b in list(zip(r.contacts, ref["contacts"]))[:5]:
        assert a.velocity == pytest.approx(b["velocity"], rel=1e-5)
    # each rebound follows the law: v+ = −γ(|v|) v, the next impact's speed below the rebound's
    v0 = abs(r.contacts[0].velocity)
    assert v0 > valve.gamma_yield_speed
    assert abs(r.contacts[1].velocity) < restitution_coefficient(0.6, v0, 0.2) * v0


def test_energy_balance_and_fewer_bounces_than_constant_gamma(valve):
    sig = piecewise_constant([0.0], [50.0], "voltage")
    plastic = simulate(valve, sig, operation="making", t_end=8e-3, rtol=1e-9)
    elastic = simulate(valve.with_overrides(gamma_yield_speed=0.0), sig, operation="making", t_end=8e-3, rtol=1e-9)
    for r in (plastic, elastic):
        assert abs(r.energy_balance()["relative_residual"]) < 1e-6
    # the first impact loses ½ m v² (1 − γ(v)²), more than with the constant γ
    v0 = abs(plastic.contacts[0].velocity)
    g = restitution_coefficient(0.6, v0, 0.2)
    assert g < 0.6
    first_loss = 0.5 * valve.m_mov * v0**2 * (1 - g**2)
    assert plastic.energy_balance()["impact"] >= first_loss * (1 - 1e-9)
    assert plastic.bounces < elastic.bounces


def test_stores_and_sessions_of_0_2_keep_their_identity():
    a = preset("thesis-table-3.1")
    assert "gamma_yield_speed" not in a.identity() and "gamma_yield_speed" in a.as_dict()
    b = a.with_overrides(gamma_yield_speed=0.3)
    assert b.identity()["gamma_yield_speed"] == 0.3
    task = test_the_law  # any named function
    fp_default = study_fingerprint(task, 0, 10, {"actuator": a})
    assert fp_default == study_fingerprint(task, 0, 10, {"actuator": a.with_overrides(gamma_yield_speed=0.0)})
    assert fp_default != study_fingerprint(task, 0, 10, {"actuator": b})
    assert math.isfinite(b.gamma_yield_speed)


def test_bad_value_refused():
    from softlanding.errors import ParameterError

    with pytest.raises(ParameterError, match="gamma_yield_speed"):
        preset("thesis-table-3.1").with_overrides(gamma_yield_speed=-1.0)
