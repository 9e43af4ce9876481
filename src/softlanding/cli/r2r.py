"""``softlanding r2r``: run-to-run control of Chapter 4 and Appendices B, C.

* ``r2r study`` — Monte Carlo comparison of a search (Fig. 4.2, Figs. B.3-B.4): running average
  cost (4.76) per commutation, mean and 25-75 % band, making and breaking;
* ``r2r run`` — a live, resumable session on a simulated plant or an external plant process
  (JSON lines, ``docs/r2r-plant-protocol.md``), state in SQLite committed per operation;
* ``r2r experiment`` — simulated counterpart of the valve experiments of Section 4.5.4 (Fig. 4.3);
* ``r2r reduce`` — the dimension reduction of Algorithm 4.4 step by step (Appendix C.1);
* ``r2r compare-searches`` — every search (with the BO→NM hybrid and the sensitivity-based ones)
  on Fig. 4.2's setting, the same plants and seeds (docs/searches.md).
* ``r2r coil-learning`` — R2R from the coil signals: smoother-based cost and model-adaptive R2R
  against R2R-BO on the Fig. 4.2 setting (docs/coil-learning.md).
"""

from __future__ import annotations

import math
from typing import Optional

import typer

r2r_app = typer.Typer(no_args_is_help=True, help="Run-to-run control (Chapter 4): studies, live sessions, reduction.")

from .common import _echo_json, actuator_option, friendly, needed_by, set_option  # noqa: E402
from .progress import progress_bar, quiet_option  # noqa: E402

_ACT_DEFAULT = (
    "default thesis-table-3.1 with z_max = 1.4e-3 m (current input, Section 4.5.1) or "
    "thesis-table-B.1 (voltage input, Appendix B); the reference trajectories, flatness "
    "feedforward, dimension reduction and bounds are derived from it"
)


def _actuator(actuator: Optional[str], set_, input: str):
    """The valve of a study or session, or None for the thesis' default (cached setups).

    Current input needs the RAM-FK core (reference, flatness feedforward (4.57)-(4.62)); voltage
    input the supply limits of the bang-bang signal (B.1).
    """
    from ..errors import SoftlandingError
    from ..model import apply_overrides
    from ..thesis.chapter4 import nominal_actuator

    if actuator is None and not set_:
        return None
    default = "thesis-table-3.1" if input == "current" else "thesis-table-B.1"
    try:
        a = nominal_actuator(actuator or default)
        a = apply_overrides(a, set_)
        a.require("fk")
        if input == "voltage":
            a.require("supply")
    except SoftlandingError as exc:
        raise needed_by(exc) from None
    return a


#: --cost: what the search sees (``contact``: the plant's cost; ``smoother``: Σ v̂_c² from the record)
COSTS = ("contact", "smoother")


def _cost_option():
    return typer.Option(
        "contact",
        "--cost",
        help="contact (the plant's cost: simulated sum of v_c^2, or the external plant's answer) | smoother "
        "(sum of squared contact velocities estimated by the extended RTS smoother from the returned record; "
        "current input; external plants: protocol 3)",
    )


def _sigma_current_option():
    return typer.Option(2e-3, "--sigma-current", help="--cost smoother: probe noise std of the current [A]")


def _adc_step_option():
    return typer.Option(0.0, "--adc-step", help="--cost smoother: ADC quantization step of the current [A] (0: none)")


def _check_cost(cost: str, input: str) -> None:
    from ..errors import ParameterError

    if cost not in COSTS:
        raise ParameterError(f"--cost {cost!r}: use one of {', '.join(COSTS)}")
    if cost == "smoother" and input != "current":
        raise ParameterError("--cost smoother needs --input current (the flatness feedforward of Chapter 4)")


def _setup(input: str, reduce: str, actuator=None, **kw):
    from ..thesis.chapter4 import current_setup, voltage_setup

    extra = {} if actuator is None else {"actuator": actuator}
    return current_setup(reduce=reduce, **extra, **kw) if input == "current" else voltage_setup(**extra)


def _derivation_lines(setup) -> list[str]:
    """What a current-input setup derived from its valve: reduction (Algorithm 4.4) and bounds."""
    from ..control.flatness import THETA_NAMES

    if setup["input"] != "current":
        return [f"bang-bang (B.1) between u_min = {setup['u_min']:g} V and u_max = {setup['u_max']:g} V"]
    lines = []
    for op, d in setup["operations"].items():
        kept = [THETA_NAMES[i] for i in d["active"]]
        removed = [s["removed"] for s in d["reduction"]]
        ref = d["reference"]
        lines.append(
            f"{op:9s} POS reference {1e3 * (ref['time'][-1] - ref['time'][0]):.3f} ms; Algorithm 4.4 "
            f"removed {', '.join(removed) or 'nothing'}; d = {len(kept)} ({', '.join(kept)})"
        )
    return lines


def _jsonable(setup):
    import numpy as np

    if isinstance(setup, dict):
        return {k: _jsonable(v) for k, v in setup.items()}
    if isinstance(setup, (list, tuple)):
        return [_jsonable(v) for v in setup]
    if isinstance(setup, np.ndarray):
        return setup.tolist()
    if isinstance(setup, np.generic):
        return setup.item()
    return setup


