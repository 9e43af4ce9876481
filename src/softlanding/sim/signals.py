"""Input signals for the simulator: coil voltage [V] or coil current [A] against time [s].

Every signal is reduced to a table of knots (``times``, ``values``) with an interpolation rule,
which is what the compiled integrator consumes: it never integrates across a knot, so steps and
kinks are resolved exactly.

* :func:`constant` — one value for all t.
* :func:`piecewise_constant` — zero-order hold: ``values[k]`` on ``[times[k], times[k+1])``.
* :func:`piecewise_linear` — linear interpolation between knots, held constant outside.
* :func:`sampled` — an array sampled at a fixed period, held (ZOH, as a DAC/AWG would) or linear.
* :func:`from_callable` — a Python function of time, sampled on a fine grid (default 1 µs) and
  linearly interpolated; the sampling period is part of the result and documented.
* :func:`pulses` — rectangular pulse trains, e.g. the four-pulse test of Section 2.5.3.
* :func:`read_signal_csv` — a CSV file with columns ``time`` and ``voltage`` or ``current``.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence, cast

import numpy as np

from ..errors import SignalError

PREVIOUS = "previous"
LINEAR = "linear"
#: Shortest interval between two knots [s]. Shorter intervals are below any physical time scale
#: of these devices and make a linear ramp's slope overflow (Δu / 1e-308 s = inf).
MIN_KNOT_SPACING = 1e-15


@dataclass(frozen=True)
class Signal:
    """A piecewise-constant or piecewise-linear signal defined by knots.

    Attributes
    ----------
    times : numpy.ndarray
        Knot times [s], strictly increasing.
    values : numpy.ndarray
        Values at the knots, in V (voltage) or A (current).
    interpolation : str
        ``"previous"`` (zero-order hold) or ``"linear"``. Outside the knots the first/last value is
        held.
    quantity : str
        ``"voltage"``, ``"current"`` or ``""`` (not yet bound to an input).
    """

    times: np.ndarray
    values: np.ndarray
    interpolation: str = PREVIOUS
    quantity: str = ""
    description: str = field(default="", compare=False)

    def __post_init__(self):
        t = np.ascontiguousarray(np.asarray(self.times, dtype=float).ravel())
        v = np.ascontiguousarray(np.asarray(self.values, dtype=float).ravel())
        if t.size == 0:
            raise SignalError("signal: needs at least one knot (time, value)")
        if t.size != v.size:
            raise SignalError(f"signal: {t.size} times but {v.size} values; give one value per time")
        bad = np.flatnonzero(~np.isfinite(t))
        if bad.size:
            raise SignalError(
                f"signal: time at row {bad[0]} is not finite ({t[bad[0]]}); every time must be a number in s"
            )
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise SignalError(
                f"signal: value at row {bad[0]} (t = {t[bad[0]]:g} s) is not finite ({v[bad[0]]}); remove or fill it"
            )
        if t.size > 1:
            d = np.diff(t)
            bad = np.flatnonzero(d <= 0)
            if bad.size:
                j = bad[0] + 1
                raise SignalError(
                    f"signal: time must increase strictly, but row {j} has t = {t[j]:g} s after t = {t[j - 1]:g} s; sort or deduplicate the rows"
                )
            bad = np.flatnonzero(d < MIN_KNOT_SPACING)
            if bad.size:
                j = bad[0] + 1
                raise SignalError(
                    f"signal: rows {j - 1} and {j} are only {d[j - 1]:.3g} s apart (t = {t[j]:.17g} s); knots "
                    f"must be at least {MIN_KNOT_SPACING:g} s apart: merge them into one step"
                )
        if self.interpolation not in (PREVIOUS, LINEAR):
            raise SignalError(f"signal: interpolation must be 'previous' or 'linear', got {self.interpolation!r}")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "values", v)

    def __call__(self, t):
        """Evaluate the signal at time(s) ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        if self.interpolation == LINEAR:
            return np.interp(t, self.times, self.values)
        idx = np.searchsorted(self.times, t, side="right") - 1
        idx = np.clip(idx, 0, self.values.size - 1)
        return self.values[idx]

    @property
    def interp_code(self) -> int:
        return 0 if self.interpolation == PREVIOUS else 1

    def shifted(self, dt: float) -> "Signal":
        """The same signal delayed by ``dt`` seconds."""
        return Signal(self.times + dt, self.values, self.interpolation, self.quantity, self.description)

    def scaled(self, factor: float) -> "Signal":
        return Signal(self.times, self.values * factor, self.interpolation, self.quantity, self.description)

    def as_quantity(self, quantity: str) -> "Signal":
        return Signal(self.times, self.values, self.interpolation, quantity, self.description)

    def minmax(self):
        return float(self.values.min()), float(self.values.max())


