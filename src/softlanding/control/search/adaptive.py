"""Model-adaptive run-to-run control: the flatness feedforward's model parameters fitted to the coil signals.

The decision vector χ of the current-input R2R control (Section 4.4.1) *is* a set of model
parameters: the active entries of θ (4.60) of the reduced RAM-FK model that the flatness
feedforward (4.57)-(4.59) inverts (after the dimension reduction of Algorithm 4.4: y0, yf, z_sp,
c_f#, N#, φ_sat# on the Fig. 4.2 setting). If the model with θ were the valve, the feedforward would
make the armature follow the reference and land softly. So instead of searching χ on one cost
number per operation, :class:`ModelAdaptiveSearch` fits θ to the whole record of every operation:

1. apply the feedforward of the current estimate χ̂_j (``ask``);
2. from the record (time, voltage v, current ι), the measured flux linkage
   λ_meas(t) = ∫_0^t (v − R ι) dt ((2.1), the trapezoidal rule on the samples, :func:`integrated_emf`);
3. the model's flux linkage for the applied current, λ_mod(t; χ) = N φ(t) of RAM-FK with θ(χ)
   (the nominal valve with k_sp = k_sp# m, c_f = c_f# m, N = N# √m, φ_sat = φ_sat# √m, y0, yf on the
   stops, m the nominal mass), simulated by :func:`softlanding.sim.simulate` under the current
   input; the residual r = λ_meas − s (λ_mod − λ_mod(0)) with a nuisance gain s (a unit's mass m
   enters λ = N# m φ#, but not θ: equal θ give equal motion but λ scaled by m/m_nom);
4. the sensitivities J = ∂(s λ_mod)/∂(θ, s): central differences of the model simulation in the
   normalized parameters (step ``fd_step``) and λ_mod − λ_mod(0) for s, on the samples of
   :func:`fit_window` only (the motion before the first landing and the final rest: between them
   the impacts make the model's response non-smooth in the parameters);
5. one recursive Gauss-Newton step (the information form of recursive least squares on the
   linearized model, forgetting factor ρ, Levenberg damping μ):
   H ← ρ H + JᵀJ/σ², Δ = (H + μ I)⁻¹ Jᵀ r/σ² scaled down to a largest entry of ``max_step``
   (a trust region: the model is strongly nonlinear beyond ~0.01 of the normalized range),
   θ̂ ← clip(θ̂ + Δ, [−1, 1]); σ the flux-linkage noise of one sample, √(T_s t_end) σ_ι R (a
   random walk of the integrated probe noise, at its end).

The fitted vector θ̂ holds every entry of θ with a range, also those the dimension reduction held
at their nominal values (k_sp#, R_c0, k_eddy on the Fig. 4.2 setting), so that the model can
explain the record; the decision χ̂ is its active part.

The next feedforward is computed from the updated model (step 1 again). The cost told by
``tell`` is only counted (the best one is kept for :meth:`best`); the learning is in
:meth:`observe`, which :class:`softlanding.control.r2r.R2RLoop` calls with the applied input and the
record after every operation that returned one.

Divergence guard: a step is rejected (χ̂ kept, the information not updated, counted in
``rejected``) when the model at the new estimate, simulated again under the same applied current,
does not explain the same record better than the model at χ̂ (a smaller residual norm) - so an
estimate never runs away on a record the model cannot explain; χ̂ stays in the box [−1, 1] by
construction.
"""

from __future__ import annotations

import math

import numpy as np

from ...errors import ParameterError
from .base import Search, SearchError, decode_array, encode_array

__all__ = ["ModelAdaptiveSearch", "FluxLinkageModel", "integrated_emf", "fit_window"]


#: samples left out before the first landing of the record (the first window of the fit ends there)
LANDING_MARGIN = 3
#: time after the last landing before the rest window starts [s] (the eddy currents decay)
SETTLE_TIME = 5e-4