@r2r_app.command("study")
@friendly
def study(
    search: str = typer.Option("bo", help="bo | nm | ps | baseline | hybrid | sens | ac | adaptive | ilc"),
    input: str = typer.Option("current", help="current (flatness, Chapter 4) or voltage (bang-bang, App. B)"),
    actuator: Optional[str] = actuator_option(None, _ACT_DEFAULT),
    set_: Optional[list[str]] = set_option(),
    runs: int = typer.Option(500, help="Monte Carlo runs (simulated units)"),
    commutations: int = typer.Option(200, help="commutations J per run"),
    sigma_p: float = typer.Option(1e-3, "--sigma-p", help="cycle-to-cycle relative deviation (4.72)-(4.73)"),
    sigma_z: float = typer.Option(1e-6, "--sigma-z", help="voltage input: position-limit noise (B.7) [m]"),
    seed: int = typer.Option(0, help="study seed"),
    reduce: str = typer.Option("thesis", help="current input: thesis | auto | none (d = 9, Fig. C.7)"),
    scheduler: Optional[str] = typer.Option(None, help="dask scheduler address"),
    workers: Optional[int] = typer.Option(None, help="local dask workers"),
    processes: int = typer.Option(2, help="local worker processes (without dask)"),
    store: Optional[str] = typer.Option(None, help="SQLite store (resumable study)"),
    json_out: bool = typer.Option(False, "--json", help="print mean/p25/p75 per commutation as JSON"),
    plot: Optional[str] = typer.Option(None, help="write a Fig. 4.2-style PNG"),
    quiet: bool = quiet_option(),
    cost: str = _cost_option(),
    sigma_current: float = _sigma_current_option(),
    adc_step: float = _adc_step_option(),
    ilc_gain: float = typer.Option(
        30.0,
        "--ilc-gain",
        help="--search ilc: learning gain L [A/m] (30: the best of 0, 30, 100, 300 measured on the Fig. 4.2 setting)",
    ),
):
    """Monte Carlo R2R study of one search and one sigma_p (or sigma_z).

    With --cost smoother the search sees the smoothed cost; the running average printed is that of
    the true (simulated) cost of the same commutations.
    """
    import numpy as np

    from ..control.search import SEARCHES
    from ..errors import ParameterError
    from ..plotting.control import plot_running_cost
    from ..thesis.chapter4 import r2r_study, summarize

    if search not in SEARCHES:
        raise ParameterError(f"--search {search!r}: use one of {', '.join(SEARCHES)}")
    if input not in ("current", "voltage"):
        raise ParameterError(f"--input {input!r}: use current or voltage")
    _check_cost(cost, input)
    a = _actuator(actuator, set_, input)
    setup = None if a is None else _setup(input, reduce, a)
    with progress_bar(f"R2R-{search.upper()} runs", quiet=quiet or json_out) as bar:
        if cost != "contact" or search == "ilc":
            from ..thesis.coil_learning import coil_study

            res = coil_study(
                cost,
                search=search,
                runs=runs,
                commutations=commutations,
                sigma_p=sigma_p,
                sigma_current=sigma_current,
                adc_step=adc_step,
                seed=seed,
                setup=setup if setup is not None else _setup(input, reduce),
                search_extra={"gain": ilc_gain} if search == "ilc" else None,
                scheduler=scheduler,
                workers=workers,
                local_workers=processes,
                store=store,
                progress=bar,
            )
        else:
            res = r2r_study(
                search,
                input=input,
                runs=runs,
                commutations=commutations,
                sigma_p=sigma_p,
                sigma_z=sigma_z,
                seed=seed,
                reduce=reduce,
                scheduler=scheduler,
                workers=workers,
                local_workers=processes,
                store=store,
                progress=bar,
                setup=setup,
            )
    sm = summarize(res)
    if plot:
        plot_running_cost(
            {search: sm},
            plot,
            f"({input}, sigma_p = {sigma_p:g})" if input == "current" else f"(voltage, sigma_z = {sigma_z:g} m)",
        )
    if json_out:
        _echo_json(
            {
                "search": search,
                "input": input,
                "runs": runs,
                "commutations": commutations,
                "actuator": None if a is None else a.name,
                "sigma_p": sigma_p,
                "sigma_z": sigma_z if input == "voltage" else None,
                "seed": seed,
                "wall_time": res.wall_time,
                **sm,
                **(
                    {}
                    if cost == "contact"
                    else {"cost": cost, "flagged": int(np.sum(res["flagged"])), "sigma_current": sigma_current}
                ),
            }
        )
    else:
        if setup is not None:
            typer.echo(f"{a.name}: " + "; ".join(_derivation_lines(setup)))
        for op in ("making", "breaking"):
            m = sm[op]
            typer.echo(
                f"{op:9s} running average cost at j = {commutations}: mean {m['mean'][-1]:.4g} m²/s², "
                f"p25 {m['p25'][-1]:.4g}, p75 {m['p75'][-1]:.4g}"
            )
        if cost != "contact":
            typer.echo(
                f"the search saw the {cost} cost; the running averages above are of the true cost Σ v_c² "
                f"({int(np.sum(res['flagged']))} operations flagged)"
            )
        typer.echo(f"wall time {res.wall_time:.1f} s ({res.executor})")


