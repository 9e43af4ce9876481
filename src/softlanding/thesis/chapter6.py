"""Chapter 6 studies: RAM-JA reference records, core fit, and the Monte Carlo estimator comparison.

* :func:`reference_cycle` - the reference simulation of Section 6.4.1 (Fig. 6.2): RAM-JA with
  Table 6.1 follows 4 ms fifth-degree polynomial making and breaking motions. The coil voltage
  is obtained by flatness of RAM-JA with the library feedforward
  :class:`softlanding.control.feedforward.RamJaFeedforward`: the motion fixes the flux
  φ(t) = √(2 (F_pas − m a)/R'_g(z)) ((2.19), (2.24), (6.37)); the Jiles-Atherton core MMF F_c
  follows by integrating dF_c/dφ (2.52)-(2.54) along φ(t); the current is
  ι = (R_g φ + F_c + k_eddy φ̇)/N ((2.12) with the factor 1/N of (3.42), docs/thesis-corrections.md#c-3-42-current) and the voltage
  v = R ι + N φ̇ (2.1). This module keeps the thesis' settings of the cycle. Rests: before each motion
  the flux is brought in ``pre_motion`` (1 ms) along a quintic in φ to the value at which the
  magnetic force balances the spring (energize / de-energize); after the making landing a constant
  ``hold_voltage`` keeps the armature on z_min; after the breaking landing the coil is at 0 V.
  The cycle starts from the remanent state left by an identical previous cycle (``pre_cycles``),
  so the initial flux is not exactly zero, as the thesis remarks under (6.51).
* :func:`nominal_estimator_model` - Table 6.2: (6.4), (6.39) from Table 6.1 and R_c0#, λ_sat of
  (6.40) fitted to the reference (:func:`softlanding.estimation.fit.fit_core_reluctance`).
* :func:`monte_carlo` / :func:`sweep` - Sections 6.4.3-6.4.4: perturbed estimator parameters
  (6.44)-(6.49), current noise σ_ι = 2 mA, the four estimators EKF, ERTSS, ERTSS\\e_ι,
  ERTSS\\e_F, NRMSE (6.52) of position and velocity per operation (Fig. 6.3), worst case
  (Fig. 6.4); runs on the engine :func:`softlanding.sim.montecarlo.run_study`.
* Q per Δε (the thesis: "optimally calculated for each Δε"; diagonal, three non-zero variances):
  :func:`tune_process_noise` minimizes, per estimator and per operation, that estimator's mean
  position NRMSE of that operation over 64 tuning runs (other seeds than the evaluation runs) on
  log10 of the variances, a grid of 2 decades then Nelder-Mead, started from
  :func:`residual_process_noise` (the mean square one-step residuals of the true states under the
  perturbed models, "all the available simulated data" of 6.5), which is also available as the
  tuning method itself (``q_method="residual"``). Each operation (the rest before a motion and the
  motion, :func:`softlanding.estimation.filters.operation_index`) has its own Q: the making and
  the breaking operation have different model errors (the breaking one starts from the hold near
  saturation, the making one from the remanent state) and their optima lie decades apart, so one
  Q shared by the whole record trades one operation against the other (``per_operation=False``
  keeps that variant). ERTSS\\e_F is not ERTSS with the e_F noise switched off: its contact steps
  (6.43) put z# on the stop whatever λ is, while (6.10) with a frozen e_F makes every exact stop
  observation correct λ to balance a stale normal force; so no Q of the full model reproduces the
  ablation (``tests/test_chapter6.py`` shows it).
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError, SimulationError

#: Estimators compared in Section 6.4.2, in the order of the batch kernel.
ESTIMATORS = ("ekf", "ertss", "ertss-no-ei", "ertss-no-ef")
OPERATIONS = ("making", "breaking")
#: Default Δε sweep (log-spaced from 1e-3 to 0.3, as the horizontal axis of Fig. 6.3).
DEFAULT_SWEEP = (1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3)
SIGMA_CURRENT = 2e-3  # A, Section 6.4.3
SAMPLE_PERIOD = 20e-6  # s, Section 6.4.4


def chapter6_actuator(**overrides):
    """The RAM-JA reference model of Table 6.1 (preset ``thesis-table-6.1``)."""
    from ..model import preset

    a = preset("thesis-table-6.1")
    return a.with_overrides(**overrides) if overrides else a


# =============================================================================== reference cycle
@dataclass
class ReferenceCycle:
    """Sampled RAM-JA reference record of Section 6.4.1 (noise-free; SI units).

    Attributes
    ----------
    time : (n,) s
        Sample times k T_s.
    voltage, current : (n,) V, A
        Coil voltage (input) and noise-free coil current at the samples.
    position, velocity : (n,) m, m/s
        Armature position and velocity (the reference z_ref, v_ref).
    flux, core_mmf : (n,) Wb, A
        Magnetic flux φ and Jiles-Atherton core MMF F_c.
    contact : (n,) int
        Contact state q: 1 lower stop, 2 motion, 3 upper stop (Fig. 2.3, (6.9)).
    operations : list of dict
        ``kind``, ``t0``, ``tf`` [s], ``k0``, ``kf`` (first/last motion sample, q = 2).
    dense : dict of ndarray
        The same signals on a fine grid (``time``, ``position``, ``velocity``, ``flux``,
        ``core_mmf``, ``current``, ``voltage``, ``contact``) for plots and checks.
    actuator : ActuatorParameters
    settings : dict
    """

    time: np.ndarray
    voltage: np.ndarray
    current: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    flux: np.ndarray
    core_mmf: np.ndarray
    contact: np.ndarray
    operations: list
    dense: dict
    actuator: object
    settings: dict = field(default_factory=dict)

    @property
    def sample_period(self) -> float:
        return float(self.settings["sample_period"])

    @property
    def n_samples(self) -> int:
        return int(self.time.size)

    def normalized_position(self) -> np.ndarray:
        """z#_ref = (z_ref − z_min)/l_z, (6.53)."""
        a = self.actuator
        return (self.position - a.z_min) / (a.z_max - a.z_min)

    def normalized_average_velocity(self) -> np.ndarray:
        """(z#_ref(t_k) − z#_ref(t_{k−1}))/T_s [1/s] (0 for k = 0), what (6.11) estimates."""
        zs = self.normalized_position()
        v = np.zeros_like(zs)
        v[1:] = np.diff(zs) / self.sample_period
        return v

    def flux_linkage(self) -> np.ndarray:
        """λ = N φ [Wb]."""
        return self.actuator.N * self.flux

    def measured_current(self, rng=None, sigma: float = SIGMA_CURRENT) -> np.ndarray:
        """Current with white Gaussian noise of standard deviation ``sigma`` [A] (Section 6.4.3)."""
        rng = np.random.default_rng(rng)
        return self.current + rng.normal(0.0, sigma, self.current.shape)

    def record(self, rng=None, sigma: float = SIGMA_CURRENT):
        """A :class:`~softlanding.records.Record` with noisy current and the reference position attached."""
        from ..records import Record

        description = f"RAM-JA reference (Section 6.4.1), sigma_current = {sigma:g} A"
        return Record(
            time=self.time,
            voltage=self.voltage,
            current=self.measured_current(rng, sigma),
            contact=self.contact,
            position=self.position,
            metadata={"description": description, "sample_period": self.sample_period},
            source=description,
        )

    def summary(self) -> dict:
        out = {
            "n_samples": self.n_samples,
            "sample_period": self.sample_period,
            "t_end": float(self.time[-1]),
            "initial_flux": float(self.flux[0]),
            "max_flux": float(self.flux.max()),
            "max_current": float(self.current.max()),
            "min_voltage": float(self.voltage.min()),
            "max_voltage": float(self.voltage.max()),
            "operations": self.operations,
        }
        out.update({k: v for k, v in self.settings.items() if k != "sample_period"})
        return out


