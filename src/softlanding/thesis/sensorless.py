"""Beyond the thesis: sensorless soft-landing feedback, the Chapter 5 controller on a Chapter 6 estimate.

The thesis ends Chapter 5 noting that the real-time position is the hard part of the feedback,
and Chapter 6 estimates the position offline only. This study closes the loop
(:mod:`softlanding.control.sensorless`) and compares, on the same perturbed valves
(:func:`softlanding.sim.montecarlo.draw_parameters`, (3.64)-(3.67), σ_p = 1 %) in every row:

* the uncontrolled pulse (u_max on, 0 V off) and the open-loop POS signals of Chapter 3
  (:func:`softlanding.thesis.chapter3.open_loop_commutations`, through the diode automaton);
* the sliding-mode law of Chapter 5 with the exact state, per sample rate;
* the same law on the real-time EKF estimate, per sample rate and estimator model error Δε.

Estimator model error (Section 6.4): the estimator's model of each valve is the valve's own reduced
model (6.4), (6.39) with the relative errors ε ~ unif(−Δε/2, Δε/2) of (6.46)-(6.49) applied
(docs/thesis-corrections.md#c-6-47-uniform); one unit draw u ~ unif(−½, ½)⁸ per valve, ε = Δε u, so
the Δε rows differ only in the size of the error.

Tuning (:func:`tune_estimator`, once per Δε and sample rate): R = σ_ι² + Δ²/12 from the probe
noise and the ADC step (not tuned: it is the sensor's specification); Q, one per operation as in
Chapter 6, minimizes the mean RMS error of the sliding variable (5.4) the law would compute from
the estimate, ŝ − s = ã + (ρ₁+ρ₂) ṽ + ρ₁ρ₂ z̃ (estimation errors of acceleration, velocity and
position), over the motion samples of that operation, of the offline EKF (:func:`softlanding.estimation.kernels.forward_pass_scheduled`, the filter of the
loop) on records of ``tuning_valves`` other valves (another seed) tracked by the exact-state loop
with probe noise, on log10 of the three variances: started from the mean square one-step
residuals of the true states (:func:`softlanding.thesis.chapter6.residual_process_noise`), a grid
of ``grid_step`` decades over ``span``, then bounded Nelder-Mead. The closed loop under the
estimate is not used for tuning (its objective, v_c,eq, is what is compared).

Eddy currents: the estimator's current output (6.2) has no eddy-current term; by default
(``eddy_compensation``) the loop gives the filter the eddy-compensated current and voltage of
:mod:`softlanding.control._sensorless_loop` with the nominal k_eddy/N² of the valve type (an exact
rewrite of (2.15), (2.1)), and the diagnosis shows the loop without it.

Per row and operation: mean and quartiles of v_c,eq (5.42) over the runs that landed (at rest on
the final stop at the end of the operation's window), the landing fraction, the RMS tracking error
|z − z_ref| relative to the stroke; and the counts of runs whose plant failed or whose estimate
diverged (non-finite, λ at λ_sat, gap ≤ 0, or z# before the projection more than one stroke
outside [0, 1]): those runs are excluded from every statistic and reported.
"""

from __future__ import annotations

import math
import time
from typing import Callable, Mapping, Sequence

import numpy as np

from ..errors import ParameterError

#: Sample rates of the comparison [Hz].
DEFAULT_RATES = (20e3, 50e3, 100e3, 1e6)
#: Estimator model errors Δε of the comparison.
DEFAULT_DELTA_EPS = (0.003, 0.01, 0.03, 0.1)
OPERATIONS = ("making", "breaking")
_TARGET_MODE = {"making": 1, "breaking": 3}


def sensorless_actuator(**overrides):
    """The Chapter 5 valve (Table 3.1 with z_max = 1.4 mm)."""
    from .chapter5 import chapter5_actuator

    return chapter5_actuator(**overrides)


