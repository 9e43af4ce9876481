"""RAM-GP: generalized Preisach core (model/preisach.py) and the compiled integrator (sim/kernel.py) running it."""

import numpy as np
import pytest

from softlanding.model import preset
from softlanding.errors import ParameterError
from softlanding.model.constants import MU0
from softlanding.model.preisach import HysteronGrid, PreisachParameters, branch_susceptibility, preisach_preset
from softlanding.sim import piecewise_constant, simulate, steady_state

PR = PreisachParameters(M_s=1.0e6, H_c=150.0, sigma=100.0, M_rev=1e5, H_rev=800.0)
PR_GAUSS = PR.with_overrides(distribution="gaussian")
PR_CI = PR.with_overrides(distribution="coercive-interaction", sigma_interaction=160.0)
BOTH = pytest.mark.parametrize("pr", [PR, PR_GAUSS], ids=["lorentzian", "gaussian"])
ALL = pytest.mark.parametrize("pr", [PR, PR_GAUSS, PR_CI], ids=["lorentzian", "gaussian", "coercive-interaction"])


@BOTH
def test_normalization_total_mass(pr):
    # Everett integral over a huge triangle approaches M_s
    assert pr.everett(1e6, -1e6) == pytest.approx(pr.M_s, rel=2e-3)


def test_gaussian_normalization_analytic():
    """The factorized Gaussian's mass over α ≥ β is 2πσ² Φ(√2 H_c/σ) (a normal variate of mean H_c
    exceeding one of mean −H_c): K from the quadrature against that closed form."""
    from scipy.stats import norm

    for Hc, s in ((150.0, 100.0), (0.0, 300.0), (40.0, 800.0)):
        p = PreisachParameters(M_s=1e6, H_c=Hc, sigma=s, distribution="gaussian")
        mass = 2.0 * np.pi * s * s * norm.cdf(np.sqrt(2.0) * Hc / s)
        assert p.amplitude == pytest.approx(1e6 / mass, rel=1e-9)


@BOTH
@pytest.mark.parametrize("H", [-200.0, 0.0, 150.0, 400.0])
def test_branch_susceptibility_matches_everett_derivative(H, pr):
    # ascending major branch from -Hm: M = -E + 2E(H, -Hm), dM/dH = 2 dE/dalpha
    Hm = 1500.0
    d = 1e-3
    fd = 2.0 * (pr.everett(H + d, -Hm) - pr.everett(H - d, -Hm)) / (2 * d)
    chi = branch_susceptibility(H, 1.0, -Hm, False, pr.amplitude, pr.H_c, pr.sigma, pr.shape)
    assert chi == pytest.approx(fd, rel=1e-5)
    # descending branch from +Hm, by the symmetry mu(a, b) = mu(-b, -a)
    chi_d = branch_susceptibility(-H, -1.0, Hm, False, pr.amplitude, pr.H_c, pr.sigma, pr.shape)
    assert chi_d == pytest.approx(chi, rel=1e-10)


@BOTH
def test_virgin_and_reversal_limits(pr):
    K, Hc, s = pr.amplitude, pr.H_c, pr.sigma
    assert branch_susceptibility(0.0, 1.0, 0.0, True, K, Hc, s, pr.shape) == 0.0
    assert branch_susceptibility(300.0, 1.0, 300.0, False, K, Hc, s, pr.shape) == 0.0  # just after a reversal


def test_gaussian_density_is_another_core():
    """Same M_s, H_c, σ: the Gaussian has no heavy tails, so its major loop is squarer (more of M_s
    switches within ±3σ of ±H_c) than the Lorentzian's."""
    Hm = PR.H_c + 3 * PR.sigma
    assert PR_GAUSS.everett(Hm, -Hm) > 0.99 * PR.M_s > PR.everett(Hm, -Hm)