def _quintic(t, t0, tau, x0, x1):
    from ..design.polynomial import quintic_motion

    dz, v, a, j = quintic_motion((np.asarray(t, dtype=float) - t0) / tau, x1 - x0, tau)
    return x0 + dz, v, a, j


def _flux_ramp(phi0, phi1, t0, duration, z):
    """Quintic flux ramp φ0 → φ1 on [t0, t0 + duration] at rest on ``z``: t -> (φ, φ̇, z, 0)."""

    def fl(t):
        phi, dphi, _, _ = _quintic(t, t0, duration, phi0, phi1)
        return float(phi), float(dphi), z, 0.0

    return fl


class _Cycle:
    """The thesis' reference cycle assembled from the RAM-JA feedforward of
    :class:`softlanding.control.feedforward.RamJaFeedforward` (see the module docstring): the
    motions, rests and hold of Section 6.4.1."""

    def __init__(self, actuator, tau_mov, t_making, t_breaking, pre_motion, t_end, hold_voltage, rtol):
        from ..control.feedforward import RamJaFeedforward

        self.a = actuator
        self.ff = RamJaFeedforward(actuator, rtol=rtol)
        self.tau = tau_mov
        self.hold_voltage = hold_voltage
        self.bounds = dict(t_making=t_making, t_breaking=t_breaking, pre_motion=pre_motion, t_end=t_end)

    def motion(self, t0, z0, zf):
        """Flux path t -> (φ, φ̇, z, v) of the quintic motion z0 → zf starting at t0."""
        return self.ff.motion_path(lambda t: _quintic(t, t0, self.tau, z0, zf))

    def build(self, phi_init, Fc_init):
        """Segments as (t0, t1, evaluator(t) -> (z, v, φ, F_c, ι, u)) and the final (φ, F_c)."""
        a = self.a
        ff = self.ff
        b = self.bounds
        tm, tb, tp, te, tau = b["t_making"], b["t_breaking"], b["pre_motion"], b["t_end"], self.tau
        segs = []

        phi, Fc = phi_init, Fc_init
        # 0 V until the making pre-motion interval (if any)
        if tm - tp > 0.0:
            sol = ff.constant_voltage(0.0, a.z_max, 0.0, tm - tp, (phi, Fc))
            segs.append((0.0, tm - tp, ff.voltage_driven(sol, 0.0, a.z_max)))
            phi, Fc = (float(x) for x in sol.y[:, -1])
        # energize at rest on z_max until the force balances the spring at tm
        pb = ff.rest_flux(a.z_max)
        t0 = tm - tp
        fl = _flux_ramp(phi, pb, t0, tp, a.z_max)
        sol = ff.core_along_flux(fl, t0, tm, Fc)
        segs.append((t0, tm, ff.flux_driven(fl, sol)))
        Fc = float(sol.y[0, -1])
        # making motion z_max -> z_min
        flm = self.motion(tm, a.z_max, a.z_min)
        sol = ff.core_along_flux(flm, tm, tm + tau, Fc)
        segs.append((tm, tm + tau, ff.flux_driven(flm, sol)))
        phi, Fc = flm(tm + tau)[0], float(sol.y[0, -1])
        phi_land = phi
        # hold on z_min at constant voltage
        u_hold = self.hold_voltage
        sol = ff.constant_voltage(u_hold, a.z_min, tm + tau, tb - tp, (phi, Fc))
        if np.min(sol.y[0]) < phi_land * (1.0 - 1e-9):
            raise SimulationError(
                f"hold_voltage = {u_hold:g} V does not keep the armature on z_min (the flux falls below the landing "
                f"value {phi_land:.4g} Wb); raise hold_voltage"
            )
        segs.append((tm + tau, tb - tp, ff.voltage_driven(sol, u_hold, a.z_min)))
        phi, Fc = (float(x) for x in sol.y[:, -1])
        # de-energize at rest on z_min until the force balances the spring at tb
        pb = ff.rest_flux(a.z_min)
        t0 = tb - tp
        fl2 = _flux_ramp(phi, pb, t0, tp, a.z_min)
        sol = ff.core_along_flux(fl2, t0, tb, Fc)
        segs.append((t0, tb, ff.flux_driven(fl2, sol)))
        Fc = float(sol.y[0, -1])
        # breaking motion z_min -> z_max
        flb = self.motion(tb, a.z_min, a.z_max)
        sol = ff.core_along_flux(flb, tb, tb + tau, Fc)
        segs.append((tb, tb + tau, ff.flux_driven(flb, sol)))
        phi, Fc = flb(tb + tau)[0], float(sol.y[0, -1])
        # 0 V on z_max until the end
        sol = ff.constant_voltage(0.0, a.z_max, tb + tau, te, (phi, Fc))
        segs.append((tb + tau, te, ff.voltage_driven(sol, 0.0, a.z_max)))
        return segs, (float(sol.y[0, -1]), float(sol.y[1, -1]))


