"""Reduced (identifiable) parameter sets of RAM-FK and RAM-JA, Section 2.4.1 and Table 2.1.

The electromagnetic parameters of the original models are over-determined by electrical
measurements. Replacing the magnetic flux phi by the flux linkage lambda = N phi (2.62) and, for
RAM-JA, the core magnetomotive force F_c by M_c# = l_c M_c / N (2.70), gives equivalent models
with fewer parameters (the "#" parameters of Table 2.1):

========================  ==========================================================
original                  reduced RAM-FK, Table 2.1(a)
========================  ==========================================================
R                         R
k_eddy                    k_eddy# = k_eddy / N^2
R_g0                      R_g0# = R_g0 / N^2
R'_g0 (``dR_g0``)         R'_g0# = R'_g0 / N^2  (docs/thesis-corrections.md#c-t2-1-slope)
k1, k2                    k1, k2
R_c0                      R_c0# = R_c0 / N^2
phi_sat                   lambda_sat = N phi_sat
N                         (absorbed)
========================  ==========================================================

========================  ==========================================================
original                  reduced RAM-JA, Table 2.1(b)
========================  ==========================================================
R                         R
k_eddy                    k_eddy# = k_eddy / N^2
R_g0                      R_g0# = (R_g0 + l_c / (mu0 A_c)) / N^2
R'_g0 (``dR_g0``)         R'_g0# = R'_g0 / N^2
k1, k2                    k1, k2
M_sat                     M_sat# = l_c M_sat / N
b                         b# = N A_c b
c                         c
kappa                     kappa# = N A_c kappa
alpha                     alpha# = N^2 A_c (1 - alpha) / l_c
N, A_c, l_c               (absorbed)
========================  ==========================================================

With these, the reduced flux-linkage dynamics (2.63)-(2.64) / (2.71)-(2.72), the force
(2.66)-(2.67) and the outputs (2.68)-(2.69) / (2.77)-(2.78) (with R_g# in (2.78),
docs/thesis-corrections.md#c-2-78-reduced-gap) equal the
original ones with lambda-dot = N phi-dot. The reduced RAM-JA gap constant R_g0# contains the
linear part l_c / (mu0 A_c) of the core reluctance, because
``R_g# lambda - M_c# = (R_g phi + F_c) / N``.

The inverse maps need the absorbed parameters: :meth:`ReducedFK.to_original` takes ``N``,
:meth:`ReducedJA.to_original` takes ``N, A_c, l_c``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from softlanding.model.parameters import ActuatorParameters, FieldInfo, _coerce
from softlanding.model.constants import MU0

__all__ = [
    "MU0",
    "ReducedFK",
    "ReducedJA",
    "reduce_fk",
    "reduce_ja",
    "reduce_gap",
    "flux_to_linkage",
    "linkage_to_flux",
    "core_magnetization",
    "core_mmf_to_reduced_magnetization",
    "reduced_magnetization_to_core_mmf",
    "reduce_state_ja",
    "expand_state_ja",
]


def _info(name: str, unit: str, long_name: str, rule: str) -> FieldInfo:
    return FieldInfo(name, unit, long_name, name, (), "reduced", rule)


_REDUCED_INFO: dict[str, FieldInfo] = {
    i.name: i
    for i in (
        _info("R", "Ohm", "coil resistance", "positive"),
        _info("k_eddy_r", "1/Ohm", "reduced eddy-current coefficient", "nonnegative"),
        _info("R_g0_r", "1/H", "reduced gap reluctance offset", "positive"),
        _info("dR_g0_r", "1/(H m)", "reduced gap reluctance slope", "positive"),
        _info("k1", "1/m", "fringing coefficient k1", "nonnegative"),
        _info("k2", "m", "fringing length k2", "positive"),
        _info("R_c0_r", "1/H", "reduced core reluctance", "positive"),
        _info("lambda_sat", "Wb", "saturation flux linkage", "positive"),
        _info("M_sat_r", "A", "reduced saturation magnetization", "positive"),
        _info("b_r", "Wb", "reduced anhysteretic shape parameter", "positive"),
        _info("c", "-", "reversibility factor", "fraction_open"),
        _info("kappa_r", "A m", "reduced pinning factor", "positive"),
        _info("alpha_r", "m", "reduced interdomain coupling", "positive"),
    )
}


def _validate(obj: Any) -> None:
    for f in dataclasses.fields(obj):
        object.__setattr__(obj, f.name, _coerce(f.name, getattr(obj, f.name), _REDUCED_INFO[f.name]))


def _positive(name: str, value: Any, unit: str) -> float:
    return _coerce(name, value, FieldInfo(name, unit, name, name, (), "reduced", "positive"))


@dataclass(frozen=True)
class ReducedFK:
    """Parameters of the reduced RAM-FK, Table 2.1(a) and (2.62)-(2.69).

    The reduced model is the original RAM-FK with the state lambda = N phi in place of phi and
    N = 1:

    * flux linkage (2.64): ``lambda' = (u - R (R_g#(z) + R_c#(lambda)) lambda) / (1 + R k_eddy#)``,
    * reluctances (2.65): ``R_g#(z) = R_g0# + R'_g0# z / (1 + k1 z ln(k2/z))``,
      ``R_c#(lambda) = R_c0# / (1 - |lambda|/lambda_sat)``,
    * force (2.67): ``F_mag# = -1/2 dR_g#/dz lambda^2``.

    All values are floats in SI units; see :func:`reduce_fk` and :meth:`to_original`.
    """

    R: float
    """Coil resistance [Ohm]; unchanged, Table 2.1(a): R."""
    k_eddy_r: float
    """Reduced eddy-current coefficient k_eddy# [1/Ohm]; Table 2.1(a): k_eddy / N^2."""
    R_g0_r: float
    """Reduced gap reluctance offset R_g0# [1/H]; Table 2.1(a): R_g0 / N^2."""
    dR_g0_r: float
    """Reduced gap reluctance slope R'_g0# [1/(H m)]; Table 2.1(a): R'_g0 / N^2
    (docs/thesis-corrections.md#c-t2-1-slope)."""
    k1: float
    """Fringing coefficient k1 [1/m]; unchanged, Table 2.1(a): k1."""
    k2: float
    """Fringing length k2 [m]; unchanged, Table 2.1(a): k2."""
    R_c0_r: float
    """Reduced core reluctance at zero flux R_c0# [1/H]; Table 2.1(a): R_c0 / N^2."""
    lambda_sat: float
    """Saturation flux linkage lambda_sat [Wb]; Table 2.1(a): N phi_sat."""

    def __post_init__(self) -> None:
        _validate(self)

    def to_original(self, N: float) -> dict[str, float]:
        """Inverse map of Table 2.1(a) for a given number of turns.

        Parameters
        ----------
        N : float
            Number of coil turns [-] (absorbed by the reduction).

        Returns
        -------
        dict
            Canonical :class:`ActuatorParameters` field names -> values: ``R, N, k_eddy,
            R_g0, dR_g0, k1, k2, R_c0, phi_sat``. Apply with
            ``params.with_overrides(**d)``.
        """
        N = _positive("N", N, "-")
        n2 = N * N
        return {
            "R": self.R,
            "N": N,
            "k_eddy": self.k_eddy_r * n2,
            "R_g0": self.R_g0_r * n2,
            "dR_g0": self.dR_g0_r * n2,
            "k1": self.k1,
            "k2": self.k2,
            "R_c0": self.R_c0_r * n2,
            "phi_sat": self.lambda_sat / N,
        }

    def as_dict(self) -> dict[str, float]:
        """Fields as a plain dict, in declaration order."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class ReducedJA:
    """Parameters of the reduced RAM-JA, Table 2.1(b) and (2.70)-(2.78).

    States lambda = N phi and M_c# = l_c M_c / N (2.70):

    * flux linkage (2.72): ``lambda' = (u - R (R_g#(z) lambda - M_c#)) / (1 + R k_eddy#)``,
    * core (2.73)-(2.74): ``M_c#' = dM_c#/dlambda * lambda'`` with the effective flux linkage
      ``lambda_e = lambda - mu0 alpha# M_c#`` (2.74a), the anhysteretic
      ``M_an# = M_sat# (coth(lambda_e/b#) - b#/lambda_e)`` (2.74b) and the irreversible slope
      ``(M_an# - M_irr#) / (mu0 kappa#)`` (2.74e);
    * output (2.78) with R_g# (docs/thesis-corrections.md#c-2-78-reduced-gap):
      ``i = (R_g#(z) lambda - M_c# + k_eddy# u) / (1 + R k_eddy#)``.

    All values are floats in SI units; see :func:`reduce_ja` and :meth:`to_original`.
    """

    R: float
    """Coil resistance [Ohm]; unchanged, Table 2.1(b): R."""
    k_eddy_r: float
    """Reduced eddy-current coefficient k_eddy# [1/Ohm]; Table 2.1(b): k_eddy / N^2."""
    R_g0_r: float
    """Reduced gap reluctance offset R_g0# [1/H]; Table 2.1(b): (R_g0 + l_c/(mu0 A_c)) / N^2."""
    dR_g0_r: float
    """Reduced gap reluctance slope R'_g0# [1/(H m)]; Table 2.1(b): R'_g0 / N^2."""
    k1: float
    """Fringing coefficient k1 [1/m]; unchanged, Table 2.1(b): k1."""
    k2: float
    """Fringing length k2 [m]; unchanged, Table 2.1(b): k2."""
    M_sat_r: float
    """Reduced saturation magnetization M_sat# [A]; Table 2.1(b): l_c M_sat / N."""
    b_r: float
    """Reduced anhysteretic shape parameter b# [Wb]; Table 2.1(b): N A_c b."""
    c: float
    """Reversibility factor c [-], in [0, 1); unchanged, Table 2.1(b): c."""
    kappa_r: float
    """Reduced pinning factor kappa# [A m] (mu0 kappa# is in Wb); Table 2.1(b): N A_c kappa."""
    alpha_r: float
    """Reduced coupling alpha# [m] (mu0 alpha# is in H); Table 2.1(b): N^2 A_c (1 - alpha) / l_c."""

    def __post_init__(self) -> None:
        _validate(self)

    def to_original(self, N: float, A_c: float, l_c: float) -> dict[str, float]:
        """Inverse map of Table 2.1(b) for given turns and core geometry.

        Parameters
        ----------
        N : float
            Number of coil turns [-].
        A_c : float
            Mean core cross-sectional area [m^2].
        l_c : float
            Mean core path length [m].

        Returns
        -------
        dict
            Canonical field names -> values: ``R, N, k_eddy, R_g0, dR_g0, k1, k2, M_sat, b, c,
            kappa, alpha, l_c, A_c``. ``R_g0 = N^2 R_g0# - l_c/(mu0 A_c)`` may come out
            non-positive for a geometry that does not fit the reduced parameters;
            :class:`ActuatorParameters` then rejects it.
        """
        N = _positive("N", N, "-")
        A_c = _positive("A_c", A_c, "m^2")
        l_c = _positive("l_c", l_c, "m")
        n2 = N * N
        return {
            "R": self.R,
            "N": N,
            "k_eddy": self.k_eddy_r * n2,
            "R_g0": self.R_g0_r * n2 - l_c / (MU0 * A_c),
            "dR_g0": self.dR_g0_r * n2,
            "k1": self.k1,
            "k2": self.k2,
            "M_sat": self.M_sat_r * N / l_c,
            "b": self.b_r / (N * A_c),
            "c": self.c,
            "kappa": self.kappa_r / (N * A_c),
            "alpha": 1.0 - self.alpha_r * l_c / (n2 * A_c),
            "l_c": l_c,
            "A_c": A_c,
        }

    def as_dict(self) -> dict[str, float]:
        """Fields as a plain dict, in declaration order."""
        return dataclasses.asdict(self)


def reduce_fk(params: ActuatorParameters) -> ReducedFK:
    """Reduced RAM-FK parameters of ``params``, Table 2.1(a).

    Raises
    ------
    ParameterError
        If ``params`` has no RAM-FK core (``R_c0``, ``phi_sat``).
    """
    params.require("fk")
    n2 = params.N * params.N
    R_g0_r, dR_g0_r, k1, k2 = reduce_gap(params)
    return ReducedFK(
        R=params.R,
        k_eddy_r=params.k_eddy / n2,
        R_g0_r=R_g0_r,
        dR_g0_r=dR_g0_r,
        k1=k1,
        k2=k2,
        R_c0_r=params.R_c0 / n2,  # type: ignore[operator]
        lambda_sat=params.N * params.phi_sat,  # type: ignore[operator]
    )


def reduce_gap(params: ActuatorParameters) -> tuple[float, float, float, float]:
    """Reduced gap parameters ``(R_g0#, R'_g0#, k1, k2)`` of ``params``, the gap rows of Table 2.1(a).

    R_g0# = R_g0 / N² [1/H], R'_g0# = R'_g0 / N² [1/(H m)] (docs/thesis-corrections.md#c-t2-1-slope), k1 [1/m]
    and k2 [m]
    unchanged: the gap reluctance (2.65) of the reduced model in the flux linkage λ = N φ, whatever
    the core (for RAM-JA, Table 2.1(b) adds the linear core part l_c/(μ0 A_c) to R_g0#, see
    :func:`reduce_ja`).
    """
    n2 = params.N * params.N
    return params.R_g0 / n2, params.dR_g0 / n2, params.k1, params.k2


def reduce_ja(params: ActuatorParameters) -> ReducedJA:
    """Reduced RAM-JA parameters of ``params``, Table 2.1(b).

    Raises
    ------
    ParameterError
        If ``params`` has no RAM-JA core (``M_sat, b, c, kappa, alpha, l_c, A_c``).
    """
    params.require("ja")
    N, A_c, l_c = params.N, params.A_c, params.l_c
    assert A_c is not None and l_c is not None
    n2 = N * N
    return ReducedJA(
        R=params.R,
        k_eddy_r=params.k_eddy / n2,
        R_g0_r=(params.R_g0 + l_c / (MU0 * A_c)) / n2,
        dR_g0_r=params.dR_g0 / n2,
        k1=params.k1,
        k2=params.k2,
        M_sat_r=l_c * params.M_sat / N,  # type: ignore[operator]
        b_r=N * A_c * params.b,  # type: ignore[operator]
        c=params.c,  # type: ignore[arg-type]
        kappa_r=N * A_c * params.kappa,  # type: ignore[operator]
        alpha_r=n2 * A_c * (1.0 - params.alpha) / l_c,  # type: ignore[operator]
    )


# --------------------------------------------------------------------------------------------
# State maps (work element-wise on floats and numpy arrays)
# --------------------------------------------------------------------------------------------


def flux_to_linkage(phi: Any, N: float) -> Any:
    """Flux linkage ``lambda = N phi`` [Wb], (2.62)."""
    return N * phi


def linkage_to_flux(lam: Any, N: float) -> Any:
    """Magnetic flux ``phi = lambda / N`` [Wb], inverse of (2.62)."""
    return lam / N


def core_magnetization(phi: Any, F_c: Any, A_c: float, l_c: float) -> Any:
    """Core magnetization ``M = phi/(mu0 A_c) - F_c/l_c`` [A/m], (2.54)."""
    return phi / (MU0 * A_c) - F_c / l_c


def core_mmf_to_reduced_magnetization(phi: Any, F_c: Any, N: float, A_c: float, l_c: float) -> Any:
    """Reduced magnetization ``M_c# = l_c M / N`` [A], (2.70) with M from (2.54).

    Equivalently ``M_c# = (l_c phi / (mu0 A_c) - F_c) / N``.
    """
    return (l_c * phi / (MU0 * A_c) - F_c) / N


def reduced_magnetization_to_core_mmf(lam: Any, M_c_r: Any, N: float, A_c: float, l_c: float) -> Any:
    """Core magnetomotive force ``F_c = l_c phi/(mu0 A_c) - N M_c#`` [A], inverse of (2.70),
    with ``phi = lambda / N``."""
    return l_c * (lam / N) / (MU0 * A_c) - N * M_c_r


def reduce_state_ja(params: ActuatorParameters, phi: Any, F_c: Any) -> tuple[Any, Any]:
    """Map the RAM-JA state ``(phi, F_c)`` to the reduced state ``(lambda, M_c#)``, (2.70)."""
    params.require("ja")
    return (
        flux_to_linkage(phi, params.N),
        core_mmf_to_reduced_magnetization(phi, F_c, params.N, params.A_c, params.l_c),
    )


def expand_state_ja(params: ActuatorParameters, lam: Any, M_c_r: Any) -> tuple[Any, Any]:
    """Map the reduced RAM-JA state ``(lambda, M_c#)`` back to ``(phi, F_c)``, (2.70)."""
    params.require("ja")
    return (
        linkage_to_flux(lam, params.N),
        reduced_magnetization_to_core_mmf(lam, M_c_r, params.N, params.A_c, params.l_c),
    )
