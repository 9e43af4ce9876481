"""Feedback controllers for soft landing.

* :mod:`~softlanding.control.sliding_mode` - the model-free sliding-mode position controller of
  Chapter 5 (sampled-data closed loop, convergence bound (5.38), Monte Carlo worst case).
"""

from .sliding_mode import (
    MONTE_CARLO_FIELDS,
    ClosedLoopResult,
    ConvergenceBound,
    SlidingModeController,
    acceleration_drift,
    convergence_bound,
    flux_drift,
    input_gain,
    monte_carlo_bound,
    motion_acceleration,
    passive_force_array,
    reference_flux,
    reference_magnetic_force,
    reference_signals,
    reference_voltage,
    simulate_closed_loop,
    simulate_closed_loop_reference,
    sliding_surface,
    switching_law,
)

__all__ = [
    "MONTE_CARLO_FIELDS",
    "ClosedLoopResult",
    "ConvergenceBound",
    "SlidingModeController",
    "acceleration_drift",
    "convergence_bound",
    "flux_drift",
    "input_gain",
    "monte_carlo_bound",
    "motion_acceleration",
    "passive_force_array",
    "reference_flux",
    "reference_magnetic_force",
    "reference_signals",
    "reference_voltage",
    "simulate_closed_loop",
    "simulate_closed_loop_reference",
    "sliding_surface",
    "switching_law",
]