def fit_window(record, model_impact: float = math.inf) -> np.ndarray:
    """Indices of the samples the fit uses: the motion up to :data:`LANDING_MARGIN` samples before
    the record's first landing (or the model's first impact at ``model_impact`` [s], if earlier),
    and the rest on the final stop from :data:`SETTLE_TIME` after the
    last landing to the end (from the contact state q (6.9)); every sample without a contact column.

    Between the two the model's flux depends on the impact and bounce times, not smoothly on the
    parameters (finite differences of steps 1e-3 and 1e-2 of the whole record differ by 20-60 %);
    in the windows the sensitivities of steps 1e-4 and 1e-3 agree within a few per cent
    (tests/test_coil_learning.py). The rest window sees the final stop (y_f) through the gap
    reluctance of the holding flux, which the motion window cannot.
    """
    n = record.n_samples
    q = record.contact
    if q is None or not np.any(q == 2):
        return np.arange(n)
    k0 = int(np.argmax(q == 2))
    rest = np.flatnonzero(q[k0:] != 2)
    if rest.size == 0:
        return np.arange(n)
    first = int(k0 + rest[0])
    if math.isfinite(model_impact):
        first = min(first, int(np.searchsorted(record.time, model_impact)))
    first = max(first - LANDING_MARGIN, 2)
    last_motion = int(np.flatnonzero(q == 2)[-1])
    Ts = float(np.median(np.diff(record.time)))
    settle = last_motion + 1 + int(round(SETTLE_TIME / Ts))
    return np.concatenate([np.arange(first), np.arange(min(settle, n), n)])


def integrated_emf(time, voltage, current, resistance: float) -> np.ndarray:
    """λ(t_k) − λ(t_0) = ∫ (v − R ι) dt [Wb] of sampled signals, (2.1) by the trapezoidal rule."""
    emf = np.asarray(voltage, float) - float(resistance) * np.asarray(current, float)
    return np.concatenate([[0.0], np.cumsum(0.5 * (emf[1:] + emf[:-1]) * np.diff(np.asarray(time, float)))])


