"""
Probability-based against energy-optimal trajectories
======================================================

The optimal soft-landing trajectories of Chapter 3: the energy-optimal solution (EOS) lands the
nominal valve exactly, the probability-based solution (POS) minimizes the expected contact velocity
under an uncertain contact position (σ_z = 20 µm), so it approaches the stop slowly over the whole
band where the contact may be. Both are solved by Pontryagin's principle (``solve_bvp``).
"""

from softlanding.plotting import plot_eos_pos
from softlanding.thesis import chapter3

valve = chapter3.chapter3_actuator()
trajectories = {
    op: {m: chapter3.optimal_trajectory(valve, op, m) for m in ("eos", "pos")} for op in ("making", "breaking")
}
for op, by_method in trajectories.items():
    for method, traj in by_method.items():
        print(f"{op:8s} {method.upper()}: E[|v_c|] = {traj.expected_contact_velocity:.4f} m/s")

fig = plot_eos_pos(trajectories)
