"""Parameter sets of single-coil reluctance actuators.

An :class:`ActuatorParameters` instance holds every constant of the lumped-parameter models of
Chapter 2 of the thesis, in SI units, as plain Python floats:

* mechanics, (2.18)-(2.25) and (3.40a): the passive force is

  .. math:: F_\\mathrm{pas}(z, v) = k_\\mathrm{sp} (z_\\mathrm{sp} - z) - c_\\mathrm{f} v
            - f_\\mathrm{coulomb} \\operatorname{sgn}(v),

  so the spring pushes the armature towards ``z_max`` and the magnetic force (2.19) pulls it
  towards ``z_min``; impacts follow (2.25) with the coefficient of restitution ``gamma``;
* electrical subsystem, (2.1)-(2.4): coil resistance ``R``, turns ``N``, eddy-current
  coefficient ``k_eddy``;
* gap reluctance (2.30):
  ``R_g(z) = R_g0 + dR_g0 z / (1 + k1 z ln(k2 / z))``;
* RAM-FK core (2.37), optional: ``R_c(phi) = R_c0 / (1 - |phi| / phi_sat)``;
* RAM-JA core (2.42)-(2.54), optional: ``M_sat, b, c, kappa, alpha, l_c, A_c``;
* supply limits, optional: ``u_min, u_max``.

Parameter sets are read from TOML files (a ``[actuator]`` table with canonical field names or
their aliases, and an optional ``[source]`` table of free-text notes), or loaded by name from the
bundled presets transcribed from the thesis tables (:func:`list_presets`, :func:`preset`).

Every validation problem raises :class:`softlanding.errors.ParameterError` with a one-line
message naming the offending field; the field's canonical name is also stored in the exception
attribute ``field`` (``None`` when the problem is not tied to one field).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
import os
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Iterable, Mapping

import tomli_w

from softlanding.errors import ParameterError
from softlanding.model.constants import MU0
from softlanding.model.reluctance import gap_denominator

__all__ = [
    "FieldInfo",
    "FIELD_INFO",
    "ALIASES",
    "PARAMETER_FIELDS",
    "FK_FIELDS",
    "JA_FIELDS",
    "SUPPLY_FIELDS",
    "ActuatorParameters",
    "CorePart",
    "CORE_PART_FIELD_INFO",
    "CORE_PART_KEY_FORM",
    "canonical_name",
    "parse_override",
    "parse_overrides",
    "apply_overrides",
    "preset",
    "list_presets",
    "load_actuator",
    "GROUP_USES",
    "actuator_template",
    "read_actuator_table",
    "update_actuator_file",
    "actuator_text",
]


# --------------------------------------------------------------------------------------------
# Field metadata
# --------------------------------------------------------------------------------------------

#: Allowed value rules: "real" (any finite number), "positive" (> 0), "nonnegative" (>= 0),
#: "fraction" ([0, 1]) and "fraction_open" ([0, 1)).
_RULES = ("real", "positive", "nonnegative", "fraction", "fraction_open")


@dataclass(frozen=True)
class FieldInfo:
    """Metadata of one numeric actuator parameter.

    Attributes
    ----------
    name : str
        Canonical field name (the attribute of :class:`ActuatorParameters` and the TOML key).
    unit : str
        SI unit, ASCII (``"-"`` for dimensionless quantities).
    long_name : str
        Descriptive name, for tables and messages.
    symbol : str
        Symbol used in the thesis.
    aliases : tuple of str
        Long snake_case names accepted instead of ``name`` in overrides and TOML files.
    group : str
        ``"mechanics"``, ``"electrical"``, ``"gap"``, ``"fk"`` (RAM-FK core), ``"ja"`` (RAM-JA
        core) or ``"supply"``.
    rule : str
        Range rule checked on construction: ``"real"``, ``"positive"``, ``"nonnegative"``,
        ``"fraction"`` ([0, 1]) or ``"fraction_open"`` ([0, 1)).
    required : bool
        Whether the field must be given (optional fields may be ``None`` or have a default).
    default : float or None
        Default value of a non-required field.
    equation : str
        Where the parameter appears in the thesis.
    hint : str
        Extra advice appended to range errors.
    """

    name: str
    unit: str
    long_name: str
    symbol: str
    aliases: tuple[str, ...]
    group: str
    rule: str
    required: bool = True
    default: float | None = None
    equation: str = ""
    hint: str = ""

    def with_unit(self, value: float) -> str:
        """Format ``value`` followed by the unit (no unit for dimensionless fields)."""
        return _fmt(value) if self.unit == "-" else f"{_fmt(value)} {self.unit}"


def _fi(*args: Any, **kwargs: Any) -> FieldInfo:
    info = FieldInfo(*args, **kwargs)
    assert info.rule in _RULES, info.rule
    return info


_FIELD_LIST: tuple[FieldInfo, ...] = (
    # mechanics --------------------------------------------------------------------------
    _fi("m_mov", "kg", "moving mass", "m_mov", ("moving_mass", "mass"), "mechanics", "positive", equation="(2.18)"),
    _fi(
        "k_sp",
        "N/m",
        "spring stiffness",
        "k_sp",
        ("spring_stiffness", "spring_constant"),
        "mechanics",
        "nonnegative",
        equation="(3.40a)",
    ),
    _fi(
        "z_sp",
        "m",
        "spring rest position",
        "z_sp",
        ("spring_rest_position",),
        "mechanics",
        "real",
        equation="(3.40a)",
        hint="the spring force k_sp (z_sp - z) pushes towards z_max when z_sp > z",
    ),
    _fi(
        "c_f",
        "N s/m",
        "viscous damping coefficient",
        "c_f",
        ("damping_coefficient", "viscous_damping", "damping"),
        "mechanics",
        "nonnegative",
        equation="(3.40a)",
    ),
    _fi(
        "f_coulomb",
        "N",
        "Coulomb friction force",
        "F_C",
        ("coulomb_friction", "coulomb_friction_force"),
        "mechanics",
        "nonnegative",
        required=False,
        default=0.0,
        equation="(2.18), Section 2.2.3",
        hint="use 0 to neglect dry friction",
    ),
    _fi(
        "z_min",
        "m",
        "lower position limit (minimum gap)",
        "z_min",
        ("min_position", "minimum_position"),
        "mechanics",
        "nonnegative",
        equation="(2.25), Fig. 2.3",
        hint="the position is the gap length, so it cannot be negative",
    ),
    _fi(
        "z_max",
        "m",
        "upper position limit (maximum gap)",
        "z_max",
        ("max_position", "maximum_position"),
        "mechanics",
        "real",
        equation="(2.25), Fig. 2.3",
    ),
    _fi(
        "gamma",
        "-",
        "coefficient of restitution",
        "γ",
        ("restitution", "coefficient_of_restitution"),
        "mechanics",
        "fraction",
        required=False,
        default=0.0,
        equation="(2.25)",
        hint="0 is a perfectly inelastic impact, 1 a perfectly elastic one",
    ),
    _fi(
        "gamma_yield_speed",
        "m/s",
        "impact speed above which the restitution falls (elastic-plastic impact)",
        "v_y",
        ("restitution_yield_speed",),
        "mechanics",
        "nonnegative",
        required=False,
        default=0.0,
        equation="(2.25)",
        hint="0 keeps gamma constant; above v_y the coefficient is gamma (|v|/v_y)^(-1/4)",
    ),
    # electrical -------------------------------------------------------------------------
    _fi(
        "R",
        "Ohm",
        "coil resistance",
        "R",
        ("coil_resistance", "resistance"),
        "electrical",
        "positive",
        equation="(2.1)",
    ),
    _fi(
        "N",
        "-",
        "number of coil turns",
        "N",
        ("turns", "number_of_turns", "coil_turns"),
        "electrical",
        "positive",
        equation="(2.1), (2.3)",
    ),
    _fi(
        "k_eddy",
        "1/Ohm",
        "eddy-current coefficient",
        "k_eddy",
        ("eddy_coefficient", "eddy_current_coefficient"),
        "electrical",
        "nonnegative",
        equation="(2.4)",
        hint="use 0 to neglect eddy currents",
    ),
    # gap reluctance ---------------------------------------------------------------------
    _fi(
        "R_g0",
        "1/H",
        "gap reluctance offset (position-independent gaps)",
        "ℛ_g,0",
        ("gap_reluctance_offset",),
        "gap",
        "positive",
        equation="(2.30)",
    ),
    _fi(
        "dR_g0",
        "1/(H m)",
        "gap reluctance slope at zero gap",
        "ℛ'_g,0",
        ("gap_reluctance_slope",),
        "gap",
        "positive",
        equation="(2.30), (2.31)",
    ),
    _fi(
        "k1",
        "1/m",
        "fringing coefficient k1",
        "k_1",
        ("fringing_coefficient",),
        "gap",
        "nonnegative",
        equation="(2.30), (2.31)",
        hint="use 0 to neglect flux fringing",
    ),
    _fi("k2", "m", "fringing length k2", "k_2", ("fringing_length",), "gap", "positive", equation="(2.30), (2.31)"),
    # RAM-FK core ------------------------------------------------------------------------
    _fi(
        "R_c0",
        "1/H",
        "core reluctance at zero flux (RAM-FK)",
        "ℛ_c,0",
        ("core_reluctance",),
        "fk",
        "positive",
        required=False,
        equation="(2.37), (2.38)",
    ),
    _fi(
        "phi_sat",
        "Wb",
        "saturation flux (RAM-FK)",
        "φ_sat",
        ("saturation_flux",),
        "fk",
        "positive",
        required=False,
        equation="(2.37), (2.38)",
    ),
    # RAM-JA core ------------------------------------------------------------------------
    _fi(
        "M_sat",
        "A/m",
        "saturation magnetization (RAM-JA)",
        "M_sat",
        ("saturation_magnetization",),
        "ja",
        "positive",
        required=False,
        equation="(2.44)",
    ),
    _fi(
        "b",
        "T",
        "anhysteretic shape parameter (RAM-JA)",
        "b",
        ("anhysteretic_shape", "langevin_parameter"),
        "ja",
        "positive",
        required=False,
        equation="(2.44), (2.45)",
    ),
    _fi(
        "c",
        "-",
        "reversibility factor (RAM-JA)",
        "c",
        ("reversibility",),
        "ja",
        "fraction_open",
        required=False,
        equation="(2.48)",
        hint="c = 1 would make the magnetization purely anhysteretic and (2.74d) singular",
    ),
    _fi(
        "kappa",
        "A/m",
        "pinning factor (RAM-JA)",
        "κ",
        ("pinning", "pinning_factor"),
        "ja",
        "positive",
        required=False,
        equation="(2.47)",
    ),
    _fi(
        "alpha",
        "-",
        "interdomain coupling (RAM-JA)",
        "α",
        ("coupling", "interdomain_coupling"),
        "ja",
        "fraction_open",
        required=False,
        equation="(2.42)",
        hint="realistic values are small, e.g. 3.66e-3 (Table 2.4b)",
    ),
    _fi(
        "l_c",
        "m",
        "mean core path length",
        "l_c",
        ("core_length",),
        "ja",
        "positive",
        required=False,
        equation="(2.52)-(2.54)",
    ),
    _fi(
        "A_c",
        "m^2",
        "mean core cross-sectional area",
        "A_c",
        ("core_area",),
        "ja",
        "positive",
        required=False,
        equation="(2.52)-(2.54)",
    ),
    # supply -----------------------------------------------------------------------------
    _fi(
        "u_min",
        "V",
        "minimum supply voltage",
        "u_min",
        ("min_voltage", "minimum_voltage"),
        "supply",
        "real",
        required=False,
        equation="Tables 3.2, B.1",
    ),
    _fi(
        "u_max",
        "V",
        "maximum supply voltage",
        "u_max",
        ("max_voltage", "maximum_voltage"),
        "supply",
        "real",
        required=False,
        equation="Tables 3.2, B.1",
    ),
)

#: Metadata of every numeric field, keyed by canonical name, in the canonical (packing) order.
FIELD_INFO: Mapping[str, FieldInfo] = {info.name: info for info in _FIELD_LIST}

#: Canonical names of the numeric fields, in the order of :data:`FIELD_INFO`.
PARAMETER_FIELDS: tuple[str, ...] = tuple(FIELD_INFO)

#: Fields of the RAM-FK core group (2.37): all set or all ``None``.
FK_FIELDS: tuple[str, ...] = tuple(n for n, i in FIELD_INFO.items() if i.group == "fk")

#: Fields of the RAM-JA core group (2.42)-(2.54): all set or all ``None``.
JA_FIELDS: tuple[str, ...] = tuple(n for n, i in FIELD_INFO.items() if i.group == "ja")

#: Optional supply-voltage limits.
SUPPLY_FIELDS: tuple[str, ...] = tuple(n for n, i in FIELD_INFO.items() if i.group == "supply")

#: Alias -> canonical name (canonical names map to themselves).
ALIASES: Mapping[str, str] = {
    **{name: name for name in FIELD_INFO},
    **{alias: info.name for info in _FIELD_LIST for alias in info.aliases},
}
assert len(ALIASES) == len(FIELD_INFO) + sum(len(i.aliases) for i in _FIELD_LIST), "alias clash"

#: What uses each parameter group: the models and commands that need the fields of the group.
GROUP_USES: Mapping[str, str] = {
    "mechanics": "every model (RAM-FK and RAM-JA) and every command that simulates or designs a motion",
    "electrical": "every model and every command that simulates or designs a motion; N also 'identify core'",
    "gap": "every model; written by 'identify gap', needed by 'identify core' and every simulating command",
    "fk": "RAM-FK (--model fk: simulate, trajectory, montecarlo open-loop, smc, r2r --input current, "
    "estimate run); written by 'identify core --model fk'",
    "ja": "RAM-JA (--model ja: simulate, identify core --model ja, estimate); M_sat, b, c, kappa, alpha "
    "written by 'identify core --model ja', l_c and A_c (geometry) needed by it",
    "supply": "trajectory (default voltage bounds, --signal-out range check), r2r --input voltage",
}

#: Top-level TOML tables of an actuator file besides [actuator]: free-text notes per field
#: ([source]) and the record of fits written by ``softlanding identify`` ([identification]).
_EXTRA_TABLES = ("source", "identification")

_TEXT_FIELDS = ("name", "description")
_GROUP_TITLES = {"fk": "RAM-FK core (2.37)", "ja": "RAM-JA core (2.42)-(2.54)", "supply": "supply limits"}


# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------


def _fmt(value: float) -> str:
    """Compact number format used in messages (6 significant digits)."""
    return f"{value:.6g}"


def _error(message: str, field_name: str | None = None) -> ParameterError:
    err = ParameterError(message)
    err.field = field_name  # type: ignore[attr-defined]
    return err


def _suggest(key: str, candidates: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the closest candidate, else ``";"``.

    The result is meant to be followed by a space and the rest of the message.
    """
    cands = list(candidates)
    lowered = {c.lower(): c for c in cands}
    if key.lower() in lowered:
        best = lowered[key.lower()]
    else:
        close = difflib.get_close_matches(key, cands, n=1, cutoff=0.5)
        if not close:
            return ";"
        best = close[0]
    if best in ALIASES and ALIASES[best] != best:
        return f"; did you mean '{best}' (alias of {ALIASES[best]})?"
    return f"; did you mean '{best}'?"