class FluxLinkageModel:
    """λ_mod(t; χ) of one operation: the RAM-FK valve with θ(χ), simulated under an applied current.

    Parameters
    ----------
    actuator : ActuatorParameters
        Nominal valve (everything that θ does not set: R, m_mov, the gap (2.30), ...).
    parametrization : CurrentParametrization
        The feedforward's input function (θ of χ, its active entries).
    rtol : float
        Integrator tolerance of the model simulations.
    """

    def __init__(self, actuator, parametrization, *, rtol: float = 1e-8):
        actuator.require("fk")
        self.actuator, self.param, self.rtol = actuator, parametrization, float(rtol)
        p = parametrization
        #: indices into θ (4.60) of the fitted parameters: every entry with a range (the decision
        #: variables and the ones the dimension reduction held at their nominal values)
        self.fitted = tuple(i for i in range(9) if p.theta_ub[i] > p.theta_lb[i])
        missing = [i for i in p.active if i not in self.fitted]
        if missing:
            raise ParameterError(f"decision parameters {missing} have no range; check the parametrization's bounds")
        #: positions of the decision variables χ within the fitted vector
        self.decision = tuple(self.fitted.index(i) for i in p.active)

    @property
    def n_fitted(self) -> int:
        """Number of fitted parameters."""
        return len(self.fitted)

    def theta(self, fit) -> np.ndarray:
        """θ (4.60) of a normalized fitted vector (entries of :attr:`fitted`, (4.51))."""
        from ..flatness import denormalize

        p = self.param
        th = p.theta_nom.copy()
        idx = list(self.fitted)
        th[idx] = denormalize(np.asarray(fit, float), p.theta_lb[idx], p.theta_ub[idx])
        return th

    def fields(self, fits) -> dict[str, np.ndarray]:
        """The valve's fields that θ sets, for each row of ``fits`` (n × :attr:`n_fitted`, normalized):
        z_max, z_min (y0, yf on the operation's stops), k_sp = k_sp# m, z_sp, c_f = c_f# m, N = N# √m,
        R_c0, φ_sat = φ_sat# √m, k_eddy (m the nominal mass; module docstring, step 3)."""
        fits = np.atleast_2d(np.asarray(fits, float))
        th = np.stack([self.theta(f) for f in fits])
        m = self.actuator.m_mov
        sm = math.sqrt(m)
        making = self.param.operation == "making"
        z_max, z_min = (th[:, 0], th[:, 1]) if making else (th[:, 1], th[:, 0])
        return {
            "z_max": z_max,
            "z_min": z_min,
            "k_sp": th[:, 2] * m,
            "z_sp": th[:, 3],
            "c_f": th[:, 4] * m,
            "N": th[:, 5] * sm,
            "R_c0": th[:, 6],
            "phi_sat": th[:, 7] * sm,
            "k_eddy": th[:, 8],
        }

    def fit_of(self, valve) -> np.ndarray:
        """The normalized fitted vector (4.51) of a valve's own θ (4.60): the inverse of :meth:`valve`.

        θ of ``valve`` (an RAM-FK :class:`~softlanding.model.ActuatorParameters`, e.g. a simulated
        plant's valve of one commutation, :meth:`softlanding.control.r2r.SimulatedPlant.valve`): y0
        and yf on its stops for the operation, k_sp/m, z_sp, c_f/m, N/√m, R_c0, φ_sat/√m and k_eddy
        with its own mass m. Not clipped: a valve outside the parametrization's box gives entries
        beyond ±1. Its decision part, ``fit_of(valve)[list(self.decision)]``, is the χ whose
        feedforward is the one of the valve's true θ - the estimate a perfect model-adaptive search
        would reach.
        """
        from ..flatness import normalize, theta_of

        making = self.param.operation == "making"
        th = theta_of(valve, *((valve.z_max, valve.z_min) if making else (valve.z_min, valve.z_max)))
        p, idx = self.param, list(self.fitted)
        return normalize(th[idx], p.theta_lb[idx], p.theta_ub[idx])

    def valve(self, fit):
        """The valve of θ of the fitted vector (nominal mass; see the module docstring, step 3)."""
        return self.actuator.with_overrides(**{k: float(x[0]) for k, x in self.fields(fit).items()})

    def _initial_state(self, f, inp) -> tuple[float, float, float, float]:
        """(z, v, φ, F_c) at the start of the operation for the fields ``f`` of one row (:meth:`fields`):
        at rest on its stop, for breaking in the steady state of the held current (2.30), (2.56)."""
        from ...model.reluctance import gap_reluctance
        from ...model.saturation import flux_from_current_fk

        if inp.operation == "making":
            return (f["z_max"], 0.0, 0.0, 0.0)
        a = self.actuator  # the gap's constants are not in θ
        Rg = gap_reluctance(f["z_min"], a.R_g0, a.dR_g0, a.k1, a.k2)
        return (f["z_min"], 0.0, flux_from_current_fk(inp.hold, f["N"], Rg, f["R_c0"], f["phi_sat"]), 0.0)

    def flux_linkage_rows(self, fits, inp, times) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`flux_linkage` of every row of ``fits`` in one parallel compiled call
        (:func:`softlanding.sim.batch.simulate_rows`), bit for bit the same numbers.

        Returns
        -------
        flux_linkage : ndarray (n, len(times))
            N (φ − φ(0)) [Wb] of each row.
        first_impact : ndarray (n,)
            Time of each row's first impact [s] (inf: none).
        """
        from ...sim.batch import simulate_rows
        from ...sim.signals import LINEAR, Signal

        fits = np.atleast_2d(np.asarray(fits, float))
        rows = self.fields(fits)
        base = self.valve(fits[0])  # validates the first row as an ActuatorParameters
        Y0 = np.array([self._initial_state({k: float(v[r]) for k, v in rows.items()}, inp) for r in range(len(fits))])
        res = simulate_rows(
            base,
            Signal(np.asarray(inp.times, float), np.asarray(inp.values, float), LINEAR, "current", "applied"),
            rows=rows,
            initial_states=Y0,
            sample_times=np.asarray(times, float),
            input="current",
            t_end=float(inp.t_end),
            rtol=self.rtol,
        )
        return rows["N"][:, None] * (res.flux - Y0[:, 2:3]), res.first_contact_time

    def first_impact_at(self, fit, inp) -> float:
        """Time of the model's first impact [s] under ``inp`` (inf: none), by one simulation."""
        self.flux_linkage(fit, inp, np.array([0.0, float(inp.t_end)]))
        return self.first_impact

    def flux_linkage(self, fit, inp, times, *, integrated: bool = False) -> np.ndarray:
        """λ_mod − λ_mod(0) = N (φ − φ(0)) [Wb] at ``times`` for the applied current ``inp`` (a CommutationInput).

        From the model's flux state: smooth in the parameters inside :func:`fit_window`.
        ``integrated=True`` instead integrates the model's sampled voltage and current as the record
        is (:func:`integrated_emf`): its sensitivities are dominated by the interpolation of the
        voltage spikes at the impacts (steps 1e-4 and 1e-3 disagree by ~100 % on the rest window),
        so the fit does not use it.
        """
        from ...sim.result import sample_trajectory
        from ...sim.signals import LINEAR, Signal
        from ...sim.simulate import simulate

        f = {k: float(x[0]) for k, x in self.fields(fit).items()}
        v = self.actuator.with_overrides(**f)
        y0 = self._initial_state(f, inp)
        res = simulate(
            v,
            Signal(np.asarray(inp.times, float), np.asarray(inp.values, float), LINEAR, "current", "applied"),
            input="current",
            t_end=float(inp.t_end),
            initial_state=y0,
            rtol=self.rtol,
        )
        t = np.asarray(times, float)
        #: time of the model's first impact in the last call [s] (inf: none)
        self.first_impact = float(res.contacts[0].time) if res.contacts else math.inf
        if not integrated:  # N φ of the state: smooth in the parameters (the sensitivities)
            return v.N * (sample_trajectory(res.time, res.flux, t) - res.flux[0])
        return integrated_emf(
            t, sample_trajectory(res.time, res.voltage, t), sample_trajectory(res.time, res.current, t), v.R
        )


