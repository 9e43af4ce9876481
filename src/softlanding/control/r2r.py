"""Run-to-run control loop, Algorithm 4.1, over a plant interface.

Each commutation j applies the making input generated from χ_m^j, measures ψ_m^j, applies the
breaking input from χ_b^j, measures ψ_b^j, and lets the two separate searches propose χ^{j+1}.

Input generation (``GenerateInput``):

* current input — :class:`~softlanding.control.flatness.CurrentParametrization`, the flatness
  feedforward of Section 4.4;
* voltage input — :class:`BangBangParametrization`, the two-interval bang-bang profiles (B.1) of
  Appendix B.

Plants:

* :class:`SimulatedPlant` — RAM-FK hybrid automaton (compiled kernel) with the perturbations of
  Section 4.5.3: unit-to-unit means p̄ ~ unif (4.74)-(4.75) once per run, cycle-to-cycle deviates
  p^j ~ N(p̄, ·) (4.72)-(4.73) per commutation, cost ψ = Σ v_c² over every contact (first impact
  and bounces) [m²/s²], optional additive observation noise (4.10); or, for the voltage input,
  the Appendix B model (k_eddy = 0, diode automaton of Fig. B.2) with white noise on z_min, z_max
  (B.7). Draws come from ``SeedSequence(seed, spawn_key=(run, j))``, so a commutation's plant
  depends only on (seed, run, j) — a resumed session sees the same plant.
* :class:`ExternalPlant` — a separate process speaking JSON lines over stdin/stdout
  (``docs/r2r-plant-protocol.md``, version 3); it answers with a measured cost, a raw microphone
  record from which the cost (4.77) is computed (:func:`audio_cost`), or the record it measured.

Records: a plant may return the record of each operation (:attr:`Evaluation.record`; the
simulated plant with a ``measurement``). With a ``record_cost`` (e.g.
:class:`softlanding.estimation.SmootherCost`) the cost is computed from it
(:func:`record_evaluation`); a record that cannot give one flags the operation
(:attr:`Evaluation.flag`: named commutation and cause), which the loop does not tell its search
and :func:`running_average` does not average in.
"""

from __future__ import annotations

import json
import math
import queue
import shlex
import subprocess
import threading
import time
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..errors import ParameterError, SimulationError, SoftlandingError
from ..sim.perturbation import PERTURBED_PARAMETERS

__all__ = [
    "PlantError",
    "CommutationInput",
    "Evaluation",
    "BangBangParametrization",
    "SimulatedPlant",
    "ExternalPlant",
    "PlantProtocolWarning",
    "audio_cost",
    "R2RLoop",
    "PERTURBED",
]

OPERATIONS = ("making", "breaking")
__all__ += [
    "OPERATIONS",
    "running_average",
    "generate_input",
    "generate_inputs",
    "current_input",
    "voltage_input",
    "evaluate_lockstep",
    "run_lockstep",
]

#: Parameters perturbed in the run-to-run simulations, (4.71), in the order of the draws (the vector
#: p of (3.64), :data:`softlanding.sim.perturbation.PERTURBED_PARAMETERS`).
PERTURBED = PERTURBED_PARAMETERS


class PlantError(SoftlandingError):
    """The plant failed to deliver a cost (process died, timed out, answered garbage)."""


@dataclass(frozen=True)
class CommutationInput:
    """One operation's input signal, as sent to a plant.

    Attributes
    ----------
    operation : {"making", "breaking"}
    quantity : {"current", "voltage"}
    times, values : ndarray
        Knots [s] and values [A or V] from t = 0.
    interpolation : {"linear", "previous"}
    t_end : float
        Duration to apply/record [s].
    hold : float
        Value before t = 0 (breaking: the holding current or voltage).
    """

    operation: str
    quantity: str
    times: np.ndarray = field(repr=False)
    values: np.ndarray = field(repr=False)
    interpolation: str
    t_end: float
    hold: float = 0.0

    def as_json(self) -> dict:
        return {
            "operation": self.operation,
            "quantity": self.quantity,
            "interpolation": self.interpolation,
            "t_end": self.t_end,
            "hold": self.hold,
            "time": [float(x) for x in self.times],
            "value": [float(x) for x in self.values],
        }


@dataclass(frozen=True)
class Evaluation:
    """Observed cost of one operation and what the plant reported with it.

    Attributes
    ----------
    cost : float
        ψ of the operation [m²/s², or V² s for the audio cost (4.77)]; NaN when ``flag`` is set.
    info : dict
        What the plant reported with it (JSON-able).
    record : Record or None
        The record the plant measured (time, voltage, current; optional contact, audio), if it
        returned one (protocol version 3, or a :class:`SimulatedPlant` with a ``measurement``).
    flag : str or None
        Why the operation has no usable cost (a record with NaN or clipped current, a record that
        does not cover the applied signal, a smoother that diverged): the message names the
        commutation and the cause. A flagged cost is not told to the search and not averaged in.
    """

    cost: float
    info: dict = field(default_factory=dict)
    record: object = field(default=None, repr=False)
    flag: str | None = None

    @property
    def flagged(self) -> bool:
        """Whether the operation's cost is flagged (unusable, see ``flag``)."""
        return self.flag is not None


# --------------------------------------------------------------------------- input functions
def current_input(param, chi, *, warn: bool = False) -> CommutationInput:
    """GenerateInput for the flatness parametrization (current)."""
    times, vals, _, rep = param.signal_knots(chi, warn=warn)
    return _current_input(param, times, vals)


def _current_input(param, times, vals) -> CommutationInput:
    return CommutationInput(
        param.operation,
        "current",
        times,
        vals,
        "linear",
        float(times[-1]),
        param.hold_current if param.operation == "breaking" else 0.0,
    )


