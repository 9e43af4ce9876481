"""Reduced discrete-time estimation model of Chapter 6: parameters and helper functions.

The estimator model (Section 6.2) works in the normalized position z# = (z − z_min)/l_z and
velocity v# = v/l_z (6.1), l_z = z_max − z_min, and the flux linkage λ = N φ. Its parameters are
the "#" parameters of Table 6.2, related to the RAM-JA reference of Table 6.1 by (6.4) and (6.39)
(k_sp# = k_sp l_z² = 6.18e-5 N m, not the printed 6.18e-8: docs/thesis-corrections.md#c-t6-2-spring):

=================  =====================================  ====================
parameter          definition                             unit
=================  =====================================  ====================
``m_mov``          m# = m_mov l_z², (6.4)                 kg m²
``k_sp``           k_sp# = k_sp l_z², (6.39)              N m
``z_sp``           z_sp# = (z_sp − z_min)/l_z, (6.39)     -
``c_f``            c_f# = c_f l_z², (6.39)                N m s
``R_c0``           R_c0# of (6.40) (fitted)               1/H
``lambda_sat``     λ_sat of (6.40) (fitted)               Wb
``R``              coil resistance, (6.13)                Ω
``R_g0``           R_g0 / N² of (2.30)                    1/H
``dR_g0``          R'_g0 / N² of (2.30)                   1/(H m)
``k1``, ``k2``     fringing constants of (2.30)           1/m, m
``z_min``          lower stop (gap at z# = 0)             m
``z_max``          upper stop (gap at z# = 1)             m
``Rg_offset``      mean(R_g#) ε7 of (6.48)                1/H
``dRg_offset``     mean(R'_g#) ε8 of (6.48)-(6.49)        1/H
=================  =====================================  ====================

The scaled gap reluctance is R_g#(z#) = R_g(z)/N² + ``Rg_offset`` + (z# − ½) ``dRg_offset`` and
R'_g#(z#) = dR_g#/dz# = R'_g(z) l_z / N² + ``dRg_offset`` (6.2), (6.4), (6.48)-(6.49).

The functions of the model are evaluated by the generated, numba-compiled code of
:mod:`softlanding.estimation._model_generated` (derived with sympy in
:mod:`softlanding.estimation._model_sym`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..model.forces import magnetic_force_array
from ..model.parameters import _check_gap_denominator
from ..model.reduced import reduce_fk, reduce_gap
from ..model.reluctance import gap_reluctance_all_array
from ..model.saturation import core_reluctance_fk_array

#: Names of the perturbed parameters p of (6.44), in order.
PERTURBED_PARAMETERS = ("m_mov", "k_sp", "z_sp", "c_f", "R_c0", "lambda_sat", "mean_Rg", "mean_dRg")

#: Order of the packed parameter vector consumed by the compiled kernels.
PACKED_NAMES = (
    "m_mov",
    "k_sp",
    "z_sp",
    "c_f",
    "R_c0",
    "lambda_sat",
    "R",
    "Ts",
    "R_g0",
    "dR_g0",
    "k1",
    "k2",
    "z_min",
    "l_z",
    "Rg_offset",
    "dRg_offset",
)
N_PACKED = len(PACKED_NAMES)

_UNITS = {
    "m_mov": "kg m^2",
    "k_sp": "N m",
    "z_sp": "-",
    "c_f": "N m s",
    "R_c0": "1/H",
    "lambda_sat": "Wb",
    "R": "Ohm",
    "R_g0": "1/H",
    "dR_g0": "1/(H m)",
    "k1": "1/m",
    "k2": "m",
    "z_min": "m",
    "z_max": "m",
    "Rg_offset": "1/H",
    "dRg_offset": "1/H",
}


def _finite(name: str, value, *, positive: bool = False, nonnegative: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"estimator parameter {name} = {value!r} is not a number") from None
    if not math.isfinite(x):
        raise ParameterError(f"estimator parameter {name} = {value!r} must be finite")
    if positive and not x > 0.0:
        raise ParameterError(f"estimator parameter {name} = {x:g} [{_UNITS.get(name, '')}] must be positive")
    if nonnegative and x < 0.0:
        raise ParameterError(f"estimator parameter {name} = {x:g} [{_UNITS.get(name, '')}] must be non-negative")
    return x


@dataclass(frozen=True)
class EstimatorModel:
    """Parameters of the reduced estimation model (6.1)-(6.17), Table 6.2 (SI, see module table).

    Build it with :meth:`from_actuator` from an :class:`~softlanding.model.ActuatorParameters`
    and the fitted core constants; :meth:`perturbed` applies (6.44)-(6.49).
    """

    m_mov: float
    k_sp: float
    z_sp: float
    c_f: float
    R_c0: float
    lambda_sat: float
    R: float
    R_g0: float
    dR_g0: float
    k1: float
    k2: float
    z_min: float
    z_max: float
    Rg_offset: float = 0.0
    dRg_offset: float = 0.0

    def __post_init__(self):
        for f in dataclasses.fields(self):
            positive = f.name in ("m_mov", "lambda_sat", "R", "k2", "z_max")
            nonneg = f.name in ("k_sp", "c_f", "R_c0", "R_g0", "dR_g0", "k1", "z_min")
            object.__setattr__(
                self, f.name, _finite(f.name, getattr(self, f.name), positive=positive, nonnegative=nonneg)
            )
        if not self.z_max > self.z_min:
            raise ParameterError(f"estimator parameter z_max = {self.z_max:g} m must exceed z_min = {self.z_min:g} m")
        if self.z_min <= 0.0 and (self.dR_g0 > 0.0 and self.k1 > 0.0):
            raise ParameterError(
                "estimator parameter z_min must be positive: the fringing term of (2.30) needs ln(k2/z) at z = z_min"
            )
        _check_gap_denominator(self.z_min, self.z_max, self.k1, self.k2)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_actuator(cls, actuator, *, R_c0: float | None = None, lambda_sat: float | None = None) -> "EstimatorModel":
        """Reduced parameters (6.4), (6.39) of ``actuator``; core constants (6.40) given or from RAM-FK.

        Parameters
        ----------
        actuator : ActuatorParameters
            Gives m_mov, k_sp, z_sp, c_f, z_min, z_max, R, N and the gap (2.30).
        R_c0, lambda_sat : float, optional
            R_c0# [1/H] and λ_sat [Wb] of (6.40). Default: from the actuator's RAM-FK core,
            R_c0# = R_c0/N², λ_sat = N φ_sat (Table 2.1a). A RAM-JA-only actuator (Table 6.1)
            has no such core: give the values fitted by
            :func:`softlanding.estimation.fit.fit_core_to_record` (or
            :func:`softlanding.estimation.fit.fit_core_reluctance`).
        """
        lz = actuator.z_max - actuator.z_min
        R_g0_r, dR_g0_r, k1, k2 = reduce_gap(actuator)  # Table 2.1(a), (6.4)
        if R_c0 is None or lambda_sat is None:
            if actuator.R_c0 is None or actuator.phi_sat is None:
                raise ParameterError(
                    f"actuator {actuator.name!r} has no RAM-FK core (R_c0, phi_sat): give R_c0# and lambda_sat of (6.40), "
                    "e.g. fitted to a record with softlanding.estimation.fit.fit_core_to_record"
                )
            core = reduce_fk(actuator)  # Table 2.1(a)
            R_c0 = core.R_c0_r if R_c0 is None else R_c0
            lambda_sat = core.lambda_sat if lambda_sat is None else lambda_sat
        return cls(
            m_mov=actuator.m_mov * lz**2,
            k_sp=actuator.k_sp * lz**2,
            z_sp=(actuator.z_sp - actuator.z_min) / lz,
            c_f=actuator.c_f * lz**2,
            R_c0=R_c0,
            lambda_sat=lambda_sat,
            R=actuator.R,
            R_g0=R_g0_r,
            dR_g0=dR_g0_r,
            k1=k1,
            k2=k2,
            z_min=actuator.z_min,
            z_max=actuator.z_max,
        )

    def with_overrides(self, **kw) -> "EstimatorModel":
        unknown = set(kw) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ParameterError(
                f"unknown estimator parameter(s) {sorted(unknown)}; known: {[f.name for f in dataclasses.fields(self)]}"
            )
        return dataclasses.replace(self, **kw)

    # ------------------------------------------------------------------ derived quantities
    @property
    def travel(self) -> float:
        """l_z = z_max − z_min [m], (6.1)."""
        return self.z_max - self.z_min

    def _nominal_gap(self, zs):
        """R_g(z)/N² and its derivative in z#, l_z R'_g(z)/N², at z = z_min + l_z z#, (2.30), (6.4)."""
        z = self.z_min + self.travel * np.asarray(zs, dtype=float)
        Rg, dRg, _ = gap_reluctance_all_array(z, self.R_g0, self.dR_g0, self.k1, self.k2)
        return Rg, dRg * self.travel

    def gap_reluctance(self, zs):
        """R_g#(z#) [1/H], (2.30) scaled by 1/N², with the offsets of (6.48)."""
        Rg, _ = self._nominal_gap(zs)
        return Rg + self.Rg_offset + (np.asarray(zs, dtype=float) - 0.5) * self.dRg_offset

    def gap_reluctance_d1(self, zs):
        """R'_g#(z#) = dR_g#/dz# [1/H], (6.4), (6.49)."""
        _, dRg = self._nominal_gap(zs)
        return dRg + self.dRg_offset

    def core_reluctance(self, lam):
        """R_c#(λ) = R_c0# / (1 − |λ|/λ_sat) [1/H], (6.40) ((2.37) in λ); +inf for |λ| ≥ λ_sat."""
        return core_reluctance_fk_array(lam, self.R_c0, self.lambda_sat)

    def current(self, zs, lam, e_iota=0.0):
        """Coil current h#(z#, λ, e_ι) [A], (6.2)."""
        return (self.gap_reluctance(zs) + self.core_reluctance(lam)) * np.asarray(lam, dtype=float) + e_iota

    def force(self, zs, vs, lam):
        """Normalized force F_pas# + F_mag# [N m] of (6.3), (6.38) without e_F: spring and damping
        k_sp# (z_sp# − z#) − c_f# v# plus the magnetic force −½ R'_g# λ² (2.19), (2.67)."""
        zs = np.asarray(zs, dtype=float)
        f_pas = self.k_sp * (self.z_sp - zs) - self.c_f * np.asarray(vs, dtype=float)
        return f_pas + magnetic_force_array(self.gap_reluctance_d1(zs), lam)

    def acceleration(self, zs, vs, lam, e_force=0.0):
        """Normalized acceleration f_v#(z#, v#, λ, e_F) = (F_pas# + F_mag# + e_F) / m# [1/s²], (6.3), (6.38)."""
        return (self.force(zs, vs, lam) + e_force) / self.m_mov

    def mean_gap_reluctance(self) -> float:
        """mean(R_g#) = ∫₀¹ R_g#(z#) dz# [1/H] of the model as it is, (6.45) (quadrature)."""
        from scipy.integrate import quad

        return float(quad(lambda s: float(self.gap_reluctance(s)), 0.0, 1.0, epsabs=0.0, epsrel=1e-12)[0])

    def mean_gap_reluctance_d1(self) -> float:
        """mean(R'_g#) = ∫₀¹ R'_g#(z#) dz# = R_g#(1) − R_g#(0) [1/H], (6.45)."""
        return float(self.gap_reluctance(1.0) - self.gap_reluctance(0.0))

    def perturbed(self, eps) -> "EstimatorModel":
        """Model with the relative errors ε of (6.46)-(6.49) applied (ε in the order of (6.44)).

        p_i = p_i,nom (1 + ε_i) for m#, k_sp#, z_sp#, c_f#, R_c0#, λ_sat (6.46); ε7 and ε8 shift
        the gap reluctance and its derivative by mean(R_g#,nom) ε7 and mean(R'_g#,nom) ε8
        (6.48)-(6.49). The offsets are added to those already in the model.
        """
        e = np.asarray(eps, dtype=float).ravel()
        if e.shape != (8,) or not np.all(np.isfinite(e)):
            raise ParameterError(f"perturbation eps must be 8 finite numbers in the order {PERTURBED_PARAMETERS}")
        if np.any(e <= -1.0):
            raise ParameterError("perturbation eps: relative errors must be > -1 (parameters stay positive)")
        mg = self.mean_gap_reluctance()
        mdg = self.mean_gap_reluctance_d1()
        return dataclasses.replace(
            self,
            m_mov=self.m_mov * (1 + e[0]),
            k_sp=self.k_sp * (1 + e[1]),
            z_sp=self.z_sp * (1 + e[2]),
            c_f=self.c_f * (1 + e[3]),
            R_c0=self.R_c0 * (1 + e[4]),
            lambda_sat=self.lambda_sat * (1 + e[5]),
            Rg_offset=self.Rg_offset + mg * e[6],
            dRg_offset=self.dRg_offset + mdg * e[7],
        )

    # ------------------------------------------------------------------ packing
    def pack(self, sample_period: float) -> np.ndarray:
        """Parameter vector in the order of :data:`PACKED_NAMES` for the compiled kernels."""
        Ts = _finite("sample_period", sample_period, positive=True)
        d = dataclasses.asdict(self)
        d["Ts"] = Ts
        d["l_z"] = self.travel
        return np.array([d[k] for k in PACKED_NAMES], dtype=float)

    def initial_state(self) -> np.ndarray:
        """Mean state x̂_1|1 of (6.51): at rest on the upper stop, de-energized, e_F balancing the spring."""
        return np.array([1.0, 1.0, 0.0, 0.0, -self.k_sp * (self.z_sp - 1.0)])

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["l_z"] = self.travel
        return d

    def table(self) -> list[tuple[str, float, str]]:
        """Rows (name, value, unit) in the layout of Table 6.2."""
        return [(k, getattr(self, k), _UNITS[k]) for k in ("m_mov", "k_sp", "z_sp", "c_f", "R_c0", "lambda_sat")]


def perturbation_draws(n_runs: int, delta_eps: float, rng) -> np.ndarray:
    """Relative errors ε ~ unif(−Δε/2, +Δε/2) of (6.47) corrected, shape (n_runs, 8)
    (docs/thesis-corrections.md#c-6-47-uniform)."""
    de = _finite("delta_eps", delta_eps, nonnegative=True)
    if de >= 2.0:
        raise ParameterError(f"delta_eps = {de:g} must be below 2 (relative errors must stay above -1)")
    return rng.uniform(-de / 2.0, de / 2.0, size=(int(n_runs), 8))