def canonical_name(key: str, *, allow_text: bool = False) -> str:
    """Resolve a field name or alias to the canonical field name.

    Parameters
    ----------
    key : str
        Canonical name (``"z_max"``) or alias (``"max_position"``).
    allow_text : bool, optional
        Also accept the text fields ``name`` and ``description``.

    Returns
    -------
    str
        The canonical name.

    Raises
    ------
    ParameterError
        If ``key`` is not a known name; the message suggests the closest valid one.
    """
    if not isinstance(key, str):
        raise _error(f"parameter names must be strings, got {type(key).__name__} {key!r}")
    if allow_text and (key in _TEXT_FIELDS or key == "core_parts"):
        return key
    if key in ALIASES:
        return ALIASES[key]
    candidates = list(ALIASES) + (list(_TEXT_FIELDS) if allow_text else [])
    raise _error(
        f"unknown actuator parameter '{key}'{_suggest(key, candidates)} "
        f"valid names are {', '.join(PARAMETER_FIELDS)} (or their long aliases)",
        None,
    )


def _coerce(name: str, value: Any, info: FieldInfo) -> float:
    """Convert one value to a finite float and check its range rule."""
    in_unit = "" if info.unit == "-" else f" in {info.unit}"
    if isinstance(value, bool) or type(value).__name__ == "bool_":
        raise _error(
            f"{name} must be a number{in_unit} ({info.long_name}), got the boolean {value!r}; write a plain number",
            name,
        )
    if not isinstance(value, numbers.Real):
        raise _error(
            f"{name} must be a number{in_unit} ({info.long_name}), got "
            f"{type(value).__name__} {value!r}; write a plain number without quotes",
            name,
        )
    x = float(value)
    if not math.isfinite(x):
        raise _error(f"{name} = {x} is not finite; give the {info.long_name} as a finite number{in_unit}", name)
    rule = info.rule
    bad = (
        (rule == "positive" and not x > 0.0)
        or (rule == "nonnegative" and not x >= 0.0)
        or (rule == "fraction" and not 0.0 <= x <= 1.0)
        or (rule == "fraction_open" and not 0.0 <= x < 1.0)
    )
    if bad:
        allowed, fix = {
            "positive": ("must be > 0", "give a positive value"),
            "nonnegative": ("must be >= 0", "give a value >= 0"),
            "fraction": ("must lie in [0, 1]", "give a value between 0 and 1"),
            "fraction_open": ("must lie in [0, 1)", "give a value >= 0 and below 1"),
        }[rule]
        hint = f" ({info.hint})" if info.hint else ""
        raise _error(f"{name} = {info.with_unit(x)} {allowed}{hint}; {fix} for the {info.long_name}{in_unit}", name)
    return x


