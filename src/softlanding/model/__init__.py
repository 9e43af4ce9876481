"""The actuator model: validated parameter sets and presets, and the physics they feed.

* :class:`ActuatorParameters` - immutable, validated parameter set of a linear-travel actuator
  (Chapter 2), with TOML I/O, overrides and metadata (:data:`FIELD_INFO`);
* :func:`preset`, :func:`list_presets`, :func:`load_actuator` - the parameter tables of the
  thesis (Tables 2.2-2.4, 3.1, 6.1, B.1) and user files;
* :mod:`~softlanding.model.reduced` - the reduced, identifiable parameter maps of Table 2.1;
* :class:`CorePart` - one part of a core of several parts in series (2.11), with its own length,
  cross-section and saturation (``ActuatorParameters.core_parts``);
* :class:`AngularActuatorParameters` - angular armatures and their linear equivalent (2.22);
* the physics, each law written once as a compiled scalar function (numba ``njit``, also
  callable from Python), with ``*_array`` numpy evaluations of the same source where arrays are
  needed, and their sympy form in :mod:`~softlanding.model.symbolic`: gap
  reluctance (2.30)-(2.33) (:mod:`~softlanding.model.reluctance`), Fröhlich-Kennelly saturation
  (2.37) (:mod:`~softlanding.model.saturation`), inverse Jiles-Atherton hysteresis (2.41)-(2.54)
  (:mod:`~softlanding.model.jiles_atherton`), the generalized Preisach core of RAM-GP
  (:mod:`~softlanding.model.preisach`) and the forces (2.19), (3.40a)
  (:mod:`~softlanding.model.forces`).
"""

# parameters first: the other modules build on it
from .parameters import (
    ALIASES,
    FIELD_INFO,
    FK_FIELDS,
    JA_FIELDS,
    PARAMETER_FIELDS,
    SUPPLY_FIELDS,
    ActuatorParameters,
    CorePart,
    FieldInfo,
    canonical_name,
    list_presets,
    load_actuator,
    parse_override,
    parse_overrides,
    apply_overrides,
    preset,
)
from .angular import ANGULAR_FIELD_INFO, AngularActuatorParameters
from .reduced import (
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
    reduce_gap,
    reduce_state_ja,
    reduced_magnetization_to_core_mmf,
)


from .reluctance import (
    gap_reluctance,
    gap_reluctance_all,
    gap_reluctance_and_d1,
    gap_reluctance_d1,
    gap_reluctance_d2,
    gap_denominator,
    gap_reluctance_all_array,
)
from .saturation import (
    core_mmf_fk,
    core_mmf_fk_dphi,
    core_energy_fk,
    flux_from_current_fk,
    core_reluctance_fk,
    core_reluctance_fk_array,
    core_mmf_fk_array,
    saturation_margin,
)
from .jiles_atherton import langevin, langevin_d1, ja_dM_dB, ja_core_mmf_rate, ja_reduced_dMc_dlambda
from .forces import magnetic_force, passive_force, flux_for_force, magnetic_force_array, flux_for_force_array

__all__ = [
    "ALIASES",
    "ANGULAR_FIELD_INFO",
    "ActuatorParameters",
    "AngularActuatorParameters",
    "CorePart",
    "FIELD_INFO",
    "FK_FIELDS",
    "FieldInfo",
    "JA_FIELDS",
    "MU0",
    "PARAMETER_FIELDS",
    "ReducedFK",
    "ReducedJA",
    "SUPPLY_FIELDS",
    "canonical_name",
    "core_energy_fk",
    "core_magnetization",
    "core_mmf_fk",
    "core_mmf_fk_array",
    "core_mmf_fk_dphi",
    "core_mmf_to_reduced_magnetization",
    "core_reluctance_fk",
    "core_reluctance_fk_array",
    "expand_state_ja",
    "flux_for_force",
    "flux_for_force_array",
    "flux_from_current_fk",
    "flux_to_linkage",
    "gap_denominator",
    "gap_reluctance",
    "gap_reluctance_all",
    "gap_reluctance_all_array",
    "gap_reluctance_and_d1",
    "gap_reluctance_d1",
    "gap_reluctance_d2",
    "ja_core_mmf_rate",
    "ja_dM_dB",
    "ja_reduced_dMc_dlambda",
    "langevin",
    "langevin_d1",
    "linkage_to_flux",
    "list_presets",
    "load_actuator",
    "magnetic_force",
    "magnetic_force_array",
    "parse_override",
    "parse_overrides",
    "apply_overrides",
    "passive_force",
    "preset",
    "reduce_fk",
    "reduce_gap",
    "reduce_ja",
    "reduce_state_ja",
    "reduced_magnetization_to_core_mmf",
    "saturation_margin",
]
