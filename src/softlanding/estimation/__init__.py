"""Position estimation for reluctance actuators (Chapter 6): EKF and extended RTS smoother.

* :class:`EstimatorModel` - the reduced discrete model (6.1)-(6.17) with the Table 6.2
  parameters; :func:`perturbation_draws` for (6.44)-(6.49).
* :class:`MeasurementRecord`, :func:`read_record_csv` - validated voltage/current/contact records.
* :class:`ProcessNoise`, :func:`estimate` - the estimators EKF, ERTSS, ERTSS\\e_ι, ERTSS\\e_F;
  Q for the whole record or one per operation (:func:`operation_index`).
* :func:`fit_core_reluctance` - R_c0# and λ_sat of (6.40) fitted to a reference record;
  :func:`fit_core_to_record`, :func:`estimator_model_for_record` - the same fit on a measured record alone.

The compiled kernels are in :mod:`softlanding.estimation.kernels`; the model functions and
Jacobians are generated with sympy by :mod:`softlanding.estimation._model_sym`.
"""

from .filters import (
    ESTIMATORS,
    EstimationResult,
    OPERATION_KINDS,
    MeasurementRecord,
    ProcessNoise,
    estimate,
    operation_index,
    process_noise_matrix,
    process_noise_schedule,
    read_record_csv,
    smoothing_intervals,
)
from .fit import CoreFit, estimator_model_for_record, fit_core_reluctance, fit_core_to_record, plot_core_fit
from .model import PERTURBED_PARAMETERS, EstimatorModel, perturbation_draws

__all__ = [
    "ESTIMATORS",
    "EstimatorModel",
    "EstimationResult",
    "MeasurementRecord",
    "OPERATION_KINDS",
    "ProcessNoise",
    "CoreFit",
    "PERTURBED_PARAMETERS",
    "estimate",
    "fit_core_reluctance",
    "fit_core_to_record",
    "estimator_model_for_record",
    "plot_core_fit",
    "operation_index",
    "perturbation_draws",
    "process_noise_matrix",
    "process_noise_schedule",
    "read_record_csv",
    "smoothing_intervals",
]
