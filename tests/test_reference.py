"""Tests of the scipy reference simulator ``softlanding.sim.reference`` (docs/automaton.md)."""

from __future__ import annotations

import math
import time
import types

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softlanding.errors import ParameterError, SignalError, SimulationError
from softlanding.sim import reference as ref
from softlanding.sim.reference import MU0, simulate_reference
from softlanding.sim.signals import MIN_KNOT_SPACING, Signal

# Table 3.1 (k_eddy = 1630 1/Ohm, docs/thesis-corrections.md#c-t3-1-k-eddy), with z_max = 1.4 mm (Section 5.3).
TABLE_3_1 = dict(
    R=50.0,
    k_eddy=1630.0,
    R_c0=4.41e6,
    phi_sat=2.63e-5,
    R_g0=5.594e6,
    dR_g0=1.105e11,
    k1=1318.0,
    k2=9.735e-3,
    N=1200.0,
    m_mov=1.63e-3,
    k_sp=61.8,
    z_sp=1.92e-2,
    c_f=0.806,
    z_min=3.99e-4,
    z_max=1.4e-3,
    gamma=0.0,
    f_coulomb=0.0,
)
# Table 6.1: Table 3.1 plus the Jiles-Atherton core, with m_mov, c_f, z_min and R of Chapter 6.
TABLE_6_1 = dict(
    TABLE_3_1,
    l_c=0.055,
    A_c=1.26e-5,
    M_sat=1.45e6,
    b=2.45e-3,
    c=0.736,
    kappa=942.0,
    alpha=3.66e-3,
    m_mov=1.6e-3,
    c_f=0.8,
    z_min=4e-4,
    R=48.0,
)

ENERGY_TERMS = (
    "resistive",
    "eddy",
    "gap_field_change",
    "core_change",
    "kinetic_change",
    "spring_change",
    "damping",
    "friction",
    "impact",
)


def params(model="fk", **kw):
    d = dict(TABLE_3_1 if model == "fk" else TABLE_6_1)
    d.update(kw)
    return types.SimpleNamespace(**d)


def energy_residual(res):
    """Relative residual of ∫ v i dt − Σ terms (scaled by the largest term)."""
    e = res["energy"]
    total = sum(e[k] for k in ENERGY_TERMS)
    scale = max(abs(v) for v in e.values())
    return (e["terminal"] - total) / scale if scale > 0.0 else 0.0


def gap(p, z):
    d = 1.0 + p.k1 * z * math.log(p.k2 / z)
    return p.R_g0 + p.dR_g0 * z / d


def fk_steady_flux(p, u=50.0, z=None):
    """Root of (Rg(z) + Rc(φ)) φ = N u / R (FK quadratic, smaller root)."""
    z = p.z_min if z is None else z
    rg = gap(p, z)
    a = p.N * u / p.R
    bq = rg + p.R_c0 + a / p.phi_sat
    return 2.0 * a / (bq + math.sqrt(bq * bq - 4.0 * rg * a / p.phi_sat))


_JA_HOLD = {}


def ja_hold_state(p):
    """50 V steady state of RAM-JA at z_min, from a fixed-position pre-simulation."""
    key = (p.z_min, p.R)
    if key not in _JA_HOLD:
        pre = simulate_reference(
            p,
            model="ja",
            times=[0.0],
            values=[50.0],
            t_end=0.08,
            initial_state=(p.z_min, 0.0, 0.0, 0.0),
            fixed_position=True,
            rtol=1e-10,
        )
        assert abs(pre["current"][-1] - 50.0 / p.R) < 1e-8 * 50.0 / p.R
        _JA_HOLD[key] = (float(pre["e1"][-1]), float(pre["e2"][-1]))
    return _JA_HOLD[key]


def hold_state(p, model):
    if model == "fk":
        return (p.z_min, 0.0, fk_steady_flux(p), 0.0)
    e1, e2 = ja_hold_state(p)
    return (p.z_min, 0.0, e1, e2)


