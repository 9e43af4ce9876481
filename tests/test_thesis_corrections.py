"""Evidence for the corrections of the thesis text that the code applies (docs/thesis-corrections.md).

Each test checks the reason for one correction (units, a derivation, a limit, a published figure)
and, where that is cheap, that the printed form fails the same check; the other corrections are
confirmed by the tests that docs/thesis-corrections.md names. References are computed here from
first principles (scipy, closed forms), not with the functions under test.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from softlanding.model import (
    MU0,
    flux_from_current_fk,
    gap_reluctance,
    ja_core_mmf_rate,
    ja_dM_dB,
    langevin,
    langevin_d1,
    passive_force,
    preset,
)

PRESETS = ("thesis-table-2.2", "thesis-table-3.1", "thesis-table-6.1", "thesis-table-B.1")


def _ja_parameters():
    a = preset("thesis-table-6.1")
    return a, (a.M_sat, a.b, a.c, a.kappa, a.alpha)


def _anhysteretic(B, M, M_sat, b, alpha):
    """M_an(B_e) with B_e = B − μ0 (1 − α) M, (2.43)-(2.44)."""
    Be = B - MU0 * (1.0 - alpha) * M
    return M_sat * np.array([langevin(x) for x in np.atleast_1d(Be / b)])


# ------------------------------------------------------------------------------- Chapter 2
def test_2_50_reversible_path_keeps_the_irreversible_magnetization():
    """docs/thesis-corrections.md#c-2-50-product-rule: while the irreversible term is inactive,
    (2.48) M = (1 − c) M_irr + c M_an(B_e) with M_irr constant, so dM/dB_e = c dM_an/dB_e.

    Integrating dM/dB (2.49) along a field decrease with M_an > M_irr (δ = −1, irreversible term
    off) must keep M_irr = (M − c M_an)/(1 − c) at its start value. Measured drift with the
    corrected (2.50): ≤ 6e-10 M_sat (integration error at rtol 1e-12); the printed c M_an/B_e
    (a secant instead of the slope) drifts by 0.5-2.8 % of M_sat on the same paths.
    """
    _, (M_sat, b, c, kappa, alpha) = _ja_parameters()

    def printed(B, M):
        Be = B - MU0 * (1.0 - alpha) * M
        dM_dBe = c * M_sat * langevin(Be / b) / Be  # (2.50) as printed, irreversible term off
        return dM_dBe / (1.0 + MU0 * (1.0 - alpha) * dM_dBe)

    for x0 in (1.0, 2.0, 4.0):  # B_e/b at the start
        M_an0 = M_sat * langevin(x0)
        M_irr0 = M_an0 - 0.05 * M_sat  # lagging: inactive while B decreases
        M0 = (1.0 - c) * M_irr0 + c * M_an0
        B0 = x0 * b + MU0 * (1.0 - alpha) * M0
        Bs = np.linspace(B0, B0 - 0.02, 41)
        drift = {}
        for label, rate in (
            ("used", lambda B, y: [ja_dM_dB(B, y[0], -1.0, M_sat, b, c, kappa, alpha)]),
            ("printed", lambda B, y: [printed(B, y[0])]),
        ):
            M = solve_ivp(rate, (Bs[0], Bs[-1]), [M0], rtol=1e-12, atol=1e-3, dense_output=True).sol(Bs)[0]
            M_an = _anhysteretic(Bs, M, M_sat, b, alpha)
            assert np.all(M_an > M_irr0)  # the irreversible term stayed off
            drift[label] = np.max(np.abs((M - c * M_an) / (1.0 - c) - M_irr0)) / M_sat
        assert drift["used"] < 1e-8, (x0, drift)
        assert drift["printed"] > 3e-3, (x0, drift)


def test_2_47_irreversible_magnetization_waits_for_the_anhysteretic_after_a_reversal():
    """docs/thesis-corrections.md#c-2-47-reversal-guard: after a reversal of the flux the
    irreversible magnetization must not move until M_an crosses it (pinned domain walls).

    The RAM-JA core (Table 6.1) is driven along φ: 0 → φ_max → −φ_max by integrating dF_c/dφ
    (2.52)-(2.54). On the descending leg, before M_an falls below M_irr, the guarded (2.47) keeps
    M_irr at its reversal value (measured drift ≤ 5e-8 M_sat, integration error); (2.47) without
    the guard moves M_irr against the field change at once (measured 2.3-3.9 % of M_sat).
    Everywhere the guarded core keeps a positive incremental reluctance dF_c/dφ.
    """
    a, (M_sat, b, c, kappa, alpha) = _ja_parameters()
    l_c, A_c = a.l_c, a.A_c

    def unguarded(phi, F_c, direction):
        B = phi / A_c
        M = B / MU0 - F_c / l_c
        x = (B - MU0 * (1.0 - alpha) * M) / b
        M_an, dM_an = M_sat * langevin(x), M_sat / b * langevin_d1(x)
        dM_irr = direction * (M_an - (M - c * M_an) / (1.0 - c)) / (MU0 * kappa)  # (2.47) as printed
        dM_dBe = (1.0 - c) * dM_irr + c * dM_an
        return (1.0 / MU0 - dM_dBe / (1.0 + MU0 * (1.0 - alpha) * dM_dBe)) * l_c / A_c

    def guarded(phi, F_c, direction):
        return ja_core_mmf_rate(phi, F_c, direction, M_sat, b, c, kappa, alpha, l_c, A_c)

    def irreversible(phi, F_c):
        B = phi / A_c
        M = B / MU0 - F_c / l_c
        M_an = _anhysteretic(B, M, M_sat, b, alpha)
        return (M - c * M_an) / (1.0 - c), M_an

    for phi_max in (0.8e-5, 1.5e-5):
        drift = {}
        for label, rate in (("guarded", guarded), ("unguarded", unguarded)):
            up = solve_ivp(
                lambda p, y: [rate(p, y[0], 1.0)], (0.0, phi_max), [0.0], rtol=1e-10, atol=1e-6, max_step=phi_max / 400
            )
            phis = np.linspace(phi_max, -phi_max, 2001)
            down = solve_ivp(
                lambda p, y: [rate(p, y[0], -1.0)],
                (phi_max, -phi_max),
                [up.y[0, -1]],
                rtol=1e-10,
                atol=1e-6,
                max_step=phi_max / 200,
                dense_output=True,
            ).sol(phis)[0]
            M_irr, M_an = irreversible(phis, down)
            first_crossing = int(np.argmax(M_an < M_irr))
            assert first_crossing > 10
            drift[label] = np.max(np.abs(M_irr[:first_crossing] - M_irr[0])) / M_sat
            if label == "guarded":
                assert min(rate(p, f, -1.0) for p, f in zip(phis, down)) > 0.0
        assert drift["guarded"] < 1e-6, (phi_max, drift)
        assert drift["unguarded"] > 1e-2, (phi_max, drift)


def test_2_93_spring_pushes_towards_the_open_stop():
    """docs/thesis-corrections.md#c-2-93-spring-sign: with z_sp beyond z_max (every preset) the
    spring of (3.40a), k_sp (z_sp − z), pushes towards z_max over the whole stroke, so a breaking
    operation can open the valve; the printed (2.93), k_sp (z − z_sp), would push towards z_min,
    the same direction as the magnetic force (2.19), and the valve could never open."""
    for name in PRESETS:
        a = preset(name)
        assert a.z_sp > a.z_max, name
        for z in np.linspace(a.z_min, a.z_max, 11):
            assert passive_force(z, 0.0, a.k_sp, a.z_sp, a.c_f, a.f_coulomb) > 0.0, (name, z)
            assert a.k_sp * (z - a.z_sp) < 0.0  # (2.93) as printed


def test_table_2_4a_core_reluctance_lets_the_core_saturate():
    """docs/thesis-corrections.md#c-t2-4-core-reluctance: R_c0 = 1.950e6 1/H is in the units of
    R_c0. With it the fitted φ_sat of the same table matters: at the currents of the Section 2.5.2
    pulses (1-9 V over the coil resistance) the flux reaches 17-79 % of φ_sat (measured). Read as the
    reduced R_c0# = R_c0/N², R_c0 would be 1.950e6 · N² = 2.8e12 1/H and the flux would stay below
    5e-6 φ_sat (measured 4.7e-7 to 4.2e-6),
    so φ_sat could not have been identified from those records. The reduced value that follows,
    R_c0/N² = 1.35 1/H, is of the order of Table 6.2's fitted R_c0# = 1.75 1/H."""
    a = preset("thesis-table-2.2")
    Rg = gap_reluctance(a.z_min, a.R_g0, a.dR_g0, a.k1, a.k2)
    for volts in (1.0, 9.0):
        i = volts / a.R
        used = flux_from_current_fk(i, a.N, Rg, a.R_c0, a.phi_sat) / a.phi_sat
        literal = flux_from_current_fk(i, a.N, Rg, a.R_c0 * a.N**2, a.phi_sat) / a.phi_sat
        assert 0.1 < used < 0.95, (volts, used)
        assert literal < 1e-5, (volts, literal)
    assert 0.5 < (a.R_c0 / a.N**2) / 1.75 < 2.0