def _check_gap_denominator(
    z_min: float, z_max: float, k1: float, k2: float, name_k1: str = "k1", name_k2: str = "k2", unit: str = "m"
) -> None:
    """Check that D(z) = 1 + k1 z ln(k2 / z) > 0 on [z_min, z_max] ((2.30), (2.32)).

    D is concave in z (D'' = -k1 / z), so its minimum over an interval is at an end point;
    D(0) = 1 by the limit (2.33).
    """
    for z, label in ((z_min, "z_min"), (z_max, "z_max")):
        d = gap_denominator(z, k1, k2)
        if not d > 0.0:
            raise _error(
                f"{name_k1} = {_fmt(k1)} and {name_k2} = {_fmt(k2)} make the gap-reluctance "
                f"denominator 1 + k1 z ln(k2/z) = {_fmt(d)} <= 0 at z = {label} = {_fmt(z)} "
                f"{unit} ((2.30) would be singular); lower {name_k1}, raise {name_k2} or "
                f"shorten the stroke",
                name_k1,
            )


def _check_group(obj: Any, group: str, fields: tuple[str, ...]) -> None:
    """All-or-none rule of an optional parameter group."""
    given = [f for f in fields if getattr(obj, f) is not None]
    if given and len(given) != len(fields):
        missing = [f for f in fields if getattr(obj, f) is None]
        spec = ", ".join(f"{f} [{FIELD_INFO[f].unit}]" for f in missing)
        raise _error(
            f"{missing[0]} is missing: the {_GROUP_TITLES[group]} parameters must be given "
            f"all together or not at all ({', '.join(given)} given, {spec} missing); add the "
            f"missing values or remove {', '.join(given)}",
            missing[0],
        )


def _check_text(name: str, value: Any, *, allow_empty: bool) -> str:
    if not isinstance(value, str):
        raise _error(f"{name} must be a string, got {type(value).__name__} {value!r}", name)
    if not allow_empty and not value.strip():
        raise _error(f"{name} must not be empty; give the actuator a short name", name)
    return value


def _check_notes(notes: Any) -> dict[str, str]:
    if notes is None:
        return {}
    if not isinstance(notes, Mapping):
        raise _error(f"notes must be a mapping of field name -> text, got {type(notes).__name__}", "notes")
    out: dict[str, str] = {}
    for key, text in notes.items():
        canon = _note_key(key)
        if not isinstance(text, str):
            raise _error(
                f"the note on {canon} must be text, got {type(text).__name__} {text!r}; quote it in the [source] table",
                canon,
            )
        if canon in out:
            raise _error(f"two notes are given for {canon} (as canonical name and alias); keep one", canon)
        out[canon] = text
    return out


# --------------------------------------------------------------------------------------------
# Cores made of several parts, (2.11), (2.37)-(2.38), (2.52)-(2.54)
# --------------------------------------------------------------------------------------------

#: Metadata of the fields of one core part (:class:`CorePart`): the geometry, the RAM-FK material
#: constants of (2.35)-(2.38) and the RAM-JA constants (the one-part core's fields of the same name).
CORE_PART_FIELD_INFO: Mapping[str, FieldInfo] = {
    "l_c": _fi("l_c", "m", "length of the core part", "l_ci", (), "core_part", "positive", equation="(2.11), (2.38)"),
    "A_c": _fi(
        "A_c", "m^2", "cross-sectional area of the core part", "A_ci", (), "core_part", "positive", equation="(2.38)"
    ),
    "mu_r": _fi(
        "mu_r",
        "-",
        "relative permeability of the part at zero flux (RAM-FK)",
        "c_1/μ0",
        (),
        "core_part",
        "positive",
        required=False,
        equation="(2.35), (2.38)",
    ),
    "B_sat": _fi(
        "B_sat",
        "T",
        "saturation flux density of the part (RAM-FK)",
        "c_1/c_2",
        (),
        "core_part",
        "positive",
        required=False,
        equation="(2.36), (2.38)",
    ),
    **{
        n: dataclasses.replace(FIELD_INFO[n], group="core_part", aliases=())
        for n in ("M_sat", "b", "c", "kappa", "alpha")
    },
}
#: RAM-FK constants of a core part (all or none) and RAM-JA constants of a core part (all or none).
CORE_PART_FK_FIELDS: tuple[str, ...] = ("mu_r", "B_sat")
CORE_PART_JA_FIELDS: tuple[str, ...] = ("M_sat", "b", "c", "kappa", "alpha")
#: Most parts of a core of several parts (the compiled simulator has room for their states).
MAX_CORE_PARTS = 8
#: The one-part core fields that a core of several parts replaces.
ONE_PART_CORE_FIELDS: tuple[str, ...] = ("R_c0", "phi_sat", "M_sat", "b", "c", "kappa", "alpha", "l_c", "A_c")


@dataclass(frozen=True, kw_only=True)
class CorePart:
    """One part i of a magnetic core of several parts in series, (2.11): its own length, area and B-H law.

    The parts carry the same flux φ; the core term of (2.12) is Σ_i F_ci. RAM-FK (2.37)-(2.38) with the
    material constants c_1 = μ0 μ_r [H/m] (permeability at zero flux) and c_1/c_2 = B_sat [T]:

        R_c0,i = l_ci / (μ0 μ_r A_ci),     φ_sat,i = B_sat A_ci

    (the thesis prints R_c0,i = c_1 l_ci/A_ci, docs/thesis-corrections.md#c-2-38-part-reluctance).
    RAM-JA (2.52)-(2.54): the part's own M_sat, b, c, kappa, alpha and hysteresis state F_ci.

    Parameters
    ----------
    name : str
        Label of the part (e.g. ``"plunger"``), for messages and tables.
    l_c : float
        Length of the part [m] (mean path length l_ci).
    A_c : float
        Cross-sectional area of the part [m^2].
    mu_r, B_sat : float or None
        RAM-FK: relative permeability at zero flux [-] and saturation flux density [T]. Both or neither.
    M_sat, b, c, kappa, alpha : float or None
        RAM-JA: saturation magnetization [A/m], anhysteretic shape [T], reversibility [-] in [0, 1),
        pinning [A/m], interdomain coupling [-] in [0, 1). All or none.

    Raises
    ------
    ParameterError
        A missing, non-finite or out-of-range value, or an incomplete group, naming the field.
    """

    name: str = ""
    l_c: float
    A_c: float
    mu_r: float | None = None
    B_sat: float | None = None
    M_sat: float | None = None
    b: float | None = None
    c: float | None = None
    kappa: float | None = None
    alpha: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "name", _check_text("name", self.name, allow_empty=True))
        for fname, info in CORE_PART_FIELD_INFO.items():
            value = getattr(self, fname)
            if value is None:
                if info.required:
                    raise _error(f"{fname} [{info.unit}] ({info.long_name}) is required; give it a value", fname)
                continue
            object.__setattr__(self, fname, _coerce(fname, value, info))
        for group, title in ((CORE_PART_FK_FIELDS, "RAM-FK"), (CORE_PART_JA_FIELDS, "RAM-JA")):
            given = [f for f in group if getattr(self, f) is not None]
            if given and len(given) != len(group):
                missing = [f for f in group if getattr(self, f) is None]
                spec = ", ".join(f"{f} [{CORE_PART_FIELD_INFO[f].unit}]" for f in missing)
                raise _error(
                    f"{missing[0]} is missing: the {title} constants of a core part must be given all together "
                    f"({', '.join(given)} given, {spec} missing); add them or remove {', '.join(given)}",
                    missing[0],
                )

    @property
    def has_fk(self) -> bool:
        """Whether the part has the RAM-FK constants mu_r, B_sat."""
        return self.mu_r is not None

    @property
    def has_ja(self) -> bool:
        """Whether the part has the RAM-JA constants M_sat, b, c, kappa, alpha."""
        return self.M_sat is not None

    @property
    def R_c0(self) -> float | None:
        """Reluctance of the part at zero flux R_c0,i = l_ci / (μ0 μ_r A_ci) [1/H], (2.38) corrected."""
        return None if self.mu_r is None else self.l_c / (MU0 * self.mu_r * self.A_c)

    @property
    def phi_sat(self) -> float | None:
        """Saturation flux of the part φ_sat,i = B_sat A_ci [Wb], (2.38)."""
        return None if self.B_sat is None else self.B_sat * self.A_c

    def as_dict(self) -> dict[str, Any]:
        """The part as a plain dict (``name`` and the set fields, in :data:`CORE_PART_FIELD_INFO` order)."""
        out: dict[str, Any] = {"name": self.name} if self.name else {}
        out.update({f: getattr(self, f) for f in CORE_PART_FIELD_INFO if getattr(self, f) is not None})
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CorePart:
        """A part from a mapping of its field names (as written in ``[[actuator.core_parts]]``).

        Raises
        ------
        ParameterError
            An unknown key (with the closest valid one), or any validation failure.
        """
        if isinstance(data, CorePart):
            return data
        if not isinstance(data, Mapping):
            raise _error(
                f"a core part must be a table of l_c, A_c and its constants, got {type(data).__name__} {data!r}"
            )
        valid = ("name", *CORE_PART_FIELD_INFO)
        for key in data:
            if key not in valid:
                raise _error(
                    f"unknown core-part field '{key}'{_suggest(str(key), valid)} a core part has "
                    f"{', '.join(f'{n} [{i.unit}]' for n, i in CORE_PART_FIELD_INFO.items())} and a name",
                    str(key),
                )
        return cls(**dict(data))


