"""Hybrid-automaton simulation: compiled event-driven integrator, signals and results."""

from .layout import PreisachMemory
from .result import Contact, SimulationResult
from .signals import (
    Signal,
    constant,
    from_callable,
    piecewise_constant,
    piecewise_linear,
    pulses,
    read_signal_csv,
    sampled,
    write_signal_csv,
)
from .simulate import simulate, steady_state

__all__ = [
    "Contact",
    "PreisachMemory",
    "SimulationResult",
    "Signal",
    "constant",
    "from_callable",
    "piecewise_constant",
    "piecewise_linear",
    "pulses",
    "read_signal_csv",
    "sampled",
    "write_signal_csv",
    "simulate",
    "steady_state",
]
