"""Run-to-run studies of Chapter 4 and Appendices B, C on the Monte Carlo engine.

* Fig. 4.2 — current input (flatness feedforward on POS trajectories, d = 6 after the dimension
  reduction), R2R-BO / R2R-NM / R2R-PS (and the optuna baseline), N runs × J commutations per σ_p:
  mean and 25-75 % band of the running average cost (4.76) for making and breaking.
* Figs. B.3-B.4 — voltage input (bang-bang (B.1), Table B.1 valve, k_eddy = 0, diode), noise on
  the position limits (B.7) of standard deviation σ_z; R2R-BO in its preliminary form (B.2).
* Fig. C.7 — R2R-BO with the full (d = 9) against the reduced (d = 6) decision vector.

Every run is one simulated unit (its own unit-to-unit draw (4.74)-(4.75)) controlled for J
commutations; runs are independent and seeded by the engine (:func:`run_study`).
"""

from __future__ import annotations

import copy
import math
import time
from functools import lru_cache

import numpy as np

from ..errors import ParameterError
from .published import THESIS_REDUCED_DIM

__all__ = [
    "nominal_actuator",
    "actuator_spec",
    "current_setup",
    "voltage_setup",
    "r2r_task",
    "r2r_study",
    "summarize",
    "experiment_study",
    "experiment_task",
    "improvements",
    "uncontrolled_making_input",
    "search_options",
    "make_parametrizations",
    "input_sensitivity",
    "HYBRID_OPTIONS",
]

OPERATIONS = ("making", "breaking")


def nominal_actuator(name="thesis-table-3.1"):
    """The valve of a run-to-run study or session: a preset name, an actuator file, a parameter set
    or its :meth:`~softlanding.model.ActuatorParameters.as_dict` mapping (as a setup stores it).

    ``thesis-table-3.1`` gets z_max = 1.4 mm, the stroke the thesis' run-to-run and sliding-mode
    studies use with Table 3.1; any other preset name or file is loaded as it is.
    """
    from ..model import ActuatorParameters, load_actuator

    if isinstance(name, ActuatorParameters):
        return name
    if isinstance(name, (dict, tuple)):
        return ActuatorParameters.from_dict({k: v for k, v in dict(name).items() if v is not None})
    a = load_actuator(name)
    return a.with_overrides(z_max=1.4e-3) if name == "thesis-table-3.1" else a


def actuator_spec(actuator) -> str | dict:
    """What a setup stores of its valve: a preset name or file path as given, a parameter set as its
    plain mapping (JSON-able, so that a session file records the valve itself)."""
    from ..model import ActuatorParameters

    return actuator.as_dict() if isinstance(actuator, ActuatorParameters) else actuator


def _key(spec):
    """Hashable form of a setup's actuator (the cache key of the reference trajectories)."""
    return tuple(sorted(spec.items())) if isinstance(spec, dict) else spec


#: POS cost weights (w1, w2, w3) in SI of the Section 4.5.1 reference trajectories. The thesis says
#: Chapter 4 uses Table 3.2, whose weights are uncertain (docs/thesis-corrections.md#c-t3-2-weights).
#: Table 3.3 pins w3 (energy) only
#: loosely at small values: its POS figures stay within 10 % for w3 ≤ 10 (checked with w2 = w3) and
#: drift to +10-22 % at w3 = 20, +15-30 % at w3 = 30. Appendix C.1 pins it from the other side: with
#: w3 = 1 Algorithm 4.4 cannot remove k_eddy (its sensitivity spikes where the POS flux falls to ~0);
#: at w3 = 30 (not yet at 20) it removes exactly R_c0, k_eddy, k_sp# in the thesis' order, and the
#: first replacement vectors match (C.1)-(C.2) within 0.013 in y0 … N# (control/reduction.py). No
#: single w3 reproduces both anchors; Chapter 3 keeps (1e6, 1, 1), the run-to-run setting uses
#: (1e6, 1, 30).
R2R_REFERENCE_WEIGHTS = (1e6, 1.0, 30.0)