def reference_cycle(
    actuator=None,
    *,
    tau_mov: float = 4e-3,
    t_making: float = 1e-3,
    t_breaking: float = 11e-3,
    pre_motion: float = 1e-3,
    t_end: float = 20e-3,
    sample_period: float = SAMPLE_PERIOD,
    hold_voltage: float | None = None,
    hold_margin: float = 1.5,
    pre_cycles: int = 1,
    dense_step: float = 2e-6,
    rtol: float = 1e-10,
) -> ReferenceCycle:
    """RAM-JA reference making/breaking cycle of Section 6.4.1 (Fig. 6.2), by flatness.

    Parameters
    ----------
    actuator : ActuatorParameters, optional
        A RAM-JA parameter set; default Table 6.1 (:func:`chapter6_actuator`). Needs γ = 0
        (perfectly inelastic stops, (6.37)).
    tau_mov : float
        Motion duration [s] of both quintic motions (5.32).
    t_making, t_breaking : float
        Start of the making (z_max → z_min) and breaking (z_min → z_max) motions [s].
    pre_motion : float
        Length [s] of the energizing/de-energizing interval before each motion.
    t_end : float
        End of the record [s].
    sample_period : float
        T_s [s] of the sampled record (20 µs in Section 6.4.4).
    hold_voltage : float, optional
        Constant voltage [V] after the making landing; default ``hold_margin`` × R ι_gap, where
        ι_gap = R_g(z_min) φ_land / N is the gap part of the static current of the landing flux.
    hold_margin : float
        Safety factor of the default hold voltage (the thesis does not give its value).
    pre_cycles : int
        Identical cycles run first to reach the remanent magnetic state (0: demagnetized start).
    dense_step : float
        Step [s] of the fine grid kept in ``dense``.
    rtol : float
        Relative tolerance of the ODE integration of the core MMF.

    Results are cached per parameter set within the process (the record is a pure function of the
    arguments); treat the returned arrays as read-only.
    """
    a = chapter6_actuator() if actuator is None else actuator
    a.require("ja")
    key = (
        tuple(sorted(a.as_dict().items(), key=lambda kv: kv[0])),
        tau_mov,
        t_making,
        t_breaking,
        pre_motion,
        t_end,
        sample_period,
        hold_voltage,
        hold_margin,
        pre_cycles,
        dense_step,
        rtol,
    )
    try:
        hit = _REFERENCE_CACHE.get(key)
    except TypeError:  # unhashable field values: no caching
        hit, key = None, None
    if hit is not None:
        return hit
    ref = _reference_cycle(
        a,
        tau_mov,
        t_making,
        t_breaking,
        pre_motion,
        t_end,
        sample_period,
        hold_voltage,
        hold_margin,
        pre_cycles,
        dense_step,
        rtol,
    )
    if key is not None:
        if len(_REFERENCE_CACHE) >= 8:
            _REFERENCE_CACHE.clear()
        _REFERENCE_CACHE[key] = ref
    return ref


_REFERENCE_CACHE: dict = {}