# ---------------------------------------------------------------------------------------------
# Building blocks
# ---------------------------------------------------------------------------------------------


def test_langevin_series_and_limits():
    mpmath = pytest.importorskip("mpmath")
    mpmath.mp.dps = 50
    L0, dL0 = ref._langevin(0.0)
    assert L0 == 0.0 and dL0 == pytest.approx(1.0 / 3.0, rel=1e-15)
    for x in [1e-12, 1e-6, 1e-3, 0.1, 0.3, 0.4999, 0.5, 0.5001, 0.9, 2.0, 10.0, 50.0, 400.0, -0.2, -3.0]:
        xm = mpmath.mpf(x)
        L_ex = mpmath.coth(xm) - 1 / xm
        dL_ex = 1 / xm**2 - 1 / mpmath.sinh(xm) ** 2
        L, dL = ref._langevin(x)
        assert L == pytest.approx(float(L_ex), rel=1e-14, abs=0.0)
        assert dL == pytest.approx(float(dL_ex), rel=1e-13, abs=0.0)


def test_gap_reluctance_limits_and_derivative():
    C = ref._build_const(params(), "fk", False, "voltage", False, False)
    assert ref._gap(C, 0.0) == (C.Rg0, C.dRg0)  # (2.33)
    rg, rgp = ref._gap(C, 1e-300)
    assert rg == pytest.approx(C.Rg0, rel=1e-15) and rgp == pytest.approx(C.dRg0, rel=1e-12)
    for z in (1e-5, 4e-4, 1.4e-3):
        h = 1e-6 * z
        fd = (ref._gap(C, z + h)[0] - ref._gap(C, z - h)[0]) / (2 * h)
        assert ref._gap(C, z)[1] == pytest.approx(fd, rel=1e-7)


def test_fk_core_energy_is_integral_of_mmf():
    C = ref._build_const(params(), "fk", False, "voltage", False, False)
    for phi in (1e-9, 1e-6, 1.5e-5, 2.5e-5, -1e-5):
        h = 1e-7 * abs(phi)
        fd = (ref._w_core_fk(C, phi + h) - ref._w_core_fk(C, phi - h)) / (2 * h)
        assert ref._core_mmf(C, phi, 0.0) == pytest.approx(fd, rel=1e-6)
    # small-flux limit: ½ R_c0 φ²
    assert ref._w_core_fk(C, 1e-12) == pytest.approx(0.5 * C.Rc0 * 1e-24, rel=1e-6)


def test_ja_rate_matches_thesis_form_and_reduced_form():
    p = params("ja")
    C = ref._build_const(p, "ja", False, "voltage", False, False)
    Cr = ref._build_const(p, "ja", True, "voltage", False, False)
    N = p.N
    for phi, fc, up in [
        (1e-5, 200.0, True),
        (2e-5, 790.0, False),
        (3e-7, -12.0, True),
        (-1e-5, -300.0, False),
        (0.0, 0.0, True),
    ]:
        # direct transcription of (2.42)-(2.54) with (2.47) and (2.50) corrected (docs/thesis-corrections.md)
        B = phi / p.A_c
        M = B / MU0 - fc / p.l_c
        Be = B - MU0 * (1 - p.alpha) * M
        x = Be / p.b
        if x == 0.0:
            Man, dMan = 0.0, p.M_sat / (3 * p.b)
        else:
            Man = p.M_sat * (1 / math.tanh(x) - 1 / x)
            dMan = p.M_sat / p.b * (1 - 1 / math.tanh(x) ** 2 + 1 / x**2)
        Mirr = (M - p.c * Man) / (1 - p.c)
        delta = 1.0 if up else -1.0
        dMirr = max(delta * (Man - Mirr), 0.0) / (MU0 * p.kappa)
        dM_dBe = (1 - p.c) * dMirr + p.c * dMan
        dB_dBe = 1 + MU0 * (1 - p.alpha) * dM_dBe
        dF_dphi = (1 / MU0 - dM_dBe / dB_dBe) * p.l_c / p.A_c
        assert ref._ja_rate(C, phi, fc, up) == pytest.approx(dF_dphi, rel=1e-7)
        # reduced: Θ#λ-slope N² (Rg# λ − M_c#)' equals the original (Rg φ + F_c)' slope
        lam, mc = N * phi, p.l_c * M / N
        dmc_dlam = ref._ja_rate(Cr, lam, mc, up)
        core_red = p.l_c / (MU0 * p.A_c) - N * N * dmc_dlam  # d(core part of N Θ#)/dφ
        assert core_red == pytest.approx(dF_dphi, rel=1e-6)


