"""Learning from the coil signals: record-returning plants (protocol 3), the smoother-based cost,
flagged operations (bad records, a diverging smoother), and the model-adaptive search."""

import json
import math
import sys
import textwrap

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softlanding.control.r2r import (
    Evaluation,
    ExternalPlant,
    Plant,
    PlantError,
    R2RLoop,
    SimulatedPlant,
    generate_input,
    record_evaluation,
    running_average,
)
from softlanding.control.sensorless import Measurement
from softlanding.errors import ParameterError
from softlanding.records import Record

PY = sys.executable


@pytest.fixture(scope="module")
def fig42():
    from softlanding.thesis.chapter4 import current_setup, make_parametrizations, nominal_actuator

    setup = current_setup()
    return setup, make_parametrizations(setup), nominal_actuator(setup["actuator"])


@pytest.fixture(scope="module")
def cost(fig42):
    from softlanding.thesis.coil_learning import smoother_cost

    return smoother_cost(fig42[0])


def _plant(fig42, **kw):
    from softlanding.thesis.coil_learning import RECORD_PERIOD

    _, _, a = fig42
    return SimulatedPlant(a, sigma_p=1e-3, seed=0, run=0, record_period=RECORD_PERIOD, **kw)


# ----------------------------------------------------------------------------- measurement
def test_measurement_noise_and_quantization():
    rng = np.random.default_rng(0)
    x = np.linspace(0.0, 1.0, 20001)
    y = Measurement(sigma_current=2e-3).apply(x, rng)
    # 20001 samples: the sample std is within 3 % of sigma (its standard error is 0.5 %)
    assert np.std(y - x) == pytest.approx(2e-3, rel=0.03)
    q = Measurement(sigma_current=0.0, adc_step=1e-3).apply(x, rng)
    assert np.allclose(q / 1e-3, np.round(q / 1e-3), atol=1e-9)
    assert np.max(np.abs(q - x)) <= 0.5e-3 + 1e-12


def test_simulated_record_and_unchanged_draws(fig42):
    _, params, _ = fig42
    plain = _plant(fig42)
    rec_plant = _plant(fig42, measurement=Measurement(sigma_current=2e-3, adc_step=5e-4))
    for op in ("making", "breaking"):
        inp = generate_input(params[op], np.full(params[op].dim, 0.2))
        a, b = plain.evaluate(3, inp), rec_plant.evaluate(3, inp)
        assert a.record is None
        assert b.cost == a.cost and b.info["true_cost"] == a.info["true_cost"]  # the plant draws are unchanged
        r = b.record
        assert isinstance(r, Record) and r.metadata["input"] == "current"
        assert r.time[0] == 0.0 and r.time[-1] >= inp.t_end - 1e-5
        assert np.allclose(np.diff(r.time), 1e-5)
        assert set(np.unique(r.contact)) <= {1, 2, 3} and r.contact[-1] == (1 if op == "making" else 3)
        assert np.allclose(r.current / 5e-4, np.round(r.current / 5e-4), atol=1e-6)
        # probe noise 2 mA and rounding (5e-4 A)^2/12: the error std within 10 % of sqrt(sum)
        err = r.current - r.truth["current"]
        assert np.std(err) == pytest.approx(math.sqrt(2e-3**2 + 5e-4**2 / 12), rel=0.1)
        # the simulated current is the applied one (current source)
        assert np.max(np.abs(r.truth["current"] - np.interp(r.time, inp.times, inp.values))) < 1e-6
        # same commutation -> same noise (a resumed session sees the same record)
        assert np.array_equal(rec_plant.evaluate(3, inp).record.current, r.current)


def test_record_cost_needs_measurement(fig42):
    from softlanding.errors import ParameterError

    with pytest.raises(ParameterError, match="measurement"):
        _plant(fig42, record_cost=lambda r, op: (0.0, {}))