def _reference_cycle(
    a,
    tau_mov,
    t_making,
    t_breaking,
    pre_motion,
    t_end,
    sample_period,
    hold_voltage,
    hold_margin,
    pre_cycles,
    dense_step,
    rtol,
) -> ReferenceCycle:
    Ts = float(sample_period)
    for nm, val in (("tau_mov", tau_mov), ("sample_period", Ts), ("pre_motion", pre_motion), ("t_end", t_end)):
        if not (math.isfinite(val) and val > 0):
            raise ParameterError(f"{nm} = {val!r} s must be a positive number")
    # align the motion limits with the sample grid
    k_m, k_b, k_e = round(t_making / Ts), round(t_breaking / Ts), round(t_end / Ts)
    k_tau = round(tau_mov / Ts)
    tm, tb, te, tau = k_m * Ts, k_b * Ts, k_e * Ts, k_tau * Ts
    tp = min(pre_motion, tm)
    if not (tp > 0 and tm + tau <= tb - tp and tb + tau < te):
        raise ParameterError(
            f"reference cycle timing: need pre_motion <= t_making, t_making + tau_mov <= t_breaking - pre_motion and "
            f"t_breaking + tau_mov < t_end (got {tm:g}, {tau:g}, {tb:g}, {tp:g}, {te:g} s)"
        )
    if a.gamma != 0.0:
        raise ParameterError(
            f"gamma = {a.gamma:g}: the Chapter 6 reference uses perfectly inelastic stops (6.37), gamma = 0"
        )
    cyc = _Cycle(a, tau, tm, tb, tp, te, 0.0, rtol)
    if hold_voltage is None:
        phi_land = cyc.motion(tm, a.z_max, a.z_min)(tm + tau)[0]
        # static current of the landing flux through the gap and an ideal (unsaturated) core is a lower bound
        Rg = cyc.ff.gap(a.z_min)[0]
        hold_voltage = hold_margin * a.R * Rg * phi_land / a.N
    cyc.hold_voltage = float(hold_voltage)
    phi0, Fc0 = 0.0, 0.0
    for _ in range(int(pre_cycles)):
        _, (phi0, Fc0) = cyc.build(phi0, Fc0)
    segs, _ = cyc.build(phi0, Fc0)

    def evaluate(times):
        out = np.empty((len(times), 6))
        j = 0
        for m, t in enumerate(times):
            while j < len(segs) - 1 and t >= segs[j][1]:
                j += 1
            out[m] = segs[j][2](min(max(t, segs[j][0]), segs[j][1]))
        return out

    t_s = np.arange(k_e + 1) * Ts
    S = evaluate(t_s)
    # fine grid: every segment on its closed interval, the right end 1 ns early (left limit of
    # the voltage and current jumps at the segment boundaries)
    t_parts, d_parts = [], []
    for j, (s0, s1, ev) in enumerate(segs):
        n_seg = max(int(math.ceil((s1 - s0) / dense_step)), 2)
        tt = np.linspace(s0, s1, n_seg + 1)
        vals = np.array([ev(t) for t in tt])
        if j < len(segs) - 1:
            tt[-1] = s1 - 1e-9
        t_parts.append(tt)
        d_parts.append(vals)
    t_d = np.concatenate(t_parts)
    Dn = np.concatenate(d_parts)

    def contact(t):
        q = np.full(t.size, 3, dtype=np.int64)
        q[(t >= tm + tau) & (t <= tb)] = 1
        q[(t > tm) & (t < tm + tau)] = 2
        q[(t > tb) & (t < tb + tau)] = 2
        return q

    q = contact(t_s)
    ops = []
    for kind, t0 in (("making", tm), ("breaking", tb)):
        idx = np.flatnonzero((q == 2) & (t_s > t0) & (t_s < t0 + tau))
        ops.append({"kind": kind, "t0": t0, "tf": t0 + tau, "k0": int(idx[0]), "kf": int(idx[-1])})
    names = ("position", "velocity", "flux", "core_mmf", "current", "voltage")
    dense = {"time": t_d, **{nm: Dn[:, j].copy() for j, nm in enumerate(names)}, "contact": contact(t_d)}
    settings = {
        "sample_period": Ts,
        "tau_mov": tau,
        "t_making": tm,
        "t_breaking": tb,
        "pre_motion": tp,
        "t_end": te,
        "hold_voltage": cyc.hold_voltage,
        "pre_cycles": int(pre_cycles),
        "method": "flatness of RAM-JA",
    }
    return ReferenceCycle(
        time=t_s,
        voltage=S[:, 5].copy(),
        current=S[:, 4].copy(),
        position=S[:, 0].copy(),
        velocity=S[:, 1].copy(),
        flux=S[:, 2].copy(),
        core_mmf=S[:, 3].copy(),
        contact=q,
        operations=ops,
        dense=dense,
        actuator=a,
        settings=settings,
    )


# =============================================================================== estimator model
def nominal_estimator_model(reference: ReferenceCycle | None = None, actuator=None, *, return_fit: bool = False):
    """Nominal reduced model of Table 6.2: (6.4), (6.39) from Table 6.1, and R_c0#, λ_sat of (6.40)
    fitted to the reference cycle (:func:`softlanding.estimation.fit.fit_core_reluctance`, all
    samples)."""
    from ..estimation.fit import fit_core_reluctance
    from ..estimation.model import EstimatorModel

    ref = reference_cycle(actuator) if reference is None else reference
    a = ref.actuator
    placeholder = EstimatorModel.from_actuator(a, R_c0=1.0, lambda_sat=10.0 * a.N * float(np.max(np.abs(ref.flux))))
    fit = fit_core_reluctance(placeholder, ref.normalized_position(), ref.flux_linkage(), ref.current)
    model = fit.apply(placeholder)
    return (model, fit) if return_fit else model


def perturbed_packed(model, eps, sample_period: float) -> np.ndarray:
    """Packed parameter vectors of ``model.perturbed(eps_r)`` for every row of ``eps`` (vectorized
    (6.46)-(6.49); the means (6.45) of the nominal gap are computed once)."""
    eps = np.atleast_2d(np.asarray(eps, dtype=float))
    return _perturb(model.pack(sample_period), model.mean_gap_reluctance(), model.mean_gap_reluctance_d1(), eps)


def initial_states(P: np.ndarray) -> np.ndarray:
    """x̂_1|1 of (6.51) for packed parameter rows: [1, 1, 0, 0, −k_sp# (z_sp# − 1)]."""
    from ..estimation.model import PACKED_NAMES

    k = PACKED_NAMES.index("k_sp")
    zsp = PACKED_NAMES.index("z_sp")
    X = np.zeros((P.shape[0], 5))
    X[:, 0] = 1.0
    X[:, 1] = 1.0
    X[:, 4] = -P[:, k] * (P[:, zsp] - 1.0)
    return X


# =============================================================================== Monte Carlo study
def study_arrays(reference: ReferenceCycle, landing: str = "motion") -> dict:
    """Arrays of the reference record used by every run of the study (see :func:`estimation_task`)."""
    from ..estimation.filters import operation_index, smoothing_intervals

    return {
        "voltage": np.ascontiguousarray(reference.voltage),
        "current": np.ascontiguousarray(reference.current),
        "contact": np.ascontiguousarray(reference.contact, dtype=np.int64),
        "z_ref": np.ascontiguousarray(reference.normalized_position()),
        "v_ref": np.ascontiguousarray(reference.normalized_average_velocity()),
        "operations": np.array([[o["k0"], o["kf"]] for o in reference.operations], dtype=np.int64),
        "intervals": smoothing_intervals(reference.contact, landing),
        "q_select": operation_index(reference.contact),
    }