# ------------------------------------------------------------------------------- Chapter 3
def test_table_3_1_k_eddy_reproduces_the_section_5_3_2_impacts():
    """docs/thesis-corrections.md#c-t3-1-k-eddy: with k_eddy = 1630 1/Ohm the uncontrolled 50 V / 0 V
    cycle of Section 5.3.2 (Table 3.1, z_max = 1.4 mm) lands at −1.572 m/s (making) and 0.873 m/s
    (breaking) within 5 % (measured −2.2 % and −3.0 %), and the coil time constant
    (N² + R k_eddy) / (R (R_g(z_max) + R_c0)) is 0.69 ms. With the printed 1630e3 1/Ohm it is
    38 ms and the armature does not reach either stop within 15 ms."""
    from softlanding.sim import simulate

    valve = preset("thesis-table-3.1").with_overrides(z_max=1.4e-3)
    thesis = {"making": -1.572, "breaking": 0.873}
    for op, v_c in thesis.items():
        r = simulate(valve, 50.0 if op == "making" else 0.0, operation=op, t_end=15e-3)
        assert r.contacts and r.contacts[0].velocity == pytest.approx(v_c, rel=0.05), op
    printed = valve.with_overrides(k_eddy=1630e3)
    for op in thesis:
        r = simulate(printed, 50.0 if op == "making" else 0.0, operation=op, t_end=15e-3)
        assert not r.contacts, op
    Rg = gap_reluctance(valve.z_max, valve.R_g0, valve.dR_g0, valve.k1, valve.k2)
    tau = [(valve.N**2 + valve.R * k) / (valve.R * (Rg + valve.R_c0)) for k in (valve.k_eddy, 1630e3)]
    assert tau[0] == pytest.approx(0.69e-3, rel=0.02) and tau[1] == pytest.approx(38e-3, rel=0.02)


