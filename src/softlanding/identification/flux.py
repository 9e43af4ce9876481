"""Flux-linkage estimation from the coil voltage and current (the role of the thesis' reference [31]).

λ(t) = λ(t0) + ∫ (v − R ι) dt, from the circuit equation (2.1) with λ = N φ (2.62). Three
quantities are not in the integral and are estimated from the record itself:

1. **Resistance and current-probe offset** from the steady intervals: at the end of every plateau of
   the applied voltage λ̇ ≈ 0, so v = R (ι_meas − ι_0) (2.86); a least-squares line through all
   steady samples (both polarities and the zero-voltage plateaus) gives R and ι_0.
2. **Drift**: a residual error of R or ι_0 makes the integral drift linearly. In a periodic record
   the flux at the same phase of consecutive periods is the same *known state*; the drift rate is
   fitted to those equalities (the first occurrence of each level is skipped: it follows the
   demagnetized or a different previous state).
3. **Offset — the remanence question**: with a hysteretic core the flux at zero current is the
   (unknown) remanence, so λ(t0) cannot be read from v and ι alone. With a bipolar protocol the
   symmetry of the loop, λ(+V plateau) = −λ(−V plateau), fixes it (``reference="symmetric"``);
   otherwise the record must start from a known state, e.g. a demagnetized core, λ(t0) = λ0
   (``reference="start"``). ``"auto"`` picks symmetric when both polarities are present.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import IdentificationError
from .records import Record


@dataclass
class FluxEstimate:
    """Estimated flux linkage λ [Wb] (φ = λ/N if N is known) with the estimated R [Ω], ι_0 [A],
    drift rate [V], offset [Wb] and the remanence λ_r [Wb] per amplitude."""

    time: np.ndarray
    flux_linkage: np.ndarray
    flux_linkage_rate: np.ndarray
    resistance: float
    resistance_std: float
    current_offset: float
    drift_rate: float
    offset: float
    reference: str
    remanence: dict = field(default_factory=dict)
    N: float | None = None
    n_steady_samples: int = 0

    @property
    def flux(self):
        if self.N is None:
            raise IdentificationError("the number of turns N is needed to turn λ into φ = λ/N")
        return self.flux_linkage / self.N

    @property
    def flux_rate(self):
        return self.flux_linkage_rate / self.N

    @property
    def current(self):
        """Offset-corrected current ι_meas − ι_0 [A]."""
        return self._current

    def as_dict(self):
        return {"resistance": self.resistance, "resistance_std": self.resistance_std,
                "current_offset": self.current_offset, "drift_rate": self.drift_rate, "offset": self.offset,
                "reference": self.reference, "remanence": self.remanence, "n_steady_samples": self.n_steady_samples}


def plateaus(voltage: np.ndarray, *, step_fraction: float = 0.2, min_length: int = 20):
    """Intervals [start, stop) of a piecewise-constant applied voltage, split at jumps larger than
    ``step_fraction`` of the smallest non-zero level spacing (robust to probe noise)."""
    v = np.asarray(voltage, float)
    span = np.abs(v).max()
    if span == 0:
        return [(0, v.size, 0.0)]
    noise = 1.4826 * np.median(np.abs(np.diff(v))) / np.sqrt(2.0) + 1e-12
    thr = max(10.0 * noise, 0.05 * span)
    cuts = np.flatnonzero(np.abs(np.diff(v)) > thr) + 1
    edges = np.concatenate([[0], cuts, [v.size]])
    out = []
    for a, b in zip(edges[:-1], edges[1:]):
        if b - a >= min_length:
            out.append((int(a), int(b), float(np.median(v[a:b]))))
    return out


def estimate_flux(record: Record, *, N: float | None = None, reference: str = "auto", lambda0: float = 0.0,
                  steady_fraction: float = 0.2, resistance: float | None = None) -> FluxEstimate:
    """Estimate λ(t) from a record (see the module docstring).

    Parameters
    ----------
    record : Record
    N : float, optional
        Number of turns, to report φ = λ/N.
    reference : {"auto", "symmetric", "start"}
        How the offset is fixed (remanence question).
    lambda0 : float
        λ(t0) [Wb] for ``reference="start"`` (0: demagnetized core).
    steady_fraction : float
        Fraction of each plateau, at its end, taken as steady (λ̇ ≈ 0).
    resistance : float, optional
        Known R [Ω]; if given, only ι_0 is estimated.
    """
    if reference not in ("auto", "symmetric", "start"):
        raise IdentificationError(f"reference = {reference!r}; use 'auto', 'symmetric' or 'start'")
    t, v, i = record.time, record.voltage, record.current
    segs = plateaus(v)
    if len(segs) < 2:
        raise IdentificationError("the record has no steps of the applied voltage: flux estimation needs steady "
                                  "intervals of at least two voltage levels (the Section 2.5.2 pulse protocol)")
    steady = np.zeros(t.size, bool)
    ends = []
    for a, b, lvl in segs:
        k0 = b - max(3, int(steady_fraction * (b - a)))
        steady[k0:b] = True
        ends.append((k0, b, lvl))
    vs, is_ = v[steady], i[steady]
    if np.ptp(is_) <= 0:
        raise IdentificationError("the current does not change between the steady intervals; cannot estimate R")
    if resistance is None:
        A = np.column_stack([is_, np.ones_like(is_)])
        coef, res, *_ = np.linalg.lstsq(A, vs, rcond=None)
        R, c = float(coef[0]), float(coef[1])
        dof = max(vs.size - 2, 1)
        s2 = float(np.sum((vs - A @ coef) ** 2)) / dof
        cov = s2 * np.linalg.inv(A.T @ A)
        R_std = float(np.sqrt(cov[0, 0]))
    else:
        R = float(resistance)
        c = float(np.mean(vs - R * is_))
        R_std = 0.0
    if not (R > 0):
        raise IdentificationError(f"the steady intervals give a non-positive resistance R = {R:g} Ohm; check the "
                                  "current's sign convention and the voltage channel")
    i0 = -c / R
    ic = i - i0
    rate = v - R * ic
    dt = np.diff(t)
    lam = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * dt)])

    # known states: plateau-end values, grouped by level
    levels = np.array([e[2] for e in ends])
    span = np.abs(levels).max()
    key = np.round(levels / (0.02 * span)).astype(int)
    vals = np.array([np.mean(lam[a:b]) for a, b, _ in ends])
    tmid = np.array([np.mean(t[a:b]) for a, b, _ in ends])
    rows, rhs = [], []
    for kk in np.unique(key):
        if kk == 0:
            continue
        occ = np.flatnonzero(key == kk)
        for a_, b_ in zip(occ[1:-1], occ[2:]):
            # consecutive occurrences with no plateau of larger magnitude in between (same block)
            between = key[a_ + 1:b_]
            if between.size and np.abs(between).max() > abs(kk):
                continue
            rows.append(tmid[b_] - tmid[a_])
            rhs.append(vals[b_] - vals[a_])
    drift = float(np.dot(rows, rhs) / np.dot(rows, rows)) if rows else 0.0
    lam = lam - drift * (t - t[0])
    vals = vals - drift * (tmid - t[0])
    has_both = any(kk > 0 and (-kk) in key for kk in key)
    ref = reference if reference != "auto" else ("symmetric" if has_both else "start")
    if ref == "symmetric":
        if not has_both:
            raise IdentificationError("reference = 'symmetric' needs plateaus of both polarities (a bipolar protocol)")
        pairs = []
        for kk in np.unique(key):
            if kk <= 0 or (-kk) not in key:
                continue
            pos = vals[np.flatnonzero(key == kk)[1:]]
            neg = vals[np.flatnonzero(key == -kk)[1:]]
            m = min(pos.size, neg.size)
            if m:
                pairs.append(0.5 * (pos[:m] + neg[:m]))
        if not pairs:
            raise IdentificationError("reference = 'symmetric': each polarity must occur at least twice per level")
        offset = float(np.mean(np.concatenate(pairs)))
    else:
        offset = float(lam[0] - lambda0)
    lam = lam - offset
    vals = vals - offset
    # remanence: zero-voltage plateau right after a positive plateau, per level
    rem = {}
    for j in range(1, len(ends)):
        if key[j] == 0 and key[j - 1] > 0:
            rem.setdefault(f"{levels[j - 1]:.3g} V", []).append(float(vals[j]))
    rem = {k: float(np.mean(v_[1:] if len(v_) > 1 else v_)) for k, v_ in rem.items()}
    est = FluxEstimate(time=t, flux_linkage=lam, flux_linkage_rate=rate, resistance=R, resistance_std=R_std,
                       current_offset=float(i0), drift_rate=drift, offset=offset, reference=ref, remanence=rem,
                       N=N, n_steady_samples=int(steady.sum()))
    est._current = ic
    return est


def flux_estimation_error(estimate: FluxEstimate, record: Record) -> dict:
    """Errors of the estimate against the noise-free flux of a synthetic record: RMS and max of
    λ_est − Nφ_true relative to max |Nφ_true|, and the resistance error."""
    if "flux" not in record.truth:
        raise IdentificationError("the record has no true flux (only synthetic records do)")
    N = estimate.N if estimate.N is not None else 1.0
    lam_true = N * record.truth["flux"]
    e = estimate.flux_linkage - lam_true
    scale = float(np.abs(lam_true).max())
    out = {"rms_relative": float(np.sqrt(np.mean(e * e)) / scale), "max_relative": float(np.abs(e).max() / scale)}
    if "R" in record.truth:
        out["resistance_relative"] = float(estimate.resistance / record.truth["R"] - 1.0)
    if "noise" in record.truth:
        out["current_offset_error"] = float(estimate.current_offset - record.truth["noise"]["current_offset"])
    return out
