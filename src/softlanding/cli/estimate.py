"""``softlanding estimate``: position estimation of Chapter 6 (EKF and extended RTS smoother).

* ``estimate run --data FILE`` - estimate position and velocity (with standard deviations) from a
  record (docs/records.md; CSV or HDF5) with the columns ``time`` [s], ``voltage`` [V], ``current``
  [A] and ``contact`` (1 = lower stop z_min, 2 = moving, 3 = upper stop z_max), optionally
  ``position`` [m] (then the NRMSE (6.52) per motion is printed). Writes a CSV of the estimates
  (``--out``, not a record: position, velocity and their standard deviations) and a plot
  (``--plot``; both default to names derived from the input file).
* ``estimate reference --out FILE`` - the RAM-JA reference record of Section 6.4.1 (Table 6.1,
  4 ms quintic motions, flatness voltage, current with white noise σ = 2 mA, T_s = 20 µs) as a
  record (.csv or .h5); ``--plot`` draws Fig. 6.2, ``--fit-plot`` the core fit of Table 6.2.
* ``estimate study --delta-eps X --runs N --seed S`` - the Monte Carlo comparison of Section
  6.4.4 (EKF, ERTSS, ERTSS\\e_ι, ERTSS\\e_F) for one or more Δε (repeat ``--delta-eps``); Q is
  tuned per Δε, estimator and operation first (``--q-method``; ``--q-shared``: one Q for both
  operations). ``--json`` prints, per estimator and
  operation, the mean and median NRMSE of position and velocity. ``--plot`` draws Fig. 6.3 for a
  sweep, or Fig. 6.4 (worst ERTSS run) for one Δε.

Heavy imports happen inside the commands.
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

estimate_app = typer.Typer(
    no_args_is_help=True, help="Position estimation from voltage, current and contact state (Chapter 6): EKF and ERTSS."
)

#: Default process noise of ``estimate run`` [Wb², A², (N m)²]: the search-tuned ERTSS values of
#: ``softlanding estimate study --delta-eps 0.1 --runs 2000 --seed 0 --q-shared`` on the Chapter 6
#: reference (its ``--json`` prints them; one Q for both operations); any record other than that
#: reference should be tuned afresh.
DEFAULT_Q = (7.4e-9, 5.2e-5, 2.7e-9)


def _model(actuator: str, set_: Optional[List[str]], rc0: Optional[float], lambda_sat: Optional[float], record):
    """Estimator model from an actuator; a RAM-JA-only actuator gets the core (6.40) fitted to ``record``."""
    from ..estimation import EstimatorModel, estimator_model_for_record

    a = _load(actuator, set_)
    if (rc0 is None) != (lambda_sat is None):
        raise ParameterError("give both --rc0 and --lambda-sat (the core constants of (6.40)) or neither")
    if rc0 is not None:
        return EstimatorModel.from_actuator(a, R_c0=rc0, lambda_sat=lambda_sat), "given"
    if a.R_c0 is not None and a.phi_sat is not None:
        return EstimatorModel.from_actuator(a), "RAM-FK core of the actuator (Table 2.1a)"
    if a.has_ja:
        m, fit = estimator_model_for_record(a, record)
        used = "rest samples" if record.position is None else "samples, with its position column"
        return m, f"fitted to the record: {fit.n_samples} {used}, rms residual {fit.rms_residual * 1e3:.2f} mA"
    raise ParameterError(f"actuator {a.name!r} has neither a RAM-FK nor a RAM-JA core: give --rc0 and --lambda-sat")


@estimate_app.command("run")
@friendly
def run(
    data: Path = typer.Option(
        ...,
        "--data",
        help="Record (.csv or .h5) with columns time [s], voltage [V], current "
        "[A], contact (1 lower stop, 2 motion, 3 upper stop), optional position [m].",
    ),
    estimator: str = typer.Option("ertss", "--estimator", help="ekf, ertss, ertss-no-ei or ertss-no-ef."),
    actuator: str = actuator_option("thesis-table-6.1"),
    set_: Optional[List[str]] = set_option(),
    rc0: Optional[float] = typer.Option(
        None,
        "--rc0",
        help="R_c0# of (6.40) [1/H] (default: the actuator's RAM-FK core, or fitted to the record's rest samples).",
    ),
    lambda_sat: Optional[float] = typer.Option(None, "--lambda-sat", help="lambda_sat of (6.40) [Wb]."),
    q_flux: float = typer.Option(DEFAULT_Q[0], "--q-flux", help="Process noise variance of lambda [Wb^2]."),
    q_current: float = typer.Option(DEFAULT_Q[1], "--q-current-error", help="Variance of e_iota [A^2]."),
    q_force: float = typer.Option(DEFAULT_Q[2], "--q-force-error", help="Variance of e_F [(N m)^2]."),
    sigma_current: float = typer.Option(2e-3, "--sigma-current", help="Current measurement noise std [A]."),
    landing: str = typer.Option("motion", "--landing", help="Landing-step convention: motion or reset."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output CSV (default: DATA stem + '_estimate.csv')."),
    plot: Optional[Path] = typer.Option(
        None, "--plot", help="Plot of the estimates (PNG/PDF; default: DATA stem + '_estimate.png')."
    ),
    no_plot: bool = typer.Option(False, "--no-plot", help="Do not write the plot."),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON summary."),
):
    """Estimate position and velocity with their standard deviations from a measured record."""
    from ..estimation import ProcessNoise, estimate
    from ..records import read_record

    rec = read_record(data).validate_for_estimation()
    model, core_src = _model(actuator, set_, rc0, lambda_sat, rec)
    t0 = time.perf_counter()
    res = estimate(
        rec,
        model,
        estimator=estimator,
        Q=ProcessNoise(q_flux, q_current, q_force),
        sigma_current=sigma_current,
        landing=landing,
    )
    dt = time.perf_counter() - t0
    out = Path(out) if out is not None else data.with_name(data.stem + "_estimate.csv")
    res.to_csv(out)
    if no_plot:
        plot = None
    elif plot is None:
        plot = data.with_name(data.stem + "_estimate.png")
    if plot is not None:
        from ..plotting.estimation import plot_estimate

        plot_estimate(res, plot, title=f"{estimator} on {data.name}")
    summary = {
        "estimator": estimator,
        "samples": rec.n_samples,
        "sample_period": rec.sample_period,
        "motions": [{"operation": k, "k0": a, "kf": b} for k, a, b in rec.motion_intervals()],
        "core_constants": {"R_c0": model.R_c0, "lambda_sat": model.lambda_sat, "source": core_src},
        "Q": {"flux": q_flux, "current_error": q_current, "force_error": q_force},
        "estimation_time": dt,
        "output": str(out),
        "plot": None if plot is None else str(plot),
    }
    summary["contact_velocities"] = res.contact_velocities()
    if rec.position is not None:
        summary["nrmse"] = res.nrmse()
    if as_json:
        _echo_json(summary)
        return
    typer.echo(
        f"{estimator}: {rec.n_samples} samples at T_s = {rec.sample_period * 1e6:.4g} us, "
        f"{len(summary['motions'])} motion(s), estimated in {dt * 1e3:.1f} ms"
    )
    typer.echo(f"core (6.40): R_c0# = {model.R_c0:.4g} 1/H, lambda_sat = {model.lambda_sat:.4g} Wb ({core_src})")
    for d in summary.get("nrmse", []):
        typer.echo(
            f"  {d['operation']:>8} samples {d['k0']}-{d['kf']}: NRMSE position {d['nrmse_position']:.4g}, "
            f"velocity {d['nrmse_velocity']:.4g}"
        )
    for c in summary["contact_velocities"]:
        typer.echo(
            f"  {c['operation']:>8} estimated contact velocity {c['velocity']:+.4f} ± {c['velocity_std']:.3g} m/s "
            f"at t = {1e3 * c['time']:.3f} ms"
        )
    typer.echo(f"wrote {out}" + (f" and {plot}" if plot is not None else ""))


@estimate_app.command("reference")
@friendly
def reference(
    out: Path = typer.Option(
        ..., "--out", help="Record to write, .csv or .h5 (time, voltage, current, position, contact)."
    ),
    seed: int = typer.Option(0, "--seed", help="Seed of the current noise."),
    sigma_current: float = typer.Option(2e-3, "--sigma-current", help="Current noise std [A]."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write Fig. 6.2 (reference signals)."),
    fit_plot: Optional[Path] = typer.Option(None, "--fit-plot", help="Write the R_c0#/lambda_sat fit plot."),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON summary."),
):
    """Write the RAM-JA reference record of Section 6.4.1 (Table 6.1) with noisy current."""
    from ..plotting.estimation import plot_core_fit, plot_reference_cycle
    from ..records import write_record
    from ..thesis.chapter6 import nominal_estimator_model, reference_cycle

    if not (math.isfinite(sigma_current) and sigma_current >= 0):
        raise ParameterError(f"--sigma-current = {sigma_current!r} must be >= 0 A")
    ref = reference_cycle()
    model, fit = nominal_estimator_model(ref, return_fit=True)
    write_record(out, ref.record(seed, sigma_current))
    if plot is not None:
        plot_reference_cycle(ref, plot)
    if fit_plot is not None:
        plot_core_fit(fit, model, ref.normalized_position(), ref.flux_linkage(), ref.current, fit_plot, time=ref.time)
    summary = {
        "output": str(out),
        **ref.summary(),
        "table_6_2": {k: v for k, v, _ in model.table()},
        "core_fit": fit.as_dict(),
    }
    if as_json:
        _echo_json(summary)
        return
    typer.echo(
        f"wrote {out}: {ref.n_samples} samples at {ref.sample_period * 1e6:g} us, current noise {sigma_current:g} A"
    )
    typer.echo("Table 6.2 (reduced model): " + ", ".join(f"{k} = {v:.4g} {u}" for k, v, u in model.table()))
    typer.echo(f"core fit: rms residual {fit.rms_residual * 1e3:.2f} mA over {fit.n_samples} samples")


@estimate_app.command("study")
@friendly
def study(
    delta_eps: List[float] = typer.Option(
        ..., "--delta-eps", help="Interval length of the relative parameter errors (6.47); repeat for a sweep."
    ),
    runs: int = typer.Option(10_000, "--runs", help="Monte Carlo runs per delta-eps (one making + one breaking)."),
    seed: int = typer.Option(0, "--seed", help="Study seed."),
    tune_runs: int = typer.Option(64, "--tune-runs", help="Runs used to tune Q (q-method search)."),
    q_method: str = typer.Option("search", "--q-method", help="search (minimize NRMSE) or residual (Section 6.5)."),
    q_shared: bool = typer.Option(
        False,
        "--q-shared",
        help="Tune one Q per estimator for the whole record instead of one per operation (making, breaking).",
    ),
    landing: str = typer.Option("motion", "--landing", help="Landing-step convention: motion or reset."),
    store: Optional[Path] = typer.Option(None, "--store", help="SQLite file: keep finished chunks, resume."),
    as_json: bool = typer.Option(False, "--json", help="Print mean/median NRMSE per estimator and operation."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Fig. 6.3 (sweep) or Fig. 6.4 (one delta-eps)."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Progress bar on stderr."),
    quiet: bool = quiet_option(),
    actuator: Optional[str] = actuator_option(
        None,
        "default thesis-table-6.1 (Section 6.4.1); a RAM-JA valve with gamma = 0, its reference cycle made by flatness",
    ),
    set_: Optional[List[str]] = set_option(),
):
    """Monte Carlo comparison of EKF, ERTSS, ERTSS\\e_iota, ERTSS\\e_F (Sections 6.4.3-6.4.4)."""
    from ..plotting.estimation import plot_estimation_sweep, plot_worst_case
    from ..thesis.chapter6 import (
        format_table,
        monte_carlo,
        nominal_estimator_model,
        reference_cycle,
        worst_case_estimates,
    )

    if runs < 1:
        raise ParameterError(f"--runs = {runs} must be a positive integer")
    if tune_runs < 1:
        raise ParameterError(f"--tune-runs = {tune_runs} must be a positive integer")
    for de in delta_eps:
        if not (math.isfinite(de) and 0.0 <= de < 2.0):
            raise ParameterError(f"--delta-eps = {de!r} must lie in [0, 2)")
    if q_method not in ("search", "residual"):
        raise ParameterError(f"--q-method = {q_method!r}: use search or residual")
    if store is not None and len(delta_eps) > 1:
        raise ParameterError("--store works with a single --delta-eps (one store per study)")
    a = None if actuator is None and not set_ else _load(actuator or "thesis-table-6.1", set_, require=("ja",))
    ref = reference_cycle(a)
    model = nominal_estimator_model(ref)
    results = []
    for de in delta_eps:
        with progress_bar(f"estimation runs (delta_eps = {de:g})", quiet=quiet or not progress or as_json) as bar:
            results.append(
                monte_carlo(
                    de,
                    runs,
                    seed,
                    reference=ref,
                    model=model,
                    q_method=q_method,
                    tune_runs=tune_runs,
                    per_operation=not q_shared,
                    landing=landing,
                    store=None if store is None else str(store),
                    progress=bar,
                )
            )
    if plot is not None:
        if len(results) > 1:
            plot_estimation_sweep(results, plot)
        else:
            plot_worst_case(worst_case_estimates(results[0], ref, model), plot)
    if as_json:
        payload = [r.as_dict() for r in results]
        _echo_json(payload[0] if len(payload) == 1 else payload)
        return
    for line in format_table(results):
        typer.echo(line)
    for r in results:
        typer.echo(
            f"delta_eps = {r.delta_eps:g}: {r.n_runs} runs, evaluation {r.evaluation_time:.2f} s, "
            f"Q tuning {r.tuning_time:.2f} s ({q_method}), diverged runs per estimator "
            f"{[int((r.status[:, j] != 0).sum()) for j in range(4)]}"
        )
    if plot is not None:
        typer.echo(f"wrote {plot}")
