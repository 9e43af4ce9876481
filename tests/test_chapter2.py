"""Chapter 2 model comparison (Table 2.5 pattern, four-pulse run), identifiability and the CLI."""

import math

import pytest
from typer.testing import CliRunner

from softlanding.cli import app
from softlanding.identification.identifiability import identifiability
from softlanding.thesis.chapter2 import compare_models, four_pulse_timing


def test_compare_models_quick_pattern():
    out = compare_models(quick=True)
    t = out["table_2_5"]
    # RAM-FK several times worse than the RAM-GP refit; RAM-JA close to it (quick, unconverged: 2x)
    assert t["fk"]["wNRMSE_flux_percent"] > 3 * t["gp"]["wNRMSE_flux_percent"]
    assert t["fk"]["wNRMSE_current_percent"] > 3 * t["gp"]["wNRMSE_current_percent"]
    assert t["ja"]["wNRMSE_flux_percent"] < 2 * t["gp"]["wNRMSE_flux_percent"]
    assert t["ja"]["wNRMSE_current_percent"] < 2 * t["gp"]["wNRMSE_current_percent"]


def test_four_pulse_three_models_agree_on_contacts():
    tm = four_pulse_timing(repeat=2, interpreted_repeat=1)
    models = ("fk", "ja", "gp", "gp_quadrature")
    assert [tm[m]["contacts"] for m in models] == [6] * 4
    assert tm["gp_quadrature"]["distribution"] == "coercive-interaction"
    # the scipy path at ode45's default tolerances (the thesis' setting) sees the same six contacts
    it = tm["interpreted"]
    assert [it[m]["contacts"] for m in models] == [6] * 4
    # the timing ratios are reported (not judged here: no timed assertions in tests, and recomputing
    # them as the code does could not fail)
    assert all(math.isfinite(it[k]) and it[k] > 0 for k in ("ratio_gp_over_ja", "ratio_gp_quadrature_over_ja"))


def test_compare_models_over_records_summary():
    from softlanding.thesis.chapter2 import compare_models_over_records

    over = compare_models_over_records([0, 1], quick=True)
    assert over["seeds"] == [0, 1] and len(over["runs"]) == 2
    for key, v in over["ratios"].items():
        per = [run["ratios"][key] for run in over["runs"]]
        assert v["per_record"] == per and min(per) <= v["median"] <= max(per)
        assert v["worst"] == (max(per) if key.startswith("ja_") else min(per))


def test_fk_reduced_identifiable():
    """The symbolic rank through the on-disk cache the report uses: computed (about a minute) the first
    time these sources run on a machine, read back afterwards (the key is the hash of the symbolic
    sources and the sympy/mpmath versions, so a changed source is computed again)."""
    r = identifiability("fk", "reduced")
    assert r.full_rank and r.rank == 6 and r.parameters[0] == "lambda"
    assert min(r.singular_values) > 1e-25  # the rank threshold of _rank at 60 digits


def test_rank_routine_sees_a_rank_deficiency():
    """The identifiability verdicts rest on _rank: a routine that always said "full" passed the
    full-rank case alone. Two proportional columns lose one rank; a 1e-20 relative difference (above
    the 1e-25 threshold at 60 digits) keeps it."""
    import sympy as sp

    from softlanding.identification.identifiability import _rank

    a, b, c = sp.symbols("a b c")
    subs = {a: sp.Rational(3, 7), b: sp.Rational(5, 11), c: sp.Rational(2, 3)}
    deficient = sp.Matrix([[a, 2 * a, 1], [b, 2 * b, 3], [a * c + b, 2 * a * c + 2 * b, 5], [c, 2 * c, a]])
    rank, rel = _rank(deficient, subs, exact=False)
    assert rank == 2 and rel[-1] < 1e-40
    nearly = deficient.copy()
    nearly[0, 1] = 2 * a * (1 + sp.Rational(1, 10**20))
    assert _rank(nearly, subs, exact=False)[0] == 3


def test_cli_identify_gap(tmp_path):
    runner = CliRunner()
    p = tmp_path / "gap.csv"
    res = runner.invoke(app, ["identify", "synthetic", "--kind", "gap", "--out", str(p)])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["identify", "gap", "--data", str(p), "--json"])
    assert res.exit_code == 0 and "NRMSE_reluctance" in res.output
    bad = tmp_path / "bad.csv"
    bad.write_text("position,reluctance [1/H],derivative [1/(H m)]\n")
    res = runner.invoke(app, ["identify", "gap", "--data", str(bad)])
    assert res.exit_code == 2 and "unit" in res.output