# ---------------------------------------------------------------------------------------------
# Energy balance
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("model", ["fk", "ja"])
def test_energy_balance_making(model):
    p = params(model)
    res = simulate_reference(p, model=model, times=[0.0], values=[50.0], t_end=15e-3, rtol=1e-10)
    assert res["status"] == "ok"
    assert abs(energy_residual(res)) < 1e-6
    assert len(res["contacts"]) == 1 and res["contacts"][0]["position"] == p.z_min
    assert res["contacts"][0]["velocity"] < 0 and res["bounces"] == 0
    assert res["mode"][0] == 3 and res["mode"][-1] == 1
    assert res["z"][-1] == p.z_min and res["v"][-1] == 0.0
    assert res["energy"]["impact"] == pytest.approx(0.5 * p.m_mov * res["contacts"][0]["velocity"] ** 2, rel=1e-12)


@pytest.mark.parametrize("model", ["fk", "ja"])
def test_energy_balance_breaking(model):
    p = params(model)
    res = simulate_reference(
        p, model=model, times=[0.0], values=[0.0], t_end=15e-3, initial_state=hold_state(p, model), rtol=1e-10
    )
    assert res["energy"]["terminal"] == 0.0
    assert abs(energy_residual(res)) < 1e-6
    assert res["mode"][0] == 1 and res["mode"][-1] == 3
    assert len(res["contacts"]) == 1 and res["contacts"][0]["velocity"] > 0


@pytest.mark.parametrize("model", ["fk", "ja"])
def test_energy_balance_with_bounces(model):
    p = params(model, gamma=0.5)
    res = simulate_reference(p, model=model, times=[0.0, 8e-3], values=[50.0, 0.0], t_end=20e-3, rtol=1e-10)
    assert abs(energy_residual(res)) < 1e-6
    contacts = res["contacts"]
    assert res["bounces"] >= 5
    assert res["bounces"] == sum(1 for c in contacts if c["bounce_index"] >= 1)
    # bounce indices: 0, 1, 2, ... within each landing, restarting at 0 at the other stop
    low = [c for c in contacts if c["position"] == p.z_min]
    high = [c for c in contacts if c["position"] == p.z_max]
    assert [c["bounce_index"] for c in low] == list(range(len(low)))
    assert [c["bounce_index"] for c in high] == list(range(len(high)))
    assert len(high) >= 2
    # each rebound is weaker: |v_{n+1}| < |v_n|
    for seq in (low, high):
        speeds = [abs(c["velocity"]) for c in seq]
        assert all(b < a for a, b in zip(speeds, speeds[1:]))
    # impacts lose ½ m v² (1 − γ²), except the last of each landing (rest, full loss)
    loss = 0.0
    for seq in (low, high):
        for c in seq[:-1]:
            loss += 0.5 * p.m_mov * c["velocity"] ** 2 * (1 - p.gamma**2)
        loss += 0.5 * p.m_mov * seq[-1]["velocity"] ** 2
    assert res["energy"]["impact"] == pytest.approx(loss, rel=1e-9)


