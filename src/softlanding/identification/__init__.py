"""Identification from electrical measurements (Sections 2.4.2 and 2.5 of the thesis).

Records (CSV, HDF5) are :class:`softlanding.records.Record`; identification checks them with
:meth:`~softlanding.records.Record.validate_for_identification` and, for a core fit,
:meth:`~softlanding.records.Record.require_fixed_position`.

* :mod:`.synthetic` — documented synthetic records: the Section 2.5.2 core protocol simulated with a
  known model plus probe noise, and FEM-like gap-reluctance tables from a richer geometry;
* :mod:`.flux` — flux-linkage estimation from voltage and current (the role of reference [31]);
* :mod:`.gap` — gap-reluctance fit (2.94)-(2.97);
* :mod:`.core` — core fit (2.98)-(2.100) for RAM-FK, RAM-JA and RAM-GP with uncertainties;
* :mod:`.identifiability` — symbolic identifiability analyses (2.79)-(2.92).
"""

from ..errors import SoftlandingError


class IdentificationError(SoftlandingError, ValueError):
    """A fit or an estimate failed (did not converge, hit its bounds, the record does not allow it).

    An unusable record raises :class:`softlanding.records.RecordError` instead."""


from .core import CoreFit, CoreProblem, fit_core  # noqa: E402  (after IdentificationError, which they import)
from .flux import FluxEstimate, estimate_flux, flux_estimation_error  # noqa: E402
from .gap import GapFit, fit_gap  # noqa: E402
from .synthetic import NO_NOISE, GapTable, ProbeNoise, generate_core_record, generate_gap_table  # noqa: E402

__all__ = [
    "CoreFit",
    "CoreProblem",
    "FluxEstimate",
    "GapFit",
    "GapTable",
    "IdentificationError",
    "NO_NOISE",
    "ProbeNoise",
    "estimate_flux",
    "fit_core",
    "fit_gap",
    "flux_estimation_error",
    "generate_core_record",
    "generate_gap_table",
]
