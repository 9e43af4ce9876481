"""Command-line interface: ``softlanding --help``.

Every command prints human-readable tables by default, ``--json`` for scripts, and ``--plot FILE``
writes a figure. Errors in the input (parameter files, signals, options) end with exit code 2 and a
single line naming the field and the fix, never a traceback.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import List, Optional

import typer


if __name__ == "__main__":  # pragma: no cover - ``python -m softlanding.cli``
    # Run the importable module instead, so the sub-command modules (which import from
    # ``softlanding.cli``) never see a half-built copy of this file.
    from softlanding.cli import main as _main

    sys.exit(_main())

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Soft-landing control of short-stroke single-coil reluctance actuators (solenoid valves, relays).",
)
actuators_app = typer.Typer(help="List the built-in actuator presets, or show one with units.",
                            invoke_without_command=True)
app.add_typer(actuators_app, name="actuators")


from ._cli_common import _echo_json, _fail, _load, friendly, json_clean  # noqa: E402,F401 (re-exported)


# ----------------------------------------------------------------------------------- actuators
@actuators_app.callback()
@friendly
def actuators_list(ctx: typer.Context,
                   as_json: bool = typer.Option(False, "--json", help="Print JSON instead of a table.")):
    """List the built-in presets (named after the thesis tables)."""
    if ctx.invoked_subcommand is not None:
        return
    from .actuators import list_presets

    rows = list_presets()
    if as_json:
        _echo_json([{"name": n, "description": d} for n, d in rows])
        return
    width = max(len(n) for n, _ in rows)
    for n, d in rows:
        typer.echo(f"{n:<{width}}  {d.splitlines()[0] if d else ''}")


@actuators_app.command("show")
@friendly
def actuators_show(name: str = typer.Argument(..., help="Preset name or TOML file."),
                   set_: Optional[List[str]] = typer.Option(None, "--set", help="Override a field: --set z_max=1.4e-3"),
                   as_json: bool = typer.Option(False, "--json", help="Print JSON.")):
    """Print one parameter set with symbols and SI units."""
    p = _load(name, set_)
    if as_json:
        _echo_json(p.as_dict())
        return
    typer.echo(f"{p.name}: {p.description}")
    rows = p.describe()
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(str(r[1])) for r in rows)
    w2 = max(len(str(r[2])) for r in rows)
    for field, symbol, long_name, value, unit in rows:
        v = "-" if value is None else f"{value:.6g}"
        typer.echo(f"  {field:<{w0}}  {symbol:<{w1}}  {long_name:<{w2}}  {v:>12} {unit}")


# ----------------------------------------------------------------------------------- simulate
@app.command()
@friendly
def simulate(
    actuator: str = typer.Option("thesis-table-3.1", "--actuator", "-a", help="Preset name or TOML file."),
    set_: Optional[List[str]] = typer.Option(None, "--set", help="Override a parameter, e.g. --set z_max=1.4e-3 (repeatable)."),
    model: str = typer.Option("fk", "--model", help="fk (RAM-FK) or ja (RAM-JA)."),
    operation: str = typer.Option("making", "--operation", help="making (from z_max, de-energized) or breaking (from z_min, held)."),
    voltage: Optional[float] = typer.Option(None, "--voltage", help="Constant coil voltage [V]."),
    current: Optional[float] = typer.Option(None, "--current", help="Constant coil current [A]."),
    signal: Optional[Path] = typer.Option(None, "--signal", help="CSV with columns time [s] and voltage [V] or current [A]."),
    signal_input: Optional[str] = typer.Option(None, "--input", help="With --signal: which column is the input when both exist."),
    hold_voltage: float = typer.Option(50.0, "--hold-voltage", help="Breaking: steady holding voltage before t = 0 [V]."),
    t_end: float = typer.Option(20e-3, "--t-end", help="Simulated time [s]."),
    diode: bool = typer.Option(False, "--diode/--no-diode", help="Six-mode automaton (Fig. 3.2): a diode keeps ι ≥ 0."),
    rtol: float = typer.Option(1e-8, "--rtol", help="Relative tolerance of the integrator."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Write a figure (PNG/SVG/PDF)."),
    csv_out: Optional[Path] = typer.Option(None, "--csv", help="Write the trajectory as CSV."),
):
    """Simulate one operation of an actuator and report its contacts (impact velocities)."""
    from ._startup import fast_numba_startup

    fast_numba_startup()
    from .errors import SignalError
    from .sim import read_signal_csv
    from .sim.simulate import simulate as run

    given = [x is not None for x in (voltage, current, signal)]
    if sum(given) != 1:
        raise SignalError("give exactly one input: --voltage V, --current A or --signal CSV")
    if model not in ("fk", "ja"):
        raise SignalError(f"--model {model!r}: use fk or ja")
    if operation not in ("making", "breaking"):
        raise SignalError(f"--operation {operation!r}: use making or breaking")
    params = _load(actuator, set_)
    if voltage is not None:
        sig, kind = voltage, "voltage"
    elif current is not None:
        sig, kind = current, "current"
    else:
        sig = read_signal_csv(signal, quantity=signal_input)
        kind = sig.quantity
    t0 = time.perf_counter()
    res = run(params, sig, model=model, input=kind, operation=operation, t_end=t_end, hold_voltage=hold_voltage,
              diode=diode, rtol=rtol)
    wall = time.perf_counter() - t0
    if plot:
        res.plot(plot, title=f"{params.name}, RAM-{model.upper()}, {operation}")
    if csv_out:
        res.to_csv(csv_out)
    s = res.summary()
    s["wall_time"] = wall
    if as_json:
        _echo_json(s)
        return
    typer.echo(f"{params.name}, RAM-{model.upper()}, {operation}, {kind} input, t_end = {t_end * 1e3:g} ms")
    if not res.contacts:
        typer.echo("  no contact: the armature did not reach a stop")
    for c in res.contacts:
        kind_c = "impact" if c.bounce_index == 0 else f"bounce {c.bounce_index}"
        typer.echo(f"  {kind_c:<10} t = {c.time * 1e3:8.4f} ms  z = {c.position * 1e3:.4f} mm  v = {c.velocity:+.4f} m/s")
    eb = s["energy"]
    typer.echo(f"  bounces: {s['bounces']}, energy in: {eb['terminal'] * 1e3:.4f} mJ, "
               f"balance residual: {eb['relative_residual']:.1e}, wall time {wall * 1e3:.1f} ms")
    if plot:
        typer.echo(f"  figure: {plot}")


# ----------------------------------------------------------------------------------- demo
@app.command()
@friendly
def demo(out: Path = typer.Option(Path("out/demo"), "--out", help="Folder for the figures."),
         as_json: bool = typer.Option(False, "--json", help="Print JSON.")):
    """Uncontrolled 50 V / 0 V cycle of the thesis-table-3.1 valve (z_max = 1.4 mm), with figures."""
    from .demo import run_demo

    summary = run_demo(out)
    if as_json:
        _echo_json(summary)
        return
    for line in summary["lines"]:
        typer.echo(line)


# --- sub-commands --- (one line per sub-app module; modules import heavy code inside commands only)
from .cli_smc import smc_app  # noqa: E402

app.add_typer(smc_app, name="smc")
app.add_typer(__import__("softlanding.cli_montecarlo", fromlist=["montecarlo_app"]).montecarlo_app, name="montecarlo")
app.command("trajectory")(__import__("softlanding.cli_trajectory", fromlist=["trajectory"]).trajectory)
app.add_typer(__import__("softlanding.cli_estimate", fromlist=["estimate_app"]).estimate_app, name="estimate")
app.command("reproduce")(__import__("softlanding.cli_reproduce", fromlist=["reproduce"]).reproduce)
app.add_typer(__import__("softlanding.cli_r2r", fromlist=["r2r_app"]).r2r_app, name="r2r")
app.add_typer(__import__("softlanding.cli_identify", fromlist=["identify_app"]).identify_app, name="identify")
app.command("identifiability")(__import__("softlanding.cli_identify", fromlist=["x"]).identifiability_cmd)
app.command("compare-models")(__import__("softlanding.cli_identify", fromlist=["x"]).compare_models_cmd)
# --- end sub-commands ---


def main():  # pragma: no cover - console entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
