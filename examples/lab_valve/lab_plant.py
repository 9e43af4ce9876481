"""The tutorial's lab plant: the true valve (true_valve.toml) behind the R2R plant protocol
(docs/r2r-plant-protocol.md), simulated with parameters the controller does not know.

    softlanding r2r run --actuator my-valve.toml --plant "python examples/lab_valve/lab_plant.py" ...

Each request is applied to the true valve with a cycle-to-cycle parameter deviation of 0.1 %
(what makes a real valve's landings differ from one commutation to the next); the answer is the
measured cost, the sum of the squared impact velocities of the operation [m²/s²].
"""

import json
import sys
from pathlib import Path

import numpy as np

from softlanding.control.r2r import CommutationInput, SimulatedPlant
from softlanding.model import load_actuator

TRUE = load_actuator(str(Path(__file__).with_name("true_valve.toml")))


def main() -> None:
    plant = SimulatedPlant(TRUE, sigma_p=1e-3, unit_spread=0.0, seed=7)
    for line in sys.stdin:
        msg = json.loads(line)
        if msg["type"] == "hello":
            print(json.dumps({"type": "hello", "protocol": 1, "device": TRUE.name}), flush=True)
        elif msg["type"] == "apply":
            inp = CommutationInput(
                msg["operation"],
                msg["quantity"],
                np.asarray(msg["time"], float),
                np.asarray(msg["value"], float),
                msg["interpolation"],
                float(msg["t_end"]),
                float(msg.get("hold", 0.0)),
            )
            ev = plant.evaluate(int(msg["commutation"]), inp)
            print(json.dumps({"type": "result", "cost": ev.cost}), flush=True)
        elif msg["type"] == "close":
            break


if __name__ == "__main__":
    main()
