"""Gap-reluctance fit (2.94)-(2.97): θ = (R_g0, R_g0', k1, k2) of (2.30)/(2.32) to a table of R_g and
R_g' against position (FEM in the thesis, Table 2.3; here also :func:`.synthetic.generate_gap_table`).

    min_θ NRMSE_{R_g}² + NRMSE_{R_g'}²,  NRMSE_x = sqrt(Σ (x_sim − x_exp)² / Σ x_exp²)   (2.95)-(2.96)

solved with scipy ``least_squares`` on log-parameters, bounded so that the denominator
1 + k1 z ln(k2/z) stays positive (k2 > max z), from several starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.reluctance import gap_reluctance_all_array
from . import IdentificationError
from .synthetic import GapTable

NAMES = ("R_g0", "dR_g0", "k1", "k2")
#: how far [ln units] below its start a log-parameter may fall before it counts as on the domain's
#: edge (-> 0): a factor e^12 = 1.6e5, far beyond the spread of any start (sigma 1.5 in ln k1)
DOMAIN_EDGE = 12.0
UNITS = {"R_g0": "1/H", "dR_g0": "1/(H m)", "k1": "1/m", "k2": "m"}


def gap_model(z, R_g0, dR_g0, k1, k2):
    """(R_g, R_g') of (2.30), (2.32) on an array of positions, with the limits (2.33) at z ≤ 0."""
    R, dR, _ = gap_reluctance_all_array(z, R_g0, dR_g0, k1, k2)
    return R, dR


@dataclass
class GapFit:
    """A fit of the gap reluctance (2.30), (2.32) to a table of R_g and R_g' against position.

    ``parameters`` holds the fitted values (R_g0, R_g0', k1, k2) and ``std`` their standard
    deviations; ``nrmse_reluctance`` and ``nrmse_derivative`` the normalized RMS errors of the fit;
    ``converged`` and ``message`` the solver's verdict; ``at_bounds`` the parameters that ended on
    the edge of their domain (the table's shape does not determine them; such a fit is not
    converged).
    """

    parameters: dict
    nrmse_reluctance: float
    nrmse_derivative: float
    std: dict
    converged: bool
    message: str
    # parameters that ended on the edge of their domain (R_g0, R_g0', k1 -> 0, k2 -> max z): the table's
    # shape does not determine them; such a fit is not converged
    at_bounds: list = None

    def __post_init__(self):
        if self.at_bounds is None:
            self.at_bounds = []

    def evaluate(self, z):
        """(R_g, R_g') of the fitted (2.30), (2.32) at positions ``z`` [m] ([1/H], [1/(H m)])."""
        return gap_model(z, **self.parameters)

    def as_dict(self):
        return {
            "parameters": {k: {"value": v, "unit": UNITS[k], "std": self.std[k]} for k, v in self.parameters.items()},
            "NRMSE_reluctance": self.nrmse_reluctance,
            "NRMSE_derivative": self.nrmse_derivative,
            "converged": self.converged,
            "at_bounds": list(self.at_bounds),
            "message": self.message,
        }


def fit_gap(table: GapTable, *, n_starts: int = 6, seed: int = 0) -> GapFit:
    """Fit (2.30) to a gap table, (2.94)-(2.97). Raises :class:`IdentificationError` if no start converges."""
    from scipy.optimize import least_squares

    table.validate()
    z, R, dR = table.position, table.reluctance, table.derivative
    nR, ndR = float(np.sqrt(np.sum(R**2))), float(np.sqrt(np.sum(dR**2)))
    zmax = float(z.max())

    def fun(x):
        if np.any(x > 700.0):  # exp would overflow: far outside any gap
            return np.full(2 * z.size, 1e3)
        Rg0, dRg0, k1, k2 = np.exp(x[:3]).tolist() + [zmax * (1.0 + math.exp(x[3]))]
        with np.errstate(all="ignore"):
            Rs, dRs = gap_model(z, Rg0, dRg0, k1, k2)
        if not (np.all(np.isfinite(Rs)) and np.all(np.isfinite(dRs))):
            return np.full(2 * z.size, 1e3)
        return np.concatenate([(Rs - R) / nR, (dRs - dR) / ndR])

    # start: linear fit of the first points for R_g0 and R_g0'
    slope = float(np.polyfit(z[:3], R[:3], 1)[0]) if z.size >= 3 else float(dR[0])
    Rg0_0 = max(float(R[0] - slope * z[0]), 1e-3 * float(R.min()))
    rng = np.random.default_rng(seed)
    best = None
    for k in range(n_starts):
        x0 = np.array([math.log(Rg0_0), math.log(max(float(dR[0]), 1.0)), math.log(1000.0), math.log(9.0)])
        if k:
            x0 = x0 + rng.normal(0, [0.3, 0.3, 1.5, 1.5])
        try:
            with np.errstate(over="ignore"):  # a start far off squares residuals beyond 1e154
                res = least_squares(
                    fun, x0, method="trf", x_scale="jac", max_nfev=2000, xtol=1e-14, ftol=1e-14, gtol=1e-14
                )
        except Exception:  # noqa: BLE001 - try the next start
            continue
        if res.status > 0 and (best is None or res.cost < best.cost):
            best = res
    if best is None:
        raise IdentificationError("gap fit did not converge from any start; check the table (units, sign of R_g')")
    x = best.x
    vals = dict(zip(NAMES, np.exp(x[:3]).tolist() + [zmax * (1.0 + math.exp(x[3]))]))
    # on the edge of the domain: a log-parameter more than DOMAIN_EDGE below its first start (a factor
    # 1.6e5), or k2 within 1e-5 max z of max z (x[3] < ln 1e-5)
    start = np.array([math.log(Rg0_0), math.log(max(float(dR[0]), 1.0)), math.log(1000.0)])
    at_bounds = [n for n, xi, x0 in zip(NAMES[:3], x[:3], start) if xi < x0 - DOMAIN_EDGE]
    if x[3] < math.log(1e-5):
        at_bounds.append("k2")
    r = best.fun
    J = best.jac
    s2 = float(r @ r) / max(r.size - 4, 1)
    try:
        cx = np.sqrt(np.diag(s2 * np.linalg.inv(J.T @ J)))
    except np.linalg.LinAlgError:
        cx = np.full(4, np.inf)
    std = {
        "R_g0": vals["R_g0"] * cx[0],
        "dR_g0": vals["dR_g0"] * cx[1],
        "k1": vals["k1"] * cx[2],
        "k2": (vals["k2"] - zmax) * cx[3],
    }
    Rs, dRs = gap_model(z, **vals)
    e1 = float(np.sqrt(np.sum((Rs - R) ** 2) / np.sum(R**2)))
    e2 = float(np.sqrt(np.sum((dRs - dR) ** 2) / np.sum(dR**2)))
    undetermined = [k for k, v in std.items() if not math.isfinite(v)]
    converged = not at_bounds and not undetermined
    message = str(best.message)
    if at_bounds:
        message += (
            f"; parameter(s) {', '.join(at_bounds)} ended on the edge of their domain (R_g0, R_g0', k1 -> 0, "
            "k2 -> max z): the table's shape does not follow (2.30); check the table (units, sign, ripple)"
        )
    if undetermined:
        message += f"; no standard deviation for {', '.join(undetermined)} (the fit does not determine them)"
    return GapFit(
        {k: float(v) for k, v in vals.items()},
        e1,
        e2,
        {k: float(v) for k, v in std.items()},
        converged,
        message,
        at_bounds,
    )
