"""What the reproduction report judges, and on what: the Table 2.5 targets as restated in 0.3 (the
records of RAM-GP's own core are shown, the cores no fitted model contains are judged at the full
protocol) and the Section 2.5.3 timing targets (judged for the quadrature RAM-GP only). The studies
themselves are replaced by stand-ins with known ratios, so each verdict can be checked exactly."""

from __future__ import annotations

import statistics

import pytest

from softlanding.thesis import chapter2, report_studies
from softlanding.thesis.report import StudyContext


def _comparison_run(fk, ja, gp, floor=(0.5, 1.8)):
    """One compare_models result with the given (flux, current) errors [%] of each model."""
    table = {
        m: {"wNRMSE_flux_percent": e[0], "wNRMSE_current_percent": e[1], "converged": True, "at_bounds": []}
        for m, e in (("fk", fk), ("ja", ja), ("gp", gp))
    }
    ratios = {
        f"{a}_over_{b}_{w}": table[a][f"wNRMSE_{w}_percent"] / table[b][f"wNRMSE_{w}_percent"]
        for a, b in (("ja", "gp"), ("fk", "gp"), ("fk", "ja"))
        for w in ("flux", "current")
    }
    return {
        "table_2_5": table,
        "ratios": ratios,
        "noise_floor_percent": {"wNRMSE_flux": floor[0], "wNRMSE_current": floor[1]},
    }


def _over(runs):
    """compare_models_over_records' summary of ``runs`` (median; worst = max for JA/GP, min else)."""
    summary = {}
    for key in runs[0]["ratios"]:
        vals = [r["ratios"][key] for r in runs]
        summary[key] = {
            "per_record": vals,
            "median": statistics.median(vals),
            "worst": max(vals) if key.startswith("ja_") else min(vals),
        }
    return {"seeds": list(range(len(runs))), "runs": runs, "ratios": summary}


#: (fk, ja, gp) errors per core: on the Gaussian core FK's current error is only 3.5x RAM-JA's
CORES = {
    None: [((15.0, 11.0), (2.1, 2.1), (1.9, 1.5))],
    "synthetic-valve-gaussian": [((18.0, 12.0), (3.0, 3.4), (1.4, 2.3)), ((17.0, 12.5), (3.2, 3.3), (1.5, 2.2))],
    "synthetic-valve-coercive-interaction": [((15.0, 10.6), (2.3, 2.5), (2.0, 1.7))],
}


@pytest.fixture
def stand_in(monkeypatch):
    calls = []

    def fake(seeds, *, quick=False, plot=None, progress=False, preisach=None):
        calls.append((preisach, len(list(seeds)), quick))
        errors = CORES[preisach]
        return _over([_comparison_run(*e) for e in errors])

    monkeypatch.setattr(chapter2, "compare_models_over_records", fake)
    return calls


def _run(tmp_path, size):
    ctx = StudyContext(tmp_path, size, None, None, "ch2_models", False)
    report_studies.model_comparison(ctx)
    return {c.quantity: c for c in ctx.comparisons}


def test_table_2_5_judged_on_cores_no_model_contains(tmp_path, stand_in):
    comps = _run(tmp_path, "full")
    # the records of RAM-GP's own core: shown, never judged
    own = [c for q, c in comps.items() if "own Lorentzian core" in q]
    assert len(own) == 2 and all(c.criterion == "none" and c.within is None for c in own)
    gauss_current = comps[
        "RAM-FK error at least 4x that of both hysteretic models (current), gaussian core, worst of 2 records"
    ]
    # worst record of FK/JA in current: min(12/3.4, 12.5/3.3) = 3.53 < 4: a MISS, the ratio shown
    assert gauss_current.criterion == "at_least" and gauss_current.ours == pytest.approx(12.0 / 3.4)
    assert gauss_current.within is False
    coercive_flux = comps[
        "RAM-FK error at least 4x that of both hysteretic models (flux), coercive-interaction core, one record"
    ]
    assert coercive_flux.within is True and coercive_flux.ours == pytest.approx(15.0 / 2.3)
    ja = comps["RAM-JA error within 3x of RAM-GP's (flux), gaussian core, worst of 2 records"]
    assert ja.criterion == "at_most" and ja.ours == pytest.approx(3.0 / 1.4) and ja.within is True
    assert {p for p, _, _ in stand_in} == set(CORES)