@dataclass
class BangBangParametrization:
    """Two-interval bang-bang voltage profiles (B.1) of Appendix B.

    Making: u_max on [0, τ1), u_min on [τ1, τ1 + τ2), then u_max (holding). Breaking: u_min on
    [0, τ1), u_max on [τ1, τ1 + τ2), then 0 V. With χ1 = τ1/τ_max and χ2 = τ2/(τ_max − τ1) both
    decisions lie in [0, 1] and τ1 + τ2 ≤ τ_max. A diode keeps the coil current non-negative
    (Section B.1).

    Parameters
    ----------
    operation : {"making", "breaking"}
    u_min, u_max : float
        Supply limits [V] (Table B.1: ∓50 V).
    tau_max : float
        Longest commutation interval [s] (Table B.1: 3 ms).
    post_time : float
        Time simulated after τ_max [s].
    """

    operation: str
    u_min: float = -50.0
    u_max: float = 50.0
    tau_max: float = 3e-3
    post_time: float = 7e-3

    def __post_init__(self):
        if self.operation not in OPERATIONS:
            raise ParameterError(f"operation = {self.operation!r}: use making or breaking")
        if not (self.u_min < 0 < self.u_max):
            raise ParameterError(f"u_min = {self.u_min}, u_max = {self.u_max}: need u_min < 0 < u_max")
        if not (self.tau_max > 0 and self.post_time > 0):
            raise ParameterError("tau_max and post_time must be positive")

    dim = 2
    names = ("chi_1", "chi_2")

    def intervals(self, chi) -> tuple[float, float]:
        """(τ1, τ2) of (B.1)."""
        c = np.clip(np.asarray(chi, float).ravel(), 0.0, 1.0)
        if c.shape != (2,):
            raise ParameterError("bang-bang decision vector must have 2 entries")
        t1 = c[0] * self.tau_max
        return float(t1), float(c[1] * (self.tau_max - t1))

    def signal_knots(self, chi, warn=False):
        t1, t2 = self.intervals(chi)
        first, second, after = (
            (self.u_max, self.u_min, self.u_max) if self.operation == "making" else (self.u_min, self.u_max, 0.0)
        )
        times, vals = [0.0], [first]
        if t1 > 0:
            times.append(t1)
            vals.append(second)
        else:
            vals[0] = second
        if t2 > 0:
            times.append(t1 + t2)
            vals.append(after)
        else:
            vals[-1] = after
        times.append(self.tau_max + self.post_time)
        vals.append(after)
        return np.array(times), np.array(vals), 0.0, None

    def t_end(self):
        return self.tau_max + self.post_time

    def as_dict(self):
        return {
            "operation": self.operation,
            "u_min": self.u_min,
            "u_max": self.u_max,
            "tau_max": self.tau_max,
            "post_time": self.post_time,
        }


def voltage_input(param: BangBangParametrization, chi, *, hold_voltage: float | None = None) -> CommutationInput:
    times, vals, _, _ = param.signal_knots(chi)
    hold = param.u_max if hold_voltage is None else hold_voltage
    return CommutationInput(
        param.operation,
        "voltage",
        times,
        vals,
        "previous",
        param.t_end(),
        hold if param.operation == "breaking" else 0.0,
    )


def generate_input(param, chi) -> CommutationInput:
    """GenerateInput of Algorithm 4.1 for either parametrization."""
    if isinstance(param, BangBangParametrization):
        return voltage_input(param, chi)
    return current_input(param, chi)


def generate_inputs(param, chis) -> list[CommutationInput]:
    """:func:`generate_input` for every row of ``chis`` (n × dim): the same inputs as one call per
    row, the flatness feedforward's θ of all rows computed at once
    (:meth:`~softlanding.control.flatness.CurrentParametrization.signal_knots_rows`)."""
    rows = getattr(param, "signal_knots_rows", None)
    if isinstance(param, BangBangParametrization) or rows is None:
        return [generate_input(param, chi) for chi in chis]
    return [_current_input(param, times, vals) for times, vals, _, _ in rows(chis, warn=False)]


# ------------------------------------------------------------------------------ record costs
__all__ += ["record_evaluation", "check_record_covers"]


def check_record_covers(record, inp: CommutationInput) -> None:
    """Raise :class:`~softlanding.records.RecordError` unless ``record`` covers the applied signal.

    The record must start at t ≤ one sample period after 0 and end at t ≥ ``inp.t_end`` minus one
    sample period (a record of another length than the signal belongs to another operation, or
    was cut).
    """
    from ..records import RecordError

    t = record.time
    Ts = float(np.median(np.diff(t)))
    if t[0] > Ts * 1.001 or t[-1] < inp.t_end - Ts * 1.001:
        raise RecordError(
            f"record covers t = {t[0]:.6g} .. {t[-1]:.6g} s ({t.size} samples), but the applied "
            f"{inp.operation} signal lasts 0 .. {inp.t_end:.6g} s: return the record of the whole signal"
        )


def record_evaluation(commutation: int, inp: CommutationInput, record, record_cost, info: dict) -> Evaluation:
    """The cost of one operation computed from its record by ``record_cost``, or a flagged evaluation.

    ``record`` is a :class:`~softlanding.records.Record` or a mapping of columns (checked when the
    Record is built: one value per sample, finite values); ``record_cost(record, operation)``
    returns ``(cost, info)`` and raises a :class:`~softlanding.errors.SoftlandingError` (a
    :class:`~softlanding.records.RecordError`: clipped current, ...; a
    :class:`~softlanding.errors.SimulationError`: the smoother diverged) when the record cannot
    give one. Any of these flags the operation: cost NaN, ``flag`` the message naming the
    commutation, the operation and the cause.
    """
    from ..records import Record

    where = f"commutation {int(commutation)} ({inp.operation})"
    try:
        if record is None:
            raise SimulationError("the plant returned no record (its simulation of the record failed)")
        if not isinstance(record, Record):
            if not isinstance(record, dict):
                raise TypeError(f"record must be an object of columns, got {type(record).__name__}")
            cols = dict(record)
            record = Record(
                **{k: cols[k] for k in ("time", "voltage", "current") if k in cols},
                **{k: cols[k] for k in ("position", "contact", "audio") if cols.get(k) is not None},
                metadata={"operation": inp.operation, "commutation": int(commutation), "input": inp.quantity},
                source=f"record of {where}",
            )
        check_record_covers(record, inp)
        cost, more = record_cost(record, inp.operation)
        cost = float(cost)
        if not math.isfinite(cost):
            raise SimulationError(f"the record cost is {cost!r}")
    except (SoftlandingError, TypeError, KeyError) as exc:
        msg = str(exc) if not isinstance(exc, KeyError) else f"record has no column {exc}"
        return Evaluation(
            math.nan, {**info, "flag": f"{where}: cost flagged: {msg}"}, record, f"{where}: cost flagged: {msg}"
        )
    return Evaluation(cost, {**info, **more, "cost_source": "record"}, record)


