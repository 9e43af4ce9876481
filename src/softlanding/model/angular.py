"""Angular-armature actuators (clapper relays), (2.21)-(2.22), and their linear equivalent.

For an armature that rotates about a pivot (Fig. 2.1c) the motion equation is (2.21)

.. math:: I_\\mathrm{mov} \\ddot\\omega = \\tau_\\mathrm{pas}(\\omega, \\dot\\omega)
          + \\tau_\\mathrm{mag}(\\omega, \\phi), \\qquad
          \\tau_\\mathrm{mag} = -\\tfrac12 \\frac{\\partial \\mathcal{R}_g(\\omega)}{\\partial \\omega}
          \\phi^2 ,

with the gap angle ω [rad]. Measuring the position as the arc length z = r ω at a radius r turns
it into the linear equation (2.18) with (2.22), corrected (the printed (2.22) swaps τ_pas and τ_mag,
docs/thesis-corrections.md#c-2-22-angular):

.. math:: m_\\mathrm{mov} = I_\\mathrm{mov} / r^2, \\quad
          F_\\mathrm{pas}(z, \\dot z) = \\tau_\\mathrm{pas}(z/r, \\dot z/r) / r, \\quad
          F_\\mathrm{mag}(z, \\phi) = \\tau_\\mathrm{mag}(z/r, \\phi) / r .

With the passive torque
``tau_pas(w, w') = k_theta (theta_sp - w) - c_theta w' - tau_coulomb sgn(w')`` and the gap
reluctance written per radian,
``R_g(w) = R_g0 + dR_g0_per_rad w / (1 + k1_per_rad w ln(k2_rad / w))`` (the form (2.30) in the
angle), :meth:`AngularActuatorParameters.to_linear` gives an :class:`ActuatorParameters` with

* ``m_mov = I_mov / r^2``, ``k_sp = k_theta / r^2``, ``z_sp = r theta_sp``,
  ``c_f = c_theta / r^2``, ``f_coulomb = tau_coulomb / r``,
* ``z_min = r theta_min``, ``z_max = r theta_max``,
* ``dR_g0 = dR_g0_per_rad / r``, ``k1 = k1_per_rad / r``, ``k2 = k2_rad r``,

so that R_g(z) = R_g(ω) for z = r ω and F_mag r = τ_mag, F_pas r = τ_pas. The electrical and
core parameters are unchanged.
"""

from __future__ import annotations

import dataclasses
import difflib
from dataclasses import dataclass, field
from typing import Any, Mapping

from softlanding.model.parameters import (
    FIELD_INFO,
    FK_FIELDS,
    JA_FIELDS,
    ActuatorParameters,
    FieldInfo,
    _check_gap_denominator,
    _check_group,
    _check_notes,
    _check_text,
    _coerce,
    _error,
    _fmt,
)

__all__ = ["AngularActuatorParameters", "ANGULAR_FIELD_INFO"]


def _ai(
    name: str,
    unit: str,
    long_name: str,
    symbol: str,
    rule: str,
    *,
    required: bool = True,
    default: float | None = None,
    hint: str = "",
) -> FieldInfo:
    return FieldInfo(name, unit, long_name, symbol, (), "angular", rule, required, default, "(2.21)-(2.22)", hint)


_SHARED = (
    "gamma",
    "R",
    "N",
    "k_eddy",
    "R_g0",
    "R_c0",
    "phi_sat",
    "M_sat",
    "b",
    "c",
    "kappa",
    "alpha",
    "l_c",
    "A_c",
    "u_min",
    "u_max",
)

