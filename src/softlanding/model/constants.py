"""Physical constants (SI)."""

import math

#: Vacuum permeability μ0 [H/m], the value used throughout the thesis (Section 2.2.2).
MU0 = 4e-7 * math.pi
