"""Sensorless sliding-mode control: the Chapter 5 law on the real-time EKF of Chapter 6.

References are independent of the loop under test: the offline EKF (the compiled forward pass
that ``softlanding.estimation.estimate`` runs) afterwards on the recorded samples (the front end
itself refuses closed-loop records: its check of 10 samples per current transient counts the
chattering of the law), the estimator model's own current formula for the eddy compensation, the existing
compiled sampled-data loop of Chapter 5 for the exact-state decisions, and single runs for the
parallel batch.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from softlanding.control import (
    Measurement,
    SlidingModeController,
    sensorless_batch,
    simulate_closed_loop,
    simulate_sensorless,
)
from softlanding.design import quintic_cycle
from softlanding.errors import ParameterError
from softlanding.estimation import EstimatorModel, ProcessNoise, RealTimeEstimator, measurement_variance
from softlanding.estimation import kernels as K
from softlanding.thesis import sensorless as S
from softlanding.thesis.chapter5 import chapter5_actuator

Q_MAKING = ProcessNoise(1e-12, 1e-8, 1e-9)
Q_BREAKING = ProcessNoise(3e-13, 3e-8, 3e-9)


@pytest.fixture(scope="module")
def setup():
    valve = chapter5_actuator()
    traj = quintic_cycle(4e-3, actuator=valve)
    ctrl = SlidingModeController(50.0, land_after_motion=True)
    model = EstimatorModel.from_actuator(valve).perturbed(np.full(8, 0.005))
    return valve, traj, ctrl, model


def _offline(res, est, T_s):
    p, Qs, r, landing, x0, P0, _, _ = est.compiled_arguments(T_s)
    n = res.sample_time.size
    xf, xp = np.empty((n, 5)), np.empty((n, 5))
    Pf, Pp, Fs = np.empty((n, 5, 5)), np.empty((n, 5, 5)), np.empty((n, 5, 5))
    st = K.forward_pass_scheduled(
        K.VARIANT_FULL,
        landing,
        p,
        Qs,
        res.q_select,
        r,
        res.voltage_measured,
        res.current_filtered,
        res.contact_signal,
        x0,
        P0,
        xf,
        Pf,
        xp,
        Pp,
        Fs,
        np.ones(n, dtype=np.bool_),
    )
    return st, xf


@pytest.mark.parametrize("feedback, eddy", [("estimate", False), ("exact", False), ("estimate", True)])
def test_in_loop_estimate_is_the_offline_ekf_on_the_same_samples(setup, feedback, eddy):
    valve, traj, ctrl, model = setup
    T_s = 1e-5
    est = RealTimeEstimator(
        model,
        {"making": Q_MAKING, "breaking": Q_BREAKING},
        measurement_variance(2e-3, 1e-3),
        eddy_gain=valve.k_eddy / valve.N**2 if eddy else 0.0,
    )
    res = simulate_sensorless(
        valve,
        traj,
        ctrl,
        T_s,
        est,
        feedback=feedback,
        measurement=Measurement(sigma_current=2e-3, adc_step=1e-3, seed=3),
    )
    assert res.estimator_status == 0 and res.status == 0
    st, xf = _offline(res, est, T_s)
    assert st == (K.STATUS_OK, -1)
    # relative to each state component's scale over the record (e_iota and lambda cross zero, where an
    # elementwise ratio is undefined); measured 0 (the same compiled step), bound from the issue
    rel = np.abs(xf - res.estimate) / np.max(np.abs(xf), axis=0)
    assert np.max(rel) <= 1e-12
    # the quantized current is a multiple of the ADC step; the voltage the filter gets is the one held before
    assert np.allclose(res.current_measured / 1e-3, np.round(res.current_measured / 1e-3), atol=1e-9)
    np.testing.assert_allclose(res.voltage_measured[1:], res.voltage[:-1] / (1 + est.eddy_kappa), rtol=1e-15)


def test_eddy_compensated_current_is_the_model_current_of_the_true_state(setup):
    """(2.15) rewritten: (1 + κ) ι − g u equals h#(z#, λ) of (6.2) at the true state (the plant's
    current comes from the compiled simulator, h# from the estimator model's numpy functions)."""
    valve, traj, ctrl, _ = setup
    exact = EstimatorModel.from_actuator(valve)
    g = valve.k_eddy / valve.N**2
    est = RealTimeEstimator(exact, Q_MAKING, measurement_variance(2e-3), eddy_gain=g)
    res = simulate_sensorless(
        valve, traj, ctrl, 1e-5, est, feedback="exact", measurement=Measurement(sigma_current=0.0)
    )
    zs = (res.position - valve.z_min) / (valve.z_max - valve.z_min)
    h = exact.current(zs, valve.N * res.flux)
    np.testing.assert_allclose(res.current_filtered[1:], h[1:], rtol=1e-9, atol=1e-12)
    raw_err = np.max(np.abs(res.current_measured - h))
    assert raw_err > 0.04  # without the compensation the current is off by k_eddy Δu/(N² + R k_eddy) ~ 54 mA