def _perturb(base, mean_gap, mean_dgap, eps):
    """Packed parameters of perturbed models, rows of ``eps`` in the order of (6.44), (6.46)-(6.49)."""
    from ..estimation.model import PACKED_NAMES

    idx = {nm: j for j, nm in enumerate(PACKED_NAMES)}
    P = np.repeat(np.asarray(base, dtype=float)[None, :], eps.shape[0], axis=0)
    for col, nm in enumerate(("m_mov", "k_sp", "z_sp", "c_f", "R_c0", "lambda_sat")):
        P[:, idx[nm]] = base[idx[nm]] * (1.0 + eps[:, col])
    P[:, idx["Rg_offset"]] = base[idx["Rg_offset"]] + mean_gap * eps[:, 6]
    P[:, idx["dRg_offset"]] = base[idx["dRg_offset"]] + mean_dgap * eps[:, 7]
    return P


def draw_runs(rng_seeds, delta_eps: float, n_samples: int, sigma_current: float):
    """Per-run draws: ε ~ unif(−Δε/2, Δε/2)⁸ (6.47) (docs/thesis-corrections.md#c-6-47-uniform),
    then the current noise N(0, σ_ι²)
    of every sample, each run from its own stream ``default_rng(rng_seeds[i])``."""
    n = len(rng_seeds)
    eps = np.empty((n, 8))
    noise = np.empty((n, n_samples))
    for i in range(n):
        rng = np.random.default_rng(rng_seeds[i])
        eps[i] = rng.uniform(-delta_eps / 2.0, delta_eps / 2.0, 8)
        noise[i] = rng.normal(0.0, sigma_current, n_samples)
    return eps, noise


def estimation_task(
    indices, rng_seeds, *, delta_eps, sigma_current, base, mean_gap, mean_dgap, arrays, Q, active, landing
):
    """Monte Carlo task (for :func:`softlanding.sim.montecarlo.run_study`): runs ``indices``.

    Each run draws its parameter errors and current noise (:func:`draw_runs`), perturbs the
    nominal packed model ``base`` (6.46)-(6.49), starts from (6.51) and runs the estimators flagged
    in ``active`` (order :data:`ESTIMATORS`) with the process noise ``Q`` (4 × n_q × 5 × 5, one per
    operation, selected per sample by ``arrays["q_select"]``; :func:`_q_matrices`).

    Returns
    -------
    dict
        ``nrmse`` (n, 4, n_ops, 2): NRMSE of position (6.52) and velocity; ``status`` and
        ``fail_sample`` (n, 4); ``eps`` (n, 8).
    """
    from ..estimation import kernels as K

    n_s = arrays["voltage"].size
    eps, noise = draw_runs(rng_seeds, delta_eps, n_s, sigma_current)
    P = _perturb(base, mean_gap, mean_dgap, eps)
    X0 = initial_states(P)
    n = len(indices)
    n_ops = arrays["operations"].shape[0]
    out = np.empty((n, 4, n_ops, 2))
    st = np.empty((n, 4), dtype=np.int64)
    kk = np.empty((n, 4), dtype=np.int64)
    K.study_batch(
        P,
        X0,
        noise,
        arrays["voltage"],
        arrays["current"],
        arrays["contact"],
        arrays["z_ref"],
        arrays["v_ref"],
        arrays["operations"],
        arrays["intervals"],
        np.ascontiguousarray(Q, dtype=float),
        np.ascontiguousarray(arrays["q_select"], dtype=np.int64),
        np.asarray(active, dtype=np.bool_),
        float(sigma_current) ** 2,
        K.LANDING_MOTION if landing == "motion" else K.LANDING_RESET,
        out,
        st,
        kk,
    )
    return {"nrmse": out, "status": st, "fail_sample": kk, "eps": eps}


def _q_matrices(Q: dict) -> np.ndarray:
    """(4, 2, 5, 5): per estimator, the Q of the making and of the breaking operation (a single
    ProcessNoise of an estimator is used for both)."""
    from ..estimation.filters import OPERATION_KINDS, process_noise_matrix

    def per_op(q):
        return q if isinstance(q, dict) else {op: q for op in OPERATION_KINDS}

    return np.array([[process_noise_matrix(per_op(Q[e])[op], e) for op in OPERATION_KINDS] for e in ESTIMATORS])


def _q_dict(q) -> dict:
    names = ("flux", "current_error", "force_error")
    if isinstance(q, dict):
        return {op: dict(zip(names, v.as_tuple())) for op, v in q.items()}
    return dict(zip(names, q.as_tuple()))


# ------------------------------------------------------------------------------- process noise Q
def residual_process_noise(
    reference: ReferenceCycle, model, delta_eps: float, *, n_runs: int = 32, seed: int = 0, landing: str = "motion"
) -> dict:
    """Q from the one-step residuals of the true states (Section 6.5: "all the available simulated data").

    For each of ``n_runs`` perturbed models (6.46)-(6.49) the true state sequence of the reference
    is formed - z#, λ from the record, e_ι = ι − h#(z#, λ, 0) (6.2) and the e_F that makes the
    position transition (6.10) exact (it includes the normal force on the stops) - and the process
    noise w_k = x_k − f(x_{k−1}, u_k) of (6.5) is evaluated. Q = diag(mean w²) per model variant:
    the full model (EKF, ERTSS), ERTSS\\e_ι (e_ι ≡ 0: its current error enters the flux residual)
    and ERTSS\\e_F (no e_F: the position rows keep w = 0, (6.42)).
    """
    from ..estimation.filters import ProcessNoise

    rng = np.random.default_rng(seed)
    zs, lam, cur, vc, q = (
        reference.normalized_position(),
        reference.flux_linkage(),
        reference.current,
        reference.voltage,
        reference.contact,
    )
    Ts = reference.sample_period
    case = q.copy()
    if landing == "motion":
        land = np.flatnonzero((q[1:] != 2) & (q[:-1] == 2)) + 1
        case[land] = 2
    acc = {"full": [], "no_ei": []}
    for e in rng.uniform(-delta_eps / 2.0, delta_eps / 2.0, (int(n_runs), 8)):
        m = model.perturbed(e)
        h0 = m.current(zs, lam)
        ei = cur - h0
        # e_F,k-1 from the transition into k (k = 2 .. n-1)
        k = np.arange(2, zs.size)
        c = case[k]
        zc = np.where(c == 1, 0.0, np.where(c == 3, 1.0, zs[k - 1]))
        vv = np.where(c == 2, (zs[k - 1] - zs[k - 2]) / Ts, 0.0)
        base_z = np.where(c == 2, 2 * zs[k - 1] - zs[k - 2], zc)
        f_rest = m.force(zc, vv, lam[k - 1])
        eF = m.m_mov * (zs[k] - base_z) / Ts**2 - f_rest
        w_lam = lam[1:] - (lam[:-1] + Ts * (vc[1:] - m.R * cur[:-1]))
        w_lam_noei = lam[1:] - (lam[:-1] + Ts * (vc[1:] - m.R * h0[:-1]))
        acc["full"].append([np.mean(w_lam**2), np.mean(np.diff(ei) ** 2), np.mean(np.diff(eF) ** 2)])
        acc["no_ei"].append([np.mean(w_lam_noei**2), 0.0, np.mean(np.diff(eF) ** 2)])
    full = np.mean(acc["full"], axis=0)
    noei = np.mean(acc["no_ei"], axis=0)
    return {
        "ekf": ProcessNoise(*full),
        "ertss": ProcessNoise(*full),
        "ertss-no-ei": ProcessNoise(*noei),
        "ertss-no-ef": ProcessNoise(full[0], full[1], 0.0),
    }