@r2r_app.command("coil-learning")
@friendly
def coil_learning_cmd(
    runs: int = typer.Option(500, help="Monte Carlo runs (simulated units) of the R2R-BO arms"),
    commutations: int = typer.Option(200, help="commutations J per run"),
    sigma_p: Optional[list[float]] = typer.Option(
        None, "--sigma-p", help="cycle-to-cycle deviation(s) (4.72)-(4.73); repeatable (default 1e-3 and 1e-2)"
    ),
    adaptive_runs: Optional[int] = typer.Option(None, help="runs of model-adaptive R2R (default --runs; 0: none)"),
    adaptive_commutations: int = typer.Option(
        50,
        help="commutations of model-adaptive R2R (compared with R2R-BO at j = min(50, this); 200: the divergence check)",
    ),
    ilc_runs: Optional[int] = typer.Option(None, help="runs of each ILC arm (default --runs; 0: none)"),
    ideal_runs: Optional[int] = typer.Option(
        None,
        help="runs of the perfect-estimator bounds of model-adaptive R2R (default --adaptive-runs; 0: none)",
    ),
    ilc_gain: Optional[list[float]] = typer.Option(
        None, "--ilc-gain", help="ILC learning gain(s) L [A/m]; repeatable (default 0, 30, 100, 300)"
    ),
    store_dir: Optional[str] = typer.Option(
        None,
        "--store-dir",
        help="directory of SQLite stores, one per arm (resumable; compare-searches' BO stores are read)",
    ),
    seed: int = typer.Option(0, help="study seed"),
    scheduler: Optional[str] = typer.Option(None, help="dask scheduler address"),
    workers: Optional[int] = typer.Option(None, help="local dask workers"),
    processes: int = typer.Option(2, help="local worker processes (without dask)"),
    json_out: bool = typer.Option(False, "--json", help="print the rows and summaries as JSON"),
    plot: Optional[str] = typer.Option(None, help="write the running-cost figure (PNG/SVG/PDF)"),
    quiet: bool = quiet_option(),
):
    """Learning from the coil signals on the Fig. 4.2 setting: R2R-BO on the true against the smoother
    cost, model-adaptive R2R against R2R-BO at j = 50, and ILC per learning gain (docs/coil-learning.md)."""
    from ..errors import ParameterError
    from ..plotting.control import plot_coil_learning
    from ..thesis.coil_learning import ILC_GAINS, WITHIN_FACTOR, comparison

    for nm, v in (
        ("--runs", runs),
        ("--commutations", commutations),
        ("--adaptive-commutations", adaptive_commutations),
    ):
        if v < 1:
            raise ParameterError(f"{nm} {v!r}: give at least 1")
    for nm, v in (("--adaptive-runs", adaptive_runs), ("--ilc-runs", ilc_runs), ("--ideal-runs", ideal_runs)):
        if v is not None and v < 0:
            raise ParameterError(f"{nm} {v!r}: give 0 (none) or more runs")
    gains = tuple(ilc_gain) if ilc_gain else ILC_GAINS
    bad = [g for g in gains if not (math.isfinite(g) and g >= 0)]
    if bad:
        raise ParameterError(f"--ilc-gain {bad[0]!r}: give a learning gain L >= 0 [A/m]")
    sigmas = tuple(sigma_p) if sigma_p else (1e-3, 1e-2)
    with progress_bar("sigma_p settings", unit="settings", quiet=quiet or json_out) as bar:
        study = comparison(
            runs=runs,
            commutations=commutations,
            sigmas=sigmas,
            adaptive_runs=adaptive_runs,
            adaptive_commutations=adaptive_commutations,
            ilc_runs=ilc_runs,
            ilc_gains=gains,
            ideal_runs=ideal_runs,
            seed=seed,
            progress=bar,
            store_dir=store_dir,
            scheduler=scheduler,
            workers=workers,
            local_workers=processes,
        )
    if plot:
        plot_coil_learning(study["figure"], plot)
    if json_out:
        _echo_json(_jsonable(study))
        return
    for r in study["rows"]:
        line = (
            f"sigma_p = {r['sigma_p']:g} {r['operation']:9s} running average (true cost) at j = {commutations}: "
            f"true-cost BO {r['true_cost_bo']:.4g}, smoother-cost BO {r['smoother_cost_bo']:.4g} m²/s² "
            f"(ratio {r['ratio']:.2f}, target <= {WITHIN_FACTOR:g}; {r['flagged']} flagged)"
        )
        if "adaptive_at_j" in r:
            line += (
                f"; at j = {r['j_adaptive']}: model-adaptive {r['adaptive_at_j']:.4g} vs BO {r['bo_at_j']:.4g} "
                f"(over {r['adaptive_commutations']} commutations: worst single cost {r['adaptive_worst_cost']:.3g}, "
                f"{r['adaptive_failed']} failed commutations in {r['adaptive_runs_failed']} runs, "
                f"mean of the last 10 {r['adaptive_last10']:.3g} against {r['adaptive_first']:.3g} at j = 1)"
            )
        if "ideal_nominal_at_j" in r:
            line += (
                f"; perfect model estimator, mean cost over j = 1..{r['j_ideal']} of {r['ideal_runs']} runs "
                f"(R2R-BO {r['ideal_bo_at_j']:.4g}"
                + (f", model-adaptive {r['ideal_adaptive_at_j']:.4g}" if "ideal_adaptive_at_j" in r else "")
                + f"): nominal {r['ideal_nominal_at_j']:.4g}, true theta of the unit {r['ideal_unit_at_j']:.4g}"
                f" (whole theta {r['ideal_unit_full_at_j']:.4g}), of each commutation {r['ideal_commutation_at_j']:.4g}"
                f" (whole theta {r['ideal_commutation_full_at_j']:.4g})"
            )
        ilc = [
            f"L = {g:g}: {r[f'ilc_{g:g}']:.4g}"
            + (f" (rho {r[f'ilc_rho_{g:g}']:.4f}, norm {r[f'ilc_norm_{g:g}']:.3f})" if f"ilc_rho_{g:g}" in r else "")
            for g in gains
            if f"ilc_{g:g}" in r
        ]
        if ilc:
            line += f"; ILC at j = {commutations}: " + ", ".join(ilc)
        typer.echo(line)


