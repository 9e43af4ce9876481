"""Tests of the Chapter 6 studies: reference record, core fit, Q tuning, Monte Carlo, CLI.

The flatness reference is checked against the independent compiled RAM-JA simulator; the core fit
against synthetic data with known constants and (loosely) against Table 6.2; the Monte Carlo study
at reduced size (its full size runs from the CLI).
"""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from softlanding.cli import app
from softlanding.estimation import EstimatorModel, estimate, fit_core_reluctance
from softlanding.records import Record
from softlanding.thesis import chapter6 as C6


@pytest.fixture(scope="module")
def ref():
    return C6.reference_cycle()


@pytest.fixture(scope="module")
def model(ref):
    return C6.nominal_estimator_model(ref)


# ----------------------------------------------------------------------------- reference (6.4.1)
def test_reference_structure(ref):
    a = ref.actuator
    assert ref.n_samples == 1001 and ref.sample_period == pytest.approx(20e-6)
    ops = {o["kind"]: o for o in ref.operations}
    assert (ops["making"]["k0"], ops["making"]["kf"]) == (51, 249)
    assert (ops["breaking"]["k0"], ops["breaking"]["kf"]) == (551, 749)
    q = ref.contact
    assert set(np.unique(q)) == {1, 2, 3}
    assert np.all(q[:51] == 3) and np.all(q[250:551] == 1) and np.all(q[750:] == 3)
    # quintic position between the stops, zero velocity at rest (Fig. 6.2a, c)
    assert ref.position.max() <= a.z_max + 1e-15 and ref.position.min() >= a.z_min - 1e-15
    assert np.all(ref.velocity[q != 2] == 0.0)
    # remanent initial flux (the thesis' remark under (6.51)): positive and small
    assert 0.0 < ref.flux[0] < 0.05 * ref.flux.max()
    # at the start of each motion the magnetic force balances the spring: (2.19) = (6.37)
    from softlanding.model import gap_reluctance_d1

    for k, z in ((50, a.z_max), (550, a.z_min)):
        f_mag = 0.5 * gap_reluctance_d1(z, a.R_g0, a.dR_g0, a.k1, a.k2) * ref.flux[k] ** 2
        assert f_mag == pytest.approx(a.k_sp * (a.z_sp - z), rel=1e-9)
    # the hold voltage keeps the armature on z_min: the flux never falls below the landing flux
    hold = (ref.dense["time"] > 5e-3) & (ref.dense["time"] < 10e-3)
    assert ref.dense["flux"][hold].min() >= ref.flux[250] * (1 - 1e-9)


def test_flatness_voltage_makes_ram_ja_follow_the_reference(ref):
    """Independent check: the compiled RAM-JA simulator driven by the reference voltage."""
    from softlanding.sim import simulate
    from softlanding.sim.signals import piecewise_linear

    D = ref.dense
    a = ref.actuator
    res = simulate(
        a,
        piecewise_linear(D["time"], D["voltage"], "voltage"),
        model="ja",
        t_end=20e-3,
        initial_state=[a.z_max, 0.0, D["flux"][0], D["core_mmf"][0]],
        rtol=1e-9,
        max_step=2e-6,
    )
    z_ref = np.interp(res.time, D["time"], D["position"])
    i_ref = np.interp(res.time, D["time"], D["current"])
    assert np.max(np.abs(res.position - z_ref)) < 1e-7  # 0.01 % of the 1 mm travel
    assert np.max(np.abs(res.current - i_ref)) < 1e-4  # 0.1 mA, against 2 mA noise
    landings = [c.time for c in res.contacts if c.position == a.z_min]
    assert landings and abs(landings[0] - 5e-3) < 40e-6


def test_reference_record_noise(ref):
    rec = ref.record(rng=0)
    assert isinstance(rec, Record)
    rec.validate_for_estimation()
    noise = rec.current - ref.current
    assert noise.std() == pytest.approx(2e-3, rel=0.1)
    np.testing.assert_array_equal(rec.contact, ref.contact)


# ----------------------------------------------------------------------------- core fit (Table 6.2)
def test_core_fit_recovers_known_constants():
    from softlanding.model import preset

    m = EstimatorModel.from_actuator(preset("thesis-table-6.1"), R_c0=1.6, lambda_sat=0.025)
    rng = np.random.default_rng(0)
    zs = rng.uniform(0, 1, 400)
    lam = rng.uniform(0, 0.02, 400)
    fit = fit_core_reluctance(m.with_overrides(R_c0=0.3, lambda_sat=1.0), zs, lam, m.current(zs, lam))
    assert fit.R_c0 == pytest.approx(1.6, rel=1e-7)
    assert fit.lambda_sat == pytest.approx(0.025, rel=1e-7)
    assert fit.rms_residual < 1e-9