def tune_process_noise(
    reference: ReferenceCycle,
    model,
    delta_eps: float,
    *,
    n_runs: int = 64,
    seed: int = 1,
    method: str = "search",
    estimators=ESTIMATORS,
    max_evaluations: int = 60,
    sigma_current: float = SIGMA_CURRENT,
    landing: str = "motion",
    span=(-8.0, 5.0),
    grid_step: float = 2.0,
    start: dict | None = None,
    per_operation: bool = True,
) -> tuple[dict, dict]:
    """Process noise Q per estimator for one Δε ("optimally calculated for each Δε", 6.4.3).

    ``method = "residual"``: :func:`residual_process_noise` (one Q for the whole record).
    ``method = "search"`` (default): the estimator's own mean position NRMSE (6.52) over ``n_runs``
    perturbed tuning runs drawn with ``seed`` (common random numbers for all candidates; runs that
    diverge count as NRMSE = 1) is minimized over log10 of its non-zero variances within ``span``
    decades around the residual Q: first on a grid of ``grid_step`` decades, then by a bounded
    Nelder-Mead search (``max_evaluations``) from the best grid point. The tuning runs use another
    seed than the evaluation runs of :func:`monte_carlo`.

    ``per_operation = True`` (default): every operation kind gets its own Q (the filter switches
    at the landing that ends an operation, :func:`softlanding.estimation.filters.operation_index`)
    and is tuned on that operation's NRMSE alone, making first, then breaking with the tuned making
    Q in place (the making NRMSE does not depend on the breaking Q: its samples come first).
    ``per_operation = False``: one Q per estimator for the whole record, tuned on the mean over both
    operations.

    Returns
    -------
    (Q, info) : Q by estimator (a dict ``{"making": ProcessNoise, "breaking": ProcessNoise}`` with
        ``per_operation``, else a ProcessNoise), and per-estimator (per-operation) objective values.
    """
    import itertools

    from scipy.optimize import minimize

    from ..estimation.filters import ProcessNoise
    from ..sim.montecarlo import run_seeds

    if method not in ("search", "residual"):
        raise ParameterError(f"method = {method!r}: use 'search' or 'residual'")
    Q0 = residual_process_noise(reference, model, delta_eps, seed=seed, landing=landing)
    if start is not None:
        Q0.update(start)
    if method == "residual":
        return Q0, {e: {"method": "residual"} for e in ESTIMATORS}
    arrays = study_arrays(reference, landing)
    base = model.pack(reference.sample_period)
    seeds = run_seeds(seed, np.arange(int(n_runs)))
    kw = dict(
        delta_eps=delta_eps,
        sigma_current=sigma_current,
        base=base,
        mean_gap=model.mean_gap_reluctance(),
        mean_dgap=model.mean_gap_reluctance_d1(),
        arrays=arrays,
        landing=landing,
    )
    groups = [(op,) for op in range(len(OPERATIONS))] if per_operation else [tuple(range(len(OPERATIONS)))]
    Q = {e: ({op: q for op in OPERATIONS} if per_operation else q) for e, q in Q0.items()}
    info = {}
    for e in estimators:
        j = ESTIMATORS.index(e)
        free = [0, 1, 2] if e in ("ekf", "ertss") else ([0, 2] if e == "ertss-no-ei" else [0, 1])
        x0 = np.log10(np.maximum(np.array(Q0[e].as_tuple()), 1e-30))
        active = np.zeros(4, dtype=bool)
        active[j] = True
        for ops in groups:
            n_eval = [0]

            def candidate(lx):
                x = x0.copy()
                x[free] = lx
                q = ProcessNoise(*(10.0**x))
                if not per_operation:
                    return q
                return {**Q[e], OPERATIONS[ops[0]]: q}

            def objective(lx):
                Qs = _q_matrices({**Q, e: candidate(lx)})
                out = estimation_task(np.arange(len(seeds)), seeds, Q=Qs, active=active, **kw)
                v = out["nrmse"][:, j, list(ops), 0]
                n_eval[0] += 1
                return float(np.mean(np.where(np.isfinite(v), v, 1.0)))

            f_start = objective(x0[free])
            axes = [x0[i] + np.arange(span[0], span[1] + 1e-9, grid_step) for i in free]
            best_x, best_f = x0[free], f_start
            for combo in itertools.product(*axes):
                f = objective(np.array(combo))
                if f < best_f:
                    best_x, best_f = np.array(combo), f
            bounds = [(x0[i] + span[0], x0[i] + span[1]) for i in free]
            simplex = [best_x] + [
                best_x + np.where(np.arange(len(free)) == i, -0.5 * grid_step, 0.0) for i in range(len(free))
            ]
            simplex = [np.clip(v, [b[0] for b in bounds], [b[1] for b in bounds]) for v in simplex]
            res = minimize(
                objective,
                best_x,
                method="Nelder-Mead",
                bounds=bounds,
                options={
                    "initial_simplex": np.array(simplex),
                    "maxfev": int(max_evaluations),
                    "xatol": 0.05,
                    "fatol": 1e-6,
                },
            )
            if res.fun < best_f:
                best_x, best_f = res.x, float(res.fun)
            Q[e] = candidate(best_x)
            entry = {
                "method": "search",
                "objective_start": f_start,
                "objective": best_f,
                "evaluations": n_eval[0],
                "tuning_runs": int(n_runs),
                "tuning_seed": int(seed),
                "objective_operations": [OPERATIONS[o] for o in ops],
            }
            if per_operation:
                info.setdefault(e, {})[OPERATIONS[ops[0]]] = entry
            else:
                info[e] = entry
    return Q, info