@r2r_app.command("experiment")
@friendly
def experiment(
    searches: str = typer.Option("ps,nm,bo", help="comma-separated searches (bo, nm, ps, baseline, hybrid, sens, ac)"),
    units: int = typer.Option(5, help="simulated valves (unit-to-unit draws (4.74)-(4.75))"),
    sessions: int = typer.Option(10, help="R2R sessions per valve and search"),
    commutations: int = typer.Option(200, help="commutations J per session"),
    sigma_p: float = typer.Option(1e-3, "--sigma-p", help="cycle-to-cycle relative deviation"),
    voltage: float = typer.Option(60.0, help="uncontrolled square pulse [V] (the normalizing cost)"),
    noise: float = typer.Option(0.0, help="observation noise std of the cost [m²/s²]"),
    seed: int = typer.Option(0, help="study seed"),
    actuator: Optional[str] = actuator_option(None, _ACT_DEFAULT),
    set_: Optional[list[str]] = set_option(),
    scheduler: Optional[str] = typer.Option(None, help="dask scheduler address"),
    workers: Optional[int] = typer.Option(None, help="local dask workers"),
    json_out: bool = typer.Option(False, "--json", help="print the improvements as JSON"),
    plot: Optional[str] = typer.Option(None, help="write Fig. 4.3-style histograms (PNG)"),
    quiet: bool = quiet_option(),
    cost: str = _cost_option(),
    sigma_current: float = _sigma_current_option(),
    adc_step: float = _adc_step_option(),
):
    """Simulated counterpart of the experiments of Section 4.5.4 (Fig. 4.3): normalized making costs."""
    from ..control.search import SEARCHES
    from ..errors import ParameterError
    from ..thesis.chapter4 import current_setup, experiment_study, improvements
    from ..thesis.published import THESIS_EXPERIMENT_IMPROVEMENT
    from ..plotting.control import plot_normalized_costs

    names = [x.strip() for x in searches.split(",") if x.strip()]
    if "ilc" in names:
        raise ParameterError("--searches ilc: ILC runs in `r2r study --search ilc` and `r2r run --search ilc`")
    bad = [x for x in names if x not in SEARCHES]
    if not names or bad:
        raise ParameterError(f"--searches {searches!r}: give a comma-separated list of {', '.join(SEARCHES)}")
    _check_cost(cost, "current")
    firsts = [N for N in (25, 50, 100, 200) if N <= commutations] or [commutations]
    smoother = None
    imps, walls = {}, {}
    a = _actuator(actuator, set_, "current")
    # the input function is the same for every search
    setup = current_setup() if a is None else _setup("current", "thesis", a)
    if cost == "smoother":
        from ..thesis.coil_learning import smoother_options

        smoother = smoother_options(setup, sigma_current=sigma_current, adc_step=adc_step)
    for name in names:
        with progress_bar(f"R2R-{name.upper()} valves", unit="valves", quiet=quiet or json_out) as bar:
            res = experiment_study(
                name,
                units=units,
                sessions=sessions,
                commutations=commutations,
                sigma_p=sigma_p,
                uncontrolled_voltage=voltage,
                observation_noise=noise,
                seed=seed,
                setup=setup,
                scheduler=scheduler,
                workers=workers,
                progress=bar,
                smoother=smoother,
            )
        imps[name], walls[name] = improvements(res, firsts), res.wall_time
    if plot:
        plot_normalized_costs(imps, plot, f"{units} valves × {sessions} sessions (simulated)")
    if json_out:
        _echo_json(
            {
                "units": units,
                "sessions": sessions,
                "commutations": commutations,
                "sigma_p": sigma_p,
                "uncontrolled_voltage": voltage,
                "seed": seed,
                "wall_time": walls,
                "improvement": {k: {str(N): v["improvement"] for N, v in d.items()} for k, d in imps.items()},
                "thesis_measured": {str(N): d for N, d in THESIS_EXPERIMENT_IMPROVEMENT.items()},
            }
        )
    else:
        typer.echo(
            "average improvement of the normalized making cost over the uncontrolled valve "
            "(thesis: measured on real valves, audio cost)"
        )
        for name, d in imps.items():
            cells = []
            for N, v in d.items():
                th = THESIS_EXPERIMENT_IMPROVEMENT.get(N, {}).get(name)
                cells.append(
                    f"first {N}: {100 * v['improvement']:5.1f} %" + (f" (thesis {100 * th:.0f} %)" if th else "")
                )
            typer.echo(f"  R2R-{name.upper():8s} " + "; ".join(cells) + f"   [{walls[name]:.1f} s]")