def test_coercive_interaction_normalization_and_quadrature():
    """The coercive-interaction density: K from the closed-form mass against the reference
    simulator's own quadrature, and the kernel's composite Gauss-Legendre branch integral against
    scipy's adaptive quad of μ along the switching line, ascending, descending and virgin."""
    from scipy.integrate import quad

    from softlanding.sim.reference import _coercive_interaction_mass

    assert PR_CI.amplitude == pytest.approx(PR_CI.M_s / _coercive_interaction_mass(150.0, 100.0, 160.0), rel=1e-10)
    K, Hc, s, su = PR_CI.amplitude, PR_CI.H_c, PR_CI.sigma, PR_CI.interaction_width
    for He, ref in ((100.0, -500.0), (300.0, -1500.0), (-200.0, -800.0), (2500.0, -2500.0), (40.0, 30.0)):
        up = branch_susceptibility(He, 1.0, ref, False, K, Hc, s, PR_CI.shape, su)
        exact = 2.0 * quad(lambda b: float(PR_CI.density(He, b)), ref, He, epsabs=0.0, epsrel=1e-12, limit=200)[0]
        assert up == pytest.approx(exact, rel=1e-9, abs=1e-9 * PR_CI.max_susceptibility())
        # descending from the mirrored maximum: μ(α, β) = μ(−β, −α)
        assert branch_susceptibility(-He, -1.0, -ref, False, K, Hc, s, PR_CI.shape, su) == pytest.approx(up, rel=1e-12)
    virgin = branch_susceptibility(400.0, 1.0, 0.0, True, K, Hc, s, PR_CI.shape, su)
    assert virgin == pytest.approx(branch_susceptibility(400.0, 1.0, -400.0, False, K, Hc, s, PR_CI.shape, su))
    assert branch_susceptibility(300.0, 1.0, 300.0, False, K, Hc, s, PR_CI.shape, su) == 0.0
    assert PR_CI.max_susceptibility() >= max(
        virgin, 2.0 * K * quad(lambda b: float(PR_CI.density(0.0, b) / K), -1e4, 0.0, limit=200)[0]
    )


@ALL
def test_gp_trajectory_matches_hysteron_grid(pr):
    """Second algorithm: a grid of relay hysterons driven by the simulated H(t) (minor loops, wiping out)."""
    valve = preset("thesis-table-2.2")
    lv = [6.0, -3.0, 4.0, -1.0, 2.0, 9.0, -9.0, 1.0]
    times = np.arange(len(lv)) * 15e-3
    sig = piecewise_constant(times, lv, "voltage")
    r = simulate(
        valve,
        sig,
        model="gp",
        preisach=pr,
        t_end=times[-1] + 15e-3,
        initial_state=[0, 0, 0, 0],
        fixed_position=True,
        rtol=1e-10,
        max_step=2e-5,
    )
    H = r.core_mmf / valve.l_c
    M = r.flux / (MU0 * valve.A_c) - H
    assert r.stats["reversals"] >= 6 and r.stats["wipe_outs"] >= 2
    # relay states depend only on the extrema: feed the local extrema and a subsample, in time order
    dH = np.diff(H)
    ext = np.flatnonzero(np.sign(dH[1:]) != np.sign(dH[:-1])) + 1
    idx = np.unique(np.concatenate([ext, np.linspace(0, H.size - 1, 300).astype(int)]))
    errs = {}
    Ms = {}
    for n in (400, 1200):
        grid = HysteronGrid(pr, H_max=1.05 * np.abs(H).max(), n=n)
        Ms[n] = np.array([grid.magnetization(h) for h in H[idx]])
        errs[n] = np.abs(Ms[n] - M[idx]).max()
    # the relay grid converges at first order in the cell size towards the kernel's trajectory
    assert errs[1200] < 0.45 * errs[400]
    assert errs[1200] < 0.02 * np.abs(M).max()


def test_gp_energy_balance_and_making():
    valve = preset("thesis-table-2.2")
    r = simulate(valve, 24.0, model="gp", operation="making", t_end=20e-3)
    assert r.contacts and r.contacts[0].velocity < 0
    assert abs(r.energy_balance()["relative_residual"]) < 1e-5
    b = simulate(valve, 0.0, model="gp", operation="breaking", hold_voltage=24.0, t_end=30e-3)
    assert b.contacts and b.contacts[0].velocity > 0
    # the hold is reached by a monotonic rise from the demagnetized core (no reversal yet); switching
    # off reverses H_e once, at its maximum, and leaves it decreasing
    assert steady_state(valve, model="gp", value=24.0, with_memory=True)[1].as_dict() == {
        "reversals": [],
        "direction": 1.0,
    }
    mem = b.settings["preisach_memory"]
    assert len(mem["reversals"]) == 1 and mem["reversals"][0] > 0 and mem["direction"] == -1.0
    # hysteresis: with the coil current gone the core keeps a remanent flux (an anhysteretic core
    # would return to 0); measured 2.6 % of the held flux with the current below 1e-6 of the hold
    assert abs(b.current[-1]) < 1e-4 * abs(b.current[0])
    assert b.flux[-1] > 0.005 * b.flux[0]


