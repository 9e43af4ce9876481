"""Cost of the sensorless sliding-mode loop (the Chapter 5 law on the real-time EKF of Chapter 6).

    python benchmarks/bench_sensorless.py [--json] [--valves 1000] [--repeat 3]

1. One controller-and-estimator step (EKF step with projection, estimate signals, switching law),
   without the plant: timed in a compiled loop over the samples of a recorded sensorless run at
   100 kHz, against the obvious alternative of calling the same compiled step from Python once
   per sample. Flops per step: counted from the generated model code (operators of the transition
   and output functions) and the covariance algebra with the sparsity of F at a motion sample.
2. ``--valves`` perturbed valves × 2 operations × one configuration (100 kHz, Δε = 0.01) through
   :func:`softlanding.control.sensorless_batch` (all threads), against the obvious alternative of
   :func:`softlanding.control.simulate_sensorless` per valve from Python (timed on a subset and
   scaled per valve). A/B alternated ``--repeat`` times; medians reported.
"""

from __future__ import annotations

import argparse
import ast
import inspect
import json
import os
import statistics
import time

import numpy as np
from numba import njit

from softlanding.control._sampled_loop import switching_law
from softlanding.control._sensorless_loop import estimate_signals
from softlanding.estimation.kernels import ekf_step, transition_case


def _setup(T_s=1e-5):
    from softlanding.control import Measurement, SlidingModeController, simulate_sensorless
    from softlanding.design import quintic_cycle
    from softlanding.estimation import EstimatorModel, ProcessNoise, RealTimeEstimator, measurement_variance
    from softlanding.thesis.chapter5 import chapter5_actuator

    valve = chapter5_actuator()
    traj = quintic_cycle(4e-3, actuator=valve)
    ctrl = SlidingModeController(50.0, land_after_motion=True)
    model = EstimatorModel.from_actuator(valve).perturbed(np.full(8, 0.005))
    Q = {"making": ProcessNoise(1e-12, 1e-8, 1e-9), "breaking": ProcessNoise(3e-13, 3e-8, 3e-9)}
    est = RealTimeEstimator(model, Q, measurement_variance(2e-3), eddy_gain=valve.k_eddy / valve.N**2)
    res = simulate_sensorless(valve, traj, ctrl, T_s, est, measurement=Measurement(seed=2))
    return valve, traj, ctrl, model, est, res


@njit(cache=True)
def _steps(p, Qs, q_select, r, vc, cur, q, x0, P0, z_ref, v_ref, a_ref, final_stop, u_max, rho1, rho2, repeat):
    n = vc.shape[0]
    xb = np.empty(5)
    Pb = np.empty((5, 5))
    F = np.empty((5, 5))
    T = np.empty((5, 5))
    W = np.empty((4, 5))
    xo = np.empty(5)
    acc = 0.0
    for _ in range(repeat):
        x = x0.copy()
        P = P0.copy()
        for k in range(1, n):
            ekf_step(0, transition_case(q, k, 1), p, Qs, q_select[k], r, vc[k], cur[k], q[k], x, P, xb, Pb, F, T, W)
            zh, vh, ah = estimate_signals(p, x, False, xo, F)
            s = (ah - a_ref[k]) + (rho1 + rho2) * (vh - v_ref[k]) + rho1 * rho2 * (zh - z_ref[k])
            acc += switching_law(s, x[2], q[k], final_stop[k], u_max, True)
    return acc


def _python_steps(p, Qs, q_select, r, vc, cur, q, x0, P0, z_ref, v_ref, a_ref, final_stop, u_max, rho1, rho2):
    xb, Pb, F, T, W, xo = (
        np.empty(5),
        np.empty((5, 5)),
        np.empty((5, 5)),
        np.empty((5, 5)),
        np.empty((4, 5)),
        np.empty(5),
    )
    x, P = x0.copy(), P0.copy()
    acc = 0.0
    for k in range(1, vc.size):
        ekf_step(
            0, transition_case(q, k, 1), p, Qs, int(q_select[k]), r, vc[k], cur[k], int(q[k]), x, P, xb, Pb, F, T, W
        )
        zh, vh, ah = estimate_signals(p, x, False, xo, F)
        s = (ah - a_ref[k]) + (rho1 + rho2) * (vh - v_ref[k]) + rho1 * rho2 * (zh - z_ref[k])
        acc += switching_law(s, x[2], int(q[k]), int(final_stop[k]), u_max, True)
    return acc


