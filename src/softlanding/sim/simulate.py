"""User-facing simulation API on top of the compiled kernel (:mod:`softlanding.sim.kernel`).

>>> from softlanding.model import preset
>>> from softlanding.sim import simulate
>>> valve = preset("thesis-table-3.1").with_overrides(z_max=1.4e-3)
>>> r = simulate(valve, 50.0, operation="making")
>>> round(r.first_contact.velocity, 2)      # doctest: +SKIP
-1.55
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..errors import ParameterError, SignalError, SimulationError
from ..model.reluctance import gap_reluctance
from ..model.saturation import core_energy_fk, core_mmf_fk, flux_from_current_fk
from . import kernel as K
from .result import Contact, SimulationResult
from .signals import Signal, constant, from_callable

MODELS = ("fk", "ja")
INPUTS = ("voltage", "current")
OPERATIONS = ("making", "breaking")

#: Typical magnitudes used for the absolute tolerances: atol = rtol * scale (z, v, e1, e2).
VELOCITY_SCALE = 1.0  # m/s
FLUX_SCALE = 1e-4  # Wb
MMF_SCALE = 100.0  # A


def pack_parameters(actuator, model: str = "fk", reduced: bool = False) -> np.ndarray:
    """Pack an :class:`~softlanding.model.ActuatorParameters` into the kernel's vector.

    The reduced forms use the Table 2.1 maps: reduced RAM-FK is RAM-FK with N = 1 and the reduced
    parameters (2.63)-(2.69); reduced RAM-JA has its own equations (2.71)-(2.78).
    """
    if model not in MODELS:
        raise ParameterError(f"model = {model!r} is not known; use one of {', '.join(MODELS)}")
    actuator.require(model)
    p = np.zeros(K.N_PARAMS)
    p[K.P_M] = actuator.m_mov
    p[K.P_KSP] = actuator.k_sp
    p[K.P_ZSP] = actuator.z_sp
    p[K.P_CF] = actuator.c_f
    p[K.P_FC] = actuator.f_coulomb
    p[K.P_ZMIN] = actuator.z_min
    p[K.P_ZMAX] = actuator.z_max
    p[K.P_GAMMA] = actuator.gamma
    p[K.P_R] = actuator.R
    p[K.P_N] = actuator.N
    p[K.P_KEDDY] = actuator.k_eddy
    p[K.P_RG0] = actuator.R_g0
    p[K.P_DRG0] = actuator.dR_g0
    p[K.P_K1] = actuator.k1
    p[K.P_K2] = actuator.k2
    if model == "fk":
        p[K.P_RC0] = actuator.R_c0
        p[K.P_PHISAT] = actuator.phi_sat
    else:
        p[K.P_MSAT] = actuator.M_sat
        p[K.P_B] = actuator.b
        p[K.P_C] = actuator.c
        p[K.P_KAPPA] = actuator.kappa
        p[K.P_ALPHA] = actuator.alpha
        p[K.P_LC] = actuator.l_c
        p[K.P_AC] = actuator.A_c
    if reduced:
        from ..model.reduced import reduce_fk, reduce_ja

        p[K.P_N] = 1.0
        if model == "fk":
            r = reduce_fk(actuator)
            p[K.P_KEDDY] = r.k_eddy_r
            p[K.P_RG0] = r.R_g0_r
            p[K.P_DRG0] = r.dR_g0_r
            p[K.P_RC0] = r.R_c0_r
            p[K.P_PHISAT] = r.lambda_sat
        else:
            r = reduce_ja(actuator)
            p[K.P_KEDDY] = r.k_eddy_r
            p[K.P_RG0] = r.R_g0_r
            p[K.P_DRG0] = r.dR_g0_r
            p[K.P_MSAT] = r.M_sat_r
            p[K.P_B] = r.b_r
            p[K.P_C] = r.c
            p[K.P_KAPPA] = r.kappa_r
            p[K.P_ALPHA] = r.alpha_r
    return p


def model_code(model: str, reduced: bool) -> int:
    if model == "fk":
        return K.MODEL_FK
    return K.MODEL_JA_REDUCED if reduced else K.MODEL_JA


def default_atol(actuator, rtol: float, reduced: bool = False) -> np.ndarray:
    """Absolute tolerances ``rtol × (z_max, 1 m/s, 1e-4 Wb (×N reduced), 100 A)``."""
    fs = FLUX_SCALE * (actuator.N if reduced else 1.0)
    return rtol * np.array([actuator.z_max, VELOCITY_SCALE, fs, MMF_SCALE])


def as_signal(signal, t_end: float | None = None, quantity: str = "") -> Signal:
    """Turn a number, a :class:`Signal`, an (times, values) pair or a callable into a Signal."""
    if isinstance(signal, Signal):
        return signal
    if isinstance(signal, (int, float, np.floating, np.integer)) and not isinstance(signal, bool):
        if not math.isfinite(float(signal)):
            raise SignalError(f"input value {signal!r} is not finite")
        return constant(float(signal), quantity)
    if callable(signal):
        if t_end is None:
            raise SignalError("a callable input needs t_end to be sampled")
        return from_callable(signal, t_end, quantity=quantity)
    if isinstance(signal, (tuple, list)) and len(signal) == 2:
        from .signals import piecewise_constant

        return piecewise_constant(signal[0], signal[1], quantity)
    raise SignalError(
        f"input of type {type(signal).__name__} is not understood; give a number, a Signal, "
        "(times, values) or a callable of t"
    )


def steady_state(actuator, *, model: str = "fk", input: str = "voltage", value: float = 50.0,
                 position: float | None = None, reduced: bool = False, settle_time: float | None = None,
                 rtol: float = 1e-10) -> np.ndarray:
    """State (z, v, e1, e2) at rest at ``position`` (default z_min) in the steady state of a
    constant voltage (ι = V/R) or current ``value``.

    RAM-FK: closed form, (2.37) with k_eddy irrelevant in steady state. RAM-JA: the hysteresis
    state depends on the history, so the coil is energized from the demagnetized state at fixed
    position for ``settle_time`` (default 40 electrical time constants) and the final state is used.
    """
    z = actuator.z_min if position is None else float(position)
    i_ss = value / actuator.R if input == "voltage" else value
    if model == "fk":
        p = pack_parameters(actuator, "fk", reduced)
        Rg = gap_reluctance(z, p[K.P_RG0], p[K.P_DRG0], p[K.P_K1], p[K.P_K2])
        e1 = flux_from_current_fk(i_ss, p[K.P_N], Rg, p[K.P_RC0], p[K.P_PHISAT])
        return np.array([z, 0.0, e1, 0.0])
    p = pack_parameters(actuator, model, reduced)
    Rg = gap_reluctance(z, actuator.R_g0, actuator.dR_g0, actuator.k1, actuator.k2)
    # electrical time constant with the unsaturated, gap-dominated inductance N²/R_g (2.13)
    tau = actuator.N ** 2 / Rg / actuator.R + 1e-4
    t_settle = settle_time if settle_time is not None else 40.0 * tau
    res = _run(actuator, constant(value), model=model, input=input, t_end=t_settle,
               y0=np.array([z, 0.0, 0.0, 0.0]), mech0=K.MECH_MOTION, fixed=True, reduced=reduced, rtol=rtol,
               record=False)
    y = res[8].copy()
    y[0] = z
    y[1] = 0.0
    return y


def _run(actuator, sig: Signal, *, model, input, t_end, y0, mech0, fixed, reduced, rtol, atol=None,
         h_max=None, max_steps=2_000_000, record=True, diode=False, blocked0=False, t_start=0.0, cap=4096, stop_at_rest=False):
    p = pack_parameters(actuator, model, reduced)
    if atol is None:
        atol = default_atol(actuator, rtol, reduced)
    atol = np.array(np.broadcast_to(np.asarray(atol, dtype=float), (4,)), dtype=float)
    if h_max is None:
        h_max = math.inf
    if model == "ja" and input == "current" and actuator.k_eddy == 0.0:
        raise SimulationError(
            "RAM-JA with k_eddy = 0 under current input is a differential-algebraic system that needs the "
            "current's derivative; set k_eddy > 0 or use voltage input"
        )
    res = K.integrate(model_code(model, reduced), K.INPUT_VOLTAGE if input == "voltage" else K.INPUT_CURRENT, p,
                      sig.times, sig.values, sig.interp_code, float(t_start), float(t_end),
                      np.ascontiguousarray(y0, dtype=float), int(mech0), bool(blocked0), bool(fixed), bool(diode),
                      bool(stop_at_rest),
                      float(rtol), atol, float(h_max), int(max_steps), bool(record), int(cap))
    status = int(res[0])
    if status != K.STATUS_OK:
        t_fail = float(res[1][-1]) if record and len(res[1]) else float("nan")
        msg = {
            K.STATUS_STEP_UNDERFLOW: "the step size fell below the round-off limit",
            K.STATUS_MAX_STEPS: f"the step budget of {max_steps} steps was exhausted",
            K.STATUS_NONFINITE: "the state became non-finite (NaN or inf)",
        }[status]
        raise SimulationError(
            f"simulation could not meet rtol = {rtol:g}: {msg} (last recorded t = {t_fail:.6g} s); "
            "loosen rtol/atol, raise max_steps, or check the parameters and input for non-physical values"
        )
    return res


def initial_mech_mode(actuator, z: float) -> int:
    if z <= actuator.z_min:
        return K.MECH_LOWER
    if z >= actuator.z_max:
        return K.MECH_UPPER
    return K.MECH_MOTION


def simulate(actuator, signal, *, model: str = "fk", input: str = "voltage", operation: str | None = None,
             t_end: float | None = None, initial_state: Sequence[float] | None = None,
             hold_voltage: float = 50.0, diode: bool = False, fixed_position: bool = False,
             reduced: bool = False, rtol: float = 1e-8, atol=None, max_step: float | None = None,
             max_steps: int = 2_000_000, record: bool = True, stop_at_rest: bool = False,
             preisach=None, memory=None) -> SimulationResult:
    """Simulate the actuator's hybrid automaton under an input signal.

    Parameters
    ----------
    actuator : ActuatorParameters
        Validated parameter set (see :mod:`softlanding.model`).
    signal : float, Signal, (times, values) or callable
        Coil voltage [V] (``input="voltage"``) or coil current [A] (``input="current"``).
    model : {"fk", "ja", "gp"}
        RAM-FK (2.56)-(2.58), RAM-JA (2.59)-(2.61) or the generalized-Preisach reference model RAM-GP
        (:mod:`softlanding.sim.gp`, docs/ram-gp.md; not with ``reduced``).
    input : {"voltage", "current"}
        Which electrical signal is imposed; the other is the output, (2.15)/(2.16).
    operation : {"making", "breaking"}, optional
        Making starts at rest on z_max, de-energized; breaking starts at rest on z_min in the steady
        state of ``hold_voltage`` (for current input: of the current hold_voltage/R).
    t_end : float, optional
        Final time [s]; default 20 ms.
    initial_state : (z, v, e1, e2), optional
        Overrides ``operation``. e1 is φ [Wb] (λ for ``reduced``), e2 is F_c [A] (M_c# reduced).
    diode : bool
        Six-mode automaton of Fig. 3.2 (or Fig. B.2 when k_eddy = 0): a diode keeps the coil current
        non-negative. Voltage input only.
    fixed_position : bool
        Hold the armature at its initial position (magnetic tests, identification records).
    reduced : bool
        Simulate the reduced form of Section 2.4.1 (states z, v, λ, M_c#).
    rtol, atol : float, optional
        Integrator tolerances; atol defaults to ``rtol × (z_max, 1 m/s, 1e-4 Wb, 100 A)``.
    max_step : float, optional
        Largest step [s].
    max_steps : int
        Step budget; exceeding it raises :class:`~softlanding.errors.SimulationError`.
    record : bool
        Keep the trajectory (default); False keeps only contacts, energy and the final state.
    stop_at_rest : bool
        End the simulation when the armature has landed and rests on a stop (one commutation).

    preisach : PreisachParameters or str, optional
        RAM-GP only: the core's Preisach parameters (default preset ``"synthetic-valve"``).
    memory : PreisachMemory or dict, optional
        RAM-GP only: reversal memory matching ``initial_state`` (default: demagnetized).

    Returns
    -------
    SimulationResult
    """
    # --- RAM-GP (issue 7): a separate compiled integrator, sim/kernel_gp.py ---
    if model == "gp":
        if reduced:
            raise ParameterError("reduced = True is not defined for model = 'gp' (RAM-GP has no reduced form)")
        from .gp import simulate_gp

        return simulate_gp(actuator, signal, preisach=preisach, memory=memory, input=input, operation=operation,
                           t_end=t_end, initial_state=initial_state, hold_voltage=hold_voltage, diode=diode,
                           fixed_position=fixed_position, rtol=rtol, atol=atol, max_step=max_step,
                           max_steps=max_steps, record=record, stop_at_rest=stop_at_rest)
    if preisach is not None or memory is not None:
        raise ParameterError("preisach= and memory= apply to model = 'gp' only")
    # --- end RAM-GP ---
    if model not in MODELS:
        raise ParameterError(f"model = {model!r} is not known; use one of {', '.join(MODELS)}")
    if input not in INPUTS:
        raise SignalError(f"input = {input!r} is not known; use 'voltage' or 'current'")
    if operation is not None and operation not in OPERATIONS:
        raise ParameterError(f"operation = {operation!r} is not known; use 'making' or 'breaking'")
    if not (isinstance(rtol, (int, float)) and 1e-14 <= rtol < 1):
        raise SimulationError(f"rtol = {rtol!r} must lie in [1e-14, 1)")
    if t_end is None:
        t_end = 20e-3
    if not (math.isfinite(t_end) and t_end > 0):
        raise SimulationError(f"t_end = {t_end!r} s must be a positive number of seconds")
    sig = as_signal(signal, t_end, input)
    if diode and input == "current" and sig.values.min() < 0:
        raise SignalError("diode = True with a negative current input: a diode cannot carry negative current")
    if initial_state is not None:
        y0 = np.asarray(initial_state, dtype=float)
        if y0.shape != (4,) or not np.all(np.isfinite(y0)):
            raise SimulationError("initial_state must be 4 finite numbers (z, v, e1, e2)")
        if not (actuator.z_min <= y0[0] <= actuator.z_max):
            raise SimulationError(
                f"initial position z = {y0[0]:g} m is outside [z_min, z_max] = [{actuator.z_min:g}, {actuator.z_max:g}] m"
            )
    elif operation == "breaking":
        y0 = steady_state(actuator, model=model, input=input,
                          value=hold_voltage if input == "voltage" else hold_voltage / actuator.R,
                          reduced=reduced)
    else:
        y0 = np.array([actuator.z_max, 0.0, 0.0, 0.0])
    mech0 = initial_mech_mode(actuator, y0[0]) if not fixed_position else K.MECH_MOTION
    res = _run(actuator, sig, model=model, input=input, t_end=t_end, y0=y0, mech0=mech0, fixed=fixed_position,
               reduced=reduced, rtol=rtol, atol=atol, h_max=max_step, max_steps=max_steps, record=record,
               diode=diode, stop_at_rest=stop_at_rest)
    return _to_result(actuator, res, y0, model=model, input=input, reduced=reduced, fixed=fixed_position,
                      settings={"operation": operation, "t_end": t_end, "rtol": rtol, "diode": diode,
                                "fixed_position": fixed_position, "hold_voltage": hold_voltage,
                                "signal": sig.description})


def _energy_terms(actuator, p, model_c, y0, yf, e):
    """Energy bookkeeping from the kernel accumulators and the end states."""
    def gap_energy(y):
        Rg = gap_reluctance(y[0], p[K.P_RG0], p[K.P_DRG0], p[K.P_K1], p[K.P_K2])
        return 0.5 * Rg * y[2] ** 2

    out = {
        "terminal": float(e[0]),
        "resistive": float(e[1]),
        "eddy": float(e[2]),
        "damping": float(e[3]),
        "friction": float(e[4]),
        "impact": float(e[6]),
        "gap_field_change": float(gap_energy(yf) - gap_energy(y0)),
        "kinetic_change": float(0.5 * p[K.P_M] * (yf[1] ** 2 - y0[1] ** 2)),
        "spring_change": float(0.5 * p[K.P_KSP] * ((p[K.P_ZSP] - yf[0]) ** 2 - (p[K.P_ZSP] - y0[0]) ** 2)),
        "core_integral": float(e[5]),
    }
    if model_c == K.MODEL_FK:
        out["core_change"] = float(core_energy_fk(yf[2], p[K.P_RC0], p[K.P_PHISAT])
                                   - core_energy_fk(y0[2], p[K.P_RC0], p[K.P_PHISAT]))
    else:
        out["core_change"] = float(e[5])
    return out


def _to_result(actuator, res, y0, *, model, input, reduced, fixed, settings) -> SimulationResult:
    (status, t, Y, mode, cur, volt, contacts, energy, yf, mode_f, stats) = res
    p = pack_parameters(actuator, model, reduced)
    mc = model_code(model, reduced)
    if model == "fk":
        core = np.array([core_mmf_fk(x, p[K.P_RC0], p[K.P_PHISAT]) for x in Y[:, 2]]) if len(t) else np.zeros(0)
    else:
        core = Y[:, 3].copy()
    cl = [Contact(float(c[0]), float(c[1]), float(c[2]), int(c[3])) for c in contacts]
    return SimulationResult(
        time=t.copy(), position=Y[:, 0].copy(), velocity=Y[:, 1].copy(), flux=Y[:, 2].copy(), core_mmf=core,
        current=cur.copy(), voltage=volt.copy(), mode=mode.copy(), contacts=cl,
        energy=_energy_terms(actuator, p, mc, y0, yf, energy), model=model, input=input, reduced=reduced,
        actuator_name=getattr(actuator, "name", ""), settings=settings,
        stats={"accepted_steps": int(stats[0]), "rejected_steps": int(stats[1]), "rhs_evaluations": int(stats[2])},
    )