def constant(value: float, quantity: str = "") -> Signal:
    """A constant signal (V or A)."""
    return Signal(np.array([0.0]), np.array([float(value)]), PREVIOUS, quantity, f"constant {value:g}")


def piecewise_constant(times: Sequence[float], values: Sequence[float], quantity: str = "") -> Signal:
    """Zero-order hold table: ``values[k]`` on ``[times[k], times[k+1])``."""
    return Signal(np.asarray(times, float), np.asarray(values, float), PREVIOUS, quantity, "piecewise constant")


def piecewise_linear(times: Sequence[float], values: Sequence[float], quantity: str = "") -> Signal:
    """Linear interpolation between the knots (held constant outside)."""
    return Signal(np.asarray(times, float), np.asarray(values, float), LINEAR, quantity, "piecewise linear")


def sampled(
    values: Sequence[float], sample_period: float, t0: float = 0.0, hold: bool = True, quantity: str = ""
) -> Signal:
    """An array sampled every ``sample_period`` seconds from ``t0``; held (ZOH) or linear."""
    if not (sample_period > 0 and math.isfinite(sample_period)):
        raise SignalError(f"sample_period = {sample_period!r} s must be a positive number")
    v = np.asarray(values, float)
    t = t0 + sample_period * np.arange(v.size)
    return Signal(t, v, PREVIOUS if hold else LINEAR, quantity, f"sampled every {sample_period:g} s")


def from_callable(
    func: Callable[[float], float], t_end: float, sample_period: float = 1e-6, t0: float = 0.0, quantity: str = ""
) -> Signal:
    """Sample ``func(t)`` on [t0, t_end] every ``sample_period`` s and interpolate linearly.

    The compiled integrator cannot call Python, so a callable is tabulated; with the default
    1 µs period the interpolation error of a smooth signal with 1 ms features is ~1e-7 relative.
    Use :func:`piecewise_constant`/:func:`piecewise_linear` for exact steps and ramps.
    """
    if not callable(func):
        raise SignalError("from_callable: func must be callable as func(t) -> value")
    if not (t_end > t0):
        raise SignalError(f"from_callable: t_end = {t_end!r} s must be later than t0 = {t0!r} s")
    n = int(math.ceil((t_end - t0) / sample_period)) + 1
    if n > 50_000_000:
        raise SignalError(f"from_callable: {n} samples; raise sample_period")
    t = np.linspace(t0, t0 + (n - 1) * sample_period, n)
    try:
        v = np.array([float(func(float(tt))) for tt in t])
    except Exception as exc:  # noqa: BLE001 - report the user's function failure plainly
        raise SignalError(f"from_callable: func(t) failed: {exc}") from exc
    return Signal(t, v, LINEAR, quantity, f"callable sampled every {sample_period:g} s")


def pulses(
    levels: Sequence[float],
    durations: Sequence[float],
    base: float = 0.0,
    gaps: Sequence[float] | float = 0.0,
    t0: float = 0.0,
    quantity: str = "",
) -> Signal:
    """Rectangular pulses: level ``levels[k]`` for ``durations[k]`` s, separated by ``gaps`` at ``base``."""
    levels = list(levels)
    durations = list(durations)
    if len(levels) != len(durations):
        raise SignalError("pulses: give one duration per level")
    gap_values = [float(cast(float, gaps))] * len(levels) if np.isscalar(gaps) else cast(Sequence[float], gaps)
    t = t0
    times, values = [], []
    for lv, d, g in zip(levels, durations, gap_values):
        if d <= 0:
            raise SignalError(f"pulses: duration {d!r} s must be positive")
        if g < 0:
            raise SignalError(f"pulses: gap {g!r} s must be non-negative")
        if g > 0:
            times.append(t)
            values.append(base)
            t += g
        times.append(t)
        values.append(lv)
        t += d
    times.append(t)
    values.append(base)
    return Signal(np.array(times), np.array(values), PREVIOUS, quantity, "pulses")


