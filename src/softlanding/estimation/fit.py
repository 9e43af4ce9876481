"""Fit of the core constants R_c0# and λ_sat of (6.40) to a reference record (Section 6.4.2).

The reference model RAM-JA has no core reluctance, so the two constants of the estimator's core
term are fitted to the reference simulation: least squares of the current residual

    ι_ref,k − (R_g#(z#_ref,k) + R_c0# / (1 − |λ_ref,k|/λ_sat)) λ_ref,k,

i.e. of the output function h# (6.2) with e_ι = 0 evaluated on the reference position and flux
linkage, over the samples of the record (all by default). R_c0# enters linearly: for a given
λ_sat it is solved in closed form, and λ_sat is found by a bounded scalar search (λ_sat must exceed
max |λ_ref|); the result is polished by :func:`scipy.optimize.least_squares` on both.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError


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
    y = cur - model.gap_reluctance(zs) * lam   # current that the core term must carry
    lam_max = float(np.max(np.abs(lam)))

    def rc0_for(ls):
        basis = lam / (1.0 - np.abs(lam) / ls)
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
        return p[0] / (1.0 - np.abs(lam) / p[1]) * lam - y

    sol = least_squares(resid, [rc00, ls0], bounds=([-np.inf, lam_max * (1 + 1e-9)], [np.inf, np.inf]),
                        x_scale=[max(abs(rc00), 1e-12), ls0], xtol=1e-14, ftol=1e-14, gtol=1e-14)
    rc0, ls = (float(v) for v in sol.x)
    if rc0 < 0.0:
        raise ParameterError(f"fit_core_reluctance: the fitted R_c0# = {rc0:g} 1/H is negative; the record does not "
                             "show a saturating core (check the gap parameters and the current units)")
    r = resid(sol.x)
    return EstimatorCoreFit(R_c0=rc0, lambda_sat=ls, rms_residual=float(np.sqrt(np.mean(r ** 2))),
                   max_residual=float(np.max(np.abs(r))), n_samples=int(zs.size))
