"""
A live run-to-run session on a simulated plant
==============================================

Run-to-run control (Chapter 4, Appendix B) learns the input of the next commutation from the cost of
the last ones. Here the bang-bang voltage input (B.1) of the Appendix B valve is tuned by Bayesian
optimization (R2R-BO) on a simulated plant with cycle-to-cycle noise, and every operation is
committed to an SQLite session file, as ``softlanding r2r run`` does on a real rig (where the plant
is an external process speaking ``docs/r2r-plant-protocol.md``).
"""

import tempfile
from pathlib import Path

from softlanding.control import R2RLoop, Session, SimulatedPlant
from softlanding.control.session import read_session
from softlanding.plotting import plot_session
from softlanding.thesis.chapter4 import make_parametrizations, make_searches, nominal_actuator, voltage_setup

commutations = 12
setup = voltage_setup()
parametrizations = make_parametrizations(setup)
searches = make_searches("bo", "voltage", parametrizations, commutations, seed=0)
plant = SimulatedPlant(nominal_actuator(setup["actuator"]), sigma_z=1e-6, unit_spread=0.0, seed=0, run=0)

folder = Path(tempfile.mkdtemp())
session = Session(folder / "session.sqlite", {"input": "voltage", "search": "bo", "seed": 0})


def commit(j, operation, decision, evaluation, search):
    session.commit(j, operation, decision, evaluation.cost, evaluation.info, search.get_state())


with plant:
    R2RLoop(parametrizations, searches, plant, on_evaluation=commit).run(commutations)
session.close()

state = read_session(folder / "session.sqlite")
for op, d in state["operations"].items():
    print(f"{op:8s} first cost {d['cost'][0]:.3g} m²/s², best {d['best'][-1]:.3g} m²/s²")

fig = plot_session(state)
