"""Documented synthetic data: the thesis' measured records and FEM tables are not public.

Core records (Section 2.5.2 protocol)
-------------------------------------
Armature held at z_min; a bipolar pulse wave (+V for a quarter period, 0, −V, 0) at 10 Hz for
``periods`` periods per amplitude, amplitudes 1, 2, 4, 6, 9 V one after the other in one continuous
record, starting from the demagnetized core; sampled at 100 kHz. The "measured" signals add the
probe chain (:class:`ProbeNoise`): white current noise and a DC offset of the current probe (a
Tektronix TCP312A-class probe: ~0.5 mA rms, offset after degauss ~0.2 mA), white voltage noise, and
12-bit quantization of both channels over their ranges. The noise-free flux and current are kept in
``record.truth``. (The bipolar wave makes the flux offset identifiable from v and i alone — the
remanence question, see :mod:`.flux`; a unipolar protocol is available with ``bipolar=False``.)

Gap tables (Section 2.5.1)
--------------------------
:class:`GapGeometry` is a richer plunger geometry than (2.30): a face gap and a chamfer gap of
unequal lengths (l_i = c_i z) and areas in parallel, in series with a constant side gap, each with
McLyman's fringing (2.26)-(2.27); R_g' by a central difference, as a FEM virtual-displacement
evaluation would, plus a small relative "mesh" noise.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..model.constants import MU0
from ..records import Record
from ..sim import simulate
from ..sim.signals import piecewise_constant
from . import IdentificationError

AMPLITUDES = (1.0, 2.0, 4.0, 6.0, 9.0)


@dataclass(frozen=True)
class ProbeNoise:
    """Measurement chain of the synthetic records (SI)."""

    current_rms: float = 5e-4  # A, white
    current_offset: float = 2e-4  # A, probe DC offset
    voltage_rms: float = 5e-3  # V, white
    bits: int = 12  # ADC resolution of both channels
    headroom: float = 1.25  # range = ± headroom × max |signal|

    def as_dict(self):
        return asdict(self)


NO_NOISE = ProbeNoise(0.0, 0.0, 0.0, 0, 1.25)


def protocol_signal(amplitudes=AMPLITUDES, frequency: float = 10.0, periods: int = 3, bipolar: bool = True):
    """Piecewise-constant voltage of the core protocol; returns (Signal, t_end, blocks) where blocks are
    (t_start, t_end, amplitude) of each amplitude."""
    if frequency <= 0 or periods < 1:
        raise IdentificationError("frequency must be > 0 Hz and periods >= 1")
    T = 1.0 / frequency
    times, values, blocks = [], [], []
    t = 0.0
    for V in amplitudes:
        t_b = t
        for _ in range(periods):
            pattern = [V, 0.0, -V, 0.0] if bipolar else [V, 0.0]
            dur = T / len(pattern)
            for lvl in pattern:
                times.append(t)
                values.append(lvl)
                t += dur
        blocks.append((t_b, t, float(V)))
    times.append(t)
    values.append(0.0)
    return piecewise_constant(np.array(times), np.array(values), "voltage"), t, blocks


def _quantize(x, rng, bits):
    if bits <= 0:
        return x
    lsb = 2.0 * rng / (2**bits)
    return np.clip(np.round(x / lsb) * lsb, -rng, rng - lsb)


def _snap_to_samples(sig, T):
    """Move switching times that miss the sample grid k T only by rounding (the protocol's times are
    sums of floats) onto it, so that a sample at a switching instant sees the new voltage and the
    current after the switching, as the simulation does; switching times between samples stay."""
    k = np.round(sig.times / T)
    on_grid = np.abs(sig.times - k * T) <= 1e-6 * T
    times = np.where(on_grid, k * T, sig.times)
    return piecewise_constant(times, sig.values, "voltage")


def generate_core_record(
    actuator,
    model: str = "ja",
    *,
    preisach=None,
    amplitudes=AMPLITUDES,
    frequency=10.0,
    periods: int = 3,
    bipolar: bool = True,
    sampling_rate: float = 100e3,
    noise: ProbeNoise = ProbeNoise(),
    position: float | None = None,
    seed: int = 0,
    rtol: float = 1e-9,
) -> Record:
    """Simulate the Section 2.5.2 protocol with a known model and add the probe chain.

    Returns a :class:`Record` whose ``truth`` holds the noise-free ``flux`` [Wb] and ``current`` [A],
    the model name and its core parameters; ``metadata`` holds the protocol settings.
    """
    sig, t_end, blocks = protocol_signal(amplitudes, frequency, periods, bipolar)
    z = actuator.z_min if position is None else float(position)
    T = 1.0 / sampling_rate
    n = int(round(t_end * sampling_rate))
    t = np.arange(n) * T
    sig = _snap_to_samples(sig, T)
    kw = {"preisach": preisach} if model == "gp" else {}
    res = simulate(
        actuator,
        sig,
        model=model,
        t_end=t_end,
        initial_state=[z, 0.0, 0.0, 0.0],
        fixed_position=True,
        rtol=rtol,
        max_step=T,
        **kw,
    )
    idx = np.clip(np.searchsorted(res.time, t, side="right") - 1, 0, res.time.size - 1)
    # value at the sample instant: interpolate within the step that contains it
    phi = np.interp(t, res.time, res.flux)
    i_true = np.interp(t, res.time, res.current)
    at_knot = np.isclose(res.time[idx], t, rtol=0, atol=1e-12)
    i_true[at_knot] = res.current[idx[at_knot]]
    v_true = sig.values[np.clip(np.searchsorted(sig.times, t, side="right") - 1, 0, sig.values.size - 1)]
    rng = np.random.default_rng(seed)
    i_range = noise.headroom * max(np.abs(i_true).max(), 1e-6)
    v_range = noise.headroom * max(np.abs(v_true).max(), 1e-6)
    i_meas = _quantize(i_true + noise.current_offset + noise.current_rms * rng.standard_normal(n), i_range, noise.bits)
    v_meas = _quantize(v_true + noise.voltage_rms * rng.standard_normal(n), v_range, noise.bits)
    if model == "fk":
        core = {"R_c0": actuator.R_c0, "phi_sat": actuator.phi_sat}
    elif model == "ja":
        core = {k: getattr(actuator, k) for k in ("M_sat", "b", "c", "kappa", "alpha")}
    else:
        core = res.settings["preisach"]
    meta = {
        "description": f"synthetic Section 2.5.2 record generated with RAM-{model.upper()}",
        "position": z,
        "frequency": frequency,
        "periods": periods,
        "bipolar": int(bipolar),
        "amplitudes": " ".join(f"{a:g}" for a in amplitudes),
        "seed": seed,
        "generator_model": model,
        "actuator": getattr(actuator, "name", ""),
    }
    if model == "gp":
        meta["description"] += (
            f" and the {core.get('name', '?')} core ({core.get('distribution', 'lorentzian')} Preisach density)"
        )
        meta["preisach_core"] = core.get("name", "")
    return Record(
        time=t,
        voltage=v_meas,
        current=i_meas,
        metadata=meta,
        truth={
            "flux": phi,
            "current": i_true,
            "voltage": v_true,
            "model": model,
            "core": core,
            "blocks": blocks,
            "noise": noise.as_dict(),
            "R": actuator.R,
        },
    )


# ----------------------------------------------------------------------------- gap tables
@dataclass(frozen=True)
class GapGeometry:
    """Plunger geometry for FEM-like gap tables (SI): gaps of length c_i z and area A_i in parallel,
    in series with a constant side gap, McLyman fringing (2.27) with the winding length l_w."""

    slopes: tuple = (1.0, 0.7)  # l_i = c_i z
    areas: tuple = (4.5e-6, 2.0e-6)  # A_g,0 of each position-dependent gap [m²]
    side_length: float = 0.15e-3  # constant side gap [m]
    side_area: float = 2.0e-5  # [m²]
    winding_length: float = 0.01  # l_w [m]

    def reluctance(self, z):
        """R_g(z) [1/H] of the geometry, (2.26)-(2.27) per gap."""
        z = np.asarray(z, float)
        lw = self.winding_length

        def one(l, A):
            l = np.maximum(l, 1e-15)
            return l / (MU0 * A * (1.0 + l / math.sqrt(A) * np.log(2.0 * lw / l)))

        inv = np.zeros_like(z)
        for c, A in zip(self.slopes, self.areas):
            inv = inv + 1.0 / np.maximum(one(c * z, A), 1e-300)
        return one(self.side_length, self.side_area) + 1.0 / inv

    def reluctance_derivative(self, z, dz: float = 1e-8):
        z = np.asarray(z, float)
        return (self.reluctance(z + dz) - self.reluctance(np.maximum(z - dz, 1e-12))) / (
            z + dz - np.maximum(z - dz, 1e-12)
        )


@dataclass
class GapTable:
    """Gap reluctance R_g [1/H] and its derivative R_g' [1/(H m)] against position z [m]."""

    position: np.ndarray
    reluctance: np.ndarray
    derivative: np.ndarray
    metadata: dict = field(default_factory=dict)

    def validate(self, name="gap table"):
        for col in ("position", "reluctance", "derivative"):
            a = getattr(self, col)
            if a.ndim != 1 or a.size != self.position.size:
                raise IdentificationError(f"{name}: column '{col}' must have one value per position")
            if not np.all(np.isfinite(a)):
                raise IdentificationError(f"{name}: column '{col}' has non-finite values (NaN/inf)")
        if self.position.size < 5:
            raise IdentificationError(f"{name}: {self.position.size} positions; the 4-parameter fit needs at least 5")
        if np.any(self.position < 0) or np.any(np.diff(self.position) <= 0):
            raise IdentificationError(f"{name}: positions must be >= 0 m and strictly increasing")
        if np.any(self.reluctance <= 0):
            raise IdentificationError(f"{name}: reluctances must be positive [1/H]")
        return self