# ------------------------------------------------------------------------------ plants
class Plant(ABC):
    """Plant interface: ``evaluate(commutation, inp) -> Evaluation``; ``close()``."""

    @abstractmethod
    def evaluate(self, commutation: int, inp: CommutationInput) -> Evaluation:
        """Apply ``inp`` as commutation number ``commutation`` and return its measured cost."""

    def close(self) -> None:
        pass

    def describe(self) -> dict:
        return {"plant": type(self).__name__}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class SimulatedPlant(Plant):
    """Perturbed RAM-FK actuator simulated per commutation (Sections 4.5.3, B.3).

    Parameters
    ----------
    actuator : ActuatorParameters
        Nominal parameters p_nom (Table 3.1 with z_max = 1.4 mm; Table B.1 for the voltage input).
    sigma_p : float
        Relative cycle-to-cycle standard deviation σ_p of (4.72)-(4.73).
    unit_spread : float
        Half-width of the unit-to-unit uniform distribution (4.74)-(4.75) (0.07); 0 = nominal unit.
    sigma_z : float, optional
        Appendix B mode: only z_min and z_max vary, with white noise of this standard deviation
        [m] (B.7); no unit-to-unit variation.
    observation_noise : float
        Standard deviation of additive cost noise ν (4.10) [m²/s²].
    seed, run : int
        Study seed and run index n (the perturbations depend only on (seed, run, j)).
    failure_cost : float
        Cost reported when the armature has not come to rest on the target stop by the end of
        the signal [m²/s²] (and ``info["landed"] = False``). An armature that first falls back
        onto its starting stop is followed to the end of the signal (the rest of the input may
        still move it to the target), so only a commutation that really fails gets this cost.
    rtol : float
        Integrator tolerance.
    measurement : Measurement, optional
        With it the plant also returns the record it measured (:attr:`Evaluation.record`): the
        trajectory sampled every ``record_period`` [s] over [0, t_end] of the signal, the voltage
        as simulated, the current with the probe noise and ADC quantization of
        :class:`softlanding.control.sensorless.Measurement` (its :meth:`~Measurement.apply`), the
        contact state q (6.9) if ``measurement.contact``, and no position (the truth stays in
        ``Record.truth``). The noise of commutation j, operation o comes from
        ``SeedSequence(seed, spawn_key=(run, j, 1 + o))`` (the plant draws are unchanged).
    record_period : float
        Sample period of the record [s] (10 µs: 100 kHz, the rate of the Section 2.5.2 records; 50 kHz is too slow for the breaking transient of the Fig. 4.2 valve by the acquisition check of :meth:`~softlanding.records.Record.check_acquisition`).
    record_cost : callable, optional
        ``record_cost(record, operation) -> (cost, info)``, e.g.
        :class:`softlanding.estimation.SmootherCost`: the cost reported is computed from the
        record (needs ``measurement``); the contact cost Σ v_c² stays in ``info["true_cost"]``.
        A record it cannot use flags the operation (:func:`record_evaluation`).
    """

    def __init__(
        self,
        actuator,
        *,
        sigma_p: float = 1e-3,
        unit_spread: float = 0.07,
        sigma_z: float | None = None,
        observation_noise: float = 0.0,
        seed: int = 0,
        run: int = 0,
        failure_cost: float = 4.0,
        rtol: float = 1e-6,
        diode: bool | None = None,
        measurement=None,
        record_period: float = 1e-5,
        record_cost=None,
    ):
        from ..sim import layout as L
        from ..sim.integrator import SummaryRun
        from ..sim.perturbation import cycle_to_cycle, stop_noise, unit_means
        from ..sim.simulate import default_atol, pack_parameters

        actuator.require("fk")
        for nm, v, top in (
            ("sigma_p", sigma_p, 0.2),
            ("unit_spread", unit_spread, 0.5),
            ("observation_noise", observation_noise, math.inf),
        ):
            if not (math.isfinite(v) and 0 <= v < top):
                raise ParameterError(f"{nm} = {v!r}: give a non-negative number below {top:g}")
        if sigma_z is not None and not (math.isfinite(sigma_z) and sigma_z >= 0):
            raise ParameterError(f"sigma_z = {sigma_z!r} m: give a non-negative standard deviation")
        self.actuator = actuator
        self.sigma_p, self.unit_spread, self.sigma_z = float(sigma_p), float(unit_spread), sigma_z
        self.observation_noise = float(observation_noise)
        self.seed, self.run = int(seed), int(run)
        self.failure_cost = float(failure_cost)
        self.rtol = float(rtol)
        self.L = L
        self.base = pack_parameters(actuator, "fk")
        self.atol = default_atol(actuator, rtol)
        self.travel = actuator.z_max - actuator.z_min
        self.diode = diode
        if record_cost is not None and measurement is None:
            raise ParameterError(
                "record_cost needs a measurement (what the board records): give measurement=Measurement(...)"
            )
        if not (isinstance(record_period, (int, float)) and math.isfinite(record_period) and record_period > 0):
            raise ParameterError(f"record_period = {record_period!r} s: give a positive sample period")
        self.measurement, self.record_period, self.record_cost = measurement, float(record_period), record_cost
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(self.run,)))
        u = rng.random(len(PERTURBED))
        unit = unit_means(self.base, self.travel, self.unit_spread)
        self.nom = unit.mean.copy()
        # (4.74)-(4.75), or the nominal unit of Appendix B
        self.mean = (
            self.nom
            if sigma_z is not None
            else unit.rows(2 * u - 1, draw=f"unit of run {self.run}")[list(unit.columns)]
        )
        self.perturbation = (
            stop_noise(self.base, sigma_z)
            if sigma_z is not None
            else cycle_to_cycle(self.base, self.mean, self.travel, self.sigma_p)
        )
        self._sim = SummaryRun(model=L.MODEL_FK, rtol=self.rtol, atol=self.atol, max_steps=100_000, max_contacts=64)

    def describe(self):
        return {
            "plant": "simulated",
            "actuator": getattr(self.actuator, "name", ""),
            "sigma_p": self.sigma_p,
            "unit_spread": self.unit_spread,
            "sigma_z": self.sigma_z,
            "observation_noise": self.observation_noise,
            "seed": self.seed,
            "run": self.run,
            "failure_cost": self.failure_cost,
            "rtol": self.rtol,
            **(
                {}
                if self.measurement is None
                else {"measurement": self.measurement.as_dict(), "record_period": self.record_period}
            ),
            **({} if self.record_cost is None else {"record_cost": _describe_cost(self.record_cost)}),
        }

    def valve(self, commutation: int | None = None):
        """The valve this plant simulates as a parameter set: the nominal one with the perturbed
        fields (:data:`softlanding.sim.perturbation.PERTURBED_PARAMETERS`) of commutation
        ``commutation`` ((4.72)-(4.73) or (B.7)), or of the unit's means (4.74)-(4.75) when ``None``."""
        cols = [self.L.PARAMETER_INDEX[n] for n in PERTURBED_PARAMETERS]
        values = self.mean if commutation is None else self.parameters(commutation)[0][cols]
        return self.actuator.with_overrides(**{n: float(v) for n, v in zip(PERTURBED_PARAMETERS, values)})

    def parameters(self, commutation: int) -> tuple[np.ndarray, np.random.Generator]:
        """Packed parameters p^{n,j} of commutation j, (4.72)-(4.73) or (B.7), and the stream left."""
        deviates, rng = self._deviates(commutation)
        fix = "lower sigma_z" if self.sigma_z is not None else "lower sigma_p"
        p = self.perturbation.rows(deviates, draw=f"plant of commutation {int(commutation)}", fix=fix)
        return p, rng

    def _perturbation_shape(self) -> tuple:
        """What the perturbations of plants must share for their rows to be made at once (all but
        the unit's mean); fixed once the plant is built."""
        key = self.__dict__.get("_shape_key")
        if key is None:
            q = self.perturbation
            key = self._shape_key = (q.columns, q.base.tobytes(), q.spread.tobytes(), q.relative.tobytes())
        return key

    def _deviates(self, commutation: int) -> tuple[np.ndarray, np.random.Generator]:
        """The deviates of :meth:`parameters` (from ``SeedSequence(seed, spawn_key=(run, j))``) and the
        stream left (the observation noise draws from it)."""
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(self.run, int(commutation))))
        eps = rng.standard_normal(len(PERTURBED))
        return (eps[:2] if self.sigma_z is not None else eps), rng

    def _operation(self, p, inp: CommutationInput) -> tuple:
        """(y0, mech0, input kind, diode, interpolation, target stop) of one operation on the valve ``p``."""
        L = self.L
        making = inp.operation == "making"
        if making:
            y0 = np.array([p[L.P_ZMAX], 0.0, 0.0, 0.0])
            mech = L.MECH_UPPER
        else:
            from ..model.reluctance import gap_reluctance
            from ..model.saturation import flux_from_current_fk

            hold = inp.hold / p[L.P_R] if inp.quantity == "voltage" else inp.hold
            Rg = gap_reluctance(p[L.P_ZMIN], p[L.P_RG0], p[L.P_DRG0], p[L.P_K1], p[L.P_K2])
            y0 = np.array([p[L.P_ZMIN], 0.0, flux_from_current_fk(hold, p[L.P_N], Rg, p[L.P_RC0], p[L.P_PHISAT]), 0.0])
            mech = L.MECH_LOWER
        kind = L.INPUT_VOLTAGE if inp.quantity == "voltage" else L.INPUT_CURRENT
        diode = (inp.quantity == "voltage") if self.diode is None else bool(self.diode)
        interp = L.INTERP_LINEAR if inp.interpolation == "linear" else L.INTERP_PREVIOUS
        target = p[L.P_ZMIN] if making else p[L.P_ZMAX]
        return y0, mech, kind, diode, interp, target

    @staticmethod
    def _landed(final_state, target) -> bool:
        """Whether the armature rests on the target stop at the end of a run."""
        return bool(abs(final_state[0] - target) <= 1e-12 and final_state[1] == 0.0)

    def _rerun_to_end(self, p, inp, y0, mech, kind, diode, interp, times, values) -> int:
        """The run of an operation whose armature came to rest on its starting stop, to ``t_end``."""
        return self._sim.run(
            p, times, values, interp, float(inp.t_end), y0, mech, input_kind=kind, diode=diode, stop_at_rest=False
        )

    def _cost(self, making: bool, rng, status: int, contacts, n_contacts: int, landed: bool) -> Evaluation:
        """The evaluation of a finished run (no record): ψ = Σ v_c² over its contacts, the failure
        cost if it failed or did not land, plus the observation noise (4.10)."""
        if status != self.L.Status.OK:
            # e.g. a chattering input that exhausts the step budget: a failed commutation, not a crash
            return Evaluation(
                self.failure_cost,
                {
                    "true_cost": self.failure_cost,
                    "contacts": -1,
                    "first_velocity": math.nan,
                    "landed": False,
                    "integrator_status": int(status),
                },
            )
        v = contacts[:, 2]
        cost = float(np.sum(v * v))
        if not landed:
            cost = self.failure_cost
        noise = self.observation_noise * rng.standard_normal(2)[0 if making else 1] if self.observation_noise else 0.0
        info = {
            "true_cost": cost,
            "contacts": n_contacts,
            "first_velocity": float(v[0]) if n_contacts else math.nan,
            "landed": landed,
        }
        return Evaluation(cost + noise, info)

    def evaluate(self, commutation: int, inp: CommutationInput) -> Evaluation:
        """Simulate ``inp`` on this commutation's perturbed valve and return its cost (see :meth:`Plant.evaluate`)."""
        L = self.L
        p, rng = self.parameters(commutation)
        y0, mech, kind, diode, interp, target = self._operation(p, inp)
        times = np.ascontiguousarray(inp.times, dtype=float)
        values = np.ascontiguousarray(inp.values, dtype=float)
        sim = self._sim
        status = sim.run(
            p, times, values, interp, float(inp.t_end), y0, mech, input_kind=kind, diode=diode, stop_at_rest=True
        )
        if status == L.Status.OK and not self._landed(sim.final_state, target):
            # the kernel stops at the first rest on *a* stop; an armature that fell back onto its
            # starting stop (e.g. a bang-bang making profile whose braking interval came too early)
            # may still be pulled to the target by the rest of the signal: integrate to t_end
            status = self._rerun_to_end(p, inp, y0, mech, kind, diode, interp, times, values)
        ev = self._cost(
            inp.operation == "making",
            rng,
            status,
            sim.contacts,
            sim.n_contacts,
            status == L.Status.OK and self._landed(sim.final_state, target),
        )
        if self.measurement is None or status != L.Status.OK:
            return ev
        record = self.measured_record(commutation, inp, p, y0, mech, kind, diode, interp, times, values)
        if self.record_cost is None:
            return Evaluation(ev.cost, ev.info, record)
        return record_evaluation(commutation, inp, record, self.record_cost, ev.info)

    def measured_record(self, commutation, inp, p, y0, mech, kind, diode, interp, times, values):
        """The record the board measures of one operation (see the class docstring)."""
        from ..records import Record
        from ..sim import layout as L
        from ..sim.integrator import integrate
        from ..sim.result import sample_trajectory

        out = integrate(
            L.kernel_input(
                model=L.MODEL_FK,
                input_kind=kind,
                p=p,
                times=times,
                values=values,
                interp=interp,
                t_end=float(inp.t_end),
                y0=y0,
                mech0=mech,
                rtol=self.rtol,
                atol=self.atol,
                diode=diode,
                stop_at_rest=L.STOP_NEVER,
                max_steps=400_000,
            ),
            check=False,
        )
        if out.status != L.Status.OK or out.time.size < 2:
            return None
        Ts = self.record_period
        ts = np.arange(int(math.floor(float(inp.t_end) / Ts * (1 + 1e-12))) + 1) * Ts
        k = np.clip(np.searchsorted(out.time, ts, side="right") - 1, 0, out.time.size - 1)
        mode = out.mode[k].astype(np.int64)
        current = sample_trajectory(out.time, out.current, ts)
        rng = np.random.default_rng(
            np.random.SeedSequence(
                self.seed, spawn_key=(self.run, int(commutation), 1 + OPERATIONS.index(inp.operation))
            )
        )
        return Record(
            time=ts,
            voltage=sample_trajectory(out.time, out.voltage, ts),
            current=self.measurement.apply(current, rng),
            contact=(mode - 1) % 3 + 1 if self.measurement.contact else None,
            metadata={
                "operation": inp.operation,
                "commutation": int(commutation),
                "input": inp.quantity,
                "sample_period": Ts,
            },
            truth={
                "current": current,
                "position": sample_trajectory(out.time, out.state[:, 0], ts),
                "velocity": sample_trajectory(out.time, out.state[:, 1], ts),
                "flux": sample_trajectory(out.time, out.state[:, 2], ts),
            },
            source=f"simulated record of commutation {int(commutation)} ({inp.operation})",
        )


