"""The one validated entry to the compiled integrator: single runs, parallel rows, summary runs.

* :func:`integrate` runs one simulation from a :class:`~softlanding.sim.layout.KernelInput` (built and
  validated by :func:`~softlanding.sim.layout.kernel_input`) and raises a
  :class:`~softlanding.errors.SimulationError` naming the cause when the run fails;
* :func:`integrate_rows` runs one commutation per row of a packed parameter matrix, in parallel;
* :func:`integrate_sampled_rows` runs many parameter rows under one signal, in parallel, each
  with its trajectory sampled at given times (finite-difference sensitivities of a model);
* :class:`SummaryRun` repeats runs without a trajectory into buffers it owns (allocation-free);
* :class:`SummaryRows` runs many such runs at once, each with its own parameters and signal, in
  one parallel compiled call (the runs of a run-to-run study advanced in lockstep).

Nothing outside :mod:`softlanding.sim` calls the compiled functions of
:mod:`softlanding.sim.kernel`; this module and :mod:`softlanding.sim.sampled_plant` are the only
Python callers.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError, SimulationError
from . import kernel
from .layout import (
    INFO_ENERGY,
    INFO_FINAL_MODE,
    INFO_FINAL_STATE,
    INFO_N_CONTACTS,
    INFO_RHS,
    INPUT_VOLTAGE,
    INTERP_CODES,
    INTERP_PREVIOUS,
    MECH_LOWER,
    MECH_MOTION,
    MECH_UPPER,
    MODEL_FK,
    MODEL_GP,
    N_ENERGY,
    N_INFO,
    N_PARAMS,
    NX,
    BatchOutput,
    KernelInput,
    KernelOutput,
    Status,
    kernel_input,
)

__all__ = ["SummaryRows", "SummaryRun", "failure", "integrate", "integrate_rows", "integrate_sampled_rows"]


def failure(status: int, inp: KernelInput, t_fail: float = math.nan) -> SimulationError:
    """The error for a run that ended with ``status`` (not OK)."""
    st = Status(status)
    budget = f" of {inp.max_steps} steps" if st == Status.MAX_STEPS else ""
    where = f" (last recorded t = {t_fail:.6g} s)" if math.isfinite(t_fail) else ""
    return SimulationError(
        f"simulation could not meet rtol = {inp.rtol:g}: {st.message}{budget}{where}; loosen rtol/atol, raise "
        "max_steps, or check the parameters and input for non-physical values"
    )


# ----------------------------------------------------------------------------- entries
def integrate(inp: KernelInput, *, check: bool = True) -> KernelOutput:
    """Run the compiled integrator on a validated input; raise on a failed run unless ``check=False``."""
    if not isinstance(inp, KernelInput):
        raise SimulationError("integrate() takes a KernelInput built by kernel_input()")
    out = KernelOutput(*kernel.integrate_unboxed(*inp))
    if check and out.status != Status.OK:
        raise failure(out.status, inp, float(out.time[-1]) if inp.record and out.time.size else math.nan)
    return out


def _packed_rows(P, Y0) -> tuple[np.ndarray, np.ndarray, int]:
    """``P`` (n × N_PARAMS packed parameters) and ``Y0`` (n × NX initial states), contiguous and checked."""
    P = np.ascontiguousarray(P, dtype=float)
    if P.ndim != 2 or P.shape[1] != N_PARAMS:
        raise ParameterError(f"P must be an (n, {N_PARAMS}) matrix of packed parameter rows, not shape {P.shape}")
    n = P.shape[0]
    Y0 = np.ascontiguousarray(Y0, dtype=float)
    if Y0.shape != (n, NX):
        raise SimulationError(f"initial_states must be an ({n}, {NX}) matrix, not shape {Y0.shape}")
    return P, Y0, n


def integrate_rows(inp: KernelInput, P, Y0, mech0, blocked0=None, *, max_contacts: int = 16) -> BatchOutput:
    """One run per row of ``P`` (packed parameters) and ``Y0`` (initial states), in parallel.

    ``inp`` gives everything the rows share (its ``p``, ``y0``, ``mech0``, ``blocked0`` are not used);
    no trajectory is stored, only contacts and final states. RAM-FK and RAM-JA only.
    """
    if not isinstance(inp, KernelInput):
        raise SimulationError("integrate_rows() takes a KernelInput built by kernel_input()")
    if inp.model == MODEL_GP:
        raise SimulationError("model: batches run RAM-FK or RAM-JA; simulate RAM-GP one run at a time")
    P, Y0, n = _packed_rows(P, Y0)
    mech0 = np.ascontiguousarray(np.broadcast_to(mech0, (n,)), dtype=np.int64)
    blocked0 = (
        np.zeros(n, dtype=np.bool_)
        if blocked0 is None
        else np.ascontiguousarray(np.broadcast_to(blocked0, (n,)), dtype=np.bool_)
    )
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(Y0))):
        raise ParameterError("P, initial_states: every packed parameter and initial state must be finite")
    if int(max_contacts) < 1:
        raise SimulationError(f"max_contacts = {max_contacts!r} must be a positive integer")
    return BatchOutput(
        *kernel.integrate_batch(
            inp.model,
            inp.input_kind,
            P,
            inp.gp,
            inp.times,
            inp.values,
            inp.interp,
            inp.t_start,
            inp.t_end,
            Y0,
            mech0,
            blocked0,
            inp.fixed,
            inp.diode,
            inp.stop_at_rest,
            inp.rtol,
            inp.atol,
            inp.h_max,
            inp.max_steps,
            int(max_contacts),
        )
    )


def integrate_sampled_rows(inp: KernelInput, P, Y0, mech0, ATOL, sample_times) -> tuple[np.ndarray, np.ndarray]:
    """One run per row of ``P`` under the signal of ``inp``, in parallel, sampled at ``sample_times``.

    Row ``r`` is exactly :func:`integrate` of ``inp`` with ``p = P[r]``, ``y0 = Y0[r]``,
    ``mech0 = mech0[r]``, ``atol = ATOL[r]`` and a recorded trajectory; its states at the sample
    times are :func:`softlanding.sim.result.sample_trajectory` of that trajectory, bit for bit.
    RAM-FK and RAM-JA only; from t = 0 (``inp.t_start`` must be 0).

    Returns
    -------
    states : ndarray, shape (n, len(sample_times), 4)
        (z, v, e1, e2) of every row at the sample times.
    first_contact : ndarray, shape (n,)
        Time of each row's first impact [s] (``inf``: none).

    Raises
    ------
    SimulationError
        A row whose run failed (the first such row is named, with the integrator's cause), or
        inconsistent shapes.
    """
    if not isinstance(inp, KernelInput):
        raise SimulationError("integrate_sampled_rows() takes a KernelInput built by kernel_input()")
    if inp.model == MODEL_GP:
        raise SimulationError("model: sampled rows run RAM-FK or RAM-JA; simulate RAM-GP one run at a time")
    if inp.t_start != 0.0:
        raise SimulationError(f"t_start = {inp.t_start!r}: sampled rows start at t = 0")
    P, Y0, n = _packed_rows(P, Y0)
    ATOL = np.ascontiguousarray(ATOL, dtype=float)
    if ATOL.shape != (n, inp.atol.size):
        raise SimulationError(f"atol must be an ({n}, {inp.atol.size}) matrix, not shape {ATOL.shape}")
    mech0 = np.ascontiguousarray(np.broadcast_to(mech0, (n,)), dtype=np.int64)
    ts = np.ascontiguousarray(sample_times, dtype=float)
    if ts.ndim != 1 or ts.size == 0 or not np.all(np.isfinite(ts)) or np.any(np.diff(ts) < 0):
        raise SimulationError("sample_times must be a non-empty, finite, non-decreasing 1-d array [s]")
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(Y0)) and np.all(ATOL > 0)):
        raise ParameterError(
            "P, initial_states, atol: every packed parameter and initial state must be finite, atol > 0"
        )
    t_lo, t_hi = np.zeros((n, ts.size)), np.zeros((n, ts.size))
    y_lo, y_hi = np.zeros((n, ts.size, NX)), np.zeros((n, ts.size, NX))
    first = np.full(n, np.inf)
    status = np.zeros(n, dtype=np.int64)
    kernel.integrate_sampled_rows(
        inp.model,
        inp.input_kind,
        P,
        inp.gp,
        inp.times,
        inp.values,
        inp.interp,
        inp.t_end,
        Y0,
        mech0,
        np.zeros(n, dtype=np.bool_),
        inp.fixed,
        inp.diode,
        inp.rtol,
        ATOL,
        inp.h_max,
        inp.max_steps,
        inp.cap,
        inp.stack,
        inp.n_stack,
        inp.direction,
        ts,
        t_lo,
        t_hi,
        y_lo,
        y_hi,
        first,
        status,
    )
    bad = np.flatnonzero(status != Status.OK)
    if bad.size:
        r = int(bad[0])
        err = failure(int(status[r]), inp)
        raise SimulationError(f"row {r} of {n}: {err}")
    # the interpolation of sample_trajectory, in numpy's arithmetic (bit for bit)
    w = np.where(t_hi > t_lo, (ts - t_lo) / np.where(t_hi > t_lo, t_hi - t_lo, 1.0), 0.0)
    w = np.clip(w, 0.0, 1.0)[:, :, None]
    return y_lo + w * (y_hi - y_lo), first


def _summary_settings(model, input_kind, rtol, atol, max_steps, h_max, diode, fixed) -> KernelInput:
    """The settings shared by summary runs, validated once by :func:`kernel_input` (its signal,
    parameters and initial state are placeholders that the runs replace)."""
    if model == MODEL_GP:
        raise SimulationError("model: summary runs take RAM-FK or RAM-JA")
    return kernel_input(
        model=model,
        input_kind=input_kind,
        p=np.ones(N_PARAMS),
        times=[0.0],
        values=[0.0],
        interp=INTERP_PREVIOUS,
        t_end=1.0,
        y0=np.zeros(NX),
        mech0=MECH_MOTION,
        rtol=rtol,
        atol=atol,
        h_max=h_max,
        max_steps=max_steps,
        diode=diode,
        fixed=fixed,
        record=False,
    )


class SummaryRun:
    """Repeated runs without a trajectory, written into buffers this object owns (no allocation per run).

    Returning arrays from compiled code costs ~1.5 µs each, more than a short simulation; a hot loop
    (the run-to-run plant) keeps one SummaryRun and reads the results of the last run from its
    attributes: :attr:`contacts` (the first ``max_contacts`` impacts), :attr:`n_contacts` (all),
    :attr:`final_state`, :attr:`final_mode`, :attr:`energy`.

    Parameters
    ----------
    model, input_kind : int
        ``MODEL_*`` and ``INPUT_*`` codes (RAM-FK or RAM-JA).
    rtol, atol, max_steps, h_max, diode, fixed
        Integrator settings shared by the runs, as in :func:`kernel_input`.
    max_contacts : int
        Rows of the contact buffer.
    """

    def __init__(
        self,
        *,
        model: int = MODEL_FK,
        input_kind: int = INPUT_VOLTAGE,
        rtol: float,
        atol,
        max_steps: int = 100_000,
        h_max: float = math.inf,
        diode: bool = False,
        fixed: bool = False,
        max_contacts: int = 64,
    ):
        self._kernel = kernel
        self._inp = _summary_settings(model, input_kind, rtol, atol, max_steps, h_max, diode, fixed)
        self._contact_buffer = np.zeros((int(max_contacts), 4))
        self._info = np.zeros(N_INFO)
        self.status = int(Status.OK)

    def run(
        self,
        p: np.ndarray,
        times: np.ndarray,
        values: np.ndarray,
        interp: int,
        t_end: float,
        y0: np.ndarray,
        mech0: int,
        *,
        input_kind: int | None = None,
        diode: bool | None = None,
        stop_at_rest: bool = False,
        blocked0: bool = False,
    ) -> int:
        """Integrate from t = 0 to ``t_end`` and return the status (a :class:`Status` value; the
        results are in the attributes).

        ``p`` (float64[N_PARAMS]), ``times``/``values`` (contiguous float64), ``y0`` (float64[4]) and
        the codes are passed to the compiled code as they are, unchecked (a hot loop builds them
        once, outside the loop); ``input_kind`` and ``diode`` override the constructor's for this run.
        """
        i = self._inp
        self.status = self._kernel.integrate_summary(
            i.model,
            i.input_kind if input_kind is None else input_kind,
            p,
            i.gp,
            times,
            values,
            interp,
            0.0,
            t_end,
            y0,
            mech0,
            blocked0,
            i.fixed,
            i.diode if diode is None else diode,
            int(stop_at_rest),
            i.rtol,
            i.atol,
            i.h_max,
            i.max_steps,
            i.stack,
            0,
            1.0,
            self._contact_buffer,
            self._info,
        )
        return self.status

    @property
    def n_contacts(self) -> int:
        """Number of impacts of the last run (all of them, also beyond the buffer)."""
        return int(self._info[INFO_N_CONTACTS])

    @property
    def contacts(self) -> np.ndarray:
        """The stored impacts of the last run, rows (time, position, velocity before impact, bounce index)."""
        return self._contact_buffer[: min(self.n_contacts, self._contact_buffer.shape[0])]

    @property
    def final_state(self) -> np.ndarray:
        """(z, v, e1, e2) at the end of the last run (a view into the buffer)."""
        return self._info[INFO_FINAL_STATE : INFO_FINAL_STATE + NX]

    @property
    def final_mode(self) -> int:
        return int(self._info[INFO_FINAL_MODE])

    @property
    def energy(self) -> np.ndarray:
        """Energy terms of the last run (:data:`ENERGY_NAMES`) [J]."""
        return self._info[INFO_ENERGY : INFO_ENERGY + N_ENERGY]

    @property
    def rhs_evaluations(self) -> int:
        return int(self._info[INFO_RHS])


class SummaryRows:
    """Many runs without a trajectory in one parallel compiled call, each with its own packed
    parameters, signal, duration and initial state: row ``r`` gives what
    :meth:`SummaryRun.run` gives for the same arguments, bit for bit.

    The settings shared by the rows are those of :class:`SummaryRun` (validated once, here);
    :meth:`run` validates the rows. The results of the last call are in :attr:`status`,
    :attr:`n_contacts`, :attr:`final_state` and :meth:`contacts`.

    Parameters
    ----------
    model, input_kind : int
        ``MODEL_*`` and ``INPUT_*`` codes (RAM-FK or RAM-JA).
    rtol, atol, max_steps, h_max, diode, fixed
        Integrator settings shared by the rows, as in :func:`kernel_input`.
    max_contacts : int
        Contacts kept per row (all of them are counted in :attr:`n_contacts`).
    """

    def __init__(
        self,
        *,
        model: int = MODEL_FK,
        input_kind: int = INPUT_VOLTAGE,
        rtol: float,
        atol,
        max_steps: int = 100_000,
        h_max: float = math.inf,
        diode: bool = False,
        fixed: bool = False,
        max_contacts: int = 64,
    ):
        if not (isinstance(max_contacts, (int, np.integer)) and max_contacts >= 1):
            raise SimulationError(f"max_contacts = {max_contacts!r} must be a positive integer")
        self._inp = _summary_settings(model, input_kind, rtol, atol, max_steps, h_max, diode, fixed)
        self.max_contacts = int(max_contacts)
        self._resize(0)

    def _resize(self, n: int) -> None:
        self._contact_buffer = np.zeros((n, self.max_contacts, 4))
        self._info = np.zeros((n, N_INFO))
        self.status = np.zeros(n, dtype=np.int64)

    def run(
        self,
        P,
        signals,
        t_end,
        Y0,
        mech0,
        *,
        interp: int,
        input_kind: int | None = None,
        diode: bool | None = None,
        stop_at_rest: bool = False,
    ) -> np.ndarray:
        """Integrate every row from t = 0 to its ``t_end`` and return the statuses (int array,
        :class:`Status` values; the other results are in the attributes).

        Parameters
        ----------
        P : array (n, N_PARAMS)
            Packed parameters of each row.
        signals : sequence of n (times, values) pairs
            Each row's input knots [s] and values [V or A]: finite, times increasing.
        t_end : array (n,)
            End of each run [s], after 0.
        Y0 : array (n, 4)
            Initial states (z [m], v [m/s], e1, e2).
        mech0 : array (n,) of int
            Initial mechanical modes (``MECH_*``).
        interp : int
            ``INTERP_*`` code shared by the rows.
        input_kind, diode : optional
            Override the constructor's for this call.
        stop_at_rest : bool
            End each run at the armature's first rest on a stop.

        Raises
        ------
        SimulationError
            A row's argument has the wrong shape or is not finite, naming the row.
        """
        P = np.ascontiguousarray(P, dtype=float)
        if P.ndim != 2 or P.shape[1] != N_PARAMS:
            raise ParameterError(f"P must be an (n, {N_PARAMS}) matrix of packed parameter rows, not shape {P.shape}")
        n = P.shape[0]
        if not np.all(np.isfinite(P)):
            raise ParameterError(f"P: row {int(np.flatnonzero(~np.isfinite(P).all(axis=1))[0])} is not finite")
        if len(signals) != n:
            raise SimulationError(f"signals: give one (times, values) pair per row of P ({n}), not {len(signals)}")
        t_end = np.ascontiguousarray(np.broadcast_to(np.asarray(t_end, dtype=float), (n,)))
        if not np.all(np.isfinite(t_end) & (t_end > 0)):
            raise SimulationError(
                f"t_end: row {int(np.flatnonzero(~(t_end > 0))[0])} must end at a finite time after 0 s"
            )
        Y0 = np.ascontiguousarray(Y0, dtype=float)
        if Y0.shape != (n, NX) or not np.all(np.isfinite(Y0)):
            raise SimulationError(f"Y0 must be an ({n}, {NX}) matrix of finite initial states, not shape {Y0.shape}")
        mech0 = np.ascontiguousarray(np.broadcast_to(mech0, (n,)), dtype=np.int64)
        if not np.all((mech0 >= MECH_LOWER) & (mech0 <= MECH_UPPER)):
            raise SimulationError("mech0: every row's mode must be MECH_LOWER, MECH_MOTION or MECH_UPPER")
        if interp not in INTERP_CODES:
            raise SimulationError(
                f"interp {interp!r} is not known; use INTERP_PREVIOUS, INTERP_LINEAR or INTERP_LINEAR_SMOOTH"
            )
        lengths = np.fromiter((np.shape(t)[0] if np.ndim(t) == 1 else -1 for t, _ in signals), np.int64, n)
        for r, (t, v) in enumerate(signals):
            if np.ndim(t) != 1 or np.shape(v) != np.shape(t) or lengths[r] < 1:
                raise SimulationError(
                    f"signals: row {r} must be a pair of equal-length 1-D arrays (times [s], values), not shapes "
                    f"{np.shape(t)} and {np.shape(v)}"
                )
        offsets = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(lengths, out=offsets[1:])
        times = np.concatenate([np.asarray(t, dtype=float) for t, _ in signals]) if n else np.zeros(0)
        values = np.concatenate([np.asarray(v, dtype=float) for _, v in signals]) if n else np.zeros(0)
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values))):
            bad = np.flatnonzero(~(np.isfinite(times) & np.isfinite(values)))[0]
            raise SimulationError(
                f"signals: row {int(np.searchsorted(offsets, bad, side='right') - 1)} has a value that is not finite"
            )
        steps = np.diff(times)
        steps[offsets[1:-1] - 1] = 1.0  # the joints between rows
        if np.any(steps <= 0):
            bad = int(np.flatnonzero(steps <= 0)[0]) + 1
            raise SimulationError(
                f"signals: row {int(np.searchsorted(offsets, bad, side='right') - 1)} must have increasing times"
            )
        if self.status.shape[0] != n:
            self._resize(n)
        i = self._inp
        kernel.integrate_summary_rows(
            i.model,
            i.input_kind if input_kind is None else int(input_kind),
            P,
            i.gp,
            times,
            values,
            offsets,
            int(interp),
            t_end,
            Y0,
            mech0,
            np.zeros(n, dtype=np.bool_),
            i.fixed,
            i.diode if diode is None else bool(diode),
            int(bool(stop_at_rest)),
            i.rtol,
            i.atol,
            i.h_max,
            i.max_steps,
            i.stack,
            self._contact_buffer,
            self._info,
            self.status,
        )
        return self.status

    @property
    def n_contacts(self) -> np.ndarray:
        """Number of impacts of each row of the last call (all of them, also beyond the buffer)."""
        return self._info[:, INFO_N_CONTACTS].astype(np.int64)

    def contacts(self, row: int) -> np.ndarray:
        """The stored impacts of one row of the last call, rows (time, position, velocity before
        impact, bounce index)."""
        return self._contact_buffer[row, : min(int(self._info[row, INFO_N_CONTACTS]), self.max_contacts)]

    @property
    def final_state(self) -> np.ndarray:
        """(z, v, e1, e2) of each row at the end of the last call, shape (n, 4)."""
        return self._info[:, INFO_FINAL_STATE : INFO_FINAL_STATE + NX]