@r2r_app.command("run")
@friendly
def run(
    plant: str = typer.Option("sim", help="'sim' or the command line of an external plant process"),
    db: str = typer.Option(..., help="SQLite session file (created, or resumed if it exists)"),
    commutations: int = typer.Option(..., help="total commutations J of the session"),
    search: str = typer.Option(
        "bo",
        help="bo | nm | ps | baseline | hybrid | sens | ac | adaptive | ilc (adaptive and ilc learn from the records)",
    ),
    input: str = typer.Option("current", help="current or voltage"),
    actuator: Optional[str] = actuator_option(None, _ACT_DEFAULT),
    set_: Optional[list[str]] = set_option(),
    reduce: str = typer.Option("thesis", help="current input: thesis | auto | none"),
    sigma_p: float = typer.Option(1e-3, "--sigma-p", help="simulated plant: cycle-to-cycle deviation"),
    sigma_z: float = typer.Option(1e-6, "--sigma-z", help="simulated voltage plant: limit noise [m]"),
    noise: float = typer.Option(0.0, help="simulated plant: observation noise std [m²/s²]"),
    seed: int = typer.Option(0, help="seed of the plant draws and the searches"),
    unit: int = typer.Option(0, help="simulated plant: unit index n (its unit-to-unit draw)"),
    timeout: float = typer.Option(30.0, help="external plant: seconds to wait for each answer"),
    json_out: bool = typer.Option(False, "--json", help="print the session summary as JSON"),
    cost: str = _cost_option(),
    sigma_current: float = _sigma_current_option(),
    adc_step: float = _adc_step_option(),
    ilc_gain: float = typer.Option(
        30.0,
        "--ilc-gain",
        help="--search ilc: learning gain L [A/m] (30: the best of 0, 30, 100, 300 measured on the Fig. 4.2 setting)",
    ),
):
    """Live, resumable R2R session (kill it at any time; rerun the same command to continue)."""
    import warnings

    import numpy as np

    from ..control.r2r import OPERATIONS, ExternalPlant, PlantProtocolWarning, R2RLoop, SimulatedPlant, running_average
    from ..control.search import SEARCHES
    from ..control.session import Session
    from ..errors import ParameterError
    from ..thesis.chapter4 import nominal_actuator, make_parametrizations, make_searches

    if search not in SEARCHES:
        raise ParameterError(f"--search {search!r}: use one of {', '.join(SEARCHES)}")
    if input not in ("current", "voltage"):
        raise ParameterError(f"--input {input!r}: use current or voltage")
    if commutations < 1:
        raise ParameterError("--commutations must be at least 1")
    _check_cost(cost, input)
    if plant != "sim":  # checked before the session file is opened
        ExternalPlant.parse_command(plant)
        ExternalPlant.check_timeout(timeout)
    a = _actuator(actuator, set_, input)
    # the external plant's command line may change between runs (a typo fixed, a new path): recorded
    config = {
        "input": input,
        "search": search,
        "seed": seed,
        "plant": "sim" if plant == "sim" else "external",
        "plant_command": None if plant == "sim" else plant,
        "reduce": reduce if input == "current" else None,
        "sim": {"sigma_p": sigma_p, "sigma_z": sigma_z, "noise": noise, "unit": unit} if plant == "sim" else None,
    }
    if a is not None:  # the session records its valve; resuming with another one is refused
        config["actuator"] = a.identity()
    if cost != "contact":  # only then: sessions of the contact cost keep their configuration
        config["cost"] = {"cost": cost, "sigma_current": sigma_current, "adc_step": adc_step}
    if search == "ilc":
        config["ilc_gain"] = ilc_gain
    ses = Session(db, config, unpinned=("plant_command",))
    try:
        setup = ses.get_meta("setup")
        if setup is None:
            setup = _jsonable(_setup(input, reduce, a))
            ses.set_meta("setup", setup)
            if not json_out:
                name = a.name if a is not None else setup["actuator"]
                for line in _derivation_lines(setup):
                    typer.echo(f"{name}: {line}", err=True)
        before = ses.get_meta("commutations")
        if before is not None and before != commutations:
            ses.note({"change": "commutations", "from": before, "to": commutations})
        ses.set_meta("commutations", commutations)
        params = make_parametrizations(setup)
        searches = make_searches(
            search,
            input,
            params,
            commutations,
            seed * 2,
            {"gain": ilc_gain} if search == "ilc" else None,
            actuator=nominal_actuator(setup["actuator"]),
        )
        for op, s in searches.items():
            st = ses.last_state(op, horizon=commutations)
            if st is not None:
                s.set_state(st)
        done = ses.done()
        rec = {}
        if cost == "smoother":
            from ..thesis.coil_learning import RECORD_PERIOD, measurement_for, smoother_cost

            rec = {"record_cost": smoother_cost(setup, sigma_current=sigma_current, adc_step=adc_step)}
            if plant == "sim":
                rec.update(measurement=measurement_for(sigma_current, adc_step, seed), record_period=RECORD_PERIOD)
        if search == "ilc":
            from ..thesis.coil_learning import bind_learning

            bind_learning(searches, params, setup, sigma_current=sigma_current, adc_step=adc_step)
        if cost != "smoother" and search in ("adaptive", "ilc") and plant == "sim":  # it learns from the records
            from ..thesis.coil_learning import RECORD_PERIOD, measurement_for

            rec = {"measurement": measurement_for(sigma_current, adc_step, seed), "record_period": RECORD_PERIOD}
        if plant == "sim":
            a = nominal_actuator(setup["actuator"])
            pl = (
                SimulatedPlant(a, sigma_z=sigma_z, unit_spread=0.0, seed=seed, run=unit, observation_noise=noise)
                if input == "voltage"
                else SimulatedPlant(a, sigma_p=sigma_p, seed=seed, run=unit, observation_noise=noise, **rec)
            )
        else:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", PlantProtocolWarning)
                pl = ExternalPlant(plant, timeout=timeout, **rec)
            for w in caught:
                typer.echo(f"warning: {w.message}", err=True)

        seen = {op: [float(x) for x in ses.history(op)["cost"]] for op in OPERATIONS}

        def commit(j, op, chi, ev, s):
            if ev.flagged:  # not told to the search, not averaged in; the session stays resumable
                ses.commit_flagged(j, op, chi, ev.flag, ev.info)
                typer.echo(f"warning: {ev.flag}", err=True)
                return
            ses.commit(j, op, chi, ev.cost, ev.info, s.get_state(), keep_previous_state=search != "baseline")
            seen[op].append(float(ev.cost))
            if not json_out:
                c = seen[op]
                typer.echo(
                    f"commutation {j + 1:4d}/{commutations} {op:8s} cost {ev.cost:.4g} m²/s², running "
                    f"average {sum(c) / len(c):.4g}, best so far {min(c):.4g}",
                    err=True,
                )

        with pl:
            R2RLoop(params, searches, pl, on_evaluation=commit).run(commutations, skip=done)
        out = {"db": db, "commutations": commutations, "search": search, "input": input}
        flagged = ses.flagged()
        if cost != "contact" or flagged:
            out["cost"] = cost
            out["flagged"] = flagged
        for op in OPERATIONS:
            h = ses.history(op)
            c = h["cost"][:commutations]
            out[op] = {
                "evaluated": int(c.size),
                "last_cost": float(c[-1]) if c.size else None,
                "running_average": float(running_average(c)[-1]) if c.size else None,
                "best_decision": h["decision"][int(np.argmin(c))].tolist() if c.size else None,
            }
        if json_out:
            _echo_json(out)
        else:
            for op in OPERATIONS:
                typer.echo(
                    f"{op:9s} {out[op]['evaluated']} evaluated, running average cost {out[op]['running_average']:.4g}"
                )
    finally:
        ses.close()


