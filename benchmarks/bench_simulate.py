"""Speed of the compiled hybrid simulator against scipy's solve_ivp, measured in one run.

    python benchmarks/bench_simulate.py [--json] [--quick]

1. One making (50 V from rest at z_max, de-energized) and one breaking commutation (0 V from the
   50 V steady state at z_min), thesis-table-3.1 valve with z_max = 1.4 mm, RAM-FK, rtol = 1e-8,
   both simulated over the same 5 ms: the compiled kernel vs the scipy ``solve_ivp`` (RK45)
   reference implementation of the same automaton (``softlanding.sim.reference``).
2. A batch of 10,000 commutations (5,000 making + 5,000 breaking) with every parameter perturbed
   by 1 % (seed 0), over all cores.
3. The four-pulse simulation of Section 2.5.3 (thesis-table-2.2 valve, a 6 V pulse that does not
   move the armature, then three 24 V pulses) for RAM-FK and RAM-JA; the thesis reports 14.37 ms and
   26.06 ms per run with MATLAB's ode45.
4. Start-up: a ``softlanding simulate`` in a fresh process with a warm cache, and the cold compile
   time with an empty cache (``NUMBA_CACHE_DIR`` pointed to a new folder).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np


def _timeit(fn, repeat, number=1):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return statistics.median(times), times


def four_pulse_signal():
    from softlanding.sim import pulses

    # 6 V for 10 ms (too weak to pull in), then three 24 V pulses of 10 ms, 15 ms apart
    return pulses([6.0, 24.0, 24.0, 24.0], [10e-3] * 4, base=0.0, gaps=[0.0, 10e-3, 15e-3, 15e-3], quantity="voltage")


def bench_commutations(quick):
    from softlanding.model import preset
    from softlanding.sim import layout as L
    from softlanding.sim.integrator import SummaryRun
    from softlanding.sim.reference import simulate_reference
    from softlanding.sim.simulate import default_atol, pack_parameters, steady_state

    valve = preset("thesis-table-3.1").with_overrides(z_max=1.4e-3)
    p = pack_parameters(valve)
    atol = default_atol(valve, 1e-8)
    y_break = steady_state(valve, value=50.0)
    # the allocation-free entry of the run-to-run plant: no trajectory, results in owned buffers
    run = SummaryRun(rtol=1e-8, atol=atol, max_steps=1_000_000, max_contacts=16)
    t_end = 5e-3
    cases = {
        "making": (np.array([valve.z_max, 0, 0, 0.0]), L.MECH_UPPER, 50.0),
        "breaking": (y_break, L.MECH_LOWER, 0.0),
    }
    out = {}
    for name, (y0, m0, u) in cases.items():
        tt, vv = np.array([0.0]), np.array([u])

        def compiled(stop=False):
            run.run(p, tt, vv, L.INTERP_PREVIOUS, t_end, y0, m0, stop_at_rest=stop)

        compiled()
        v_comp = run.contacts[0, 2]
        tc, _ = _timeit(compiled, repeat=7, number=50 if quick else 200)
        ts_stop, _ = _timeit(lambda: compiled(True), repeat=7, number=50 if quick else 200)

        def ref():
            return simulate_reference(
                valve,
                model="fk",
                input_kind="voltage",
                times=tt,
                values=vv,
                interpolation="previous",
                t_end=t_end,
                initial_state=tuple(y0),
                rtol=1e-8,
                atol=atol,
            )

        r = ref()
        v_ref = r["contacts"][0]["velocity"]
        tr, _ = _timeit(ref, repeat=3 if quick else 5)
        out[name] = {
            "compiled_us": tc * 1e6,
            "compiled_until_rest_us": ts_stop * 1e6,
            "scipy_us": tr * 1e6,
            "speedup": tr / tc,
            "contact_velocity_compiled": float(v_comp),
            "contact_velocity_scipy": float(v_ref),
            "relative_difference": abs(v_comp - v_ref) / abs(v_ref),
            "scipy_rhs_evaluations": int(r.get("n_rhs_evaluations", -1)),
            "compiled_rhs_evaluations": run.rhs_evaluations,
        }
    comp = (out["making"]["compiled_us"] + out["breaking"]["compiled_us"]) / 2
    sci = (out["making"]["scipy_us"] + out["breaking"]["scipy_us"]) / 2
    return out, comp, sci


def bench_batch(n_total):
    import numba

    from softlanding.model import preset
    from softlanding.sim.batch import perturbed_parameters, run_batch

    valve = preset("thesis-table-3.1").with_overrides(z_max=1.4e-3)
    n = n_total // 2
    Pm = perturbed_parameters(valve, n, 0.01, seed=0)
    Pb = perturbed_parameters(valve, n, 0.01, seed=1)
    # compile / warm up on a small batch
    run_batch(Pm[:8], 50.0, operation="making")
    run_batch(Pb[:8], 0.0, operation="breaking")
    t0 = time.perf_counter()
    rm = run_batch(Pm, 50.0, operation="making")
    rb = run_batch(Pb, 0.0, operation="breaking")
    wall = time.perf_counter() - t0
    ok = int(np.sum(rm.status == 0) + np.sum(rb.status == 0))
    return {
        "commutations": 2 * n,
        "threads": numba.get_num_threads(),
        "wall_s": wall,
        "commutations_per_s": 2 * n / wall,
        "all_converged": ok == 2 * n,
        "making_contact_velocity_mean": float(np.nanmean(rm.first_contact_velocity)),
        "breaking_contact_velocity_mean": float(np.nanmean(rb.first_contact_velocity)),
    }


def bench_four_pulse(quick):
    from softlanding.model import preset
    from softlanding.sim import simulate
    from softlanding.sim.reference import simulate_reference
    from softlanding.sim.simulate import default_atol

    valve = preset("thesis-table-2.2")
    sig = four_pulse_signal()
    t_end = 100e-3
    out = {}
    for model, thesis_ms in (("fk", 14.37), ("ja", 26.06)):
        run = lambda: simulate(valve, sig, model=model, operation="making", t_end=t_end, rtol=1e-6)
        r = run()
        tc, _ = _timeit(run, repeat=5, number=5 if quick else 20)
        ref = lambda: simulate_reference(
            valve,
            model=model,
            input_kind="voltage",
            times=sig.times,
            values=sig.values,
            interpolation="previous",
            t_end=t_end,
            rtol=1e-6,
            atol=default_atol(valve, 1e-6),
        )
        tr, _ = _timeit(ref, repeat=1 if quick else 3)
        out[model] = {
            "compiled_ms": tc * 1e3,
            "scipy_ms": tr * 1e3,
            "thesis_matlab_ms": thesis_ms,
            "contacts": len(r.contacts),
            "speedup_vs_scipy": tr / tc,
            "first_pulse_moves": bool(r.contacts and r.contacts[0].time < 10e-3),
        }
    return out


def bench_startup():
    env = dict(os.environ)
    exe = [sys.executable, "-m", "softlanding.cli", "simulate", "--set", "z_max=1.4e-3", "--voltage", "50", "--json"]
    with tempfile.TemporaryDirectory() as d:
        env["NUMBA_CACHE_DIR"] = d
        t0 = time.perf_counter()
        subprocess.run(exe, env=env, check=True, capture_output=True)
        cold = time.perf_counter() - t0
    # warm: the package's own cache (run once to fill it, then time)
    env.pop("NUMBA_CACHE_DIR", None)
    subprocess.run(exe, env=env, check=True, capture_output=True)
    warm = min(_timeit(lambda: subprocess.run(exe, env=env, check=True, capture_output=True), repeat=3)[1])
    return {"cold_first_use_s": cold, "warm_cache_simulate_s": warm}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print JSON")
    ap.add_argument("--quick", action="store_true", help="fewer repetitions and a 2,000-run batch")
    ap.add_argument("--no-startup", action="store_true", help="skip the start-up measurement (slow when cold)")
    a = ap.parse_args(argv)
    per_case, comp, sci = bench_commutations(a.quick)
    result = {
        "compiled_us_per_commutation": comp,
        "scipy_us_per_commutation": sci,
        "speedup": sci / comp,
        "commutations": per_case,
        "batch": bench_batch(2_000 if a.quick else 10_000),
        "four_pulse": bench_four_pulse(a.quick),
    }
    if not a.no_startup:
        result["startup"] = bench_startup()
    if a.json:
        print(json.dumps(result, indent=2))
        return
    print(
        f"one commutation (rtol 1e-8, 5 ms): compiled {comp:.1f} µs, scipy solve_ivp {sci:.0f} µs, "
        f"speedup {sci / comp:.0f}x"
    )
    for k, v in per_case.items():
        print(
            f"  {k:<8}: compiled {v['compiled_us']:.1f} µs ({v['compiled_until_rest_us']:.1f} µs until rest), "
            f"scipy {v['scipy_us']:.0f} µs, v_c {v['contact_velocity_compiled']:+.6f} vs "
            f"{v['contact_velocity_scipy']:+.6f} m/s (rel. diff {v['relative_difference']:.1e})"
        )
    b = result["batch"]
    print(
        f"batch: {b['commutations']} perturbed commutations on {b['threads']} threads in {b['wall_s']:.2f} s "
        f"= {b['commutations_per_s']:,.0f} per second"
    )
    for k, v in result["four_pulse"].items():
        print(
            f"four-pulse RAM-{k.upper()}: compiled {v['compiled_ms']:.2f} ms, scipy {v['scipy_ms']:.0f} ms "
            f"(thesis MATLAB {v['thesis_matlab_ms']} ms), {v['contacts']} contacts"
        )
    if "startup" in result:
        s = result["startup"]
        print(
            f"start-up: softlanding simulate warm {s['warm_cache_simulate_s']:.2f} s, "
            f"cold first use {s['cold_first_use_s']:.1f} s"
        )


if __name__ == "__main__":
    main()
