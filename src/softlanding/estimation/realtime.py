"""The EKF of Chapter 6 as a real-time estimator: its arguments for a compiled sampled-data loop.

:class:`RealTimeEstimator` holds what the filter inside a loop needs - the reduced model
(:class:`~softlanding.estimation.EstimatorModel`), the process noise Q of each operation (6.20),
the measurement noise R (6.50) and the initial state (6.51) - and packs it for the compiled step
:func:`softlanding.estimation.kernels.ekf_step` (:meth:`RealTimeEstimator.compiled_arguments`), which
the sensorless loop (:func:`softlanding.control.sensorless.simulate_sensorless`) calls once per sample.

R of a quantized measurement: the probe noise variance plus the quantization variance Δ²/12 of a
uniform rounding error (Δ the ADC step), R = σ_ι² + Δ²/12.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .filters import OPERATION_KINDS, LANDING_CONVENTIONS, process_noise_matrix
from .model import EstimatorModel

__all__ = ["RealTimeEstimator", "eddy_packed", "measurement_variance"]


def measurement_variance(sigma_current: float, adc_step: float = 0.0) -> float:
    """R = σ_ι² + Δ²/12 [A²] of a current with white noise σ_ι [A] read by an ADC of step Δ [A], (6.50)."""
    for name, v in (("sigma_current", sigma_current), ("adc_step", adc_step)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ParameterError(f"{name} = {v!r} A must be a non-negative finite number")
    r = float(sigma_current) ** 2 + float(adc_step) ** 2 / 12.0
    if not r > 0:
        raise ParameterError(
            "R (measurement noise covariance) must be positive: give sigma_current > 0 or an adc_step > 0"
        )
    return r


@dataclass(frozen=True)
class RealTimeEstimator:
    """The forward EKF of Section 6.3.1 for a sampled-data loop.

    Parameters
    ----------
    model : EstimatorModel
        The estimator's model of the valve (possibly off by Δε, :meth:`EstimatorModel.perturbed`).
    Q : ProcessNoise, three variances, (5, 5) array, or dict {"making": ..., "breaking": ...}
        Process noise (6.20), one per operation or one for both.
    r_current : float
        R of (6.50) [A²] (:func:`measurement_variance`).
    landing : {"motion", "reset"}
        Landing-step convention (:mod:`softlanding.estimation.kernels`).
    eddy_gain : float
        g = k_eddy/N² of the valve (its eddy-current constant (2.15) over the squared turns; 0: none).
        The model (6.2), (6.13) has no eddy-current term; with g > 0 the loop gives the filter
        the current h = (1 + κ) ι − g u and the voltage u/(1 + κ), κ = R g, and the filter uses the
        resistance R/(1 + κ) and R (6.50) times (1 + κ)²: the exact form of (2.15), (2.1) in the
        model's terms (:mod:`softlanding.control._sensorless_loop`).
    """

    model: EstimatorModel
    Q: object
    r_current: float
    landing: str = "motion"
    eddy_gain: float = 0.0

    def __post_init__(self):
        if not isinstance(self.model, EstimatorModel):
            raise ParameterError("RealTimeEstimator: model must be an EstimatorModel")
        if not (isinstance(self.r_current, (int, float)) and math.isfinite(self.r_current) and self.r_current > 0):
            raise ParameterError(f"R (measurement noise covariance) = {self.r_current!r} A^2 must be positive")
        if self.landing not in LANDING_CONVENTIONS:
            raise ParameterError(f"landing = {self.landing!r}: use 'motion' or 'reset'")
        if not (isinstance(self.eddy_gain, (int, float)) and math.isfinite(self.eddy_gain) and self.eddy_gain >= 0):
            raise ParameterError(f"eddy_gain = {self.eddy_gain!r}: give k_eddy/N^2 >= 0 (0: no eddy currents)")
        self.process_noise()  # validate

    def process_noise(self) -> np.ndarray:
        """(2, 5, 5): Q of the making and of the breaking operation."""
        Q = self.Q if isinstance(self.Q, dict) else {k: self.Q for k in OPERATION_KINDS}
        missing = [k for k in OPERATION_KINDS if k not in Q]
        if missing or set(Q) - set(OPERATION_KINDS):
            raise ParameterError(f"Q: give one process noise or exactly the keys {list(OPERATION_KINDS)}")
        return np.ascontiguousarray([process_noise_matrix(Q[k], "ekf") for k in OPERATION_KINDS])

    @property
    def eddy_kappa(self) -> float:
        """κ = R g of the eddy-current compensation."""
        return float(self.model.R * self.eddy_gain)

    def packed(self, sample_period: float) -> np.ndarray:
        """The packed model for the filter (its R divided by 1 + κ)."""
        return eddy_packed(self.model.pack(sample_period), self.eddy_gain)

    def compiled_arguments(self, sample_period: float):
        """(packed model, Qs (2, 5, 5), R, landing code, x̂_0 (6.51), P_0 = 0, g, κ) for the compiled loop."""
        from . import kernels as Kn

        code = Kn.LANDING_MOTION if self.landing == "motion" else Kn.LANDING_RESET
        k = self.eddy_kappa
        return (
            self.packed(sample_period),
            self.process_noise(),
            float(self.r_current) * (1.0 + k) ** 2,
            code,
            self.model.initial_state(),
            np.zeros((5, 5)),
            float(self.eddy_gain),
            k,
        )


def eddy_packed(P, eddy_gain: float) -> np.ndarray:
    """Packed model rows with R replaced by R/(1 + R g), g = ``eddy_gain`` (see :class:`RealTimeEstimator`)."""
    from .model import PACKED_NAMES

    P = np.array(P, dtype=float, copy=True)
    j = PACKED_NAMES.index("R")
    P[..., j] = P[..., j] / (1.0 + P[..., j] * float(eddy_gain))
    return P