def read_signal_csv(path: str | Path, interpolation: str = LINEAR, quantity: str | None = None) -> Signal:
    """Read a signal CSV with a header ``time`` plus ``voltage`` or ``current`` (SI: s, V, A).

    Units may be given in the header as ``time [s]``, ``voltage [V]``, ``current [A]`` (also
    ``ms``, ``us``/``µs``, ``mV``, ``mA`` are converted). Lines starting with ``#`` are comments.
    The quantity of the returned signal is taken from the column name. ``interpolation`` is
    ``"linear"`` (default, as an arbitrary waveform generator interpolates) or ``"previous"``.
    A file with both ``voltage`` and ``current`` columns (as exported by the trajectory tools)
    needs ``quantity`` to say which one to read.
    """
    path = Path(path)
    if not path.exists():
        raise SignalError(f"{path}: no such signal file")
    try:
        # utf-8-sig: a spreadsheet's byte-order mark is not part of the first column's name
        with path.open(newline="", encoding="utf-8-sig") as fh:
            # (line number in the file, fields): comments and blank lines are skipped but counted
            numbered = [(fh_line, r) for fh_line, r in _numbered_rows(fh)]
    except UnicodeDecodeError as exc:
        raise SignalError(
            f"{path}: not a text file (byte {exc.start} is not UTF-8); save the signal as CSV text"
        ) from None
    rows = [r for _, r in numbered]
    lines = [n for n, _ in numbered]
    if not rows:
        raise SignalError(f"{path}: empty file; expected a header 'time,voltage' or 'time,current'")
    header = [h.strip().lower() for h in rows[0]]
    names, scales = [], []
    for h in header:
        name, unit = h, ""
        if "[" in h and h.endswith("]"):
            name, unit = h[: h.index("[")].strip(), h[h.index("[") + 1 : -1].strip()
        names.append(name)
        scales.append(unit)
    if "time" not in names:
        raise SignalError(f"{path}: header {rows[0]} has no 'time' column; expected 'time,voltage' or 'time,current'")
    qty_cols = [n for n in names if n in ("voltage", "current")]
    if quantity is not None:
        if quantity not in qty_cols:
            raise SignalError(f"{path}: header {rows[0]} has no '{quantity}' column")
        qty = quantity
    elif len(qty_cols) == 1:
        qty = qty_cols[0]
    elif not qty_cols:
        raise SignalError(f"{path}: header {rows[0]} needs a 'voltage' or a 'current' column besides 'time'")
    else:
        raise SignalError(f"{path}: header {rows[0]} has both 'voltage' and 'current'; say which one is the input")
    it, iv = names.index("time"), names.index(qty)
    unit_scale = {"": 1.0, "s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "v": 1.0, "mv": 1e-3, "a": 1.0, "ma": 1e-3}
    for col, unit in ((it, scales[it]), (iv, scales[iv])):
        if unit not in unit_scale:
            raise SignalError(f"{path}: unknown unit [{unit}] in column '{names[col]}'; use s, ms, us, V, mV, A or mA")
    ts, vs = [], []
    for j, r in zip(lines[1:], rows[1:]):
        if len(r) != len(names):
            raise SignalError(
                f"{path}: line {j} has {len(r)} fields, the header has {len(names)}; give one value per column"
            )
        try:
            ts.append(float(r[it]) * unit_scale[scales[it]])
            vs.append(float(r[iv]) * unit_scale[scales[iv]])
        except ValueError:
            raise SignalError(f"{path}: line {j}: '{r[it]}', '{r[iv]}' are not numbers") from None
    if not ts:
        raise SignalError(f"{path}: no data rows after the header")
    t = np.array(ts)
    v = np.array(vs)
    data_lines = lines[1:]
    for arr, nm in ((t, "time"), (v, qty)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise SignalError(
                f"{path}: line {data_lines[bad[0]]}: {nm} is not finite ({arr[bad[0]]}); remove or fill it"
            )
    if t.size > 1:
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            j = bad[0] + 1
            raise SignalError(
                f"{path}: line {data_lines[j]}: time {t[j]:g} s does not increase (previous {t[j - 1]:g} s); time must "
                "increase strictly"
            )
    return Signal(t, v, interpolation, qty, f"from {path.name}")


def _numbered_rows(fh):
    """(line number, fields) of the CSV rows that are neither blank nor comments (``#``)."""
    reader = csv.reader(fh)
    start = 1
    for r in reader:
        line = start
        start = reader.line_num + 1
        if not r or all(not f.strip() for f in r) or r[0].lstrip().startswith("#"):
            continue
        yield line, r


def write_signal_csv(path: str | Path, times, voltage=None, current=None) -> None:
    """Write ``time [s]`` and ``voltage [V]`` and/or ``current [A]`` columns (for an AWG)."""
    cols = [("time [s]", np.asarray(times, float))]
    if voltage is not None:
        cols.append(("voltage [V]", np.asarray(voltage, float)))
    if current is not None:
        cols.append(("current [A]", np.asarray(current, float)))
    with Path(path).open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([c[0] for c in cols])
        for row in zip(*(c[1] for c in cols)):
            w.writerow([f"{x:.12g}" for x in row])
