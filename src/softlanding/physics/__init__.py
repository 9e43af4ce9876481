"""Pure magnetic and mechanical functions (compiled with numba, scalar in / scalar out).

These are the building blocks of the state-space models: gap reluctance (2.30)-(2.33), core
saturation (2.37), the inverse Jiles-Atherton hysteresis model (2.41)-(2.54) and the forces
(2.19), (3.40a). Each function is an ``numba.njit`` function that can also be called from Python.
"""

from .constants import MU0
from .reluctance import (
    gap_reluctance,
    gap_reluctance_all,
    gap_reluctance_and_d1,
    gap_reluctance_d1,
    gap_reluctance_d2,
)
from .saturation import (
    core_mmf_fk,
    core_mmf_fk_dphi,
    core_energy_fk,
    flux_from_current_fk,
)
from .jiles_atherton import langevin, langevin_d1, ja_dM_dB, ja_core_mmf_rate, ja_reduced_dMc_dlambda
from .forces import magnetic_force, passive_force

__all__ = [
    "MU0",
    "gap_reluctance",
    "gap_reluctance_d1",
    "gap_reluctance_d2",
    "gap_reluctance_all",
    "gap_reluctance_and_d1",
    "core_mmf_fk",
    "core_mmf_fk_dphi",
    "core_energy_fk",
    "flux_from_current_fk",
    "langevin",
    "langevin_d1",
    "ja_dM_dB",
    "ja_core_mmf_rate",
    "ja_reduced_dMc_dlambda",
    "magnetic_force",
    "passive_force",
]
