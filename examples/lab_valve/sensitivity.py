"""How far the open-loop landing of the tutorial's valve moves with the model errors.

    python examples/lab_valve/sensitivity.py my-valve.toml [--save rows.json]

Designs the POS signals (Chapter 3) of both operations on the controller's model (my-valve.toml,
datasheet + identification), with the fields of one group replaced by the true values, and
applies each open loop to the true valve (true_valve.toml). Prints the first impact velocity
[m/s] per case, and the uncontrolled pulses (u_max from z_max; 0 V from the held armature).
"""

import json
import sys
from pathlib import Path

from softlanding.design.fullcycle import full_cycle
from softlanding.design.optimal import solve_optimal
from softlanding.model import load_actuator
from softlanding.sim.simulate import simulate

TRUE = load_actuator(str(Path(__file__).with_name("true_valve.toml")))
IDENTIFIED = ("R", "R_g0", "dR_g0", "k1", "k2", "R_c0", "phi_sat")
CASES = {
    "datasheet + identified (the tutorial's model)": (),
    "... with the true m_mov": ("m_mov",),
    "... with the true k_sp": ("k_sp",),
    "... with the true c_f": ("c_f",),
    "... with the true k_eddy": ("k_eddy",),
    "... with the true m_mov, k_sp, c_f, k_eddy (identified gap and core)": ("m_mov", "k_sp", "c_f", "k_eddy"),
    "... every field true": ("m_mov", "k_sp", "c_f", "k_eddy") + IDENTIFIED,
}


def open_loop(model, operation: str) -> float:
    fc = full_cycle(model, operation, solve_optimal(model, operation, "pos"))
    c = fc.simulate(TRUE).contacts
    return float(c[0].velocity) if c else float("nan")


def uncontrolled(operation: str) -> float:
    if operation == "making":
        r = simulate(TRUE, TRUE.u_max, operation="making", t_end=12e-3)
    else:
        r = simulate(TRUE, 0.0, operation="breaking", hold_voltage=TRUE.u_max, diode=True, t_end=12e-3)
    return float(r.contacts[0].velocity)


def main(path: str, save: str | None = None) -> None:
    model = load_actuator(path)
    rows = {"uncontrolled pulse": {op: uncontrolled(op) for op in ("making", "breaking")}}
    for name, fields in CASES.items():
        m = model.with_overrides(**{f: getattr(TRUE, f) for f in fields}) if fields else model
        rows[name] = {op: open_loop(m, op) for op in ("making", "breaking")}
    if save:
        Path(save).write_text(json.dumps(rows, indent=2))
    print(f"{'first impact velocity on the true valve [m/s]':72s} {'making':>8s} {'breaking':>9s}")
    for name, v in rows.items():
        print(f"{name:72s} {v['making']:+8.3f} {v['breaking']:+9.3f}")


if __name__ == "__main__":
    args = sys.argv[1:]
    main(args[0], args[args.index("--save") + 1] if "--save" in args else None)