@lru_cache(maxsize=8)
def _pos_reference(actuator_name: str, operation: str, weights: tuple = R2R_REFERENCE_WEIGHTS):
    from ..control.flatness import MotionReference
    from ..design.optimal import solve_optimal

    a = nominal_actuator(actuator_name)
    return MotionReference.from_optimal(solve_optimal(a, operation, "pos", weights=tuple(weights)))


def nominal_parametrization(
    operation: str, *, actuator: str = "thesis-table-3.1", weights: tuple = R2R_REFERENCE_WEIGHTS
):
    """The d = 9 input function (4.57)-(4.62) of Section 4.5.1 on the POS reference of ``operation``."""
    from ..control.flatness import CurrentParametrization

    return CurrentParametrization.for_actuator(
        nominal_actuator(actuator), _pos_reference(_key(actuator_spec(actuator)), operation, tuple(weights))
    )


def current_setup(
    *,
    reduce: str = "thesis",
    actuator: str = "thesis-table-3.1",
    tol: float = 1e-3,
    min_flux_fraction: float = 0.0,
    weights: tuple = R2R_REFERENCE_WEIGHTS,
) -> dict:
    """Input-function definition of Section 4.5.1 as plain (picklable) data.

    The result is computed once per process for each valve and setting (Algorithm 4.4 takes seconds:
    about a hundred constrained least-squares problems) and handed out as a fresh deep copy, so a
    caller may change what it gets.

    ``reduce``: ``"thesis"`` runs Algorithm 4.4 (χ_tol = ``tol``) and stops at the thesis' d = 6
    (on the Section 4.5.1 setting it removes R_c0, k_eddy, k_sp#, the Appendix C.1 order, each
    within the tolerance); ``"auto"`` lets Algorithm 4.4 run until no variable is removable
    (here it also removes y0 / y_f: d = 5); ``"none"`` keeps d = 9. ``weights``: POS weights of the
    reference trajectories (:data:`R2R_REFERENCE_WEIGHTS`). ``min_flux_fraction``: see
    :func:`softlanding.control.reduction.sensitivities` (0 = the thesis' reading).
    """
    if reduce not in ("thesis", "auto", "none"):
        raise ParameterError(f"reduce = {reduce!r}: use thesis, auto or none")
    spec = actuator_spec(actuator)
    key = (_key(spec), reduce, float(tol), float(min_flux_fraction), tuple(float(w) for w in weights))
    if key not in _SETUPS:
        if len(_SETUPS) >= 8:
            _SETUPS.pop(next(iter(_SETUPS)))
        _SETUPS[key] = _current_setup(spec, reduce, tol, min_flux_fraction, tuple(weights))
    return copy.deepcopy(_SETUPS[key])


#: :func:`current_setup`'s results in this process, oldest first (at most 8 kept).
_SETUPS: dict = {}


def _current_setup(actuator, reduce, tol, min_flux_fraction, weights) -> dict:
    from ..control.reduction import reduce_dimension

    out = {
        "input": "current",
        "actuator": actuator,
        "reduce": reduce,
        "reference_weights": list(weights),
        "operations": {},
    }
    for op in OPERATIONS:
        p = nominal_parametrization(op, actuator=actuator, weights=weights)
        ref = p.reference
        steps = []
        if reduce != "none":
            r = reduce_dimension(
                p, tol, min_dim=THESIS_REDUCED_DIM if reduce == "thesis" else 1, min_flux_fraction=min_flux_fraction
            )
            p = r.parametrization
            steps = [s.as_dict() for s in r.steps]
        out["operations"][op] = {
            "reference": {k: getattr(ref, k) for k in ("time", "z", "v", "a", "jerk")},
            "theta_nom": p.theta_nom,
            "theta_lb": p.theta_lb,
            "theta_ub": p.theta_ub,
            "gap": p.gap,
            "active": list(p.active),
            "hold_current": p.hold_current,
            "reduction": steps,
        }
    return out


def voltage_setup(*, actuator: str = "thesis-table-B.1", tau_max: float = 3e-3) -> dict:
    """Appendix B: bang-bang (B.1) on the Table B.1 valve."""
    a = nominal_actuator(actuator).require("supply")
    return {
        "input": "voltage",
        "actuator": actuator_spec(actuator),
        "u_min": a.u_min,
        "u_max": a.u_max,
        "tau_max": tau_max,
    }


