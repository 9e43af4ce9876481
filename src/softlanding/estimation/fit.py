"""Fit of the core constants R_c0# and λ_sat of (6.40) to a record (Section 6.4.2).

The reference model RAM-JA has no core reluctance, so the two constants of the estimator's core
term are fitted to data: least squares of the current residual

    ι_k − (R_g#(z#_k) + R_c#(λ_k)) λ_k,   R_c#(λ) = R_c0# / (1 − |λ|/λ_sat)  (6.40), (2.37),

i.e. of the output function h# (6.2) with e_ι = 0, over samples with known position z# and flux
linkage λ. R_c0# enters linearly: for a given λ_sat it is solved in closed form, and λ_sat is found
by a bounded scalar search (λ_sat must exceed max |λ|); the result is polished by
:func:`scipy.optimize.least_squares` on both.

* :func:`fit_core_reluctance` - on given z#, λ, ι (e.g. a simulated reference with its true
  position and flux, as the thesis' Table 6.2);
* :func:`fit_core_to_record` - on a :class:`~softlanding.records.Record`
  alone: λ from the record's voltage and current by the flux-linkage balance (6.13), z# from its
  position column if it has one, else from the contact state on the rest samples (z# = 0 on the
  lower stop, 1 on the upper stop);
* :func:`estimator_model_for_record` - an actuator's :class:`EstimatorModel` with the core constants
  fitted to a record (what ``softlanding estimate run`` uses for a RAM-JA-only actuator).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..model.saturation import core_mmf_fk_array, core_reluctance_fk_array
from .model import EstimatorModel


@dataclass(frozen=True)
class EstimatorCoreFit:
    """Fitted R_c0# [1/H] and λ_sat [Wb] of (6.40) with the current residual statistics [A].

    The two core constants of the estimator model (Section 6.4.2), fitted algebraically to sampled
    position, flux linkage and current. (6.40) is the Fröhlich-Kennelly law (2.37) in the scaled
    variables, R_c0# = R_c0/N² and λ_sat = N φ_sat. Not to be confused with
    :class:`softlanding.identification.CoreFit`, a hysteresis-core model (RAM-FK, RAM-JA, RAM-GP)
    fitted by simulation to a fixed-armature voltage/current record (Section 2.5.2).
    """

    R_c0: float
    lambda_sat: float
    rms_residual: float
    max_residual: float
    n_samples: int

    def apply(self, model):
        """``model`` with the fitted core constants."""
        return dataclasses.replace(model, R_c0=self.R_c0, lambda_sat=self.lambda_sat)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def _check(name, x):
    x = np.asarray(x, dtype=float).ravel()
    if not np.all(np.isfinite(x)):
        raise ParameterError(f"fit_core_reluctance: {name} contains non-finite values")
    return x


def fit_core_reluctance(model, z_norm, flux_linkage, current, mask=None) -> EstimatorCoreFit:
    """Least-squares fit of R_c0# and λ_sat (6.40) to reference samples (module docstring).

    Parameters
    ----------
    model : EstimatorModel
        Supplies the scaled gap reluctance R_g# (its own core constants are ignored).
    z_norm, flux_linkage, current : array_like
        Reference normalized position z# (6.1), flux linkage λ = N φ [Wb] and coil current [A].
    mask : array_like of bool, optional
        Samples to use (default all).
    """
    from scipy.optimize import least_squares, minimize_scalar

    zs, lam, cur = _check("z_norm", z_norm), _check("flux_linkage", flux_linkage), _check("current", current)
    if not (zs.shape == lam.shape == cur.shape):
        raise ParameterError("fit_core_reluctance: z_norm, flux_linkage and current must have the same length")
    if mask is not None:
        m = np.asarray(mask, dtype=bool).ravel()
        zs, lam, cur = zs[m], lam[m], cur[m]
    if zs.size < 3 or np.ptp(np.abs(lam)) <= 0.0:
        raise ParameterError("fit_core_reluctance: needs at least 3 samples with varying flux linkage")
    y = cur - model.gap_reluctance(zs) * lam  # current that the core term must carry
    lam_max = float(np.max(np.abs(lam)))

    def rc0_for(ls):
        basis = core_mmf_fk_array(lam, 1.0, ls)  # F_c#/R_c0# = λ / (1 − |λ|/λ_sat)
        return float(basis @ y / (basis @ basis)), basis

    def sse(log_ratio):
        ls = lam_max * (1.0 + np.exp(log_ratio))
        rc0, basis = rc0_for(ls)
        r = rc0 * basis - y
        return float(r @ r)

    best = minimize_scalar(sse, bounds=(-12.0, 6.0), method="bounded", options={"xatol": 1e-10})
    ls0 = lam_max * (1.0 + np.exp(best.x))
    rc00, _ = rc0_for(ls0)

    def resid(p):
        return core_reluctance_fk_array(lam, p[0], p[1]) * lam - y

    sol = least_squares(
        resid,
        [rc00, ls0],
        bounds=([-np.inf, lam_max * (1 + 1e-9)], [np.inf, np.inf]),
        x_scale=[max(abs(rc00), 1e-12), ls0],
        xtol=1e-14,
        ftol=1e-14,
        gtol=1e-14,
    )
    rc0, ls = (float(v) for v in sol.x)
    if rc0 < 0.0:
        raise ParameterError(
            f"fit_core_reluctance: the fitted R_c0# = {rc0:g} 1/H is negative; the record does not "
            "show a saturating core (check the gap parameters and the current units)"
        )
    r = resid(sol.x)
    return EstimatorCoreFit(
        R_c0=rc0,
        lambda_sat=ls,
        rms_residual=float(np.sqrt(np.mean(r**2))),
        max_residual=float(np.max(np.abs(r))),
        n_samples=int(zs.size),
    )


def record_flux_linkage(record, R: float) -> np.ndarray:
    """Flux linkage λ_k [Wb] of a record by the balance (6.13) with the measured current.

    λ_k = λ_{k−1} + T_s (v_coil,k − R ι_{k−1}) (the corrected sign of docs/thesis-corrections.md#c-6-13-flux-sign, the transition the estimator uses)
    from λ_0 = 0, a de-energized start as (6.51). ``R`` is the coil resistance [Ω].
    """
    v = np.asarray(record.voltage, dtype=float)
    i = np.asarray(record.current, dtype=float)
    lam = np.zeros(v.size)
    lam[1:] = np.cumsum(record.sample_period * (v[1:] - R * i[:-1]))
    return lam


def fit_core_to_record(model, record) -> EstimatorCoreFit:
    """R_c0# and λ_sat of (6.40) fitted to a record alone (module docstring).

    λ comes from :func:`record_flux_linkage` with the model's coil resistance. The samples used are
    those with a known position: all of them if the record has a ``position`` column (a calibration
    record; z# = (z − z_min)/l_z, (6.1)), else the rest samples, where the contact state fixes it
    (q = 1: z# = 0, q = 3: z# = 1, (6.9)).

    Parameters
    ----------
    model : EstimatorModel
        Supplies R and the scaled gap reluctance R_g# (its own core constants are ignored).
    record : softlanding.records.Record
        Voltage, current and contact state, optionally the position.
    """
    lam = record_flux_linkage(record, model.R)
    current = np.asarray(record.current, dtype=float)
    if record.position is not None:
        zs = (np.asarray(record.position, dtype=float) - model.z_min) / model.travel
        return fit_core_reluctance(model, zs, lam, current)
    q = np.asarray(record.contact)
    rest = q != 2
    if np.count_nonzero(rest) < 3:
        raise ParameterError(
            "fit_core_to_record: the record has no position column and fewer than 3 samples at rest "
            "on a stop (contact 1 or 3), where the position is known"
        )
    zs = np.where(q == 1, 0.0, 1.0)
    return fit_core_reluctance(model, zs[rest], lam[rest], current[rest])


def estimator_model_for_record(actuator, record):
    """``(EstimatorModel, EstimatorCoreFit)`` of ``actuator`` with R_c0#, λ_sat fitted to ``record``.

    The maps (6.4), (6.39) and Table 2.1(a) of :meth:`EstimatorModel.from_actuator` for the
    mechanics and the gap; the core constants from :func:`fit_core_to_record`.
    """
    lam_max = float(np.max(np.abs(record_flux_linkage(record, actuator.R))))
    placeholder = EstimatorModel.from_actuator(actuator, R_c0=1.0, lambda_sat=10.0 * lam_max if lam_max > 0 else 1.0)
    fit = fit_core_to_record(placeholder, record)
    return fit.apply(placeholder), fit