def evaluate_lockstep(plants, commutation: int, inputs) -> list[Evaluation]:
    """Commutation j of several plants at once: plant k applies ``inputs[k]``; returns their evaluations.

    Simulated plants (:class:`SimulatedPlant`) without a ``measurement`` that share their integrator
    settings are simulated in one parallel compiled call (:class:`softlanding.sim.integrator.SummaryRows`), with
    their draws (4.72)-(4.73) made at once; any other plant is evaluated by its own
    :meth:`~Plant.evaluate`. Each evaluation is the one of ``plants[k].evaluate(commutation,
    inputs[k])``, bit for bit (``tests/test_r2r_lockstep.py``).
    """
    if len(plants) != len(inputs):
        raise ParameterError(f"inputs: give one input per plant ({len(plants)}), not {len(inputs)}")
    out: list = [None] * len(plants)
    groups: dict = {}
    for k, (plant, inp) in enumerate(zip(plants, inputs)):
        if type(plant) is SimulatedPlant and plant.measurement is None:
            key = (plant.rtol, plant.atol.tobytes(), plant.diode, inp.operation, inp.quantity, inp.interpolation)
            groups.setdefault(key, []).append(k)
        else:
            out[k] = plant.evaluate(commutation, inp)
    for ks in groups.values():
        for k, ev in zip(ks, _simulate_lockstep([plants[k] for k in ks], commutation, [inputs[k] for k in ks])):
            out[k] = ev
    return out