def _tuning_seed(seed: int) -> int:
    """Seed of the tuning runs, distinct from the evaluation runs of the same study seed."""
    return int(np.random.SeedSequence([int(seed), 6]).generate_state(1)[0])


@dataclass
class MonteCarloResult:
    """Result of :func:`monte_carlo` for one Δε (Sections 6.4.3-6.4.4).

    Attributes
    ----------
    nrmse : (n_runs, 4, 2, 2)
        NRMSE per run, estimator (:data:`ESTIMATORS`), operation (making, breaking) and quantity
        (position (6.52), velocity); NaN for a diverged run.
    status, fail_sample : (n_runs, 4)
        Kernel status (0 = ok) and the sample where a run diverged.
    eps : (n_runs, 8)
        Relative parameter errors of each run (6.44)-(6.47).
    Q : dict
        Process noise of each estimator; ``tuning`` how it was obtained.
    """

    delta_eps: float
    n_runs: int
    seed: int
    nrmse: np.ndarray
    status: np.ndarray
    fail_sample: np.ndarray
    eps: np.ndarray
    Q: dict
    tuning: dict
    landing: str
    sigma_current: float
    wall_time: float
    evaluation_time: float
    tuning_time: float
    executor: str = "inline"

    def summary(self) -> dict:
        """Mean and median NRMSE of position and velocity per estimator and operation (finite runs)."""
        out = {}
        for j, e in enumerate(ESTIMATORS):
            d = {}
            for o, op in enumerate(OPERATIONS):
                z = self.nrmse[:, j, o, 0]
                v = self.nrmse[:, j, o, 1]
                ok = np.isfinite(z) & np.isfinite(v)
                d[op] = {
                    "mean_nrmse_position": float(np.mean(z[ok])) if ok.any() else float("nan"),
                    "median_nrmse_position": float(np.median(z[ok])) if ok.any() else float("nan"),
                    "mean_nrmse_velocity": float(np.mean(v[ok])) if ok.any() else float("nan"),
                    "median_nrmse_velocity": float(np.median(v[ok])) if ok.any() else float("nan"),
                    "diverged_runs": int(np.sum(self.status[:, j] != 0)),
                }
            out[e] = d
        return out

    def ranking(self, quantity: int = 0) -> dict:
        """Estimators sorted by mean NRMSE (position: quantity 0) per operation."""
        s = self.summary()
        key = "mean_nrmse_position" if quantity == 0 else "mean_nrmse_velocity"
        return {op: sorted(ESTIMATORS, key=lambda e: s[e][op][key]) for op in OPERATIONS}

    def worst_case(self, estimator: str = "ertss") -> dict:
        """Run and operation with the largest position NRMSE of ``estimator`` (Fig. 6.4)."""
        j = ESTIMATORS.index(estimator)
        z = np.where(np.isfinite(self.nrmse[:, j, :, 0]), self.nrmse[:, j, :, 0], -np.inf)
        r, o = np.unravel_index(int(np.argmax(z)), z.shape)
        return {"run": int(r), "operation": OPERATIONS[o], "nrmse_position": float(self.nrmse[r, j, o, 0])}

    def as_dict(self) -> dict:
        return {
            "delta_eps": self.delta_eps,
            "n_runs": self.n_runs,
            "seed": self.seed,
            "landing": self.landing,
            "sigma_current": self.sigma_current,
            "Q": {e: _q_dict(q) for e, q in self.Q.items()},
            "tuning": self.tuning,
            "estimators": self.summary(),
            "worst_case_ertss": self.worst_case("ertss"),
            "timing": {
                "wall_time": self.wall_time,
                "evaluation_time": self.evaluation_time,
                "tuning_time": self.tuning_time,
                "executor": self.executor,
            },
        }


