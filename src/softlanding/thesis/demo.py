"""``softlanding demo``: the uncontrolled 50 V / 0 V cycle of the Chapter 3 solenoid valve, and
the probability-based optimal (POS) open-loop making and breaking beside it.

The thesis (Section 5.3.2) reports −1.572 m/s (making) and 0.873 m/s (breaking) for a square
voltage of 50 V and 0 V applied to the Table 3.1 valve with z_max = 1.4 mm. The demo simulates the
cycle with RAM-FK (Fig. 2.3 automaton, γ = 0), prints the contact velocities beside the thesis'
values, checks the energy balance, and writes the figures of u, ι, φ, z and v.

It then solves the POS trajectories of Chapter 3 (Table 3.1 valve, z_max = 1.6 mm, Table 3.2
settings), builds their full-cycle signals (Fig. 3.6) and applies them open loop to the nominal
valve as voltage (six-mode automaton with diode, Fig. 3.2) and as ideal current, beside the
uncontrolled 50 V / 0 V commutations of the same valve.
"""

from __future__ import annotations

import time
from pathlib import Path

from ..model import preset
from ..plotting.design import plot_full_cycle_signal
from ..sim import piecewise_constant, simulate
from .published import THESIS_UNCONTROLLED


def run_demo(out: Path | str = "out/demo", half_period: float = 15e-3) -> dict:
    """Simulate a 50 V / 0 V cycle (``half_period`` each) and write figures into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    valve = preset("thesis-table-3.1").with_overrides(z_max=1.4e-3)
    sig = piecewise_constant([0.0, half_period], [50.0, 0.0], "voltage")
    t0 = time.perf_counter()
    cycle = simulate(valve, sig, operation="making", t_end=2 * half_period, rtol=1e-8)
    wall = time.perf_counter() - t0
    # the thesis' breaking starts in the 50 V steady state: simulate that too
    breaking = simulate(valve, 0.0, operation="breaking", hold_voltage=50.0, t_end=half_period, rtol=1e-8)
    making = [c for c in cycle.contacts if c.position == valve.z_min]
    opening = [c for c in cycle.contacts if c.position == valve.z_max]
    rows = []
    lines = [
        f"{valve.name} (z_max = {valve.z_max * 1e3:.1f} mm), RAM-FK, uncontrolled 50 V / 0 V cycle, "
        f"{half_period * 1e3:g} ms each",
        "",
        f"{'operation':<10} {'contact t [ms]':>15} {'v_c [m/s]':>11} {'thesis [m/s]':>13} {'diff':>7}",
    ]
    for op, contacts in (("making", making), ("breaking", opening)):
        for c in contacts[:1]:
            ref = THESIS_UNCONTROLLED[op]
            diff = (c.velocity - ref) / abs(ref)
            rows.append(
                {"operation": op, "time": c.time, "velocity": c.velocity, "thesis": ref, "relative_difference": diff}
            )
            lines.append(f"{op:<10} {c.time * 1e3:15.4f} {c.velocity:11.4f} {ref:13.3f} {diff:+7.1%}")
    bc = breaking.first_contact
    if bc is not None:
        lines.append(
            f"{'breaking*':<10} {bc.time * 1e3:15.4f} {bc.velocity:11.4f} "
            f"{THESIS_UNCONTROLLED['breaking']:13.3f} "
            f"{(bc.velocity - THESIS_UNCONTROLLED['breaking']) / THESIS_UNCONTROLLED['breaking']:+7.1%}"
        )
        lines.append("  * from the exact 50 V steady state at z_min (t counted from the switch-off)")
    eb = cycle.energy_balance()
    lines += [
        "",
        f"energy delivered {eb['terminal'] * 1e3:.3f} mJ = resistive {eb['resistive'] * 1e3:.3f} + eddy "
        f"{eb['eddy'] * 1e3:.4f} + damping {eb['damping'] * 1e3:.4f} + impacts {eb['impact'] * 1e3:.4f} "
        f"+ stored changes; relative residual {eb['relative_residual']:.1e}",
        f"integration: {cycle.stats['accepted_steps']} steps, {cycle.stats['rhs_evaluations']} RHS evaluations, "
        f"wall time {wall * 1e3:.1f} ms",
    ]
    fig = out / "uncontrolled_cycle.png"
    cycle.plot(fig, title="thesis-table-3.1, z_max = 1.4 mm: uncontrolled 50 V / 0 V")
    lines.append(f"figure: {fig}")
    pos = pos_open_loop(out)
    lines += [""] + pos["lines"]
    return {
        "contacts": rows,
        "energy": eb,
        "figures": [str(fig)] + pos["figures"],
        "lines": lines,
        "wall_time": wall,
        "pos_open_loop": pos["rows"],
    }


def pos_open_loop(out: Path | str = "out/demo") -> dict:
    """POS open-loop making and breaking of the Table 3.1 valve beside the uncontrolled commutations.

    For each operation: E[|V_c|] of the optimal trajectory (3.20), the nominal contact velocities
    when its full-cycle signal (Fig. 3.6) is applied as voltage (diode automaton) and as ideal
    current, and the uncontrolled 50 V / 0 V contact velocity of the same valve.
    """
    from .chapter3 import chapter3_actuator, current_signal, full_cycle_signals

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    valve = chapter3_actuator()
    t0 = time.perf_counter()
    cycles = full_cycle_signals(valve, "pos")
    t_solve = time.perf_counter() - t0
    unc = {
        "making": simulate(valve, 50.0, operation="making", t_end=12e-3, diode=True),
        "breaking": simulate(valve, 0.0, operation="breaking", hold_voltage=50.0, t_end=12e-3, diode=True),
    }
    lines = [
        f"{valve.name} (z_max = {valve.z_max * 1e3:.1f} mm), POS open loop (Table 3.2 settings) vs uncontrolled "
        "50 V / 0 V, RAM-FK with diode (Fig. 3.2)",
        "",
        f"{'operation':<10} {'E|Vc| POS':>10} {'POS voltage':>12} {'POS current':>12} {'uncontrolled':>13}   "
        "first contact velocity [m/s]",
    ]
    rows = []
    figures = []
    for op in ("making", "breaking"):
        fc = cycles[op]
        by_v = fc.simulate(valve, "voltage")
        # current source: breaking starts in the steady state of the current that ends the making
        # signal (u_ub/R); the signal's first sample already carries the jump of (3.44) at t = 0
        cur_kw = {"hold_voltage": fc.hold_voltage} if op == "breaking" else {}
        by_i = simulate(valve, current_signal(fc), input="current", operation=op, t_end=fc.t_end, **cur_kw)
        first = {
            k: (r.first_contact.velocity if r.first_contact is not None else float("nan"))
            for k, r in (("voltage", by_v), ("current", by_i), ("uncontrolled", unc[op]))
        }
        ev = fc.trajectory.expected_contact_velocity
        rows.append(
            {
                "operation": op,
                "expected_contact_velocity": ev,
                "voltage_input": first["voltage"],
                "current_input": first["current"],
                "uncontrolled": first["uncontrolled"],
                "bounces_voltage": max(len(by_v.contacts) - 1, 0),
                "bounces_current": max(len(by_i.contacts) - 1, 0),
                "t_takeoff": fc.t_takeoff,
                "t_optimized_end": fc.t_optimized_end,
            }
        )
        lines.append(
            f"{op:<10} {ev:10.4f} {first['voltage']:12.4f} {first['current']:12.4f} {first['uncontrolled']:13.4f}"
        )
        fig = out / f"pos_{op}_full_cycle.png"
        plot_full_cycle_signal(fc, fig, title=f"{valve.name}: POS {op}, full-cycle open-loop signals (Fig. 3.6)")
        figures.append(str(fig))
    lines += [f"POS solves and full-cycle signals: {t_solve:.1f} s; figures: {', '.join(figures)}"]
    return {"rows": rows, "lines": lines, "figures": figures, "solve_time": t_solve}