def test_exact_feedback_takes_the_decisions_of_the_chapter5_loop(setup):
    valve, traj, ctrl, model = setup
    T_s = 1e-5
    est = RealTimeEstimator(model, Q_MAKING, measurement_variance(2e-3))
    res = simulate_sensorless(valve, traj, ctrl, T_s, est, feedback="exact")
    ref = simulate_closed_loop(valve, traj, ctrl, T_s)
    np.testing.assert_array_equal(res.voltage, ref.voltage[:-1])
    np.testing.assert_array_equal(res.position, ref.position[:-1])
    assert [c.velocity for c in res.contacts] == [c.velocity for c in ref.contacts]


def test_batch_equals_single_runs_on_the_same_valves(setup):
    valve, traj, ctrl, model = setup
    T_s = 1e-5
    seeds, rows = S.valve_rows(valve, 3, seed=5)
    models = S.EstimatorModels(valve, rows, seed=5)
    EP, X0 = models.rows(0.01, T_s)
    Qs = np.array([Q_MAKING.matrix("ekf"), Q_BREAKING.matrix("ekf")])
    meas = Measurement(sigma_current=0.0, adc_step=1e-3)
    out = sensorless_batch(
        valve,
        traj,
        ctrl,
        T_s,
        rows,
        estimator_rows=EP,
        initial_estimates=X0,
        process_noise=Qs,
        r_current=measurement_variance(2e-3),
        measurement=meas,
    )
    for i, (row, m) in enumerate(zip(rows, models.perturbed(0.01))):
        v = S._valve(valve, row)
        est = RealTimeEstimator(m, {"making": Q_MAKING, "breaking": Q_BREAKING}, measurement_variance(2e-3))
        one = simulate_sensorless(v, quintic_cycle(4e-3, actuator=v), ctrl, T_s, est, measurement=meas)
        nc = out["n_contacts"][i]
        assert nc == len(one.contacts)
        np.testing.assert_allclose(out["contacts"][i, :nc, 2], [c.velocity for c in one.contacts], rtol=1e-12)
        assert out["status"][i, 0] == one.status


def test_diverged_estimate_is_detected_and_counted_not_averaged(setup):
    valve, traj, ctrl, model = setup
    T_s = 1e-5
    bad = model.with_overrides(lambda_sat=model.lambda_sat * 0.05)  # the core saturates at 5 % of the real flux
    est = RealTimeEstimator(bad, Q_MAKING, measurement_variance(2e-3))
    res = simulate_sensorless(valve, traj, ctrl, T_s, est)
    assert res.estimator_status in S_codes() and res.status == -1  # the run stops: it acts on no estimate
    assert 0 < res.failed_sample < 1200 and res.sample_time.size == res.failed_sample
    assert res.summary()["estimator_status"] == "flux linkage at lambda_sat"
    # in a batch: counted per row, excluded from the statistics
    seeds, rows = S.valve_rows(valve, 2, seed=0)
    EP = np.array([bad.pack(T_s), model.pack(T_s)])
    X0 = np.array([bad.initial_state(), model.initial_state()])
    Qs = np.array([Q_MAKING.matrix("ekf")] * 2)
    out = sensorless_batch(
        valve,
        traj,
        ctrl,
        T_s,
        rows,
        estimator_rows=EP,
        initial_estimates=X0,
        process_noise=Qs,
        r_current=measurement_variance(2e-3),
    )
    row = S._smc_row(out, traj, "test")
    assert row["estimate_diverged"] == 1 and row["stopped_by_divergence"] == 1
    assert row["breaking"]["valid_runs"] == 1 and row["breaking"]["runs"] == 2


def S_codes():
    from softlanding.control.sensorless import ESTIMATOR_STATUS

    return set(ESTIMATOR_STATUS) - {0}


def test_bad_measurement_and_estimator_inputs(setup):
    valve, traj, ctrl, model = setup
    with pytest.raises(ParameterError, match="sigma_current"):
        Measurement(sigma_current=-1.0)
    with pytest.raises(ParameterError, match="R"):
        measurement_variance(0.0, 0.0)
    with pytest.raises(ParameterError, match="Q"):
        RealTimeEstimator(model, {"making": Q_MAKING}, 4e-6)
    with pytest.raises(ParameterError, match="feedback"):
        simulate_sensorless(valve, traj, ctrl, 1e-5, RealTimeEstimator(model, Q_MAKING, 4e-6), feedback="oracle")
    with pytest.raises(ParameterError, match="compiled_arguments"):
        simulate_sensorless(valve, traj, ctrl, 1e-5, object())