@r2r_app.command("reduce")
@friendly
def reduce_cmd(
    tol: float = typer.Option(1e-3, help="chi_tol of (4.55) [A]"),
    order: str = typer.Option(
        "auto",
        help="auto (Algorithm 4.4 until nothing is removable) or thesis (Algorithm 4.4 stopped at the thesis' d = 6)",
    ),
    energy_weight: Optional[float] = typer.Option(
        None,
        "--energy-weight",
        help="POS weight w3 of the reference trajectories (default 30, see R2R_REFERENCE_WEIGHTS; Chapter 3 uses 1)",
    ),
    min_flux_fraction: float = typer.Option(
        0.0,
        "--min-flux-fraction",
        help="drop samples where the nominal flux is below this fraction of its maximum (diagnostic; 0 = thesis)",
    ),
    actuator: Optional[str] = actuator_option(None, _ACT_DEFAULT),
    set_: Optional[list[str]] = set_option(),
    json_out: bool = typer.Option(False, "--json"),
):
    """Dimension reduction (Algorithm 4.4) on the Section 4.5.1 setting (or --actuator), step by step."""
    from ..errors import ParameterError
    from ..thesis.chapter4 import R2R_REFERENCE_WEIGHTS, current_setup

    if order not in ("auto", "thesis"):
        raise ParameterError(f"--order {order!r}: use auto or thesis")
    weights = R2R_REFERENCE_WEIGHTS
    if energy_weight is not None:
        if not (math.isfinite(energy_weight) and energy_weight > 0):
            raise ParameterError(f"--energy-weight {energy_weight!r}: give a positive weight")
        weights = (weights[0], weights[1], float(energy_weight))
    a = _actuator(actuator, set_, "current")
    setup = current_setup(
        reduce=order,
        tol=tol,
        min_flux_fraction=min_flux_fraction,
        weights=weights,
        **({} if a is None else {"actuator": a}),
    )
    res = {op: setup["operations"][op]["reduction"] for op in ("making", "breaking")}
    if json_out:
        _echo_json(_jsonable(res))
        return
    from ..control.flatness import THETA_NAMES

    for op, steps in res.items():
        typer.echo(f"{op}:")
        for k, s in enumerate(steps, 1):
            chi = " ".join(f"{1e3 * x:.0f}" for x in s["chi"])
            typer.echo(
                f"  step {k}: remove {s['removed']} (index {s['removed_index']} of {len(s['names_before'])}), "
                f"chi_\\j = [{chi}] x 1e-3, max error {1e3 * s['max_error']:.3g} mA"
            )
        kept = [THETA_NAMES[i] for i in setup["operations"][op]["active"]]
        typer.echo(f"  kept (d = {len(kept)}): {', '.join(kept)}")


