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

``--compare-input`` measures instead, alternating A/B ``--repeats`` times in this process on the same
valves and reporting medians: the full-cycle study with a step ending at every knot of the signals
(the code path of version 0.2, signals compressed at 1e-4), the uncompressed signals with the smooth
input at each ``--input-tolerance`` (the integrator steps through their kinks), and the
constant-voltage batch (50 V making, 0 V
breaking from the 50 V steady state) on the same valves — its rate is the reference of the target
ratio; with ``--reference`` also the differences of each study's results from the uncompressed
signals applied knot by knot.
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
        np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a.keys()
    )


def python_loop(valve, comms, input, n, seed, sigma_temperature):
    """The straightforward alternative: draw, build an actuator, call simulate twice, per run."""
    from softlanding.sim import simulate
    from softlanding.sim.signals import Signal
    from softlanding.sim.simulate import default_atol
    from softlanding.sim import montecarlo as mc
    from softlanding.sim.layout import PARAMETER_INDEX

    idx = np.arange(n)
    P = mc.draw_parameters(valve, mc.run_seeds(seed, idx), sigma_temperature=sigma_temperature)
    cols = {
        nm: PARAMETER_INDEX[nm]
        for nm in ("m_mov", "R", "z_min", "z_max", "k_sp", "z_sp", "c_f", "N", "R_c0", "phi_sat", "k_eddy")
    }
    atol = default_atol(valve, 1e-7)
    veq = {c.operation: np.empty(n) for c in comms}
    for r in range(n):
        unit = valve.with_overrides(**{k: float(P[r, j]) for k, j in cols.items()})
        for c in comms:
            sig = Signal(c.times, c.values, c.interpolation, input)
            hold = c.hold if input == "voltage" else c.hold * unit.R
            res = simulate(
                unit,
                sig,
                input=input,
                operation=c.operation,
                t_end=c.t_end,
                hold_voltage=hold,
                diode=input == "voltage",
                rtol=1e-7,
                atol=atol,
                record=False,
            )
            v = np.array([x.velocity for x in res.contacts])
            veq[c.operation][r] = np.sqrt(unit.m_mov / valve.m_mov * np.sum(v * v)) if v.size else np.nan
    return veq


