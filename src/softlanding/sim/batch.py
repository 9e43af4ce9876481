"""Many simulations at once: perturbed parameter sets run in parallel by the compiled kernel.

The kernel :func:`softlanding.sim.kernel.integrate_batch` (through
:func:`softlanding.sim.integrator.integrate_rows`) runs one commutation per row of a parameter matrix
over all cores (numba ``prange``); no trajectory is stored, only the contacts and the final state.
This is the building block of the Monte Carlo studies.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from numba import njit

from ..errors import ParameterError, SimulationError
from ..model.reluctance import gap_reluctance
from ..model.saturation import flux_from_current_fk
from . import integrator
from . import layout as L
from .perturbation import relative
from .signals import Signal
from .simulate import as_signal, check_choices, input_code, model_code, pack_parameters

#: Parameters perturbed by :func:`perturbed_parameters` (names and packed indices, in the order of the deviates).
PERTURBABLE = {
    name: L.PARAMETER_INDEX[name]
    for name in (
        "m_mov",
        "k_sp",
        "z_sp",
        "c_f",
        "z_min",
        "z_max",
        "R",
        "k_eddy",
        "R_g0",
        "dR_g0",
        "k1",
        "k2",
        "R_c0",
        "phi_sat",
        "M_sat",
        "b",
        "kappa",
    )
}


class BatchResult(L.BatchOutput):
    """Outcome of a batch of commutations (one per parameter row): the integrator's
    :class:`~softlanding.sim.layout.BatchOutput` with the quantities derived from it.

    Attributes
    ----------
    status : ndarray of int
        0 when the simulation met its tolerance (see :class:`softlanding.sim.layout.Status`).
    first_contact_velocity : ndarray [m/s]
        Velocity at the first impact (NaN when the armature never reached a stop).
    contacts : ndarray, shape (n, max_contacts, 4)
        (time [s], position [m], velocity [m/s], bounce index) of the first impacts, NaN-padded.
    n_contacts : ndarray of int
        Number of impacts of each run (may exceed max_contacts).
    final_state : ndarray, shape (n, 4)
        (z, v, e1, e2) at the end.
    final_mode : ndarray of int
    rhs_evaluations : ndarray of int
    """

    __slots__ = ()

    def equivalent_contact_velocity(self) -> np.ndarray:
        """sqrt(Σ v_ci²) over the stored impacts of each run [m/s], (3.68)."""
        v = np.nan_to_num(self.contacts[:, :, 2])
        return np.sqrt(np.sum(v * v, axis=1))


@dataclass(frozen=True)
class SampledRows:
    """The result of :func:`simulate_rows`.

    Attributes
    ----------
    time : ndarray (m,)
        The sample times [s].
    state : ndarray (n, m, 4)
        (z [m], v [m/s], e1, e2) of every row at the sample times (e1 = φ [Wb] for RAM-FK/JA).
    first_contact_time : ndarray (n,)
        Time of each row's first impact [s] (``inf``: none).
    """

    time: np.ndarray
    state: np.ndarray
    first_contact_time: np.ndarray

    @property
    def flux(self) -> np.ndarray:
        """φ [Wb] of every row at the sample times, (n, m)."""
        return self.state[:, :, 2]


def perturbed_parameters(
    actuator, n: int, rel_sigma: float = 0.01, seed: int = 0, model: str = "fk", names=None
) -> np.ndarray:
    """Parameter matrix (n × N_PARAMS) with each listed parameter multiplied by 1 + rel_sigma·N(0, 1).

    Draws come from ``numpy.random.default_rng(seed)`` in a fixed order (one row of ``len(names)``
    deviates per run), so the matrix is reproducible bit for bit. A draw that is not physical (a
    nominally positive parameter turned non-positive, or z_min >= z_max) is refused with a
    :class:`~softlanding.errors.ParameterError` naming the row: it is neither redrawn (which would
    shift the stream of every later row) nor reset to nominal; lower ``rel_sigma``.
    """
    if n <= 0:
        raise ParameterError(f"n = {n}: the number of runs must be positive")
    if not (0 <= rel_sigma < 0.3):
        raise ParameterError(f"rel_sigma = {rel_sigma}: give a relative standard deviation in [0, 0.3)")
    base = pack_parameters(actuator, model)
    names = list(PERTURBABLE) if names is None else list(names)
    for nm in names:
        if nm not in PERTURBABLE:
            raise ParameterError(f"{nm}: not a perturbable parameter; use one of {', '.join(PERTURBABLE)}")
    rng = np.random.default_rng(seed)
    eps = rng.standard_normal((n, len(names)))
    return relative(base, names, rel_sigma).rows(
        eps, draw="row {} of perturbed_parameters", fix=f"lower rel_sigma = {rel_sigma:g}"
    )


@njit(cache=True, error_model="numpy")
def _steady_flux_rows(P, hold_current, phi):
    for r in range(P.shape[0]):
        Rg = gap_reluctance(P[r, L.P_ZMIN], P[r, L.P_RG0], P[r, L.P_DRG0], P[r, L.P_K1], P[r, L.P_K2])
        phi[r] = flux_from_current_fk(hold_current[r], P[r, L.P_N], Rg, P[r, L.P_RC0], P[r, L.P_PHISAT])


def steady_states_fk(P: np.ndarray, hold_current: np.ndarray | float) -> np.ndarray:
    """Rows (z_min, 0, φ, 0) of RAM-FK at rest on z_min carrying ``hold_current`` [A]: the closed
    form of (2.37) with (2.30), :func:`softlanding.model.flux_from_current_fk`, per parameter row."""
    P = np.ascontiguousarray(P, dtype=float)
    i = np.ascontiguousarray(np.broadcast_to(np.asarray(hold_current, float), (P.shape[0],)))
    Y = np.zeros((P.shape[0], 4))
    Y[:, 0] = P[:, L.P_ZMIN]
    phi = np.zeros(P.shape[0])
    _steady_flux_rows(P, i, phi)
    Y[:, 2] = phi
    return Y


def run_batch(
    P: np.ndarray,
    signal,
    *,
    model: str = "fk",
    input: str = "voltage",
    operation: str = "making",
    hold_voltage: float = 50.0,
    initial_states: np.ndarray | None = None,
    t_end: float = 20e-3,
    rtol: float = 1e-8,
    diode: bool = False,
    stop_at_rest: bool = True,
    max_steps: int = 200_000,
    max_contacts: int = 16,
    threads: int | None = None,
    atol=None,
) -> BatchResult:
    """Run one commutation per parameter row in parallel.

    Parameters
    ----------
    P : ndarray (n × N_PARAMS)
        Packed parameters, e.g. from :func:`perturbed_parameters`.
    signal : float or Signal
        The same input for every run (V or A).
    operation : {"making", "breaking"}
        Making starts at rest on z_max de-energized; breaking at rest on z_min in the steady state
        of ``hold_voltage`` (RAM-FK closed form; for RAM-JA pass ``initial_states``).
    stop_at_rest : bool
        End each run when the armature has landed and rests (default).
    threads : int, optional
        numba threads (default: all cores).
    """
    import numba

    check_choices(model, input)
    if model == "gp":
        raise ParameterError("model = 'gp': batches run RAM-FK or RAM-JA; simulate RAM-GP one run at a time")
    P = np.ascontiguousarray(P, dtype=float)
    if P.ndim != 2 or P.shape[1] != L.N_PARAMS:
        raise ParameterError(f"P must be an (n, {L.N_PARAMS}) matrix from perturbed_parameters")
    n = P.shape[0]
    sig: Signal = as_signal(signal, t_end, input)
    if initial_states is not None:
        Y0 = np.ascontiguousarray(initial_states, dtype=float)
    elif operation == "making":
        Y0 = np.zeros((n, 4))
        Y0[:, 0] = P[:, L.P_ZMAX]
    elif operation == "breaking":
        if model != "fk":
            raise SimulationError("breaking batches of RAM-JA need initial_states (the hysteresis state)")
        hold = hold_voltage / P[:, L.P_R] if input == "voltage" else np.full(n, hold_voltage / P[0, L.P_R])
        Y0 = steady_states_fk(P, hold)
    else:
        raise ParameterError(f"operation = {operation!r}: use making or breaking")
    mech0 = np.where(
        Y0[:, 0] <= P[:, L.P_ZMIN], L.MECH_LOWER, np.where(Y0[:, 0] >= P[:, L.P_ZMAX], L.MECH_UPPER, L.MECH_MOTION)
    ).astype(np.int64)
    if atol is None:
        atol = rtol * np.array([float(np.median(P[:, L.P_ZMAX])), 1.0, 1e-4, 100.0])
    if threads is not None:
        numba.set_num_threads(int(threads))
    shared = L.kernel_input(
        model=model_code(model, False),
        input_kind=input_code(input),
        p=P[0],
        times=sig.times,
        values=sig.values,
        interp=sig.interp_code,
        t_end=float(t_end),
        y0=Y0[0],
        mech0=int(mech0[0]),
        diode=diode,
        stop_at_rest=stop_at_rest,
        rtol=rtol,
        atol=atol,
        max_steps=max_steps,
        record=False,
    )
    out = integrator.integrate_rows(shared, P, Y0, mech0, max_contacts=max_contacts)
    return BatchResult(*out)


def _check_rows(rows, n_expected=None) -> tuple[dict[str, np.ndarray], int]:
    """The per-row field values of :func:`simulate_rows`, validated: packed fields, finite, each
    field's range rule (:data:`softlanding.model.FIELD_INFO`), one length."""
    from ..model.parameters import FIELD_INFO, canonical_name

    if not isinstance(rows, Mapping) or not rows:
        raise ParameterError("rows must be a non-empty mapping of parameter name -> values (one per row)")
    out: dict[str, np.ndarray] = {}
    n = n_expected
    for key, vals in rows.items():
        name = canonical_name(key)
        if name not in L.PARAMETER_INDEX:
            raise ParameterError(
                f"rows: {name} is not a parameter of the compiled model; vary one of {', '.join(L.PARAMETER_NAMES)}"
            )
        if name in out:
            raise ParameterError(f"rows: {name} is given twice (as canonical name and alias); keep one")
        x = np.asarray(vals, dtype=float).ravel()
        if n is None:
            n = x.size
        if x.size != n or n == 0:
            raise ParameterError(f"rows: {name} has {x.size} values, the other fields {n}; give one value per row")
        info = FIELD_INFO[name]
        bad = ~np.isfinite(x)
        if info.rule == "positive":
            bad |= ~(x > 0.0)
        elif info.rule == "nonnegative":
            bad |= ~(x >= 0.0)
        elif info.rule == "fraction":
            bad |= ~((x >= 0.0) & (x <= 1.0))
        elif info.rule == "fraction_open":
            bad |= ~((x >= 0.0) & (x < 1.0))
        if np.any(bad):
            r = int(np.flatnonzero(bad)[0])
            raise ParameterError(
                f"rows: {name} = {float(x[r]):g} {info.unit} in row {r} breaks its rule ({info.rule}); "
                f"give a valid {info.long_name}"
            )
        out[name] = x
    return out, int(n)