@pytest.mark.parametrize("model", ["fk", "ja"])
def test_energy_balance_with_diode(model):
    p = params(model)
    res = simulate_reference(
        p, model=model, times=[0.0, 8e-3], values=[50.0, -50.0], t_end=20e-3, diode=True, rtol=1e-10
    )
    assert abs(energy_residual(res)) < 1e-6
    modes = set(res["mode"].tolist())
    assert {1, 3}.issubset(modes) and modes & {4, 5, 6}
    blocked = res["mode"] >= 4
    assert np.all(res["current"][blocked] == 0.0)
    assert res["current"].min() > -1e-9  # the diode never lets a negative current flow
    # while blocked the coil voltage is N ė1 (3.45), not the source voltage
    assert np.all(res["voltage"][blocked] <= 0.0)
    assert [c["position"] for c in res["contacts"]] == [p.z_min, p.z_max]
    # without the diode the current goes negative and the armature is re-attracted
    nod = simulate_reference(p, model=model, times=[0.0, 8e-3], values=[50.0, -50.0], t_end=20e-3, rtol=1e-10)
    assert nod["current"].min() < -0.5
    assert abs(energy_residual(nod)) < 1e-6


def test_energy_balance_special_cases():
    # Coulomb friction: full making/breaking cycle
    p = params(f_coulomb=0.3)
    res = simulate_reference(p, times=[0.0, 8e-3], values=[50.0, 0.0], t_end=20e-3, rtol=1e-10)
    assert abs(energy_residual(res)) < 1e-6 and res["energy"]["friction"] > 0
    assert len(res["contacts"]) == 2
    # ... and sticking in mid-stroke: moving up at z = 0.9 mm with the magnetic force balancing
    # the spring, the armature stops and sticks; when the voltage is cut it moves on to z_max
    z = 9e-4
    dz = 1 + p.k1 * z * math.log(p.k2 / z)
    rgp = p.dR_g0 * (1 + p.k1 * z) / dz**2
    phi = math.sqrt(2 * p.k_sp * (p.z_sp - z) / rgp)
    u = p.R * (gap(p, z) + p.R_c0 / (1 - phi / p.phi_sat)) * phi / p.N
    res = simulate_reference(
        p, times=[0.0, 5e-3], values=[u, 0.0], t_end=12e-3, rtol=1e-10, initial_state=(z, 0.1, phi, 0.0)
    )
    stuck = (res["mode"] == 2) & (res["v"] == 0.0) & (res["z"] > z) & (res["z"] < p.z_max)
    assert stuck.sum() > 5
    t_stuck = res["t"][stuck]
    assert t_stuck[0] < 1e-3 and t_stuck[-1] > 5e-3  # stuck until after the voltage cut
    assert np.ptp(res["z"][stuck]) == 0.0
    assert [c["position"] for c in res["contacts"]] == [p.z_max]
    assert abs(energy_residual(res)) < 1e-6
    # k_eddy = 0, voltage input with diode (Fig. B.2), linear interpolation
    p0 = params(k_eddy=0.0)
    res = simulate_reference(
        p0,
        times=[0.0, 8e-3, 12e-3],
        values=[50.0, -50.0, 20.0],
        interpolation="linear",
        t_end=20e-3,
        diode=True,
        rtol=1e-10,
    )
    assert abs(energy_residual(res)) < 1e-6
    assert res["energy"]["eddy"] == 0.0
    blocked = res["mode"] >= 4
    assert blocked.any() and np.all(res["e1"][blocked] == 0.0)
    # k_eddy = 0, current input: algebraic flux (ZOH jumps and linear ramps)
    for interp, tt, vv in [
        ("previous", [0.0, 8e-3], [1.0, 0.0]),
        ("linear", [0.0, 2e-3, 8e-3, 9e-3], [0.0, 1.0, 1.0, 0.0]),
    ]:
        res = simulate_reference(
            p0, input_kind="current", times=tt, values=vv, interpolation=interp, t_end=20e-3, rtol=1e-10
        )
        assert abs(energy_residual(res)) < 1e-6
        assert len(res["contacts"]) == 2
        # the flux satisfies the FK quadratic everywhere
        k = len(res["t"]) // 3
        z, e1, i = res["z"][k], res["e1"][k], res["current"][k]
        rc = p0.R_c0 / (1 - abs(e1) / p0.phi_sat)
        assert (gap(p0, z) + rc) * e1 == pytest.approx(p0.N * i, rel=1e-12)
    # current input with eddy currents
    res = simulate_reference(
        params(), input_kind="current", times=[0.0, 8e-3], values=[1.0, 0.0], t_end=20e-3, rtol=1e-10
    )
    assert abs(energy_residual(res)) < 1e-6
    # reduced forms
    for model in ("fk", "ja"):
        res = simulate_reference(
            params(model), model=model, reduced=True, times=[0.0, 8e-3], values=[50.0, 0.0], t_end=20e-3, rtol=1e-10
        )
        assert abs(energy_residual(res)) < 1e-6


