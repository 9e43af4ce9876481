"""Speed of the sampled-data sliding-mode loop (Chapter 5), against the obvious alternatives, in one run.

    python benchmarks/bench_smc.py [--json] [--quick]

The case is the one of Section 5.3.2: thesis-table-3.1 valve with z_max = 1.4 mm, quintic making
and breaking cycle with tau_mov = 4 ms (12 ms simulated, rests included), u_max = 50 V,
rho1 = rho2 = 3000 1/s, T_s = 1 µs (1 MHz, 12,000 sampling intervals), rtol = 1e-8.

1. ``simulate_closed_loop``: the whole loop compiled (numba), one plant advance
   (``softlanding.sim.sampled_plant.advance``, the compiled integrator) per sampling interval
   called from inside numba. Timed warm (median) and in a fresh process with a
   warm numba cache (the cost a CLI call pays).
2. Python loop, compiled integrator: the same decisions taken in Python, one call of the compiled
   plant advance ``softlanding.sim.sampled_plant.advance`` per sample from Python.
3. ``simulate_closed_loop_reference``: the same loop with scipy ``solve_ivp`` per sample (the
   reference simulator ``softlanding.sim.reference``), the law in plain Python.

2 and 3 run over the first ``--reduced-length`` seconds only (default 1.5 ms = 1,500 samples,
through the pre-magnetization and the start of the making motion); the ratios are per sample
against the compiled loop over the same interval, and the full-cycle time is extrapolated.
The runs are also compared: same decisions, same final state.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

import numpy as np


def _setup():
    from softlanding.control import SlidingModeController
    from softlanding.design import quintic_cycle
    from softlanding.thesis.chapter5 import chapter5_actuator

    valve = chapter5_actuator()
    return valve, quintic_cycle(4e-3, actuator=valve), SlidingModeController(50.0)


def python_loop_compiled_integrator(valve, traj, ctrl, T_s, t_end, rtol=1e-8):
    """Alternative 2: decisions in Python, the compiled plant advance called once per sample from Python."""
    from softlanding.control._sampled_loop import (
        STOP_LOWER,
        STOP_NONE,
        STOP_UPPER,
        measured_acceleration,
        switching_law,
    )
    from softlanding.sim import layout as L
    from softlanding.sim.sampled_plant import advance, held_input_plant, plant_state

    plant = held_input_plant(valve, rtol=rtol, max_steps=1_000_000)
    n = int(round(t_end / T_s))
    ts = np.arange(n + 1) * T_s
    zr, vr, ar, _ = traj.evaluate(ts[:-1])
    zf = traj.final_position(ts[:-1])
    stop = np.where(zf == valve.z_min, STOP_LOWER, np.where(zf == valve.z_max, STOP_UPPER, STOP_NONE))
    state = plant_state([valve.z_max, 0.0, 0.0, 0.0], L.MECH_UPPER)
    y = state.y
    r1, r2 = ctrl.rho1, ctrl.rho2
    U = np.empty(n)
    for k in range(n):
        q = int(state.mode[0])
        mech = q - 3 if q > 3 else q
        a = measured_acceleration(plant.p, mech, y[0], y[1], y[2])
        s = (a - ar[k]) + (r1 + r2) * (y[1] - vr[k]) + r1 * r2 * (y[0] - zr[k])
        u = switching_law(s, y[2], mech, int(stop[k]), ctrl.u_max, True)
        U[k] = u
        res = advance(plant, state, ts[k], ts[k + 1], u)
        if res.status != 0:
            raise RuntimeError(f"{L.Status(res.status).message} at sample {k}")
    return U, y.copy()


def _median_time(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_fresh_process():
    """One 1 MHz cycle in a fresh interpreter (warm numba cache): import + cache load + run."""
    code = (
        "import time; t0 = time.perf_counter();"
        "from softlanding.control import SlidingModeController, simulate_closed_loop;"
        "from softlanding.design import quintic_cycle;"
        "from softlanding.thesis.chapter5 import chapter5_actuator;"
        "a = chapter5_actuator(); tr = quintic_cycle(4e-3, actuator=a); t1 = time.perf_counter();"
        "r = simulate_closed_loop(a, tr, SlidingModeController(50.0), 1e-6); t2 = time.perf_counter();"
        "print(t1 - t0, t2 - t1)"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)  # fill the cache
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout.split()
    return {"import_s": float(out[0]), "first_cycle_s": float(out[1])}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print JSON")
    ap.add_argument("--quick", action="store_true", help="fewer repetitions, 0.5 ms reduced length")
    ap.add_argument(
        "--reduced-length",
        type=float,
        default=None,
        help="simulated time [s] of the slow alternatives (default 1.5e-3, quick 0.5e-3)",
    )
    a = ap.parse_args(argv)
    from softlanding.control import simulate_closed_loop, simulate_closed_loop_reference

    valve, traj, ctrl = _setup()
    T_s = 1e-6
    t_red = a.reduced_length or (0.5e-3 if a.quick else 1.5e-3)
    n_full = int(round(traj.t_end / T_s))
    n_red = int(round(t_red / T_s))

    simulate_closed_loop(valve, traj, ctrl, T_s)  # compile / load the cache
    full = _median_time(lambda: simulate_closed_loop(valve, traj, ctrl, T_s), 5 if a.quick else 15)
    r_full = simulate_closed_loop(valve, traj, ctrl, T_s)
    red = _median_time(lambda: simulate_closed_loop(valve, traj, ctrl, T_s, t_end=t_red), 5 if a.quick else 15)
    r_red = simulate_closed_loop(valve, traj, ctrl, T_s, t_end=t_red)

    python_loop_compiled_integrator(valve, traj, ctrl, T_s, 10 * T_s)  # warm-up
    t0 = time.perf_counter()
    U_py, y_py = python_loop_compiled_integrator(valve, traj, ctrl, T_s, t_red)
    pyloop = time.perf_counter() - t0

    t0 = time.perf_counter()
    r_sci = simulate_closed_loop_reference(valve, traj, ctrl, T_s, t_end=t_red)
    scipy_t = time.perf_counter() - t0

    fresh = bench_fresh_process()
    per = {
        "compiled_loop": red / n_red,
        "python_loop_compiled_integrator": pyloop / n_red,
        "python_loop_scipy": scipy_t / n_red,
    }
    result = {
        "case": {
            "actuator": valve.name,
            "z_max": valve.z_max,
            "tau_mov": 4e-3,
            "u_max": 50.0,
            "sample_period": T_s,
            "samples_full_cycle": n_full,
            "reduced_length_s": t_red,
            "samples_reduced": n_red,
        },
        "compiled_full_cycle_s": full,
        "fresh_process": fresh,
        "per_sample_us": {k: v * 1e6 for k, v in per.items()},
        "ratio_vs_compiled_loop": {k: v / per["compiled_loop"] for k, v in per.items()},
        "full_cycle_extrapolated_s": {k: v * n_full for k, v in per.items()},
        "agreement": {
            "python_loop_same_decisions": bool(np.array_equal(U_py, r_red.voltage[:n_red])),
            "scipy_same_decisions": bool(np.array_equal(r_sci.voltage, r_red.voltage)),
            "scipy_max_position_difference_m": float(np.max(np.abs(r_sci.position - r_red.position))),
            "python_loop_final_position_difference_m": float(abs(y_py[0] - r_red.position[-1])),
        },
        "full_cycle_summary": {
            "breaking_contact_velocity": r_full.contact_velocity("breaking"),
            "max_tracking_error_relative": r_full.max_tracking_error / r_full.stroke,
        },
    }
    if a.json:
        print(json.dumps(result, indent=2))
        return
    print(
        f"sampled-data SMC, {valve.name} z_max = {valve.z_max * 1e3:g} mm, tau_mov = 4 ms cycle, T_s = 1 µs "
        f"({n_full} samples)"
    )
    print(
        f"  compiled loop, full cycle: {full * 1e3:.1f} ms warm; fresh process: import {fresh['import_s']:.2f} s "
        f"+ first cycle {fresh['first_cycle_s']:.2f} s (numba cache load)"
    )
    print(f"  per sample over the first {t_red * 1e3:g} ms ({n_red} samples):")
    names = {
        "compiled_loop": "compiled loop (numba)",
        "python_loop_compiled_integrator": "Python loop + compiled integrate",
        "python_loop_scipy": "Python loop + scipy solve_ivp",
    }
    for k, v in per.items():
        print(
            f"    {names[k]:<34} {v * 1e6:9.2f} µs   x{v / per['compiled_loop']:8.1f}   "
            f"full cycle ~ {v * n_full:8.3f} s"
        )
    ag = result["agreement"]
    print(
        f"  same decisions: Python loop {ag['python_loop_same_decisions']}, scipy {ag['scipy_same_decisions']} "
        f"(max |dz| {ag['scipy_max_position_difference_m']:.1e} m)"
    )


if __name__ == "__main__":
    main()
