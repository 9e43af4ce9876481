"""Position estimation from coil voltage, current and contact state: EKF and extended RTS smoother.

User-facing API of Chapter 6 on top of the compiled kernels (:mod:`softlanding.estimation.kernels`):

* Records are :class:`softlanding.records.Record` (read with :func:`softlanding.records.read_record`):
  ``time`` [s], ``voltage`` [V], ``current`` [A], ``contact`` (q = 1 lower stop, 2 motion, 3 upper
  stop, (6.9)), optionally the true ``position`` [m] for error statistics; :func:`estimate` checks
  them with :meth:`~softlanding.records.Record.validate_for_estimation` (constant sample period,
  a start at rest).
* :class:`ProcessNoise` - the diagonal process noise covariance Q of Section 6.4.3 (three
  non-zero variances) or any 5 × 5 positive semi-definite matrix.
* :func:`estimate` - one of the estimators of Section 6.4.2 (``ekf``, ``ertss``, ``ertss-no-ei``,
  ``ertss-no-ef``) on a record; returns an :class:`EstimationResult` with the position and
  velocity estimates and their standard deviations (CSV; figure: :func:`softlanding.plotting.plot_estimate`).

State x = (z#_k, z#_{k−1}, λ_k, e_ι,k, e_F,k) (6.6); position z = z_min + l_z z#, velocity
v = l_z (z#_k − z#_{k−1})/T_s (6.1), (6.11), with variance l_z² (P00 + P11 − 2 P01)/T_s².
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ParameterError, SimulationError
from ..records import Record, motion_runs

ESTIMATORS = ("ekf", "ertss", "ertss-no-ei", "ertss-no-ef")
LANDING_CONVENTIONS = ("motion", "reset")
_VARIANT = {"ekf": 0, "ertss": 0, "ertss-no-ei": 1, "ertss-no-ef": 2}
_SMOOTHED = {"ekf": False, "ertss": True, "ertss-no-ei": True, "ertss-no-ef": True}
STATE_LABELS = ("z#", "z#_prev", "lambda", "e_iota", "e_F")
_STATUS_TEXT = {
    1: "the state or its covariance became non-finite (NaN or inf)",
    2: "the flux-linkage estimate reached lambda_sat (the core term (6.40) is singular there)",
    3: "the position estimate left the range where the gap reluctance (2.30) is defined (gap <= 0)",
}


# ============================================================================= noise covariances
def _psd_matrix(name, M, n, *, definite=False):
    try:
        A = np.array(M, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a {n} x {n} matrix of numbers") from None
    if A.shape != (n, n):
        raise ParameterError(f"{name} must be {n} x {n}, got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        raise ParameterError(f"{name} has non-finite entries")
    scale = max(float(np.max(np.abs(A))), 1e-300)
    if not np.allclose(A, A.T, rtol=1e-12, atol=1e-14 * scale):
        i, j = np.unravel_index(np.argmax(np.abs(A - A.T)), A.shape)
        raise ParameterError(f"{name} is not symmetric: entry ({i}, {j}) = {A[i, j]:g} but ({j}, {i}) = {A[j, i]:g}")
    A = 0.5 * (A + A.T)
    # scale-free test: eigenvalues of the diagonally scaled matrix
    dg = np.diag(A).copy()
    if np.any(dg < 0):
        i = int(np.flatnonzero(dg < 0)[0])
        raise ParameterError(
            f"{name} is not positive semi-definite: diagonal entry ({i}, {i}) = {dg[i]:g} is a negative variance"
        )
    if definite and np.any(dg <= 0):
        i = int(np.flatnonzero(dg <= 0)[0])
        raise ParameterError(f"{name} must be positive definite: diagonal entry ({i}, {i}) is zero")
    s = np.where(dg > 0, 1.0 / np.sqrt(np.where(dg > 0, dg, 1.0)), 0.0)
    C = A * s[:, None] * s[None, :]
    off = dg == 0
    if np.any(np.abs(A[off, :]) > 0) or np.any(np.abs(A[:, off]) > 0):
        i = int(np.flatnonzero(off & (np.any(A != 0, axis=1)))[0])
        raise ParameterError(
            f"{name} is not positive semi-definite: row {i} has a zero variance but non-zero covariances"
        )
    w = np.linalg.eigvalsh(C)
    if w.min() < -1e-10:
        raise ParameterError(
            f"{name} is not positive {'definite' if definite else 'semi-definite'}: its correlation "
            f"matrix has the eigenvalue {w.min():.3g} < 0 (a correlation outside [-1, 1] or an "
            "inconsistent set of covariances)"
        )
    if definite and w.min() <= 1e-14:
        raise ParameterError(f"{name} must be positive definite but is singular")
    return A


@dataclass(frozen=True)
class ProcessNoise:
    """Process noise covariance Q (6.20) of Section 6.4.3 (uncorrelated: diagonal).

    The position rows have no process noise, w_z = w_z,prev = 0 ((6.10), (6.12)); the three
    variances are those of the flux linkage λ [Wb²], of the current error e_ι [A²] and of the
    force error e_F [(N m)²] per sample. For ERTSS\\e_ι and ERTSS\\e_F the variance of the removed
    state is set to zero ((6.41), (6.42)).
    """

    flux: float
    current_error: float
    force_error: float

    def __post_init__(self):
        for nm in ("flux", "current_error", "force_error"):
            v = getattr(self, nm)
            if not (isinstance(v, (int, float, np.floating)) and math.isfinite(float(v)) and float(v) >= 0.0):
                raise ParameterError(
                    f"Q (process noise covariance): the {nm} variance = {v!r} must be a finite number >= 0 "
                    "(a negative variance makes Q not positive semi-definite)"
                )
            object.__setattr__(self, nm, float(v))

    def matrix(self, estimator: str = "ertss") -> np.ndarray:
        Q = np.diag([0.0, 0.0, self.flux, self.current_error, self.force_error])
        if estimator == "ertss-no-ei":
            Q[3, 3] = 0.0
        elif estimator == "ertss-no-ef":
            Q[4, 4] = 0.0
        return Q

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.flux, self.current_error, self.force_error)

    @classmethod
    def from_sequence(cls, values) -> "ProcessNoise":
        v = list(values)
        if len(v) != 3:
            raise ParameterError("Q: give three variances (flux [Wb^2], current error [A^2], force error [(N m)^2])")
        return cls(*v)


def process_noise_matrix(Q, estimator: str) -> np.ndarray:
    """Q as a validated 5 × 5 matrix (a :class:`ProcessNoise`, three variances or a matrix)."""
    if isinstance(Q, ProcessNoise):
        return Q.matrix(estimator)
    arr = np.asarray(Q, dtype=float) if not isinstance(Q, (list, tuple)) or len(Q) != 3 else None
    if arr is None or arr.shape == (3,):
        return ProcessNoise.from_sequence(Q if arr is None else arr.tolist()).matrix(estimator)
    A = _psd_matrix("Q (process noise covariance)", Q, 5)
    if estimator == "ertss-no-ei":
        A[3, :] = A[:, 3] = 0.0
    elif estimator == "ertss-no-ef":
        A[4, :] = A[:, 4] = 0.0
    return A


# ============================================================================= estimation
@dataclass
class EstimationResult:
    """Estimates of one estimator on one record (SI units).

    Attributes
    ----------
    time : (n,) s
    position, position_std : (n,) m
        Estimated position z and its standard deviation.
    velocity, velocity_std : (n,) m/s
        Estimated velocity (z_k − z_{k−1})/T_s (average over [t_{k−1}, t_k], (6.11)).
    state, covariance : (n, 5), (n, 5, 5)
        x̂ and P of the estimator (smoothed on the motion intervals for the ERTSS variants).
    filtered_state, filtered_covariance : (n, 5), (n, 5, 5)
        The forward EKF estimates x̂_k|k, P_k|k.
    contact : (n,) int
    estimator : str
    intervals : list of (kind, k0, kf)
        Motion intervals (q = 2) of the record; ``smoothed_intervals`` the ranges smoothed.
    """

    time: np.ndarray
    position: np.ndarray
    position_std: np.ndarray
    velocity: np.ndarray
    velocity_std: np.ndarray
    state: np.ndarray
    covariance: np.ndarray
    filtered_state: np.ndarray
    filtered_covariance: np.ndarray
    contact: np.ndarray
    estimator: str
    model: object
    intervals: list
    smoothed_intervals: list
    reference_position: np.ndarray | None = None
    settings: dict = field(default_factory=dict)

    def nrmse(self) -> list[dict]:
        """NRMSE (6.52) of position and velocity per motion interval, if the record has positions."""
        if self.reference_position is None:
            raise ParameterError("nrmse: the record has no 'position' column to compare with")
        m = self.model
        zr = (self.reference_position - m.z_min) / m.travel
        Ts = float(self.time[1] - self.time[0])
        vr = np.zeros_like(zr)
        vr[1:] = np.diff(zr) / Ts
        from .kernels import nrmse as _nrmse

        out = []
        for kind, k0, kf in self.intervals:
            a, b = _nrmse(self.state, zr, vr, k0, kf, Ts)
            out.append({"operation": kind, "k0": k0, "kf": kf, "nrmse_position": float(a), "nrmse_velocity": float(b)})
        return out

    def contact_velocities(self) -> list[dict]:
        """Estimated contact velocity of each motion interval that ends on a stop.

        The velocity estimate of the first sample on the stop, (z_k − z_{k−1})/T_s of (6.11): the
        mean velocity over the sample period in which the armature reaches the stop, with its
        standard deviation. Intervals that run to the end of the record are left out.
        """
        out = []
        n = self.time.size
        for kind, k0, kf in self.intervals:
            k = int(kf) + 1
            if k >= n:
                continue
            out.append(
                {
                    "operation": kind,
                    "sample": k,
                    "time": float(self.time[k]),
                    "velocity": float(self.velocity[k]),
                    "velocity_std": float(self.velocity_std[k]),
                }
            )
        return out

    def to_csv(self, path) -> Path:
        path = Path(path)
        cols = [
            "time",
            "position",
            "position_std",
            "velocity",
            "velocity_std",
            "flux_linkage",
            "current_error",
            "force_error",
            "contact",
        ]
        lz = self.model.travel
        with path.open("w", newline="") as fh:
            fh.write(
                f"# estimator = {self.estimator}; units: time s, position m, velocity m/s, flux_linkage Wb, "
                f"current_error A, force_error N m (normalized e_F of (6.3), physical force = e_F / l_z with "
                f"l_z = {lz:g} m)\n"
            )
            w = csv.writer(fh)
            w.writerow(cols)
            for k in range(self.time.size):
                w.writerow(
                    [
                        repr(float(self.time[k])),
                        repr(float(self.position[k])),
                        repr(float(self.position_std[k])),
                        repr(float(self.velocity[k])),
                        repr(float(self.velocity_std[k])),
                        repr(float(self.state[k, 2])),
                        repr(float(self.state[k, 3])),
                        repr(float(self.state[k, 4])),
                        int(self.contact[k]),
                    ]
                )
        return path


#: Operation kinds of a motion, in the order of the per-operation process noise (``Q[kind]``).
OPERATION_KINDS = ("making", "breaking")


def operation_index(contact) -> np.ndarray:
    """Operation each sample belongs to, for a process noise per operation: 0 making, 1 breaking.

    A motion (maximal run of q = 2) is a *making* if it leaves the upper stop (q = 3 before it) and
    a *breaking* if it leaves the lower stop (a record that starts in motion: by the stop it lands
    on). An operation owns the samples from the one after the previous landing up to and including
    its own landing sample (the rest before the motion, in which e_F follows the normal force of
    the stop, and the motion itself); samples after the last landing belong to the last operation.
    A record without motion is all 0.
    """
    q = np.asarray(contact)
    n = q.size
    out = np.zeros(n, dtype=np.int64)
    starts, ends = motion_runs(q)
    lo = 0
    for s, e in zip(starts, ends):
        if s > 0:
            kind = 0 if q[s - 1] == 3 else 1
        else:
            kind = 0 if (e + 1 < n and q[e + 1] == 1) else 1
        land = min(e + 1, n - 1)
        out[lo : land + 1] = kind
        lo = land + 1
    if starts.size and lo < n:
        out[lo:] = out[lo - 1]
    return out


def process_noise_schedule(Q, estimator: str, contact) -> tuple[np.ndarray, np.ndarray]:
    """Process noise covariances and the per-sample selection for the compiled filter.

    ``Q`` is one covariance for the whole record (a :class:`ProcessNoise`, three variances or a
    5 × 5 matrix) or a dict ``{"making": Q_m, "breaking": Q_b}`` with one per operation kind
    (:func:`operation_index`). Returns ``(Qs, q_select)`` of shapes (n_q, 5, 5) and (n,).
    """
    n = np.asarray(contact).size
    if isinstance(Q, dict):
        bad = set(Q) - set(OPERATION_KINDS)
        missing = [k for k in OPERATION_KINDS if k not in Q]
        if bad or missing:
            raise ParameterError(
                f"Q: a per-operation process noise needs exactly the keys {list(OPERATION_KINDS)} "
                f"(got {sorted(map(str, Q))})"
            )
        Qs = np.array([process_noise_matrix(Q[k], estimator) for k in OPERATION_KINDS])
        return np.ascontiguousarray(Qs), operation_index(contact)
    return np.ascontiguousarray(process_noise_matrix(Q, estimator)[None]), np.zeros(n, dtype=np.int64)


def smoothing_intervals(contact, landing: str = "motion") -> np.ndarray:
    """Ranges [k0, k_f] smoothed by the ERTSS (Section 6.4.2): one per motion interval.

    ``landing = "reset"``: k_f is the last motion sample (q = 2), as the text of 6.4.2 reads;
    ``"motion"``: k_f is the landing sample (see :mod:`softlanding.estimation.kernels`). A record
    that ends in motion ends its last interval at the last sample.
    """
    q = np.asarray(contact)
    starts, ends = motion_runs(q)
    if landing == "motion":
        ends = np.minimum(ends + 1, q.size - 1)
    return np.array(list(zip(starts, ends)), dtype=np.int64).reshape(-1, 2)


def _landing_code(landing):
    from . import kernels as K

    if landing not in LANDING_CONVENTIONS:
        raise ParameterError(f"landing = {landing!r}: use 'motion' or 'reset'")
    return K.LANDING_MOTION if landing == "motion" else K.LANDING_RESET


def default_initial_state(model, record: Record, sigma_current: float):
    """Initial mean and covariance at sample 0: (6.51) generalized to either stop.

    Position from the contact state (z# = 1 on q = 3, 0 on q = 1), λ from inverting h# (6.2) at the
    first measured current (0 for a de-energized coil, as (6.51)), e_ι = 0, and e_F balancing the
    spring and magnetic forces at rest so that the initial acceleration is zero. P = 0 as in (6.51).
    """
    from scipy.optimize import brentq

    zs = 1.0 if record.contact[0] == 3 else 0.0
    i0 = float(record.current[0])
    lam = 0.0
    if abs(i0) > 3.0 * sigma_current:
        f = lambda l: float(model.current(zs, l)) - abs(i0)
        hi = model.lambda_sat * (1.0 - 1e-12)
        if f(hi) <= 0.0:
            raise SimulationError(
                f"record: the first current sample {i0:g} A exceeds what the model can carry below "
                "lambda_sat; check the units of the current column and the core constants"
            )
        lam = math.copysign(brentq(f, 0.0, hi, xtol=1e-15), i0)
    eF = -(model.k_sp * (model.z_sp - zs) - 0.5 * float(model.gap_reluctance_d1(zs)) * lam**2)
    return np.array([zs, zs, lam, 0.0, eF]), np.zeros((5, 5))


def estimate(
    record: Record,
    model,
    *,
    estimator: str = "ertss",
    Q=None,
    sigma_current: float = 2e-3,
    x0=None,
    P0=None,
    landing: str = "motion",
) -> EstimationResult:
    """Estimate position and velocity on ``record`` (Sections 6.2-6.3).

    Parameters
    ----------
    record : Record
        Checked with :meth:`~softlanding.records.Record.validate_for_estimation`: a contact
        column, a constant sample period T_s, a start at rest on a stop.
    model : EstimatorModel
        Reduced model parameters (Table 6.2).
    estimator : {"ekf", "ertss", "ertss-no-ei", "ertss-no-ef"}
        Forward filter only, or the smoother of the full model or of an ablated model (6.41)-(6.43).
    Q : ProcessNoise, three variances, (5, 5) array, or dict of them by operation
        Process noise covariance (6.20); must be positive semi-definite. A dict
        ``{"making": ..., "breaking": ...}`` gives each operation its own Q
        (:func:`operation_index`; the Monte Carlo study tunes them so).
    sigma_current : float
        Standard deviation σ_ι [A] of the current measurement; R_k of (6.50).
    x0, P0 : optional
        Initial mean (5,) and covariance (5, 5); default :func:`default_initial_state`.
    landing : {"motion", "reset"}
        Convention for the landing step (see :mod:`softlanding.estimation.kernels`).

    Raises
    ------
    RecordError
        If the record fails the checks above (one line naming the column, row and fix).
    SimulationError
        If the filter or the smoother diverges (non-finite state, flux at λ_sat); the message
        names the sample and its time.
    """
    from . import kernels as K

    if not isinstance(record, Record):
        raise ParameterError(
            "estimate: record must be a softlanding.records.Record (see softlanding.records.read_record)"
        )
    record.validate_for_estimation()
    contact = np.ascontiguousarray(record.contact, dtype=np.int64)
    if estimator not in ESTIMATORS:
        raise ParameterError(f"estimator = {estimator!r}: use one of {', '.join(ESTIMATORS)}")
    if Q is None:
        raise ParameterError(
            "estimate: Q (process noise covariance) is required, e.g. ProcessNoise(flux, current_error, force_error)"
        )
    Qs, q_select = process_noise_schedule(Q, estimator, contact)
    if not (isinstance(sigma_current, (int, float)) and math.isfinite(sigma_current) and sigma_current > 0):
        raise ParameterError(
            f"R (measurement noise covariance) must be positive definite: sigma_current = "
            f"{sigma_current!r} A must be a positive number"
        )
    lcode = _landing_code(landing)
    if x0 is None or P0 is None:
        dx0, dP0 = default_initial_state(model, record, sigma_current)
        x0 = dx0 if x0 is None else x0
        P0 = dP0 if P0 is None else P0
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (5,) or not np.all(np.isfinite(x0)):
        raise ParameterError("x0 (initial state) must be 5 finite numbers (z#, z#_prev, lambda, e_iota, e_F)")
    P0 = _psd_matrix("P0 (initial state covariance)", P0, 5)
    Ts = record.sample_period
    p = model.pack(Ts)
    n = record.n_samples
    xf = np.empty((n, 5))
    xp = np.empty((n, 5))
    xs = np.empty((n, 5))
    Pf = np.empty((n, 5, 5))
    Pp = np.empty((n, 5, 5))
    Fs = np.empty((n, 5, 5))
    Ps = np.empty((n, 5, 5))
    intervals = smoothing_intervals(contact, landing)
    smoothed = _SMOOTHED[estimator]
    st, k, stage = K.run_one_scheduled(
        _VARIANT[estimator],
        smoothed,
        lcode,
        p,
        Qs,
        q_select,
        sigma_current**2,
        record.voltage,
        record.current,
        contact,
        x0,
        np.ascontiguousarray(P0),
        intervals,
        xf,
        Pf,
        xp,
        Pp,
        Fs,
        xs,
        Ps,
        K.store_mask(n, intervals, True),
    )
    if st != K.STATUS_OK:
        where = "forward filter" if stage == 0 else "backward smoother"
        kk = max(int(k), 0)
        raise SimulationError(
            f"estimate ({estimator}): the {where} diverged at sample {kk} (t = {record.time[kk]:.9g} s): "
            f"{_STATUS_TEXT.get(int(st), 'invalid state')}; check the model parameters, the units of the record and Q"
        )
    X = xs if smoothed else xf
    P = Ps if smoothed else Pf
    lz = model.travel
    var_z = np.clip(P[:, 0, 0], 0.0, None)
    var_v = np.clip(P[:, 0, 0] + P[:, 1, 1] - 2.0 * P[:, 0, 1], 0.0, None)
    return EstimationResult(
        time=record.time.copy(),
        position=model.z_min + lz * X[:, 0],
        position_std=lz * np.sqrt(var_z),
        velocity=lz * (X[:, 0] - X[:, 1]) / Ts,
        velocity_std=lz * np.sqrt(var_v) / Ts,
        state=X.copy(),
        covariance=P.copy(),
        filtered_state=xf,
        filtered_covariance=Pf,
        contact=contact.copy(),
        estimator=estimator,
        model=model,
        intervals=record.motion_intervals(),
        smoothed_intervals=[tuple(map(int, r)) for r in intervals] if smoothed else [],
        reference_position=None if record.position is None else record.position.copy(),
        settings={
            "Q": (Qs[0].tolist() if Qs.shape[0] == 1 else {k: Qs[j].tolist() for j, k in enumerate(OPERATION_KINDS)}),
            "sigma_current": sigma_current,
            "landing": landing,
            "sample_period": Ts,
        },
    )