def test_core_fit_on_reference_near_table_6_2(ref):
    model, fit = C6.nominal_estimator_model(ref, return_fit=True)
    # Table 6.2: R_c0# = 1.75 1/H, lambda_sat = 0.0238 Wb. The thesis does not give the rest and
    # hold design of its reference, which shapes the hysteresis loop: loose anchors.
    assert fit.lambda_sat == pytest.approx(0.0238, rel=0.10)
    assert 0.6 * 1.75 < fit.R_c0 < 1.4 * 1.75
    assert fit.rms_residual < 0.02
    assert model.k_sp == pytest.approx(6.18e-5)


# ----------------------------------------------------------------------------- Q and Monte Carlo
def test_residual_process_noise_structure(ref, model):
    Q = C6.residual_process_noise(ref, model, 0.1, n_runs=4, seed=0)
    assert Q["ekf"] == Q["ertss"]
    assert all(v > 0 for v in Q["ertss"].as_tuple())
    assert Q["ertss-no-ei"].current_error == 0.0 and Q["ertss-no-ef"].force_error == 0.0
    # without e_iota its current error ends up in the flux residual
    assert Q["ertss-no-ei"].flux > Q["ertss"].flux


def test_monte_carlo_small_is_deterministic_and_smoothers_beat_the_ekf(ref, model):
    Q, _ = C6.tune_process_noise(ref, model, 0.1, method="residual")
    r1 = C6.monte_carlo(0.1, 120, 3, reference=ref, model=model, Q=Q, chunk_size=50)
    r2 = C6.monte_carlo(0.1, 120, 3, reference=ref, model=model, Q=Q, chunk_size=120)
    np.testing.assert_array_equal(r1.nrmse, r2.nrmse)  # independent of the chunking
    np.testing.assert_array_equal(r1.eps, r2.eps)
    assert np.all(np.abs(r1.eps) <= 0.05)
    assert np.all(r1.status == 0)
    s = r1.summary()
    for op in C6.OPERATIONS:
        for e in ("ertss", "ertss-no-ei", "ertss-no-ef"):
            assert s[e][op]["mean_nrmse_position"] < s["ekf"][op]["mean_nrmse_position"]
        for e in C6.ESTIMATORS:
            assert 0 < s[e][op]["median_nrmse_position"] < 1
    # the batch kernel and the user-facing estimate() agree on the worst run
    wc = C6.worst_case_estimates(r1, ref, model)
    ert = {d["operation"]: d["nrmse_position"] for d in wc["ertss"].nrmse()}
    assert ert[wc["worst_case"]["operation"]] == pytest.approx(wc["worst_case"]["nrmse_position"], rel=1e-9)
    assert "lowest" in C6.format_table([r1])[1]


def test_tuning_search_does_not_worsen_the_objective(ref, model):
    # one Q per operation (default): each tuned on its own operation's NRMSE
    Q, info = C6.tune_process_noise(
        ref, model, 0.1, n_runs=6, seed=2, estimators=("ertss",), span=(-2.0, 2.0), grid_step=2.0, max_evaluations=4
    )
    assert set(Q["ertss"]) == {"making", "breaking"}
    for op in C6.OPERATIONS:
        assert info["ertss"][op]["objective"] <= info["ertss"][op]["objective_start"]
        assert info["ertss"][op]["evaluations"] >= 9
        assert info["ertss"][op]["objective_operations"] == [op]
    # the making objective is the making NRMSE of the tuned Q, whatever the breaking Q is
    r = C6.monte_carlo(0.1, 6, 0, reference=ref, model=model, Q=Q, tune_runs=6)
    assert np.all(r.status == 0)
    # one Q for the whole record
    Qs, info_s = C6.tune_process_noise(
        ref,
        model,
        0.1,
        n_runs=6,
        seed=2,
        estimators=("ertss",),
        span=(-2.0, 2.0),
        grid_step=2.0,
        max_evaluations=4,
        per_operation=False,
    )
    from softlanding.estimation import ProcessNoise

    assert isinstance(Qs["ertss"], ProcessNoise)
    assert info_s["ertss"]["objective"] <= info_s["ertss"]["objective_start"]
    assert info_s["ertss"]["objective_operations"] == list(C6.OPERATIONS)


