"""Model-adaptive R2R: the model simulations of one Gauss-Newton step, in rows against one at a time.

Run: ``.venv/bin/python benchmarks/bench_adaptive.py [--runs 2] [--commutations 40] [--reps 3] [--against REV]``.

Every operation of model-adaptive R2R (``control.search.adaptive``) simulates its flux-linkage
model at the current estimate and at the central-difference shifts of each fitted parameter
(1 + 2 × 9 simulations on the Fig. 4.2 setting), plus one at the new estimate (the guard).

1. One linearization on the nominal record of each operation: the rows of
   ``FluxLinkageModel.flux_linkage_rows`` (one compiled call, ``sim.batch.simulate_rows``) against
   the same vectors through ``FluxLinkageModel.flux_linkage`` one at a time (``sim.simulate`` each,
   the path the search took before), alternated ``--reps`` times in this process with one numba
   thread; medians, their ratio, and whether the numbers are identical.
2. ``--against REV``: the study task (``thesis.coil_learning.coil_task``, search ``adaptive``,
   σ_p = 1e-2) for ``--runs`` × ``--commutations`` in this code and in git revision REV (its
   ``src`` exported to a temporary directory, run in a child process), alternated: cpu medians,
   their ratio (today's code path in the same run) and the identity of every cost.
"""

import argparse
import json
import os
import subprocess
import sys
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # as in the worker processes of a study

import numpy as np  # noqa: E402

_CHILD = r"""
import json, sys, time
import numpy as np
from softlanding.thesis.coil_learning import coil_task
from softlanding.thesis.chapter4 import current_setup
runs, J, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
kw = dict(setup=current_setup(), search="adaptive", cost="contact", sigma_p=1e-2)
coil_task([0], [[0, 0]], commutations=2, **kw)  # compiled and loaded before the clock starts
idx = list(range(runs)); seeds = [[0, r] for r in idx]
c0 = time.process_time()
res = coil_task(idx, seeds, commutations=J, **kw)
cpu = time.process_time() - c0
np.savez(out, making=res["making_cost"], breaking=res["breaking_cost"])
print(json.dumps({"cpu": cpu}))
"""


def linearization(reps):
    from softlanding.control.r2r import generate_input
    from softlanding.control.search.adaptive import FluxLinkageModel
    from softlanding.thesis.chapter4 import current_setup, make_parametrizations, nominal_actuator

    setup = current_setup()
    params = make_parametrizations(setup)
    a = nominal_actuator(setup["actuator"])
    print("1. one linearization (base + central differences), one numba thread:")
    for op in ("making", "breaking"):
        m = FluxLinkageModel(a, params[op])
        fit = np.zeros(m.n_fitted)
        shifts = [fit]
        for q in range(m.n_fitted):
            for s in (1e-3, -1e-3):
                x = fit.copy()
                x[q] += s
                shifts.append(x)
        F = np.array(shifts)
        inp = generate_input(params[op], fit[list(m.decision)])
        t = np.arange(0.0, inp.t_end, 1e-5)
        m.flux_linkage_rows(F, inp, t)  # compiled before the clock starts
        times = {"rows": [], "one at a time": []}
        for _ in range(reps):
            c0 = time.process_time()
            rows, _ = m.flux_linkage_rows(F, inp, t)
            times["rows"].append(time.process_time() - c0)
            c0 = time.process_time()
            single = np.array([m.flux_linkage(x, inp, t) for x in F])
            times["one at a time"].append(time.process_time() - c0)
        med = {k: float(np.median(v)) for k, v in times.items()}
        print(
            f"  {op:9s} {len(F)} simulations of {inp.t_end * 1e3:.1f} ms, {t.size} samples: rows {med['rows'] * 1e3:.1f} ms, "
            f"one at a time {med['one at a time'] * 1e3:.1f} ms, ratio {med['one at a time'] / med['rows']:.2f}x; "
            f"identical: {np.array_equal(rows, single)}"
        )


def study(runs, commutations, reps, against):
    sys.path.insert(0, os.path.dirname(__file__))
    from bench_r2r import export_revision

    src_rev = export_revision(against)
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src")
    paths = {"this code": os.path.abspath(here), against: src_rev}
    print(f"2. coil_task(search='adaptive'), {runs} runs x {commutations} commutations, alternated {reps} times:")
    cpus, costs = {k: [] for k in paths}, {}
    for r in range(reps):
        for name, src in paths.items():
            out = os.path.join(os.path.dirname(src_rev), f"costs-{r}-{'a' if name == against else 'b'}.npz")
            p = subprocess.run(
                [sys.executable, "-c", _CHILD, str(runs), str(commutations), out],
                capture_output=True,
                text=True,
                env={**os.environ, "PYTHONPATH": src},
                check=True,
            )
            cpu = json.loads(p.stdout.strip().splitlines()[-1])["cpu"]
            cpus[name].append(cpu)
            with np.load(out) as z:
                costs[name] = (z["making"], z["breaking"])
            ops = 2 * runs * commutations
            print(f"  rep {r}  {name:10s} cpu {cpu:7.2f} s  ({1e3 * cpu / ops:.1f} cpu-ms per operation)")
    med = {k: float(np.median(v)) for k, v in cpus.items()}
    same = all(np.array_equal(a, b) for a, b in zip(costs["this code"], costs[against]))
    print(
        f"  median cpu: this code {med['this code']:.2f} s, {against} {med[against]:.2f} s; "
        f"ratio {against} / this code {med[against] / med['this code']:.2f}x; every cost identical: {same}"
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--commutations", type=int, default=40)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--against", metavar="REV", help="also time the study task of git revision REV")
    args = ap.parse_args()
    t0 = time.perf_counter()
    linearization(args.reps)
    if args.against:
        study(args.runs, args.commutations, args.reps, args.against)
    print(f"wall {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
