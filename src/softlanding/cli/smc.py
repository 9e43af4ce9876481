"""``softlanding smc``: sliding-mode position control of Chapter 5.

* ``smc convergence`` - the sufficient switching amplitude (5.38) of the quintic cycle, with
  infeasibility detection and an optional Monte Carlo worst case;
* ``smc simulate`` - one sampled-data closed-loop cycle: contact velocities per operation and
  v_c,eq (5.42);
* ``smc sweep`` - the sampling-rate study of Section 5.3.2 (Fig. 5.3);
* ``smc sensorless`` - beyond the thesis: the law on a real-time EKF estimate from coil voltage and
  current, against open loop and exact-state SMC on the same perturbed valves.

Without ``--actuator`` the commands use the Chapter 5 setup: preset ``thesis-table-3.1`` with
z_max = 1.4e-3 m (Section 5.3.1). With ``--actuator`` the parameter set is used as given (add
``--set z_max=1.4e-3`` for the thesis setup).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import List, Optional

import typer

from ..errors import ParameterError

# Defined BEFORE importing from .cli: cli.py imports this module at its end, and under
# ``python -m softlanding.cli`` the package module softlanding.cli is then imported from here while
# this module is still initializing; it finds smc_app already defined.
smc_app = typer.Typer(
    no_args_is_help=True,
    help="Sliding-mode position control (Chapter 5): convergence bound, closed loop, sampling study, "
    "sensorless feedback.",
)

from .common import _echo_json, _load, actuator_option, friendly, needed_by, set_option  # noqa: E402


def _actuator(actuator: Optional[str], set_: Optional[List[str]]):
    if actuator is None:
        from ..model import apply_overrides
        from ..thesis.chapter5 import chapter5_actuator

        try:
            return apply_overrides(chapter5_actuator(), set_).require("fk")
        except ParameterError as exc:
            raise needed_by(exc) from None
    return _load(actuator, set_, require=("fk",))


def _positive_option(flag: str, value: float, unit: str) -> float:
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(f"{flag} = {value:g} {unit} must be a positive number")
    return value


def _fmt_v(x):
    return "no impact" if x is None else f"{x:+.4f} m/s"


_ACT_DEFAULT = "default thesis-table-3.1 with z_max = 1.4e-3 m (Section 5.3.1)"


# ----------------------------------------------------------------------------- convergence
@smc_app.command("convergence")
@friendly
def convergence(
    actuator: Optional[str] = actuator_option(None, _ACT_DEFAULT),
    set_: Optional[List[str]] = set_option(),
    tau_mov: float = typer.Option(..., "--tau-mov", help="Motion duration of the quintic cycle [s], e.g. 4e-3."),
    rho1: float = typer.Option(3000.0, "--rho1", help="Sliding-surface pole ρ₁ [1/s] (5.40)."),
    rho2: float = typer.Option(3000.0, "--rho2", help="Sliding-surface pole ρ₂ [1/s] (5.40)."),
    eta: float = typer.Option(1e5, "--eta", help="Convergence rate η [m/s³] (5.40)."),
    v_err_rel: float = typer.Option(0.1, "--v-err-rel", help="max|ṽ| as a fraction of max|v_ref| (5.41)."),
    a_err_rel: float = typer.Option(0.1, "--a-err-rel", help="max|ã| as a fraction of max|a_ref| (5.41)."),
    v_err: Optional[float] = typer.Option(None, "--v-err", help="Absolute bound max|ṽ| [m/s] (overrides --v-err-rel)."),
    a_err: Optional[float] = typer.Option(
        None, "--a-err", help="Absolute bound max|ã| [m/s²] (overrides --a-err-rel)."
    ),
    monte_carlo: int = typer.Option(
        0, "--monte-carlo", help="Also take the worst case over N perturbed parameter sets."
    ),
    spread: float = typer.Option(
        0.05, "--spread", help="Monte Carlo: relative half-width of the uniform perturbation."
    ),
    seed: int = typer.Option(0, "--seed", help="Monte Carlo: random seed."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write the reference signals (Fig. 5.2 kind)."),
):
    """Sufficient u_max (5.38)-(5.41) for the quintic making/breaking cycle, and its feasibility."""
    from ..control.sliding_mode import convergence_bound, monte_carlo_bound
    from ..design.polynomial import quintic_cycle

    _positive_option("--tau-mov", tau_mov, "s")
    if monte_carlo < 0:
        raise ParameterError(f"--monte-carlo = {monte_carlo} must be >= 0")
    params = _actuator(actuator, set_)
    traj = quintic_cycle(tau_mov, actuator=params)
    kw = dict(rho1=rho1, rho2=rho2, eta=eta, v_err_rel=v_err_rel, a_err_rel=a_err_rel, v_err_max=v_err, a_err_max=a_err)
    b = convergence_bound(params, traj, **kw)
    out = b.as_dict()
    out["tau_mov"] = tau_mov
    if monte_carlo:
        mc = monte_carlo_bound(params, traj, n_samples=monte_carlo, spread=spread, seed=seed, **kw)
        mc.pop("nominal", None)
        out["monte_carlo"] = mc
    if plot:
        from ..plotting.control import plot_reference_signals
        from ..thesis.chapter5 import reference_signal_sets

        plot_reference_signals(reference_signal_sets(params, (tau_mov,)), path=plot)
    if as_json:
        _echo_json(out)
        return
    typer.echo(
        f"{params.name} (z_max = {params.z_max * 1e3:g} mm), quintic cycle, tau_mov = {tau_mov * 1e3:g} ms, "
        f"rho1 = {b.rho1:g} 1/s, rho2 = {b.rho2:g} 1/s, eta = {b.eta:g} m/s^3"
    )
    for op in b.operations:
        state = "feasible" if op["feasible"] else "INFEASIBLE (required magnetic force not attractive)"
        typer.echo(f"  {op['kind']:<9} max F_mag,ref = {op['max_F_mag_ref']:+.4f} N  {state}")
    if b.feasible:
        typer.echo(
            f"  max|u_ref| = {b.max_abs_u_ref:.3f} V, min|B_a| = {b.min_abs_Ba:.4g} m/(s^3 V), "
            f"max|eps| <= {b.eps_max:.4g} m/s^3"
        )
        typer.echo(f"  u_max >= {b.u_max_required:.3f} V  (5.38)")
    else:
        for iv in b.infeasible_intervals:
            typer.echo(
                f"  infeasible in the {iv['operation']} operation, t = {iv['t_start'] * 1e3:.4f} .. "
                f"{iv['t_end'] * 1e3:.4f} ms: no u_max guarantees convergence"
            )
    if monte_carlo:
        mc = out["monte_carlo"]
        typer.echo(
            f"  Monte Carlo ({mc['n_samples']} sets, ±{spread:g} relative): worst u_max >= "
            f"{mc['u_max_required']:.3f} V, feasible in {mc['feasible_fraction']:.1%}"
        )
    if plot:
        typer.echo(f"  figure: {plot}")


# ----------------------------------------------------------------------------- simulate
@smc_app.command("simulate")
@friendly
def simulate(
    actuator: Optional[str] = actuator_option(None, _ACT_DEFAULT),
    set_: Optional[List[str]] = set_option(),
    tau_mov: float = typer.Option(4e-3, "--tau-mov", help="Motion duration of the quintic cycle [s]."),
    u_max: float = typer.Option(50.0, "--u-max", help="Switching amplitude u_max [V]."),
    sample_rate: float = typer.Option(1e6, "--sample-rate", help="Controller sampling rate 1/T_s [Hz]."),
    rho1: float = typer.Option(3000.0, "--rho1", help="Sliding-surface pole ρ₁ [1/s]."),
    rho2: float = typer.Option(3000.0, "--rho2", help="Sliding-surface pole ρ₂ [1/s]."),
    diode: bool = typer.Option(False, "--diode/--no-diode", help="Non-negative current (diode); sgn(φ) = +1."),
    land_after_motion: bool = typer.Option(
        False,
        "--land-after-motion/--no-land-after-motion",
        help="Extension: apply the expert rules (5.31) once t >= t_f.",
    ),
    rtol: float = typer.Option(1e-8, "--rtol", help="Relative tolerance of the integrator."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write z, v, φ, u against time (Fig. 5.4 kind)."),
):
    """One sampled-data closed-loop making/breaking cycle: contact velocities and v_c,eq (5.42)."""
    from .._startup import fast_numba_startup

    fast_numba_startup()
    from ..control.sliding_mode import SlidingModeController, simulate_closed_loop
    from ..design.polynomial import quintic_cycle

    _positive_option("--tau-mov", tau_mov, "s")
    _positive_option("--u-max", u_max, "V")
    _positive_option("--sample-rate", sample_rate, "Hz")
    if 1.0 / sample_rate > tau_mov:
        raise ParameterError(
            f"--sample-rate = {sample_rate:g} Hz gives a sampling period of {1e3 / sample_rate:g} ms, "
            f"longer than the motion (--tau-mov = {tau_mov * 1e3:g} ms)"
        )
    params = _actuator(actuator, set_)
    traj = quintic_cycle(tau_mov, actuator=params)
    ctrl = SlidingModeController(u_max, rho1, rho2, nonnegative_current=diode, land_after_motion=land_after_motion)
    T_s = 1.0 / sample_rate
    sub = max(1, int(round(T_s / 1e-6))) if plot else 1
    res = simulate_closed_loop(params, traj, ctrl, T_s, rtol=rtol, substeps=sub)
    s = res.summary()
    if plot:
        from ..plotting.control import plot_closed_loop_states

        plot_closed_loop_states(
            {res.sample_period: res}, plot, title=f"SMC, T_s = {T_s * 1e6:g} µs, u_max = {u_max:g} V"
        )
    if as_json:
        _echo_json(s)
        return
    typer.echo(
        f"{params.name} (z_max = {params.z_max * 1e3:g} mm), quintic cycle tau_mov = {tau_mov * 1e3:g} ms, "
        f"u_max = {u_max:g} V, T_s = {T_s * 1e6:g} us"
    )
    for kind, op in s["operations"].items():
        extra = "" if op["landed"] else f" (residual gap {op['residual_gap'] * 1e6:.3f} um)"
        typer.echo(
            f"  {kind:<9} v_c = {_fmt_v(op['contact_velocity'])}{extra}, v_c,eq = "
            f"{op['equivalent_contact_velocity']:.4f} m/s over {op['n_contacts']} impacts"
        )
    typer.echo(
        f"  v_c,eq (all) = {s['equivalent_contact_velocity']:.4f} m/s, max|z - z_ref| = "
        f"{s['max_tracking_error'] * 1e6:.3f} um ({s['max_tracking_error_relative']:.3%} of the stroke), "
        f"wall time {s['wall_time'] * 1e3:.1f} ms"
    )
    if plot:
        typer.echo(f"  figure: {plot}")


# ----------------------------------------------------------------------------- sweep
@smc_app.command("sweep")
@friendly
def sweep(
    actuator: Optional[str] = actuator_option(None, _ACT_DEFAULT),
    set_: Optional[List[str]] = set_option(),
    tau_mov: float = typer.Option(4e-3, "--tau-mov", help="Motion duration of the quintic cycle [s]."),
    u_max: float = typer.Option(50.0, "--u-max", help="Switching amplitude u_max [V]."),
    periods: Optional[str] = typer.Option(
        None, "--periods", help="Comma-separated sampling periods [s] (default 1e-6 ... 1e-4)."
    ),
    land_after_motion: bool = typer.Option(
        False,
        "--land-after-motion/--no-land-after-motion",
        help="Extension: apply the expert rules (5.31) once t >= t_f.",
    ),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write v_c,eq against T_s (Fig. 5.3 kind)."),
    plot_states: Optional[Path] = typer.Option(
        None, "--plot-states", help="Write z, v, φ, u for 1, 10, 100 µs (Fig. 5.4 kind)."
    ),
):
    """Sampling-rate study (Section 5.3.2): v_c and v_c,eq per operation for T_s = 1 µs ... 100 µs."""
    from .._startup import fast_numba_startup

    fast_numba_startup()
    from ..plotting.control import plot_closed_loop_states, plot_sampling_sweep
    from ..thesis import chapter5 as c5

    _positive_option("--tau-mov", tau_mov, "s")
    _positive_option("--u-max", u_max, "V")
    if periods:
        try:
            Ts = [float(x) for x in periods.split(",") if x.strip()]
        except ValueError:
            raise ParameterError(f"--periods {periods!r}: give comma-separated numbers of seconds") from None
        if not Ts:
            raise ParameterError("--periods: give at least one sampling period [s]")
        for x in Ts:
            _positive_option("--periods", x, "s")
            if x > tau_mov:
                raise ParameterError(
                    f"--periods: the sampling period {x:g} s is longer than the motion (--tau-mov = {tau_mov:g} s)"
                )
    else:
        Ts = list(c5.DEFAULT_SAMPLE_PERIODS)
    params = _actuator(actuator, set_)
    keep = [x for x in Ts if any(math.isclose(x, k) for k in (1e-6, 1e-5, 1e-4))] if plot_states else []
    out = c5.sampling_rate_sweep(
        params, tau_mov=tau_mov, u_max=u_max, sample_periods=Ts, land_after_motion=land_after_motion, keep=keep
    )
    results = out.pop("results", {})
    if plot:
        plot_sampling_sweep(out, plot)
    if plot_states and results:
        plot_closed_loop_states(results, plot_states)
    if as_json:
        _echo_json(out)
        return
    typer.echo(
        f"{params.name} (z_max = {params.z_max * 1e3:g} mm), quintic cycle tau_mov = {tau_mov * 1e3:g} ms, "
        f"u_max = {u_max:g} V{' with --land-after-motion' if land_after_motion else ''}"
    )
    typer.echo(
        "  (v_c: landing velocity on the final stop; 'gap': never touched it, gap left at the end of the "
        "operation; eq: (5.42) over all impacts of the operation)"
    )
    for line in c5.format_sweep_table(out):
        typer.echo("  " + line)
    for f in (plot, plot_states):
        if f:
            typer.echo(f"  figure: {f}")


# ----------------------------------------------------------------------------- sensorless
def _number_list(flag: str, text: Optional[str], default, *, unit: str):
    if not text:
        return list(default)
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ParameterError(f"{flag} {text!r}: give comma-separated numbers ({unit})") from None
    if not vals:
        raise ParameterError(f"{flag}: give at least one value ({unit})")
    return vals


@smc_app.command("sensorless")
@friendly
def sensorless(
    actuator: Optional[str] = actuator_option(None, _ACT_DEFAULT),
    set_: Optional[List[str]] = set_option(),
    valves: int = typer.Option(1000, "--valves", help="Perturbed valves, the same in every row (σ_p = 1 %)."),
    rates: Optional[str] = typer.Option(
        None, "--rates", help="Comma-separated sample rates [Hz] (default 20e3,50e3,100e3,1e6)."
    ),
    delta_eps: Optional[str] = typer.Option(
        None, "--delta-eps", help="Comma-separated estimator model errors Δε (default 0.003,0.01,0.03,0.1)."
    ),
    sigma_current: float = typer.Option(2e-3, "--sigma-current", help="Probe noise on the current [A]."),
    adc_step: float = typer.Option(0.0, "--adc-step", help="ADC quantization step of the current [A] (0: none)."),
    contact: bool = typer.Option(True, "--contact/--no-contact", help="Whether a contact signal is measured."),
    land_after_motion: bool = typer.Option(
        True,
        "--land-after-motion/--no-land-after-motion",
        help="Apply the expert rules (5.31) once t >= t_f (else the making armature hovers above z_min).",
    ),
    open_loop: bool = typer.Option(
        True, "--open-loop/--no-open-loop", help="Include the uncontrolled pulse and the open-loop POS rows."
    ),
    diagnosis: bool = typer.Option(
        True, "--diagnosis/--no-diagnosis", help="At 100 kHz and Δε = 0.01: switch noise, model error, lag off in turn."
    ),
    tuning_valves: int = typer.Option(8, "--tuning-valves", help="Valves (another seed) Q is tuned on."),
    seed: int = typer.Option(0, "--seed", help="Seed of the valves, estimator errors and probe noise."),
    quick: bool = typer.Option(
        False, "--quick", help="Reduced size: 24 valves, 100 kHz and 1 MHz, Δε = 0.01, 4 tuning valves."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write the comparison figure."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Progress on stderr."),
):
    """Sensorless SMC (beyond the thesis): the Chapter 5 law on a real-time EKF estimate, against open loop."""
    from .._startup import fast_numba_startup

    fast_numba_startup()
    from ..thesis import sensorless as S

    R = _number_list("--rates", rates, (100e3, 1e6) if quick else S.DEFAULT_RATES, unit="Hz")
    D = _number_list("--delta-eps", delta_eps, (0.01,) if quick else S.DEFAULT_DELTA_EPS, unit="-")
    for r in R:
        _positive_option("--rates", r, "Hz")
    if not (valves >= 1):
        raise ParameterError(f"--valves = {valves}: give at least 1 valve")
    if quick:
        valves = min(valves, 24)
        tuning_valves = min(tuning_valves, 4)
    params = _actuator(actuator, set_)

    def say(stage, done, total):
        if progress and not as_json:
            typer.echo(f"  {stage}: {done}/{total}", err=True)

    out = S.comparison(
        params,
        n_valves=valves,
        seed=seed,
        rates=R,
        delta_eps=D,
        sigma_current=sigma_current,
        adc_step=adc_step,
        contact=contact,
        land_after_motion=land_after_motion,
        open_loop=open_loop,
        tuning_valves=tuning_valves,
        diagnosis=diagnosis,
        progress=say,
    )
    out["findings"] = S.findings(out)
    if plot:
        from ..plotting.control import plot_sensorless_comparison

        plot_sensorless_comparison(out, plot)
    if as_json:
        _echo_json(out)
        return
    typer.echo(
        f"{params.name}: {valves} perturbed valves, sigma_current = {sigma_current:g} A, "
        f"adc_step = {adc_step:g} A, contact signal {'on' if contact else 'off'}; v_c,eq (5.42) over the "
        "runs that landed"
    )
    for line in S.format_table(out):
        typer.echo("  " + line)
    for k, f in out["findings"].items():
        typer.echo(
            f"  {k}: breaking mean {f['breaking_mean']:.4f} m/s, below POS: {f['below_pos']}, "
            f"ratio to exact-state SMC: {f['ratio_to_exact'] if f['ratio_to_exact'] is None else round(f['ratio_to_exact'], 2)}"
        )
    if plot:
        typer.echo(f"  figure: {plot}")