def _check_core_parts(parts: Any) -> tuple[CorePart, ...]:
    """The ``core_parts`` of an actuator as a tuple of :class:`CorePart`, each error naming ``core_parts[i].field``."""
    if parts is None:
        return ()
    if isinstance(parts, (str, bytes, Mapping)) or not isinstance(parts, Iterable):
        raise _error(
            f"core_parts must be a list of core parts (TOML: one [[actuator.core_parts]] table per part), "
            f"got {type(parts).__name__}",
            "core_parts",
        )
    out = []
    for j, part in enumerate(parts):
        try:
            out.append(CorePart.from_dict(part))
        except ParameterError as exc:
            sub = getattr(exc, "field", None)
            where = f"core_parts[{j}]" + (f".{sub}" if sub else "")
            raise _error(f"{where}: {exc}", where) from None
    parts_t = tuple(out)
    if len(parts_t) > MAX_CORE_PARTS:
        raise _error(
            f"core_parts: {len(parts_t)} parts given, at most {MAX_CORE_PARTS} are simulated; merge parts of the same "
            "steel and cross-section (their lengths add up)",
            "core_parts",
        )
    if parts_t:
        for group, title in ((CORE_PART_FK_FIELDS, "RAM-FK"), (CORE_PART_JA_FIELDS, "RAM-JA")):
            have = [getattr(p, group[0]) is not None for p in parts_t]
            if any(have) and not all(have):
                j = have.index(False)
                raise _error(
                    f"core_parts[{j}].{group[0]} is missing: part {j + 1} has no {title} constants "
                    f"({', '.join(group)}) while part {have.index(True) + 1} has them; every part of the core needs the "
                    f"constants of a model, give them to every part or to none",
                    f"core_parts[{j}].{group[0]}",
                )
    return parts_t


#: How an override (``--set``) or a ``[source]`` note names a field of one core part: K is the part's
#: number counted from 1 (the order of the ``[[actuator.core_parts]]`` tables), FIELD a key of
#: :data:`CORE_PART_FIELD_INFO`, e.g. ``core_parts.2.mu_r``.
CORE_PART_KEY_FORM = "core_parts.K.FIELD"
_PART_KEY_RE = re.compile(r"core_parts\.([0-9]+)\.([A-Za-z_][A-Za-z0-9_]*)")


def _is_part_key(key: Any) -> bool:
    """Whether ``key`` is meant as the field of one core part (``core_parts.``...), not the whole list."""
    return isinstance(key, str) and key.startswith("core_part") and key != "core_parts"


def _part_key(k: int, fname: str) -> str:
    return f"core_parts.{k}.{fname}"


def _parse_part_key(key: str) -> tuple[int, str]:
    """``"core_parts.K.FIELD"`` as ``(K, FIELD)``, K counted from 1 (not yet checked against an actuator).

    Raises
    ------
    ParameterError
        A key not of the form ``core_parts.K.FIELD``, an unknown FIELD (listing the valid ones) or K < 1.
    """
    m = _PART_KEY_RE.fullmatch(key)
    if m is None:
        raise _error(
            f"{key!r} does not name a core-part field: write {CORE_PART_KEY_FORM} with K the part number counted "
            f"from 1 and FIELD one of {', '.join(CORE_PART_FIELD_INFO)}, e.g. core_parts.2.mu_r=800",
            "core_parts",
        )
    k, fname = int(m.group(1)), m.group(2)
    if fname not in CORE_PART_FIELD_INFO:
        raise _error(
            f"{_part_key(k, fname)}: unknown core-part field '{fname}'{_suggest(fname, CORE_PART_FIELD_INFO)} "
            f"a core part has {', '.join(f'{n} [{i.unit}]' for n, i in CORE_PART_FIELD_INFO.items())}",
            f"core_parts.{k}",
        )
    if k < 1:
        raise _error(
            f"{_part_key(k, fname)}: core parts are numbered from 1 ({_part_key(1, fname)} is the first part); "
            "give a part number K >= 1",
            _part_key(k, fname),
        )
    return k, fname


def _note_key(key: Any) -> str:
    """The canonical key of a ``[source]`` note: a field name (or alias) or ``core_parts.K.FIELD``."""
    if _is_part_key(key):
        return _part_key(*_parse_part_key(key))
    return canonical_name(key, allow_text=True)


def _split_part_overrides(overrides: Mapping[str, Any]) -> tuple[dict[str, Any], dict[tuple[int, str], Any]]:
    """Overrides split into the actuator's own fields and ``{(K, FIELD): value}`` of core parts.

    Raises
    ------
    ParameterError
        A malformed core-part key, or the same part field given twice (e.g. ``core_parts.2.mu_r`` and
        ``core_parts.02.mu_r``).
    """
    plain: dict[str, Any] = {}
    parts: dict[tuple[int, str], Any] = {}
    typed: dict[tuple[int, str], str] = {}
    for key, value in overrides.items():
        if not _is_part_key(key):
            plain[key] = value
            continue
        kf = _parse_part_key(key)
        if kf in parts:
            canon = _part_key(*kf)
            raise _error(f"{canon} is given twice (as '{typed[kf]}' and '{key}'); keep one", canon)
        parts[kf] = value
        typed[kf] = key
    return plain, parts


def _override_core_parts(actuator: ActuatorParameters, changes: Mapping[tuple[int, str], Any]) -> tuple[CorePart, ...]:
    """The core parts of ``actuator`` with ``{(K, FIELD): value}`` replaced, each changed part validated again.

    Raises
    ------
    ParameterError
        One line naming ``core_parts.K.FIELD``: the actuator has no core parts, K beyond its number of
        parts, or a value the part's own validation (:class:`CorePart`) refuses.
    """
    parts = list(actuator.core_parts)
    for k, fname in changes:
        where = _part_key(k, fname)
        if not parts:
            raise _error(
                f"{where}: actuator '{actuator.name}' has a one-part core (no [[actuator.core_parts]] tables); "
                f"override its one-part core fields ({', '.join(ONE_PART_CORE_FIELDS)}) instead, or use an "
                "actuator with core parts (e.g. preset two-part-core-valve)",
                where,
            )
        if k > len(parts):
            listing = ", ".join(f"{j} {p.name or '(unnamed)'}" for j, p in enumerate(parts, 1))
            raise _error(
                f"{where}: the actuator '{actuator.name}' has {len(parts)} core parts ({listing}); "
                f"give a part number K from 1 to {len(parts)}",
                where,
            )
    by_part: dict[int, dict[str, Any]] = {}
    for (k, fname), value in changes.items():
        by_part.setdefault(k, {})[fname] = value
    for k, fields in sorted(by_part.items()):
        old = parts[k - 1]
        try:
            parts[k - 1] = dataclasses.replace(old, **fields)
        except ParameterError as exc:
            sub = str(getattr(exc, "field", None))
            where = _part_key(k, sub) if sub in CORE_PART_FIELD_INFO else f"core_parts.{k}"
            label = f" (part '{old.name}')" if old.name else ""
            raise _error(f"{where}{label}: {exc}", where) from None
    return tuple(parts)


# --------------------------------------------------------------------------------------------
# The parameter set
# --------------------------------------------------------------------------------------------

#: Fields added after version 0.2, with the value that gives 0.2's behaviour. At that value a valve's
#: :meth:`ActuatorParameters.identity` leaves them out (stores and sessions of 0.2 keep their identity).
ADDED_FIELDS = {"gamma_yield_speed": 0.0, "core_parts": ()}


def at_added_default(name: str, value) -> bool:
    """Whether field ``name`` is one of :data:`ADDED_FIELDS` holding the value that gives 0.2's
    behaviour (then it does not identify a valve, see :meth:`ActuatorParameters.identity`)."""
    return name in ADDED_FIELDS and value == ADDED_FIELDS[name]


