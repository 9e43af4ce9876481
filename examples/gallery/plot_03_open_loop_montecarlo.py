"""
Open-loop Monte Carlo: how the optimal signals land perturbed valves
====================================================================

The full-cycle POS and EOS voltage signals are applied, open loop, to valves whose parameters are
drawn around the nominal ones (relative spread σ_p, (3.64)-(3.67)). The histograms show the
equivalent contact velocity (3.68) of the making operation; the thesis uses 10 000 runs per case,
this example 200 (``softlanding montecarlo open-loop --runs 10000`` runs the full size).
"""

from softlanding.plotting import plot_open_loop_histograms
from softlanding.thesis import chapter3

cases = [
    chapter3.open_loop_study(method, "voltage", 0.0, n_runs=200, seed=0, progress=False) for method in ("eos", "pos")
]
for case in cases:
    summary = case["summary"]["making"]
    print(case["settings"]["method"].upper(), {k: v for k, v in summary.items() if "velocity" in k or "bounce" in k})

fig = plot_open_loop_histograms(cases, "making")