@r2r_app.command("observability")
@friendly
def observability_cmd(
    tol: float = typer.Option(
        1e-3, help="chi_tol of (4.55) [A]: directions whose rms effect on the input is below it count as not observable"
    ),
    energy_weight: Optional[float] = typer.Option(
        None, "--energy-weight", help="POS weight w3 of the reference trajectories (default 30)"
    ),
    actuator: Optional[str] = actuator_option(None, _ACT_DEFAULT),
    set_: Optional[list[str]] = set_option(),
    json_out: bool = typer.Option(False, "--json"),
):
    """Local observability (4.52)-(4.53) of the decision vector through the input function, at chi = 0.

    Prints, per operation, the rank of the observability matrix O of (4.53) at d consecutive samples,
    the rank of the Jacobian over every sample and the rms effect of each singular direction on the
    input: a full rank does not mean that no variable is redundant (Algorithm 4.4, `r2r reduce`).
    """
    from ..control.reduction import observability
    from ..errors import ParameterError
    from ..thesis.chapter4 import R2R_REFERENCE_WEIGHTS, nominal_parametrization

    if not (math.isfinite(tol) and tol > 0):
        raise ParameterError(f"--tol {tol!r}: give chi_tol > 0 in A")
    weights = R2R_REFERENCE_WEIGHTS
    if energy_weight is not None:
        if not (math.isfinite(energy_weight) and energy_weight > 0):
            raise ParameterError(f"--energy-weight {energy_weight!r}: give a positive weight")
        weights = (weights[0], weights[1], float(energy_weight))
    a = _actuator(actuator, set_, "current")
    res = {
        op: observability(
            nominal_parametrization(op, weights=weights, **({} if a is None else {"actuator": a})), tol
        ).as_dict()
        for op in ("making", "breaking")
    }
    if json_out:
        _echo_json(_jsonable(res))
        return
    for op, o in res.items():
        d = len(o["names"])
        typer.echo(f"{op}: d = {d} ({', '.join(o['names'])})")
        typer.echo(
            f"  O of (4.53) at {d} consecutive samples from t = {1e3 * o['consecutive_start']:.3g} ms: "
            f"rank {o['consecutive_rank']} of {d}"
        )
        typer.echo(
            f"  Jacobian over all {o['samples']} samples: rank {o['rank']} of {d}; rms effect per singular "
            f"direction [mA]: {' '.join(f'{1e3 * x:.3g}' for x in o['rms_effects'])}"
        )
        typer.echo(f"  directions above chi_tol = {1e3 * o['tolerance']:g} mA: {o['effective_rank']}")
        weakest = sorted(zip(o["names"], o["directions"][-1]), key=lambda x: -abs(x[1]))[:3]
        typer.echo("  weakest direction mostly " + ", ".join(f"{n} {v:+.2f}" for n, v in weakest))


@r2r_app.command("show")
@friendly
def show(
    db: str = typer.Option(..., help="SQLite session file of r2r run (opened read-only)"),
    plot: Optional[str] = typer.Option(None, help="write the costs and decisions per commutation (PNG/SVG/PDF)"),
    json_out: bool = typer.Option(False, "--json", help="print the session so far as JSON"),
):
    """Summarize (and plot) a session so far, also while another process runs it."""
    import numpy as np

    from ..control.flatness import THETA_NAMES
    from ..control.session import read_session

    s = read_session(db)
    cfg, setup = s["config"], s["setup"] or {}
    names = None
    if setup.get("input") == "current":
        names = {op: [THETA_NAMES[i] for i in d["active"]] for op, d in setup["operations"].items()}
    if plot:
        from ..plotting.control import plot_session

        plot_session(s, plot, names)
    act = setup.get("actuator")
    act_name = act.get("name") if isinstance(act, dict) else act
    summary = {
        "db": db,
        "actuator": act_name,
        "input": cfg.get("input"),
        "search": cfg.get("search"),
        "plant": cfg.get("plant"),
        "commutations": s["commutations"],
        "created": s["created"],
        "operations": {},
    }
    for op, d in s["operations"].items():
        c = d["cost"]
        k = int(np.argmin(c)) if c.size else None
        summary["operations"][op] = {
            "evaluated": int(c.size),
            "cost": c.tolist(),
            "running_average": d["running_average"].tolist(),
            "best_cost": None if k is None else float(c[k]),
            "best_commutation": None if k is None else int(d["commutation"][k]) + 1,
            "best_decision": None if k is None else d["decision"][k],
            "last_decision": d["decision"][-1] if c.size else None,
            "decision_names": (names or {}).get(op),
        }
    if json_out:
        _echo_json(summary)
        return
    typer.echo(
        f"{db}: {summary['search']} search, {summary['input']} input, valve {act_name}, plant "
        f"{summary['plant']!r}, J = {summary['commutations']}"
    )
    for op, o in summary["operations"].items():
        if not o["evaluated"]:
            typer.echo(f"  {op:9s} nothing evaluated yet")
            continue
        typer.echo(
            f"  {op:9s} {o['evaluated']} evaluated: last cost {o['cost'][-1]:.4g} m²/s², running average "
            f"{o['running_average'][-1]:.4g}, best {o['best_cost']:.4g} at commutation {o['best_commutation']}"
        )
    if plot:
        typer.echo(f"  figure: {plot}")