@dataclass(frozen=True, kw_only=True)
class ActuatorParameters:
    """Immutable, validated parameter set of a single-coil reluctance actuator (SI units).

    All numeric fields are plain :class:`float` after construction (integers and numpy scalars
    are converted). Field names, units and thesis symbols are listed in :data:`FIELD_INFO`;
    aliases (``moving_mass`` for ``m_mov`` ...) are accepted by :meth:`from_dict`,
    :meth:`from_toml` and :meth:`with_overrides`, not by the constructor.

    Parameters
    ----------
    name, description : str
        Short identifier and free-text description (source tables, corrections of the thesis text used).
    m_mov : float
        Moving mass [kg], (2.18).
    k_sp : float
        Spring stiffness [N/m], (3.40a).
    z_sp : float
        Spring rest position [m]; the spring force ``k_sp (z_sp - z)`` pushes towards ``z_max``.
    c_f : float
        Viscous damping coefficient [N s/m], (3.40a).
    f_coulomb : float, default 0
        Coulomb friction force [N]; the passive force is
        ``F_pas = k_sp (z_sp - z) - c_f v - f_coulomb sgn(v)`` ((3.40a) plus dry friction,
        Section 2.2.3).
    z_min, z_max : float
        Position limits [m], ``0 <= z_min < z_max`` (Fig. 2.3).
    gamma : float, default 0
        Coefficient of restitution [-] of (2.25), in [0, 1].
    gamma_yield_speed : float, default 0
        Impact speed v_y [m/s] above which the restitution falls as γ (|v|/v_y)^(−1/4)
        (:func:`softlanding.model.forces.restitution_coefficient`); 0 keeps γ constant.
    R : float
        Coil resistance [Ohm], (2.1).
    N : float
        Number of coil turns [-], (2.1), (2.3).
    k_eddy : float
        Eddy-current coefficient [1/Ohm], (2.4); 0 neglects eddy currents.
    R_g0, dR_g0, k1, k2 : float
        Gap reluctance (2.30): ``R_g(z) = R_g0 + dR_g0 z / (1 + k1 z ln(k2/z))`` with
        ``R_g0`` [1/H], ``dR_g0`` = R'_g,0 [1/(H m)], ``k1`` [1/m], ``k2`` [m]. The denominator
        must stay positive on ``[z_min, z_max]``.
    R_c0, phi_sat : float or None
        RAM-FK core (2.37): ``R_c(phi) = R_c0 / (1 - |phi|/phi_sat)``, [1/H] and [Wb]. Both or
        neither.
    M_sat, b, c, kappa, alpha, l_c, A_c : float or None
        RAM-JA core (2.42)-(2.54): saturation magnetization [A/m], anhysteretic shape [T],
        reversibility [-] in [0, 1), pinning [A/m], interdomain coupling [-] in [0, 1), core
        length [m] and area [m^2]. All or none.
    core_parts : sequence of CorePart or of mappings, optional
        A core of several parts in series, (2.11): each with its length, area and its own saturation
        (RAM-FK constants mu_r, B_sat) and/or Jiles-Atherton constants. Replaces the one-part core
        fields above (which must then be unset); every part has the constants of the same models.
        Default: the one-part core.
    u_min, u_max : float or None
        Supply-voltage limits [V]; ``u_min < u_max`` when both are set.
    notes : mapping of str to str, optional
        Free-text source notes per field (the TOML ``[source]`` table). Not compared.

    Raises
    ------
    ParameterError
        On any non-numeric, non-finite, out-of-range or inconsistent value.
    """

    name: str = "custom"
    description: str = ""
    # mechanics
    m_mov: float
    k_sp: float
    z_sp: float
    c_f: float
    f_coulomb: float = 0.0
    z_min: float
    z_max: float
    gamma: float = 0.0
    gamma_yield_speed: float = 0.0
    # electrical
    R: float
    N: float
    k_eddy: float
    # gap reluctance (2.30)
    R_g0: float
    dR_g0: float
    k1: float
    k2: float
    # RAM-FK core (2.37)
    R_c0: float | None = None
    phi_sat: float | None = None
    # RAM-JA core (2.42)-(2.54)
    M_sat: float | None = None
    b: float | None = None
    c: float | None = None
    kappa: float | None = None
    alpha: float | None = None
    l_c: float | None = None
    A_c: float | None = None
    # a core of several parts in series (2.11), replacing the one-part core fields
    core_parts: tuple[CorePart, ...] = ()
    # supply
    u_min: float | None = None
    u_max: float | None = None
    # free-text provenance, not part of the value
    notes: Mapping[str, str] = field(default_factory=dict, compare=False, repr=False)

    # ---------------------------------------------------------------- validation
    def __post_init__(self) -> None:
        object.__setattr__(self, "name", _check_text("name", self.name, allow_empty=False))
        object.__setattr__(self, "description", _check_text("description", self.description, allow_empty=True))
        for fname, info in FIELD_INFO.items():
            value = getattr(self, fname)
            if value is None:
                if info.required:
                    raise _error(f"{fname} [{info.unit}] ({info.long_name}) is required; give it a value", fname)
                if info.default is not None:
                    value = info.default
                else:
                    continue
            object.__setattr__(self, fname, _coerce(fname, value, info))
        if not self.z_min < self.z_max:
            raise _error(
                f"z_min = {_fmt(self.z_min)} m must be smaller than z_max = {_fmt(self.z_max)} m;"
                f" lower z_min or raise z_max",
                "z_min",
            )
        _check_gap_denominator(self.z_min, self.z_max, self.k1, self.k2)
        _check_group(self, "fk", FK_FIELDS)
        _check_group(self, "ja", JA_FIELDS)
        object.__setattr__(self, "core_parts", _check_core_parts(self.core_parts))
        if self.core_parts:
            both = [f for f in ONE_PART_CORE_FIELDS if getattr(self, f) is not None]
            if both:
                raise _error(
                    f"{both[0]} is given together with core_parts: a core of several parts replaces the one-part "
                    f"core fields ({', '.join(ONE_PART_CORE_FIELDS)}); remove {', '.join(both)} or the "
                    "[[actuator.core_parts]] tables",
                    both[0],
                )
        if self.u_min is not None and self.u_max is not None and not self.u_min < self.u_max:
            raise _error(
                f"u_min = {_fmt(self.u_min)} V must be smaller than u_max = {_fmt(self.u_max)} V;"
                f" lower u_min or raise u_max",
                "u_min",
            )
        object.__setattr__(self, "notes", _check_notes(self.notes))

    # ---------------------------------------------------------------- construction
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, notes: Mapping[str, str] | None = None) -> ActuatorParameters:
        """Build a parameter set from a mapping whose keys are canonical names or aliases.

        Parameters
        ----------
        data : mapping
            ``name``, ``description`` and numeric fields (SI). Missing optional fields are
            ``None`` / defaults.
        notes : mapping, optional
            Source notes per field.

        Raises
        ------
        ParameterError
            Unknown key (with the closest valid name), the same field given twice (canonical
            name and alias), missing required fields, or any validation failure.
        """
        if not isinstance(data, Mapping):
            raise _error(f"actuator parameters must be a mapping, got {type(data).__name__}")
        kwargs = _resolve_keys(data)
        missing = [f for f, i in FIELD_INFO.items() if i.required and f not in kwargs]
        if missing:
            spec = ", ".join(
                f"{f} [{FIELD_INFO[f].unit}] ({FIELD_INFO[f].long_name}, {FIELD_INFO[f].equation})" for f in missing
            )
            uses = GROUP_USES[FIELD_INFO[missing[0]].group]
            raise _error(f"missing required parameter(s): {spec}; needed by {uses}; add them in SI units", missing[0])
        return cls(**kwargs, notes=dict(notes or {}))

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> ActuatorParameters:
        """Read a parameter set from a TOML file.

        The file has an ``[actuator]`` table with ``name``, ``description`` and the numeric
        fields (canonical names or aliases, SI units) and an optional ``[source]`` table of
        free-text notes per field, e.g.::

            [actuator]
            name = "my-valve"
            description = "..."
            m_mov = 1.6e-3
            spring_stiffness = 61.8   # alias of k_sp
            ...

            [source]
            m_mov = "weighed"

        Parameters
        ----------
        path : str or path-like
            The ``.toml`` file.

        Raises
        ------
        ParameterError
            If the file is missing or malformed, or any value fails validation; the message
            names the file and the key.
        """
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise _error(
                f"{p}: actuator file not found; give an existing .toml file or a "
                f"preset name ({', '.join(n for n, _ in list_presets())})"
            ) from None
        except (OSError, UnicodeDecodeError) as exc:
            raise _error(f"{p}: cannot read actuator file ({exc})") from None
        return _from_toml_text(text, str(p), default_name=p.stem)

    def to_toml(self, path: str | os.PathLike[str]) -> Path:
        """Write the parameter set as TOML (inverse of :meth:`from_toml`, exact round trip).

        Unset optional fields are omitted; notes go to the ``[source]`` table.

        Returns
        -------
        pathlib.Path
            The written file.
        """
        p = Path(path)
        try:
            p.write_text(self.to_toml_string(), encoding="utf-8")
        except OSError as exc:
            raise _error(f"{p}: cannot write actuator file ({exc})") from None
        return p

    def to_toml_string(self) -> str:
        """The TOML text written by :meth:`to_toml`."""
        table: dict[str, Any] = {"name": self.name, "description": self.description}
        for fname in PARAMETER_FIELDS:
            value = getattr(self, fname)
            if value is not None:
                table[fname] = value
        if self.core_parts:
            table["core_parts"] = [part.as_dict() for part in self.core_parts]
        doc: dict[str, Any] = {"actuator": table}
        if self.notes:
            doc["source"] = dict(self.notes)
        return tomli_w.dumps(doc)

    def with_overrides(self, **kwargs: Any) -> ActuatorParameters:
        """Return a copy with some fields replaced (canonical names or aliases).

        ``None`` unsets an optional field (e.g. ``R_c0=None, phi_sat=None`` removes the RAM-FK
        core). A field of one core part is named ``core_parts.K.FIELD`` (:data:`CORE_PART_KEY_FORM`,
        K counted from 1); the part is validated again as a :class:`CorePart`. The notes of
        overridden fields record the previous value (a part field's note under its
        ``core_parts.K.FIELD`` key, which the ``[source]`` table of :meth:`to_toml` keeps).

        Examples
        --------
        >>> p = preset("thesis-table-3.1").with_overrides(z_max=1.4e-3)   # Chapters 4-5
        >>> p.with_overrides(coil_resistance=52.0).R
        52.0
        >>> preset("two-part-core-valve").with_overrides(**{"core_parts.2.mu_r": 800.0}).core_parts[1].mu_r
        800.0

        Raises
        ------
        ParameterError
            Unknown name (with suggestion), a field given twice, or an invalid result; for a core part
            also a malformed key, a part number beyond the actuator's parts or an actuator without
            core parts.
        """
        if not kwargs:
            return self
        plain, part_changes = _split_part_overrides(kwargs)
        changes = _resolve_keys(plain)
        notes = dict(self.notes)
        for fname, new in changes.items():
            if fname in _TEXT_FIELDS or fname == "core_parts":
                continue
            old = getattr(self, fname)
            was = "unset" if old is None else FIELD_INFO[fname].with_unit(old)
            notes[fname] = f"overridden (was {was})"
        if part_changes:
            if "core_parts" in changes:
                key = _part_key(*next(iter(part_changes)))
                raise _error(
                    f"core_parts is given together with {key}; replace the whole list or change fields of its "
                    "parts, not both",
                    "core_parts",
                )
            changes["core_parts"] = _override_core_parts(self, part_changes)
            for k, fname in part_changes:
                old = getattr(self.core_parts[k - 1], fname)
                was = "unset" if old is None else CORE_PART_FIELD_INFO[fname].with_unit(old)
                notes[_part_key(k, fname)] = f"overridden (was {was})"
        elif "core_parts" in changes:  # a new list of parts: notes on the old parts' fields no longer apply
            notes = {key: text for key, text in notes.items() if not _is_part_key(key)}
        return dataclasses.replace(self, **changes, notes=notes)

    # ---------------------------------------------------------------- queries
    @property
    def has_fk(self) -> bool:
        """Whether the RAM-FK core parameters (2.37) are set (one-part, or every part of ``core_parts``)."""
        return self.R_c0 is not None or (bool(self.core_parts) and self.core_parts[0].has_fk)

    @property
    def has_ja(self) -> bool:
        """Whether the RAM-JA core parameters (2.42)-(2.54) are set (one-part, or every part of ``core_parts``)."""
        return self.M_sat is not None or (bool(self.core_parts) and self.core_parts[0].has_ja)

    @property
    def has_supply_limits(self) -> bool:
        """Whether both supply limits ``u_min`` and ``u_max`` are set."""
        return self.u_min is not None and self.u_max is not None

    def require(self, model: str, *, core_parts: bool = False) -> ActuatorParameters:
        """Check that the parameters of a model are present and return ``self``.

        Parameters
        ----------
        model : {"fk", "ja", "supply"}
            ``"fk"`` (also ``"ram-fk"``) needs ``R_c0, phi_sat``; ``"ja"`` (``"ram-ja"``) needs
            ``M_sat, b, c, kappa, alpha, l_c, A_c``; ``"supply"`` needs ``u_min, u_max``.
        core_parts : bool, optional
            Whether the caller takes a core of several parts (:attr:`core_parts`; the simulator does).
            If not, an actuator that declares one is refused with a message naming ``core_parts``.

        Raises
        ------
        ParameterError
            Naming the missing fields.
        """
        key = str(model).strip().lower().replace("_", "-")
        key = {"ram-fk": "fk", "ram-ja": "ja"}.get(key, key)
        groups = {"fk": FK_FIELDS, "ja": JA_FIELDS, "supply": SUPPLY_FIELDS}
        if key not in groups:
            raise _error(f"unknown model '{model}'; use 'fk' (RAM-FK), 'ja' (RAM-JA) or 'supply'")
        if self.core_parts and key != "supply":
            title = "RAM-FK" if key == "fk" else "RAM-JA"
            if not core_parts:
                raise _error(
                    f"core_parts: actuator '{self.name}' declares a core of {len(self.core_parts)} parts, which this "
                    "computation does not support (simulations with --model fk or ja do); give it a one-part "
                    f"core ({', '.join(groups[key])}) instead",
                    "core_parts",
                )
            fields = CORE_PART_FK_FIELDS if key == "fk" else CORE_PART_JA_FIELDS
            if not getattr(self.core_parts[0], "has_" + key):
                raise _error(
                    f"core_parts[0].{fields[0]} is missing: {title} needs {', '.join(fields)} in every core part "
                    f"of actuator '{self.name}'; add them to each [[actuator.core_parts]] table",
                    f"core_parts[0].{fields[0]}",
                )
            return self
        missing = [f for f in groups[key] if getattr(self, f) is None]
        if missing:
            spec = ", ".join(f"{f} [{FIELD_INFO[f].unit}]" for f in missing)
            title = {"fk": "the RAM-FK model", "ja": "the RAM-JA model", "supply": "supply-voltage limits"}[key]
            others = _presets_with(groups[key])
            tip = f" or use a preset that has them ({', '.join(others)})" if others else ""
            raise _error(
                f"{missing[0]} is missing: {title} needs {spec}, which actuator '{self.name}' "
                f"does not define; add them (in the TOML file or as overrides){tip}",
                missing[0],
            )
        return self

    def identity(self) -> dict[str, Any]:
        """:meth:`as_dict` without the fields added after 0.2 while they hold the default that gives
        the earlier behaviour (:data:`ADDED_FIELDS`): what identifies a valve in stores and sessions,
        so that those written by 0.2 keep their identity."""
        return {k: v for k, v in self.as_dict().items() if not at_added_default(k, v)}

    def as_dict(self, *, include_notes: bool = False) -> dict[str, Any]:
        """All fields as a plain dict (``name``, ``description``, then numeric fields in
        canonical order, ``None`` for unset ones; ``notes`` only if ``include_notes``)."""
        out: dict[str, Any] = {"name": self.name, "description": self.description}
        out.update({f: getattr(self, f) for f in PARAMETER_FIELDS})
        if self.core_parts:
            out["core_parts"] = [part.as_dict() for part in self.core_parts]
        if include_notes:
            out["notes"] = dict(self.notes)
        return out

    def describe(self, *, include_unset: bool = False) -> list[tuple[str, str, str, float | None, str]]:
        """Rows ``(field, symbol, long name, value, unit)`` for printing, in canonical order.

        Parameters
        ----------
        include_unset : bool, optional
            Also list optional fields that are ``None``.
        """
        rows = []
        for fname, info in FIELD_INFO.items():
            value = getattr(self, fname)
            if value is None and not include_unset:
                continue
            rows.append((fname, info.symbol, info.long_name, value, info.unit))
        return rows