def make_parametrizations(setup: dict) -> dict:
    from ..control.flatness import CurrentParametrization, MotionReference
    from ..control.r2r import BangBangParametrization

    if setup["input"] == "voltage":
        return {op: BangBangParametrization(op, setup["u_min"], setup["u_max"], setup["tau_max"]) for op in OPERATIONS}
    out = {}
    for op, d in setup["operations"].items():
        r = d["reference"]
        ref = MotionReference(r["time"], r["z"], r["v"], r["a"], r["jerk"], op, "POS")
        out[op] = CurrentParametrization(
            ref, d["theta_nom"], d["theta_lb"], d["theta_ub"], d["gap"], d["active"], hold_current=d["hold_current"]
        )
    return out


#: Switching rule and simplex of R2R-BO→NM (:mod:`softlanding.control.search.hybrid`): relative
#: expected improvement below 0.02 for 3 decisions, or half of the horizon spent in BO; simplex
#: circumradius 0.04 GP length scales (0.02 with l = 0.5). Chosen by the sweep of
#: :func:`softlanding.thesis.search_comparison.hybrid_sweep` (docs/searches.md): switching early
#: (threshold 0.1-0.4: after 16-40 commutations) or with a simplex of the length scale itself
#: leaves the hybrid above R2R-BO in making.
HYBRID_OPTIONS = {"threshold": 0.02, "patience": 3, "bo_fraction": 0.5, "radius_scale": 0.04}


def search_options(search: str, input: str, dim: int) -> dict:
    """Constants of Section 4.5.2 ((4.63)-(4.70)) and Appendix B.2 ((B.2)-(B.6))."""
    if input == "current":
        lo, hi = -np.ones(dim), np.ones(dim)
        opts = {
            "bo": {},
            "ps": {"step": 1.0, "step_min": 1e-3, "step_max": 2.0},
            "nm": {"radius": 1.0},
            "baseline": {},
            # R2R-BO→NM (docs/searches.md): BO with its (4.63)-(4.70) constants, then NM
            "hybrid": dict(HYBRID_OPTIONS),
            "sens": {"radius": 1.0, "energy": 0.99},
            "ac": {"step": 0.5, "step_min": 1e-3, "step_max": 2.0, "energy": 0.99},
            "adaptive": {},
            "ilc": {},
        }[search]
    else:
        if search in ("adaptive", "ilc"):
            raise ParameterError(
                f"search {search!r} learns the flatness feedforward from the records: use the current input"
            )
        lo, hi = np.zeros(dim), np.ones(dim)
        # Appendix B.2 specifies m, l, σ_f "for each case" without values. Chosen by small tuning
        # runs (3-6 units × 200 commutations, σ_z = 1e-6 and 2e-5 m): the soft-landing valley of
        # (B.1) is about 0.05 wide in χ1 and much wider in χ2 (cost maps of the nominal valve,
        # tests/test_chapter4.py), so l = (0.05, 0.2); a prior mean near the uncontrolled cost
        # (≈ 2.5 making, 1.2 breaking) keeps the expected improvement from sending the search
        # across the flat plateaus where the armature lands uncontrolled. (Default l = 0.5 and m
        # from the first cost gave running averages of 0.6-1.3 m²/s² at j = 200, l = 0.1 about 0.15.)
        opts = {
            "bo": {
                "preliminary": True,
                "initial_points": [[0.5, 0.5]],
                "length_scale": [0.05, 0.2],
                "prior_mean": 2.0,
                "signal_std": 1.0,
            },
            "ps": {"step": 0.25, "step_min": 1e-3, "step_max": 1.0},
            "nm": {"radius": 0.5},
            "baseline": {},
            "hybrid": {
                "preliminary": True,
                "initial_points": [[0.5, 0.5]],
                "length_scale": [0.05, 0.2],
                "prior_mean": 2.0,
                "signal_std": 1.0,
                **HYBRID_OPTIONS,
            },
            "sens": {"radius": 0.5},
            "ac": {"step": 0.25, "step_min": 1e-3, "step_max": 1.0},
        }[search]
    return {"lower": lo, "upper": hi, **opts}


