"""``softlanding trajectory``: optimal soft-landing trajectories of Chapter 3 (POS and EOS).

Solves the probability-based (POS) or energy-optimal (EOS) optimal-control problem of one
operation and prints E[|V_c|] (3.20), E[|A_b|] (3.31), the electrical energy ∫ u ι dt and the
solve time (Table 3.3). ``--out`` writes the optimal trajectory, ``--signal-out`` the full-cycle
open-loop signals of Fig. 3.6 (time, voltage, current) for an arbitrary waveform generator, and
``--plot`` a Fig. 3.3-style figure. Heavy imports happen inside the command.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import List, Optional

import typer

from .common import _echo_json, _load, actuator_option, friendly, set_option
from .common import json_clean as _clean
from ..errors import ParameterError


def _check_supply_range(voltage, params, rel_tol: float = 1e-9):
    """Refuse a full-cycle signal that leaves the actuator's supply range [u_min, u_max]."""
    lo, hi = float(voltage.min()), float(voltage.max())
    span = params.u_max - params.u_min
    if lo < params.u_min - rel_tol * span or hi > params.u_max + rel_tol * span:
        raise ParameterError(
            f"the full-cycle signal spans {lo:.4g} .. {hi:.4g} V, outside the supply range u_min = {params.u_min:g} V .. "
            f"u_max = {params.u_max:g} V of actuator '{params.name}'; narrow --bounds to the supply range or fix "
            f"u_min/u_max; nothing written"
        )


def _pair(flag: str, text: Optional[str], unit: str):
    if text is None:
        return None
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        raise ParameterError(f"{flag} {text!r}: give two numbers separated by a comma, e.g. -45,45 ({unit})") from None
    if len(vals) != 2:
        raise ParameterError(f"{flag} {text!r}: give exactly two numbers separated by a comma ({unit})")
    return tuple(vals)