@r2r_app.command("compare-searches")
@friendly
def compare_searches_cmd(
    searches: str = typer.Option(
        "bo,nm,ps,hybrid,sens,ac", help="comma-separated searches (bo first: its j = J cost is the target)"
    ),
    runs: int = typer.Option(500, help="Monte Carlo runs (simulated units, the same for every search)"),
    commutations: int = typer.Option(200, help="commutations J per run"),
    sigma_p: str = typer.Option("1e-3,1e-2", "--sigma-p", help="comma-separated cycle-to-cycle deviations"),
    seed: int = typer.Option(0, help="study seed (the plants and the search seeds)"),
    actuator: Optional[str] = actuator_option(None, _ACT_DEFAULT),
    set_: Optional[list[str]] = set_option(),
    processes: int = typer.Option(2, help="local worker processes"),
    scheduler: Optional[str] = typer.Option(None, help="dask scheduler address"),
    workers: Optional[int] = typer.Option(None, help="local dask workers"),
    store_dir: Optional[str] = typer.Option(None, "--store-dir", help="directory of SQLite stores (resumable)"),
    sweep: Optional[str] = typer.Option(
        None, help="also sweep the BO→NM switching threshold over these comma-separated values"
    ),
    sweep_runs: int = typer.Option(20, "--sweep-runs", help="runs per threshold of --sweep"),
    json_out: bool = typer.Option(False, "--json", help="print the summaries, table and criteria as JSON"),
    plot: Optional[str] = typer.Option(None, help="write the comparison figure (PNG)"),
    quiet: bool = quiet_option(),
):
    """Every search on Fig. 4.2's setting, same plants and seeds: mean running cost (4.76), its 25-75 %
    band, and the commutations each needs to reach R2R-BO's cost at j = J (docs/searches.md)."""
    from ..control.search import SEARCHES
    from ..errors import ParameterError
    from ..plotting.control import plot_search_comparison
    from ..thesis.search_comparison import compare_searches, comparison_rows, criteria, threshold_sweep

    names = [x.strip() for x in searches.split(",") if x.strip()]
    bad = [x for x in names if x not in SEARCHES]
    if not names or bad or "bo" not in names:
        raise ParameterError(
            f"--searches {searches!r}: give a comma-separated list of {', '.join(SEARCHES)} that includes bo"
        )

    def floats(text, option):
        try:
            vals = [float(x) for x in text.split(",") if x.strip()]
        except ValueError:
            vals = []
        if not vals or not all(math.isfinite(v) and v > 0 for v in vals):
            raise ParameterError(f"{option} {text!r}: give comma-separated positive numbers")
        return vals

    sigmas = floats(sigma_p, "--sigma-p")
    thresholds = floats(sweep, "--sweep") if sweep is not None else None
    for nm, v in (("--runs", runs), ("--commutations", commutations), ("--sweep-runs", sweep_runs)):
        if v < 1:
            raise ParameterError(f"{nm} must be at least 1")
    a = _actuator(actuator, set_, "current")
    setup = _setup("current", "thesis", a)
    with progress_bar("search studies", unit="studies", quiet=quiet or json_out) as bar:
        study = compare_searches(
            names,
            runs=runs,
            commutations=commutations,
            sigma_ps=sigmas,
            seed=seed,
            setup=setup,
            local_workers=processes,
            scheduler=scheduler,
            workers=workers,
            store_dir=store_dir,
            progress=None if bar is None else (lambda d, n, _label: bar(d, n)),
        )
    rows = comparison_rows(study)
    crit = criteria(study)
    sweep_rows = None
    if thresholds is not None:
        with progress_bar("threshold sweep", unit="studies", quiet=quiet or json_out) as bar:
            sweep_rows = threshold_sweep(
                thresholds,
                runs=sweep_runs,
                commutations=commutations,
                sigma_ps=sigmas,
                seed=seed,
                setup=setup,
                local_workers=processes,
                progress=None if bar is None else (lambda d, n, _label: bar(d, n)),
            )
    if plot:
        plot_search_comparison(study, plot)
    if json_out:
        _echo_json(
            {
                "settings": study["settings"],
                "actuator": None if a is None else a.name,
                "rows": rows,
                "criteria": crit,
                "threshold_sweep": sweep_rows,
                "summaries": {f"{k:g}": v for k, v in study["summaries"].items()},
            }
        )
        return
    typer.echo(f"{runs} runs × {commutations} commutations, the same plants and seeds for every search")
    for r in rows:
        reach = r["reaches_bo_final_at"]
        typer.echo(
            f"  σ_p = {r['sigma_p']:<6g} {r['operation']:8s} {r['search']:7s} mean {r['mean_final']:.4g} m²/s² "
            f"[p25 {r['p25_final']:.3g}, p75 {r['p75_final']:.3g}]  reaches R2R-BO's j = {commutations} cost "
            + (f"at j = {reach}" if reach is not None else "never")
        )
    for key, c in crit.items():
        typer.echo(f"criterion {key}: {'holds' if c['holds'] else 'does not hold'}")
    if sweep_rows:
        typer.echo("BO→NM switching threshold sweep (patience 3):")
        for r in sweep_rows:
            typer.echo(
                f"  {r['variant']:18s} σ_p = {r['sigma_p']:<6g} {r['operation']:8s} mean "
                f"{r['mean_final']:.4g} [p25 {r['p25_final']:.3g}, p75 {r['p75_final']:.3g}]"
            )
    if plot:
        typer.echo(f"figure: {plot}")