def _lockstep_rows(plants, commutation: int) -> tuple[np.ndarray, list]:
    """Packed parameters p^{n,j} of every plant (rows) and the streams left, as :meth:`SimulatedPlant.parameters`."""
    first = plants[0].perturbation
    if len({pl._perturbation_shape() for pl in plants}) == 1:
        deviates, rngs = zip(*(pl._deviates(commutation) for pl in plants))
        try:
            P = first.rows(np.array(deviates), mean=np.array([pl.perturbation.mean for pl in plants]))
            return P, list(rngs)
        except ParameterError:
            pass  # a draw that is not physical: raised below with the message of the plant's own draw
    P, rngs = zip(*(pl.parameters(commutation) for pl in plants))
    return np.array(P), list(rngs)


def _simulate_lockstep(plants, commutation: int, inputs) -> list[Evaluation]:
    """:func:`evaluate_lockstep` of simulated plants with the same settings and kind of input."""
    from ..sim.integrator import SummaryRows

    first, L = plants[0], plants[0].L
    P, rngs = _lockstep_rows(plants, commutation)
    ops = [pl._operation(p, inp) for pl, p, inp in zip(plants, P, inputs)]
    y0, mech, kind, diode, interp, _ = ops[0]
    sim = first.__dict__.get("_rows_sim")
    if sim is None:
        sim = first._rows_sim = SummaryRows(
            model=L.MODEL_FK, rtol=first.rtol, atol=first.atol, max_steps=first._sim._inp.max_steps, max_contacts=64
        )
    signals = [
        (np.ascontiguousarray(inp.times, dtype=float), np.ascontiguousarray(inp.values, dtype=float)) for inp in inputs
    ]
    status = sim.run(
        P,
        signals,
        np.array([float(inp.t_end) for inp in inputs]),
        np.array([o[0] for o in ops]),
        np.array([o[1] for o in ops], dtype=np.int64),
        interp=interp,
        input_kind=kind,
        diode=diode,
        stop_at_rest=True,
    ).copy()
    n_contacts, final = sim.n_contacts, sim.final_state
    out = []
    for r, (pl, inp, o) in enumerate(zip(plants, inputs, ops)):
        target = o[5]
        if status[r] == L.Status.OK and not pl._landed(final[r], target):
            # the fall-back of SimulatedPlant.evaluate: integrate to t_end, on the plant's own run
            st = pl._rerun_to_end(P[r], inp, o[0], o[1], kind, diode, interp, *signals[r])
            s = pl._sim
            landed = st == L.Status.OK and pl._landed(s.final_state, target)
            out.append(pl._cost(inp.operation == "making", rngs[r], st, s.contacts, s.n_contacts, landed))
            continue
        landed = status[r] == L.Status.OK and pl._landed(final[r], target)
        out.append(
            pl._cost(inp.operation == "making", rngs[r], int(status[r]), sim.contacts(r), int(n_contacts[r]), landed)
        )
    return out


def _describe_cost(cost) -> dict | str:
    d = getattr(cost, "describe", None)
    return d() if callable(d) else type(cost).__name__


