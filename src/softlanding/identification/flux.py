"""Flux-linkage estimation from the coil voltage and current (the role of the thesis' reference [31]).

λ(t) = λ(t0) + ∫ (v − R ι) dt, from the circuit equation (2.1) with λ = N φ (2.62). Three
quantities are not in the integral and are estimated from the record itself:

1. **Resistance and current-probe offset** from the steady intervals: at the end of every plateau of
   the applied voltage λ̇ ≈ 0, so v = R (ι_meas − ι_0) (2.86); a least-squares line through all
   steady samples (both polarities and the zero-voltage plateaus) gives R and ι_0.
2. **Drift**: a residual error of R or ι_0 makes the integral drift linearly, and the integrated probe
   noise and the sampling of the voltage steps add a random walk. In a periodic record the flux at
   the same phase of consecutive periods is the same *known state* (the first occurrence of each
   state in an amplitude block is skipped: it follows the demagnetized or a different previous
   state). The drift is a continuous correction, linear within each amplitude block, fitted by least
   squares to those equalities (:func:`_fit_correction`), so an error made in one block (say, at
   9 V) is not carried into the others (the small 1 V loop would lose several per cent to it).
3. **Offset — the remanence question**: with a hysteretic core the flux at zero current is the
   (unknown) remanence, so λ(t0) cannot be read from v and ι alone. With a bipolar protocol the
   symmetry of the loop, λ(+V plateau) = −λ(−V plateau) and the same for the zero plateaus after
   them, fixes it in every block (``reference="symmetric"``); otherwise the record must start from a
   known state, e.g. a demagnetized core, λ(t0) = λ0 (``reference="start"``). ``"auto"`` picks
   symmetric when both polarities are present.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import IdentificationError
from ..records import Record


@dataclass
class FluxEstimate:
    """Estimated flux linkage λ [Wb] (φ = λ/N if N is known) with the estimated R [Ω], ι_0 [A],
    mean drift rate [V], offset [Wb] and the remanence λ_r [Wb] per amplitude. The drift correction
    c(t) that was subtracted is ``correction_values`` [Wb] at ``correction_knots`` [s], linear between
    them; ``correction_kind`` is "per block", "linear" or "constant" (see :func:`_fit_correction`)."""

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
    correction_kind: str = ""
    correction_knots: np.ndarray | None = None
    correction_values: np.ndarray | None = None
    n_known_states: int = 0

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
        return {
            "resistance": self.resistance,
            "resistance_std": self.resistance_std,
            "current_offset": self.current_offset,
            "drift_rate": self.drift_rate,
            "offset": self.offset,
            "reference": self.reference,
            "remanence": self.remanence,
            "n_steady_samples": self.n_steady_samples,
            "n_known_states": self.n_known_states,
            "correction_kind": self.correction_kind,
            "correction_knots_s": None if self.correction_knots is None else self.correction_knots.tolist(),
            "correction_values_Wb": None if self.correction_values is None else self.correction_values.tolist(),
        }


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


class _Correction:
    """Continuous piecewise-linear drift correction c(t) [Wb] through ``values`` at ``knots`` [s]."""

    def __init__(self, knots, values, kind):
        self.knots = np.asarray(knots, float)
        self.values = np.asarray(values, float)
        self.kind = kind

    def __call__(self, t):
        return np.interp(t, self.knots, self.values)


_ZERO_AFTER = 10**6  # state code of a zero-voltage plateau, signed by the polarity before it


def _blocks_and_states(key):
    """Amplitude block of every plateau (a new block starts where the non-zero |level| changes; zero
    plateaus belong to the block they are in) and its state label: the level code, or ±_ZERO_AFTER for a
    zero plateau after a positive/negative one (None before any non-zero plateau)."""
    block = np.zeros(key.size, int)
    label = []
    b, amp, last = 0, None, 0
    for j, kk in enumerate(key):
        if kk != 0:
            if amp is not None and abs(kk) != amp:
                b += 1
            amp, last = abs(int(kk)), int(np.sign(kk))
            label.append(int(kk))
        else:
            label.append(last * _ZERO_AFTER if last else None)
        block[j] = b
    return block, label


def _block_knots(t, segs, block):
    """Knots of the correction: the record's start, the start of each amplitude block, its end."""
    starts = [t[segs[j][0]] for j in range(1, len(segs)) if block[j] != block[j - 1]]
    return np.array([t[0], *starts, t[-1]], float)