def make_searches(
    search: str, input: str, params: dict, horizon: int, seed: int, extra: dict | None = None, *, actuator=None
) -> dict:
    """One search per operation with the constants of :func:`search_options` (making seeded
    ``seed``, breaking ``seed + 1``); ``extra`` overrides options of both. ``actuator``: the
    nominal valve, which the ``adaptive`` search needs for its model
    (:class:`softlanding.control.search.adaptive.FluxLinkageModel`)."""
    from ..control.search import SENSITIVITY_SEARCHES, make_search

    out = {}
    for k, op in enumerate(OPERATIONS):
        dim = params[op].dim
        o = search_options(search, input, dim)
        o.update(extra or {})
        if search in SENSITIVITY_SEARCHES and "sensitivity" not in o and "fisher" not in o:
            o["sensitivity"] = input_sensitivity(params[op])
        lo, hi = o.pop("lower"), o.pop("upper")
        out[op] = make_search(search, dim, lo, hi, horizon=int(horizon), seed=seed + k, **o)
        if search == "adaptive":
            from ..control.search.adaptive import FluxLinkageModel

            if actuator is None:
                raise ParameterError("search 'adaptive' needs the nominal valve: make_searches(..., actuator=...)")
            out[op].bind(FluxLinkageModel(actuator, params[op]))
    return out


def input_sensitivity(param):
    """χ ↦ ∂U/∂χ of an input function for the searches that use it (``sens``, ``ac``): the central
    differences of :func:`softlanding.control.reduction.sensitivities` for the current input,
    ``None`` for the bang-bang voltage input (its sensitivities are impulses at the switching
    instants; those searches then use the coordinate axes)."""
    from ..control.flatness import CurrentParametrization
    from ..control.reduction import sensitivities

    if not isinstance(param, CurrentParametrization):
        return None
    return _Sensitivity(param, sensitivities)


class _Sensitivity:
    """Picklable χ ↦ ∂U/∂χ of one current parametrization (a Monte Carlo task ships it)."""

    def __init__(self, param, fn):
        self.param, self.fn = param, fn

    def __call__(self, chi):
        return self.fn(self.param, chi=chi)[0]


def r2r_task(
    indices,
    rng_seeds,
    *,
    setup: dict,
    search: str,
    commutations: int,
    sigma_p: float = 1e-3,
    sigma_z: float = 1e-6,
    observation_noise: float = 0.0,
    study_seed: int = 0,
    search_extra: dict | None = None,
    lockstep: bool = True,
) -> dict:
    """Monte Carlo task: one R2R session (J commutations, making and breaking) per run.

    Returns per run the cost arrays ``making_cost``, ``breaking_cost`` (runs × J) [m²/s²] and the
    wall time spent in its session, ``search_time`` [s].

    ``lockstep`` (default): the runs of the chunk advance commutation by commutation together
    (:func:`softlanding.control.r2r.run_lockstep`: their inputs generated together, the
    simulations of a commutation one compiled batch); the costs are those of the runs one after
    the other (``lockstep=False``), bit for bit, and ``search_time`` is the chunk's wall time shared
    equally among its runs. The searches that learn from the records (``adaptive``, ``ilc``) run one
    after the other.
    """
    from ..control.r2r import R2RLoop, SimulatedPlant, run_lockstep

    params = make_parametrizations(setup)
    a = nominal_actuator(setup["actuator"])
    n = len(indices)
    J = int(commutations)
    out = {f"{op}_cost": np.zeros((n, J)) for op in OPERATIONS}
    out["search_time"] = np.zeros(n)
    loops = []
    for r, (run, seeds) in enumerate(zip(indices, rng_seeds)):
        run_seed = int(np.random.SeedSequence(seeds).generate_state(1)[0])
        if setup["input"] == "voltage":
            plant = SimulatedPlant(
                a, sigma_z=sigma_z, unit_spread=0.0, seed=study_seed, run=int(run), observation_noise=observation_noise
            )
        else:
            plant = SimulatedPlant(
                a,
                sigma_p=sigma_p,
                seed=study_seed,
                run=int(run),
                observation_noise=observation_noise,
                **_record_plant(search),
            )
        searches = make_searches(search, setup["input"], params, J, run_seed, search_extra, actuator=a)
        loops.append(R2RLoop(params, searches, plant))
    if lockstep and not _record_plant(search):
        t0 = time.perf_counter()
        costs = run_lockstep(loops, J)
        out["search_time"][:] = (time.perf_counter() - t0) / max(n, 1)
    else:
        costs = []
        for r, loop in enumerate(loops):
            t0 = time.perf_counter()
            costs.append(loop.run(J))
            out["search_time"][r] = time.perf_counter() - t0
    for r, c in enumerate(costs):
        for op in OPERATIONS:
            out[f"{op}_cost"][r] = c[op]
    return out