class ModelAdaptiveSearch(Search):
    """Recursive Gauss-Newton fit of the feedforward's model parameters to the records (module docstring).

    The fitted vector holds every entry of θ (4.60) with a range (normalized by (4.51)): the
    decision variables χ and the entries the dimension reduction held at their nominal values
    (k_sp#, R_c0, k_eddy on the Fig. 4.2 setting), so that the model can explain the record; only
    the decision entries change the feedforward.

    Parameters
    ----------
    dim, lower, upper, horizon, seed
        As every :class:`~softlanding.control.search.base.Search` (bounds: the normalized box).
    forgetting : float
        ρ ∈ (0, 1]: weight of the past information per operation (1: none forgotten).
    damping : float
        μ > 0 of the Levenberg step, relative to the mean diagonal information of one record.
    fd_step : float
        Central-difference step of the sensitivities in the normalized parameters.
    sigma_current : float
        Probe noise σ_ι [A] of the record's current (sets σ of the residual).
    """

    name = "adaptive"

    def __init__(
        self,
        dim,
        lower,
        upper,
        *,
        horizon=200,
        seed=0,
        forgetting: float = 0.9,
        damping: float = 0.01,
        fd_step: float = 1e-3,
        sigma_current: float = 2e-3,
        max_step: float = 0.05,
    ):
        super().__init__(dim, lower, upper, horizon=horizon, seed=seed)
        for nm, v, lo, hi in (
            ("forgetting", forgetting, 0.0, 1.0),
            ("damping", damping, 0.0, math.inf),
            ("fd_step", fd_step, 0.0, 0.5),
            ("sigma_current", sigma_current, 0.0, math.inf),
            ("max_step", max_step, 0.0, 2.0),
        ):
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and lo < v <= hi):
                raise SearchError(f"{nm} = {v!r}: give a number in ({lo:g}, {hi:g}]")
        self.forgetting, self.damping, self.fd_step = float(forgetting), float(damping), float(fd_step)
        self.sigma_current = float(sigma_current)
        self.max_step = float(max_step)
        self.model: FluxLinkageModel | None = None
        self.fit = np.zeros(self.dim)
        self.gain = 1.0
        self.info = np.zeros((self.dim + 1, self.dim + 1))
        self.best_chi, self.best_cost = np.zeros(self.dim), math.inf
        self.rejected = 0
        self.last_residual = math.nan
        #: time of the model's first impact at the last linearization point [s] (inf: none)
        self.first_impact = math.inf

    def bind(self, model: FluxLinkageModel) -> None:
        """Give the search the model of its operation (before the first operation)."""
        from ..flatness import normalize

        if len(model.decision) != self.dim:
            raise SearchError(f"model has {len(model.decision)} decision variables, the search dim = {self.dim}")
        p = model.param
        idx = list(model.fitted)
        self.model = model
        if self.n_told == 0:
            fit = normalize(p.theta_nom[idx], p.theta_lb[idx], p.theta_ub[idx])
            fit[list(model.decision)] = np.clip(0.0, self.lower, self.upper)  # χ = 0, as every search starts
            self.fit = fit
            self.info = np.zeros((fit.size + 1, fit.size + 1))

    def _options(self):
        return {
            "forgetting": self.forgetting,
            "damping": self.damping,
            "fd_step": self.fd_step,
            "sigma_current": self.sigma_current,
            "max_step": self.max_step,
        }

    def _require_model(self) -> FluxLinkageModel:
        if self.model is None:
            raise SearchError("adaptive search: no model bound (bind(FluxLinkageModel(actuator, parametrization)))")
        return self.model

    def _propose(self):
        m = self._require_model()
        return np.clip(self.fit[list(m.decision)], self.lower, self.upper)

    def _learn(self, chi, psi):
        if psi < self.best_cost:
            self.best_chi, self.best_cost = chi.copy(), float(psi)

    def best(self):
        """The best decision vector χ told so far and its cost [m²/s²] (``inf`` before the first)."""
        return self.best_chi.copy(), float(self.best_cost)

    def sensitivities(self, fit, inp, times) -> tuple[np.ndarray, np.ndarray]:
        """(λ_mod − λ_mod(0) at ``fit``, its derivatives in the fitted parameters (n × n_fitted)):
        central differences of the model simulation, step ``fd_step`` (one-sided at a bound).

        The simulations at ``fit`` and at every shifted vector run in one parallel compiled call
        (:meth:`FluxLinkageModel.flux_linkage_rows`); the time of the model's first impact at ``fit``
        is kept in :attr:`first_impact`."""
        m = self._require_model()
        fit = np.asarray(fit, float)
        h = self.fd_step
        rows, ups, dns = [fit], [], []
        for q in range(fit.size):
            up, dn = fit.copy(), fit.copy()
            up[q] = min(fit[q] + h, 1.0)
            dn[q] = max(fit[q] - h, -1.0)
            ups.append(len(rows) if up[q] != fit[q] else 0)
            if up[q] != fit[q]:
                rows.append(up)
            dns.append(len(rows) if dn[q] != fit[q] else 0)
            if dn[q] != fit[q]:
                rows.append(dn)
        lam, first = m.flux_linkage_rows(np.array(rows), inp, times)
        self.first_impact = float(first[0])
        J = np.empty((lam.shape[1], fit.size))
        for q in range(fit.size):
            J[:, q] = (lam[ups[q]] - lam[dns[q]]) / (rows[ups[q]][q] - rows[dns[q]][q])
        return lam[0], J

    def observe(self, chi, inp, record) -> dict:
        """One recursive Gauss-Newton step on the record of the operation applied with ``chi``."""
        m = self._require_model()
        chi = np.asarray(chi, float).ravel()
        fit = self.fit.copy()
        fit[list(m.decision)] = chi
        t = record.time
        Ts = float(np.median(np.diff(t)))
        lam0, Jf = self.sensitivities(fit, inp, t)
        w = fit_window(record, self.first_impact)
        R = m.actuator.R
        lam_meas = integrated_emf(t, record.voltage, record.current, R)[w]
        lam0, Jf = lam0[w], Jf[w]
        r = lam_meas - self.gain * lam0
        J = np.column_stack([self.gain * Jf, lam0])
        sigma = max(R * self.sigma_current * math.sqrt(Ts * float(t[-1] - t[0])), 1e-12)
        JtJ, Jtr = J.T @ J / sigma**2, J.T @ r / sigma**2
        H = self.forgetting * self.info + JtJ
        scale = max(float(np.trace(JtJ)) / JtJ.shape[0], 1e-300)
        step = np.linalg.solve(H + self.damping * scale * np.eye(H.shape[0]), Jtr)
        big = float(np.max(np.abs(step[:-1]))) if step.size > 1 else 0.0
        if big > self.max_step:  # trust region: the model is strongly nonlinear beyond ~0.01
            step = step * (self.max_step / big)
        lo = np.full(fit.size, -1.0)
        hi = np.full(fit.size, 1.0)
        lo[list(m.decision)], hi[list(m.decision)] = self.lower, self.upper
        new_fit = np.clip(fit + step[:-1], lo, hi)
        new_gain = float(np.clip(self.gain + step[-1], 0.5, 2.0))
        # the guard: the model at the new estimate must explain this record better than before
        r_new = lam_meas - new_gain * m.flux_linkage_rows(new_fit, inp, t)[0][0, w]
        before, after = float(r @ r), float(r_new @ r_new)
        self.last_residual = math.sqrt(before / r.size)
        if not (math.isfinite(after) and after < before):
            self.rejected += 1
            return {"accepted": False, "rms_residual": self.last_residual}
        self.info = H
        self.fit, self.gain = new_fit, new_gain
        self._pending = None
        return {"accepted": True, "rms_residual": self.last_residual, "rms_after": math.sqrt(after / r.size)}

    def _get_internal(self):
        return {
            "fit": encode_array(self.fit),
            "gain": self.gain,
            "information": encode_array(self.info),
            "best_chi": encode_array(self.best_chi),
            "best_cost": self.best_cost if math.isfinite(self.best_cost) else None,
            "rejected": self.rejected,
        }

    def _set_internal(self, d):
        self.fit = decode_array(d["fit"])
        self.gain = float(d["gain"])
        self.info = decode_array(d["information"])
        self.best_chi = decode_array(d["best_chi"])
        self.best_cost = math.inf if d["best_cost"] is None else float(d["best_cost"])
        self.rejected = int(d["rejected"])
