"""Speed of the compiled Chapter 6 estimators against a filterpy-based implementation, in one run.

    python benchmarks/bench_estimation.py [--json] [--runs N] [--repeat R]

1. One ERTSS estimation (forward EKF with projection over the 1001-sample RAM-JA reference record,
   then the extended RTS smoother on both motion intervals): the compiled kernels
   (:mod:`softlanding.estimation.kernels`) against the same computation written with filterpy's
   ``ExtendedKalmanFilter`` (predict with the model's transition and Jacobian, ``update`` for the
   current and for the exact stop position, the projection (6.30) by hand) and a hand-written
   extended RTS pass in numpy (filterpy's own ``rts_smoother`` is the linear one and ignores the
   input). Both use the same compiled model functions (the generated f, F, h#, H), so the
   comparison is of the filter/smoother machinery; the two results are checked to agree.
2. A Monte Carlo batch of N runs (default 10,000; one making and one breaking operation each, all
   four estimators per run, fixed Q) through ``softlanding.thesis.chapter6.monte_carlo`` on all
   cores, including the per-run random draws.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np


def _setup():
    from softlanding.estimation.filters import ProcessNoise
    from softlanding.thesis import chapter6 as C6

    ref = C6.reference_cycle()
    model = C6.nominal_estimator_model(ref)
    rec = ref.record(rng=0)
    Q = ProcessNoise(7.4e-9, 5.2e-5, 2.7e-9).matrix("ertss")
    return C6, ref, model, rec, Q


def compiled_ertss(model, rec, Q, sigma=2e-3):
    from softlanding.estimation import kernels as K
    from softlanding.estimation.filters import smoothing_intervals

    n = rec.n_samples
    arrs = [
        np.empty((n, 5)),
        np.empty((n, 5, 5)),
        np.empty((n, 5)),
        np.empty((n, 5, 5)),
        np.empty((n, 5, 5)),
        np.empty((n, 5)),
        np.empty((n, 5, 5)),
    ]
    iv = smoothing_intervals(rec.contact, "motion")
    st, k, _ = K.run_one(
        0,
        True,
        K.LANDING_MOTION,
        model.pack(rec.sample_period),
        Q,
        sigma**2,
        rec.voltage,
        rec.current,
        rec.contact,
        model.initial_state(),
        np.zeros((5, 5)),
        iv,
        *arrs,
        K.store_mask(n, iv, True),
    )
    assert st == 0
    return arrs[5]


def filterpy_ertss(model, rec, Q, sigma=2e-3):
    """The same ERTSS with filterpy's ExtendedKalmanFilter and a numpy extended RTS pass."""
    from filterpy.kalman import ExtendedKalmanFilter

    from softlanding.estimation import kernels as K
    from softlanding.estimation.filters import smoothing_intervals

    p = model.pack(rec.sample_period)
    n = rec.n_samples
    q, vc, cur = rec.contact, rec.voltage, rec.current

    class Filter(ExtendedKalmanFilter):
        def predict_x(self, u=0):
            xo = np.empty(5)
            F = np.empty((5, 5))
            K.transition(0, self.case, self.x, self.vc, p, xo, F)
            self.F = F
            self.x = xo

    def h_current(x):
        hv, H = np.empty(1), np.empty(5)
        K.current_output(x, p, hv, H)
        return hv

    def H_current(x):
        hv, H = np.empty(1), np.empty(5)
        K.current_output(x, p, hv, H)
        return H.reshape(1, 5)

    e0 = np.eye(5)[:1]
    ekf = Filter(dim_x=5, dim_z=1)
    ekf.x = model.initial_state()
    ekf.P = np.zeros((5, 5))
    ekf.Q = Q
    xf, Pf, xp, Pp, Fs = (
        np.zeros((n, 5)),
        np.zeros((n, 5, 5)),
        np.zeros((n, 5)),
        np.zeros((n, 5, 5)),
        np.zeros((n, 5, 5)),
    )
    xf[0], Pf[0] = ekf.x, ekf.P
    for k in range(1, n):
        ekf.case = 2 if (q[k] != 2 and q[k - 1] == 2) else q[k]
        ekf.vc = vc[k]
        ekf.predict()
        xp[k], Pp[k], Fs[k] = ekf.x, ekf.P, ekf.F
        ekf.update(np.array([cur[k]]), H_current, h_current, R=np.array([[sigma**2]]))
        if q[k] != 2 and ekf.P[0, 0] > 1e-24:
            ekf.update(np.array([0.0 if q[k] == 1 else 1.0]), lambda x: e0, lambda x: x[:1], R=np.zeros((1, 1)))
        x, P = ekf.x.copy(), ekf.P
        if x[0] < 0.0 or x[0] > 1.0:  # projection (6.30)
            b = 0.0 if x[0] < 0.0 else 1.0
            if P[0, 0] > 1e-24:
                x = x + P[:, 0] / P[0, 0] * (b - x[0])
            x[0] = b
            ekf.x = x
        xf[k], Pf[k] = x, P
    xs, Ps = xf.copy(), Pf.copy()
    for k0, kf in smoothing_intervals(q, "motion"):
        for k in range(kf - 1, k0 - 1, -1):  # (6.32)-(6.36)
            G = Pf[k] @ Fs[k + 1].T @ np.linalg.pinv(Pp[k + 1], rcond=1e-13, hermitian=True)
            x = xf[k] + G @ (xs[k + 1] - xp[k + 1])
            P = Pf[k] + G @ (Ps[k + 1] - Pp[k + 1]) @ G.T
            if x[0] < 0.0 or x[0] > 1.0:
                b = 0.0 if x[0] < 0.0 else 1.0
                if P[0, 0] > 1e-24:
                    x = x + P[:, 0] / P[0, 0] * (b - x[0])
                x[0] = b
            xs[k], Ps[k] = x, P
    return xs