def valve_rows(actuator, n_valves: int, seed: int, sigma_p: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """(seeds, packed rows) of ``n_valves`` perturbed valves (3.64)-(3.67), the Monte Carlo engine's draw."""
    from ..sim import montecarlo as mc

    seeds = mc.run_seeds(seed, np.arange(int(n_valves)))
    return seeds, mc.draw_parameters(actuator, seeds, sigma_p=sigma_p)


def _valve(actuator, row):
    from ..sim import layout as L
    from ..sim.perturbation import PERTURBED_PARAMETERS

    return actuator.with_overrides(**{k: float(row[L.PARAMETER_INDEX[k]]) for k in PERTURBED_PARAMETERS + ("R",)})


class EstimatorModels:
    """The estimator's model of each valve, off by Δε ((6.46)-(6.49)); the valves' own models are cached."""

    def __init__(self, actuator, rows, seed: int):
        from ..estimation.model import EstimatorModel

        self.models = [EstimatorModel.from_actuator(_valve(actuator, r)) for r in rows]
        self.unit = np.random.default_rng([int(seed), 64]).uniform(-0.5, 0.5, (len(self.models), 8))

    def perturbed(self, delta_eps: float) -> list:
        """The estimator's models of the valves for Δε (the valves' own models for Δε = 0)."""
        return [m.perturbed(delta_eps * u) if delta_eps > 0 else m for m, u in zip(self.models, self.unit)]

    def rows(self, delta_eps: float, sample_period: float, eddy_gain: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(packed models (n, 16), initial means (6.51) (n, 5)); with ``eddy_gain`` the filter's R of
        the eddy-current compensation (:func:`softlanding.estimation.realtime.eddy_packed`)."""
        from ..estimation.realtime import eddy_packed

        ms = self.perturbed(delta_eps)
        return (
            eddy_packed(np.array([m.pack(sample_period) for m in ms]), eddy_gain),
            np.array([m.initial_state() for m in ms]),
        )


def _controller(u_max, land_after_motion):
    from ..control.sliding_mode import SlidingModeController

    return SlidingModeController(u_max, land_after_motion=land_after_motion)


# ------------------------------------------------------------------------------------- tuning
def tune_estimator(
    actuator,
    tau_mov: float,
    controller,
    sample_period: float,
    delta_eps: float,
    *,
    tuning_valves: int = 8,
    seed: int = 1,
    sigma_current: float = 2e-3,
    adc_step: float = 0.0,
    span=(-8.0, 4.0),
    coarse_step: float = 4.0,
    grid_step: float = 1.0,
    sweeps: int = 2,
    max_evaluations: int = 30,
    eddy_gain: float = 0.0,
) -> tuple[dict, dict]:
    """Q per operation for one Δε and sample rate (module docstring); returns (Q, info)."""
    import itertools

    from scipy.optimize import minimize

    from ..control.sensorless import Measurement, sensorless_batch, simulate_sensorless
    from ..design.polynomial import quintic_cycle
    from ..estimation.filters import ProcessNoise
    from ..estimation.realtime import RealTimeEstimator, measurement_variance
    from .chapter6 import ReferenceCycle, residual_process_noise

    r_current = measurement_variance(sigma_current, adc_step)
    _, rows = valve_rows(actuator, tuning_valves, seed)
    models = EstimatorModels(actuator, rows, seed)
    EP, X0 = models.rows(delta_eps, sample_period, eddy_gain)
    recs = []
    placeholder = RealTimeEstimator(models.models[0], ProcessNoise(1e-12, 1e-6, 1e-12), r_current, eddy_gain=eddy_gain)
    Q0s = []
    for i, row in enumerate(rows):
        valve = _valve(actuator, row)
        # exact-state loop: the trajectory does not depend on the probe noise; noise-free current for the residuals
        clean = simulate_sensorless(
            valve,
            quintic_cycle(tau_mov, actuator=valve),
            controller,
            sample_period,
            placeholder,
            feedback="exact",
            measurement=Measurement(sigma_current=0.0, adc_step=0.0),
        )
        noisy = np.random.default_rng([int(seed), 7, i]).normal(0.0, sigma_current, clean.sample_time.size)
        cur = clean.current_filtered + noisy
        if adc_step > 0:
            cur = adc_step * np.floor(cur / adc_step + 0.5)
        mode = np.where(clean.mode > 3, clean.mode - 3, clean.mode)
        recs.append((clean, cur, mode))
        ref = ReferenceCycle(
            time=clean.sample_time,
            voltage=clean.voltage_measured,
            current=clean.current_filtered,
            position=clean.position,
            velocity=clean.velocity,
            flux=clean.flux,
            core_mmf=np.zeros_like(clean.flux),
            contact=clean.contact_signal,
            operations=[],
            dense={},
            actuator=valve,
            settings={"sample_period": sample_period},
        )
        m = models.models[i]
        m = m.with_overrides(R=m.R / (1.0 + m.R * eddy_gain))  # the filter's resistance (RealTimeEstimator)
        Q0s.append(residual_process_noise(ref, m, delta_eps, n_runs=4, seed=seed)["ekf"].as_tuple())
    x_start = np.log10(np.maximum(np.mean(Q0s, axis=0), 1e-30))

    traj = quintic_cycle(tau_mov, actuator=actuator)
    meas = Measurement(sigma_current=sigma_current, adc_step=adc_step, seed=int(seed) + 11)

    def objective(op, Qs):
        """Mean v_c,eq (5.42) of the operation over the tuning valves under the estimate (closed loop);
        a run that diverges or does not land counts as 1 m/s."""
        out = sensorless_batch(
            actuator,
            traj,
            controller,
            sample_period,
            rows,
            estimator_rows=EP,
            initial_estimates=X0,
            process_noise=Qs,
            r_current=r_current * (1.0 + actuator.R * eddy_gain) ** 2,
            eddy_gain=eddy_gain,
            measurement=meas,
            feedback="estimate",
        )
        veq = _equivalent_velocities(out, traj, op)
        ok = (out["status"][:, 0] == 0) & (out["final_mode"][:, op] == _TARGET_MODE[OPERATIONS[op]])
        return float(np.mean(np.where(ok & np.isfinite(veq), veq, 1.0)))

    Q = {op: x_start.copy() for op in OPERATIONS}
    info = {}
    for j, op in enumerate(OPERATIONS):
        n_eval = [0]

        def f(lx):
            Qs = np.array(
                [ProcessNoise(*(10.0 ** Q[o] if o != op else 10.0 ** np.asarray(lx))).matrix("ekf") for o in OPERATIONS]
            )
            n_eval[0] += 1
            return objective(j, Qs)

        f_start = f(x_start)
        best_x, best_f = x_start.copy(), f_start
        # a coarse grid of coarse_step decades over span (the closed-loop objective has several basins) ...
        axes = [x_start[i] + np.arange(span[0], span[1] + 1e-9, coarse_step) for i in range(3)]
        for combo in itertools.product(*axes):
            v = f(np.array(combo))
            if v < best_f:
                best_x, best_f = np.array(combo), v
        # ... then a coordinate search: each variance in turn over a grid of grid_step decades within span
        for _ in range(int(sweeps)):
            for i in range(3):
                for xi in x_start[i] + np.arange(span[0], span[1] + 1e-9, grid_step):
                    cand = best_x.copy()
                    cand[i] = xi
                    if np.allclose(cand, best_x):
                        continue
                    v = f(cand)
                    if v < best_f:
                        best_x, best_f = cand, v
        bounds = [(x_start[i] + span[0], x_start[i] + span[1]) for i in range(3)]
        res = minimize(
            f,
            best_x,
            method="Nelder-Mead",
            bounds=bounds,
            options={
                "maxfev": int(max_evaluations),
                "xatol": 0.05,
                "fatol": 1e-6,
                "initial_simplex": np.array([best_x] + [best_x + np.eye(3)[i] * (0.5 * grid_step) for i in range(3)]),
            },
        )
        if res.fun < best_f:
            best_x, best_f = np.asarray(res.x), float(res.fun)
        Q[op] = best_x
        info[op] = {
            "objective_start": f_start,
            "objective": best_f,
            "evaluations": n_eval[0],
            "log10_start": x_start.tolist(),
            "log10_Q": best_x.tolist(),
        }
    out = {op: ProcessNoise(*(10.0 ** Q[op])) for op in OPERATIONS}
    info["settings"] = {
        "tuning_valves": int(tuning_valves),
        "seed": int(seed),
        "r_current": r_current,
        "span": list(span),
        "coarse_step": coarse_step,
        "grid_step": grid_step,
        "sweeps": int(sweeps),
        "max_evaluations": int(max_evaluations),
        "objective": "mean v_c,eq (5.42) of the operation over the tuning valves in the sensorless loop "
        "(1 m/s for a run that diverges or does not land)",
    }
    return out, info


# ------------------------------------------------------------------------------------- statistics
def _stats(veq, landed, ok):
    good = ok & landed & np.isfinite(veq)
    q = np.quantile(veq[good], [0.25, 0.5, 0.75]) if good.any() else [math.nan] * 3
    return {
        "mean": float(veq[good].mean()) if good.any() else math.nan,
        "q25": float(q[0]),
        "median": float(q[1]),
        "q75": float(q[2]),
        "landing_fraction": float(landed[ok].mean()) if ok.any() else math.nan,
        "runs": int(ok.size),
        "valid_runs": int(ok.sum()),
    }


def _equivalent_velocities(out, trajectory, j):
    """v_c,eq (5.42) per valve over the impacts in the window of operation ``j`` (NaN when more
    impacts happened than were stored)."""
    C = out["contacts"]
    n = C.shape[0]
    nc = np.minimum(out["n_contacts"], C.shape[1])
    kinds = np.array([o.kind for o in trajectory.operations])
    veq = np.zeros(n)
    for r in range(n):
        if nc[r]:
            idx = np.asarray(trajectory.operation_index(C[r, : nc[r], 0]))
            sel = idx >= 0
            sel[sel] = kinds[idx[sel]] == OPERATIONS[j]
            veq[r] = math.sqrt(float(np.sum(C[r, : nc[r], 2][sel] ** 2)))
    veq[out["n_contacts"] > C.shape[1]] = np.nan
    return veq


def _smc_row(out, trajectory, label, **extra):
    n = out["status"].shape[0]
    status = out["status"]
    plant_failed = (status[:, 0] != 0) & (status[:, 0] != -1)
    est_stopped = status[:, 0] == -1
    est_diverged = status[:, 2] != 0
    ok = ~plant_failed & ~est_stopped
    row = {
        "row": label,
        **extra,
        "runs": n,
        "plant_failed": int(plant_failed.sum()),
        "estimate_diverged": int(est_diverged.sum()),
        "stopped_by_divergence": int(est_stopped.sum()),
        "divergence_codes": {str(int(c)): int((status[:, 2] == c).sum()) for c in np.unique(status[:, 2]) if c != 0},
        "wall_time": out["wall_time"],
    }
    for j, op in enumerate(OPERATIONS):
        veq = _equivalent_velocities(out, trajectory, j)
        overflow = out["n_contacts"] > out["contacts"].shape[1]
        landed = out["final_mode"][:, j] == _TARGET_MODE[op]
        e = out["errors"][:, j]
        stroke = out["valves"][:, 6] - out["valves"][:, 5]
        rms = np.sqrt(e[:, 1] / np.maximum(e[:, 2], 1)) / stroke
        est_rms = np.sqrt(e[:, 4] / np.maximum(e[:, 2], 1)) / stroke
        st = _stats(veq, landed, ok)
        st["tracking_error_rms_relative"] = float(np.mean(rms[ok])) if ok.any() else math.nan
        st["tracking_error_max_relative"] = float(np.mean(e[ok, 0] / stroke[ok])) if ok.any() else math.nan
        fin = ok & np.isfinite(est_rms)
        st["estimation_error_rms_relative"] = float(np.mean(est_rms[fin])) if fin.any() else math.nan
        st["contact_overflow"] = int(overflow.sum())
        row[op] = st
    return row


def _open_loop_row(actuator, method, seeds, sigma_p, u_max, label):
    from ..sim import montecarlo as mc
    from .chapter3 import open_loop_commutations

    t0 = time.perf_counter()
    comms, _ = open_loop_commutations(actuator, method, "voltage", signal_tolerance=0.0, hold_voltage=u_max)
    res = mc.commutation_task(
        np.arange(len(seeds)),
        seeds,
        actuator=actuator,
        commutations=comms,
        input="voltage",
        diode=True,
        sigma_p=sigma_p,
        rtol=1e-8,
    )
    row = {
        "row": label,
        "runs": len(seeds),
        "plant_failed": 0,
        "estimate_diverged": 0,
        "stopped_by_divergence": 0,
        "wall_time": time.perf_counter() - t0,
    }
    for op in OPERATIONS:
        ok = res[f"{op}_status"] == 0
        row["plant_failed"] += int((~ok).sum())
        st = _stats(np.asarray(res[f"{op}_equivalent_velocity"]), np.asarray(res[f"{op}_landed"]), ok)
        st.update(
            tracking_error_rms_relative=None, tracking_error_max_relative=None, estimation_error_rms_relative=None
        )
        row[op] = st
    return row


# ------------------------------------------------------------------------------------- the study
def comparison(
    actuator=None,
    *,
    n_valves: int = 1000,
    seed: int = 0,
    rates: Sequence[float] = DEFAULT_RATES,
    delta_eps: Sequence[float] = DEFAULT_DELTA_EPS,
    tau_mov: float = 4e-3,
    u_max: float = 50.0,
    sigma_current: float = 2e-3,
    adc_step: float = 0.0,
    contact: bool = True,
    land_after_motion: bool = True,
    open_loop: bool = True,
    tuning_valves: int = 8,
    eddy_compensation: bool = True,
    tuning: Mapping | None = None,
    tuning_options: Mapping | None = None,
    diagnosis: bool = True,
    diagnosis_rate: float = 100e3,
    diagnosis_delta_eps: float = 0.01,
    sigma_p: float = 0.01,
    progress: Callable[[str, int, int], None] | None = None,
) -> dict:
    """The comparison of the module docstring; every row on the same ``n_valves`` valves.

    ``diagnosis``: at ``diagnosis_rate`` and ``diagnosis_delta_eps``, the sensorless row again with
    each error source switched off in turn - probe noise and quantization (R kept), model error
    (Δε = 0, Q tuned for it), the T_s/2 lag of the velocity (6.11) (extrapolated by T_s/2 â) - and
    with all three off; and the structural error: the same valves without eddy currents (k_eddy = 0;
    the estimator's current output (6.2) has no eddy term, while the RAM-FK current (2.15) jumps by
    k_eddy Δu/(N² + R k_eddy) at every switching of the law), with exact and estimated feedback. ``tuning`` may give {(rate, Δε): Q} to skip the tuning.

    Returns a JSON-ready dict: ``rows``, ``tuning`` (Q and objective per rate and Δε), ``settings``.
    """
    from ..control.sensorless import Measurement, sensorless_batch
    from ..design.polynomial import quintic_cycle
    from ..estimation.realtime import measurement_variance
    from ..sim import layout as L

    act = sensorless_actuator() if actuator is None else actuator
    for r in rates:
        if not (isinstance(r, (int, float)) and math.isfinite(r) and r > 0):
            raise ParameterError(f"sample rate {r!r} Hz must be a positive number")
    for d in delta_eps:
        if not (isinstance(d, (int, float)) and 0 <= d < 2):
            raise ParameterError(f"delta_eps {d!r} must lie in [0, 2)")
    traj = quintic_cycle(tau_mov, actuator=act)
    ctrl = _controller(u_max, land_after_motion)
    seeds, rows = valve_rows(act, n_valves, seed, sigma_p)
    eddy_gain = act.k_eddy / act.N**2 if eddy_compensation else 0.0
    act_plain = act.with_overrides(k_eddy=0.0)
    rows_plain = rows.copy()
    rows_plain[:, L.P_KEDDY] = 0.0  # the same valves without eddy currents (diagnosis)
    models = EstimatorModels(act, rows, seed)
    r_current = measurement_variance(sigma_current, adc_step)
    meas = Measurement(sigma_current=sigma_current, adc_step=adc_step, contact=contact, seed=seed)
    out_rows = []
    tuned = {}
    t_start = time.perf_counter()
    say = progress or (lambda stage, done, total: None)

    def q_for(rate, de, plant="", g=0.0):
        key = (float(rate), float(de)) + ((plant,) if plant else ()) + (("eddy compensation",) if g else ())
        if tuning and key in tuning:
            return tuning[key]
        if key not in tuned:
            say(
                f"tuning Q at {rate / 1e3:g} kHz, delta_eps = {de:g} {plant}{' (eddy compensation)' if g else ''}", 0, 1
            )
            Q, info = tune_estimator(
                act if not plant else act_plain,
                tau_mov,
                ctrl,
                1.0 / rate,
                de,
                tuning_valves=tuning_valves,
                seed=seed + 1,
                sigma_current=sigma_current,
                adc_step=adc_step,
                eddy_gain=g,
                **dict(tuning_options or {}),
            )
            tuned[key] = (Q, info)
        return tuned[key][0]

    def qs(Q):
        return np.array([Q[op].matrix("ekf") for op in OPERATIONS])

    def batch(rate, de, feedback, m=meas, plant="", g=None):
        g = eddy_gain if g is None else g
        EP, X0 = models.rows(de, 1.0 / rate, g)
        Q = q_for(rate, de, plant, g)
        label = f"{feedback} {rate / 1e3:g} kHz" + (f" de={de:g}" if feedback == "estimate" else "")
        return sensorless_batch(
            act,
            traj,
            ctrl,
            1.0 / rate,
            rows if not plant else rows_plain,
            estimator_rows=EP,
            initial_estimates=X0,
            process_noise=qs(Q),
            r_current=r_current * (1.0 + act.R * g) ** 2,
            eddy_gain=g,
            measurement=m,
            feedback=feedback,
            progress=lambda d, t: say(label, d, t),
        )

    if open_loop:
        say("uncontrolled pulse", 0, 1)
        out_rows.append(_open_loop_row(act, "uncontrolled", seeds, sigma_p, u_max, "uncontrolled pulse"))
        say("open-loop POS", 0, 1)
        out_rows.append(_open_loop_row(act, "pos", seeds, sigma_p, u_max, "open-loop POS"))
    for rate in rates:
        de0 = float(delta_eps[0]) if len(delta_eps) else 0.0
        out_rows.append(_smc_row(batch(rate, de0, "exact"), traj, "SMC exact state", sample_rate=float(rate)))
        for de in delta_eps:
            out_rows.append(
                _smc_row(
                    batch(rate, float(de), "estimate"),
                    traj,
                    "SMC estimate",
                    sample_rate=float(rate),
                    delta_eps=float(de),
                )
            )
    diag = []
    if diagnosis:
        rate, de = float(diagnosis_rate), float(diagnosis_delta_eps)
        quiet = Measurement(sigma_current=0.0, adc_step=0.0, contact=contact, seed=seed)
        cases = [
            ("all sources", de, meas),
            ("noise off", de, quiet),
            ("model error off", 0.0, meas),
            (
                "lag off",
                de,
                Measurement(
                    sigma_current=sigma_current, adc_step=adc_step, contact=contact, seed=seed, lag_compensation=True
                ),
            ),
            (
                "all off",
                0.0,
                Measurement(sigma_current=0.0, adc_step=0.0, contact=contact, seed=seed, lag_compensation=True),
            ),
        ]
        for name, d, m in cases:
            diag.append(
                _smc_row(batch(rate, d, "estimate", m=m), traj, f"diagnosis: {name}", sample_rate=rate, delta_eps=d)
            )
        # the estimator's model has no eddy-current term (6.2): the plant without it, both feedbacks
        if eddy_gain:
            diag.append(
                _smc_row(
                    batch(rate, de, "estimate", g=0.0),
                    traj,
                    "diagnosis: eddy compensation off",
                    sample_rate=rate,
                    delta_eps=de,
                )
            )
        diag.append(
            _smc_row(
                batch(rate, de, "exact", plant="no-eddy", g=0.0),
                traj,
                "diagnosis: plant k_eddy = 0, exact",
                sample_rate=rate,
            )
        )
        diag.append(
            _smc_row(
                batch(rate, de, "estimate", plant="no-eddy", g=0.0),
                traj,
                "diagnosis: plant k_eddy = 0",
                sample_rate=rate,
                delta_eps=de,
            )
        )
    return {
        "rows": out_rows,
        "diagnosis": diag,
        "tuning": [
            {
                "sample_rate": k[0],
                "delta_eps": k[1],
                "plant": " ".join(k[2:]) or "valves",
                "Q": {
                    op: dict(zip(("flux", "current_error", "force_error"), v[0][op].as_tuple())) for op in OPERATIONS
                },
                "objective": {op: v[1][op] for op in OPERATIONS},
                "settings": v[1]["settings"],
            }
            for k, v in tuned.items()
        ],
        "settings": {
            "actuator": act.name,
            "n_valves": int(n_valves),
            "seed": int(seed),
            "sigma_p": sigma_p,
            "tau_mov": tau_mov,
            "u_max": u_max,
            "sigma_current": sigma_current,
            "adc_step": adc_step,
            "contact": contact,
            "land_after_motion": land_after_motion,
            "eddy_compensation": bool(eddy_compensation),
            "eddy_gain": eddy_gain,
            "rates": [float(r) for r in rates],
            "delta_eps": [float(d) for d in delta_eps],
            "r_current": r_current,
        },
        "wall_time": time.perf_counter() - t_start,
    }


def findings(study: Mapping) -> dict:
    """The issue's comparison at the diagnosis point: sensorless breaking mean v_c,eq against
    open-loop POS and against exact-state SMC at the same rate (ratio), if those rows exist."""
    rows = study["rows"]
    pos = next((r for r in rows if r["row"] == "open-loop POS"), None)
    out = {}
    for r in rows:
        if r["row"] != "SMC estimate":
            continue
        ex = next((e for e in rows if e["row"] == "SMC exact state" and e["sample_rate"] == r["sample_rate"]), None)
        key = f"{r['sample_rate'] / 1e3:g} kHz, delta_eps {r['delta_eps']:g}"
        b = r["breaking"]["mean"]
        out[key] = {
            "breaking_mean": b,
            "below_pos": (b < pos["breaking"]["mean"]) if pos else None,
            "ratio_to_exact": b / ex["breaking"]["mean"] if ex and ex["breaking"]["mean"] else None,
        }
    return out


def format_table(study: Mapping) -> list[str]:
    """Plain-text table: one line per row, v_c,eq mean [q25, q75] per operation, landing, tracking."""

    def cell(s):
        return (
            f"{s['mean']:7.4f} [{s['q25']:6.4f},{s['q75']:6.4f}] {s['landing_fraction'] * 100:5.1f}%"
            if s["valid_runs"]
            else f"{'no valid run':>30}"
        )

    lines = [
        f"{'row':<34} {'making v_c,eq [m/s] (q25,q75) landed':>38} {'breaking':>38} {'track rms':>9} {'diverged':>8}"
    ]
    for r in list(study["rows"]) + list(study.get("diagnosis", [])):
        name = r["row"]
        if "sample_rate" in r:
            name += f" {r['sample_rate'] / 1e3:g}k"
        if "delta_eps" in r:
            name += f" de={r['delta_eps']:g}"
        tr = r["breaking"].get("tracking_error_rms_relative")
        lines.append(
            f"{name:<34} {cell(r['making']):>38} {cell(r['breaking']):>38} "
            f"{(f'{tr * 100:8.2f}%' if tr is not None and math.isfinite(tr) else '-'):>9} "
            f"{r['estimate_diverged']:>8}"
        )
    return lines