def simulate_rows(
    actuator,
    signal,
    *,
    rows: Mapping[str, ArrayLike],
    initial_states,
    sample_times,
    model: str = "fk",
    input: str = "voltage",
    t_end: float,
    rtol: float = 1e-8,
) -> SampledRows:
    """Many variants of one actuator under one signal, in parallel, sampled at given times.

    Row ``r`` is the actuator with the fields of ``rows`` set to their ``r``-th values, simulated
    from ``initial_states[r]`` to ``t_end`` exactly as :func:`softlanding.sim.simulate` simulates
    ``actuator.with_overrides(**{k: v[r] for k, v in rows.items()})`` with that initial state and
    the same tolerances (the default atol of (2.56)-(2.58)'s states, from the row's z_max), and
    sampled by :func:`softlanding.sim.result.sample_trajectory`: the same numbers, bit for bit, in one
    compiled call over all cores. Built for the finite-difference sensitivities of a model in its
    parameters (:class:`softlanding.control.search.adaptive.FluxLinkageModel`).

    Parameters
    ----------
    actuator : ActuatorParameters
        The nominal actuator: every field not in ``rows`` (one-part core; RAM-FK or RAM-JA).
    signal : Signal or as :func:`softlanding.sim.simulate`
        The input shared by every row (voltage [V] or current [A], ``input``).
    rows : mapping of str to array (n,)
        Per-row values of packed fields (names or aliases, SI units), each checked against its range
        rule and z_min < z_max per row; the other cross-field checks of
        :class:`~softlanding.model.ActuatorParameters` are made on ``actuator`` only (give it one of the
        rows, or validate the variants with ``with_overrides`` first, when they range widely).
    initial_states : array (n, 4)
        (z [m], v [m/s], e1, e2) of each row, inside the row's [z_min, z_max].
    sample_times : array (m,)
        Non-decreasing times [s] at which the states are returned.
    model : {"fk", "ja"}
    input : {"voltage", "current"}
    t_end : float
        Final time [s].
    rtol : float
        Relative tolerance of the integrator.

    Returns
    -------
    SampledRows

    Raises
    ------
    ParameterError
        An unknown field, a value breaking its rule, rows of different lengths, z_min >= z_max in a row.
    SimulationError
        An initial state outside its row's stroke, bad sample times, or a row whose run failed (named).
    """
    from .simulate import default_atol, simulation_input

    check_choices(model, input)
    if model == "gp":
        raise ParameterError("model = 'gp': simulate_rows runs RAM-FK or RAM-JA; simulate RAM-GP one run at a time")
    if getattr(actuator, "core_parts", ()):
        raise ParameterError(
            "core_parts: simulate_rows varies a one-part core; simulate a core of several parts with simulate()"
        )
    if not (isinstance(rtol, (int, float)) and 1e-14 <= rtol < 1):
        raise SimulationError(f"rtol = {rtol!r} must lie in [1e-14, 1)")
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
        raise SimulationError(f"t_end = {t_end!r} s must be a positive number of seconds")
    fields, n = _check_rows(rows)
    Y0 = np.asarray(initial_states, dtype=float)
    if Y0.shape != (n, L.NX) or not np.all(np.isfinite(Y0)):
        raise SimulationError(
            f"initial_states must be an ({n}, {L.NX}) matrix of finite (z, v, e1, e2), not shape {Y0.shape}"
        )
    sig = as_signal(signal, t_end, input)
    inp = simulation_input(
        actuator,
        sig,
        model=model,
        input=input,
        t_end=float(t_end),
        y0=Y0[0],
        mech0=L.MECH_MOTION,
        fixed=False,
        rtol=rtol,
    )
    P = np.repeat(inp.p[None, :], n, axis=0)
    for name, x in fields.items():
        P[:, L.PARAMETER_INDEX[name]] = x
    z_min, z_max = P[:, L.P_ZMIN], P[:, L.P_ZMAX]
    if np.any(z_min >= z_max):
        r = int(np.flatnonzero(z_min >= z_max)[0])
        raise ParameterError(f"rows: z_min = {z_min[r]:g} m >= z_max = {z_max[r]:g} m in row {r}; give z_min < z_max")
    z0 = Y0[:, 0]
    outside = (z0 < z_min) | (z0 > z_max)
    if np.any(outside):
        r = int(np.flatnonzero(outside)[0])
        raise SimulationError(
            f"initial_states: z = {z0[r]:g} m in row {r} is outside its [z_min, z_max] = [{z_min[r]:g}, {z_max[r]:g}] m"
        )
    mech0 = np.where(z0 <= z_min, L.MECH_LOWER, np.where(z0 >= z_max, L.MECH_UPPER, L.MECH_MOTION))
    ATOL = np.repeat(default_atol(actuator, rtol)[None, :], n, axis=0)
    ATOL[:, 0] = rtol * z_max  # default_atol of each row's actuator
    states, first = integrator.integrate_sampled_rows(inp, P, Y0, mech0, ATOL, sample_times)
    return SampledRows(np.asarray(sample_times, float), states, first)