@pytest.mark.parametrize(
    "name", ["synthetic-valve", "synthetic-valve-gaussian", "synthetic-valve-coercive-interaction"]
)
def test_valve_preisach_preset_is_the_derived_fit(name):
    """The synthetic RAM-GP truth is RAM-GP (α_mf included) fitted to the RAM-JA Table 2.4b record, the
    Gaussian and coercive-interaction cores the same fit with their densities. Refitting from the
    preset (one start): the errors stay those of the preset within 1 %, and every parameter the fit
    determines (relative standard deviation below 10 %) stays within the rounding (1 %) or half its
    standard deviation. Flat directions (the Gaussian core's M_s and M_rev trade off, its H_c is
    weakly determined) move when the compiled code rounds differently, as a fresh compile and a cached
    load do, so they are judged by the errors only."""
    from softlanding.model import preset
    from softlanding.identification.core import CoreProblem
    from softlanding.identification.flux import estimate_flux
    from softlanding.identification.synthetic import generate_core_record
    from softlanding.model.preisach import preisach_preset
    from softlanding.thesis.chapter2 import derive_valve_preisach

    pr = preisach_preset(name)
    derived, fit = derive_valve_preisach(n_starts=1, start=pr, distribution=pr.distribution)
    assert fit.converged and not fit.at_bounds
    assert derived.distribution == pr.distribution and derived.name == pr.name
    valve = preset("thesis-table-2.2")
    record = generate_core_record(valve, "ja", seed=1)  # the record derive_valve_preisach fits
    prob = CoreProblem(record, valve, "gp", flux=estimate_flux(record, N=valve.N), preisach_base=pr)
    at_preset = prob.errors({k: getattr(pr, k) for k in pr.FIELDS})
    for e in ("wNRMSE_flux", "wNRMSE_current"):
        assert fit.errors[e] == pytest.approx(at_preset[e], rel=0.01), e
    std = fit.as_dict()["parameters"]
    for k in pr.FIELDS:
        if std[k]["std"] < 0.1 * abs(getattr(derived, k)):
            tol = max(0.01 * getattr(pr, k), 0.5 * std[k]["std"])
            assert getattr(derived, k) == pytest.approx(getattr(pr, k), abs=tol), k


def test_compare_models_on_a_core_no_model_contains():
    """Nearly noise-free two-block records, RAM-GP refit started from the valve core both times: on a
    Lorentzian truth it falls to the flux estimate's floor and its current error to 0.1 %; on the
    Gaussian core, which its Lorentzian cannot take, the current error stays ten times larger.
    compare_models takes the core by name and reports it."""
    from softlanding.model import preset
    from softlanding.identification.core import PARAMS, fit_core
    from softlanding.identification.flux import estimate_flux
    from softlanding.identification.synthetic import ProbeNoise, generate_core_record
    from softlanding.model.preisach import VALVE_PREISACH, preisach_preset

    valve = preset("thesis-table-2.2")
    faint = ProbeNoise(current_rms=1e-6, current_offset=0.0, voltage_rms=1e-5, bits=0)  # not flat: not "clipped"
    start = {k: getattr(VALVE_PREISACH, k) for k in PARAMS["gp"]}
    fits = {}
    for name, truth in (
        ("lorentzian", VALVE_PREISACH.with_overrides(H_c=300.0, sigma=350.0)),
        ("gaussian", preisach_preset("synthetic-valve-gaussian")),
    ):
        rec = generate_core_record(valve, "gp", preisach=truth, amplitudes=(2.0, 9.0), noise=faint)
        fits[name] = fit_core(
            rec, valve, "gp", flux=estimate_flux(rec, N=valve.N), initial=start, n_starts=1, max_nfev=60, strict=False
        )
        assert fits[name].converged and not fits[name].at_bounds
    lor, gau = fits["lorentzian"].errors, fits["gaussian"].errors
    assert lor["wNRMSE_flux"] <= 1.1 * lor["noise_floor"]["wNRMSE_flux"]
    assert lor["wNRMSE_current"] < 3e-3 < 8e-3 < gau["wNRMSE_current"]
    assert gau["wNRMSE_flux"] > 1.5 * gau["noise_floor"]["wNRMSE_flux"]
    out = compare_models(quick=True, preisach="synthetic-valve-gaussian")
    assert out["truth"]["preisach"]["distribution"] == "gaussian"