def test_table_3_3_energy_is_the_electrical_energy():
    """docs/thesis-corrections.md#c-t3-3-energy: the "Energy" column of Table 3.3 is read as the
    electrical energy ∫ u ι dt over [t0, t_f]. Its POS/EOS ratios, which do not depend on the
    absolute level, are 1.122 (making) and 1.191 (breaking) in the thesis; ours are 1.136 and
    1.193 (measured), within 2 %. The same ratio of ∫ u² dt (or of ∫ u²/R dt) is 1.64 and 1.67,
    so the column is not the input energy of the EOS cost (3.61)."""
    from softlanding.design.optimal import solve_optimal

    valve = preset("thesis-table-3.1")
    table = {"making": (0.0467, 0.0524), "breaking": (0.0298, 0.0355)}  # Table 3.3, EOS and POS [J]
    for op, (eos_ref, pos_ref) in table.items():
        eos, pos = solve_optimal(valve, op, "eos"), solve_optimal(valve, op, "pos")
        assert pos.energy / eos.energy == pytest.approx(pos_ref / eos_ref, rel=0.02), op
        u2 = pos.cost_terms["input_energy"] / eos.cost_terms["input_energy"]
        assert u2 > 1.3 * pos_ref / eos_ref, (op, u2)


# ------------------------------------------------------------------------------- Chapter 6
def test_6_13_flux_transition_settles_at_ohms_law():
    """docs/thesis-corrections.md#c-6-13-flux-sign: the discrete flux-linkage transition must
    follow the circuit equation (2.1), λ̇ = v − R ι. Held on the lower stop at a constant 12 V, the
    transition of the estimator settles where the model current is v/R (Ohm's law; measured to
    4e-15 relative after 60 ms); with the printed + R h# the flux linkage runs away to λ_sat."""
    from softlanding.estimation import EstimatorModel
    from softlanding.estimation import kernels as K

    Ts, v = 20e-6, 12.0
    m = EstimatorModel.from_actuator(preset("thesis-table-6.1"), R_c0=1.75, lambda_sat=0.0238)
    p = m.pack(Ts)
    x, xo, F = np.zeros(5), np.empty(5), np.empty((5, 5))
    lam_printed = 0.0
    for _ in range(3000):
        K.transition(K.VARIANT_FULL, 1, x, v, p, xo, F)
        x = np.array([0.0, 0.0, xo[2], 0.0, 0.0])  # keep the armature on the stop
        if lam_printed < m.lambda_sat:
            lam_printed += Ts * (v + m.R * float(m.current(0.0, lam_printed, 0.0)))  # (6.13) as printed
    assert float(m.current(0.0, x[2], 0.0)) == pytest.approx(v / m.R, rel=1e-9)
    assert lam_printed >= m.lambda_sat
