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
"""

import argparse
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


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--commutations", type=int, default=200)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--skip-decision", action="store_true")
    ap.add_argument("--skip-study", action="store_true")
    args = ap.parse_args()
    if not args.skip_decision:
        bench_decision(args.reps)
    if not args.skip_study:
        bench_study(args.runs, args.commutations, args.reps)