#: Metadata of the numeric fields of :class:`AngularActuatorParameters`.
ANGULAR_FIELD_INFO: Mapping[str, FieldInfo] = {
    i.name: i
    for i in (
        _ai("I_mov", "kg m^2", "moment of inertia of the armature", "I_mov", "positive"),
        _ai("radius", "m", "arm radius r of the equivalent point mass", "r", "positive"),
        _ai("k_theta", "N m/rad", "torsional spring stiffness", "k_θ", "nonnegative"),
        _ai("theta_sp", "rad", "spring rest angle", "θ_sp", "real"),
        _ai("c_theta", "N m s/rad", "rotational viscous damping", "c_θ", "nonnegative"),
        _ai("tau_coulomb", "N m", "Coulomb friction torque", "τ_C", "nonnegative", required=False, default=0.0),
        _ai(
            "theta_min",
            "rad",
            "lower angle limit (minimum gap angle)",
            "ω_min",
            "nonnegative",
            hint="the angle measures the gap, so it cannot be negative",
        ),
        _ai("theta_max", "rad", "upper angle limit (maximum gap angle)", "ω_max", "real"),
        _ai("dR_g0_per_rad", "1/(H rad)", "gap reluctance slope per radian", "∂ℛ_g/∂ω|0", "positive"),
        _ai("k1_per_rad", "1/rad", "fringing coefficient per radian", "k_1,ω", "nonnegative"),
        _ai("k2_rad", "rad", "fringing angle", "k_2,ω", "positive"),
        *(FIELD_INFO[n] for n in _SHARED),
    )
}


