"""Run-to-run search: one decision, and the Fig. 4.2 R2R-BO task, compiled decision against the
numpy path in the same run.

Run: ``.venv/bin/python benchmarks/bench_r2r.py [--runs 2] [--commutations 200] [--reps 3]``.

1. One tell + ask on a noisy quadratic after the data set has filled up to k_max (d = 6): R2R-BO
   with the decision compiled whole (``engine="compiled"``) and the numpy path it replaced
   (``engine="numpy"``), alternated ``--reps`` times; the other searches once, for scale.
2. The Fig. 4.2 task (current input, making and breaking, ``thesis.chapter4.r2r_task``) for
   ``--runs`` runs × ``--commutations`` commutations with either engine, alternated: wall times,
   medians and their ratio; decision identity (max |Δψ| per operation and the first commutation
   at which the costs of a run differ); the plant's own share (the same simulations without any
   search); and the 500 × 200 study extrapolated to the 2 processes of ``r2r study``.
3. ``--lockstep``: the same task with the runs of a chunk advanced in lockstep
   (``r2r_task(lockstep=True)``, the default) against the runs one after the other
   (``lockstep=False``), alternated in this process with one numba thread (as in the worker
   processes of ``r2r study``): cpu times, medians, their ratio, the identity of every cost; the
   plant alone on both paths; one compiled decision; and the 500 × 200 study extrapolated to 2
   free cores beside its floor (200,000 decisions at the measured decision time). ``--against
   REV`` also runs the task of git revision REV (its ``src`` exported to a temporary directory)
   in a child process, alternated with the others: today's code path in the same run.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

from softlanding.control.search import make_search


def cost(x, rng):
    return float(np.sum((x - 0.2) ** 2) + 0.02 * rng.standard_normal() ** 2)


def step_times(name, d=6, n=250, warm=60, **kw):
    """Median and 90th percentile [ms] of one tell + ask once ``warm`` points are stored."""
    rng = np.random.default_rng(0)
    s = make_search(name, d, -np.ones(d), np.ones(d), horizon=n, seed=0, **kw)
    times = []
    for j in range(n):
        x = s.ask()
        c = cost(x, rng)
        t0 = time.perf_counter()
        s.tell(x, c)
        s.ask()
        if j >= warm:
            times.append(time.perf_counter() - t0)
    t = np.array(times) * 1e3
    return float(np.median(t)), float(np.percentile(t, 90)), getattr(s, "n_stored", None)


def bench_decision(reps):
    print("one decision (tell + ask), d = 6, k_max = 50:")
    med = {"numpy": [], "compiled": []}  # wall times of single steps (too short for the cpu clock)
    for r in range(reps):
        for engine in ("numpy", "compiled"):
            m, p90, k = step_times("bo", k_max=50, engine=engine)
            med[engine].append(m)
            print(f"  rep {r}  bo/{engine:8s} median {m:7.3f} ms  p90 {p90:7.3f} ms  stored {k}")
    a, b = np.median(med["numpy"]), np.median(med["compiled"])
    print(f"  median of medians: numpy {a:.3f} ms, compiled {b:.3f} ms, ratio {a / b:.2f}x")
    for name in ("baseline", "nm", "ps"):
        m, p90, _ = step_times(name)
        print(f"  {name:9s} median {m:7.3f} ms  p90 {p90:7.3f} ms")


def bench_study(runs, commutations, reps):
    from softlanding.control.r2r import SimulatedPlant, generate_input
    from softlanding.thesis import chapter4 as C

    setup = C.current_setup()
    kw = dict(setup=setup, search="bo", commutations=commutations)
    idx, seeds = list(range(runs)), [[0, r] for r in range(runs)]
    for engine in ("numpy", "compiled"):  # compile / load both paths outside the timing
        C.r2r_task([0], [[9, 9]], commutations=16, setup=setup, search="bo", search_extra={"engine": engine})
    print(f"Fig. 4.2 task (current input, BO), {runs} runs x {commutations} commutations, making and breaking:")
    walls = {"numpy": [], "compiled": []}
    cpus = {"numpy": [], "compiled": []}
    costs = {}
    for r in range(reps):
        for engine in ("numpy", "compiled"):
            t0, c0 = time.perf_counter(), time.process_time()
            costs[engine] = C.r2r_task(idx, seeds, search_extra={"engine": engine}, **kw)
            walls[engine].append(time.perf_counter() - t0)
            cpus[engine].append(time.process_time() - c0)
            print(
                f"  rep {r}  {engine:8s} wall {walls[engine][-1]:7.2f} s  cpu {cpus[engine][-1]:7.2f} s  "
                f"({cpus[engine][-1] / runs:.3f} cpu-s per run)"
            )
    a, b = np.median(walls["numpy"]), np.median(walls["compiled"])
    ac, bc = np.median(cpus["numpy"]), np.median(cpus["compiled"])
    print(
        f"  median wall: numpy {a:.2f} s, compiled {b:.2f} s, ratio {a / b:.2f}x; "
        f"median cpu: numpy {ac:.2f} s, compiled {bc:.2f} s, ratio {ac / bc:.2f}x"
    )
    for op in ("making", "breaking"):
        x, y = costs["numpy"][f"{op}_cost"], costs["compiled"][f"{op}_cost"]
        d = np.abs(x - y)
        first = [int(np.argmax(row > 0)) if np.any(row > 0) else None for row in d]
        print(f"  identity {op:8s}: max |dpsi| = {d.max():.3g} m^2/s^2; first differing commutation per run: {first}")
    # the plant alone: the same number of simulations, decisions from the compiled run's points
    params = C.make_parametrizations(setup)
    a_nom = C.nominal_actuator(setup["actuator"])
    rng = np.random.default_rng(0)
    t_plant = 0.0  # cpu seconds
    for run in idx:
        plant = SimulatedPlant(a_nom, sigma_p=1e-3, seed=0, run=run)
        for op in ("making", "breaking"):
            chis = rng.uniform(-0.3, 0.3, (commutations, params[op].dim))
            t0 = time.process_time()
            for j, chi in enumerate(chis):
                plant.evaluate(j, generate_input(params[op], chi))
            t_plant += time.process_time() - t0
    print(
        f"  plant alone (input generation + simulation): {t_plant / runs:.3f} cpu-s per run "
        f"({t_plant / bc:.0%} of the compiled task)"
    )
    scale = 500 / 2 * 200 / commutations
    print(
        f"  500 x 200 extrapolated from cpu time on 2 processes (2 free cores): compiled {bc / runs * scale:.0f} s, "
        f"numpy {ac / runs * scale:.0f} s, the plant alone {t_plant / runs * scale:.0f} s (target < 90 s)"
    )


_CHILD = """
import json, sys, time
import numba
import numpy as np
from softlanding.thesis import chapter4 as C
numba.set_num_threads(1)
runs, J, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
setup = C.current_setup()
C.r2r_task([0], [[9, 9]], commutations=16, setup=setup, search="bo")
c0 = time.process_time()
res = C.r2r_task(list(range(runs)), [[0, r] for r in range(runs)], setup=setup, search="bo", commutations=J)
cpu = time.process_time() - c0
np.savez(out, making=res["making_cost"], breaking=res["breaking_cost"])
print(json.dumps({"cpu": cpu}))
"""


def export_revision(rev):
    """``src`` of git revision ``rev`` in a temporary directory (the benchmark's child imports it)."""
    root = subprocess.run(["git", "rev-parse", "--show-toplevel"], capture_output=True, text=True, check=True).stdout
    d = tempfile.mkdtemp(prefix="bench-r2r-")
    tar = subprocess.run(["git", "-C", root.strip(), "archive", rev, "src"], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", d], input=tar, check=True)
    return os.path.join(d, "src")


def run_revision(src, runs, commutations):
    """cpu seconds of the task in a child process importing ``src``, and its costs."""
    out = os.path.join(os.path.dirname(src), "costs.npz")
    env = {**os.environ, "PYTHONPATH": src}
    p = subprocess.run(
        [sys.executable, "-c", _CHILD, str(runs), str(commutations), out],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    cpu = json.loads(p.stdout.strip().splitlines()[-1])["cpu"]
    with np.load(out) as z:
        return cpu, {"making_cost": z["making"], "breaking_cost": z["breaking"]}


def bench_lockstep(runs, commutations, reps, against=None):
    import numba

    from softlanding.thesis import chapter4 as C

    numba.set_num_threads(1)  # the worker processes of `r2r study` run one numba thread each
    setup = C.current_setup()
    kw = dict(setup=setup, search="bo", commutations=commutations)
    idx, seeds = list(range(runs)), [[0, r] for r in range(runs)]
    for lock in (False, True):  # compile / load both paths outside the timing
        C.r2r_task([0, 1], [[9, 9], [9, 8]], commutations=16, setup=setup, search="bo", lockstep=lock)
    src = export_revision(against) if against else None
    try:
        _bench_lockstep(C, setup, kw, idx, seeds, runs, commutations, reps, against, src)
    finally:
        if src:
            shutil.rmtree(os.path.dirname(src), ignore_errors=True)


def _bench_lockstep(C, setup, kw, idx, seeds, runs, commutations, reps, against, src):
    from softlanding.control.r2r import SimulatedPlant, evaluate_lockstep, generate_inputs

    paths = ["sequential", "lockstep"] + ([against] if against else [])
    print(
        f"Fig. 4.2 task (current input, BO), {runs} runs x {commutations} commutations, one numba thread, "
        f"paths {', '.join(paths)}, alternated {reps} times:"
    )
    cpus = {k: [] for k in paths}
    costs = {}
    for r in range(reps):
        for path in paths:
            if path == against:
                cpu, costs[path] = run_revision(src, runs, commutations)
            else:
                c0 = time.process_time()
                costs[path] = C.r2r_task(idx, seeds, lockstep=path == "lockstep", **kw)
                cpu = time.process_time() - c0
            cpus[path].append(cpu)
            print(f"  rep {r}  {path:10s} cpu {cpu:7.2f} s  ({cpu / runs:.3f} cpu-s per run)")
    med = {k: float(np.median(v)) for k, v in cpus.items()}
    for path in paths[1:]:
        print(f"  median cpu {path}: {med[path]:.2f} s")
    print(
        f"  median cpu sequential: {med['sequential']:.2f} s; ratio sequential / lockstep {med['sequential'] / med['lockstep']:.2f}x"
    )
    if against:
        print(f"  ratio {against} / lockstep {med[against] / med['lockstep']:.2f}x (today's code path)")
    for path in paths[1:]:
        same = all(
            np.array_equal(costs["sequential"][f"{op}_cost"], costs[path][f"{op}_cost"])
            for op in ("making", "breaking")
        )
        d = max(
            float(np.max(np.abs(costs["sequential"][f"{op}_cost"] - costs[path][f"{op}_cost"])))
            for op in ("making", "breaking")
        )
        print(
            f"  identity sequential vs {path}: {'bit-identical' if same else 'DIFFERENT'} (max |dpsi| = {d:.3g} m^2/s^2)"
        )
    # the plant alone on both paths: the same decisions (random, fixed) for every run
    params = C.make_parametrizations(setup)
    a_nom = C.nominal_actuator(setup["actuator"])
    rng = np.random.default_rng(0)
    chis = {op: rng.uniform(-0.3, 0.3, (commutations, runs, params[op].dim)) for op in ("making", "breaking")}
    plant_cpu = {"sequential": [], "lockstep": []}
    for _ in range(reps):
        for path in ("sequential", "lockstep"):
            plants = [SimulatedPlant(a_nom, sigma_p=1e-3, seed=0, run=run) for run in idx]
            c0 = time.process_time()
            for j in range(commutations):
                for op in ("making", "breaking"):
                    inputs = generate_inputs(params[op], chis[op][j])
                    if path == "lockstep":
                        evaluate_lockstep(plants, j, inputs)
                    else:
                        for pl, inp in zip(plants, inputs):
                            pl.evaluate(j, inp)
            plant_cpu[path].append(time.process_time() - c0)
    pm = {k: float(np.median(v)) for k, v in plant_cpu.items()}
    print(
        f"  plant alone (input generation + draws + simulation), median cpu: sequential {pm['sequential'] / runs:.3f}, "
        f"lockstep {pm['lockstep'] / runs:.3f} cpu-s per run ({pm['sequential'] / pm['lockstep']:.2f}x)"
    )
    dec = float(np.median([step_times("bo", k_max=50)[0] for _ in range(reps)]))
    scale = 500 / 2 * 200 / commutations / runs
    floor = 200_000 * dec * 1e-3 / 2
    print(f"  one compiled decision (tell + ask, d = 6, k_max = 50): median {dec:.3f} ms")
    print(
        f"  500 x 200 on 2 free cores, from cpu time: sequential {med['sequential'] * scale:.0f} s, lockstep "
        f"{med['lockstep'] * scale:.0f} s"
        + (f", {against} {med[against] * scale:.0f} s" if against else "")
        + f"; the plant alone (lockstep) {pm['lockstep'] * scale:.0f} s; 200,000 decisions alone {floor:.0f} s "
        "(target < 90 s)"
    )


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--commutations", type=int, default=200)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--skip-decision", action="store_true")
    ap.add_argument("--skip-study", action="store_true")
    ap.add_argument("--lockstep", action="store_true", help="lockstep against sequential runs (only this)")
    ap.add_argument("--against", metavar="REV", help="with --lockstep: also time the task of git revision REV")
    args = ap.parse_args()
    if args.lockstep:
        bench_lockstep(args.runs, args.commutations, args.reps, args.against)
        raise SystemExit
    if not args.skip_decision:
        bench_decision(args.reps)
    if not args.skip_study:
        bench_study(args.runs, args.commutations, args.reps)
