"""Measurement records of time, coil voltage and coil current (optional position, contact, audio).

Formats
-------
CSV
    A header row with a unit in brackets for every column, e.g.
    ``time [s],voltage [V],current [A],position [m]``; accepted units: s/ms/us, V/mV, A/mA, m/mm/um,
    contact and audio ``[-]``. Lines starting with ``#`` before the header are metadata
    ``# key = value`` (e.g. ``# position = 0.0`` for the fixed armature position [m],
    ``# description = ...``).
HDF5 (optional extra ``hdf5``, needs ``h5py``)
    One dataset per column (``/time``, ``/voltage``, ``/current``, ...), each with an attribute
    ``units``; file attributes hold the metadata.

Every record is validated on load (:meth:`Record.validate`): required columns and units, finite
values, strictly increasing and uniform time, clipped samples, and a sampling rate fast enough for
the electrical transients.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .identification import IdentificationError

REQUIRED = ("time", "voltage", "current")
OPTIONAL = ("position", "contact", "audio")
SI_UNIT = {"time": "s", "voltage": "V", "current": "A", "position": "m", "contact": "-", "audio": "-"}
SCALE = {
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6},
    "voltage": {"V": 1.0, "mV": 1e-3},
    "current": {"A": 1.0, "mA": 1e-3},
    "position": {"m": 1.0, "mm": 1e-3, "um": 1e-6, "µm": 1e-6},
    "contact": {"-": 1.0, "": 1.0, "1": 1.0},
    "audio": {"-": 1.0, "": 1.0, "1": 1.0, "V": 1.0},
}
#: fewer samples than this per electrical transient (63 % rise) make the record too coarse
MIN_SAMPLES_PER_TRANSIENT = 10


@dataclass
class Record:
    """One measured (or synthetic) record, SI units.

    Attributes
    ----------
    time, voltage, current : ndarray
        t [s], v_coil [V], ι_coil [A].
    position, contact, audio : ndarray or None
        Optional z [m], contact flag [-], audio [-].
    metadata : dict
        ``position`` [m] of a fixed armature, ``description``, generator settings, true values of a
        synthetic record (``true_flux`` etc. are kept in ``truth``).
    truth : dict
        Synthetic records only: noise-free signals (``flux`` [Wb], ``current`` [A]) and parameters.
    """

    time: np.ndarray
    voltage: np.ndarray
    current: np.ndarray
    position: np.ndarray | None = None
    contact: np.ndarray | None = None
    audio: np.ndarray | None = None
    metadata: dict = field(default_factory=dict)
    truth: dict = field(default_factory=dict)

    @property
    def sample_period(self) -> float:
        return float(np.median(np.diff(self.time)))

    @property
    def sampling_rate(self) -> float:
        return 1.0 / self.sample_period

    def validate(self, *, clip_limits: dict | None = None, name: str = "record") -> Record:
        """Check the record; raise :class:`IdentificationError` naming the problem.

        Parameters
        ----------
        clip_limits : dict, optional
            ``{"current": (lo, hi), "voltage": (lo, hi)}``: the acquisition ranges; samples at or beyond
            them are clipped. Without them, a run of ≥ 3 samples stuck at the channel's extreme value
            entered by a jump larger than 20× the typical sample-to-sample change is taken as clipping.
        """
        n = self.time.size
        for col in REQUIRED + OPTIONAL:
            a = getattr(self, col)
            if a is None:
                if col in REQUIRED:
                    raise IdentificationError(f"{name}: column '{col}' [{SI_UNIT[col]}] is missing")
                continue
            if a.shape != (n,):
                raise IdentificationError(f"{name}: column '{col}' has {a.size} samples, time has {n}")
            bad = ~np.isfinite(a)
            if bad.any():
                k = int(np.argmax(bad))
                raise IdentificationError(
                    f"{name}: column '{col}' has {int(bad.sum())} non-finite samples (NaN/inf), the first at "
                    f"sample {k} (t = {self.time[k] if np.isfinite(self.time[k]) else float('nan'):g} s); "
                    "remove or interpolate them before identification")
        if n < 100:
            raise IdentificationError(f"{name}: only {n} samples; a record needs at least 100")
        dt = np.diff(self.time)
        if np.any(dt <= 0):
            k = int(np.argmax(dt <= 0))
            raise IdentificationError(f"{name}: time is not strictly increasing at sample {k + 1} "
                                      f"(t = {self.time[k + 1]:g} s)")
        T = float(np.median(dt))
        if np.max(np.abs(dt - T)) > 1e-3 * T + 1e-12:
            raise IdentificationError(f"{name}: the sampling is not uniform (period {T:g} s, deviations up to "
                                      f"{np.max(np.abs(dt - T)):g} s); resample to a fixed rate")
        for col in ("voltage", "current"):
            self._check_clipping(col, None if clip_limits is None else clip_limits.get(col), name)
        self._check_sampling_rate(name)
        return self

    def _check_clipping(self, col, limits, name):
        a = getattr(self, col)
        if limits is not None:
            lo, hi = limits
            hit = (a <= lo) | (a >= hi)
            if hit.any():
                raise IdentificationError(
                    f"{name}: {int(hit.sum())} samples of '{col}' are clipped at the acquisition range "
                    f"[{lo:g}, {hi:g}] {SI_UNIT[col]} (first at t = {self.time[int(np.argmax(hit))]:g} s); "
                    "repeat the measurement with a larger range")
            return
        d = np.abs(np.diff(a))
        typical = float(np.median(d[d > 0])) if np.any(d > 0) else 0.0
        for ext in (a.max(), a.min()):
            at = a == ext
            if at.sum() < 3:
                continue
            idx = np.flatnonzero(at)
            # runs of consecutive samples at the extreme
            splits = np.flatnonzero(np.diff(idx) > 1) + 1
            for run in np.split(idx, splits):
                if run.size >= 3 and run[0] > 0:
                    jump = abs(a[run[0]] - a[run[0] - 1])
                    jumped = jump > 20.0 * typical and jump > 1e-3 * (a.max() - a.min())
                    # a noisy channel never stays on its global extreme for 20 samples unless clipped
                    stuck = run.size >= 20
                    if typical > 0 and (jumped or stuck):
                        raise IdentificationError(
                            f"{name}: '{col}' is stuck at its extreme value {ext:g} {SI_UNIT[col]} for "
                            f"{run.size} samples from t = {self.time[run[0]]:g} s, entered by a jump of "
                            f"{jump:g}: the channel looks clipped; repeat with a larger range or pass "
                            "clip_limits if this is genuine")

    def _check_sampling_rate(self, name):
        """Each large voltage step must be followed by ≥ MIN_SAMPLES_PER_TRANSIENT samples before the
        current has covered 63 % of its change."""
        v, i = self.voltage, self.current
        span = v.max() - v.min()
        if span <= 0:
            return
        steps = np.flatnonzero(np.abs(np.diff(v)) > 0.4 * span)
        counts = []
        for s in steps[:20]:
            i0 = i[s]
            j_end = min(i.size - 1, s + 20000)
            seg = i[s + 1:j_end]
            if seg.size < 4:
                continue
            # the settled value: mean of the last tenth before the next large step
            nxt = steps[steps > s + 1]
            stop = int(nxt[0]) if nxt.size else j_end
            stop = min(stop, j_end)
            if stop - s < 10:
                counts.append(stop - s)
                continue
            tail = i[s + 1 + int(0.9 * (stop - s - 1)):stop]
            i_end = float(np.mean(tail))
            if abs(i_end - i0) < 1e-9 + 0.05 * (abs(i).max()):
                continue
            target = i0 + 0.632 * (i_end - i0)
            reached = np.flatnonzero((seg - target) * np.sign(i_end - i0) >= 0)
            if reached.size:
                counts.append(int(reached[0]) + 1)
        if counts and float(np.median(counts)) < MIN_SAMPLES_PER_TRANSIENT:
            raise IdentificationError(
                f"{name}: the sampling rate {self.sampling_rate:g} Hz is too low for the dynamics: the current "
                f"covers 63 % of a step response in a median of {np.median(counts):.0f} samples (need at least "
                f"{MIN_SAMPLES_PER_TRANSIENT}); sample at least {MIN_SAMPLES_PER_TRANSIENT / max(np.median(counts), 1):.0f}x faster")

    def window(self, t0: float, t1: float) -> Record:
        m = (self.time >= t0) & (self.time <= t1)
        sub = {c: (getattr(self, c)[m] if getattr(self, c) is not None else None) for c in REQUIRED + OPTIONAL}
        return Record(**sub, metadata=dict(self.metadata), truth={k: (v[m] if isinstance(v, np.ndarray) and v.shape == self.time.shape else v) for k, v in self.truth.items()})

    def decimate(self, factor: int) -> Record:
        """Keep every ``factor``-th sample (for quick fits; no anti-alias filter)."""
        if factor <= 1:
            return self
        sub = {c: (getattr(self, c)[::factor].copy() if getattr(self, c) is not None else None) for c in REQUIRED + OPTIONAL}
        tr = {k: (v[::factor].copy() if isinstance(v, np.ndarray) and v.shape == self.time.shape else v) for k, v in self.truth.items()}
        md = dict(self.metadata)
        md["decimated_by"] = factor
        return Record(**sub, metadata=md, truth=tr)


# ----------------------------------------------------------------------------- CSV
def _parse_header(cell: str, path) -> tuple[str, float]:
    cell = cell.strip()
    if "[" not in cell or not cell.endswith("]"):
        raise IdentificationError(f"{path}: column '{cell}' has no unit; write it as 'name [unit]', e.g. "
                                  "'time [s]', 'voltage [V]', 'current [A]'")
    name, unit = cell[:-1].split("[", 1)
    name = name.strip().lower()
    unit = unit.strip()
    if name not in SCALE:
        raise IdentificationError(f"{path}: unknown column '{name}'; allowed: {', '.join(REQUIRED + OPTIONAL)}")
    if unit not in SCALE[name]:
        raise IdentificationError(f"{path}: unit '{unit}' of column '{name}' is not supported; use one of "
                                  f"{', '.join(u for u in SCALE[name] if u)}")
    return name, SCALE[name][unit]


def read_record_csv(path, *, validate: bool = True, clip_limits: dict | None = None) -> Record:
    """Read a CSV record (see the module docstring) and validate it."""
    path = Path(path)
    meta: dict = {}
    with open(path, newline="") as fh:
        lines = fh.read().splitlines()
    k = 0
    while k < len(lines) and (lines[k].startswith("#") or not lines[k].strip()):
        line = lines[k].lstrip("#").strip()
        if "=" in line:
            key, val = line.split("=", 1)
            val = val.strip()
            try:
                meta[key.strip()] = float(val)
            except ValueError:
                meta[key.strip()] = val
        k += 1
    if k >= len(lines):
        raise IdentificationError(f"{path}: no header row")
    header = next(csv.reader([lines[k]]))
    cols = [_parse_header(c, path) for c in header]
    names = [c[0] for c in cols]
    for req in REQUIRED:
        if req not in names:
            raise IdentificationError(f"{path}: column '{req} [{SI_UNIT[req]}]' is missing (found: {', '.join(names)})")
    try:
        data = np.genfromtxt(lines[k + 1:], delimiter=",", dtype=float)
    except ValueError as exc:
        raise IdentificationError(f"{path}: unreadable data rows ({exc})") from None
    data = np.atleast_2d(data)
    if data.shape[1] != len(cols):
        raise IdentificationError(f"{path}: {data.shape[1]} data columns but {len(cols)} header names")
    arrays = {name: data[:, j] * s for j, (name, s) in enumerate(cols)}
    rec = Record(**{c: arrays.get(c) for c in REQUIRED + OPTIONAL}, metadata=meta)
    if validate:
        rec.validate(clip_limits=clip_limits, name=str(path))
    return rec


def write_record_csv(path, record: Record) -> Path:
    """Write a record as CSV with SI units and ``# key = value`` metadata."""
    path = Path(path)
    cols = [c for c in REQUIRED + OPTIONAL if getattr(record, c) is not None]
    with open(path, "w") as fh:
        for key, val in record.metadata.items():
            if isinstance(val, (int, float, str)) and "\n" not in str(val):
                fh.write(f"# {key} = {val}\n")
        fh.write(",".join(f"{c} [{SI_UNIT[c]}]" for c in cols) + "\n")
        np.savetxt(fh, np.column_stack([getattr(record, c) for c in cols]), delimiter=",", fmt="%.10g")
    return path