@dataclass(frozen=True, kw_only=True)
class AngularActuatorParameters:
    """Immutable parameter set of an angular-armature reluctance actuator (SI units).

    The rotational model (2.21) with the passive torque
    ``tau_pas = k_theta (theta_sp - w) - c_theta w' - tau_coulomb sgn(w')`` and the gap
    reluctance (2.30) written in the gap angle w [rad]. Use :meth:`to_linear` to simulate it with
    the linear machinery, (2.22).

    Parameters
    ----------
    name, description : str
        Identifier and description.
    I_mov : float
        Moment of inertia [kg m^2], (2.21).
    radius : float
        Radius r [m] at which the arc length z = r w is measured, (2.22).
    k_theta : float
        Torsional spring stiffness [N m/rad].
    theta_sp : float
        Spring rest angle [rad]; the spring torque pushes towards ``theta_max`` when
        ``theta_sp > w``.
    c_theta : float
        Rotational viscous damping [N m s/rad].
    tau_coulomb : float, default 0
        Coulomb friction torque [N m].
    theta_min, theta_max : float
        Angle limits [rad], ``0 <= theta_min < theta_max``.
    gamma : float, default 0
        Coefficient of restitution [-], (2.25).
    R, N, k_eddy : float
        Coil resistance [Ohm], turns [-], eddy-current coefficient [1/Ohm], (2.1)-(2.4).
    R_g0 : float
        Position-independent gap reluctance [1/H], (2.30).
    dR_g0_per_rad : float
        Gap reluctance slope at zero angle [1/(H rad)] (R'_g,0 per radian).
    k1_per_rad : float
        Fringing coefficient [1/rad] (k1 per radian).
    k2_rad : float
        Fringing constant [rad] (k2 as an angle).
    R_c0, phi_sat, M_sat, b, c, kappa, alpha, l_c, A_c, u_min, u_max : float or None
        Core and supply parameters, as in :class:`ActuatorParameters`.
    notes : mapping of str to str, optional
        Free-text notes per field (keys: fields of the linear equivalent).

    Raises
    ------
    ParameterError
        On any invalid value, naming the field.
    """

    name: str = "angular"
    description: str = ""
    I_mov: float
    radius: float
    k_theta: float
    theta_sp: float
    c_theta: float
    tau_coulomb: float = 0.0
    theta_min: float
    theta_max: float
    gamma: float = 0.0
    R: float
    N: float
    k_eddy: float
    R_g0: float
    dR_g0_per_rad: float
    k1_per_rad: float
    k2_rad: float
    R_c0: float | None = None
    phi_sat: float | None = None
    M_sat: float | None = None
    b: float | None = None
    c: float | None = None
    kappa: float | None = None
    alpha: float | None = None
    l_c: float | None = None
    A_c: float | None = None
    u_min: float | None = None
    u_max: float | None = None
    notes: Mapping[str, str] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "name", _check_text("name", self.name, allow_empty=False))
        object.__setattr__(self, "description", _check_text("description", self.description, allow_empty=True))
        for fname, info in ANGULAR_FIELD_INFO.items():
            value = getattr(self, fname)
            if value is None:
                if info.required:
                    raise _error(f"{fname} [{info.unit}] ({info.long_name}) is required; give it a value", fname)
                if info.default is None:
                    continue
                value = info.default
            object.__setattr__(self, fname, _coerce(fname, value, info))
        if not self.theta_min < self.theta_max:
            raise _error(
                f"theta_min = {_fmt(self.theta_min)} rad must be smaller than theta_max = "
                f"{_fmt(self.theta_max)} rad; lower theta_min or raise theta_max",
                "theta_min",
            )
        _check_gap_denominator(
            self.theta_min, self.theta_max, self.k1_per_rad, self.k2_rad, "k1_per_rad", "k2_rad", "rad"
        )
        _check_group(self, "fk", FK_FIELDS)
        _check_group(self, "ja", JA_FIELDS)
        if self.u_min is not None and self.u_max is not None and not self.u_min < self.u_max:
            raise _error(
                f"u_min = {_fmt(self.u_min)} V must be smaller than u_max = {_fmt(self.u_max)} V;"
                f" lower u_min or raise u_max",
                "u_min",
            )
        object.__setattr__(self, "notes", _check_notes(self.notes))

    def with_overrides(self, **kwargs: Any) -> AngularActuatorParameters:
        """Copy with some fields replaced (canonical names only), validated again."""
        valid = set(ANGULAR_FIELD_INFO) | {"name", "description"}
        for key in kwargs:
            if key not in valid:
                close = difflib.get_close_matches(key, sorted(valid), n=1, cutoff=0.5)
                hint = f"; did you mean '{close[0]}'?" if close else ""
                raise _error(
                    f"unknown angular-actuator parameter '{key}'{hint} valid names are {', '.join(ANGULAR_FIELD_INFO)}"
                )
        return dataclasses.replace(self, **kwargs)

    def to_linear(self) -> ActuatorParameters:
        """Equivalent linear parameter set with z = r w, (2.22) corrected
        (docs/thesis-corrections.md#c-2-22-angular).

        Returns
        -------
        ActuatorParameters
            With ``m_mov = I_mov/r^2``, ``k_sp = k_theta/r^2``, ``z_sp = r theta_sp``,
            ``c_f = c_theta/r^2``, ``f_coulomb = tau_coulomb/r``, ``z_min = r theta_min``,
            ``z_max = r theta_max``, ``dR_g0 = dR_g0_per_rad/r``, ``k1 = k1_per_rad/r``,
            ``k2 = k2_rad r``; everything else unchanged. Then ``R_g(z) = R_g(w)``,
            ``F_mag(z, phi) r = tau_mag(w, phi)`` and ``F_pas(z, v) r = tau_pas(w, w')``.
        """
        r = self.radius
        r2 = r * r
        shared = {n: getattr(self, n) for n in _SHARED}
        notes = dict(self.notes)
        for lin, expr in (
            ("m_mov", "I_mov/r^2"),
            ("k_sp", "k_theta/r^2"),
            ("z_sp", "r theta_sp"),
            ("c_f", "c_theta/r^2"),
            ("f_coulomb", "tau_coulomb/r"),
            ("z_min", "r theta_min"),
            ("z_max", "r theta_max"),
            ("dR_g0", "dR_g0_per_rad/r"),
            ("k1", "k1_per_rad/r"),
            ("k2", "k2_rad r"),
        ):
            notes.setdefault(lin, f"angular armature, (2.22): {expr}, r = {_fmt(r)} m")
        return ActuatorParameters(
            name=self.name,
            description=(
                f"{self.description} [linear equivalent of an angular armature, z = r w with r = {_fmt(r)} m, (2.22)]"
            ).strip(),
            m_mov=self.I_mov / r2,
            k_sp=self.k_theta / r2,
            z_sp=r * self.theta_sp,
            c_f=self.c_theta / r2,
            f_coulomb=self.tau_coulomb / r,
            z_min=r * self.theta_min,
            z_max=r * self.theta_max,
            dR_g0=self.dR_g0_per_rad / r,
            k1=self.k1_per_rad / r,
            k2=self.k2_rad * r,
            notes=notes,
            **shared,
        )