def test_bad_input():
    with pytest.raises(ParameterError, match="sigma"):
        PreisachParameters(M_s=1e6, H_c=100.0, sigma=0.0)
    with pytest.raises(ParameterError, match="alpha"):
        PreisachParameters(M_s=1e6, H_c=100.0, sigma=10.0, alpha=1.0)
    with pytest.raises(ParameterError, match="reduced"):
        simulate(preset("thesis-table-2.2"), 1.0, model="gp", reduced=True)
    with pytest.raises(ParameterError, match="model = 'gp'"):
        simulate(preset("thesis-table-2.2"), 1.0, model="ja", preisach=PR)
    with pytest.raises(ParameterError, match="synthetic-valve-gaussian"):
        preisach_preset("nope")
    with pytest.raises(ParameterError, match="distribution"):
        PreisachParameters(M_s=1e6, H_c=100.0, sigma=10.0, distribution="cauchy")
    with pytest.raises(ParameterError, match="sigma_interaction"):
        PreisachParameters(M_s=1e6, H_c=100.0, sigma=10.0, distribution="coercive-interaction", sigma_interaction=-1.0)
    with pytest.raises(ParameterError, match="20 times sigma"):
        PreisachParameters(M_s=1e6, H_c=100.0, sigma=10.0, distribution="coercive-interaction", sigma_interaction=500.0)
    # at the largest accepted ratio the quadrature still resolves the coercive factor
    from scipy.integrate import quad

    wide = PreisachParameters(
        M_s=1e6, H_c=100.0, sigma=10.0, distribution="coercive-interaction", sigma_interaction=200.0
    )
    chi = branch_susceptibility(150.0, 1.0, -900.0, False, wide.amplitude, 100.0, 10.0, wide.shape, 200.0)
    exact = (
        2.0
        * quad(
            lambda b: float(wide.density(150.0, b)), -900.0, 150.0, points=[-50.0], epsabs=0.0, epsrel=1e-12, limit=400
        )[0]
    )
    assert chi == pytest.approx(exact, rel=1e-8)
    from softlanding.identification import IdentificationError

    with pytest.raises(IdentificationError, match="only used with model='gp'"):
        from softlanding.identification.core import fit_core
        from softlanding.identification.synthetic import generate_core_record

        fit_core(
            generate_core_record(preset("thesis-table-2.2"), "fk", amplitudes=(2.0,), periods=1, sampling_rate=10e3),
            preset("thesis-table-2.2"),
            "fk",
            preisach_base=PR,
        )