def _record_plant(search: str) -> dict:
    """Plant options of a search that learns from the records (``adaptive``): the board's record
    (probe noise 2 mA, Section 6.4.3); none for the others."""
    if search not in ("adaptive", "ilc"):
        return {}
    from ..control.sensorless import Measurement

    return {"measurement": Measurement(sigma_current=2e-3)}


def r2r_study(
    search: str = "bo",
    *,
    input: str = "current",
    runs: int = 500,
    commutations: int = 200,
    sigma_p: float = 1e-3,
    sigma_z: float = 1e-6,
    seed: int = 0,
    reduce: str = "thesis",
    chunk_size: int | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    local: str = "processes",
    local_workers: int | None = None,
    store=None,
    progress: bool = True,
    setup: dict | None = None,
    search_extra: dict | None = None,
):
    """Run one R2R Monte Carlo study (one search, one σ_p or σ_z) on :func:`run_study`."""
    from ..sim.montecarlo import run_study

    if input not in ("current", "voltage"):
        raise ParameterError(f"input = {input!r}: use current or voltage")
    if setup is None:
        setup = current_setup(reduce=reduce) if input == "current" else voltage_setup()
    if chunk_size is None:
        chunk_size = max(1, min(25, math.ceil(runs / 4)))
    params = {
        "setup": setup,
        "search": search,
        "commutations": int(commutations),
        "sigma_p": float(sigma_p),
        "sigma_z": float(sigma_z),
        "study_seed": int(seed),
        "search_extra": dict(search_extra or {}),
    }
    desc = {
        "study": "r2r",
        "search": search,
        "input": input,
        "runs": runs,
        "commutations": commutations,
        "sigma_p": sigma_p,
        "sigma_z": sigma_z,
        "reduce": reduce if input == "current" else None,
    }
    return run_study(
        r2r_task,
        runs,
        seed,
        chunk_size=chunk_size,
        params=params,
        workers=workers,
        scheduler=scheduler,
        local=local,  # ignored by run_study when workers or scheduler is given (dask)
        local_workers=local_workers,
        store=store,
        progress=progress,
        description=desc,
    )


def summarize(result) -> dict:
    """Per operation: mean, p25 and p75 of the running average cost (4.76) at every commutation."""
    from ..control.r2r import running_average

    out = {}
    for op in OPERATIONS:
        ra = running_average(result[f"{op}_cost"])
        out[op] = {
            "mean": ra.mean(axis=0).tolist(),
            "p25": np.percentile(ra, 25, axis=0).tolist(),
            "p75": np.percentile(ra, 75, axis=0).tolist(),
        }
    return out