def _resolve_keys(data: Mapping[str, Any]) -> dict[str, Any]:
    """Map canonical names / aliases to canonical names, rejecting duplicates."""
    out: dict[str, Any] = {}
    given_as: dict[str, str] = {}
    for key, value in data.items():
        canon = canonical_name(key, allow_text=True)
        if canon in out:
            raise _error(f"{canon} is given twice (as '{given_as[canon]}' and '{key}'); keep one", canon)
        out[canon] = value
        given_as[canon] = key
    return out


# --------------------------------------------------------------------------------------------
# TOML and presets
# --------------------------------------------------------------------------------------------

_PRESET_PACKAGE = "softlanding.model"
_PRESET_DIR = "presets"


def _from_toml_text(text: str, label: str, *, default_name: str) -> ActuatorParameters:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _error(f"{label}: invalid TOML ({exc})") from None
    unknown = [k for k in doc if k not in ("actuator",) + _EXTRA_TABLES]
    if unknown:
        key = unknown[0]
        hint = _suggest(key, ["actuator", *_EXTRA_TABLES])
        raise _error(
            f"{label}: unknown table or key '{key}' at top level{hint} an actuator file "
            f"has an [actuator] table and optional [source] and [identification] tables"
        )
    if not isinstance(doc.get("identification", {}), dict):
        raise _error(
            f"{label}: 'identification' must be a table ([identification.gap], "
            f"[identification.core_fk]), as written by 'softlanding identify'"
        )
    table = doc.get("actuator")
    if not isinstance(table, dict):
        raise _error(f"{label}: missing [actuator] table; put the parameters under a line '[actuator]'")
    source = doc.get("source", {})
    if not isinstance(source, dict):
        raise _error(f"{label}: 'source' must be a table of notes ([source])")
    data = dict(table)
    data.setdefault("name", default_name)
    # keys as typed, to name them in messages
    typed: dict[str, str] = {}
    for key in data:
        try:
            typed[canonical_name(key, allow_text=True)] = key
        except ParameterError as exc:
            raise _error(f"{label}: in [actuator], {exc}") from None
    for key in source:
        try:
            _note_key(key)
        except ParameterError as exc:
            raise _error(f"{label}: in [source], {exc}") from None
    try:
        return ActuatorParameters.from_dict(data, notes=source)
    except ParameterError as exc:
        fname = getattr(exc, "field", None)
        where = "[actuator]"
        if fname is not None and fname in typed and typed[fname] != fname:
            where = f"[actuator] (key '{typed[fname]}')"
        raise _error(f"{label}: in {where}, {exc}", fname) from None


