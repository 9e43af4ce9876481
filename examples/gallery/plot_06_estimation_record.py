"""
Position and velocity estimated from a record
=============================================

The extended Rauch-Tung-Striebel smoother of Chapter 6 estimates position and velocity, with their
standard deviations, from the coil voltage and current and the contact signal alone. The record
here is the RAM-JA reference cycle of Section 6.4.1 with measurement noise on the current; its
position column (the truth) is drawn for comparison, and the core constants (6.40) of the estimation
model are fitted to the record itself, as ``softlanding estimate run`` does for a measured one.
"""

import softlanding as sl
from softlanding.estimation import ProcessNoise, estimate, estimator_model_for_record
from softlanding.plotting import plot_estimate
from softlanding.thesis import chapter6

record = chapter6.reference_cycle().record(rng=0)
valve = sl.preset("thesis-table-6.1")
model, fit = estimator_model_for_record(valve, record)
result = estimate(record, model, estimator="ertss", Q=ProcessNoise(7.4e-9, 5.2e-5, 2.7e-9))
for d in result.nrmse():
    print(f"{d['operation']:8s} NRMSE position {d['nrmse_position']:.4f}, velocity {d['nrmse_velocity']:.4f}")

fig = plot_estimate(result, title="ERTSS on the Chapter 6 reference record")
