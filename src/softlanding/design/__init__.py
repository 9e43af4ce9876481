"""Design of reference trajectories for soft landing (Chapter 5 and, later, Chapter 3)."""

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
    "Operation",
    "PiecewiseQuinticTrajectory",
    "ReferenceTrajectory",
    "TabulatedTrajectory",
    "quintic_coefficients",
    "quintic_cycle",
    "quintic_motion",
]
