"""``softlanding montecarlo``: Monte Carlo studies of open-loop soft-landing control (Section 3.5.2).

* ``montecarlo open-loop`` - one case of Figs. 3.7-3.8: the full-cycle signals of POS or EOS (or
  the square-wave baseline, ``--method uncontrolled``) applied open loop, as voltage or as ideal
  current, to ``--runs`` perturbed valves (3.64)-(3.67); mean and quartiles of the equivalent
  contact velocity (3.68) and the bounce fraction per operation;
* ``montecarlo figures`` - all eight cases (EOS/POS × voltage at σ_T = 0, 5, 10 °C and current)
  with the histograms of Figs. 3.7 and 3.8;
* ``montecarlo show STORE`` - read a stored study back (summary, histogram).

Runs execute in this process by default (the compiled kernel uses all cores); ``--workers N``
starts a local dask cluster, ``--scheduler ADDRESS`` uses a running one. ``--store FILE`` writes
every finished chunk to SQLite, and the same command resumes an interrupted study. Heavy imports
happen inside the commands.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import List, Optional

import typer

from .common import _echo_json, _load, actuator_option, friendly, set_option
from .progress import progress_bar, quiet_option
from ..errors import ParameterError

montecarlo_app = typer.Typer(
    no_args_is_help=True, help="Monte Carlo studies of open-loop control (Section 3.5.2, Figs. 3.7-3.8)."
)


def _check_choice(flag, value, choices):
    if value not in choices:
        raise ParameterError(f"{flag} {value!r}: use one of {', '.join(choices)}")


def _check_exec(runs, workers, scheduler, chunk_size, local):
    if runs < 1:
        raise ParameterError(f"--runs {runs}: give a positive number of runs")
    if chunk_size < 1:
        raise ParameterError(f"--chunk-size {chunk_size}: give a positive number of runs per chunk")
    if workers is not None and workers < 1:
        raise ParameterError(f"--workers {workers}: give a positive number of dask workers")
    if workers is not None and scheduler is not None:
        raise ParameterError("give either --workers N (a local dask cluster) or --scheduler ADDRESS, not both")
    _check_choice("--local", local, ("inline", "processes"))


def _start():
    from .._startup import fast_numba_startup

    fast_numba_startup()


def _interrupted(store):
    where = (
        f"finished chunks are kept in {store}; rerun the same command to resume"
        if store
        else "nothing was kept (give --store FILE to keep finished chunks)"
    )
    typer.echo(f"\ninterrupted: {where}", err=True)
    raise typer.Exit(130)


def _case_lines(study) -> list[str]:
    s = study["settings"]
    lines = [
        f"{s['actuator']}: {s['method'].upper()} open loop, {s['input']} input, sigma_T = {s['sigma_temperature']:g} K, "
        f"sigma_p = {s['sigma_p']:g}, {s['n_runs']} runs (seed {s['seed']})",
        f"  {'operation':<9} {'mean':>8} {'q25':>8} {'median':>8} {'q75':>8} {'bounce':>7} {'failed':>6} "
        f"{'no contact':>10} {'chatter':>7}   v_c,eq [m/s] (3.68)",
    ]
    for op, r in study["summary"].items():
        lines.append(
            f"  {op:<9} {r['mean']:8.4f} {r['q25']:8.4f} {r['median']:8.4f} {r['q75']:8.4f} "
            f"{r['bounce_fraction']:7.1%} {r['failed_runs']:6d} {r['no_contact']:10d} "
            f"{r['contact_overflow']:7d}"
        )
    lines.append(
        "  (failed: integrator tolerance not met; no contact: never reached the stop; chatter: more than "
        "512 impacts, v_c,eq not computed — all excluded from the statistics)"
    )
    return lines


def _case_json(study) -> dict:
    out = {
        **study["settings"],
        "operations": study["summary"],
        "signals": study.get("signals", {}),
        "wall_time": study.get("wall_time"),
        "commutations_per_second": study.get("commutations_per_second"),
        "executor": study.get("executor"),
        "store": study["result"].store,
    }
    return out


@montecarlo_app.command("open-loop")
@friendly
def open_loop(
    method: str = typer.Option(
        "pos", "--method", help="pos, eos (full-cycle optimal signals, Fig. 3.6) or uncontrolled (square wave)."
    ),
    input: str = typer.Option(
        "voltage", "--input", help="voltage (diode automaton) or current (ideal current source)."
    ),
    sigma_temperature: float = typer.Option(
        0.0, "--sigma-temperature", help="Std. deviation of the coil temperature sigma_T [K] (3.67)."
    ),
    runs: int = typer.Option(50_000, "--runs", help="Number of perturbed valves (each: one making and one breaking)."),
    seed: int = typer.Option(
        0, "--seed", min=0, help="Study seed; the same seed draws the same valves for every case."
    ),
    scheduler: Optional[str] = typer.Option(
        None, "--scheduler", help="Address of a running dask scheduler (tcp://host:8786)."
    ),
    workers: Optional[int] = typer.Option(
        None, "--workers", help="Start a local dask cluster with N worker processes."
    ),
    store: Optional[Path] = typer.Option(
        None, "--store", help="SQLite file for the results (written per chunk; resumes)."
    ),
    chunk_size: int = typer.Option(2000, "--chunk-size", help="Runs per chunk (scheduling and storage unit)."),
    local: str = typer.Option("inline", "--local", help="Without dask: inline (numba threads) or processes."),
    actuator: str = actuator_option("thesis-table-3.1"),
    set_: Optional[List[str]] = set_option(),
    sigma_p: float = typer.Option(
        0.01, "--sigma-p", help="Relative std. deviation of the unit-to-unit variation (3.65)-(3.66)."
    ),
    signal_tolerance: Optional[float] = typer.Option(
        None,
        "--signal-tolerance",
        help="Knot tolerance of the signals, relative to their range (0: every sample; default 0 with the smooth "
        "input, 1e-4 with --input-tolerance 0).",
    ),
    input_tolerance: Optional[float] = typer.Option(
        None,
        "--input-tolerance",
        help="Step through the kinks of the signals within this tolerance, relative to their range (0: a step "
        "ends at every knot, the method of version 0.2; default 1e-4 under voltage input, 0 under current).",
    ),
    hold_voltage: float = typer.Option(50.0, "--hold-voltage", help="Uncontrolled: making voltage [V] (current: V/R)."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Progress bar on stderr."),
    quiet: bool = quiet_option(),
    as_json: bool = typer.Option(
        False, "--json", help="Print JSON: mean and quartiles of v_c,eq and the bounce fraction per operation."
    ),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write the v_c,eq histograms (PNG/SVG/PDF)."),
):
    """One open-loop Monte Carlo case: v_c,eq (3.68) statistics and bounces of making and breaking."""
    _check_choice("--method", method, ("pos", "eos", "uncontrolled"))
    _check_choice("--input", input, ("voltage", "current"))
    _check_exec(runs, workers, scheduler, chunk_size, local)
    if not (math.isfinite(sigma_temperature) and sigma_temperature >= 0):
        raise ParameterError(f"--sigma-temperature {sigma_temperature}: give a non-negative temperature deviation [K]")
    params = _load(actuator, set_, require=("fk",))
    _start()
    from ..plotting.montecarlo import plot_open_loop_case
    from ..thesis import chapter3 as c3

    try:
        with progress_bar(f"{method} open-loop runs", quiet=quiet or not progress or as_json) as bar:
            study = c3.open_loop_study(
                method,
                input,
                sigma_temperature,
                runs,
                seed,
                actuator=params,
                sigma_p=sigma_p,
                signal_tolerance=signal_tolerance,
                input_tolerance=input_tolerance,
                hold_voltage=hold_voltage,
                chunk_size=chunk_size,
                workers=workers,
                scheduler=scheduler,
                local=local,
                store=store,
                progress=bar,
            )
    except KeyboardInterrupt:
        _interrupted(store)
    if plot is not None:
        plot_open_loop_case(study, plot)
    if as_json:
        _echo_json(_case_json(study))
        return
    for line in _case_lines(study):
        typer.echo(line)
    cps = study["commutations_per_second"]
    rate = f"{cps:,.0f} commutations/s" if math.isfinite(cps) else "all chunks from the store"
    typer.echo(f"  wall time {study['wall_time']:.1f} s ({rate}, executor: {study['executor']})")
    if store is not None:
        typer.echo(f"  results: {store}")
    if plot is not None:
        typer.echo(f"  figure: {plot}")


@montecarlo_app.command("figures")
@friendly
def figures(
    runs: int = typer.Option(50_000, "--runs", help="Perturbed valves per case (thesis: 50,000)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Study seed (common to all cases)."),
    out: Path = typer.Option(Path("out/chapter3"), "--out", help="Folder for Figs. 3.7 and 3.8 and the stores."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Address of a running dask scheduler."),
    workers: Optional[int] = typer.Option(
        None, "--workers", help="Start a local dask cluster with N worker processes."
    ),
    chunk_size: int = typer.Option(2000, "--chunk-size", help="Runs per chunk."),
    local: str = typer.Option("inline", "--local", help="Without dask: inline (numba threads) or processes."),
    actuator: str = actuator_option("thesis-table-3.1"),
    set_: Optional[List[str]] = set_option(),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Progress bar on stderr."),
    quiet: bool = quiet_option(),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
):
    """Figs. 3.7-3.8: EOS and POS, voltage at sigma_T = 0, 5, 10 K and current input; stores per case in --out."""
    _check_exec(runs, workers, scheduler, chunk_size, local)
    params = _load(actuator, set_, require=("fk",))
    _start()
    from ..plotting.montecarlo import plot_open_loop_histograms
    from ..thesis import chapter3 as c3

    t0 = time.perf_counter()
    store_dir = Path(out) / "stores"
    try:
        with progress_bar("open-loop runs (per case)", quiet=quiet or not progress or as_json) as bar:
            grid = c3.open_loop_grid(
                n_runs=runs,
                seed=seed,
                store_dir=store_dir,
                actuator=params,
                chunk_size=chunk_size,
                workers=workers,
                scheduler=scheduler,
                local=local,
                progress=bar,
            )
    except KeyboardInterrupt:
        _interrupted(store_dir)
    figs = [Path(out) / "fig3_7_making.png", Path(out) / "fig3_8_breaking.png"]
    plot_open_loop_histograms(grid["cases"], "making", figs[0])
    plot_open_loop_histograms(grid["cases"], "breaking", figs[1])
    wall = time.perf_counter() - t0
    if as_json:
        _echo_json(
            {
                "cases": [_case_json(c) for c in grid["cases"]],
                "findings": grid["findings"],
                "figures": [str(f) for f in figs],
                "wall_time": wall,
            }
        )
        return
    for line in c3.format_grid(grid):
        typer.echo(line)
    f = grid["findings"]
    typer.echo("findings (means of v_c,eq):")
    typer.echo(f"  POS better than EOS in every case: {all(all(v.values()) for v in f['pos_better'].values())}")
    typer.echo(
        f"  POS fewer bounces than EOS in every case: {all(all(v.values()) for v in f['pos_fewer_bounces'].values())}"
    )
    typer.echo(f"  voltage input worsens as sigma_T grows: {f['voltage_worsens']}")
    typer.echo(f"  current input better than voltage from sigma_T [K]: {f['current_better_at']}")
    typer.echo(f"figures: {figs[0]}, {figs[1]}; stores in {store_dir}; wall time {wall:.1f} s")


@montecarlo_app.command("show")
@friendly
def show(
    store: Path = typer.Argument(..., help="SQLite file written by open-loop --store."),
    allow_partial: bool = typer.Option(
        False, "--partial", help="Summarize the finished chunks of an interrupted study."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write the v_c,eq histograms."),
):
    """Summarize a stored open-loop study (without recomputing anything)."""
    from ..plotting.montecarlo import plot_open_loop_case
    from ..sim import montecarlo as mc

    res = mc.load_study(store, allow_partial=allow_partial)
    if "making_equivalent_velocity" not in res and "breaking_equivalent_velocity" not in res:
        raise ParameterError(f"{store}: not an open-loop commutation study (no equivalent velocities stored)")
    p = dict(res.params)
    settings = {
        "method": p.get("method", "?"),
        "input": p.get("input", "?"),
        "sigma_temperature": p.get("sigma_temperature", math.nan),
        "sigma_p": p.get("sigma_p", math.nan),
        "actuator": p.get("actuator", "?"),
        "n_runs": int(res.run_index.size),
        "seed": res.seed,
    }
    study = {"summary": mc.summarize_commutations(res), "result": res, "settings": settings}
    if plot is not None:
        plot_open_loop_case(study, plot)
    if as_json:
        _echo_json(
            {
                **settings,
                "operations": study["summary"],
                "complete": res.complete,
                "store": str(store),
                "compute_time": res.compute_time,
            }
        )
        return
    for line in _case_lines(study):
        typer.echo(line)
    state = "complete" if res.complete else f"partial: {res.run_index.size} of {res.n_runs} runs"
    typer.echo(f"  {state}; compute time when run {res.compute_time:.1f} s")
    if plot is not None:
        typer.echo(f"  figure: {plot}")