def _preset_files() -> dict[str, Any]:
    folder = resources.files(_PRESET_PACKAGE).joinpath(_PRESET_DIR)
    files = {}
    for entry in folder.iterdir():
        if entry.name.endswith(".toml"):
            files[entry.name[: -len(".toml")]] = entry
    return dict(sorted(files.items()))


def _load_preset_entry(name: str, entry: Any) -> ActuatorParameters:
    return _from_toml_text(entry.read_text(encoding="utf-8"), f"preset '{name}'", default_name=name)


def list_presets() -> list[tuple[str, str]]:
    """The bundled presets as ``(name, description)`` pairs, sorted by name."""
    return [(name, _load_preset_entry(name, entry).description) for name, entry in _preset_files().items()]


def _presets_with(fields: tuple[str, ...]) -> list[str]:
    names = []
    try:
        for name, entry in _preset_files().items():
            p = _load_preset_entry(name, entry)
            if all(getattr(p, f) is not None for f in fields):
                names.append(name)
    except ParameterError:  # pragma: no cover - presets are tested
        pass
    return names


def preset(name: str) -> ActuatorParameters:
    """Load a bundled preset by name (see :func:`list_presets`).

    Names are matched case-insensitively; a trailing ``.toml`` is ignored.

    Raises
    ------
    ParameterError
        Unknown name; the message lists the available presets.
    """
    if not isinstance(name, str):
        raise _error(f"a preset name must be a string, got {type(name).__name__} {name!r}")
    files = _preset_files()
    key = name.strip()
    if key.lower().endswith(".toml"):
        key = key[: -len(".toml")]
    lowered = {n.lower(): n for n in files}
    if key.lower() not in lowered:
        hint = _suggest(key, list(files))
        raise _error(
            f"unknown actuator preset '{name}'{hint} available presets are "
            f"{', '.join(files)}; or give the path of a .toml file"
        )
    real = lowered[key.lower()]
    return _load_preset_entry(real, files[real])


def load_actuator(name_or_path: str | os.PathLike[str]) -> ActuatorParameters:
    """Load an actuator from a preset name or a ``.toml`` file path.

    A string that names a preset loads the preset; otherwise an existing file, or a string
    ending in ``.toml`` or containing a path separator, is read with
    :meth:`ActuatorParameters.from_toml`.

    Raises
    ------
    ParameterError
        Unknown preset (listing the presets), missing file or invalid contents.
    """
    if isinstance(name_or_path, os.PathLike):
        return ActuatorParameters.from_toml(name_or_path)
    if not isinstance(name_or_path, str):
        raise _error(
            f"actuator must be a preset name or a .toml path, got {type(name_or_path).__name__} {name_or_path!r}"
        )
    text = name_or_path.strip()
    key = text[:-5] if text.lower().endswith(".toml") else text
    if key.lower() in {n.lower() for n in _preset_files()} and not Path(text).is_file():
        return preset(key)
    looks_like_path = text.lower().endswith(".toml") or "/" in text or os.sep in text or Path(text).is_file()
    if looks_like_path:
        return ActuatorParameters.from_toml(text)
    return preset(text)


def parse_override(text: str) -> tuple[str, float]:
    """Parse a command-line override ``"name=value"`` into ``(canonical_name, float)``.

    Parameters
    ----------
    text : str
        e.g. ``"z_max=1.4e-3"`` or ``"max_position = 1.4e-3"`` (aliases accepted, SI value), or a
        field of one core part, ``"core_parts.2.mu_r=800"`` (:data:`CORE_PART_KEY_FORM`, K counted
        from 1; whether the actuator has part K is checked when the override is applied).

    Raises
    ------
    ParameterError
        Missing ``=``, empty name or value, unknown name (with suggestion), a malformed core-part
        key, or a value that is not a finite number.
    """
    if not isinstance(text, str):
        raise _error(f"an override must be a string 'name=value', got {type(text).__name__} {text!r}")
    if "=" not in text:
        raise _error(f"override '{text}' has no '='; write it as name=value, e.g. z_max=1.4e-3")
    key, _, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not key:
        raise _error(f"override '{text}' has no parameter name before '='; write it as name=value, e.g. z_max=1.4e-3")
    if _is_part_key(key) or key == "core_parts":
        k, fname = _parse_part_key(key)
        canon, info = _part_key(k, fname), CORE_PART_FIELD_INFO[fname]
        example = ""
    else:
        canon = canonical_name(key)
        info = FIELD_INFO[canon]
        example = f", e.g. {canon}=1.5e-3"
    in_unit = "" if info.unit == "-" else f" in {info.unit}"
    if not raw:
        raise _error(f"{canon}: override '{text}' has no value after '='; give a number{in_unit}", canon)
    try:
        value = float(raw)
    except ValueError:
        raise _error(
            f"{canon}: override value '{raw}' is not a number; give a plain number{in_unit}{example}", canon
        ) from None
    if not math.isfinite(value):
        raise _error(f"{canon}: override value '{raw}' is not finite; give a finite number{in_unit}", canon)
    return canon, value


def parse_overrides(texts: Iterable[str] | None) -> dict[str, float]:
    """Parse the repeated command-line overrides ``--set name=value`` (:func:`parse_override` each).

    Parameters
    ----------
    texts : iterable of str or None
        The overrides in the order given; ``None`` or empty gives ``{}``.

    Returns
    -------
    dict
        Canonical name (or ``core_parts.K.FIELD``) -> value, for :meth:`ActuatorParameters.with_overrides`.
        An actuator field given more than once keeps the last value (the behaviour of earlier versions).

    Raises
    ------
    ParameterError
        Any error of :func:`parse_override`, or the same core-part field given twice.
    """
    if texts is None:
        return {}
    if isinstance(texts, str):
        raise _error(
            f"overrides must be a list of 'name=value' strings, got the single string {texts!r}; wrap it in a list"
        )
    out: dict[str, float] = {}
    typed: dict[str, str] = {}
    for text in texts:
        key, value = parse_override(text)
        if key in out and _is_part_key(key):
            raise _error(f"{key} is given twice (as '{typed[key]}' and '{text}'); keep one", key)
        out[key] = value
        typed[key] = text
    return out


def apply_overrides(actuator: ActuatorParameters, texts: Iterable[str] | None) -> ActuatorParameters:
    """``actuator`` with the command-line overrides ``--set name=value`` applied (the CLI's one path).

    Parameters
    ----------
    actuator : ActuatorParameters
        The loaded actuator (preset or file).
    texts : iterable of str or None
        Overrides as parsed by :func:`parse_overrides`, e.g. ``["z_max=1.4e-3", "core_parts.2.mu_r=800"]``.

    Returns
    -------
    ActuatorParameters
        ``actuator.with_overrides(**parse_overrides(texts))`` (``actuator`` itself if there are none).

    Raises
    ------
    ParameterError
        A malformed override or an invalid result, naming the field.
    """
    return actuator.with_overrides(**parse_overrides(texts))


# --------------------------------------------------------------------------------------------
# Templates and in-place updates of actuator files
# --------------------------------------------------------------------------------------------

_GROUP_HEADINGS = {
    "mechanics": "mechanics (2.18)-(2.25), (3.40a)",
    "electrical": "electrical subsystem (2.1)-(2.4)",
    "gap": "gap reluctance (2.30): R_g(z) = R_g0 + dR_g0 z / (1 + k1 z ln(k2 / z))",
    "fk": "RAM-FK core (2.37): R_c(phi) = R_c0 / (1 - |phi| / phi_sat); all or none",
    "ja": "RAM-JA core (2.42)-(2.54); all or none",
    "supply": "supply limits of the driver / waveform generator",
}


def _placeholder_re(key: str):
    import re

    return re.compile(rf"^[ \t]*#[ \t]*{re.escape(key)}[ \t]*=.*$", re.MULTILINE)