def audio_cost(samples, sample_rate: float, window: float = 0.01, trigger_fraction: float = 0.2) -> float:
    """Impact-sound cost (4.77): ∫ v_audio² dt over [t_trig, t_trig + Δt].

    t_trig is the first sample where v_audio > max(v_audio)/5 (``trigger_fraction`` = 1/5) and
    Δt = 0.01 s; the integral is the rectangle rule over the samples [V² s].
    """
    x = np.asarray(samples, float).ravel()
    if x.size == 0 or not np.all(np.isfinite(x)):
        raise PlantError("microphone record is empty or not finite")
    if not (math.isfinite(sample_rate) and sample_rate > 0):
        raise PlantError(f"microphone sample_rate = {sample_rate!r}: must be a positive number of samples per second")
    peak = float(np.max(x))
    if peak <= 0:
        return 0.0
    k = int(np.argmax(x > trigger_fraction * peak))
    n = max(int(round(window * sample_rate)), 1)
    seg = x[k : k + n]
    return float(np.sum(seg * seg) / sample_rate)


class PlantProtocolWarning(UserWarning):
    """The plant speaks an older protocol version (still served, with less protection)."""


class ExternalPlant(Plant):
    """A plant process speaking JSON lines over stdin/stdout (``docs/r2r-plant-protocol.md``).

    Protocol version 3: a result may carry the ``record`` the plant measured (time, voltage,
    current; optional contact, audio); with ``record_cost`` the cost is computed from it
    (:func:`record_evaluation`: a record it cannot use flags the operation). Since version 2, every
    request carries an ``id`` (0, 1, 2, ...) that the answer echoes, so
    an answer to another request (a plant that printed one line too many) is detected instead of
    being read as the next cost. Version-1 plants (no ids) are still served, with a
    :class:`PlantProtocolWarning`. Before every request, a line the plant wrote that nobody asked
    for is an error naming the line.

    Parameters
    ----------
    command : str or sequence of str
        Command line of the plant process (started once, kept for the session).
    timeout : float
        Seconds to wait for each answer; a plant that takes longer is reported as hung.
    record_cost : callable, optional
        ``record_cost(record, operation) -> (cost, info)`` (e.g.
        :class:`softlanding.estimation.SmootherCost`); needs a protocol-3 plant.
    """

    PROTOCOL = 3
    SUPPORTED_PROTOCOLS = (1, 2, 3)

    def __init__(self, command, *, timeout: float = 30.0, env: dict | None = None, record_cost=None):
        self.command = self.parse_command(command)
        self.timeout = self.check_timeout(timeout)
        self.record_cost = record_cost
        self.protocol = self.PROTOCOL
        self._next_id = 0
        self._line_number = 0
        try:
            self.proc = subprocess.Popen(
                self.command,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                bufsize=1,
                env=env,
            )
        except OSError as exc:
            raise PlantError(f"plant command {self.command[0]!r} could not be started: {exc}") from exc
        self._lines: queue.Queue = queue.Queue()
        self._err: list[str] = []
        threading.Thread(target=self._reader, daemon=True).start()
        threading.Thread(target=self._err_reader, daemon=True).start()
        hello = self._request({"type": "hello", "protocol": self.PROTOCOL}, check_id=False)
        version = hello.get("protocol")
        if hello.get("type") != "hello" or version not in self.SUPPORTED_PROTOCOLS or isinstance(version, bool):
            self.close()
            raise PlantError(
                f"plant answered the handshake with {json.dumps(hello)[:200]}; expected "
                f'{{"type": "hello", "protocol": {self.PROTOCOL}, "id": 0}}'
            )
        if version >= 2 and hello.get("id") != 0:
            self.close()
            raise PlantError(
                f"plant answered the handshake without echoing its id: {json.dumps(hello)[:200]}; "
                f'answer {{"type": "hello", "protocol": {version}, "id": <the id of the request>}}'
            )
        if record_cost is not None and version < 3:
            self.close()
            raise PlantError(
                f"the cost is computed from the plant's record, but the plant speaks protocol {version} "
                'without records; answer "protocol": 3 and return a "record" with every result '
                "(docs/r2r-plant-protocol.md)"
            )
        self.protocol = int(version)
        if self.protocol == 1:
            warnings.warn(
                "the plant speaks protocol version 1 (no request ids): an answer out of step is "
                'detected only when it arrives before the next request; echo "id" and answer '
                '"protocol": 2 (docs/r2r-plant-protocol.md)',
                PlantProtocolWarning,
                stacklevel=2,
            )
        self.info = hello

    @staticmethod
    def parse_command(command) -> list[str]:
        """The plant's argument list from a command line (shell quoting) or a sequence."""
        if isinstance(command, str):
            try:
                args = shlex.split(command)
            except ValueError as exc:
                raise ParameterError(
                    f"plant command {command!r} cannot be parsed ({exc}); balance its quotes"
                ) from None
        else:
            args = [str(a) for a in command]
        if not args:
            raise ParameterError("plant command is empty; give the command line of the plant process")
        return args

    @staticmethod
    def check_timeout(timeout) -> float:
        if isinstance(timeout, bool) or not (
            isinstance(timeout, (int, float)) and math.isfinite(timeout) and timeout > 0
        ):
            raise ParameterError(f"timeout = {timeout!r} s: give a positive number of seconds to wait for each answer")
        return float(timeout)

    def _reader(self):
        for n, line in enumerate(self.proc.stdout, start=1):
            self._lines.put((n, line))
        self._lines.put(None)

    def _err_reader(self):
        for line in self.proc.stderr:
            self._err.append(line.rstrip())
            del self._err[:-20]

    def _stderr_tail(self) -> str:
        return (" plant stderr: " + " | ".join(self._err[-3:])) if self._err else ""

    def _unread(self, msg: dict) -> None:
        """Refuse a line the plant wrote before this request was sent (an answer nobody asked for)."""
        try:
            item = self._lines.get_nowait()
        except queue.Empty:
            return
        if item is None:
            self._lines.put(None)
            return
        n, line = item
        raise PlantError(
            f"plant is out of step: its output line {n} {line.strip()[:200]!r} was written before "
            f"request {msg['id']} ({msg['type']}) was sent; answer every request with exactly one line"
        )

    def _request(self, msg: dict, check_id: bool = True) -> dict:
        msg = {**msg, "id": self._next_id}
        self._next_id += 1
        if self.proc.poll() is not None:
            raise PlantError(f"plant process exited with code {self.proc.returncode}.{self._stderr_tail()}")
        self._unread(msg)
        try:
            self.proc.stdin.write(json.dumps(msg) + "\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError) as exc:
            raise PlantError(f"plant process does not accept input (it exited?): {exc}.{self._stderr_tail()}") from exc
        try:
            item = self._lines.get(timeout=self.timeout)
        except queue.Empty:
            self.close()
            raise PlantError(f"plant did not answer within {self.timeout:g} s (hung?); it was stopped") from None
        if item is None:
            self._lines.put(None)
            time.sleep(0.05)
            raise PlantError(f"plant process closed its output (exit code {self.proc.poll()}).{self._stderr_tail()}")
        n, line = item
        try:
            ans = json.loads(line)
        except json.JSONDecodeError:
            raise PlantError(
                f"plant answered garbage (not JSON) on its output line {n}: {line.strip()[:200]!r}"
            ) from None
        if not isinstance(ans, dict):
            raise PlantError(f"plant answered {line.strip()[:200]!r} on its output line {n}; expected a JSON object")
        if check_id and self.protocol >= 2 and ans.get("id") != msg["id"]:
            raise PlantError(
                f"plant is out of step: its output line {n} answers id {ans.get('id')!r}, the request "
                f'was id {msg["id"]} ({msg["type"]}); answer every request once, echoing its "id"'
            )
        if ans.get("type") == "error":
            raise PlantError(f"plant reported an error: {ans.get('message', '')}")
        return ans

    def evaluate(self, commutation: int, inp: CommutationInput) -> Evaluation:
        """Send ``inp`` to the plant process and return the cost of its answer (see :meth:`Plant.evaluate`)."""
        ans = self._request({"type": "apply", "commutation": int(commutation), **inp.as_json()})
        if ans.get("type") != "result":
            raise PlantError(f"plant answered {json.dumps(ans)[:200]}; expected a 'result' message")
        if self.record_cost is not None:
            if not isinstance(ans.get("record"), dict):
                raise PlantError(
                    f"plant result has no 'record' object ({json.dumps(ans)[:120]}); the session computes "
                    'its cost from the record: answer {"type": "result", "id": ..., "record": {"time": [...], '
                    '"voltage": [...], "current": [...], "contact": [...]}}'
                )
            return record_evaluation(commutation, inp, ans["record"], self.record_cost, {"source": "record"})
        if "cost" in ans:
            c = ans["cost"]
            if isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c):
                raise PlantError(f"plant answered cost = {c!r}; expected a finite number")
            return Evaluation(float(c), {"source": "cost"}, self._record(commutation, inp, ans))
        if "audio" in ans:
            a = ans["audio"]
            shape = 'plant \'audio\' must be {"samples": [numbers, ...], "sample_rate": Hz}'
            try:
                samples, rate = a["samples"], a["sample_rate"]
            except (KeyError, TypeError):
                raise PlantError(f"{shape}; got {json.dumps(a)[:120]}") from None
            if (
                isinstance(rate, bool)
                or not isinstance(rate, (int, float))
                or not isinstance(samples, list)
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in samples)
            ):
                raise PlantError(f"{shape}; got {json.dumps(a)[:120]}")
            return Evaluation(
                audio_cost(samples, float(rate)),
                {"source": "audio", "samples": len(samples)},
                self._record(commutation, inp, ans),
            )
        raise PlantError(f"plant result has neither 'cost' nor 'audio': {json.dumps(ans)[:200]}")

    @staticmethod
    def _record(commutation, inp, ans):
        """The record beside a cost answer (protocol 3), for searches that learn from it; None
        without one or when it does not cover the signal (the cost is still used)."""
        if not isinstance(ans.get("record"), dict):
            return None
        ev = record_evaluation(commutation, inp, ans["record"], lambda r, op: (0.0, {}), {})
        return None if ev.flagged else ev.record

    def describe(self):
        return {
            "plant": "external",
            "command": self.command,
            **({} if self.record_cost is None else {"record_cost": _describe_cost(self.record_cost)}),
        }

    def close(self):
        p = getattr(self, "proc", None)
        if p is None or p.poll() is not None:
            return
        try:
            p.stdin.write(json.dumps({"type": "close", "id": self._next_id}) + "\n")
            p.stdin.flush()
            p.stdin.close()
        except (BrokenPipeError, OSError, ValueError):
            pass
        try:
            p.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