def generate_gap_table(
    geometry: GapGeometry = GapGeometry(), positions=None, relative_noise: float = 5e-4, seed: int = 0
) -> GapTable:
    """FEM-like table of (z, R_g, R_g') from :class:`GapGeometry` (default 18 positions 0.05-0.9 mm)."""
    z = np.linspace(0.05e-3, 0.9e-3, 18) if positions is None else np.asarray(positions, float)
    rng = np.random.default_rng(seed)
    R = geometry.reluctance(z) * (1.0 + relative_noise * rng.standard_normal(z.size))
    dR = geometry.reluctance_derivative(z) * (1.0 + relative_noise * rng.standard_normal(z.size))
    md = {
        "description": "synthetic FEM-like gap table (GapGeometry, McLyman fringing)",
        "relative_noise": relative_noise,
        "seed": seed,
    }
    md.update({k: (" ".join(map(str, v)) if isinstance(v, tuple) else v) for k, v in asdict(geometry).items()})
    return GapTable(z, R, dR, md)


def write_gap_table_csv(path, table: GapTable):
    with open(path, "w") as fh:
        for k, v in table.metadata.items():
            fh.write(f"# {k} = {v}\n")
        fh.write("position [m],reluctance [1/H],derivative [1/(H m)]\n")
        np.savetxt(
            fh, np.column_stack([table.position, table.reluctance, table.derivative]), delimiter=",", fmt="%.12g"
        )
    return path