def actuator_template(name: str = "my-valve", description: str = "") -> str:
    """TOML text of an empty actuator file: every field, commented out, with its unit, symbol,
    the equation that uses it and the models and commands that need it.

    Uncomment a line and give its value in SI units; the required fields (every model needs them)
    are marked ``REQUIRED``. ``softlanding identify gap`` and ``identify core`` fill in the fields
    they fit (:func:`update_actuator_file`), keeping every comment.

    Parameters
    ----------
    name, description : str
        Written into the ``[actuator]`` table.
    """
    _check_text("name", name, allow_empty=False)
    lines = [
        "# Actuator parameter file of softlanding (every value in SI units).",
        "#",
        "# Uncomment a line ('#m_mov =' -> 'm_mov = 1.6e-3') and give its value. Fields marked REQUIRED",
        "# are needed by every model; the optional groups below are needed only by the models and",
        "# commands named in their heading, and must be given all together or not at all.",
        "# Long aliases are accepted instead of the short names (e.g. moving_mass for m_mov).",
        "#",
        "# Which fields each model needs:",
        "#   every model (RAM-FK, RAM-JA): " + ", ".join(n for n, i in FIELD_INFO.items() if i.required),
        "#   RAM-FK (--model fk):          + " + ", ".join(FK_FIELDS),
        "#   RAM-JA (--model ja):          + " + ", ".join(JA_FIELDS),
        "#   supply-range checks:          + " + ", ".join(SUPPLY_FIELDS),
        "#",
        "# softlanding identify gap --data gap.csv --actuator THIS --out THIS   fills R_g0, dR_g0, k1, k2",
        "# softlanding identify core --model fk|ja --data record.csv --actuator THIS --out THIS",
        "#                                                                 fills the core fields",
        "# and records each fit (data file, sha256, fit error, standard deviations) in [identification].",
        "",
        "[actuator]",
        f"name = {tomli_w.dumps({'x': name})[4:].strip()}",
        f"description = {tomli_w.dumps({'x': description})[4:].strip()}",
    ]
    group = None
    for fname, info in FIELD_INFO.items():
        if info.group != group:
            group = info.group
            lines += ["", f"# ---- {_GROUP_HEADINGS[group]}", f"# needed by: {GROUP_USES[group]}"]
        need = (
            "REQUIRED"
            if info.required
            else (f"optional, default {_fmt(info.default)}" if info.default is not None else "optional")
        )
        hint = f"; {info.hint}" if info.hint else ""
        lines.append(f"# {fname} [{info.unit}]: {info.long_name}, symbol {info.symbol}, {info.equation}; {need}{hint}")
        example = f" {_fmt(info.default)}" if info.default is not None else ""
        lines.append(f"#{fname} ={example}")
    lines += ["", '# Free-text notes per field (where a value comes from), e.g. m_mov = "weighed".', "[source]", ""]
    return "\n".join(lines)


def read_actuator_table(path: str | os.PathLike[str]) -> tuple[dict[str, Any], dict[str, Any]]:
    """The ``[actuator]`` table of a possibly incomplete actuator file, checked field by field.

    Unlike :meth:`ActuatorParameters.from_toml` this does not require every field: it is meant for
    files being filled in (a template after ``actuators new``). Keys are resolved to canonical
    names and each value present is range-checked.

    Returns
    -------
    values : dict
        Canonical name -> value (text fields as strings, numeric fields as floats).
    identification : dict
        The file's ``[identification]`` table (empty if absent).

    Raises
    ------
    ParameterError
        Unreadable file, invalid TOML, unknown keys or out-of-range values.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise _error(f"{p}: actuator file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise _error(f"{p}: cannot read actuator file ({exc})") from None
    return _read_table_text(text, str(p))


def _read_table_text(text: str, label: str) -> tuple[dict[str, Any], dict[str, Any]]:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _error(f"{label}: invalid TOML ({exc})") from None
    table = doc.get("actuator")
    if not isinstance(table, dict):
        raise _error(f"{label}: missing [actuator] table; put the parameters under a line '[actuator]'")
    try:
        data = _resolve_keys(table)
    except ParameterError as exc:
        raise _error(f"{label}: in [actuator], {exc}", getattr(exc, "field", None)) from None
    out: dict[str, Any] = {}
    for key, value in data.items():
        if key in _TEXT_FIELDS:
            out[key] = _check_text(key, value, allow_empty=key == "description")
        elif key == "core_parts":
            try:
                out[key] = _check_core_parts(value)
            except ParameterError as exc:
                raise _error(f"{label}: in [actuator], {exc}", getattr(exc, "field", None)) from None
        else:
            try:
                out[key] = _coerce(key, value, FIELD_INFO[key])
            except ParameterError as exc:
                raise _error(f"{label}: in [actuator], {exc}", key) from None
    ident = doc.get("identification", {})
    return out, dict(ident) if isinstance(ident, dict) else {}


def update_actuator_file(
    path: str | os.PathLike[str],
    values: Mapping[str, float],
    *,
    base_text: str | None = None,
    record: tuple[str, Mapping[str, Any]] | None = None,
    notes: Mapping[str, str] | None = None,
) -> Path:
    """Write ``values`` into an actuator file, keeping every other field, table and comment.

    The text updated is the existing file at ``path``, or ``base_text`` when ``path`` does not
    exist yet (e.g. the file given with ``--actuator``), or :func:`actuator_template`. A field
    present (under its canonical name or an alias) gets its new value in place; a commented-out
    template line ``#k1 =`` is replaced by the value; any other field is appended to
    ``[actuator]``. ``notes`` go to ``[source]``; ``record = (key, table)`` replaces
    ``[identification.<key>]``. The result is checked before the file is replaced (atomically):
    every field present must be valid and, if the file is complete, it must load as an
    :class:`ActuatorParameters`.

    Returns
    -------
    pathlib.Path
        The written file.

    Raises
    ------
    ParameterError
        Invalid values, a result that would not load, or an unwritable file; the file is then
        left as it was.
    """
    import tomlkit

    p = Path(path)
    if p.exists():
        try:
            text = p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise _error(f"{p}: cannot read actuator file ({exc})") from None
    elif base_text is not None:
        text = base_text
    else:
        text = actuator_template(p.stem or "my-valve")
    changes = {canonical_name(k): v for k, v in values.items()}
    for key, value in changes.items():
        _coerce(key, value, FIELD_INFO[key])
    present, _ = _read_table_text(text, str(p))
    # uncomment template placeholders inside the [actuator] section
    start = text.find("[actuator]")
    nxt = text.find("\n[", start + 1)
    end = len(text) if nxt < 0 else nxt
    section = text[start:end]
    for key in changes:
        if key not in present:
            section = _placeholder_re(key).sub(f"{key} = 0.0", section, count=1)
    text = text[:start] + section + text[end:]
    doc = tomlkit.parse(text)
    table = doc["actuator"]
    typed = {canonical_name(k, allow_text=True): k for k in table}
    for key, value in changes.items():
        table[typed.get(key, key)] = float(value)
    if notes:
        if "source" not in doc:
            doc["source"] = tomlkit.table()
        src = doc["source"]
        styped = {canonical_name(k, allow_text=True): k for k in src}
        for key, note in notes.items():
            canon = canonical_name(key, allow_text=True)
            src[styped.get(canon, canon)] = str(note)
    if record is not None:
        rkey, rtable = record
        if "identification" not in doc:
            doc["identification"] = tomlkit.table(is_super_table=True)
        doc["identification"][rkey] = _toml_table(tomlkit, rtable)
    new_text = tomlkit.dumps(doc)
    present, _ = _read_table_text(new_text, str(p))
    missing = [f for f, i in FIELD_INFO.items() if i.required and f not in present]
    if not missing:
        _from_toml_text(new_text, str(p), default_name=p.stem)
    elif all(k in present for k in ("z_min", "z_max", "k1", "k2")):
        _check_gap_denominator(present["z_min"], present["z_max"], present["k1"], present["k2"])
    tmp = p.with_name(p.name + ".tmp")
    try:
        tmp.write_text(new_text, encoding="utf-8")
        os.replace(tmp, p)
    except OSError as exc:
        raise _error(f"{p}: cannot write actuator file ({exc})") from None
    return p


def _toml_table(tomlkit: Any, data: Mapping[str, Any]) -> Any:
    """A tomlkit table of plain data (nested mappings become sub-tables, None is left out)."""
    t = tomlkit.table()
    for key, value in data.items():
        if value is None:
            continue
        if isinstance(value, Mapping):
            t[key] = _toml_table(tomlkit, value)
        elif isinstance(value, (list, tuple)):
            t[key] = [float(v) if isinstance(v, numbers.Real) and not isinstance(v, bool) else v for v in value]
        elif isinstance(value, numbers.Real) and not isinstance(value, (bool, int)):
            t[key] = float(value)
        else:
            t[key] = value
    return t


def actuator_text(name_or_path: str | os.PathLike[str]) -> str:
    """The TOML text of a preset (by name) or of an actuator file, as :func:`load_actuator`
    resolves ``name_or_path``; the base of :func:`update_actuator_file` for a new ``--out``."""
    text = os.fspath(name_or_path).strip()
    p = Path(text)
    if p.is_file():
        try:
            return p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise _error(f"{p}: cannot read actuator file ({exc})") from None
    key = text[:-5] if text.lower().endswith(".toml") else text
    files = _preset_files()
    lowered = {n.lower(): n for n in files}
    if key.lower() in lowered:
        return files[lowered[key.lower()]].read_text(encoding="utf-8")
    load_actuator(text)  # raises the usual message (missing file, unknown preset)
    raise _error(f"{text}: not an actuator file or preset")  # pragma: no cover