# ---------------------------------------------------------------------------------------------
# Fixed position
# ---------------------------------------------------------------------------------------------


def test_fixed_position_linear_rl_circuit():
    # very large φ_sat: the FK core is linear, Rc = R_c0; the circuit is an RL with eddy term
    p = params(phi_sat=1e3)
    z0, u = 1.0e-3, 1e-3  # tiny voltage → tiny currents
    # fluxes are ~1e-9 Wb here: scale the flux atol accordingly (the default assumes ~1e-4 Wb)
    res = simulate_reference(
        p,
        times=[0.0],
        values=[u],
        t_end=5e-3,
        fixed_position=True,
        initial_state=(z0, 0.0, 0.0, 0.0),
        rtol=1e-11,
        atol=[1e-14, 1e-11, 1e-22, 1e-9],
    )
    assert np.all(res["z"] == z0) and np.all(res["v"] == 0.0) and not res["contacts"]
    assert np.all(res["mode"] == 2)
    r_tot = gap(p, z0) + p.R_c0
    L = p.N**2 / r_tot
    # φ̇ = (N u − R R_tot φ)/(N² + R k)  ⇒  i(t) = u/R − (u/R − k u/(N² + R k)) e^{−t/τ}
    tau = (p.N**2 + p.R * p.k_eddy) / (p.R * r_tot)
    assert tau == pytest.approx((L + p.R * p.k_eddy / r_tot) / p.R, rel=1e-14)
    t = res["t"]
    i_ex = u / p.R - (u / p.R - p.k_eddy * u / (p.N**2 + p.R * p.k_eddy)) * np.exp(-t / tau)
    assert np.max(np.abs(res["current"] - i_ex)) < 1e-8 * (u / p.R)
    assert res["current"][0] == pytest.approx(p.k_eddy * u / (p.N**2 + p.R * p.k_eddy), rel=1e-12)
    assert abs(energy_residual(res)) < 1e-6


def _knot_values(res, knots):
    """Output values at the knots (the end point of the segment before each knot)."""
    idx = np.searchsorted(res["t"], knots, side="left")
    assert np.all(res["t"][idx] == knots)
    return res["current"][idx]