def _operator_count(func) -> dict:
    """Arithmetic operators and elementary function calls in the source of a generated function."""
    tree = ast.parse(inspect.getsource(func.py_func))
    c = {"add_sub": 0, "mul": 0, "div": 0, "pow": 0, "log_sqrt": 0}
    for node in ast.walk(tree):
        if isinstance(node, ast.BinOp):
            key = {ast.Add: "add_sub", ast.Sub: "add_sub", ast.Mult: "mul", ast.Div: "div", ast.Pow: "pow"}.get(
                type(node.op)
            )
            if key:
                c[key] += 1
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            c["add_sub"] += 1
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", "") in ("log", "sqrt"):
            c["log_sqrt"] += 1
    return c


def flops_per_step(F) -> dict:
    """Flop count of one step (module docstring); F the Jacobian at a motion sample."""
    from softlanding.estimation import _model_generated as G

    n = 5
    nnz_rows = [int(np.count_nonzero(F[i])) for i in range(n)]
    trans = _operator_count(G.transition_full_motion)
    out_h = _operator_count(G.current_output)
    # T = F P (skipping zeros): 2 nnz(F) n ; P = T Fᵀ + Q upper triangle: Σ_{i<=j} 2 nnz(F_j)
    cov_predict = 2 * sum(nnz_rows) * n + sum(2 * nnz_rows[j] * (j + 1) for j in range(n))
    # update, current row: PH (2 n²), s (2 n), x += (2 n + n div), P -= (n² (mul, div, sub) = 3 n²)
    update = 2 * n * n + 2 * n + 3 * n + 3 * n * n + n * (n - 1) // 2 * 2  # + symmetrization
    law = 12  # estimate signals (z, v, a from the state) and the sliding variable (5.4)
    generated = sum(trans.values()) + sum(out_h.values())
    # the estimate signals evaluate the motion transition once more (its acceleration row)
    total = generated + sum(trans.values()) + cov_predict + update + law
    return {
        "transition": trans,
        "current_output": out_h,
        "covariance_prediction": cov_predict,
        "update": update,
        "law": law,
        "total": int(total),
        "nnz_F_rows": nnz_rows,
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--valves", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--python-valves", type=int, default=40)
    a = ap.parse_args()
    from softlanding.control import Measurement, sensorless_batch, simulate_sensorless
    from softlanding.design import quintic_cycle
    from softlanding.estimation import measurement_variance
    from softlanding.thesis import sensorless as S

    T_s = 1e-5
    valve, traj, ctrl, model, est, res = _setup(T_s)
    p, Qs, r, landing, x0, P0, g, kappa = est.compiled_arguments(T_s)
    zr, vr, ar, _ = traj.evaluate(res.sample_time)
    fs = np.where(np.asarray(traj.final_position(res.sample_time)) == valve.z_min, 1, 3).astype(np.int64)
    args = (
        p,
        Qs,
        res.q_select,
        r,
        res.voltage_measured,
        res.current_filtered,
        res.contact_signal,
        x0,
        P0,
        np.ascontiguousarray(zr),
        np.ascontiguousarray(vr),
        np.ascontiguousarray(ar),
        fs,
        ctrl.u_max,
        ctrl.rho1,
        ctrl.rho2,
    )
    _steps(*args, 1)
    _python_steps(*args)
    n = res.sample_time.size - 1
    comp, py = [], []
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        _steps(*args, 200)
        comp.append((time.perf_counter() - t0) / (200 * n))
        t0 = time.perf_counter()
        _python_steps(*args)
        py.append((time.perf_counter() - t0) / n)
    # flops at a motion sample
    from softlanding.estimation.kernels import transition

    k = int(np.flatnonzero(res.contact_signal == 2)[len(np.flatnonzero(res.contact_signal == 2)) // 2])
    xo, F = np.empty(5), np.empty((5, 5))
    transition(0, 2, res.estimate[k - 1], res.voltage_measured[k], p, xo, F)
    flops = flops_per_step(F)
    step_us = statistics.median(comp) * 1e6

    # ---- 1000 valves x 2 operations, 100 kHz, delta_eps = 0.01
    seeds, rows = S.valve_rows(valve, a.valves, seed=0)
    models = S.EstimatorModels(valve, rows, seed=0)
    t0 = time.perf_counter()
    EP, X0 = models.rows(0.01, T_s, g)
    setup_s = time.perf_counter() - t0
    meas = Measurement(seed=0)
    sensorless_batch(
        valve,
        traj,
        ctrl,
        T_s,
        rows[:4],
        estimator_rows=EP[:4],
        initial_estimates=X0[:4],
        process_noise=Qs,
        r_current=r,
        eddy_gain=g,
        measurement=meas,
    )
    batch, single = [], []
    m = min(a.python_valves, a.valves)
    from softlanding.estimation import RealTimeEstimator

    est_models = models.perturbed(0.01)
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        out = sensorless_batch(
            valve,
            traj,
            ctrl,
            T_s,
            rows,
            estimator_rows=EP,
            initial_estimates=X0,
            process_noise=Qs,
            r_current=r,
            eddy_gain=g,
            measurement=meas,
        )
        batch.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        for i in range(m):
            v = S._valve(valve, rows[i])
            e = RealTimeEstimator(est_models[i], est.Q, measurement_variance(2e-3), eddy_gain=g)
            simulate_sensorless(v, quintic_cycle(4e-3, actuator=v), ctrl, T_s, e, measurement=meas)
        single.append((time.perf_counter() - t0) / m * a.valves)
    result = {
        "step_us_compiled": step_us,
        "step_us_python_loop": statistics.median(py) * 1e6,
        "step_ratio_python_over_compiled": statistics.median(py) / statistics.median(comp),
        "sample_period_us": T_s * 1e6,
        "flops_per_step": flops,
        "flops_per_second_at_100kHz": flops["total"] * 1e5,
        "valves": a.valves,
        "batch_seconds": statistics.median(batch),
        "batch_runs": batch,
        "per_valve_python_seconds_scaled": statistics.median(single),
        "estimator_model_setup_seconds": setup_s,
        "batch_speedup": statistics.median(single) / statistics.median(batch),
        "threads": int(os.environ.get("NUMBA_NUM_THREADS", os.cpu_count() or 1)),
        "diverged": int((out["status"][:, 2] != 0).sum()),
        "plant_failed": int((out["status"][:, 0] > 0).sum()),
    }
    if a.json:
        print(json.dumps(result, indent=1))
        return
    print(
        f"controller+estimator step: {step_us:.3f} µs compiled (median of {a.repeat}), "
        f"{result['step_us_python_loop']:.1f} µs called from Python per sample "
        f"({result['step_ratio_python_over_compiled']:.0f}x); sample period {T_s * 1e6:g} µs"
    )
    print(
        f"flops per step ~ {flops['total']} (transition {sum(flops['transition'].values())}, output "
        f"{sum(flops['current_output'].values())}, covariance {flops['covariance_prediction']}, update "
        f"{flops['update']}); at 100 kHz: {flops['total'] * 1e5 / 1e6:.0f} Mflop/s"
    )
    print(
        f"{a.valves} valves x 2 operations at 100 kHz: batch {result['batch_seconds']:.2f} s "
        f"(runs {', '.join(f'{x:.2f}' for x in batch)}), Python loop over single runs "
        f"{result['per_valve_python_seconds_scaled']:.2f} s scaled from {m} valves "
        f"({result['batch_speedup']:.1f}x); estimator models {setup_s:.2f} s; diverged {result['diverged']}"
    )


if __name__ == "__main__":
    main()