def test_table_2_5_reduced_protocol_shows_without_judging(tmp_path, stand_in):
    comps = _run(tmp_path, "quick")
    restated = [c for c in comps.values() if c.source == "Table 2.5 (restated)"]
    assert len(restated) == 8 and all(c.criterion == "none" for c in restated)
    assert all(quick for _, _, quick in stand_in)


def test_smoke_size_runs_no_second_core(tmp_path, stand_in):
    _run(tmp_path, "smoke")
    assert [p for p, _, _ in stand_in] == [None]


def test_timing_targets_judged_for_the_quadrature_ram_gp_only(tmp_path, monkeypatch):
    def timing(ms):
        t = {m: {"median_ms": v, "contacts": 6} for m, v in ms.items()}
        t["gp_quadrature"]["preisach"] = "synthetic-valve-coercive-interaction"
        t["ratio_gp_over_ja"] = ms["gp"] / ms["ja"]
        t["ratio_gp_quadrature_over_ja"] = ms["gp_quadrature"] / ms["ja"]
        return t

    compiled = timing({"fk": 0.4, "ja": 1.2, "gp": 1.0, "gp_quadrature": 9.0})
    compiled["interpreted"] = timing({"fk": 15.0, "ja": 16.0, "gp": 19.0, "gp_quadrature": 90.0})
    monkeypatch.setattr(chapter2, "four_pulse_timing", lambda *a, **k: compiled)
    ctx = StudyContext(tmp_path, "smoke", None, None, "ch2_four_pulse", False)
    report_studies.four_pulse(ctx)
    comps = {c.quantity: c for c in ctx.comparisons}
    for label in ("compiled", "scipy RK45"):
        closed = comps[f"RAM-GP at least 5x slower than RAM-JA, {label}, RAM-GP closed-form Lorentzian"]
        quad = comps[f"RAM-GP at least 5x slower than RAM-JA, {label}, RAM-GP density integrated each step"]
        assert closed.criterion == "none" and closed.within is None and "not judged" in closed.note
        assert quad.criterion == "at_least" and quad.within is True
        order = comps[f"run-time ordering, {label}, RAM-GP closed-form Lorentzian"]
        assert order.criterion == "none" and order.within is None
        assert comps[f"run-time ordering, {label}, RAM-GP density integrated each step"].within is True


def test_sampling_sweep_says_whether_the_armature_touched(tmp_path):
    """Fig. 5.3 at two periods (the smoke size): beside v_c,eq, whether each operation touched its
    stop, the residual gap and the time to touch. At 10 µs the making hovers above z_min (no
    landing, a gap of about a µm), at 100 µs it lands; breaking lands at both."""
    ctx = StudyContext(tmp_path, "smoke", None, None, "ch5_sampling", False)
    report_studies.smc_sampling(ctx)
    comps = {c.quantity: c for c in ctx.comparisons}
    hover = comps["making at T_s = 10 µs: the armature touched its stop"]
    assert hover.ours == "no" and "never touched" in hover.note and "residual gap" in hover.note
    assert comps["making at T_s = 100 µs: the armature touched its stop"].ours == "yes"
    for period in (10, 100):
        c = comps[f"breaking at T_s = {period} µs: the armature touched its stop"]
        assert c.ours == "yes" and "reference motion ended" in c.note
    rows = {r["sample_period"]: r for r in _csv_rows(tmp_path / ctx.tables["sampling_sweep"])}
    assert rows[1e-5]["touch_delay_making"] == "" and float(rows[1e-5]["residual_gap_making"]) > 1e-7


def _csv_rows(path):
    import csv

    with open(path, newline="") as f:
        return [{**r, "sample_period": float(r["sample_period"])} for r in csv.DictReader(f)]