@pytest.mark.parametrize("model", ["fk", "ja"])
def test_reduced_matches_original(model):
    p = params(model)
    z0 = 8e-4
    period = 4e-3
    tt = np.linspace(0.0, 3 * period, 3 * 24 + 1)
    uu = 30.0 * np.sin(2 * np.pi * tt / period) + 20.0  # periodic, both signs
    common = dict(
        model=model, times=tt, values=uu, interpolation="linear", t_end=tt[-1], fixed_position=True, rtol=1e-12
    )
    orig = simulate_reference(p, initial_state=(z0, 0.0, 0.0, 0.0), **common)
    atol_red = None
    if model == "ja":
        # The reduced RAM-JA is worse conditioned than the original: Θ# = R_g#(z) λ − M_c# is a
        # small difference of two large terms (R_g0# contains l_c/(μ0 A_c), ~100 times R_g), so
        # the same current accuracy needs absolute tolerances ~100 times tighter on λ and M_c#
        # than the default rtol·[.., 1e-4 N, 100] (with the default: ~2e-9 here).
        atol_red = 1e-12 * np.array([p.z_max, 1.0, 1e-6 * p.N, 1e-2])
    red = simulate_reference(p, reduced=True, initial_state=(z0, 0.0, 0.0, 0.0), atol=atol_red, **common)
    knots = tt[1:-1]
    i_o, i_r = _knot_values(orig, knots), _knot_values(red, knots)
    scale = np.max(np.abs(orig["current"]))
    # two integrations of different state equations: measured (relative to max |i|) 3.2e-10 at the
    # knots and 1.8e-10 at the end for RAM-JA, 1.9e-15 for RAM-FK; bounds 10x the RAM-JA spread
    assert np.max(np.abs(i_o - i_r)) < 3e-9 * scale
    assert orig["current"][-1] == pytest.approx(red["current"][-1], rel=3e-9, abs=3e-9 * scale)
    # state mapping λ = N φ, M_c# = l_c M / N (measured 1.9e-11 RAM-JA, 4.4e-16 RAM-FK)
    assert red["e1"][-1] == pytest.approx(p.N * orig["e1"][-1], rel=1e-8)
    if model == "ja":
        phi, fc = orig["e1"][-1], orig["e2"][-1]
        mc = p.l_c * (phi / (MU0 * p.A_c) - fc / p.l_c) / p.N
        assert red["e2"][-1] == pytest.approx(mc, rel=1e-7)
        # hysteresis: the loop is open (different currents for the same voltage phase)
        assert orig["energy"]["core_change"] > 0
    assert abs(energy_residual(orig)) < 1e-6 and abs(energy_residual(red)) < 1e-6


@pytest.mark.parametrize("ramp", [1e-6, 1e-8])
def test_fast_guards_do_not_chatter(ramp):
    # A guard that changes fast is located only to |ġ| × 4 ulp in time, which can exceed the
    # hysteresis offset; the transition decided by the event must not be undone at once.
    # JA branch reversal during a steep voltage ramp from the 50 V hold:
    p = params("ja")
    res = simulate_reference(
        p,
        model="ja",
        times=[0.0, 10e-3, 10e-3 + ramp],
        values=[50.0, 50.0, 0.0],
        interpolation="linear",
        t_end=15e-3,
        rtol=1e-10,
    )
    assert abs(energy_residual(res)) < 1e-6
    # diode blocking during a steep ramp to −50 V:
    for model in ("fk", "ja"):
        res = simulate_reference(
            params(model),
            model=model,
            times=[0.0, 10e-3, 10e-3 + ramp],
            values=[50.0, 50.0, -50.0],
            interpolation="linear",
            t_end=15e-3,
            diode=True,
            rtol=1e-10,
        )
        assert abs(energy_residual(res)) < 1e-6
        assert 6 in res["mode"] and res["current"].min() > -1e-9


