"""Identification from electrical measurements (Sections 2.4.2 and 2.5 of the thesis).

* :mod:`.records` — measurement records (CSV, HDF5), validated on load;
* :mod:`.synthetic` — documented synthetic records: the Section 2.5.2 core protocol simulated with a
  known model plus probe noise, and FEM-like gap-reluctance tables from a richer geometry;
* :mod:`.flux` — flux-linkage estimation from voltage and current (the role of reference [31]);
* :mod:`.gap` — gap-reluctance fit (2.94)-(2.97);
* :mod:`.core` — core fit (2.98)-(2.100) for RAM-FK, RAM-JA and RAM-GP with uncertainties;
* :mod:`.identifiability` — symbolic identifiability analyses (2.79)-(2.92).
"""

from ..errors import SoftlandingError


class IdentificationError(SoftlandingError, ValueError):
    """A record is unusable (missing columns or units, NaN, clipping, too coarse sampling) or a fit
    failed (did not converge, hit its bounds)."""


__all__ = ["IdentificationError"]