def test_section_4_5_3_conclusions(tmp_path, monkeypatch):
    """Fig. 4.2's paragraph on stand-in studies: the costs grow with σ_p, the NM − BO gap grows, breaking
    below making, BO's gain over NM smaller in breaking. One stand-in breaks the gap's growth."""
    from softlanding.thesis import chapter4

    final = {  # (σ_p, search) -> (making, breaking) mean running cost at j = J [m²/s²]
        (1e-3, "bo"): (0.010, 0.004),
        (1e-3, "nm"): (0.020, 0.006),
        (1e-3, "ps"): (0.05, 0.02),
        (1e-3, "baseline"): (0.03, 0.01),
        (1e-2, "bo"): (0.030, 0.008),
        (1e-2, "nm"): (0.070, 0.009),
        (1e-2, "ps"): (0.09, 0.03),
        (1e-2, "baseline"): (0.08, 0.02),
    }

    def fake(ctx, store, search, *, sigma_p, **kw):
        mk, br = final[(sigma_p, search)]
        return {
            op: {"mean": [9.0, v], "p25": [9.0, v], "p75": [9.0, v]} for op, v in (("making", mk), ("breaking", br))
        }

    monkeypatch.setattr(report_studies, "_r2r_summary", fake)
    monkeypatch.setattr(report_studies, "plot_running_cost", lambda *a, **k: None)
    setups = []

    def setup(**kw):
        setups.append(kw)
        return {"operations": {op: {"active": list(range(7 if kw else 6))} for op in ("making", "breaking")}}

    monkeypatch.setattr(chapter4, "current_setup", setup)
    ctx = StudyContext(tmp_path, "quick", None, None, "ch4_r2r", False)
    report_studies.r2r_comparison(ctx)
    comps = {c.quantity: c for c in ctx.comparisons}
    assert comps["making: every search's cost grows with σ_p"].within is True
    assert comps["making: the gap R2R-NM − R2R-BO grows with σ_p"].within is True  # 0.01 -> 0.04
    assert comps["breaking: the gap R2R-NM − R2R-BO grows with σ_p"].within is False  # 0.002 -> 0.001
    assert comps["σ_p = 0.01: breaking costs below making for every search"].within is True
    gain = comps["σ_p = 0.001: R2R-BO's improvement over R2R-NM smaller in breaking than in making"]
    assert gain.within is True and "making 50 %, breaking 33 %" in gain.note
    # the other reading of the POS weights: shown, not judged
    assert setups == [{}, {"weights": (1e6, 1.0, 1.0)}]
    other = comps["σ_p = 0.01, making: R2R-BO < R2R-NM < R2R-PS at j = 200, Chapter 3's POS weights"]
    assert other.criterion == "none" and other.ours == "yes" and "d = 7" in other.note


def test_costs_pooled_in_blocks_of_five(tmp_path):
    """Fig. B.3's grouping: each point pools runs × 5 costs; checked against a direct computation,
    with a trailing incomplete block dropped, and drawn."""
    import numpy as np

    from softlanding.errors import ParameterError
    from softlanding.plotting import plot_grouped_costs
    from softlanding.thesis.chapter4 import summarize_groups

    rng = np.random.default_rng(3)
    res = {"making_cost": rng.lognormal(size=(7, 23)), "breaking_cost": rng.lognormal(size=(7, 23))}
    g = summarize_groups(res, 5)
    assert g["making"]["last"] == [5, 10, 15, 20]
    for k in range(4):
        pooled = res["breaking_cost"][:, 5 * k : 5 * k + 5].ravel()
        assert g["breaking"]["mean"][k] == pytest.approx(pooled.mean(), rel=1e-14)
        assert g["breaking"]["p75"][k] == pytest.approx(np.percentile(pooled, 75), rel=1e-14)
    with pytest.raises(ParameterError, match="group"):
        summarize_groups(res, 0)
    fig = plot_grouped_costs({"bo": g, "ps": summarize_groups(res, 5)}, tmp_path / "b3.png", "test")
    assert (tmp_path / "b3.png").stat().st_size > 10_000 and len(fig.axes) == 2


def test_fig_c7_both_readings(tmp_path, monkeypatch):
    from softlanding.thesis import chapter4

    def fake(ctx, store, search, *, sigma_p, setup, **kw):
        v = 0.02 if setup["reduce"] == "none" else 0.01  # d = 9 above the reduced vector
        return {op: {"mean": [1.0, v], "p25": [1.0, v], "p75": [1.0, v]} for op in ("making", "breaking")}

    def setup(reduce="thesis", weights=None):
        d = 9 if reduce == "none" else (6 if weights is None else 7)
        return {"reduce": reduce, "operations": {op: {"active": list(range(d))} for op in ("making", "breaking")}}

    monkeypatch.setattr(report_studies, "_r2r_summary", fake)
    monkeypatch.setattr(report_studies, "plot_running_cost", lambda *a, **k: None)
    monkeypatch.setattr(chapter4, "current_setup", setup)
    ctx = StudyContext(tmp_path, "quick", None, None, "appC_r2r", False)
    report_studies.reduction_r2r(ctx)
    comps = {c.quantity: c for c in ctx.comparisons}
    c = comps["σ_p = 0.01, making: R2R-BO after Algorithm 4.4 (d = 7) below d = 9 at j = 200, Chapter 3's POS weights"]
    assert c.criterion == "none" and c.ours == "yes" and "ratio 2.00" in c.note
