"""Design of reference trajectories for soft landing: optimal trajectories (Chapter 3) and
polynomial references (Chapter 5)."""

from .fullcycle import FullCycleSignal, full_cycle
from .optimal import (
    OptimalControlError,
    OptimalTrajectory,
    feasible_voltage_bounds,
    solve_optimal,
)
from .polynomial import (
    Operation,
    PiecewiseQuinticTrajectory,
    ReferenceTrajectory,
    TabulatedTrajectory,
    quintic_coefficients,
    quintic_cycle,
    quintic_motion,
)

__all__ = [
    "FullCycleSignal",
    "OptimalControlError",
    "OptimalTrajectory",
    "feasible_voltage_bounds",
    "full_cycle",
    "solve_optimal",
    "Operation",
    "PiecewiseQuinticTrajectory",
    "ReferenceTrajectory",
    "TabulatedTrajectory",
    "quintic_coefficients",
    "quintic_cycle",
    "quintic_motion",
]