# ----------------------------------------------------------------------------- smoother cost
def test_smoother_cost_follows_the_true_cost(fig42, cost):
    """Over decisions spread across the box the smoothed cost ranks the making commutations as the
    true cost does: Spearman correlation > 0.3 (measured 0.5-0.6 over 15 random decisions, the
    breaking much lower: there the flux has decayed at the landing and the contact is hardly
    observable, docs/coil-learning.md)."""
    from scipy.stats import spearmanr

    _, params, _ = fig42
    plant = _plant(fig42, measurement=Measurement(sigma_current=2e-3), record_cost=cost)
    rng = np.random.default_rng(5)
    true, seen = [], []
    for j in range(12):
        ev = plant.evaluate(j, generate_input(params["making"], rng.uniform(-0.8, 0.8, params["making"].dim)))
        assert not ev.flagged, ev.flag
        true.append(ev.info["true_cost"])
        seen.append(ev.cost)
    assert spearmanr(true, seen).statistic > 0.3


def test_smoother_cost_failure_and_divergence(fig42, cost):
    from softlanding.errors import SimulationError

    _, params, _ = fig42
    plant = _plant(fig42, measurement=Measurement(sigma_current=2e-3))
    inp = generate_input(params["making"], np.zeros(params["making"].dim))
    r = plant.evaluate(0, inp).record
    # cut before the landing: the contact state does not end on z_min -> a failed commutation
    k = int(np.flatnonzero(r.contact == 2)[3])
    cut = Record(time=r.time[:k], voltage=r.voltage[:k], current=r.current[:k], contact=r.contact[:k])
    assert cost(cut, "making") == (cost.failure_cost, {"smoothed_contacts": 0, "smoothed_landed": False})
    # a model whose core saturates at a tenth of the flux linkage: the filter diverges
    bad = type(cost)(cost.model.with_overrides(lambda_sat=cost.model.lambda_sat / 10), cost.Q, eddy_gain=cost.eddy_gain)
    with pytest.raises(SimulationError, match="diverged"):
        bad(r, "making")
    ev = record_evaluation(7, inp, r, bad, {"true_cost": 1.0})
    assert ev.flagged and math.isnan(ev.cost)
    assert "commutation 7 (making)" in ev.flag and "diverged" in ev.flag


