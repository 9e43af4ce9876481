"""User-facing RAM-GP simulation (generalized Preisach core), on :mod:`softlanding.sim.kernel_gp`.

Reached through ``simulate(actuator, signal, model="gp", preisach=...)``. The hysteresis memory
(direction of magnetization and the stack of reversal points of H_e) is part of the discrete state;
a simulation returns it in ``result.settings["preisach_memory"]`` and accepts it back through
``memory=`` so that runs can be chained (a breaking run starts from the memory of its steady state).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError, SignalError, SimulationError
from ..model.preisach import PreisachParameters, preisach_preset
from ..model.reluctance import gap_reluctance
from . import kernel as K
from . import kernel_gp as KG
from .result import Contact, SimulationResult
from .signals import Signal, constant

STACK_CAPACITY = 256


@dataclass(frozen=True)
class PreisachMemory:
    """Discrete hysteresis state of RAM-GP: reversal points of H_e [A/m] (oldest first) and the
    direction of magnetization (+1 ascending, −1 descending). Empty = demagnetized."""

    reversals: tuple = ()
    direction: float = 1.0

    def as_dict(self) -> dict:
        return {"reversals": [float(x) for x in self.reversals], "direction": float(self.direction)}


def pack_gp(actuator) -> np.ndarray:
    """The kernel vector (``kernel.P_*``) of the mechanics, coil and gap, (2.12)-(2.33)."""
    missing = [f for f in ("l_c", "A_c") if getattr(actuator, f) is None]
    if missing:
        raise ParameterError(f"{missing[0]} is missing: RAM-GP needs the core length l_c [m] and area A_c [m^2]; "
                             "add them to the actuator (e.g. preset thesis-table-2.2)")
    p = np.zeros(K.N_PARAMS)
    for idx, name in ((K.P_M, "m_mov"), (K.P_KSP, "k_sp"), (K.P_ZSP, "z_sp"), (K.P_CF, "c_f"), (K.P_FC, "f_coulomb"),
                      (K.P_ZMIN, "z_min"), (K.P_ZMAX, "z_max"), (K.P_GAMMA, "gamma"), (K.P_R, "R"), (K.P_N, "N"),
                      (K.P_KEDDY, "k_eddy"), (K.P_RG0, "R_g0"), (K.P_DRG0, "dR_g0"), (K.P_K1, "k1"), (K.P_K2, "k2"),
                      (K.P_LC, "l_c"), (K.P_AC, "A_c")):
        p[idx] = getattr(actuator, name)
    return p


def _preisach(preisach) -> PreisachParameters:
    if preisach is None:
        return preisach_preset()
    if isinstance(preisach, str):
        return preisach_preset(preisach)
    if not isinstance(preisach, PreisachParameters):
        raise ParameterError(f"preisach must be a PreisachParameters or a preset name, not {type(preisach).__name__}")
    return preisach


def run_gp(actuator, preisach, sig: Signal, *, input, t_end, y0, mech0, fixed, rtol, atol=None, h_max=None,
           max_steps=2_000_000, record=True, diode=False, t_start=0.0, cap=4096, stop_at_rest=False,
           memory: PreisachMemory | None = None):
    """Low-level run: returns the raw kernel tuple (see :func:`kernel_gp.integrate_gp`)."""
    from .simulate import default_atol

    pr = _preisach(preisach)
    p = pack_gp(actuator)
    gp = pr.pack(actuator.l_c, actuator.A_c)
    if atol is None:
        atol = default_atol(actuator, rtol)
    atol = np.array(np.broadcast_to(np.asarray(atol, dtype=float), (4,)), dtype=float)
    if input == "current" and actuator.k_eddy == 0.0:
        raise SimulationError("RAM-GP with k_eddy = 0 under current input is a differential-algebraic system; "
                              "set k_eddy > 0 or use voltage input")
    memory = memory or PreisachMemory()
    stack = np.zeros(STACK_CAPACITY)
    if len(memory.reversals) > STACK_CAPACITY:
        raise SimulationError(f"the Preisach memory holds {len(memory.reversals)} reversal points, more than "
                              f"the capacity {STACK_CAPACITY}")
    stack[:len(memory.reversals)] = memory.reversals
    res = KG.integrate_gp(K.INPUT_VOLTAGE if input == "voltage" else K.INPUT_CURRENT, p, gp, sig.times, sig.values,
                          sig.interp_code, float(t_start), float(t_end), np.ascontiguousarray(y0, dtype=float),
                          int(mech0), False, bool(fixed), bool(diode), bool(stop_at_rest), float(rtol), atol,
                          float(math.inf if h_max is None else h_max), int(max_steps), bool(record), int(cap),
                          stack, len(memory.reversals), float(memory.direction))
    status = int(res[0])
    if status != K.STATUS_OK:
        msg = {
            K.STATUS_STEP_UNDERFLOW: "the step size fell below the round-off limit",
            K.STATUS_MAX_STEPS: f"the step budget of {max_steps} steps was exhausted",
            K.STATUS_NONFINITE: "the state became non-finite (NaN or inf)",
            KG.STATUS_STACK_FULL: f"more than {STACK_CAPACITY} nested reversals of the magnetization "
                                  "(the Preisach memory is full; the input oscillates without wiping out)",
        }[status]
        raise SimulationError(f"RAM-GP simulation could not meet rtol = {rtol:g}: {msg}; loosen rtol/atol, raise "
                              "max_steps, or check the parameters and input")
    return res


def memory_of(res) -> PreisachMemory:
    stack, n, direction = res[11], int(res[12]), float(res[13])
    return PreisachMemory(tuple(float(x) for x in stack[:n]), direction)


def steady_state_gp(actuator, preisach=None, *, input="voltage", value=50.0, position=None, settle_time=None,
                    rtol=1e-10):
    """State (z, v, φ, F_c) and :class:`PreisachMemory` at rest at ``position`` (default z_min) after
    energizing the demagnetized core with a constant voltage (or current) ``value`` for
    ``settle_time`` (default 40 electrical time constants), as for RAM-JA."""
    z = actuator.z_min if position is None else float(position)
    Rg = gap_reluctance(z, actuator.R_g0, actuator.dR_g0, actuator.k1, actuator.k2)
    tau = actuator.N ** 2 / Rg / actuator.R + 1e-4
    t_settle = settle_time if settle_time is not None else 40.0 * tau
    res = run_gp(actuator, preisach, constant(value), input=input, t_end=t_settle,
                 y0=np.array([z, 0.0, 0.0, 0.0]), mech0=K.MECH_MOTION, fixed=True, rtol=rtol, record=False)
    y = res[8].copy()
    y[0] = z
    y[1] = 0.0
    return y, memory_of(res)


def simulate_gp(actuator, signal, *, preisach=None, memory=None, input="voltage", operation=None, t_end=None,
                initial_state=None, hold_voltage=50.0, diode=False, fixed_position=False, rtol=1e-8, atol=None,
                max_step=None, max_steps=2_000_000, record=True, stop_at_rest=False) -> SimulationResult:
    """RAM-GP counterpart of :func:`softlanding.sim.simulate` (same arguments, plus ``preisach`` and
    ``memory``; see the module docstring)."""
    from .simulate import _energy_terms, as_signal, initial_mech_mode

    if t_end is None:
        t_end = 20e-3
    if not (math.isfinite(t_end) and t_end > 0):
        raise SimulationError(f"t_end = {t_end!r} s must be a positive number of seconds")
    if not (isinstance(rtol, (int, float)) and 1e-14 <= rtol < 1):
        raise SimulationError(f"rtol = {rtol!r} must lie in [1e-14, 1)")
    sig = as_signal(signal, t_end, input)
    if diode and input == "current" and sig.values.min() < 0:
        raise SignalError("diode = True with a negative current input: a diode cannot carry negative current")
    pr = _preisach(preisach)
    if initial_state is not None:
        y0 = np.asarray(initial_state, dtype=float)
        if y0.shape != (4,) or not np.all(np.isfinite(y0)):
            raise SimulationError("initial_state must be 4 finite numbers (z, v, phi, F_c)")
        if not (actuator.z_min <= y0[0] <= actuator.z_max):
            raise SimulationError(f"initial position z = {y0[0]:g} m is outside [z_min, z_max]")
        if memory is None and (y0[2] != 0.0 or y0[3] != 0.0):
            raise SimulationError("RAM-GP: an initial_state with phi or F_c != 0 needs the matching Preisach "
                                  "memory= (take it from result.settings['preisach_memory'] of the run that "
                                  "produced the state); the empty memory means the demagnetized core")
    elif operation == "breaking":
        y0, memory = steady_state_gp(actuator, pr, input=input,
                                     value=hold_voltage if input == "voltage" else hold_voltage / actuator.R)
    else:
        y0 = np.array([actuator.z_max, 0.0, 0.0, 0.0])
    if isinstance(memory, dict):
        memory = PreisachMemory(tuple(memory.get("reversals", ())), float(memory.get("direction", 1.0)))
    mech0 = initial_mech_mode(actuator, y0[0]) if not fixed_position else K.MECH_MOTION
    res = run_gp(actuator, pr, sig, input=input, t_end=t_end, y0=y0, mech0=mech0, fixed=fixed_position, rtol=rtol,
                 atol=atol, h_max=max_step, max_steps=max_steps, record=record, diode=diode,
                 stop_at_rest=stop_at_rest, memory=memory)
    (status, t, Y, mode, cur, volt, contacts, energy, yf, mode_f, stats) = res[:11]
    p = pack_gp(actuator)
    cl = [Contact(float(c[0]), float(c[1]), float(c[2]), int(c[3])) for c in contacts]
    mem = memory_of(res)
    return SimulationResult(
        time=t.copy(), position=Y[:, 0].copy(), velocity=Y[:, 1].copy(), flux=Y[:, 2].copy(), core_mmf=Y[:, 3].copy(),
        current=cur.copy(), voltage=volt.copy(), mode=mode.copy(), contacts=cl,
        energy=_energy_terms(actuator, p, K.MODEL_JA, y0, yf, energy), model="gp", input=input, reduced=False,
        actuator_name=getattr(actuator, "name", ""),
        settings={"operation": operation, "t_end": t_end, "rtol": rtol, "diode": diode,
                  "fixed_position": fixed_position, "hold_voltage": hold_voltage, "signal": sig.description,
                  "preisach": pr.as_dict(), "preisach_memory": mem.as_dict()},
        stats={"accepted_steps": int(stats[0]), "rejected_steps": int(stats[1]), "rhs_evaluations": int(stats[2]),
               "reversals": int(res[14]), "wipe_outs": int(res[15])},
    )