# ------------------------------------------------------------------------------ the loop
class R2RLoop:
    """Algorithm 4.1 with separate searches (and input functions) for making and breaking.

    Parameters
    ----------
    parametrizations : dict
        ``{"making": param, "breaking": param}`` (current or voltage input functions).
    searches : dict
        ``{"making": Search, "breaking": Search}``.
    plant : Plant
    on_evaluation : callable, optional
        ``f(j, operation, chi, evaluation, search)`` called after every evaluated operation (the
        session commits there).
    max_consecutive_flags : int
        A search is not told a flagged cost and proposes the same decision again; after this many
        flagged operations in a row of one operation the loop stops with a :class:`PlantError`
        naming the last cause (the flagged operations are kept: fix the plant and resume).
    on_stall : {"stop", "penalize"}
        What happens after ``max_consecutive_flags`` flagged operations in a row: ``"stop"`` (a live
        session: the :class:`PlantError` above) or ``"penalize"`` (a Monte Carlo study of many
        simulated plants): the search is told ``stall_cost`` for the decision whose records could
        not be used, so that it leaves it, and the loop goes on; the flagged operations stay out of
        the history's costs (NaN) and are counted in :attr:`stalls`.
    stall_cost : float, optional
        Cost told on a stall with ``"penalize"`` [m²/s²]; default the plant's ``failure_cost`` (the
        cost of a failed commutation, 4 m²/s² for :class:`SimulatedPlant`).
    """

    def __init__(
        self,
        parametrizations: dict,
        searches: dict,
        plant: Plant,
        on_evaluation: Callable | None = None,
        max_consecutive_flags: int = 5,
        on_stall: str = "stop",
        stall_cost: float | None = None,
    ):
        for d, nm in ((parametrizations, "parametrizations"), (searches, "searches")):
            if set(d) != set(OPERATIONS):
                raise ParameterError(f"{nm} must have the keys 'making' and 'breaking'")
        if on_stall not in ("stop", "penalize"):
            raise ParameterError(f"on_stall = {on_stall!r}: use 'stop' (live sessions) or 'penalize' (studies)")
        if isinstance(max_consecutive_flags, bool) or not (
            isinstance(max_consecutive_flags, (int, np.integer)) and max_consecutive_flags >= 1
        ):
            raise ParameterError(f"max_consecutive_flags = {max_consecutive_flags!r}: give a whole number >= 1")
        if stall_cost is None:
            stall_cost = float(getattr(plant, "failure_cost", 4.0))
        if not (math.isfinite(stall_cost) and stall_cost >= 0):
            raise ParameterError(f"stall_cost = {stall_cost!r}: give a finite cost >= 0 [m²/s²]")
        self.on_stall, self.stall_cost = on_stall, float(stall_cost)
        #: stalls per operation: decisions told ``stall_cost`` after flagged records (``on_stall="penalize"``)
        self.stalls = {op: 0 for op in OPERATIONS}
        self.param, self.search, self.plant = parametrizations, searches, plant
        self.on_evaluation = on_evaluation
        self.history = {op: {"chi": [], "cost": []} for op in OPERATIONS}
        #: messages of the flagged operations (commutation, operation, cause), in order
        self.flags: list[str] = []
        self.max_consecutive_flags = int(max_consecutive_flags)
        self._flag_run = {op: 0 for op in OPERATIONS}

    def evaluate(self, j: int, op: str) -> tuple[np.ndarray, Evaluation]:
        """Ask, apply, tell one operation; a flagged evaluation (:attr:`Evaluation.flag`) is not told
        to the search (it asks the same decision again) and enters the history as NaN. A search
        with an ``observe(chi, inp, record)`` method also learns from the operation's record."""
        chi, inp = self._ask(op)
        ev = self.plant.evaluate(j, inp)
        self._tell(j, op, chi, inp, ev)
        return chi, ev

    def _ask(self, op: str) -> tuple[np.ndarray, CommutationInput]:
        """The search's next decision and its input (before the plant applies it)."""
        s = self.search[op]
        chi = s.ask()
        # a search may bring its own input function (control.search.ilc.ILCSearch: the feedforward
        # plus its learned correction)
        return chi, generate_input(self._input_function(op), chi)

    def _input_function(self, op: str):
        return getattr(self.search[op], "input_function", None) or self.param[op]

    def _tell(self, j: int, op: str, chi, inp: CommutationInput, ev: Evaluation) -> None:
        """What the loop does with an evaluated operation (see :meth:`evaluate`)."""
        s = self.search[op]
        if ev.flagged:
            self.flags.append(ev.flag)
            self._flag_run[op] += 1
        else:
            self._flag_run[op] = 0
            s.tell(chi, ev.cost)
            observe = getattr(s, "observe", None)
            if observe is not None and ev.record is not None:
                # searches that learn from the whole record (control.adaptive.ModelAdaptiveSearch)
                ev.info["learning"] = observe(chi, inp, ev.record)
        self.history[op]["chi"].append(chi)
        self.history[op]["cost"].append(math.nan if ev.flagged else ev.cost)
        if self.on_evaluation is not None:
            self.on_evaluation(j, op, chi, ev, s)
        if self._flag_run[op] >= self.max_consecutive_flags and self.on_stall == "penalize":
            # the decision's records cannot be used: tell the search so that it leaves it
            s.tell(chi, self.stall_cost)
            self.stalls[op] += 1
            self._flag_run[op] = 0
        elif self._flag_run[op] >= self.max_consecutive_flags:
            raise PlantError(
                f"{self._flag_run[op]} {op} operations in a row gave no usable cost (the search proposes the same "
                f"decision again after each); the last: {ev.flag}. Fix the plant or its records and rerun to resume"
            )

    def run(self, commutations: int, start: int = 0, skip: set | None = None) -> dict:
        """Run commutations ``start … commutations − 1``; ``skip`` holds (j, op) already done."""
        skip = skip or set()
        for j in range(start, commutations):
            for op in OPERATIONS:
                if (j, op) not in skip:
                    self.evaluate(j, op)
        return {op: np.asarray(self.history[op]["cost"]) for op in OPERATIONS}