def compare_input(valve, a):
    """Full-cycle study knot by knot vs. smooth input (each input tolerance) vs. constant voltage,
    alternated, medians; results against the uncompressed signals applied knot by knot."""
    from softlanding.sim import montecarlo as mc
    from softlanding.thesis import chapter3 as c3

    tolerances = a.input_tolerance or [c3.INPUT_TOLERANCE]
    comms, info = c3.open_loop_commutations(valve, a.method, a.input)  # compressed at SIGNAL_TOLERANCE
    exact, info_exact = c3.open_loop_commutations(valve, a.method, a.input, signal_tolerance=0.0)
    on = 50.0 if a.input == "voltage" else 50.0 / valve.R  # 50 V, or its steady current
    square = (
        mc.Commutation.from_signal("making", on, 12e-3),
        mc.Commutation.from_signal("breaking", 0.0, 12e-3, hold=on),
    )
    base = dict(actuator=valve, input=a.input, sigma_temperature=a.sigma_temperature)
    configs = {"0.2: signals compressed at 1e-4, a step ends at every knot": dict(base, commutations=comms)}
    for tol in tolerances:
        configs[f"uncompressed signals, smooth input, tolerance {tol:g}"] = dict(
            base, commutations=exact, input_tolerance=tol
        )
    const = "constant voltage (50 V / 0 V)"
    configs[const] = dict(base, commutations=square)
    n = a.runs
    times = {k: [] for k in configs}
    results = {}
    for k, prm in configs.items():  # warm (compile or load the cache)
        mc.commutation_task(np.arange(2), mc.run_seeds(0, [0, 1]), **prm)
    for _ in range(a.repeats):
        for k, prm in configs.items():
            t0 = time.perf_counter()
            results[k] = mc.run_study(
                mc.commutation_task, n, a.seed, chunk_size=a.chunk_size, params=prm, progress=False
            )
            times[k].append(time.perf_counter() - t0)
    ref = None
    if a.reference:
        t0 = time.perf_counter()
        ref = mc.run_study(
            mc.commutation_task,
            n,
            a.seed,
            chunk_size=a.chunk_size,
            params=dict(base, commutations=exact),
            progress=False,
        )
        t_ref = time.perf_counter() - t0
    rows = []
    ref_rate = 2 * n / float(np.median(times[const]))
    sref = mc.summarize_commutations(ref) if ref is not None else None
    for k in configs:
        wall = float(np.median(times[k]))
        row = {
            "configuration": k,
            "runs": n,
            "wall_time_median": wall,
            "wall_times": times[k],
            "commutations_per_second": 2 * n / wall,
            "ratio_to_constant_voltage": 2 * n / wall / ref_rate,
        }
        if ref is not None and k != const:
            sm = mc.summarize_commutations(results[k])
            for op in ("making", "breaking"):
                x, y = ref[f"{op}_equivalent_velocity"], results[k][f"{op}_equivalent_velocity"]
                d = np.abs(y / x - 1)
                row[op] = {
                    "mean_relative_difference": sm[op]["mean"] / sref[op]["mean"] - 1,
                    "bounce_fraction": sm[op]["bounce_fraction"],
                    "bounce_fraction_reference": sref[op]["bounce_fraction"],
                    "per_run_relative_difference_median": float(np.nanmedian(d)),
                    "per_run_relative_difference_p99": float(np.nanquantile(d, 0.99)),
                    "landed_identical": bool(np.array_equal(ref[f"{op}_landed"], results[k][f"{op}_landed"])),
                    "failed_runs": sm[op]["failed_runs"],
                }
        rows.append(row)
    knots = {op: (info[op]["knots_compressed"], info_exact[op]["knots_compressed"]) for op in ("making", "breaking")}
    return {
        "signal_knots_compressed_and_uncompressed": knots,
        "rows": rows,
        "reference_wall_time": t_ref if ref is not None else None,
    }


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
    ap.add_argument(
        "--signal-tolerance",
        type=float,
        default=None,
        help="knot tolerance of the signals relative to their range (default: the study's)",
    )
    ap.add_argument(
        "--compare-input",
        action="store_true",
        help="knot by knot vs. smooth input vs. constant voltage (see the module docstring)",
    )
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--input-tolerance",
        type=float,
        nargs="+",
        default=None,
        help="--compare-input: input tolerances of the smooth input (default: the study's)",
    )
    ap.add_argument(
        "--reference",
        action="store_true",
        help="--compare-input: compare with the uncompressed signals applied knot by knot (slow)",
    )
    a = ap.parse_args(argv)
    if a.quick:
        a.runs, a.loop_runs = 10_000, 100

    import numba

    from softlanding.thesis import chapter3 as c3
    from softlanding.sim import montecarlo as mc

    valve = c3.chapter3_actuator()
    t0 = time.perf_counter()
    if a.compare_input:
        out = compare_input(valve, a)
        out["study"] = {
            "method": a.method,
            "input": a.input,
            "sigma_temperature": a.sigma_temperature,
            "runs": a.runs,
            "repeats": a.repeats,
            "load_average": os.getloadavg(),
        }
        if a.json:
            print(json.dumps(out, indent=2, default=float))
            return 0
        print(
            f"input handling: {a.method.upper()} {a.input}, sigma_T = {a.sigma_temperature:g} K, {a.runs} runs x2, "
            f"medians of {a.repeats}; knots (compressed, uncompressed) "
            f"{out['signal_knots_compressed_and_uncompressed']}; load average {os.getloadavg()[0]:.2f}"
        )
        for row in out["rows"]:
            print(
                f"{row['configuration']:<60} {row['wall_time_median']:8.2f} s {row['commutations_per_second']:10,.0f}/s "
                f"{row['ratio_to_constant_voltage']:6.3f} of constant voltage; 50,000 valves: "
                f"{100_000 / row['commutations_per_second']:.1f} s"
            )
            for op in ("making", "breaking"):
                if op in row:
                    d = row[op]
                    print(
                        f"    {op}: mean v_c,eq {d['mean_relative_difference']:+.1e} against the uncompressed signals "
                        f"knot by knot; bounce fraction {d['bounce_fraction']:.4f} ({d['bounce_fraction_reference']:.4f}); "
                        f"per run median {d['per_run_relative_difference_median']:.1e}, p99 "
                        f"{d['per_run_relative_difference_p99']:.1e}; landed identical {d['landed_identical']}"
                    )
        return 0
    kw = {} if a.signal_tolerance is None else {"signal_tolerance": a.signal_tolerance}
    comms, info = c3.open_loop_commutations(valve, a.method, a.input, **kw)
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
    lm = {
        op: np.allclose(loop[op], ref[f"{op}_equivalent_velocity"][: a.loop_runs], rtol=1e-9, equal_nan=True)
        for op in loop
    }
    rows[0]["agrees_with_engine"] = all(lm.values())
    # 2. inline, one thread
    t0 = time.perf_counter()
    r = mc.run_study(
        mc.commutation_task, n, a.seed, chunk_size=a.chunk_size, params=params, progress=False, numba_threads=1
    )
    record("engine inline, 1 numba thread", time.perf_counter() - t0, n, r, ref)
    numba.set_num_threads(threads)
    # 4. local processes
    t0 = time.perf_counter()
    r = mc.run_study(
        mc.commutation_task,
        n,
        a.seed,
        chunk_size=a.chunk_size,
        params=params,
        progress=False,
        local="processes",
        local_workers=os.cpu_count(),
    )
    record(f"engine, {os.cpu_count()} spawned processes x 1 thread", time.perf_counter() - t0, n, r, ref)
    # 5. dask LocalCluster
    if not a.no_dask:
        try:
            import distributed
        except ImportError:
            distributed = None
        if distributed is not None:
            t0 = time.perf_counter()
            r = mc.run_study(
                mc.commutation_task, n, a.seed, chunk_size=a.chunk_size, params=params, progress=False, workers=2
            )
            record("dask LocalCluster 2 workers (start included)", time.perf_counter() - t0, n, r, ref)
            with (
                distributed.LocalCluster(
                    n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
                ) as cl,
                distributed.Client(cl) as client,
            ):
                mc.run_study(
                    mc.commutation_task, 4, a.seed, chunk_size=2, params=params, progress=False, client=client
                )  # warm the workers (imports, kernel cache)
                t0 = time.perf_counter()
                r = mc.run_study(
                    mc.commutation_task,
                    n,
                    a.seed,
                    chunk_size=a.chunk_size,
                    params=params,
                    progress=False,
                    client=client,
                )
                record("dask LocalCluster 2 workers (running)", time.perf_counter() - t0, n, r, ref)
    base = rows[0]["commutations_per_second"]
    for row in rows:
        row["speedup_vs_loop"] = row["commutations_per_second"] / base
    out = {
        "study": {
            "method": a.method,
            "input": a.input,
            "sigma_temperature": a.sigma_temperature,
            "runs": n,
            "chunk_size": a.chunk_size,
            "signal_knots": {
                op: (info[op].get("knots"), info[op].get("knots_compressed")) for op in ("making", "breaking")
            },
            "signals_time": t_signals,
            "cpu_count": os.cpu_count(),
            "load_average": os.getloadavg(),
        },
        "rows": rows,
        "summary": mc.summarize_commutations(ref),
    }
    if a.json:
        print(json.dumps(out, indent=2, default=float))
        return 0
    print(
        f"open-loop Monte Carlo: {a.method.upper()} {a.input}, sigma_T = {a.sigma_temperature:g} K, {n} runs "
        f"(x2 commutations), chunk {a.chunk_size}; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
    )
    print(f"{'configuration':<48} {'runs':>7} {'wall [s]':>9} {'commut./s':>10} {'vs loop':>8} {'identical':>9}")
    for row in rows:
        ident = row.get("identical_to_inline", row.get("agrees_with_engine", ""))
        print(
            f"{row['configuration']:<48} {row['runs']:7d} {row['wall_time']:9.2f} {row['commutations_per_second']:10,.0f} "
            f"{row['speedup_vs_loop']:8.1f} {str(ident):>9}"
        )
    print(f"inline: 50,000 runs (100,000 commutations) would take {100_000 / inline['commutations_per_second']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
