"""Beyond the thesis: run-to-run control that learns from the coil signals alone (smoother-based cost).

The R2R cost of Chapter 4 needs a sensor beyond the driver board: a microphone (4.77) in the lab,
the simulated contact velocities Σ v_c² in the simulations. Here the plant returns the record
its board measured (time, voltage, current with probe noise and ADC quantization, contact state;
:class:`softlanding.control.r2r.SimulatedPlant` with a ``measurement``) and the cost is
Σ v̂_c², the contact velocities estimated by the extended RTS smoother of Chapter 6
(:class:`softlanding.estimation.SmootherCost`).

Setting: the Fig. 4.2 study of :mod:`softlanding.thesis.chapter4` - the same valve (Table 3.1,
z_max = 1.4 mm), input functions (d = 6), R2R-BO options, plants and seeds; only the cost the
search sees differs. The running average (4.76) compared is always that of the **true** cost
Σ v_c² of the commutations (``info["true_cost"]``), so the two searches are judged on what the
valve did, not on what each one saw.

Smoother settings (:func:`smoother_cost`): the nominal reduced model (6.4), (6.39) of the valve
type with the RAM-FK core (Table 2.1a), eddy-current compensation with the nominal k_eddy/N²
(:mod:`softlanding.estimation.record_cost`), σ_ι = 2 mA (Section 6.4.3), no ADC step by default,
records at 100 kHz. Q per operation, as Chapter 6 tunes it: started from the one-step residuals of
the true states of the nominal valve's records at χ = 0 under model errors Δε = 0.07 (the
unit-to-unit spread (4.74); :func:`residual_q`), then the factors of a grid on the three variances
that minimize the mean |√ψ̂ − √ψ| over records of tuning units of another seed
(:func:`tune_smoother_q`).

A flagged operation (a record the smoother cannot use: clipped current, a too slow sampling
for the transient, a diverged smoother) is not told to the search; its true cost still enters
the compared running average (the valve did commutate).
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..errors import ParameterError

__all__ = [
    "COST_KINDS",
    "measurement_for",
    "smoother_cost",
    "smoother_options",
    "residual_q",
    "tune_smoother_q",
    "coil_task",
    "coil_study",
    "summarize_true",
    "count_stalls",
    "ilc_convergence",
    "comparison",
    "coil_learning_report",
]

OPERATIONS = ("making", "breaking")
#: costs the search can see: the simulated contact velocities, or the smoothed ones from the record
COST_KINDS = ("contact", "smoother")
#: model error Δε of the residual Q: the unit-to-unit half-width of (4.74)-(4.75)
Q_DELTA_EPS = 0.07
#: sample period of the records [s]
RECORD_PERIOD = 1e-5
#: searches that learn from the records (their plant returns one whatever the cost)
RECORD_SEARCHES = ("adaptive", "ilc")


def measurement_for(sigma_current: float = 2e-3, adc_step: float = 0.0, seed: int = 0):
    """What the board records: :class:`softlanding.control.sensorless.Measurement` (probe noise, ADC step, contact)."""
    from ..control.sensorless import Measurement

    return Measurement(sigma_current=float(sigma_current), adc_step=float(adc_step), contact=True, seed=int(seed))


#: tuning of Q: plants of another seed than any study (seed 0 ...), runs x decisions per operation
TUNING_SEED, TUNING_RUNS, TUNING_DECISIONS = 1001, 4, 6
#: factors on the residual variances (flux, current error, force error) searched by the tuning
TUNING_GRID = ((1e-2, 1.0, 1e2, 1e4), (1e-2, 1.0, 1e2), (1e-2, 1.0, 1e2, 1e4, 1e6))

_Q_CACHE: dict = {}


def _setup_key(setup: dict, *rest) -> str:
    import json

    return json.dumps([setup, *rest], sort_keys=True, default=lambda x: np.asarray(x).tolist())


def residual_q(setup: dict, *, sigma_current: float = 2e-3, adc_step: float = 0.0) -> dict:
    """Q per operation from the one-step residuals of the true states of the nominal valve's records
    at χ = 0, model errors Δε = :data:`Q_DELTA_EPS` (:func:`softlanding.thesis.chapter6.residual_process_noise`)."""
    from ..control.r2r import SimulatedPlant, generate_input
    from ..estimation import EstimatorModel
    from .chapter4 import make_parametrizations, nominal_actuator
    from .chapter6 import ReferenceCycle, residual_process_noise

    params = make_parametrizations(setup)
    a = nominal_actuator(setup["actuator"])
    g = a.k_eddy / a.N**2
    model = EstimatorModel.from_actuator(a)
    k = model.R * g
    filt = model.with_overrides(R=model.R / (1.0 + k))
    nominal = SimulatedPlant(
        a,
        sigma_p=0.0,
        unit_spread=0.0,
        measurement=measurement_for(sigma_current, adc_step),
        record_period=RECORD_PERIOD,
    )
    Q = {}
    for op in OPERATIONS:
        r = nominal.evaluate(0, generate_input(params[op], np.zeros(params[op].dim))).record
        ref = ReferenceCycle(
            time=r.time,
            voltage=r.voltage / (1.0 + k),
            current=(1.0 + k) * r.truth["current"] - g * r.voltage,
            position=r.truth["position"],
            velocity=r.truth["velocity"],
            flux=r.truth["flux"],
            core_mmf=np.zeros(r.n_samples),
            contact=r.contact,
            operations=[],
            dense={},
            actuator=a,
            settings={"sample_period": RECORD_PERIOD},
        )
        Q[op] = residual_process_noise(ref, filt, Q_DELTA_EPS, n_runs=8)["ertss"]
    return Q


def tune_smoother_q(setup: dict, *, sigma_current: float = 2e-3, adc_step: float = 0.0) -> tuple[dict, dict]:
    """Q per operation for the smoother cost: the factors of :data:`TUNING_GRID` on :func:`residual_q`
    that minimize the mean |√ψ̂ − √ψ| (smoothed against true cost, [m/s]) over the landed
    commutations of :data:`TUNING_RUNS` units of the seed :data:`TUNING_SEED` (never a study's plants)
    × :data:`TUNING_DECISIONS` random decisions in [−0.8, 0.8]; a Q on which the smoother diverges
    on a tuning record is skipped. Returns (Q, info: the objective at the residual Q and at the optimum).

    The result is kept in memory and on disk (``$XDG_CACHE_HOME/softlanding/smoother-q/``), keyed by
    the setup and the package's sources: a rerun with the same code reads it back."""
    import itertools

    from ..control.r2r import SimulatedPlant, generate_input
    from ..errors import SoftlandingError
    from .. import _disk_cache
    from ..estimation import EstimatorModel, ProcessNoise, SmootherCost
    from .chapter4 import make_parametrizations, nominal_actuator

    key = _setup_key(setup, float(sigma_current), float(adc_step))
    if key in _Q_CACHE:
        return _Q_CACHE[key]
    # computed once per machine and code (tens of seconds: 2,880 smoothings), read back afterwards
    path = _disk_cache.cache_file("smoother-q", "tuned", [_disk_cache.source_stamp(), ";", key])
    stored = _disk_cache.read_json(path)
    if stored is not None:
        try:
            out = ({op: ProcessNoise(*stored["Q"][op]) for op in OPERATIONS}, stored["info"])
        except (KeyError, TypeError, ValueError, SoftlandingError):
            out = None  # a damaged file: computed afresh and replaced
        if out is not None:
            _Q_CACHE[key] = out
            return out
    params = make_parametrizations(setup)
    a = nominal_actuator(setup["actuator"])
    g = a.k_eddy / a.N**2
    model = EstimatorModel.from_actuator(a)
    q0 = residual_q(setup, sigma_current=sigma_current, adc_step=adc_step)
    rng = np.random.default_rng(TUNING_SEED)
    Q, info = {}, {}
    for op in OPERATIONS:
        recs = []
        for run in range(TUNING_RUNS):
            pl = SimulatedPlant(
                a,
                sigma_p=1e-3,
                seed=TUNING_SEED,
                run=run,
                measurement=measurement_for(sigma_current, adc_step),
                record_period=RECORD_PERIOD,
            )
            for j in range(TUNING_DECISIONS):
                ev = pl.evaluate(j, generate_input(params[op], rng.uniform(-0.8, 0.8, params[op].dim)))
                if ev.info["landed"] and ev.record is not None:
                    recs.append((ev.record, ev.info["true_cost"]))
        base = np.array(q0[op].as_tuple())
        best = (math.inf, None)
        at_residual = math.nan
        for f in itertools.product(*TUNING_GRID):
            c = SmootherCost(
                model, ProcessNoise(*(base * np.array(f))), sigma_current=sigma_current, adc_step=adc_step, eddy_gain=g
            )
            try:
                err = float(np.mean([abs(math.sqrt(c(r, op)[0]) - math.sqrt(tc)) for r, tc in recs]))
            except SoftlandingError:
                continue
            if f == (1.0, 1.0, 1.0):
                at_residual = err
            if err < best[0]:
                best = (err, c.process_noise(op))
        Q[op] = best[1]
        info[op] = {"records": len(recs), "error_residual_q": at_residual, "error_tuned_q": best[0]}
    _Q_CACHE[key] = (Q, info)
    _disk_cache.write_json(path, {"Q": {op: list(Q[op].as_tuple()) for op in OPERATIONS}, "info": info})
    return Q, info


def smoother_cost(setup: dict, *, sigma_current: float = 2e-3, adc_step: float = 0.0, Q=None):
    """The :class:`softlanding.estimation.SmootherCost` of a current-input setup (module docstring);
    ``Q``: a dict of three variances per operation (default :func:`tune_smoother_q`)."""
    from ..estimation import SmootherCost
    from .chapter4 import nominal_actuator

    if setup.get("input") != "current":
        raise ParameterError("cost = 'smoother' needs the current input (flatness feedforward, Chapter 4)")
    if Q is None:
        Q = tune_smoother_q(setup, sigma_current=sigma_current, adc_step=adc_step)[0]
    return SmootherCost.for_actuator(
        nominal_actuator(setup["actuator"]), Q, sigma_current=sigma_current, adc_step=adc_step
    )


def smoother_options(setup: dict, *, sigma_current: float = 2e-3, adc_step: float = 0.0) -> dict:
    """JSON-able settings of the smoother cost (tuned Q per operation) for a study's parameters
    (:func:`softlanding.thesis.chapter4.experiment_task` takes them as ``smoother``)."""
    Q, _ = tune_smoother_q(setup, sigma_current=sigma_current, adc_step=adc_step)
    return {
        "sigma_current": float(sigma_current),
        "adc_step": float(adc_step),
        "Q": {op: list(q.as_tuple()) for op, q in Q.items()},
    }


def position_estimator(cost):
    """``(record, operation) -> (time, smoothed position)`` of a :class:`~softlanding.estimation.SmootherCost`."""

    def estimator(record, operation):
        res = cost.smooth(record, operation)
        return res.time, res.position

    return estimator


def bind_learning(searches: dict, params: dict, setup: dict, *, sigma_current=2e-3, adc_step=0.0, Q=None) -> dict:
    """Bind the ILC searches among ``searches`` to their feedforward and to the smoother's position
    estimate of the records (:func:`smoother_cost`); the others are returned as they are."""
    from ..control.search import ILCSearch

    if any(isinstance(s, ILCSearch) for s in searches.values()):
        est = position_estimator(smoother_cost(setup, sigma_current=sigma_current, adc_step=adc_step, Q=Q))
        for op, s in searches.items():
            if isinstance(s, ILCSearch):
                s.bind(params[op], est)
    return searches


def coil_task(
    indices,
    rng_seeds,
    *,
    setup: dict,
    search: str,
    commutations: int,
    cost: str = "contact",
    sigma_p: float = 1e-3,
    sigma_current: float = 2e-3,
    adc_step: float = 0.0,
    study_seed: int = 0,
    smoother_q: dict | None = None,
    search_extra: dict | None = None,
) -> dict:
    """Monte Carlo task: one R2R session per run, the search seeing ``cost``; per run the true
    costs ``<op>_cost`` and the costs the search saw ``<op>_seen`` (NaN: flagged), runs × J."""
    from ..control.r2r import R2RLoop, SimulatedPlant
    from .chapter4 import make_parametrizations, make_searches, nominal_actuator

    if cost not in COST_KINDS:
        raise ParameterError(f"cost = {cost!r}: use one of {', '.join(COST_KINDS)}")
    params = make_parametrizations(setup)
    a = nominal_actuator(setup["actuator"])
    J, n = int(commutations), len(indices)
    out = {f"{op}_{k}": np.zeros((n, J)) for op in OPERATIONS for k in ("cost", "seen")}
    out["flagged"] = np.zeros(n, dtype=np.int64)
    out["wall_time"] = np.zeros(n)
    rec = {}
    if cost == "smoother" or search in RECORD_SEARCHES:
        rec = {"measurement": measurement_for(sigma_current, adc_step), "record_period": RECORD_PERIOD}
    if cost == "smoother":
        rec["record_cost"] = smoother_cost(setup, sigma_current=sigma_current, adc_step=adc_step, Q=smoother_q)
    extra = dict(search_extra or {})
    if search == "adaptive":  # its residual's noise is the record's probe noise
        extra = {"sigma_current": float(sigma_current), **extra}
    extra = extra or None
    for r, (run, seeds) in enumerate(zip(indices, rng_seeds)):
        run_seed = int(np.random.SeedSequence(seeds).generate_state(1)[0])
        plant = SimulatedPlant(a, sigma_p=sigma_p, seed=study_seed, run=int(run), **rec)
        true = {op: [] for op in OPERATIONS}
        loop = R2RLoop(
            params,
            bind_learning(
                make_searches(search, "current", params, J, run_seed, extra, actuator=a),
                params,
                setup,
                sigma_current=sigma_current,
                adc_step=adc_step,
                Q=smoother_q,
            ),
            plant,
            on_evaluation=lambda j, op, chi, ev, s: true[op].append(ev.info.get("true_cost", ev.cost)),
            on_stall="penalize",  # a study goes on: a decision whose records stay unusable is told the failure cost
        )
        t0 = time.perf_counter()
        seen = loop.run(J)
        out["wall_time"][r] = time.perf_counter() - t0
        out["flagged"][r] = len(loop.flags)
        for op in OPERATIONS:
            out[f"{op}_cost"][r] = true[op]
            out[f"{op}_seen"][r] = seen[op]
    return out


def coil_study(
    cost: str = "smoother",
    *,
    search: str = "bo",
    runs: int = 500,
    commutations: int = 200,
    sigma_p: float = 1e-3,
    sigma_current: float = 2e-3,
    adc_step: float = 0.0,
    seed: int = 0,
    setup: dict | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    local: str = "processes",
    local_workers: int | None = None,
    store=None,
    progress=True,
    search_extra: dict | None = None,
):
    """One arm of the comparison on the Monte Carlo engine: R2R-``search`` seeing ``cost``, Fig. 4.2 setting."""
    from .chapter4 import current_setup

    if setup is None:
        setup = current_setup()
    params = {
        "setup": setup,
        "search": search,
        "commutations": int(commutations),
        "cost": cost,
        "sigma_p": float(sigma_p),
        "sigma_current": float(sigma_current),
        "adc_step": float(adc_step),
        "study_seed": int(seed),
    }
    if cost == "smoother" or search == "ilc":  # tuned once here (not in every worker); the store records it
        Q, _ = tune_smoother_q(setup, sigma_current=sigma_current, adc_step=adc_step)
        params["smoother_q"] = {op: list(q.as_tuple()) for op, q in Q.items()}
    if search_extra:
        params["search_extra"] = dict(search_extra)
    desc = {
        "study": "r2r-coil",
        "search": search,
        "cost": cost,
        "runs": runs,
        "commutations": commutations,
        "sigma_p": sigma_p,
        "sigma_current": sigma_current,
        "adc_step": adc_step,
    }
    engine = {"workers": workers, "scheduler": scheduler, "local": local, "local_workers": local_workers}
    return _run(coil_task, runs, seed, params, desc, store, progress, engine)


def _run(task, runs: int, seed: int, params: dict, desc: dict, store, progress, engine: dict):
    """A study of this module on the Monte Carlo engine: chunks of at most 25 runs (a quarter of the
    runs for fewer than 100); ``engine``: ``workers``, ``scheduler``, ``local`` (ignored by
    :func:`~softlanding.sim.montecarlo.run_study` when workers or a scheduler is given: dask) and
    ``local_workers``."""
    from ..sim.montecarlo import run_study

    return run_study(
        task,
        runs,
        seed,
        chunk_size=max(1, min(25, math.ceil(runs / 4))),
        params=params,
        store=store,
        progress=progress,
        description=desc,
        **engine,
    )


#: the feedforwards of the ideal-estimator study: the nominal θ; each commutation's true θ and the
#: unit's mean θ, through the decision entries only (what the adaptive search applies) and through
#: the whole θ (``_full``: also the entries the dimension reduction holds at their nominal values)
IDEAL_ARMS = ("nominal", "commutation", "unit", "commutation_full", "unit_full")


def ideal_estimator_task(
    indices, rng_seeds, *, setup: dict, commutations: int, sigma_p: float = 1e-3, study_seed: int = 0
) -> dict:
    """Monte Carlo task: the true cost of the feedforwards a perfect model-adaptive search would apply.

    Per run (the plant of :func:`coil_task`'s run, same seed) and commutation j, the flatness
    feedforward (4.57)-(4.59) of (:data:`IDEAL_ARMS`):

    - ``nominal``: χ = 0, the nominal θ;
    - ``commutation``: the true θ (4.60) of the valve of commutation j
      (:meth:`~softlanding.control.search.adaptive.FluxLinkageModel.fit_of` of
      :meth:`~softlanding.control.r2r.SimulatedPlant.valve`), an estimator that knew each
      commutation's draw (4.72)-(4.73);
    - ``unit``: the unit's mean θ (4.74)-(4.75), an estimator that averaged the cycle-to-cycle
      variation out exactly;
    - ``commutation_full``, ``unit_full``: the same θ through a feedforward whose every entry of θ is
      free (the parametrization with all fitted entries active), where the first two set only the
      decision entries χ and keep the others (k_sp#, R_c0, k_eddy on the Fig. 4.2 setting) at their
      nominal values, as :class:`~softlanding.control.search.adaptive.ModelAdaptiveSearch` does.

    Every θ is clipped to the box [−1, 1] of its normalized entries. Returns ``<op>_<arm>`` (runs × J)
    and ``<op>_clipped`` (runs): entries of the true θ outside the box.

    Model-adaptive R2R cannot do better than a perfect estimate of the valve's θ through its
    feedforward: its decisions *are* θ's entries. These are the bounds its learning is measured by.
    """
    from dataclasses import replace

    from ..control.r2r import SimulatedPlant, generate_inputs
    from ..control.search.adaptive import FluxLinkageModel
    from .chapter4 import make_parametrizations, nominal_actuator

    params = make_parametrizations(setup)
    a = nominal_actuator(setup["actuator"])
    J, n = int(commutations), len(indices)
    out = {f"{op}_{k}": np.zeros((n, J)) for op in OPERATIONS for k in IDEAL_ARMS}
    out.update({f"{op}_clipped": np.zeros(n, dtype=np.int64) for op in OPERATIONS})
    models = {op: FluxLinkageModel(a, params[op]) for op in OPERATIONS}
    for r, run in enumerate(indices):
        plant = SimulatedPlant(a, sigma_p=sigma_p, seed=study_seed, run=int(run))
        valves = [plant.valve()] + [plant.valve(j) for j in range(J)]
        for op in OPERATIONS:
            P, m = params[op], models[op]
            full = replace(P, active=m.fitted)
            raw = np.array([m.fit_of(v) for v in valves])  # unit, then commutations 0..J-1
            out[f"{op}_clipped"][r] = int(np.sum(np.abs(raw) > 1.0))
            fit = np.clip(raw, -1.0, 1.0)
            dec = generate_inputs(P, np.vstack([np.zeros(P.dim), fit[:, list(m.decision)]]))
            whole = generate_inputs(full, fit)
            for j in range(J):
                arms = {
                    "nominal": dec[0],
                    "unit": dec[1],
                    "commutation": dec[2 + j],
                    "unit_full": whole[0],
                    "commutation_full": whole[1 + j],
                }
                for k, inp in arms.items():
                    ev = plant.evaluate(j, inp)
                    out[f"{op}_{k}"][r, j] = ev.info.get("true_cost", ev.cost)
    return out


def ideal_estimator_study(
    *,
    runs: int = 500,
    commutations: int | None = None,
    sigma_p: float = 1e-3,
    seed: int = 0,
    setup: dict | None = None,
    store=None,
    progress=True,
    **kw,
):
    """:func:`ideal_estimator_task` on the Monte Carlo engine, Fig. 4.2 setting (the plants and seeds
    of :func:`coil_study`), over ``commutations`` (default :data:`ADAPTIVE_AT`); ``kw``: the
    engine's ``workers``, ``scheduler``, ``local``, ``local_workers``."""
    from .chapter4 import current_setup

    if setup is None:
        setup = current_setup()
    commutations = ADAPTIVE_AT if commutations is None else int(commutations)
    params = {"setup": setup, "commutations": commutations, "sigma_p": float(sigma_p), "study_seed": int(seed)}
    desc = {"study": "r2r-ideal-estimator", "runs": runs, "commutations": commutations, "sigma_p": sigma_p}
    engine = {k: kw[k] for k in ("workers", "scheduler", "local", "local_workers") if k in kw}
    return _run(ideal_estimator_task, runs, seed, params, desc, store, progress, engine)


#: flagged operations in a row after which a study's search is told the failure cost (R2RLoop's default)
STALL_AFTER = 5


def count_stalls(seen, after: int = STALL_AFTER) -> int:
    """Stalls in the costs a search saw (runs × J, NaN: flagged): every ``after`` flagged operations
    in a row of one run is one decision told the failure cost (``R2RLoop(on_stall="penalize")``)."""
    n = 0
    for row in np.atleast_2d(np.asarray(seen, float)):
        run = 0
        for flagged in np.isnan(row):
            run = run + 1 if flagged else 0
            if run == after:
                n, run = n + 1, 0
    return n


def summarize_true(result) -> dict:
    """Per operation: mean, p25, p75 of the running average (4.76) of the true cost; flagged
    operations and stalls (:func:`count_stalls`) over both operations."""
    from .chapter4 import summarize

    out = summarize(result)
    # the true-cost arm (chapter4.r2r_study) reads no records: nothing to flag
    out["flagged"] = int(np.sum(result["flagged"])) if "flagged" in result else 0
    out["stalls"] = sum(count_stalls(result[f"{op}_seen"]) for op in OPERATIONS) if "flagged" in result else 0
    return out


def ilc_convergence(setup: dict, gains=None, *, smoothing: float = 5.0, step: float = 1e-3) -> dict:
    """The ILC convergence condition evaluated on the valve: per operation G = −∂z(t_k)/∂ι(t_l) at
    the motion knots of the nominal feedforward (central differences of step ``step`` [A] on each
    knot's correction, the nominal valve simulated noise-free) and, per learning gain L [A/m], the
    spectral radius ρ and the 2-norm of Q (I − L G) (:func:`softlanding.control.search.ilc_update_matrix`):
    ρ < 1 converges, a norm < 1 converges monotonically.

    Returns ``{operation: {"knots": n, "G_min", "G_max": extreme entries [m/A],
    "gains": {L: {"spectral_radius", "norm"}}}}``.
    """
    from ..control.r2r import SimulatedPlant, generate_input
    from ..control.search.ilc import ilc_update_matrix
    from .chapter4 import make_parametrizations, make_searches, nominal_actuator

    gains = tuple(g for g in (ILC_GAINS if gains is None else gains) if g > 0)
    params = make_parametrizations(setup)
    a = nominal_actuator(setup["actuator"])
    plant = SimulatedPlant(
        a, sigma_p=0.0, unit_spread=0.0, measurement=measurement_for(0.0), record_period=RECORD_PERIOD / 10
    )
    out = {}
    for op in OPERATIONS:
        s = make_searches("ilc", "current", params, 1, 0, {"smoothing": float(smoothing)}, actuator=a)[op]
        s.bind(params[op], lambda record, operation: None)  # no estimator: the valve's own position
        tk = s.input_function.motion_times()
        n = tk.size

        def position(correction):
            s.correction = correction
            r = plant.evaluate(0, generate_input(s.input_function, np.zeros(s.dim))).record
            return np.interp(tk, r.time, r.truth["position"])

        E = np.eye(n) * float(step)
        G = -np.column_stack([(position(E[k]) - position(-E[k])) / (2 * step) for k in range(n)])
        rows = {}
        for g in gains:
            M = ilc_update_matrix(G, g, smoothing)
            rows[float(g)] = {
                "spectral_radius": float(np.max(np.abs(np.linalg.eigvals(M)))),
                "norm": float(np.linalg.norm(M, 2)),
            }
        out[op] = {"knots": int(n), "G_min": float(G.min()), "G_max": float(G.max()), "gains": rows}
    return out


#: the report's criterion: smoother-cost R2R-BO within this factor of true-cost R2R-BO at j = J#: the report's criterion: smoother-cost R2R-BO within this factor of true-cost R2R-BO at j = J
WITHIN_FACTOR = 2.0
#: the commutation at which model-adaptive R2R is compared with R2R-BO
ADAPTIVE_AT = 50
#: the true cost of a failed commutation (the simulated plant's, :class:`softlanding.control.r2r.SimulatedPlant`) [m²/s²]
FAILURE_COST = 4.0
#: learning gains L [A/m] of the ILC arms (0: the nominal feedforward, no learning)
ILC_GAINS = (0.0, 30.0, 100.0, 300.0)


def comparison(
    *,
    runs: int = 500,
    commutations: int = 200,
    sigmas=(1e-3, 1e-2),
    adaptive_runs: int | None = None,
    adaptive_commutations: int = ADAPTIVE_AT,
    ilc_gains=ILC_GAINS,
    ilc_runs: int | None = None,
    ideal_runs: int | None = None,
    seed: int = 0,
    progress=None,
    store_dir=None,
    ilc_check: bool = True,
    **kw,
) -> dict:
    """The comparison of the module docstring on the Fig. 4.2 setting, every arm on the same plants
    and seeds: per σ_p, R2R-BO seeing the true cost, R2R-BO seeing the smoother cost (``runs`` ×
    ``commutations``), model-adaptive R2R (``adaptive_runs`` × ``adaptive_commutations``, compared
    with R2R-BO at j = min(:data:`ADAPTIVE_AT`, ``adaptive_commutations``); 0 runs: left out) and ILC
    per gain (``ilc_runs`` × ``commutations``). Returns rows (the criteria with their values), the
    summaries for :func:`softlanding.plotting.plot_coil_learning` and the settings.

    The true-cost arm is :func:`softlanding.thesis.chapter4.r2r_study` (R2R-BO, current input: the
    runs in lockstep), which gives the costs of :func:`coil_task` with ``cost="contact"`` bit for bit
    (tests/test_coil_learning.py). ``store_dir``: a directory of SQLite stores, one per arm
    (``<search>-<cost>[-L<gain>]_<σ_p>_<runs>x<J>_seed<seed>.sqlite``; the true-cost arm under the
    name ``r2r compare-searches --store-dir`` gives it, ``bo_<σ_p>_<runs>x<J>_seed<seed>.sqlite``), so
    an interrupted comparison resumes and the arms of an earlier one are read, not recomputed.
    ``ilc_check``: with ILC arms, also evaluate the ILC convergence condition on the valve
    (:func:`ilc_convergence`, about 30 s; its ρ and norm per gain go into the rows).
    ``ideal_runs`` (default: ``adaptive_runs``; 0: left out): the bounds of a perfect model estimator
    (:func:`ideal_estimator_study`, store ``ideal_<σ_p>_<runs>x<j>_seed<seed>.sqlite``) over the first
    ``ideal_runs`` runs and j = the adaptive comparison's commutation, each beside R2R-BO's running
    average over the same runs."""
    from pathlib import Path

    from .chapter4 import current_setup, r2r_study

    setup = current_setup()
    adaptive_runs = runs if adaptive_runs is None else int(adaptive_runs)
    ilc_runs = runs if ilc_runs is None else int(ilc_runs)
    ideal_runs = min(adaptive_runs if ideal_runs is None else int(ideal_runs), runs)
    if store_dir is not None:
        Path(store_dir).mkdir(parents=True, exist_ok=True)

    def store(name, sp, n, J):
        return None if store_dir is None else Path(store_dir) / f"{name}_{sp:g}_{n}x{J}_seed{seed}.sqlite"

    dask_kw = {k: kw[k] for k in ("workers", "scheduler", "local", "local_workers") if k in kw}
    rows, figure, walls = [], {}, {}
    convergence = ilc_convergence(setup, ilc_gains) if ilc_check and ilc_runs > 0 and any(ilc_gains) else {}
    for sp in sigmas:
        arms, results = {}, {}
        res = r2r_study(
            "bo",
            input="current",
            runs=runs,
            commutations=commutations,
            sigma_p=sp,
            seed=seed,
            setup=setup,
            progress=False,
            store=store("bo", sp, runs, commutations),
            **dask_kw,
        )
        arms["contact"], results["contact"] = summarize_true(res), res
        walls[f"contact {sp:g}"] = res.wall_time
        res = coil_study(
            "smoother",
            runs=runs,
            commutations=commutations,
            sigma_p=sp,
            seed=seed,
            setup=setup,
            progress=False,
            store=store("bo-smoother", sp, runs, commutations),
            **kw,
        )
        arms["smoother"], results["smoother"] = summarize_true(res), res
        walls[f"smoother {sp:g}"] = res.wall_time
        if adaptive_runs > 0:
            res = coil_study(
                "contact",
                search="adaptive",
                runs=adaptive_runs,
                commutations=adaptive_commutations,
                sigma_p=sp,
                seed=seed,
                setup=setup,
                progress=False,
                store=store("adaptive-contact", sp, adaptive_runs, adaptive_commutations),
                **kw,
            )
            arms["adaptive"], results["adaptive"] = summarize_true(res), res
            walls[f"adaptive {sp:g}"] = res.wall_time
        if ideal_runs > 0:
            j_ideal = min(ADAPTIVE_AT, adaptive_commutations, commutations)
            res = ideal_estimator_study(
                runs=ideal_runs,
                commutations=j_ideal,
                sigma_p=sp,
                seed=seed,
                setup=setup,
                progress=False,
                store=store("ideal", sp, ideal_runs, j_ideal),
                **dask_kw,
            )
            results["ideal"] = res
            walls[f"ideal {sp:g}"] = res.wall_time
        for g in ilc_gains if ilc_runs > 0 else ():
            res = coil_study(
                "contact",
                search="ilc",
                runs=ilc_runs,
                commutations=commutations,
                sigma_p=sp,
                seed=seed,
                setup=setup,
                progress=False,
                search_extra={"gain": float(g)},
                store=store(f"ilc-contact-L{g:g}", sp, ilc_runs, commutations),
                **kw,
            )
            arms[f"ILC L = {g:g} A/m"], results[f"ilc {g:g}"] = summarize_true(res), res
            walls[f"ilc {g:g} {sp:g}"] = res.wall_time
        figure[f"{sp:g}"] = arms
        if progress is not None:
            progress(len(figure), len(sigmas))
        for op in OPERATIONS:
            true_ra = arms["contact"][op]["mean"][-1]
            sm_ra = arms["smoother"][op]["mean"][-1]
            row = {
                "sigma_p": sp,
                "operation": op,
                "true_cost_bo": true_ra,
                "smoother_cost_bo": sm_ra,
                "ratio": sm_ra / true_ra,
                "smoother_within": bool(sm_ra / true_ra <= WITHIN_FACTOR),
                "flagged": arms["smoother"]["flagged"],
            }
            if "adaptive" in arms:
                j = min(ADAPTIVE_AT, adaptive_commutations, commutations)
                ad = np.asarray(arms["adaptive"][op]["mean"])[j - 1]
                bo = arms["contact"][op]["mean"][j - 1]
                c = np.asarray(results["adaptive"][f"{op}_cost"])
                row.update(
                    {
                        "j_adaptive": j,
                        "bo_at_j": bo,
                        "adaptive_at_j": float(ad),
                        "adaptive_below_bo": bool(ad < bo),
                        "adaptive_commutations": int(c.shape[1]),
                        "adaptive_worst_cost": float(np.max(c)),
                        "adaptive_failed": int(np.sum(c >= FAILURE_COST)),
                        "adaptive_runs_failed": int(np.sum(np.any(c >= FAILURE_COST, axis=1))),
                        "adaptive_last10": float(np.mean(c[:, -10:])),
                        "adaptive_first": float(np.mean(c[:, 0])),
                    }
                )
            if "ideal" in results:
                n_i, j_i = np.shape(results["ideal"][f"{op}_nominal"])
                bo_costs = np.asarray(results["contact"][f"{op}_cost"])[:n_i, :j_i]
                row.update(
                    {
                        "ideal_runs": n_i,
                        "j_ideal": j_i,
                        "ideal_bo_at_j": float(np.mean(bo_costs)),
                        **{f"ideal_{k}_at_j": float(np.mean(results["ideal"][f"{op}_{k}"])) for k in IDEAL_ARMS},
                        "ideal_clipped": int(np.sum(results["ideal"][f"{op}_clipped"])),
                    }
                )
                if "adaptive" in results:
                    row["ideal_adaptive_at_j"] = float(
                        np.mean(np.asarray(results["adaptive"][f"{op}_cost"])[:n_i, :j_i])
                    )
            for g in ilc_gains if ilc_runs > 0 else ():
                row[f"ilc_{g:g}"] = arms[f"ILC L = {g:g} A/m"][op]["mean"][-1]
                if float(g) in convergence.get(op, {}).get("gains", {}):
                    c = convergence[op]["gains"][float(g)]
                    row[f"ilc_rho_{g:g}"], row[f"ilc_norm_{g:g}"] = c["spectral_radius"], c["norm"]
            rows.append(row)
    return {
        "rows": rows,
        "figure": figure,
        "ilc_convergence": convergence,
        "settings": {
            "runs": runs,
            "commutations": commutations,
            "adaptive_runs": adaptive_runs,
            "adaptive_commutations": adaptive_commutations,
            "ilc_gains": list(ilc_gains),
            "ilc_runs": ilc_runs,
            "ideal_runs": ideal_runs,
            "sigmas": list(sigmas),
            "seed": seed,
            "wall_time": walls,
        },
    }


def coil_learning_report(ctx):
    """Report entry (section X): learning from the coil signals, with the issue's criteria."""
    from ..plotting import plot_coil_learning

    kw = ctx.pick(
        dict(
            runs=1,
            commutations=30,
            sigmas=(1e-3,),
            adaptive_runs=1,
            adaptive_commutations=10,
            ilc_gains=(100.0,),
            ilc_runs=1,
        ),
        dict(runs=6, commutations=200, sigmas=(1e-3, 1e-2), adaptive_runs=2, ilc_gains=(0.0, 30.0, 100.0), ilc_runs=2),
        dict(runs=500, commutations=200, sigmas=(1e-3, 1e-2), adaptive_commutations=200),
    )
    # the smoke size (1-2 runs) shows the numbers without a verdict: the criteria need the runs
    judged = "none" if ctx.size == "smoke" else "at_most"
    study = comparison(
        **kw,
        ilc_check=ctx.size != "smoke",
        workers=ctx.workers,
        scheduler=ctx.scheduler,
        local="inline" if ctx.size == "smoke" else "processes",
    )
    ctx.table("rows", study["rows"])
    st = study["settings"]
    for r in study["rows"]:
        ctx.compare(
            f"sigma_p = {r['sigma_p']:g}, {r['operation']}: smoother-cost / true-cost R2R-BO running average at "
            f"j = {st['commutations']}",
            WITHIN_FACTOR,
            r["ratio"],
            "",
            criterion=judged,
            source="issue target: smoother-cost R2R-BO within 2x of true-cost R2R-BO",
            note=f"{st['runs']} runs; true cost of both; {r['flagged']} operations flagged",
        )
        if "adaptive_at_j" in r:
            ctx.compare(
                f"sigma_p = {r['sigma_p']:g}, {r['operation']}: model-adaptive R2R running average at j = "
                f"{r['j_adaptive']} (R2R-BO's as the bound)",
                r["bo_at_j"],
                r["adaptive_at_j"],
                "m²/s²",
                criterion=judged,
                source="issue target: model-adaptive R2R below R2R-BO at j = 50",
                note=f"{st['adaptive_runs']} runs x {r['adaptive_commutations']} commutations: worst single cost "
                f"{r['adaptive_worst_cost']:.3g} m²/s², {r['adaptive_failed']} failed commutations in "
                f"{r['adaptive_runs_failed']} runs; mean of the last 10 {r['adaptive_last10']:.3g} m²/s²",
            )
        if "ideal_unit_at_j" in r:
            ctx.compare(
                f"sigma_p = {r['sigma_p']:g}, {r['operation']}: a perfect model estimator (the unit's true theta "
                f"through the adaptive search's feedforward), mean cost over j = 1..{r['j_ideal']} (R2R-BO's beside it)",
                r["ideal_bo_at_j"],
                r["ideal_unit_at_j"],
                "m²/s²",
                criterion="none",
                source="the bound of model-adaptive R2R (ideal_estimator_study), beyond the issue",
                note=f"{r['ideal_runs']} runs; nominal theta {r['ideal_nominal_at_j']:.3g}, each commutation's true "
                f"theta {r['ideal_commutation_at_j']:.3g}; the whole theta in the feedforward: the unit's "
                f"{r['ideal_unit_full_at_j']:.3g}, each commutation's {r['ideal_commutation_full_at_j']:.3g} m²/s²",
            )
    for r in study["rows"]:
        for g in st["ilc_gains"]:
            ctx.compare(
                f"sigma_p = {r['sigma_p']:g}, {r['operation']}: ILC (L = {g:g} A/m) running average at "
                f"j = {st['commutations']} (R2R-BO's beside it)",
                r["true_cost_bo"],
                r[f"ilc_{g:g}"],
                "m²/s²",
                criterion="none",
                source="issue: ILC running cost at j = 200 reported against R2R-BO, with its learning gain's effect",
                note=f"{st['ilc_runs']} runs"
                + (
                    f"; on the valve rho(Q(I - L G)) = {r[f'ilc_rho_{g:g}']:.4f}, ||Q(I - L G)||_2 = {r[f'ilc_norm_{g:g}']:.3f}"
                    if f"ilc_rho_{g:g}" in r
                    else ""
                ),
            )
    ctx.figure(
        plot_coil_learning(study["figure"]),
        "running_cost",
        "beyond the thesis",
        "running average true cost (4.76) of R2R-BO on the true and on the smoother cost, and of model-adaptive R2R",
        None,
        note=f"{st['runs']} runs x {st['commutations']} commutations (adaptive: {st['adaptive_runs']} x "
        f"{st['adaptive_commutations']}), the same plants and seeds",
    )