def _hat_rows(times, knots):
    """Rows of the linear-interpolation basis on ``knots`` at ``times``."""
    eye = np.eye(knots.size)
    return np.column_stack([np.interp(times, knots, eye[k]) for k in range(knots.size)])


def _fit_correction(t, tmid, vals, block, label, knots, ref, lambda0):
    """Least-squares drift correction from the known states (module docstring, items 2-3).

    Equations: *periodicity* — the same state (same block and label, the first occurrence skipped) has
    the same flux: c(t₂) − c(t₁) = λ_raw(t₂) − λ_raw(t₁); *symmetry* (``ref="symmetric"``) — the
    n-th +V and −V plateau ends of a block, and the zero plateaus after them, have opposite fluxes:
    c(t₊) + c(t₋) = λ_raw(t₊) + λ_raw(t₋); *start* (``ref="start"``) — c(t₀) = −λ0.

    The correction is continuous and linear within each amplitude block (knots at the block
    boundaries), so a drift accumulated in one block does not leak into another. If a block has no
    periodicity pair (e.g. two periods per amplitude), one straight line over the record is fitted
    instead, and a constant if the record has no periodicity pair at all. Returns the correction and
    the number of equations used.
    """
    occ = {}
    for j, lab in enumerate(label):
        if lab is not None:
            occ.setdefault((int(block[j]), lab), []).append(j)
    periodic = []
    for js in occ.values():
        periodic += list(zip(js[1:-1], js[2:]))
    symmetric = []
    if ref == "symmetric":
        for (b, lab), js in occ.items():
            if lab > 0 and (b, -lab) in occ:
                pos, neg = js[1:], occ[(b, -lab)][1:]
                symmetric += list(zip(pos, neg))
        if not symmetric:
            raise IdentificationError(
                "reference = 'symmetric': each polarity must occur at least twice per level "
                "(use 'start' for a record from a known state)"
            )
    blocks_with_pairs = {int(block[j1]) for j1, _ in periodic}
    if blocks_with_pairs == set(range(int(block.max()) + 1)):
        candidates = [knots, np.array([t[0], t[-1]])]
    elif periodic:
        candidates = [np.array([t[0], t[-1]])]
    else:
        candidates = []
    per = np.array(periodic, int).reshape(-1, 2)
    sym = np.array(symmetric, int).reshape(-1, 2)

    def basis(times, kn):
        """Rows of the correction's basis at ``times``: hat functions on ``kn``, or a constant."""
        return np.ones((np.size(times), 1)) if kn is None else _hat_rows(times, kn)

    for kn in candidates + [None]:
        # equations: periodicity (not for the constant), symmetry, start; one row per equation
        per_kn = per if kn is not None else per[:0]
        blocks_A = [
            basis(tmid[per_kn[:, 1]], kn) - basis(tmid[per_kn[:, 0]], kn),
            basis(tmid[sym[:, 0]], kn) + basis(tmid[sym[:, 1]], kn),
        ]
        blocks_b = [vals[per_kn[:, 1]] - vals[per_kn[:, 0]], vals[sym[:, 0]] + vals[sym[:, 1]]]
        if ref == "start":
            blocks_A.append(basis(t[:1], kn))
            blocks_b.append(np.array([-lambda0]))
        A, rhs = np.vstack(blocks_A), np.concatenate(blocks_b)
        if np.linalg.matrix_rank(A) < A.shape[1]:
            continue
        sol = np.linalg.lstsq(A, rhs, rcond=None)[0]
        if kn is None:
            return _Correction([t[0], t[-1]], [sol[0], sol[0]], "constant"), rhs.size
        return _Correction(kn, sol, "per block" if kn.size > 2 else "linear"), rhs.size
    raise IdentificationError("the known states of the record do not fix the flux offset")  # pragma: no cover