@settings(max_examples=12, deadline=None, derandomize=True)
@given(
    model=st.sampled_from(["fk", "ja"]),
    knots=st.lists(st.floats(0.0, 15e-3), min_size=0, max_size=8),
    levels=st.lists(st.sampled_from([-50.0, -20.0, 0.0, 10.0, 30.0, 50.0]), min_size=9, max_size=9),
    gamma=st.sampled_from([0.0, 0.3, 0.7]),
    f_coulomb=st.sampled_from([0.0, 0.1, 0.4]),
    no_eddy=st.booleans(),
    diode=st.booleans(),
    linear=st.booleans(),
    current=st.booleans(),
    reduced=st.booleans(),
)
def test_random_signals_energy_balance(
    model, knots, levels, gamma, f_coulomb, no_eddy, diode, linear, current, reduced
):
    kw = dict(gamma=gamma, f_coulomb=f_coulomb)
    if no_eddy and model == "fk":
        kw["k_eddy"] = 0.0
    times = np.concatenate([[0.0], np.sort(knots)])
    values = np.array(levels[: times.size])
    if current:
        values = values / 50.0
    if times.size > 1 and np.diff(times).min() < MIN_KNOT_SPACING:
        # repeated or sub-femtosecond knots are refused by both paths with the same message
        with pytest.raises(SignalError, match="apart|increase strictly"):
            simulate_reference(
                params(model, **kw),
                model=model,
                times=times,
                values=values,
                interpolation="linear" if linear else "previous",
                t_end=20e-3,
            )
        with pytest.raises(SignalError, match="apart|increase strictly"):
            Signal(times, values, "linear" if linear else "previous")
        return
    res = simulate_reference(
        params(model, **kw),
        model=model,
        times=times,
        values=values,
        interpolation="linear" if linear else "previous",
        t_end=20e-3,
        diode=diode,
        input_kind="current" if current else "voltage",
        reduced=reduced,
        rtol=1e-10,
    )
    e = res["energy"]
    scale = max(1e-6, max(abs(v) for v in e.values()))  # J; below that it is rounding noise
    assert abs(e["terminal"] - sum(e[k] for k in ENERGY_TERMS)) < 1e-6 * scale
    assert np.all(np.diff(res["t"]) >= 0.0)
    p = params(model)
    tol = 1e-12 * (p.z_max - p.z_min)  # the located impact point is exact to rounding only
    assert np.all((res["z"] >= p.z_min - tol) & (res["z"] <= p.z_max + tol))
    assert set(res["mode"].tolist()) <= {1, 2, 3, 4, 5, 6}


# ---------------------------------------------------------------------------------------------
# Outputs, options, errors
# ---------------------------------------------------------------------------------------------


def test_outputs_follow_output_equations():
    p = params()
    res = simulate_reference(p, times=[0.0, 5e-3], values=[50.0, 20.0], t_end=10e-3)
    n = len(res["t"])
    for key in ("t", "z", "v", "e1", "e2", "current", "voltage", "mode"):
        assert isinstance(res[key], np.ndarray) and res[key].shape == (n,)
    assert np.all(np.diff(res["t"]) >= 0.0)
    assert res["t"][0] == 0.0 and res["t"][-1] == 10e-3
    assert 5e-3 in res["t"]  # the knot is a joint
    assert np.all(res["e2"] == 0.0)
    u = np.where(res["t"] < 5e-3, 50.0, 20.0)
    j = np.searchsorted(res["t"], 5e-3)  # first point at the knot belongs to the 50 V segment
    u[j] = 50.0
    assert np.allclose(res["voltage"], u, rtol=0, atol=0)
    rc = p.R_c0 / (1 - np.abs(res["e1"]) / p.phi_sat)
    rg = np.array([gap(p, z) for z in res["z"]])
    d = p.N**2 + p.R * p.k_eddy
    i = (p.N * (rg + rc) * res["e1"] + p.k_eddy * u) / d  # (3.44)
    assert np.allclose(res["current"], i, rtol=1e-12, atol=1e-15)
    assert set(res["mode"].tolist()) <= {1, 2, 3}
    assert res["n_rhs_evaluations"] > 0 and res["status"] == "ok"
    assert set(res["energy"]) == {"terminal", *ENERGY_TERMS}


def test_custom_atol_and_methods():
    p = params()
    base = simulate_reference(p, times=[0.0], values=[50.0], t_end=6e-3, rtol=1e-10)
    v_ref = base["contacts"][0]["velocity"]
    for method in ("DOP853", "Radau", "LSODA"):
        res = simulate_reference(
            p, times=[0.0], values=[50.0], t_end=6e-3, rtol=1e-8, method=method, atol=[1e-12, 1e-8, 1e-13, 1e-6]
        )
        assert res["contacts"][0]["velocity"] == pytest.approx(v_ref, rel=1e-5)
    res = simulate_reference(p, times=[0.0], values=[50.0], t_end=6e-3, max_step=1e-5)
    assert np.max(np.diff(res["t"])) <= 1e-5 * (1 + 1e-12)