def test_operation_index_switches_at_each_landing(ref):
    from softlanding.estimation import operation_index

    oi = operation_index(ref.contact)
    ops = {o["kind"]: o for o in ref.operations}
    land = ops["making"]["kf"] + 1  # first sample on z_min after the making motion
    assert ref.contact[land] == 1 and ref.contact[land - 1] == 2
    assert np.all(oi[: land + 1] == 0) and np.all(oi[land + 1 :] == 1)
    # two cycles, a record that starts in motion, and a record without motion
    q = np.array([3, 3, 2, 2, 1, 1, 2, 2, 3, 3, 2, 1, 1, 2, 3])
    np.testing.assert_array_equal(operation_index(q), [0, 0, 0, 0, 0, 1, 1, 1, 1, 0, 0, 0, 1, 1, 1])
    np.testing.assert_array_equal(operation_index([2, 2, 1, 1]), [0, 0, 0, 0])
    np.testing.assert_array_equal(operation_index([2, 3, 3]), [1, 1, 1])
    np.testing.assert_array_equal(operation_index([1, 1, 1]), [0, 0, 0])


def test_per_operation_q_selects_per_operation(ref, model):
    """Q per operation: the same Q twice equals one Q exactly; the making estimate does not see the
    breaking Q; a bad dict is refused."""
    from softlanding.errors import ParameterError
    from softlanding.estimation import ProcessNoise

    rec = ref.record(rng=3)
    x0, P0 = model.initial_state(), np.zeros((5, 5))
    qa, qb = ProcessNoise(7e-9, 5e-5, 3e-9), ProcessNoise(1e-12, 1e-8, 1e-12)
    one = estimate(rec, model, estimator="ertss", Q=qa, x0=x0, P0=P0)
    two = estimate(rec, model, estimator="ertss", Q={"making": qa, "breaking": qa}, x0=x0, P0=P0)
    np.testing.assert_array_equal(one.state, two.state)
    mixed = estimate(rec, model, estimator="ertss", Q={"making": qa, "breaking": qb}, x0=x0, P0=P0)
    land = ref.operations[0]["kf"] + 1
    np.testing.assert_array_equal(mixed.state[: land + 1], one.state[: land + 1])
    assert np.max(np.abs(mixed.state[land + 1 :, 0] - one.state[land + 1 :, 0])) > 1e-6
    assert set(mixed.settings["Q"]) == {"making", "breaking"}
    with pytest.raises(ParameterError, match="per-operation"):
        estimate(rec, model, Q={"making": qa})


def test_ertss_without_force_noise_is_not_the_ablation(ref, model):
    """ERTSS\\e_F (6.42)-(6.43) equals the full model with e_F = 0 during motion, but not on the
    stops: (6.43) puts z# on the stop whatever λ is, while (6.10) with a frozen e_F turns every
    exact stop observation into a correction of λ. So switching off the e_F noise of ERTSS does
    not give ERTSS\\e_F (which is why the two are compared as different estimators)."""
    from softlanding.estimation import ProcessNoise
    from softlanding.estimation import kernels as K

    p = model.pack(ref.sample_period)
    x = np.array([0.4, 0.41, 0.012, 1e-3, 0.0])
    out = {}
    for v in (K.VARIANT_FULL, K.VARIANT_NO_EF):
        for case in (1, 2, 3):
            xo, F = np.empty(5), np.empty((5, 5))
            K.transition(v, case, x, 3.0, p, xo, F)
            out[v, case] = (xo, F)
    # motion: identical transition and Jacobian except the e_F column/row (the ablation drops e_F).
    # Measured bitwise equal here, but the kernels are compiled with fastmath, which lets the
    # compiler contract and reorder each branch differently on another CPU: allow 1e-13 (~450 ulp)
    np.testing.assert_allclose(out[0, 2][0][:4], out[2, 2][0][:4], rtol=1e-13, atol=0.0)
    np.testing.assert_allclose(out[0, 2][1][:4, :4], out[2, 2][1][:4, :4], rtol=1e-13, atol=0.0)
    # stops: the ablation pins z#, the full model keeps a λ- and e_F-dependent force balance
    for case, stop in ((1, 0.0), (3, 1.0)):
        assert out[2, case][0][0] == stop and np.all(out[2, case][1][0] == 0.0)
        assert out[0, case][1][0, 2] != 0.0 and out[0, case][1][0, 4] != 0.0
    # end to end: with the e_F noise off, ERTSS is far from ERTSS\\e_F on the same record and Q
    rec = ref.record(rng=1)
    x0, P0 = model.initial_state(), np.zeros((5, 5))
    q = ProcessNoise(3e-8, 3.4e-4, 0.0)
    a = [d["nrmse_position"] for d in estimate(rec, model, estimator="ertss", Q=q, x0=x0, P0=P0).nrmse()]
    b = [d["nrmse_position"] for d in estimate(rec, model, estimator="ertss-no-ef", Q=q, x0=x0, P0=P0).nrmse()]
    assert all(bi < 0.02 for bi in b)
    assert all(ai > 10.0 * bi for ai, bi in zip(a, b))
    # with less flux noise the frozen-e_F ERTSS loses λ altogether at the making landing
    from softlanding.errors import SimulationError

    with pytest.raises(SimulationError, match="lambda_sat"):
        estimate(rec, model, estimator="ertss", Q=ProcessNoise(1e-12, 1e-8, 0.0), x0=x0, P0=P0)