# ----------------------------------------------------------------------------- HDF5
def _h5py():
    try:
        import h5py
    except ImportError:  # pragma: no cover - depends on the environment
        raise IdentificationError("HDF5 records need the optional dependency h5py: pip install 'softlanding[hdf5]'") from None
    return h5py


def write_record_hdf5(path, record: Record) -> Path:
    h5py = _h5py()
    path = Path(path)
    with h5py.File(path, "w") as f:
        for c in REQUIRED + OPTIONAL:
            a = getattr(record, c)
            if a is not None:
                d = f.create_dataset(c, data=a)
                d.attrs["units"] = SI_UNIT[c]
        for key, val in record.metadata.items():
            if isinstance(val, (int, float, str)):
                f.attrs[key] = val
    return path


def read_record_hdf5(path, *, validate: bool = True, clip_limits: dict | None = None) -> Record:
    h5py = _h5py()
    path = Path(path)
    arrays = {}
    with h5py.File(path, "r") as f:
        for c in REQUIRED + OPTIONAL:
            if c not in f:
                if c in REQUIRED:
                    raise IdentificationError(f"{path}: dataset '/{c}' [{SI_UNIT[c]}] is missing "
                                              f"(found: {', '.join(f.keys())})")
                continue
            d = f[c]
            unit = d.attrs.get("units")
            if unit is None:
                raise IdentificationError(f"{path}: dataset '/{c}' has no 'units' attribute; set it to e.g. "
                                          f"'{SI_UNIT[c]}'")
            unit = unit.decode() if isinstance(unit, bytes) else str(unit)
            if unit not in SCALE[c]:
                raise IdentificationError(f"{path}: unit '{unit}' of dataset '/{c}' is not supported; use one of "
                                          f"{', '.join(u for u in SCALE[c] if u)}")
            arrays[c] = np.asarray(d[()], dtype=float) * SCALE[c][unit]
        meta = {k: (v.decode() if isinstance(v, bytes) else (v.item() if hasattr(v, "item") else v))
                for k, v in f.attrs.items()}
    rec = Record(**{c: arrays.get(c) for c in REQUIRED + OPTIONAL}, metadata=meta)
    if validate:
        rec.validate(clip_limits=clip_limits, name=str(path))
    return rec


def read_record(path, **kw) -> Record:
    """Read a record by extension: ``.csv`` or ``.h5``/``.hdf5``."""
    suffix = Path(path).suffix.lower()
    if suffix in (".h5", ".hdf5"):
        return read_record_hdf5(path, **kw)
    if suffix in (".csv", ".txt"):
        return read_record_csv(path, **kw)
    raise IdentificationError(f"{path}: unknown record format '{suffix}'; use .csv or .h5/.hdf5")


def write_record(path, record: Record) -> Path:
    suffix = Path(path).suffix.lower()
    if suffix in (".h5", ".hdf5"):
        return write_record_hdf5(path, record)
    return write_record_csv(path, record)