def test_initial_state_at_stop_with_pushing_force_starts_moving():
    # at z_min, de-energized: the spring pushes it away at once → motion from t = 0
    p = params()
    res = simulate_reference(p, times=[0.0], values=[0.0], t_end=8e-3, initial_state=(p.z_min, 0.0, 0.0, 0.0))
    assert res["mode"][0] == 2
    assert len(res["contacts"]) == 1 and res["contacts"][0]["position"] == p.z_max
    # at z_max with u < 0 and a diode: blocked from the start (mode 6)
    res = simulate_reference(p, times=[0.0], values=[-10.0], t_end=1e-3, diode=True)
    assert np.all(res["mode"] == 6) and np.all(res["current"] == 0.0)


def test_errors():
    p = params()
    with pytest.raises(SimulationError):
        simulate_reference(
            params("ja", k_eddy=0.0), model="ja", input_kind="current", times=[0.0], values=[1.0], t_end=1e-3
        )
    with pytest.raises(ParameterError, match="R_c0"):
        q = params()
        del q.R_c0
        simulate_reference(q, times=[0.0], values=[1.0], t_end=1e-3)
    with pytest.raises(SignalError):
        simulate_reference(p, times=[0.0, 1e-3, 0.5e-3], values=[1.0, 2.0, 3.0], t_end=2e-3)
    with pytest.raises(SignalError):
        simulate_reference(p, times=[0.0, 1e-3], values=[1.0], t_end=2e-3)
    with pytest.raises(ParameterError):
        simulate_reference(p, times=[0.0], values=[1.0], t_end=1e-3, initial_state=(0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ParameterError):
        simulate_reference(p, times=[0.0], values=[1.0], t_end=1e-3, atol=np.nan)


def test_solver_failure_raises_simulation_error(monkeypatch):
    real = ref.solve_ivp

    def failing(*args, **kwargs):
        sol = real(*args, **kwargs)
        sol.status = -1
        sol.message = "Required step size is less than spacing between numbers."
        return sol

    monkeypatch.setattr(ref, "solve_ivp", failing)
    with pytest.raises(SimulationError, match="solve_ivp failed at t = .*step size"):
        simulate_reference(params(), times=[0.0], values=[50.0], t_end=1e-3)


# ---------------------------------------------------------------------------------------------
# Smoke figures: uncontrolled contact velocities (Section 5.3.2: −1.572 m/s and 0.873 m/s)
# ---------------------------------------------------------------------------------------------


def test_smoke_contact_velocities(capsys):
    p = params()
    t0 = time.perf_counter()
    making = simulate_reference(p, times=[0.0], values=[50.0], t_end=15e-3, rtol=1e-8)
    t1 = time.perf_counter()
    breaking = simulate_reference(
        p, times=[0.0], values=[0.0], t_end=15e-3, initial_state=hold_state(p, "fk"), rtol=1e-8
    )
    t2 = time.perf_counter()
    v_make = making["contacts"][0]["velocity"]
    v_break = breaking["contacts"][0]["velocity"]
    with capsys.disabled():
        print(
            f"\n[reference] RAM-FK Table 3.1, z_max = 1.4 mm: making 50 V contact velocity "
            f"{v_make:.4f} m/s at t = {making['contacts'][0]['time'] * 1e3:.4f} ms "
            f"({t1 - t0:.3f} s, {making['n_rhs_evaluations']} RHS evaluations); "
            f"breaking 0 V contact velocity {v_break:.4f} m/s at t = "
            f"{breaking['contacts'][0]['time'] * 1e3:.4f} ms ({t2 - t1:.3f} s, "
            f"{breaking['n_rhs_evaluations']} RHS evaluations); thesis: -1.572, 0.873"
        )
    assert v_make == pytest.approx(-1.572, rel=0.05)
    assert v_break == pytest.approx(0.873, rel=0.05)
