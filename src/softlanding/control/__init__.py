"""Controllers for soft landing: cycle-to-cycle learning and feedback.

* :mod:`~softlanding.control.r2r` - the run-to-run loop of Chapter 4: a plant (simulated, or an
  external program driving a real device), the input parametrizations and the loop;
* :mod:`~softlanding.control.search` - the derivative-free searches the loop runs (Bayesian
  optimization, Nelder-Mead, pattern search, and a baseline);
* :mod:`~softlanding.control.session` - live run-to-run sessions stored in SQLite, resumable;
* :mod:`~softlanding.control.flatness` and :mod:`~softlanding.control.reduction` - the
  flatness-based current parametrization of Section 4.3 and its dimension reduction;
* :mod:`~softlanding.control.feedforward` - the RAM-JA flatness feedforward of Chapter 6;
* :mod:`~softlanding.control.sliding_mode` - the model-free sliding-mode position controller of
  Chapter 5 (sampled-data closed loop, convergence bound (5.38), Monte Carlo worst case);
* :mod:`~softlanding.control.sensorless` - that controller on a real-time EKF estimate from coil
  voltage and current (beyond the thesis);
* :mod:`~softlanding.control.search.adaptive` - model-adaptive run-to-run control: the feedforward's
  model parameters fitted to the records the plant returns (beyond the thesis).
"""

from .search.adaptive import FluxLinkageModel, ModelAdaptiveSearch
from .feedforward import RamJaFeedforward
from .flatness import (
    THETA_NAMES,
    CurrentParametrization,
    FlatnessReport,
    FlatnessWarning,
    MotionReference,
    flatness_current,
    flatness_current_theta,
    theta_bounds,
    theta_nominal,
)
from .r2r import (
    BangBangParametrization,
    CommutationInput,
    Evaluation,
    ExternalPlant,
    Plant,
    PlantError,
    R2RLoop,
    SimulatedPlant,
    audio_cost,
    evaluate_lockstep,
    record_evaluation,
    run_lockstep,
    running_average,
)
from .reduction import Observability, ReductionResult, observability, reduce_dimension
from .search import SEARCHES, Search, SearchError, make_search
from .session import Session, SessionError
from .sensorless import Measurement, SensorlessResult, sensorless_batch, simulate_sensorless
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
    "FluxLinkageModel",
    "ModelAdaptiveSearch",
    "record_evaluation",
    "Measurement",
    "SensorlessResult",
    "sensorless_batch",
    "simulate_sensorless",
    "BangBangParametrization",
    "CommutationInput",
    "CurrentParametrization",
    "Evaluation",
    "ExternalPlant",
    "FlatnessReport",
    "FlatnessWarning",
    "MotionReference",
    "Observability",
    "Plant",
    "PlantError",
    "R2RLoop",
    "RamJaFeedforward",
    "ReductionResult",
    "SEARCHES",
    "Search",
    "SearchError",
    "Session",
    "SessionError",
    "SimulatedPlant",
    "THETA_NAMES",
    "audio_cost",
    "flatness_current",
    "flatness_current_theta",
    "observability",
    "reduce_dimension",
    "running_average",
    "run_lockstep",
    "evaluate_lockstep",
    "make_search",
    "theta_bounds",
    "theta_nominal",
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