def summarize_groups(result, group: int = 5) -> dict:
    """Per operation: mean, p25 and p75 of the costs ψ pooled over blocks of ``group`` commutations
    of all runs (Fig. B.3: R2R-PS spends 5 commutations per iteration, so the thesis groups the costs
    5 by 5; each point pools runs × ``group`` costs). ``last`` is the last commutation (1-based) of
    each block; a trailing incomplete block is dropped."""
    if int(group) < 1:
        raise ParameterError(f"group = {group!r}: give a positive number of commutations")
    group = int(group)
    out = {}
    for op in OPERATIONS:
        c = np.asarray(result[f"{op}_cost"], dtype=float)
        n = c.shape[1] // group
        blocks = c[:, : n * group].reshape(c.shape[0], n, group).transpose(1, 0, 2).reshape(n, -1)
        out[op] = {
            "last": [(k + 1) * group for k in range(n)],
            "mean": blocks.mean(axis=1).tolist(),
            "p25": np.percentile(blocks, 25, axis=1).tolist(),
            "p75": np.percentile(blocks, 75, axis=1).tolist(),
        }
    return out


# ------------------------------------------------------------------ Section 4.5.4, simulated counterpart
def _offset_plant(plant, offset: int):
    """A plant whose commutation j is commutation j + offset of ``plant`` (a new session on the
    same unit: same unit-to-unit draw, fresh cycle-to-cycle perturbations)."""
    from ..control.r2r import Plant

    class OffsetPlant(Plant):
        def evaluate(self, commutation, inp):
            return plant.evaluate(commutation + offset, inp)

        def describe(self):
            return {**plant.describe(), "commutation_offset": int(offset)}

    return OffsetPlant()


def uncontrolled_making_input(voltage: float = 60.0, duration: float = 0.02):
    """Square voltage pulse 0 → ``voltage`` [V] held for ``duration`` [s]: the noncontrolled
    making of Section 4.5.4 ("squared voltage signals of 0 and 60 V")."""
    from ..control.r2r import CommutationInput

    if not (math.isfinite(voltage) and voltage > 0):
        raise ParameterError(f"uncontrolled voltage = {voltage!r} V: give a positive voltage")
    return CommutationInput(
        "making", "voltage", np.array([0.0, duration]), np.array([voltage, voltage]), "previous", float(duration), 0.0
    )


def experiment_task(
    indices,
    rng_seeds,
    *,
    setup: dict,
    search: str,
    commutations: int,
    sessions: int,
    sigma_p: float = 1e-3,
    uncontrolled_voltage: float = 60.0,
    uncontrolled_cycles: int = 10,
    observation_noise: float = 0.0,
    study_seed: int = 0,
    smoother: dict | None = None,
) -> dict:
    """Monte Carlo task of the Section 4.5.4 counterpart: run k is session ``k % sessions`` on unit
    ``k // sessions``. Returns the making costs (runs × J), normalized by the unit's mean
    uncontrolled making cost (``uncontrolled_cycles`` square-voltage commutations), and that mean.

    ``smoother`` (``sigma_current``, ``adc_step``, ``Q`` per operation: the settings of
    :func:`softlanding.thesis.coil_learning.smoother_options`): the search sees the smoothed cost of
    the record the plant returns (:class:`softlanding.estimation.SmootherCost`); the costs
    returned are the true ones.
    """
    from ..control.r2r import R2RLoop, SimulatedPlant

    params = make_parametrizations(setup)
    a = nominal_actuator(setup["actuator"])
    J = int(commutations)
    n = len(indices)
    out = {
        "making_normalized": np.zeros((n, J)),
        "making_cost": np.zeros((n, J)),
        "uncontrolled_cost": np.zeros(n),
        "unit": np.zeros(n, dtype=np.int64),
        "session": np.zeros(n, dtype=np.int64),
    }
    pulse = uncontrolled_making_input(uncontrolled_voltage)
    rec = {}
    if smoother:
        from ..control.sensorless import Measurement
        from ..estimation import SmootherCost

        sc, adc = float(smoother["sigma_current"]), float(smoother["adc_step"])
        rec = {
            "measurement": Measurement(sigma_current=sc, adc_step=adc),
            "record_cost": SmootherCost.for_actuator(a, smoother["Q"], sigma_current=sc, adc_step=adc),
        }
    for r, (run, seeds) in enumerate(zip(indices, rng_seeds)):
        unit, session = divmod(int(run), int(sessions))
        run_seed = int(np.random.SeedSequence(seeds).generate_state(1)[0])
        plant = SimulatedPlant(a, sigma_p=sigma_p, seed=study_seed, run=unit, observation_noise=observation_noise)
        # the unit's noncontrolled reference: the same cycles for every session and search
        base = 1_000_000
        unc = np.mean([plant.evaluate(base + c, pulse).cost for c in range(int(uncontrolled_cycles))])
        searches = make_searches(search, "current", params, J, run_seed, actuator=a)
        if rec or search == "adaptive":
            seen = SimulatedPlant(a, sigma_p=sigma_p, seed=study_seed, run=unit, **(rec or _record_plant(search)))
            true = {op: [] for op in OPERATIONS}
            R2RLoop(
                params,
                searches,
                _offset_plant(seen, (session + 1) * 10 * J),
                on_evaluation=lambda j, op, chi, ev, s: true[op].append(ev.info["true_cost"]),
                on_stall="penalize",  # a study goes on past a decision whose records stay unusable
            ).run(J)
            c = true
        else:
            c = R2RLoop(params, searches, _offset_plant(plant, (session + 1) * 10 * J)).run(J)
        out["making_cost"][r] = c["making"]
        out["making_normalized"][r] = np.asarray(c["making"]) / unc
        out["uncontrolled_cost"][r] = unc
        out["unit"][r], out["session"][r] = unit, session
    return out