@pytest.mark.parametrize("case", ["nan", "length", "short", "clipped", "no-contact"])
def test_bad_records_are_flagged(fig42, cost, case):
    _, params, _ = fig42
    inp = generate_input(params["making"], np.zeros(params["making"].dim))
    r = _plant(fig42, measurement=Measurement(sigma_current=2e-3)).evaluate(0, inp).record
    cols = {"time": r.time, "voltage": r.voltage, "current": r.current.copy(), "contact": r.contact}
    expect = {
        "nan": "non-finite",
        "length": "rows",
        "short": "covers",
        "clipped": "clipped",
        "no-contact": "contact",
    }[case]
    if case == "nan":
        cols["current"][100] = np.nan
    elif case == "length":
        cols["current"] = cols["current"][:-5]
    elif case == "short":
        cols = {k: v[: v.size // 2] for k, v in cols.items()}
    elif case == "clipped":
        top = float(cols["current"].max())
        k = int(np.argmax(cols["current"])) - 15
        cols["current"][k : k + 30] = top + 0.05  # entered by a jump, stuck for 30 samples
    else:
        del cols["contact"]
    ev = record_evaluation(4, inp, {k: v.tolist() for k, v in cols.items()}, cost, {})
    assert ev.flagged and math.isnan(ev.cost), ev
    assert ev.flag.startswith("commutation 4 (making): cost flagged:") and expect in ev.flag, ev.flag


# ----------------------------------------------------------------------------- flagged in the loop
class _FlaggingPlant(Plant):
    """Cost = |χ|² + j; every third operation is flagged."""

    def __init__(self):
        self.n = 0

    def evaluate(self, commutation, inp):
        self.n += 1
        if self.n % 3 == 0:
            return Evaluation(math.nan, {}, None, f"commutation {commutation} ({inp.operation}): cost flagged: test")
        return Evaluation(float(np.sum(inp.values[:2] ** 2)) + 0.01 * commutation, {})


def test_loop_does_not_tell_flagged_costs():
    from softlanding.control.r2r import BangBangParametrization
    from softlanding.control.search import make_search

    params = {op: BangBangParametrization(op) for op in ("making", "breaking")}
    searches = {op: make_search("nm", 2, [0, 0], [1, 1], seed=k) for k, op in enumerate(params)}
    loop = R2RLoop(params, searches, _FlaggingPlant())
    out = loop.run(9)
    n_flag = sum(int(np.isnan(out[op]).sum()) for op in out)
    assert n_flag == len(loop.flags) == 6
    assert sum(s.n_told for s in searches.values()) == 18 - 6
    c = out["making"]
    ok = np.isfinite(c)
    assert running_average(c)[-1] == pytest.approx(np.mean(c[ok]))
    assert np.allclose(running_average(np.array([1.0, 3.0])), [1.0, 2.0])  # unchanged without NaN


def test_loop_stops_on_a_persistently_flagged_decision():
    from softlanding.control.r2r import BangBangParametrization
    from softlanding.control.search import make_search

    class Always(Plant):
        def evaluate(self, commutation, inp):
            return Evaluation(math.nan, {}, None, f"commutation {commutation} ({inp.operation}): cost flagged: bad")

    params = {op: BangBangParametrization(op) for op in ("making", "breaking")}
    searches = {op: make_search("nm", 2, [0, 0], [1, 1], seed=k) for k, op in enumerate(params)}
    seen = []
    loop = R2RLoop(params, searches, Always(), on_evaluation=lambda j, op, chi, ev, s: seen.append((j, op)))
    with pytest.raises(PlantError, match="5 making operations in a row .* commutation 4 \\(making\\)"):
        loop.run(20)
    assert seen[-1] == (4, "making") and len(seen) == 9  # every flagged operation was handed on (stored)


def test_loop_penalizes_a_stalled_decision_in_a_study():
    """on_stall="penalize" (Monte Carlo studies): after 5 flagged operations in a row of one
    decision the search is told the plant's failure cost for it and moves on; the flagged costs stay
    NaN in the history, the stall is counted, and the stalls are found again from the NaN runs."""
    from softlanding.control.r2r import BangBangParametrization
    from softlanding.control.search import make_search
    from softlanding.thesis.coil_learning import count_stalls

    class BadDecision(Plant):
        failure_cost = 4.0

        def __init__(self):
            self.bad = None

        def evaluate(self, commutation, inp):
            key = tuple(np.round(inp.values, 12))
            if inp.operation == "breaking" and (self.bad is None or key == self.bad):
                self.bad = key  # the first breaking decision's records cannot be used
                return Evaluation(math.nan, {}, None, f"commutation {commutation} (breaking): cost flagged: bad")
            return Evaluation(float(np.sum(inp.values[:2] ** 2)), {})

    params = {op: BangBangParametrization(op) for op in ("making", "breaking")}
    searches = {op: make_search("nm", 2, [0, 0], [1, 1], seed=k) for k, op in enumerate(params)}
    loop = R2RLoop(params, searches, BadDecision(), on_stall="penalize")
    out = loop.run(12)
    b = out["breaking"]
    assert loop.stalls["making"] == 0 and loop.stalls["breaking"] >= 1
    assert np.isnan(b[:5]).all() and np.isfinite(b[5])  # told the penalty, the search moved on
    # every usable cost and every penalty were told (the simplex may come back to the bad decision)
    assert searches["breaking"].n_told == int(np.isfinite(b).sum()) + loop.stalls["breaking"]
    assert count_stalls(b[None, :]) == loop.stalls["breaking"] and count_stalls(out["making"][None, :]) == 0
    assert count_stalls(np.array([[np.nan] * 11 + [1.0]])) == 2
    for bad, msg in ((dict(on_stall="retry"), "on_stall = 'retry'"), (dict(stall_cost=-1.0), "stall_cost = -1.0")):
        with pytest.raises(ParameterError, match=msg):
            R2RLoop(params, searches, BadDecision(), **bad)


def test_running_average_all_flagged_start():
    ra = running_average(np.array([np.nan, 2.0, 4.0]))
    assert math.isnan(ra[0]) and ra[1:].tolist() == [2.0, 3.0]


# ----------------------------------------------------------------------------- protocol 3
PLANT3 = textwrap.dedent("""
    import json, os, sys
    version = int(os.environ.get("PLANT_PROTOCOL", "3"))
    mode = os.environ.get("PLANT_MODE", "ok")
    rec = json.load(open(os.environ["PLANT_RECORD"]))
    n = 0
    for line in sys.stdin:
        m = json.loads(line)
        if m["type"] == "hello":
            print(json.dumps({"type": "hello", "protocol": version, "id": m["id"]}), flush=True)
        elif m["type"] == "apply":
            n += 1
            r = dict(rec)
            if mode == "nan" and n == 2:
                r["current"] = [float("nan")] + r["current"][1:]
            if mode == "cost":
                print(json.dumps({"type": "result", "id": m["id"], "cost": 0.5}), flush=True)
                continue
            print(json.dumps({"type": "result", "id": m["id"], "record": r}), flush=True)
        elif m["type"] == "close":
            break
""")


@pytest.fixture
def plant3(tmp_path, fig42):
    _, params, _ = fig42
    inp = generate_input(params["making"], np.zeros(params["making"].dim))
    r = _plant(fig42, measurement=Measurement(sigma_current=2e-3)).evaluate(0, inp).record
    path = tmp_path / "record.json"
    path.write_text(json.dumps({k: getattr(r, k).tolist() for k in ("time", "voltage", "current", "contact")}))
    script = tmp_path / "plant3.py"
    script.write_text(PLANT3)
    return script, path, inp, r


def test_protocol3_record_cost(plant3, cost):
    import os

    script, path, inp, r = plant3
    env = {**os.environ, "PLANT_RECORD": str(path), "PLANT_MODE": "nan"}
    with ExternalPlant([PY, str(script)], env=env, record_cost=cost) as pl:
        assert pl.protocol == 3
        ev = pl.evaluate(0, inp)
        assert not ev.flagged and ev.cost == pytest.approx(cost(r, "making")[0], rel=1e-12)
        ev2 = pl.evaluate(1, inp)  # the plant sends a NaN: flagged, the plant keeps going
        assert ev2.flagged and "commutation 1 (making)" in ev2.flag and "non-finite" in ev2.flag
        assert not pl.evaluate(2, inp).flagged


def test_protocol3_refusals(plant3, cost):
    import os

    script, path, inp, _ = plant3
    env = {**os.environ, "PLANT_RECORD": str(path), "PLANT_PROTOCOL": "2"}
    with pytest.raises(PlantError, match="protocol 2 without records"):
        ExternalPlant([PY, str(script)], env=env, record_cost=cost)
    env = {**os.environ, "PLANT_RECORD": str(path), "PLANT_MODE": "cost"}
    with ExternalPlant([PY, str(script)], env=env, record_cost=cost) as pl:
        with pytest.raises(PlantError, match="no 'record'"):
            pl.evaluate(0, inp)
    # without a record cost a protocol-3 plant's cost answer is served as before
    with ExternalPlant([PY, str(script)], env=env) as pl:
        assert pl.evaluate(0, inp).cost == 0.5


def test_session_keeps_flagged_and_resumes(tmp_path, plant3):
    """r2r run --cost smoother on a protocol-3 plant whose second record has a NaN: the operation is
    flagged (stored, named), the session goes on and a rerun extends it."""
    import os

    from typer.testing import CliRunner

    from softlanding.cli import app
    from softlanding.control.session import read_session

    script, path, _, _ = plant3
    db = tmp_path / "s.sqlite"
    env = {"PLANT_RECORD": str(path), "PLANT_MODE": "nan"}
    base = ["r2r", "run", "--plant", f"{PY} {script}", "--db", str(db), "--cost", "smoother", "--json"]
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        r = CliRunner().invoke(app, base + ["--commutations", "2"])
        assert r.exit_code == 0, r.output
        s = read_session(db)
        assert [(f["commutation"], f["operation"]) for f in s["flagged"]] == [(0, "breaking")]
        assert "non-finite" in s["flagged"][0]["message"]
        assert s["operations"]["making"]["cost"].size == 2 and s["operations"]["breaking"]["cost"].size == 1
        r = CliRunner().invoke(app, base + ["--commutations", "3"])
        assert r.exit_code == 0, r.output
        s = read_session(db)
        assert s["operations"]["making"]["cost"].size == 3 and len(s["flagged"]) >= 1
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


# ----------------------------------------------------------------------------- model-adaptive search
@pytest.fixture(scope="module")
def adaptive(fig42):
    from softlanding.thesis.chapter4 import make_searches

    _, params, a = fig42
    return make_searches("adaptive", "current", params, 20, 0, actuator=a)


@pytest.mark.parametrize("op", ["making", "breaking"])
def test_adaptive_sensitivities_against_central_differences(fig42, adaptive, op):
    """The central-difference sensitivities of the search (step 1e-3) against central differences
    of step 1e-4 of the same model, on the samples the fit uses (:func:`fit_window`): relative error
    below 25 % in every column above 1 % of the largest (measured per window part: making <= 6 %,
    breaking <= 7 % except y0 13 % and k_eddy 19 %: the model is strongly nonlinear at the 1e-3 scale
    near the take-off). Outside the window (impacts, bounces) steps of 1e-3 and 1e-2 disagree by
    20-60 %, which is why the fit leaves it out."""
    from softlanding.control.search.adaptive import fit_window

    _, params, _ = fig42
    s = adaptive[op]
    inp = generate_input(params[op], np.zeros(s.dim))
    r = _plant(fig42, measurement=Measurement(sigma_current=2e-3)).evaluate(0, inp).record
    w = fit_window(r, s.model.first_impact_at(s.fit, inp))
    assert 0 < w.size < r.n_samples
    base, J = s.sensitivities(s.fit, inp, r.time)
    J = J[w]
    norms = np.linalg.norm(J, axis=0)
    worst = 0.0
    for q in range(J.shape[1]):
        if norms[q] < 0.01 * norms.max():
            continue
        h = 1e-4
        up, dn = s.fit.copy(), s.fit.copy()
        up[q] += h
        dn[q] -= h
        central = (s.model.flux_linkage(up, inp, r.time) - s.model.flux_linkage(dn, inp, r.time))[w] / (2 * h)
        worst = max(worst, np.linalg.norm(J[:, q] - central) / np.linalg.norm(central))
    assert worst < 0.25, worst


def test_adaptive_step_lowers_the_residual_and_round_trips(fig42, adaptive):
    from softlanding.control.search import SEARCHES

    assert "adaptive" in SEARCHES
    _, params, _ = fig42
    s = adaptive["making"]
    plant = _plant(fig42, measurement=Measurement(sigma_current=2e-3))
    chi = s.ask()
    inp = generate_input(params["making"], chi)
    ev = plant.evaluate(0, inp)
    s.tell(chi, ev.cost)
    info = s.observe(chi, inp, ev.record)
    assert info["accepted"] and info["rms_after"] < info["rms_residual"]
    assert np.all(np.abs(s.fit) <= 1.0) and not np.array_equal(s.ask(), chi)
    st = json.loads(json.dumps(s.get_state()))
    from softlanding.control.search.adaptive import ModelAdaptiveSearch

    t = ModelAdaptiveSearch(s.dim, s.lower, s.upper, horizon=20, seed=0)
    t.bind(s.model)
    t.set_state(st)
    assert np.array_equal(t.ask(), s.ask()) and t.gain == s.gain


# ----------------------------------------------------------------------------- command line, figure
def test_cli_cost_and_adaptive(tmp_path):
    from typer.testing import CliRunner

    from softlanding.cli import app

    run = CliRunner()
    r = run.invoke(app, ["r2r", "study", "--cost", "smoother", "--input", "voltage", "--runs", "1"])
    assert r.exit_code == 2 and "--cost smoother needs --input current" in r.output
    r = run.invoke(
        app,
        ["r2r", "study", "--cost", "smoother", "--runs", "2", "--commutations", "3", "--processes", "1", "--json"],
    )
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert out["cost"] == "smoother" and out["flagged"] >= 0 and len(out["making"]["mean"]) == 3
    db = tmp_path / "a.sqlite"
    base = ["r2r", "run", "--db", str(db), "--search", "adaptive", "--json"]
    r = run.invoke(app, base + ["--commutations", "2"])
    assert r.exit_code == 0, r.output
    r = run.invoke(app, base + ["--commutations", "3"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["making"]["evaluated"] == 3


def test_plot_coil_learning_into_axes():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from softlanding.plotting import plot_coil_learning

    s = {op: {"mean": [1.0, 0.5, 0.3], "p25": [0.8, 0.4, 0.2], "p75": [1.2, 0.6, 0.4]} for op in ("making", "breaking")}
    fig, axes = plt.subplots(2, 2)
    out = plot_coil_learning({"0.001": {"contact": s, "smoother": s}, "0.01": {"contact": s, "adaptive": s}}, ax=axes)
    assert out is fig and len(axes[1][0].get_lines()) == 2
    plt.close(fig)


def test_report_entry_smoke(tmp_path):
    """The report entry at its smoke size: its comparisons carry the issue's criteria."""
    from softlanding.thesis.coil_learning import coil_learning_report
    from softlanding.thesis.report import StudyContext

    ctx = StudyContext(tmp_path, "smoke", None, None, "x_coil_learning", False)
    coil_learning_report(ctx)
    names = [c.quantity for c in ctx.comparisons]
    assert any("smoother-cost / true-cost" in n for n in names) and any("model-adaptive" in n for n in names)
    assert any("ILC" in n for n in names) and len(ctx.figures) == 1
    assert all(c.criterion == "none" for c in ctx.comparisons)  # smoke: shown, not judged


# ----------------------------------------------------------------------------- ILC
def test_ilc_contraction_analytic():
    from softlanding.control.search import ilc_contraction

    G = 0.01 * np.eye(20)
    # no filter: ||I - L G|| = |1 - 0.01 L|
    assert ilc_contraction(G, 50.0, 0.0) == pytest.approx(0.5)
    assert ilc_contraction(G, 300.0, 0.0) == pytest.approx(2.0)
    # L G = I: the update removes the error in one step, whatever the filter
    assert ilc_contraction(G, 100.0, 3.0) == pytest.approx(0.0, abs=1e-12)


def test_ilc_learns_from_smoothed_positions(fig42, cost):
    """On the nominal valve (no cycle-to-cycle noise) the smoother-estimated rms tracking error of the
    making falls over 6 ILC iterations with L = 100 A/m (measured: by more than a third), and the
    state round-trips through JSON."""
    from softlanding.control.search import ILCSearch, make_search
    from softlanding.thesis.coil_learning import position_estimator

    _, params, a = fig42
    par = params["making"]
    s = make_search("ilc", par.dim, -np.ones(par.dim), np.ones(par.dim), seed=0, gain=100.0)
    s.bind(par, position_estimator(cost))
    plant = SimulatedPlant(a, sigma_p=0.0, unit_spread=0.0, measurement=Measurement(sigma_current=2e-3))
    errs = []
    for j in range(6):
        chi = s.ask()
        inp = generate_input(s.input_function, chi)
        ev = plant.evaluate(j, inp)
        s.tell(chi, ev.cost)
        errs.append(s.observe(chi, inp, ev.record)["rms_tracking_error"])
    assert errs[-1] < 0.67 * errs[0], errs
    t = ILCSearch(par.dim, -np.ones(par.dim), np.ones(par.dim), seed=0, gain=100.0)
    t.bind(par, position_estimator(cost))
    t.set_state(json.loads(json.dumps(s.get_state())))
    assert np.array_equal(t.correction, s.correction)
    assert np.array_equal(t.input_function.signal_knots(t.ask())[1], s.input_function.signal_knots(s.ask())[1])


def test_eddy_compensated_record_keeps_metadata(fig42, cost, monkeypatch):
    """The record the smoother gets after the eddy-current compensation keeps the metadata: a
    current-driven record is not held to the voltage-step transient check (it flagged 42 of 8,000
    breaking operations of a 20-run study before, and stalled the search on them)."""
    import softlanding.estimation.record_cost as rc

    _, params, _ = fig42
    inp = generate_input(params["breaking"], np.zeros(params["breaking"].dim))
    r = _plant(fig42, measurement=Measurement(sigma_current=2e-3)).evaluate(0, inp).record
    seen = {}

    def spy(record, model, **kw):
        seen["metadata"] = dict(record.metadata)
        raise RuntimeError("stop")

    monkeypatch.setattr(rc, "estimate", spy)
    with pytest.raises(RuntimeError):
        cost.smooth(r, "breaking")
    assert cost.eddy_gain > 0 and seen["metadata"].get("input") == "current"


# ----------------------------------------------------------------------------- the comparison
def test_true_cost_arm_is_the_chapter4_task(fig42):
    """The comparison's true-cost arm runs chapter4.r2r_task (R2R-BO in lockstep): the costs of
    coil_task with cost="contact" (one session after the other) bit for bit."""
    from softlanding.thesis.chapter4 import r2r_task
    from softlanding.thesis.coil_learning import coil_task

    setup = fig42[0]
    idx, seeds = [0, 7], [[0, 0], [0, 7]]
    a = coil_task(idx, seeds, setup=setup, search="bo", commutations=6, cost="contact", sigma_p=1e-2)
    b = r2r_task(idx, seeds, setup=setup, search="bo", commutations=6, sigma_p=1e-2)
    for op in ("making", "breaking"):
        assert np.array_equal(a[f"{op}_cost"], b[f"{op}_cost"])


def test_coil_learning_cli_stores_and_resumes(tmp_path):
    """`r2r coil-learning --store-dir`: one store per arm, under names that compare-searches shares
    for R2R-BO; a second call reads them (same output); bad options exit 2 naming the option.
    (ILC gain 0 only: the convergence check on the valve, ~30 s, is tested on its own.)"""
    from typer.testing import CliRunner

    from softlanding.cli import app

    d = tmp_path / "stores"
    args = ["r2r", "coil-learning", "--runs", "1", "--commutations", "3", "--sigma-p", "1e-2", "--adaptive-runs", "1",
            "--adaptive-commutations", "3", "--ilc-runs", "1", "--ilc-gain", "0", "--processes", "1", "--quiet",
            "--store-dir", str(d)]  # fmt: skip
    run = CliRunner()
    r1 = run.invoke(app, args)
    assert r1.exit_code == 0, r1.output
    names = sorted(p.name for p in d.iterdir())
    assert names == [
        "adaptive-contact_0.01_1x3_seed0.sqlite",
        "bo-smoother_0.01_1x3_seed0.sqlite",
        "bo_0.01_1x3_seed0.sqlite",
        "ideal_0.01_1x3_seed0.sqlite",
        "ilc-contact-L0_0.01_1x3_seed0.sqlite",
    ]
    assert "model-adaptive" in r1.output and "failed commutations" in r1.output and "ILC at j = 3: L = 0" in r1.output
    assert "perfect model estimator, mean cost over j = 1..3 of 1 runs" in r1.output
    r2 = run.invoke(app, args)
    assert r2.exit_code == 0 and r2.output == r1.output
    for bad, msg in (
        (["--ilc-gain", "-1"], "--ilc-gain -1.0"),
        (["--ilc-runs", "-2"], "--ilc-runs -2"),
        (["--ideal-runs", "-1"], "--ideal-runs -1"),
    ):
        r = run.invoke(app, args + bad)
        assert r.exit_code == 2 and msg in r.output, r.output


def test_ilc_convergence_on_the_valve(fig42):
    """The ILC convergence condition on the Fig. 4.2 valve (making and breaking): G = −∂z/∂ι is
    non-negative (more current pulls the armature towards z_min); for L = 30 A/m the spectral radius of Q (I − L G) is below 1
    (convergent) while its 2-norm is above 1 (not monotone), as measured (rho 0.996-0.998, norm 1.14-1.17)."""
    from softlanding.control.search import ilc_update_matrix
    from softlanding.thesis.coil_learning import ilc_convergence

    out = ilc_convergence(fig42[0], (30.0,))
    for op in ("making", "breaking"):
        c = out[op]
        assert c["knots"] > 50 and c["G_min"] > -1e-12 and c["G_max"] > 1e-9
        g = c["gains"][30.0]
        assert g["spectral_radius"] < 1.0 < g["norm"]
    assert np.allclose(ilc_update_matrix(np.zeros((3, 3)), 5.0, 0.0), np.eye(3))


def test_plant_valve_is_the_simulated_one():
    """SimulatedPlant.valve(j) is the valve of commutation j as a parameter set: it packs to the
    plant's own parameters p^{n,j} bit for bit; valve() holds the unit's means; in the stop-noise
    mode (B.7) only the stops move."""
    from softlanding.control.r2r import SimulatedPlant
    from softlanding.sim.simulate import pack_parameters
    from softlanding.thesis.chapter4 import nominal_actuator

    a = nominal_actuator()
    plant = SimulatedPlant(a, sigma_p=1e-2, seed=3, run=5)
    for j in (0, 7):
        assert np.array_equal(pack_parameters(plant.valve(j), "fk"), plant.parameters(j)[0])
    u = plant.valve()
    assert u.k_sp != a.k_sp and u.m_mov != a.m_mov and u.R == a.R
    z = SimulatedPlant(a, sigma_z=1e-5, seed=3, run=5)
    assert z.valve().z_min == a.z_min and z.valve(2).z_min != a.z_min and z.valve(2).k_sp == a.k_sp


@settings(max_examples=20, deadline=None)
@given(st.lists(st.floats(-0.9, 0.9), min_size=9, max_size=9), st.sampled_from(["making", "breaking"]))
def test_fit_of_inverts_the_model_valve(fig42, fit, op):
    """FluxLinkageModel.fit_of is the inverse of FluxLinkageModel.valve (nominal mass: θ's mass
    normalization cancels) for any fitted vector in the box; the nominal valve is the box's centre."""
    from softlanding.control.search.adaptive import FluxLinkageModel

    setup, params, a = fig42
    m = FluxLinkageModel(a, params[op])
    x = np.asarray(fit)[: m.n_fitted]
    assert np.allclose(m.fit_of(m.valve(x)), x, rtol=0, atol=1e-9)
    assert np.allclose(m.fit_of(a), 0.0, atol=1e-12)


def test_ideal_estimator_lands_on_the_reference(fig42):
    """The whole-θ feedforward of the valve's own θ makes each valve follow the reference: without
    cycle-to-cycle variation (σ_p = 0) it lands with the reference's final velocity scaled to the
    unit's stroke ((4.48): z = y0 + (yf − y0)/(z_f − z_0) (z_ref − z_0)), the independent value, on
    units whose reference is flat-feasible (runs 0, 1 of seed 0; within 5 % in the cost, measured
    0.3-0.5 %), while the nominal θ lands harder; the commutation and unit arms agree bit for bit when
    nothing varies between commutations."""
    from softlanding.thesis.coil_learning import IDEAL_ARMS, ideal_estimator_task

    setup, _, a = fig42
    runs = [0, 1]
    out = ideal_estimator_task(runs, [0, 0], setup=setup, commutations=2, sigma_p=0.0, study_seed=0)
    for op in ("making", "breaking"):
        ref = setup["operations"][op]["reference"]
        ends = []
        for run in runs:
            u = SimulatedPlant(a, sigma_p=0.0, seed=0, run=run).valve()
            y0, yf = (u.z_max, u.z_min) if op == "making" else (u.z_min, u.z_max)
            ends.append((ref["v"][-1] * (yf - y0) / (ref["z"][-1] - ref["z"][0])) ** 2)
        assert set(f"{op}_{k}" for k in IDEAL_ARMS) <= set(out)
        assert np.allclose(out[f"{op}_commutation_full"], np.array(ends)[:, None], rtol=0.05), (op, ends)
        assert np.array_equal(out[f"{op}_commutation"], out[f"{op}_unit"])
        assert np.array_equal(out[f"{op}_commutation_full"], out[f"{op}_unit_full"])
        assert np.all(out[f"{op}_nominal"] > 3 * np.array(ends)[:, None])
        assert np.all(out[f"{op}_clipped"] == 0)