def _timeit(fn, repeat):
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()

    C6, ref, model, rec, Q = _setup()
    xs_c = compiled_ertss(model, rec, Q)  # compile / load cache
    xs_f = filterpy_ertss(model, rec, Q)
    agree = float(np.max(np.abs(xs_c[:, 0] - xs_f[:, 0])))
    t_comp = _timeit(lambda: compiled_ertss(model, rec, Q), max(args.repeat * 20, 20))
    t_fp = _timeit(lambda: filterpy_ertss(model, rec, Q), args.repeat)

    # Monte Carlo throughput: all four estimators per run, fixed Q (no tuning), all cores
    from softlanding.estimation.filters import ProcessNoise

    Qd = {e: ProcessNoise(7.4e-9, 5.2e-5, 2.7e-9) for e in C6.ESTIMATORS}
    C6.monte_carlo(0.1, 64, 1, reference=ref, model=model, Q=Qd)  # warm-up (numba parallel cache)
    t0 = time.perf_counter()
    mc = C6.monte_carlo(0.1, args.runs, 0, reference=ref, model=model, Q=Qd)
    t_mc = time.perf_counter() - t0
    try:
        import numba

        threads = numba.get_num_threads()
    except Exception:  # pragma: no cover
        threads = None
    res = {
        "ertss_single_record": {
            "samples": rec.n_samples,
            "compiled_s": t_comp,
            "filterpy_s": t_fp,
            "speedup": t_fp / t_comp,
            "max_abs_difference_z_norm": agree,
        },
        "monte_carlo": {
            "runs": args.runs,
            "estimators_per_run": 4,
            "wall_s": t_mc,
            "evaluation_s": mc.evaluation_time,
            "runs_per_s": args.runs / t_mc,
            "numba_threads": threads,
            "cpu_count": os.cpu_count(),
            "load_average_1min": os.getloadavg()[0],
        },
    }
    if args.json:
        print(json.dumps(res, indent=2))
        return
    r = res["ertss_single_record"]
    print(
        f"ERTSS on one {r['samples']}-sample record: compiled {r['compiled_s'] * 1e3:.3f} ms, "
        f"filterpy + numpy RTS {r['filterpy_s'] * 1e3:.1f} ms -> {r['speedup']:.0f}x "
        f"(max |dz#| between them {r['max_abs_difference_z_norm']:.2g})"
    )
    m = res["monte_carlo"]
    print(
        f"Monte Carlo: {m['runs']} runs x 4 estimators in {m['wall_s']:.2f} s ({m['runs_per_s']:.0f} runs/s, "
        f"{m['numba_threads']} threads, load average {m['load_average_1min']:.2f})"
    )


if __name__ == "__main__":
    main()
