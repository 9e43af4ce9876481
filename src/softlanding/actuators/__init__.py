"""Actuator parameter sets: validated SI parameters, TOML files, thesis presets, reduced maps.

* :class:`ActuatorParameters` - immutable, validated parameter set of a linear-travel actuator
  (Chapter 2), with TOML I/O, overrides and metadata (:data:`FIELD_INFO`);
* :func:`preset`, :func:`list_presets`, :func:`load_actuator` - the parameter tables of the
  thesis (Tables 2.2-2.4, 3.1, 6.1, B.1) and user files;
* :mod:`~softlanding.actuators.reduced` - the reduced, identifiable parameter maps of Table 2.1;
* :class:`AngularActuatorParameters` - angular armatures and their linear equivalent (2.22).
"""

# parameters first: the other modules build on it
from softlanding.actuators.parameters import (
    ALIASES,
    FIELD_INFO,
    FK_FIELDS,
    JA_FIELDS,
    PARAMETER_FIELDS,
    SUPPLY_FIELDS,
    ActuatorParameters,
    FieldInfo,
    canonical_name,
    list_presets,
    load_actuator,
    parse_override,
    preset,
)
from softlanding.actuators.angular import ANGULAR_FIELD_INFO, AngularActuatorParameters
from softlanding.actuators.reduced import (
    MU0,
    ReducedFK,
    ReducedJA,
    core_magnetization,
    core_mmf_to_reduced_magnetization,
    expand_state_ja,
    flux_to_linkage,
    linkage_to_flux,
    reduce_fk,
    reduce_ja,
    reduce_state_ja,
    reduced_magnetization_to_core_mmf,
)

__all__ = [
    "ALIASES",
    "ANGULAR_FIELD_INFO",
    "FIELD_INFO",
    "FK_FIELDS",
    "JA_FIELDS",
    "MU0",
    "PARAMETER_FIELDS",
    "SUPPLY_FIELDS",
    "ActuatorParameters",
    "AngularActuatorParameters",
    "FieldInfo",
    "ReducedFK",
    "ReducedJA",
    "canonical_name",
    "core_magnetization",
    "core_mmf_to_reduced_magnetization",
    "expand_state_ja",
    "flux_to_linkage",
    "linkage_to_flux",
    "list_presets",
    "load_actuator",
    "parse_override",
    "preset",
    "reduce_fk",
    "reduce_ja",
    "reduce_state_ja",
    "reduced_magnetization_to_core_mmf",
]