def estimate_flux(
    record: Record,
    *,
    N: float | None = None,
    reference: str = "auto",
    lambda0: float = 0.0,
    steady_fraction: float = 0.2,
    resistance: float | None = None,
) -> FluxEstimate:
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
        raise IdentificationError(
            "the record has no steps of the applied voltage: flux estimation needs steady "
            "intervals of at least two voltage levels (the Section 2.5.2 pulse protocol)"
        )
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
        raise IdentificationError(
            f"the steady intervals give a non-positive resistance R = {R:g} Ohm; check the "
            "current's sign convention and the voltage channel"
        )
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
    has_both = any(kk > 0 and (-kk) in key for kk in key)
    ref = reference if reference != "auto" else ("symmetric" if has_both else "start")
    if ref == "symmetric" and not has_both:
        raise IdentificationError("reference = 'symmetric' needs plateaus of both polarities (a bipolar protocol)")
    block, label = _blocks_and_states(key)
    knots = _block_knots(t, segs, block)
    correction, n_eq = _fit_correction(t, tmid, vals, block, label, knots, ref, lambda0)
    lam = lam - correction(t)
    vals = vals - correction(tmid)
    drift = float((correction(t[-1:])[0] - correction(t[:1])[0]) / (t[-1] - t[0])) if t[-1] > t[0] else 0.0
    offset = float(correction(t[:1])[0])
    # remanence: zero-voltage plateau right after a positive plateau, per level
    rem = {}
    for j in range(1, len(ends)):
        if key[j] == 0 and key[j - 1] > 0:
            rem.setdefault(f"{levels[j - 1]:.3g} V", []).append(float(vals[j]))
    rem = {k: float(np.mean(v_[1:] if len(v_) > 1 else v_)) for k, v_ in rem.items()}
    est = FluxEstimate(
        time=t,
        flux_linkage=lam,
        flux_linkage_rate=rate,
        resistance=R,
        resistance_std=R_std,
        current_offset=float(i0),
        drift_rate=drift,
        offset=offset,
        reference=ref,
        remanence=rem,
        N=N,
        n_steady_samples=int(steady.sum()),
        correction_kind=correction.kind,
        correction_knots=correction.knots,
        correction_values=correction.values,
        n_known_states=n_eq,
    )
    est._current = ic
    return est


def flux_estimation_error(estimate: FluxEstimate, record: Record) -> dict:
    """Errors of the estimate against the noise-free flux of a synthetic record.

    ``rms_relative`` and ``max_relative``: λ_est − Nφ_true relative to max |Nφ_true| over the record;
    ``per_block_rms_relative``: the RMS error of each amplitude block relative to that block's own
    max |Nφ_true| (the small loops are where an estimator error shows), and its worst; the relative
    resistance error and the current-offset error [A].
    """
    if "flux" not in record.truth:
        raise IdentificationError("the record has no true flux (only synthetic records do)")
    N = estimate.N if estimate.N is not None else 1.0
    lam_true = N * record.truth["flux"]
    e = estimate.flux_linkage - lam_true
    scale = float(np.abs(lam_true).max())
    out = {"rms_relative": float(np.sqrt(np.mean(e * e)) / scale), "max_relative": float(np.abs(e).max() / scale)}
    per = []
    for t0, t1, _amp in record.truth.get("blocks", ()):
        sel = (record.time >= t0) & (record.time < t1)
        if sel.any():
            per.append(float(np.sqrt(np.mean(e[sel] ** 2)) / np.abs(lam_true[sel]).max()))
    if per:
        out["per_block_rms_relative"] = per
        out["worst_block_rms_relative"] = max(per)
    if "R" in record.truth:
        out["resistance_relative"] = float(estimate.resistance / record.truth["R"] - 1.0)
    if "noise" in record.truth:
        out["current_offset_error"] = float(estimate.current_offset - record.truth["noise"]["current_offset"])
    return out
