"""Magnetic-core fit (2.98)-(2.100) for RAM-FK, RAM-JA and RAM-GP from voltage/current records.

The armature is held at a known position (z_min in the Section 2.5.2 protocol); the measured
voltage drives the model and the simulated flux φ and current ι are compared with the flux
estimated from the record (:mod:`.flux`) and the measured current by the weighted errors (2.100),

    wNRMSE_{x,|φ̇|} = sqrt( Σ |φ̇_exp| (x_sim − x_exp)² / Σ |φ̇_exp| x_exp² ),

the objective (2.99) being Σ_blocks (wNRMSE_φ² + wNRMSE_ι²) over the amplitude blocks of the record
(each amplitude weighs the same, as the thesis' average over its records). Fitted vectors:
RAM-FK (R_c0, φ_sat) — Table 2.4a; RAM-JA (M_sat, b, c, κ, α) — (2.98); RAM-GP (M_s, H_c, σ, M_rev,
H_rev) of :class:`~softlanding.model.preisach.PreisachParameters`.

Optimizer: scipy ``least_squares`` (trust-region reflective) on log-scaled bounded parameters
(c linear), multi-start from the given values plus log-uniform random starts. Uncertainty: the
Gauss-Newton covariance s² (JᵀJ)⁻¹ inflated by the integrated autocorrelation time of the residuals
(the flux estimate's errors are strongly correlated in time, so the naive covariance would be far
too optimistic); 95 % intervals are reported. A start that does not converge is discarded; if the best
fit did not converge or sits on a bound, :class:`~softlanding.identification.IdentificationError` is
raised (``strict=False`` returns the result flagged, with ``parameters`` = None).

Simulation input: by default the applied voltage is reconstructed as piecewise constant from the
record's plateaus (its median level, the step at the first sample of each plateau) — the probe
noise is not fed to the model — and the errors are evaluated every ``stride`` samples
(default: a 10 kHz grid), which keeps one evaluation of the objective at tens of milliseconds;
``input_mode="measured"`` uses the raw samples (zero-order hold) instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import SoftlandingError
from ..model.preisach import PreisachParameters
from ..records import Record
from ..sim import simulate
from ..sim.result import sample_trajectory
from ..sim.signals import piecewise_constant
from . import IdentificationError
from .flux import FluxEstimate, estimate_flux, plateaus

PARAMS = {
    "fk": ("R_c0", "phi_sat"),
    "ja": ("M_sat", "b", "c", "kappa", "alpha"),
    "gp": ("M_s", "H_c", "sigma", "M_rev", "H_rev", "alpha"),
}
UNITS = {
    "R_c0": "1/H",
    "phi_sat": "Wb",
    "M_sat": "A/m",
    "b": "T",
    "c": "-",
    "kappa": "A/m",
    "alpha": "-",
    "M_s": "A/m",
    "H_c": "A/m",
    "sigma": "A/m",
    "M_rev": "A/m",
    "H_rev": "A/m",
}
#: default (low, high) bounds of the fitted parameters, per model. RAM-GP's alpha is the mean-field
#: coupling α_mf of H_e = H + α_mf M (docs/ram-gp.md), limited by α_mf χ_e < 0.95, i.e. a few 1e-4 for a
#: valve core, far below RAM-JA's α.
BOUNDS = {
    "fk": {"R_c0": (1e4, 1e8), "phi_sat": (1e-6, 1e-4)},
    "ja": {"M_sat": (2e5, 3e6), "b": (1e-4, 5e-2), "c": (0.01, 0.99), "kappa": (10.0, 2e4), "alpha": (1e-5, 2e-2)},
    "gp": {
        "M_s": (1e5, 3e6),
        "H_c": (1.0, 5e3),
        "sigma": (1.0, 5e3),
        "M_rev": (1e3, 2e6),
        "H_rev": (10.0, 1e5),
        "alpha": (1e-7, 2e-3),
    },
}
LINEAR = {"c"}


@dataclass
class CoreFit:
    """Result of :func:`fit_core`: a hysteresis-core model (RAM-FK, RAM-JA, RAM-GP) fitted by
    simulation to a fixed-armature voltage/current record, Section 2.5.2, with uncertainties.

    (Not to be confused with :class:`softlanding.estimation.EstimatorCoreFit`, the two algebraic
    core constants of the estimator model (6.40) fitted to sampled flux linkage and current.)

    Attributes
    ----------
    model : str
    parameters : dict or None
        Fitted values (SI); None when the fit failed (see ``message``).
    ci95 : dict
        Name → (low, high) 95 % interval.
    std : dict
        Name → standard uncertainty (delta method).
    errors : dict
        ``wNRMSE_flux``/``wNRMSE_current`` (mean over blocks) and per block, (2.100).
    converged, at_bounds, message
        Optimizer status; ``at_bounds`` lists parameters on a bound.
    starts : list
        Objective and status of every start.
    """

    model: str
    parameters: dict | None
    ci95: dict
    std: dict
    errors: dict
    converged: bool
    at_bounds: list
    message: str
    cost: float
    starts: list = field(default_factory=list)
    last_iterate: dict = field(default_factory=dict)
    n_evaluations: int = 0
    inflation: float = 1.0
    flux_estimate: dict = field(default_factory=dict)

    def loop(self, record: Record, actuator, *, flux: FluxEstimate | None = None) -> dict:
        """The ι-φ curve of the fitted model on ``record`` (Fig. 2.9) beside the record's own.

        The model is simulated with the fitted parameters (the last iterate if the fit failed) on
        the record's evaluation grid (:class:`CoreProblem` with its default settings); ``flux`` is
        the record's flux estimate (estimated from the record if not given).

        Returns
        -------
        dict of ndarray
            ``record_current`` [A] and ``record_flux`` [Wb] of the record, ``model_current`` and
            ``model_flux`` of the fitted model, on the same samples.
        """
        prob = CoreProblem(record, actuator, self.model, flux=flux)
        phi, i = prob.simulate(self.parameters or self.last_iterate)
        return {"record_current": prob.i_exp, "record_flux": prob.phi_exp, "model_current": i, "model_flux": phi}

    def as_dict(self):
        out = {
            "model": self.model,
            "converged": self.converged,
            "at_bounds": self.at_bounds,
            "message": self.message,
            "cost": self.cost,
            "errors": self.errors,
            "n_evaluations": self.n_evaluations,
            "covariance_inflation": self.inflation,
            "starts": self.starts,
            "flux_estimate": self.flux_estimate,
        }
        if self.parameters is not None:
            out["parameters"] = {
                k: {"value": v, "unit": UNITS[k], "std": self.std.get(k), "ci95": list(self.ci95.get(k, (None, None)))}
                for k, v in self.parameters.items()
            }
        else:
            out["parameters"] = None
            out["last_iterate_not_fitted"] = self.last_iterate
        return out


def applied_voltage(record: Record, mode: str = "plateaus"):
    """The model input from a record: piecewise-constant plateau reconstruction or the raw samples."""
    if mode == "measured":
        return piecewise_constant(record.time, record.voltage, "voltage")
    if mode != "plateaus":
        raise IdentificationError(f"input_mode = {mode!r}; use 'plateaus' or 'measured'")
    segs = plateaus(record.voltage, min_length=2)
    times = np.array([record.time[a] for a, b, lvl in segs])
    levels = np.array([lvl for a, b, lvl in segs])
    times[0] = record.time[0]
    return piecewise_constant(times, levels, "voltage")


def blocks_of(record: Record):
    """(start, stop) sample ranges of the amplitude blocks, from the metadata of the protocol."""
    md = record.metadata
    try:
        amps = [float(a) for a in str(md["amplitudes"]).split()]
        per = int(md["periods"])
        f = float(md["frequency"])
    except (KeyError, ValueError):
        return [(0, record.time.size)]
    T = per / f
    out = []
    for k in range(len(amps)):
        a = int(np.searchsorted(record.time, record.time[0] + k * T - 1e-12))
        b = int(np.searchsorted(record.time, record.time[0] + (k + 1) * T - 1e-12))
        if b > a:
            out.append((a, b))
    return out or [(0, record.time.size)]


def weighted_errors(t_idx_blocks, w, phi_sim, phi_exp, i_sim, i_exp):
    """(2.100) per block: list of (wNRMSE_φ, wNRMSE_ι)."""
    out = []
    for a, b in t_idx_blocks:
        ww = w[a:b]
        ef = math.sqrt(np.sum(ww * (phi_sim[a:b] - phi_exp[a:b]) ** 2) / np.sum(ww * phi_exp[a:b] ** 2))
        ei = math.sqrt(np.sum(ww * (i_sim[a:b] - i_exp[a:b]) ** 2) / np.sum(ww * i_exp[a:b] ** 2))
        out.append((ef, ei))
    return out


class CoreProblem:
    """The data and the model evaluation of a core fit (also used for metrics of a given model)."""

    def __init__(
        self,
        record: Record,
        actuator,
        model: str,
        *,
        flux: FluxEstimate | None = None,
        position: float | None = None,
        stride: int | None = None,
        input_mode: str = "plateaus",
        rtol: float = 1e-7,
        preisach_base=None,
    ):
        if model not in PARAMS:
            raise IdentificationError(f"model = {model!r}; use 'fk', 'ja' or 'gp'")
        self.record = record
        self.actuator = actuator
        self.model = model
        self.flux = flux if flux is not None else estimate_flux(record, N=actuator.N)
        if self.flux.N is None:
            self.flux.N = actuator.N
        held = record.require_fixed_position()
        z = float((actuator.z_min if held is None else held) if position is None else position)
        if not (actuator.z_min <= z <= actuator.z_max):
            raise IdentificationError(
                f"position = {z:g} m is outside [z_min, z_max] = [{actuator.z_min:g}, "
                f"{actuator.z_max:g}] m of actuator '{actuator.name}'"
            )
        self.position = z
        T = record.sample_period
        if stride is None:
            stride = max(1, int(round(1e-4 / T)))
        self.stride = int(stride)
        sel = np.arange(0, record.time.size, self.stride)
        self.ts = record.time[sel]
        self.phi_exp = self.flux.flux[sel]
        self.i_exp = self.flux.current[sel]
        rate = np.abs(self.flux.flux_rate)
        k = max(1, self.stride)
        smooth = np.convolve(rate, np.ones(k) / k, mode="same")
        self.w = smooth[sel]
        self.blocks = [(a // self.stride, -(-b // self.stride)) for a, b in blocks_of(record)]
        self.signal = applied_voltage(record, input_mode)
        self.t_end = float(record.time[-1])
        self.rtol = rtol
        self.max_step = self.stride * T
        self.preisach_base = preisach_base
        self.n_eval = 0

    def simulate(self, values: dict):
        """Simulated (φ, ι) on the evaluation grid for the core parameters ``values``."""
        self.n_eval += 1
        kw = {}
        act = self.actuator
        if self.model == "gp":
            base = self.preisach_base or PreisachParameters(M_s=1e6, H_c=100.0, sigma=100.0)
            kw["preisach"] = base.with_overrides(**values)
        else:
            act = act.with_overrides(**values)
        r = simulate(
            act,
            self.signal,
            model=self.model,
            t_end=self.t_end,
            initial_state=[self.position, 0.0, 0.0, 0.0],
            fixed_position=True,
            rtol=self.rtol,
            max_step=self.max_step,
            **kw,
        )
        return sample_trajectory(r.time, r.flux, self.ts), sample_trajectory(r.time, r.current, self.ts)

    def residuals(self, values: dict) -> np.ndarray:
        phi, i = self.simulate(values)
        parts = []
        for a, b in self.blocks:
            ww = np.sqrt(self.w[a:b])
            parts.append(ww * (phi[a:b] - self.phi_exp[a:b]) / math.sqrt(np.sum(self.w[a:b] * self.phi_exp[a:b] ** 2)))
            parts.append(ww * (i[a:b] - self.i_exp[a:b]) / math.sqrt(np.sum(self.w[a:b] * self.i_exp[a:b] ** 2)))
        return np.concatenate(parts)

    def errors(self, values: dict) -> dict:
        phi, i = self.simulate(values)
        per = weighted_errors(self.blocks, self.w, phi, self.phi_exp, i, self.i_exp)
        return _error_summary(per)

    def noise_floor(self) -> dict | None:
        """The errors (2.100) of the noise-free truth of a synthetic record against its measurement."""
        tr = self.record.truth
        if "flux" not in tr:
            return None
        sel = np.arange(0, self.record.time.size, self.stride)
        per = weighted_errors(self.blocks, self.w, tr["flux"][sel], self.phi_exp, tr["current"][sel], self.i_exp)
        return _error_summary(per)


def _error_summary(per):
    ef = [p[0] for p in per]
    ei = [p[1] for p in per]
    return {
        "wNRMSE_flux": float(np.mean(ef)),
        "wNRMSE_current": float(np.mean(ei)),
        "per_block": [{"wNRMSE_flux": a, "wNRMSE_current": b} for a, b in per],
    }


def _to_x(name, v):
    return v if name in LINEAR else math.log(v)


def _from_x(name, x):
    return x if name in LINEAR else math.exp(x)


def _autocorr_time(r: np.ndarray, max_lag: int = 2000) -> float:
    """Integrated autocorrelation time 1 + 2 Σ ρ_k up to the first negative ρ_k (≥ 1)."""
    r = r - r.mean()
    n = r.size
    if n < 4 or not np.any(r):
        return 1.0
    f = np.fft.rfft(r, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[: min(n, max_lag)]
    ac = ac / ac[0]
    tau = 1.0
    for k in range(1, ac.size):
        if ac[k] <= 0:
            break
        tau += 2.0 * ac[k]
    return float(tau)


def fit_core(
    record: Record,
    actuator,
    model: str,
    *,
    initial: dict | None = None,
    bounds: dict | None = None,
    n_starts: int = 3,
    seed: int = 0,
    flux: FluxEstimate | None = None,
    position: float | None = None,
    stride: int | None = None,
    input_mode: str = "plateaus",
    max_nfev: int = 60,
    strict: bool = True,
    rtol: float = 1e-7,
    fixed: dict | None = None,
    preisach_base=None,
) -> CoreFit:
    """Fit the core parameters of ``model`` to a record, (2.98)-(2.100).

    Parameters
    ----------
    record : Record
        Record of the Section 2.5.2 protocol (checked by :meth:`~softlanding.records.Record.validate_for_identification`),
        the armature held at ``position``: default the record's (its metadata or position column,
        :meth:`~softlanding.records.Record.require_fixed_position`) or z_min.
    actuator : ActuatorParameters
        Known parameters (Table 2.2 and the gap, Table 2.3); its core values are the first start.
    model : {"fk", "ja", "gp"}
    initial, bounds : dict, optional
        Start values and (low, high) bounds per fitted parameter (defaults: :data:`BOUNDS` of the model).
    n_starts : int
        Number of starts (the first from ``initial`` or the actuator's values).
    fixed : dict, optional
        Parameters held at given values (removed from the fitted vector).
    preisach_base : PreisachParameters, optional
        ``model="gp"`` only: the set whose fields are not fitted come from it, the density's
        ``distribution`` among them (default: a Lorentzian).
    strict : bool
        Raise :class:`IdentificationError` when the best fit did not converge or is on a bound.
    """
    from scipy.optimize import least_squares

    if preisach_base is not None and model != "gp":
        raise IdentificationError(f"preisach_base is only used with model='gp', not {model!r}")
    prob = CoreProblem(
        record,
        actuator,
        model,
        flux=flux,
        position=position,
        stride=stride,
        input_mode=input_mode,
        rtol=rtol,
        preisach_base=preisach_base,
    )
    fixed = dict(fixed or {})
    names = [n for n in PARAMS[model] if n not in fixed]
    bnd = dict(BOUNDS[model])
    for k, v in (bounds or {}).items():
        if k not in bnd:
            raise IdentificationError(f"bounds: unknown parameter {k!r} for model {model!r}; allowed {PARAMS[model]}")
        lo, hi = v
        if not (lo < hi) or (k not in LINEAR and lo <= 0):
            raise IdentificationError(f"bounds[{k!r}] = {v!r} must be (low, high) with 0 < low < high")
        bnd[k] = (float(lo), float(hi))
    x0 = {}
    init = dict(initial or {})
    for n in names:
        if n in init:
            x0[n] = float(init[n])
        elif model != "gp" and getattr(actuator, n, None) is not None:
            x0[n] = float(getattr(actuator, n))
        else:
            lo, hi = bnd[n]
            x0[n] = 0.5 * (lo + hi) if n in LINEAR else math.sqrt(lo * hi)
        lo, hi = bnd[n]
        x0[n] = min(
            max(x0[n], lo * (1 + 1e-6) if n not in LINEAR else lo + 1e-6),
            hi * (1 - 1e-6) if n not in LINEAR else hi - 1e-6,
        )
    lb = np.array([_to_x(n, bnd[n][0]) for n in names])
    ub = np.array([_to_x(n, bnd[n][1]) for n in names])

    def values_of(x):
        v = {n: _from_x(n, xi) for n, xi in zip(names, x)}
        v.update(fixed)
        return v

    fail_value = None

    def fun(x):
        nonlocal fail_value
        try:
            r = prob.residuals(values_of(x))
        except SoftlandingError:
            r = None
        if r is None or not np.all(np.isfinite(r)):
            if fail_value is None:
                fail_value = np.full(2 * prob.ts.size, 1.0 / math.sqrt(prob.ts.size))
            return fail_value * 3.0
        return r

    rng = np.random.default_rng(seed)
    starts = [np.array([_to_x(n, x0[n]) for n in names])]
    for _ in range(max(0, n_starts - 1)):
        # log-uniform in the central part of the box around the first start
        width = 0.25 * (ub - lb)
        s = starts[0] + rng.uniform(-1, 1, size=len(names)) * width
        starts.append(np.clip(s, lb + 1e-3 * (ub - lb), ub - 1e-3 * (ub - lb)))
    best = None
    log = []
    for k, xs in enumerate(starts):
        try:
            res = least_squares(
                fun,
                xs,
                bounds=(lb, ub),
                method="trf",
                x_scale="jac",
                diff_step=1e-3,
                max_nfev=max_nfev,
                xtol=1e-8,
                ftol=1e-8,
                gtol=1e-8,
            )
        except Exception as exc:  # optimizer breakdown: record and go on
            log.append({"start": k, "converged": False, "message": f"{type(exc).__name__}: {exc}"})
            continue
        ok = bool(res.success and res.status > 0)
        message = res.message
        if fail_value is not None and np.array_equal(res.fun, 3.0 * fail_value):
            # the residual is the stand-in of a failed simulation: a flat region, not a minimum
            ok = False
            message = "the model could not be simulated at this start (no minimum found)"
        log.append(
            {"start": k, "cost": float(2 * res.cost), "converged": ok, "message": message, "nfev": int(res.nfev)}
        )
        if (
            best is None
            or (ok and (not best[1] or res.cost < best[0].cost))
            or (not best[1] and res.cost < best[0].cost)
        ):
            best = (res, ok, message)
    if best is None:
        raise IdentificationError(f"core fit of RAM-{model.upper()}: every start failed ({log[-1]['message']})")
    res, ok, best_message = best
    x = res.x
    vals = values_of(x)
    rel = (x - lb) / (ub - lb)
    at_b = [n for n, r_ in zip(names, rel) if r_ < 1e-4 or r_ > 1 - 1e-4]
    # uncertainty
    J = res.jac
    r = res.fun
    m, p = J.shape
    s2 = float(r @ r) / max(m - p, 1)
    taus = []
    off = 0
    for a, b in prob.blocks:
        for _ in range(2):
            n_ = b - a
            taus.append(_autocorr_time(r[off : off + n_]))
            off += n_
    tau = float(np.mean(taus))
    try:
        cov = tau * s2 * np.linalg.inv(J.T @ J)
        sx = np.sqrt(np.clip(np.diag(cov), 0, None))
    except np.linalg.LinAlgError:
        sx = np.full(p, np.inf)
    std, ci = {}, {}
    for n, xi, si in zip(names, x, sx):
        if n in LINEAR:
            std[n] = float(si)
            ci[n] = (float(xi - 1.96 * si), float(xi + 1.96 * si))
        else:
            std[n] = float(math.exp(xi) * si)
            # a degenerate direction gives an unbounded interval, not an OverflowError
            ci[n] = tuple(math.inf if v > 709.0 else math.exp(v) for v in (xi - 1.96 * si, xi + 1.96 * si))
    try:
        errs = prob.errors(vals)
    except SoftlandingError as exc:  # the last iterate cannot be simulated: no errors to report
        errs = {"wNRMSE_flux": math.nan, "wNRMSE_current": math.nan, "per_block": [], "simulation_error": str(exc)}
    floor = prob.noise_floor()
    if floor is not None:
        errs["noise_floor"] = {k: floor[k] for k in ("wNRMSE_flux", "wNRMSE_current")}
    msg = "converged" if ok else f"did not converge: {best_message}"
    if at_b:
        msg += f"; parameter(s) {', '.join(at_b)} on their bounds " + ", ".join(f"{n} in {bnd[n]}" for n in at_b)
    failed = (not ok) or bool(at_b)
    fit = CoreFit(
        model=model,
        parameters=None if failed else {k: float(v) for k, v in vals.items()},
        ci95=ci,
        std=std,
        errors=errs,
        converged=ok,
        at_bounds=at_b,
        message=msg,
        cost=float(2 * res.cost),
        starts=log,
        last_iterate={k: float(v) for k, v in vals.items()},
        n_evaluations=prob.n_eval,
        inflation=tau,
        flux_estimate=prob.flux.as_dict(),
    )
    if failed and strict:
        hint = (
            "widen the bounds (bounds=...) or check the record and the known parameters"
            if at_b
            else "raise max_nfev or give better initial values"
        )
        raise IdentificationError(f"core fit of RAM-{model.upper()} failed, no parameters reported: {msg}; {hint}")
    return fit