def test_gp_results_match_the_former_separate_integrator():
    """RAM-GP now runs in the one integrator of sim/kernel.py; its results stay those of the former
    RAM-GP integrator (sim/kernel_gp.py of version 0.1). The numbers below were computed once with
    that code (the pre-move checkout, ``softlanding.sim.gp``) and are pinned here. They agree to
    integration noise: the merged integrator evaluates the same equations through the model functions,
    whose products the compiler orders differently (measured: contact times and velocities within
    3e-13 relative, the memory within 2e-12, the plateau currents within 5e-10 of their range), so
    the bounds are 1e-9 relative for contacts and memory and 1e-7 of the range for the records."""
    from softlanding.thesis.chapter2 import four_pulse_signal

    valve = preset("thesis-table-2.2")
    r = simulate(valve, four_pulse_signal(), model="gp", operation="making", t_end=0.1)
    old_contacts = [
        [0.022765754596758968, -1.781848726010751],
        [0.041107646986894904, 0.8863371511008103],
        [0.0476819004364302, -1.8102507920961017],
        [0.06610764585790416, 0.8863371543743164],
        [0.0726819004843186, -1.8102507374072263],
        [0.0911076447306052, 0.8863371575885556],
    ]
    np.testing.assert_allclose([[c.time, c.velocity] for c in r.contacts], old_contacts, rtol=1e-9, atol=0)
    assert r.settings["preisach_memory"]["direction"] == -1.0
    assert r.settings["preisach_memory"]["reversals"] == pytest.approx([9577.371129519819], rel=1e-9)
    assert (r.stats["reversals"], r.stats["wipe_outs"]) == (7, 3)
    assert [r.flux[-1], r.core_mmf[-1]] == pytest.approx([4.764632670730924e-07, -15.052107722517931], rel=1e-7)
    # nested minor loops at a fixed position, Gaussian core
    lv = [6.0, -3.0, 4.0, -1.0, 2.0, 9.0, -9.0, 1.0, 24.0, 12.0]
    times = np.arange(len(lv)) * 12e-3
    m = simulate(
        valve,
        piecewise_constant(times, lv, "voltage"),
        model="gp",
        preisach="synthetic-valve-gaussian",
        initial_state=(valve.z_max, 0, 0, 0),
        fixed_position=True,
        t_end=times[-1] + 12e-3,
    )
    old_current = [
        0.12499978154842346,
        -0.06249967179154096,
        0.08333313933355904,
        -0.020833213452488775,
        0.04166661898937199,
        0.18749976552705339,
        -0.1874993813338664,
        0.020832922237025545,
        0.4999999998139512,
    ]
    old_flux = [
        4.165533181861886e-06,
        -1.997042002267508e-06,
        2.7518375546818477e-06,
        -5.851520091477592e-07,
        1.3819196553274897e-06,
        6.321573718528859e-06,
        -6.321559960764186e-06,
        4.825844696190814e-07,
        1.468457648046751e-05,
    ]
    ends = times[1:] - 1e-6
    assert np.max(np.abs(np.interp(ends, m.time, m.current) - old_current)) < 1e-7 * np.ptp(old_current)
    assert np.max(np.abs(np.interp(ends, m.time, m.flux) - old_flux)) < 1e-7 * np.ptp(old_flux)
    assert m.settings["preisach_memory"] == {
        "reversals": pytest.approx([3502.209158410807], rel=1e-9),
        "direction": -1.0,
    }
    # breaking from the steady state with its memory
    b = simulate(valve, 0.0, model="gp", operation="breaking", hold_voltage=24.0, t_end=30e-3)
    np.testing.assert_allclose(
        [[c.time, c.velocity] for c in b.contacts], [[0.011107646261867618, 0.886337153187704]], rtol=1e-9, atol=0
    )
    assert b.settings["preisach_memory"]["reversals"] == pytest.approx([9577.371142790957], rel=1e-9)


def test_memory_round_trip_and_bad_memory():
    """A run continued from the memory and state of another equals one run over both intervals."""
    from softlanding.sim import PreisachMemory

    valve = preset("thesis-table-2.2")
    sig = piecewise_constant([0.0, 10e-3, 20e-3], [6.0, -3.0, 2.0], "voltage")
    whole = simulate(
        valve, sig, model="gp", initial_state=(valve.z_max, 0, 0, 0), fixed_position=True, t_end=30e-3, rtol=1e-10
    )
    first = simulate(
        valve, sig, model="gp", initial_state=(valve.z_max, 0, 0, 0), fixed_position=True, t_end=15e-3, rtol=1e-10
    )
    y = (valve.z_max, 0.0, first.flux[-1], first.core_mmf[-1])
    rest = piecewise_constant([0.0, 5e-3], [-3.0, 2.0], "voltage")
    for memory in (first.settings["preisach_memory"], PreisachMemory.coerce(first.settings["preisach_memory"])):
        second = simulate(
            valve, rest, model="gp", initial_state=y, memory=memory, fixed_position=True, t_end=15e-3, rtol=1e-10
        )
        assert second.flux[-1] == pytest.approx(whole.flux[-1], rel=1e-7)
        assert second.settings["preisach_memory"]["reversals"] == pytest.approx(
            whole.settings["preisach_memory"]["reversals"], rel=1e-7
        )
    from softlanding.errors import SimulationError

    with pytest.raises(SimulationError, match="memory="):
        simulate(valve, rest, model="gp", initial_state=y, fixed_position=True, t_end=1e-3)
    with pytest.raises(ParameterError, match="capacity"):
        simulate(
            valve,
            rest,
            model="gp",
            initial_state=y,
            memory=PreisachMemory(tuple(range(300)), 1.0),
            fixed_position=True,
            t_end=1e-3,
        )