def run_lockstep(loops, commutations: int) -> list[dict]:
    """Run commutations 0 … J − 1 of several independent loops in lockstep; their costs, as
    :meth:`R2RLoop.run` of each loop would give them.

    For each commutation j and operation every loop's search is asked, the inputs of the loops
    that share an input function are generated together (:func:`generate_inputs`), the plants
    evaluate them together (:func:`evaluate_lockstep`: one compiled batch for simulated plants),
    and every search is told. A loop's searches, plant draws (which depend only on (seed, run, j))
    and history see the same sequence of calls as in :meth:`R2RLoop.run`, so the decisions and
    costs are the same, bit for bit.

    Parameters
    ----------
    loops : sequence of R2RLoop
        Independent loops (each with its own searches and plant).
    commutations : int
        Number J of commutations.

    Returns
    -------
    list of dict
        Per loop ``{"making": costs, "breaking": costs}`` (arrays of length J, NaN where flagged).
    """
    loops = list(loops)
    if not all(isinstance(lp, R2RLoop) for lp in loops):
        raise ParameterError("loops: give R2RLoop objects")
    if len({id(lp.plant) for lp in loops}) != len(loops):
        raise ParameterError("loops: every loop needs its own plant (lockstep evaluates them together)")
    for j in range(int(commutations)):
        for op in OPERATIONS:
            chis = [lp.search[op].ask() for lp in loops]
            inputs: list = [None] * len(loops)
            by_function: dict = {}
            for k, lp in enumerate(loops):
                by_function.setdefault(id(lp._input_function(op)), []).append(k)
            for ks in by_function.values():
                fn = loops[ks[0]]._input_function(op)
                for k, inp in zip(ks, generate_inputs(fn, np.array([chis[k] for k in ks]))):
                    inputs[k] = inp
            evs = evaluate_lockstep([lp.plant for lp in loops], j, inputs)
            for lp, chi, inp, ev in zip(loops, chis, inputs, evs):
                lp._tell(j, op, chi, inp, ev)
    return [{op: np.asarray(lp.history[op]["cost"]) for op in OPERATIONS} for lp in loops]


def running_average(costs) -> np.ndarray:
    """ψ̄_j = (1/j) Σ_{i≤j} ψ^i along the last axis, (4.76).

    Flagged costs (NaN, :attr:`Evaluation.flag`) are not averaged in: ψ̄_j is then the mean of the
    usable costs up to j (NaN while there is none).
    """
    c = np.asarray(costs, float)
    ok = np.isfinite(c)
    if ok.all():
        return np.cumsum(c, axis=-1) / np.arange(1, c.shape[-1] + 1)
    n = np.cumsum(ok, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, np.cumsum(np.where(ok, c, 0.0), axis=-1) / np.maximum(n, 1), np.nan)
