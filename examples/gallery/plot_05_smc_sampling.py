"""
Sliding-mode control: how fast must the controller sample?
==========================================================

The strictly switching sliding-mode controller of Chapter 5 tracks a quintic position reference
(τ_mov = 4 ms) with ±50 V. Sampled too slowly, the switching law cannot hold the sliding surface
and the contact velocities grow toward those of the uncontrolled valve (Fig. 5.3). The thesis
sweeps many sampling periods; this example three (``softlanding smc sweep`` runs them all).
"""

from softlanding.plotting import plot_sampling_sweep
from softlanding.thesis import chapter5

sweep = chapter5.sampling_rate_sweep(sample_periods=(1e-6, 5e-6, 2e-5))
for line in chapter5.format_sweep_table(sweep):
    print(line)

fig = plot_sampling_sweep(sweep)