def trajectory(
    actuator: str = actuator_option("thesis-table-3.1"),
    set_: Optional[List[str]] = set_option(),
    operation: str = typer.Option(
        "making", "--operation", help="making (z_max -> z_min) or breaking (z_min -> z_max)."
    ),
    method: str = typer.Option(
        "pos", "--method", help="pos (probability-based, (3.10)) or eos (energy-optimal, (3.61))."
    ),
    sigma_z: float = typer.Option(2e-5, "--sigma-z", help="Std. deviation of the contact position in m (Table 3.2)."),
    t_final: float = typer.Option(3.5e-3, "--t-final", help="Length of the optimized interval in s (Table 3.2)."),
    z_final: Optional[float] = typer.Option(None, "--z-final", help="Final position z_f in m (default mu_z)."),
    weights: Optional[str] = typer.Option(
        None,
        "--weights",
        help="POS weights w1,w2,w3 in SI (default 1e6,1,1; docs/thesis-corrections.md#c-t3-2-weights).",
    ),
    bounds: Optional[str] = typer.Option(
        None, "--bounds", help="Voltage bounds u_lb,u_ub in V (default u_min,u_max of the actuator)."
    ),
    resistance_range: Optional[str] = typer.Option(
        None, "--resistance-range", help="R_min,R_max in Ohm: tighten the bounds by (3.48) for current input."
    ),
    tol: float = typer.Option(1e-6, "--tol", help="Relative residual tolerance of solve_bvp."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
    out: Optional[Path] = typer.Option(None, "--out", help="Write the optimal trajectory as CSV (SI units)."),
    signal_out: Optional[Path] = typer.Option(
        None,
        "--signal-out",
        help="Write the full-cycle signals (time, voltage, current) as CSV (Fig. 3.6) "
        "for a waveform generator; checked against u_min/u_max of the actuator.",
    ),
    sample_rate: float = typer.Option(1e6, "--sample-rate", help="With --signal-out: sample rate of the file [Hz]."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write a Fig. 3.3-style figure (PNG/SVG/PDF)."),
):
    """Optimal soft-landing trajectory (Chapter 3): E[|Vc|], E[|Ab|], energy, solve time."""
    t_cli = time.perf_counter()
    if operation not in ("making", "breaking"):
        raise ParameterError(f"--operation {operation!r}: use making or breaking")
    if method not in ("pos", "eos"):
        raise ParameterError(f"--method {method!r}: use pos or eos")
    from ..design.optimal import DEFAULT_WEIGHTS, solve_optimal

    w = DEFAULT_WEIGHTS
    if weights is not None:
        try:
            w = tuple(float(x) for x in weights.split(","))
        except ValueError:
            raise ParameterError(f"--weights {weights!r}: give three numbers w1,w2,w3") from None
        if len(w) != 3:
            raise ParameterError(f"--weights {weights!r}: give exactly three numbers w1,w2,w3")
    needs = ("fk",) if bounds is not None and signal_out is None else ("fk", "supply")
    params = _load(actuator, set_, require=needs)
    if signal_out is not None and not (math.isfinite(sample_rate) and sample_rate > 0):
        raise ParameterError(f"--sample-rate {sample_rate!r}: give a positive sample rate in Hz")
    tr = solve_optimal(
        params,
        operation,
        method,
        sigma_z=sigma_z,
        t_final=t_final,
        z_final=z_final,
        weights=w,
        voltage_bounds=_pair("--bounds", bounds, "V"),
        resistance_range=_pair("--resistance-range", resistance_range, "Ohm"),
        tol=tol,
    )
    s = tr.summary()
    fc = None
    if signal_out is not None:
        from ..design.fullcycle import full_cycle

        fc = full_cycle(params, operation, tr, sample_period=1.0 / sample_rate)
        _check_supply_range(fc.voltage, params)
        fc.to_csv(signal_out)
        s["full_cycle"] = {
            "sample_rate": sample_rate,
            "voltage_range": [float(fc.voltage.min()), float(fc.voltage.max())],
            "supply_range": [params.u_min, params.u_max],
            "t_takeoff": fc.t_takeoff,
            "t_optimized_end": fc.t_optimized_end,
            "t_end": fc.t_end,
            "nominal_contacts": [c.as_dict() for c in fc.simulation.contacts],
            "csv": str(signal_out),
        }
    if out is not None:
        tr.to_csv(out)
    if plot is not None:
        from ..plotting.design import plot_optimal_trajectories

        plot_optimal_trajectories([tr], plot, title=f"{params.name}: {method.upper()} {operation}")
    s["wall_time"] = time.perf_counter() - t_cli
    if as_json:
        _echo_json(_clean(s))
        return
    st = s["settings"]
    typer.echo(
        f"{params.name}: {method.upper()} {operation}, sigma_z = {st['sigma_z']:g} m, t_f = {st['t_final']:g} s, "
        f"bounds [{st['voltage_bounds'][0]:g}, {st['voltage_bounds'][1]:g}] V"
    )
    typer.echo(
        f"  E[|Vc|] = {tr.expected_contact_velocity:.4f} m/s   E[|Ab|] = {tr.expected_bounced_acceleration:.3f} m/s^2"
        f"   energy = {tr.energy:.4f} J   cost J = {tr.cost:.6g}"
    )
    typer.echo(f"  {tr.message}; solve time {tr.solve_time:.2f} s")
    if fc is not None:
        cs = ", ".join(f"{c.velocity:+.4f}" for c in fc.simulation.contacts) or "none"
        typer.echo(
            f"  signal file: {sample_rate:g} samples/s, voltage {fc.voltage.min():.4g} .. {fc.voltage.max():.4g} V "
            f"within the supply range [{params.u_min:g}, {params.u_max:g}] V"
        )
        typer.echo(
            f"  full cycle: take-off at {fc.t_takeoff * 1e3:.4f} ms, optimized until {fc.t_optimized_end * 1e3:.4f} ms,"
            f" nominal contact velocities [m/s]: {cs}; signals: {signal_out}"
        )
    if out is not None:
        typer.echo(f"  trajectory: {out}")
    if plot is not None:
        typer.echo(f"  figure: {plot}")


trajectory = friendly(trajectory)