def monte_carlo(
    delta_eps: float,
    n_runs: int = 10_000,
    seed: int = 0,
    *,
    reference: ReferenceCycle | None = None,
    model=None,
    Q: dict | None = None,
    q_method: str = "search",
    tune_runs: int = 64,
    per_operation: bool = True,
    sigma_current: float = SIGMA_CURRENT,
    landing: str = "motion",
    chunk_size: int = 2000,
    store=None,
    progress=None,
    tune_kw: dict | None = None,
) -> MonteCarloResult:
    """Monte Carlo comparison of the four estimators for one interval length Δε (6.4.3-6.4.4).

    Parameters
    ----------
    delta_eps : float
        Δε of (6.47): every parameter of (6.44) gets a relative error ε ~ unif(−Δε/2, Δε/2).
    n_runs : int
        Runs (one making and one breaking operation each); the thesis uses 10,000.
    seed : int
        Study seed: run k draws from ``SeedSequence(seed, spawn_key=(k,))``
        (:func:`softlanding.sim.montecarlo.run_seeds`); Q is tuned on other draws.
    reference, model : optional
        Reference cycle and nominal estimator model (default :func:`reference_cycle` and
        :func:`nominal_estimator_model`).
    Q : dict by estimator, optional
        Skip the tuning and use these: a ProcessNoise per estimator, or a dict
        ``{"making": ProcessNoise, "breaking": ProcessNoise}`` (one per operation).
    q_method : {"search", "residual"}
        How Q is tuned for this Δε (:func:`tune_process_noise`).
    tune_runs : int
        Tuning runs for ``q_method = "search"``.
    per_operation : bool
        Tune one Q per operation (default) or one for the whole record (:func:`tune_process_noise`).
    chunk_size, store, progress
        Passed to :func:`softlanding.sim.montecarlo.run_study` (store: SQLite file, resumable).
    """
    from ..sim.montecarlo import run_study

    t0 = _time.perf_counter()
    if not (isinstance(delta_eps, (int, float)) and math.isfinite(delta_eps) and 0.0 <= delta_eps < 2.0):
        raise ParameterError(f"delta_eps = {delta_eps!r} must be a number in [0, 2)")
    if landing not in ("motion", "reset"):
        raise ParameterError(f"landing = {landing!r}: use 'motion' or 'reset'")
    ref = reference_cycle() if reference is None else reference
    m = nominal_estimator_model(ref) if model is None else model
    t1 = _time.perf_counter()
    if Q is None:
        Q, info = tune_process_noise(
            ref,
            m,
            float(delta_eps),
            n_runs=tune_runs,
            seed=_tuning_seed(seed),
            method=q_method,
            sigma_current=sigma_current,
            landing=landing,
            **{"per_operation": per_operation, **(tune_kw or {})},
        )
    else:
        missing = [e for e in ESTIMATORS if e not in Q]
        if missing:
            raise ParameterError(f"Q: missing process noise for {missing}")
        info = {e: {"method": "given"} for e in ESTIMATORS}
    t2 = _time.perf_counter()
    params = dict(
        delta_eps=float(delta_eps),
        sigma_current=float(sigma_current),
        base=m.pack(ref.sample_period),
        mean_gap=m.mean_gap_reluctance(),
        mean_dgap=m.mean_gap_reluctance_d1(),
        arrays=study_arrays(ref, landing),
        Q=_q_matrices(Q),
        active=np.ones(4, dtype=bool),
        landing=landing,
    )
    res = run_study(
        estimation_task,
        int(n_runs),
        int(seed),
        chunk_size=int(chunk_size),
        params=params,
        store=store,
        progress=progress,
    )
    t3 = _time.perf_counter()
    return MonteCarloResult(
        delta_eps=float(delta_eps),
        n_runs=int(n_runs),
        seed=int(seed),
        nrmse=res["nrmse"],
        status=res["status"],
        fail_sample=res["fail_sample"],
        eps=res["eps"],
        Q=dict(Q),
        tuning=info,
        landing=landing,
        sigma_current=float(sigma_current),
        wall_time=t3 - t0,
        evaluation_time=t3 - t2,
        tuning_time=t2 - t1,
        executor=res.executor,
    )


def sweep(
    delta_eps_values=DEFAULT_SWEEP,
    n_runs: int = 10_000,
    seed: int = 0,
    *,
    reference=None,
    model=None,
    progress=None,
    **kw,
) -> list[MonteCarloResult]:
    """:func:`monte_carlo` for every Δε of the sweep (Fig. 6.3), on one reference and model."""
    ref = reference_cycle() if reference is None else reference
    m = nominal_estimator_model(ref) if model is None else model
    return [
        monte_carlo(float(de), n_runs, seed, reference=ref, model=m, progress=progress, **kw) for de in delta_eps_values
    ]


def worst_case_estimates(result: MonteCarloResult, reference: ReferenceCycle, model, estimator: str = "ertss") -> dict:
    """Re-run the worst run of ``estimator`` (Fig. 6.4) and return the EKF and ERTSS estimates."""
    from ..estimation.filters import estimate
    from ..records import Record
    from ..sim.montecarlo import run_seeds

    wc = result.worst_case(estimator)
    seeds = run_seeds(result.seed, [wc["run"]])
    eps, noise = draw_runs(seeds, result.delta_eps, reference.n_samples, result.sigma_current)
    mp = model.perturbed(eps[0])
    rec = Record(
        time=reference.time,
        voltage=reference.voltage,
        current=reference.current + noise[0],
        contact=reference.contact,
        position=reference.position,
        source=f"worst {estimator} run {wc['run']} of the Monte Carlo study",
    )
    out = {"worst_case": wc, "record": rec, "model": mp}
    for e in ("ekf", estimator):
        out[e] = estimate(
            rec,
            mp,
            estimator=e,
            Q=result.Q[e],
            sigma_current=result.sigma_current,
            x0=mp.initial_state(),
            P0=np.zeros((5, 5)),
            landing=result.landing,
        )
    return out


def format_table(results) -> list[str]:
    """Text table of mean position and velocity NRMSE (Fig. 6.3) per Δε, estimator and operation."""
    lines = []
    hdr = f"{'delta_eps':>9} {'operation':>9} " + " ".join(f"{e:>12}" for e in ESTIMATORS) + "   lowest"
    for qi, name in ((0, "position NRMSE (6.52), mean"), (1, "velocity NRMSE, mean")):
        lines.append(name)
        lines.append(hdr)
        for r in results:
            s = r.summary()
            key = "mean_nrmse_position" if qi == 0 else "mean_nrmse_velocity"
            for op in OPERATIONS:
                vals = [s[e][op][key] for e in ESTIMATORS]
                best = ESTIMATORS[int(np.nanargmin(vals))]
                lines.append(f"{r.delta_eps:>9.3g} {op:>9} " + " ".join(f"{v:>12.5f}" for v in vals) + f"   {best}")
        lines.append("")
    return lines