def test_comparison_rows_share_the_valves_and_report_counts(setup):
    valve = setup[0]
    Q = {"making": Q_MAKING, "breaking": Q_BREAKING}
    st = S.comparison(
        valve, n_valves=3, rates=(50e3,), delta_eps=(0.01,), open_loop=False, diagnosis=False, tuning={(50e3, 0.01): Q}
    )
    assert [r["row"] for r in st["rows"]] == ["SMC exact state", "SMC estimate"]
    for r in st["rows"]:
        assert r["runs"] == 3
        for op in ("making", "breaking"):
            assert r[op]["valid_runs"] + r["plant_failed"] + r["stopped_by_divergence"] == 3
    json.dumps(st)
    assert any("SMC estimate" in line for line in S.format_table(st))


def test_cli_rejects_bad_rates():
    from softlanding.cli import app

    r = CliRunner().invoke(app, ["smc", "sensorless", "--rates", "0", "--no-open-loop"])
    assert r.exit_code == 2
    assert "--rates" in r.output


def test_comparison_figure_draws_the_rows(tmp_path):
    from softlanding.plotting import plot_sensorless_comparison

    def st(m):
        return {"mean": m, "q25": 0.8 * m, "q75": 1.2 * m, "valid_runs": 3, "landing_fraction": 1.0}

    study = {
        "rows": [
            {"row": "open-loop POS", "making": st(0.3), "breaking": st(0.2)},
            {"row": "SMC exact state", "sample_rate": 50e3, "making": st(0.05), "breaking": st(0.06)},
            {"row": "SMC exact state", "sample_rate": 100e3, "making": st(0.03), "breaking": st(0.04)},
            {"row": "SMC estimate", "sample_rate": 100e3, "delta_eps": 0.01, "making": st(0.1), "breaking": st(0.12)},
        ]
    }
    fig = plot_sensorless_comparison(study, tmp_path / "c.png")
    assert (tmp_path / "c.png").stat().st_size > 1000
    ax = fig.axes[1]
    ys = sorted(float(y) for line in ax.get_lines() for y in np.atleast_1d(line.get_ydata()) if np.isfinite(y))
    for v in (0.2, 0.06, 0.04, 0.12):
        assert any(abs(y - v) < 1e-12 for y in ys), v


def test_without_a_contact_signal_the_filter_sees_motion_only(setup):
    valve, traj, ctrl, model = setup
    est = RealTimeEstimator(model, Q_MAKING, measurement_variance(2e-3))
    res = simulate_sensorless(valve, traj, ctrl, 1e-5, est, measurement=Measurement(contact=False))
    assert np.all(res.contact_signal == 2)
    ok = np.isfinite(res.estimate[:, 0])
    assert np.all((res.estimate[ok, 0] >= 0.0) & (res.estimate[ok, 0] <= 1.0))  # the projection (6.26)-(6.30)
    assert res.estimator_status in {0} | S_codes()


def test_a_sample_rate_too_low_for_the_estimator_is_detected_and_counted(setup):
    """At 2 kHz the EKF (explicit Euler (6.10), (6.13) over 500 µs) leaves the gap model within a few
    samples (measured: sample 5 at 2 kHz, 31 at 5 kHz; 10 kHz stays valid)."""
    valve, traj, ctrl, model = setup
    est = RealTimeEstimator(model, Q_MAKING, measurement_variance(2e-3), eddy_gain=valve.k_eddy / valve.N**2)
    res = simulate_sensorless(valve, traj, ctrl, 1 / 2e3, est)
    assert res.status == -1 and res.estimator_status in S_codes() and res.estimator_sample < 20
    _, rows = S.valve_rows(valve, 2, seed=0)
    EP, X0 = S.EstimatorModels(valve, rows, seed=0).rows(0.01, 1 / 2e3, valve.k_eddy / valve.N**2)
    out = sensorless_batch(
        valve,
        traj,
        ctrl,
        1 / 2e3,
        rows,
        estimator_rows=EP,
        initial_estimates=X0,
        process_noise=np.array([Q_MAKING.matrix("ekf")] * 2),
        r_current=4e-6,
        eddy_gain=valve.k_eddy / valve.N**2,
    )
    row = S._smc_row(out, traj, "2 kHz")
    assert row["stopped_by_divergence"] == 2 and row["breaking"]["valid_runs"] == 0
    assert np.isnan(row["breaking"]["mean"])