_GAP_UNITS = {
    "position": {"m": 1.0, "mm": 1e-3},
    "reluctance": {"1/H": 1.0, "H^-1": 1.0},
    "derivative": {"1/(H m)": 1.0, "H^-1/m": 1.0, "1/(H mm)": 1e3},
}


def read_gap_table_csv(path) -> GapTable:
    """Read a gap table CSV with header ``position [m],reluctance [1/H],derivative [1/(H m)]``."""
    import csv

    with open(path) as fh:
        lines = fh.read().splitlines()
    meta = {}
    k = 0
    while k < len(lines) and (lines[k].startswith("#") or not lines[k].strip()):
        s = lines[k].lstrip("#").strip()
        if "=" in s:
            a, b = s.split("=", 1)
            meta[a.strip()] = b.strip()
        k += 1
    if k >= len(lines):
        raise IdentificationError(f"{path}: no header row")
    header = next(csv.reader([lines[k]]))
    cols = {}
    for j, cell in enumerate(header):
        cell = cell.strip()
        if "[" not in cell:
            raise IdentificationError(
                f"{path}: column '{cell}' has no unit; use 'position [m]', 'reluctance [1/H]', 'derivative [1/(H m)]'"
            )
        name, unit = cell[:-1].split("[", 1)
        name, unit = name.strip().lower(), unit.strip()
        if name not in _GAP_UNITS:
            raise IdentificationError(f"{path}: unknown column '{name}'; need position, reluctance, derivative")
        if unit not in _GAP_UNITS[name]:
            raise IdentificationError(
                f"{path}: unit '{unit}' of '{name}' not supported; use {', '.join(_GAP_UNITS[name])}"
            )
        cols[name] = (j, _GAP_UNITS[name][unit])
    for need in _GAP_UNITS:
        if need not in cols:
            raise IdentificationError(f"{path}: column '{need}' is missing")
    data = np.atleast_2d(np.genfromtxt(lines[k + 1 :], delimiter=",", dtype=float))
    get = lambda name: data[:, cols[name][0]] * cols[name][1]  # noqa: E731
    return GapTable(get("position"), get("reluctance"), get("derivative"), meta).validate(str(path))