def test_landing_convention_motion_uses_the_contact(ref, model):
    """With the landing observed (default) the smoother is corrected by the contact (Fig. 6.4)."""
    rec = ref.record(rng=5)
    Q = (7e-9, 5e-5, 3e-9)
    x0, P0 = model.initial_state(), np.zeros((5, 5))
    motion = estimate(rec, model, estimator="ertss", Q=Q, x0=x0, P0=P0, landing="motion").nrmse()
    reset = estimate(rec, model, estimator="ertss", Q=Q, x0=x0, P0=P0, landing="reset").nrmse()
    ekf = estimate(rec, model, estimator="ekf", Q=Q, x0=x0, P0=P0).nrmse()
    for a, b, c in zip(motion, reset, ekf):
        assert a["nrmse_position"] < b["nrmse_position"] < c["nrmse_position"]


def test_bad_study_arguments(ref, model):
    from softlanding.errors import ParameterError

    with pytest.raises(ParameterError, match="delta_eps"):
        C6.monte_carlo(-0.1, 10, 0, reference=ref, model=model, Q={})
    with pytest.raises(ParameterError, match="missing process noise"):
        C6.monte_carlo(0.1, 10, 0, reference=ref, model=model, Q={})
    with pytest.raises(ParameterError, match="method"):
        C6.tune_process_noise(ref, model, 0.1, method="magic")


# ----------------------------------------------------------------------------- CLI
runner = CliRunner()


def test_cli_reference_and_run(tmp_path):
    f = tmp_path / "ref.csv"
    r = runner.invoke(app, ["estimate", "reference", "--out", str(f), "--seed", "1", "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["table_6_2"]["k_sp"] == pytest.approx(6.18e-5)
    out = tmp_path / "est.csv"
    png = tmp_path / "est.png"
    r = runner.invoke(app, ["estimate", "run", "--data", str(f), "--out", str(out), "--plot", str(png), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert [m["operation"] for m in d["nrmse"]] == ["making", "breaking"]
    assert all(m["nrmse_position"] < 0.05 for m in d["nrmse"])
    assert out.exists() and png.stat().st_size > 0
    assert out.read_text().splitlines()[1].startswith("time,position,position_std,velocity,velocity_std")


def test_cli_run_bad_record(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text("time,voltage,current,contact\n0,0,0,3\n2e-5,1,0.01,7\n4e-5,1,0.01,3\n")
    r = runner.invoke(app, ["estimate", "run", "--data", str(f)])
    assert r.exit_code == 2
    assert "'contact' has the value 7 at row 1" in r.output
    r = runner.invoke(app, ["estimate", "run", "--data", str(tmp_path / "missing.csv")])
    assert r.exit_code == 2 and "no such file" in r.output


def test_cli_study_json(tmp_path):
    r = runner.invoke(
        app,
        [
            "estimate",
            "study",
            "--delta-eps",
            "0.1",
            "--runs",
            "30",
            "--seed",
            "4",
            "--q-method",
            "residual",
            "--json",
            "--plot",
            str(tmp_path / "wc.png"),
        ],
    )
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert set(d["estimators"]) == {"ekf", "ertss", "ertss-no-ei", "ertss-no-ef"}
    for e in d["estimators"].values():
        for op in ("making", "breaking"):
            assert {
                "mean_nrmse_position",
                "median_nrmse_position",
                "mean_nrmse_velocity",
                "median_nrmse_velocity",
            } <= set(e[op])
    assert (tmp_path / "wc.png").stat().st_size > 0
    r = runner.invoke(app, ["estimate", "study", "--delta-eps", "3", "--runs", "5"])
    assert r.exit_code == 2 and "--delta-eps" in r.output