def experiment_study(
    search: str = "bo",
    *,
    units: int = 5,
    sessions: int = 10,
    commutations: int = 200,
    sigma_p: float = 1e-3,
    uncontrolled_voltage: float = 60.0,
    seed: int = 0,
    observation_noise: float = 0.0,
    workers: int | None = None,
    scheduler: str | None = None,
    local: str = "processes",
    store=None,
    progress: bool = True,
    setup: dict | None = None,
    smoother: dict | None = None,
):
    """Simulated counterpart of the experiments of Section 4.5.4 (Fig. 4.3): ``units`` perturbed
    valves ((4.74)-(4.75)), ``sessions`` R2R sessions of ``commutations`` each per valve and search,
    making costs normalized by the valve's mean uncontrolled cost (square pulse of
    ``uncontrolled_voltage`` V). The simulated cost is Σ v_c² (the lab's is the audio energy (4.77)),
    so the numbers are a counterpart, not a reproduction, of the measured improvements.
    """
    from ..sim.montecarlo import run_study

    for nm, v in (("units", units), ("sessions", sessions), ("commutations", commutations)):
        if int(v) < 1:
            raise ParameterError(f"{nm} = {v!r}: give at least 1")
    if setup is None:
        setup = current_setup()
    runs = int(units) * int(sessions)
    params = {
        "setup": setup,
        "search": search,
        "commutations": int(commutations),
        "sessions": int(sessions),
        "sigma_p": float(sigma_p),
        "uncontrolled_voltage": float(uncontrolled_voltage),
        "observation_noise": float(observation_noise),
        "study_seed": int(seed),
    }
    if smoother:  # only then: stores of the contact cost keep their parameters
        params["smoother"] = dict(smoother)
    desc = {
        "study": "r2r-experiment",
        "search": search,
        "units": units,
        "sessions": sessions,
        "commutations": commutations,
        "sigma_p": sigma_p,
        "uncontrolled_voltage": uncontrolled_voltage,
    }
    return run_study(
        experiment_task,
        runs,
        seed,
        chunk_size=max(1, min(10, math.ceil(runs / 4))),
        params=params,
        workers=workers,
        scheduler=scheduler,
        local=local,  # ignored by run_study when workers or scheduler is given (dask)
        store=store,
        progress=progress,
        description=desc,
    )


def improvements(result, firsts=(25, 50, 100, 200)) -> dict:
    """Average improvement 1 − mean normalized cost over the first N commutations (Section 4.5.4),
    and the normalized costs themselves for the Fig. 4.3 histograms."""
    y = np.asarray(result["making_normalized"])
    out = {}
    for N in firsts:
        if N <= y.shape[1]:
            vals = y[:, :N].ravel()
            out[int(N)] = {
                "improvement": float(1.0 - vals.mean()),
                "median_normalized": float(np.median(vals)),
                "normalized": vals,
            }
    return out
