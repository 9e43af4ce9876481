"""Speed of the Monte Carlo engine on the open-loop study of Section 3.5.2, measured in one run.

    python benchmarks/bench_montecarlo.py [--runs N] [--method pos|eos|uncontrolled] [--input voltage|current]
                                          [--loop-runs M] [--json] [--quick]

Every configuration runs the same study — ``--runs`` perturbed valves (3.64)-(3.67), σ_T = 5 K,
each with one making and one breaking commutation under the full-cycle signals of the chosen
optimal solution (Fig. 3.6) — and must give bit-identical arrays (checked):

1. a plain Python loop over :func:`softlanding.sim.simulate` (one ``with_overrides`` actuator and
   two simulations per run; ``--loop-runs`` runs, extrapolated), the obvious alternative;
2. the engine in this process, the compiled batch kernel on 1 numba thread (serial baseline);
3. the engine in this process on all numba threads (prange over the runs of a chunk; the default);
4. the engine on a local pool of spawned processes, one numba thread each;
5. the engine on a dask ``LocalCluster`` of 2 single-threaded workers, cluster start included and
   with an already running cluster.

Reported: wall time, commutations per second (2 per run) and the ratio to the Python loop. The
optimal trajectories and signals are computed once before the timings (not timed).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np


def _same(a, b) -> bool:
    return set(a.keys()) == set(b.keys()) and all(
        np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a.keys())


def python_loop(valve, comms, input, n, seed, sigma_temperature):
    """The straightforward alternative: draw, build an actuator, call simulate twice, per run."""
    from softlanding.sim import simulate
    from softlanding.sim.signals import Signal
    from softlanding.sim.simulate import default_atol
    from softlanding.sim import montecarlo as mc
    from softlanding.sim.layout import PARAMETER_INDEX

    idx = np.arange(n)
    P = mc.draw_parameters(valve, mc.run_seeds(seed, idx), sigma_temperature=sigma_temperature)
    cols = {nm: PARAMETER_INDEX[nm] for nm in ("m_mov", "R", "z_min", "z_max", "k_sp", "z_sp", "c_f", "N", "R_c0",
                                               "phi_sat", "k_eddy")}
    atol = default_atol(valve, 1e-7)
    veq = {c.operation: np.empty(n) for c in comms}
    for r in range(n):
        unit = valve.with_overrides(**{k: float(P[r, j]) for k, j in cols.items()})
        for c in comms:
            sig = Signal(c.times, c.values, c.interpolation, input)
            hold = c.hold if input == "voltage" else c.hold * unit.R
            res = simulate(unit, sig, input=input, operation=c.operation, t_end=c.t_end, hold_voltage=hold,
                           diode=input == "voltage", rtol=1e-7, atol=atol, record=False)
            v = np.array([x.velocity for x in res.contacts])
            veq[c.operation][r] = np.sqrt(unit.m_mov / valve.m_mov * np.sum(v * v)) if v.size else np.nan
    return veq


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50_000)
    ap.add_argument("--loop-runs", type=int, default=300)
    ap.add_argument("--method", default="pos", choices=("pos", "eos", "uncontrolled"))
    ap.add_argument("--input", default="voltage", choices=("voltage", "current"))
    ap.add_argument("--sigma-temperature", type=float, default=5.0)
    ap.add_argument("--chunk-size", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--quick", action="store_true", help="10,000 runs, 100 loop runs")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.quick:
        a.runs, a.loop_runs = 10_000, 100

    import numba

    from softlanding.thesis import chapter3 as c3
    from softlanding.sim import montecarlo as mc

    valve = c3.chapter3_actuator()
    t0 = time.perf_counter()
    comms, info = c3.open_loop_commutations(valve, a.method, a.input)
    t_signals = time.perf_counter() - t0
    params = dict(actuator=valve, commutations=comms, input=a.input, sigma_temperature=a.sigma_temperature)
    # warm the compiled kernel (cache load) outside the timings
    mc.commutation_task(np.arange(2), mc.run_seeds(0, [0, 1]), **params)
    rows = []
    n = a.runs

    def record(name, wall, runs, res=None, ref=None):
        row = {"configuration": name, "runs": runs, "wall_time": wall, "commutations_per_second": 2 * runs / wall}
        if res is not None and ref is not None:
            row["identical_to_inline"] = _same(ref, res)
        rows.append(row)
        return row

    # 1. plain loop
    t0 = time.perf_counter()
    loop = python_loop(valve, comms, a.input, a.loop_runs, a.seed, a.sigma_temperature)
    record("python loop over simulate()", time.perf_counter() - t0, a.loop_runs)
    # 3. inline, all threads (reference result)
    threads = numba.config.NUMBA_NUM_THREADS
    t0 = time.perf_counter()
    ref = mc.run_study(mc.commutation_task, n, a.seed, chunk_size=a.chunk_size, params=params, progress=False)
    inline = record(f"engine inline, {threads} numba threads", time.perf_counter() - t0, n)
    # the loop computes the same numbers (same draws, same kernel through simulate)
    lm = {op: np.allclose(loop[op], ref[f"{op}_equivalent_velocity"][:a.loop_runs], rtol=1e-9, equal_nan=True)
          for op in loop}
    rows[0]["agrees_with_engine"] = all(lm.values())
    # 2. inline, one thread
    t0 = time.perf_counter()
    r = mc.run_study(mc.commutation_task, n, a.seed, chunk_size=a.chunk_size, params=params, progress=False,
                     numba_threads=1)
    record("engine inline, 1 numba thread", time.perf_counter() - t0, n, r, ref)
    numba.set_num_threads(threads)
    # 4. local processes
    t0 = time.perf_counter()
    r = mc.run_study(mc.commutation_task, n, a.seed, chunk_size=a.chunk_size, params=params, progress=False,
                     local="processes", local_workers=os.cpu_count())
    record(f"engine, {os.cpu_count()} spawned processes x 1 thread", time.perf_counter() - t0, n, r, ref)
    # 5. dask LocalCluster
    if not a.no_dask:
        try:
            import distributed
        except ImportError:
            distributed = None
        if distributed is not None:
            t0 = time.perf_counter()
            r = mc.run_study(mc.commutation_task, n, a.seed, chunk_size=a.chunk_size, params=params, progress=False,
                             workers=2)
            record("dask LocalCluster 2 workers (start included)", time.perf_counter() - t0, n, r, ref)
            with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                          silence_logs=40) as cl, distributed.Client(cl) as client:
                mc.run_study(mc.commutation_task, 4, a.seed, chunk_size=2, params=params, progress=False,
                             client=client)  # warm the workers (imports, kernel cache)
                t0 = time.perf_counter()
                r = mc.run_study(mc.commutation_task, n, a.seed, chunk_size=a.chunk_size, params=params,
                                 progress=False, client=client)
                record("dask LocalCluster 2 workers (running)", time.perf_counter() - t0, n, r, ref)
    base = rows[0]["commutations_per_second"]
    for row in rows:
        row["speedup_vs_loop"] = row["commutations_per_second"] / base
    out = {"study": {"method": a.method, "input": a.input, "sigma_temperature": a.sigma_temperature, "runs": n,
                     "chunk_size": a.chunk_size, "signal_knots": {op: (info[op].get("knots"), info[op].get("knots_compressed"))
                                                                 for op in ("making", "breaking")},
                     "signals_time": t_signals, "cpu_count": os.cpu_count(),
                     "load_average": os.getloadavg()},
           "rows": rows,
           "summary": mc.summarize_commutations(ref)}
    if a.json:
        print(json.dumps(out, indent=2, default=float))
        return 0
    print(f"open-loop Monte Carlo: {a.method.upper()} {a.input}, sigma_T = {a.sigma_temperature:g} K, {n} runs "
          f"(x2 commutations), chunk {a.chunk_size}; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"{'configuration':<48} {'runs':>7} {'wall [s]':>9} {'commut./s':>10} {'vs loop':>8} {'identical':>9}")
    for row in rows:
        ident = row.get("identical_to_inline", row.get("agrees_with_engine", ""))
        print(f"{row['configuration']:<48} {row['runs']:7d} {row['wall_time']:9.2f} {row['commutations_per_second']:10,.0f} "
              f"{row['speedup_vs_loop']:8.1f} {str(ident):>9}")
    print(f"inline: 50,000 runs (100,000 commutations) would take {100_000 / inline['commutations_per_second']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
